//! The check both config tests make of a JSON v6 IO file: every actuator's values in the model
//! equal the file's, read here with serde_json on their own (relative 1e-9).

use dvrk_driver::config::io::Actuator;
use serde_json::Value;

/// `a` and `b` equal to a relative 1e-9.
pub(crate) fn close(a: f64, b: f64) -> bool {
    a == b || (a - b).abs() <= 1e-9 * a.abs().max(b.abs())
}

/// Asserts that each of `model` equals its entry of `file` (the file's `robots[i].actuators`):
/// board and axis ids, drive, encoder and potentiometer scales and offsets, soft limits.
/// `what` names the file in the messages.
pub(crate) fn assert_actuators_match(what: &str, model: &[Actuator], file: &[Value]) {
    let num = |v: &Value| v.as_f64().unwrap();
    let off = |v: &Value| v.get("offset").map_or(0.0, |o| o.as_f64().unwrap());
    assert_eq!(model.len(), file.len(), "{what}");
    for (a, j) in model.iter().zip(file) {
        assert_eq!(a.board_id as u64, j["board_id"].as_u64().unwrap(), "{what}");
        assert_eq!(a.axis_id as u64, j["axis_id"].as_u64().unwrap(), "{what}");
        let d = &j["drive"];
        let e = &j["encoder"];
        let p = &j["potentiometer"];
        let pot = a.potentiometer.unwrap();
        let soft = a.encoder.position_limits_soft.unwrap();
        for (got, want) in [
            (
                a.drive.current_to_bits.scale,
                num(&d["current_to_bits"]["scale"]),
            ),
            (a.drive.current_to_bits.offset, off(&d["current_to_bits"])),
            (
                a.drive.bits_to_current.scale,
                num(&d["bits_to_current"]["scale"]),
            ),
            (a.drive.bits_to_current.offset, off(&d["bits_to_current"])),
            (
                a.drive.effort_to_current.scale,
                num(&d["effort_to_current"]["scale"]),
            ),
            (a.drive.maximum_current, num(&d["maximum_current"])),
            (
                a.encoder.bits_to_position.scale,
                num(&e["bits_to_position"]["scale"]),
            ),
            (soft.lower, num(&e["position_limits_soft"]["lower"])),
            (soft.upper, num(&e["position_limits_soft"]["upper"])),
            (
                pot.bits_to_voltage.scale,
                num(&p["bits_to_voltage"]["scale"]),
            ),
            (
                pot.voltage_to_position.scale,
                num(&p["voltage_to_position"]["scale"]),
            ),
            (
                pot.voltage_to_position.offset,
                off(&p["voltage_to_position"]),
            ),
        ] {
            assert!(close(got, want), "{what}: {got} vs {want}");
        }
    }
}
