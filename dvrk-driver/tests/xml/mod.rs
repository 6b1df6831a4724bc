//! The check both config tests make of an XML IO file (Config Versions 4 and 5): every
//! actuator's values in the model equal the file's, read here with roxmltree on their own and
//! converted to SI here (`Unit="deg"`, `"mm"`), relative 1e-9; the potentiometer tolerances too.

use crate::v6::close;
use dvrk_driver::config::io::IoConfig;

fn el<'a, 'i>(n: roxmltree::Node<'a, 'i>, tag: &str) -> Option<roxmltree::Node<'a, 'i>> {
    n.descendants().find(|c| c.has_tag_name(tag))
}

fn attr(n: roxmltree::Node, a: &str) -> f64 {
    n.attribute(a).unwrap().trim().parse::<f64>().unwrap()
}

/// Asserts that the first robot of `io` equals the first `Robot` of the XML `text`: board and
/// axis ids, drive, encoder (with soft limits where the file has them: Version 4 has none),
/// potentiometer and its tolerances. `what` names the file in the messages.
pub(crate) fn assert_actuators_match(what: &str, text: &str, io: &IoConfig) {
    let doc = roxmltree::Document::parse(text).unwrap();
    let robot = doc.descendants().find(|n| n.has_tag_name("Robot")).unwrap();
    let m = &io.robots[0];
    let unit = |u: &str| match u {
        "deg" => std::f64::consts::PI / 180.0,
        "mm" => 1e-3,
        "rad" | "m" => 1.0,
        other => panic!("unit {other} in {what}"),
    };
    let acts: Vec<_> = robot
        .children()
        .filter(|c| c.has_tag_name("Actuator"))
        .collect();
    assert_eq!(acts.len(), m.actuators.len(), "{what}");
    for (a, x) in m.actuators.iter().zip(&acts) {
        assert_eq!(a.board_id as f64, attr(*x, "BoardID"), "{what}");
        assert_eq!(a.axis_id as f64, attr(*x, "AxisID"), "{what}");
        let a2b = el(*x, "AmpsToBits").unwrap();
        let b2a = el(*x, "BitsToFeedbackAmps").unwrap();
        let enc = el(*x, "BitsToPosSI").unwrap();
        let v2p = el(*x, "VoltsToPosSI").unwrap();
        let k_enc = unit(enc.attribute("Unit").unwrap());
        let k_pot = unit(v2p.attribute("Unit").unwrap());
        let pot = a.potentiometer.unwrap();
        for (name, got, want) in [
            (
                "AmpsToBits scale",
                a.drive.current_to_bits.scale,
                attr(a2b, "Scale"),
            ),
            (
                "AmpsToBits offset",
                a.drive.current_to_bits.offset,
                attr(a2b, "Offset"),
            ),
            (
                "BitsToFeedbackAmps scale",
                a.drive.bits_to_current.scale,
                attr(b2a, "Scale"),
            ),
            (
                "BitsToFeedbackAmps offset",
                a.drive.bits_to_current.offset,
                attr(b2a, "Offset"),
            ),
            (
                "NmToAmps",
                a.drive.effort_to_current.scale,
                attr(el(*x, "NmToAmps").unwrap(), "Scale"),
            ),
            (
                "MaxCurrent",
                a.drive.maximum_current,
                attr(el(*x, "MaxCurrent").unwrap(), "Value"),
            ),
            (
                "BitsToPosSI",
                a.encoder.bits_to_position.scale,
                attr(enc, "Scale") * k_enc,
            ),
            (
                "VoltsToPosSI scale",
                pot.voltage_to_position.scale,
                attr(v2p, "Scale") * k_pot,
            ),
            (
                "VoltsToPosSI offset",
                pot.voltage_to_position.offset,
                attr(v2p, "Offset") * k_pot,
            ),
            (
                "BitsToVolts",
                pot.bits_to_voltage.scale,
                attr(el(*x, "BitsToVolts").unwrap(), "Scale"),
            ),
        ] {
            assert!(close(got, want), "{what}: {name} {got} vs {want}");
        }
        match el(*x, "PositionLimitsSoft") {
            Some(l) => {
                let k = unit(l.attribute("Unit").unwrap());
                let lim = a.encoder.position_limits_soft.unwrap();
                assert!(
                    close(lim.lower, attr(l, "Lower") * k)
                        && close(lim.upper, attr(l, "Upper") * k),
                    "{what}: soft limits"
                );
            }
            None => assert!(
                a.encoder.position_limits_soft.is_none(),
                "{what}: no soft limits in the file (Version 4), none in the model"
            ),
        }
    }
    let tols: Vec<_> = robot
        .descendants()
        .filter(|c| c.has_tag_name("Tolerance"))
        .collect();
    let pots = m.potentiometers.as_ref().unwrap();
    assert_eq!(pots.tolerances.len(), tols.len(), "{what}");
    for (t, x) in pots.tolerances.iter().zip(&tols) {
        let k = unit(x.attribute("Unit").unwrap());
        assert!(close(t.distance, attr(*x, "Distance") * k), "{what}");
        assert!(close(t.latency, attr(*x, "Latency")), "{what}");
    }
}
