//! The dVRK's real configuration files as fixtures (`dvrk-driver/config/dvrk/`, sources in its
//! SOURCES.md): each loads or is refused with its reason; values equal what this test reads
//! from the files on its own (the XML's converted to SI here); `measured_cp`'s kinematics equal a
//! forward-kinematics reference written here from the files' DH convention (cisst's modified DH)
//! at 200 random poses; corrupted copies give the typed error naming the field.

use dvrk_driver::arm::config::{ArmConfig, ConfigError};
use dvrk_driver::arm::io::ArmIo;
use dvrk_driver::arm::kinematics::{PsmKinematics, PSM_JOINTS};
use dvrk_driver::config::io::IoConfig;
use dvrk_driver::config::{self, detect, FileError, FileKind, Loaded};
use nalgebra::{Matrix3, Matrix4, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde_json::Value;
use std::path::{Path, PathBuf};

mod v6;
mod xml;
use v6::close;

fn dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/dvrk")
}

fn fixture(rel: &str) -> PathBuf {
    dir().join(rel)
}

fn text(rel: &str) -> String {
    std::fs::read_to_string(fixture(rel)).unwrap()
}

/// JSON with comments, parsed here on its own (not through the readers under test).
fn jsonc(rel: &str) -> Value {
    jsonc_parser::parse_to_serde_value::<Value>(&text(rel), &Default::default()).unwrap()
}

const PSM1_JSON: &str = "jhu-dVRK/sawRobotIO1394-PSM1-28007.json";
const PSM2_JSON: &str = "jhu-dVRK/sawRobotIO1394-PSM2-27374.json";
const PSM1_XML: &str = "jhu-dVRK-2.3/sawRobotIO1394-PSM1-28007.xml";
const PSM1_XML_V4: &str = "other/sawRobotIO1394-PSM1-28007-v4.xml";

#[test]
fn the_issue_files_are_the_fixtures_byte_for_byte() {
    let shared = Path::new(env!("CARGO_MANIFEST_DIR")).join("../../shared/dvrk-config");
    let shared = if shared.is_dir() {
        shared
    } else {
        PathBuf::from("/work/shared/dvrk-config")
    };
    if !shared.is_dir() {
        println!("skipped: no shared/dvrk-config folder beside the repo");
        return;
    }
    for (s, f) in [
        ("01-io-classic-PSM1-28007.json", PSM1_JSON),
        ("06-arm-classic-PSM1-28007.json", "jhu-dVRK/PSM1-28007.json"),
        ("08-system-PSM1.json", "jhu-dVRK/system-PSM1.json"),
        ("09-kinematic-PSM.json", "share/kinematic/PSM.json"),
        (
            "11-tool-LARGE_NEEDLE_DRIVER_400006.json",
            "share/tool/LARGE_NEEDLE_DRIVER_400006.json",
        ),
        ("tool-index.json", "share/tool/index.json"),
        ("12-pid-PSM.json", "share/pid/sawControllersPID-PSM.json"),
        ("13-io-xml-2.3-classic-PSM1-28007.xml", PSM1_XML),
        ("14-console-2.3-PSM1.json", "jhu-dVRK-2.3/console-PSM1.json"),
    ] {
        assert_eq!(
            std::fs::read(shared.join(s)).unwrap(),
            std::fs::read(fixture(f)).unwrap(),
            "{s} vs {f}"
        );
    }
}

#[test]
fn every_fixture_loads_or_is_refused_with_its_reason() {
    let kinds = [
        (PSM1_JSON, FileKind::IoJson(Some(6))),
        (PSM2_JSON, FileKind::IoJson(Some(6))),
        (PSM1_XML, FileKind::IoXml(Some(5))),
        (PSM1_XML_V4, FileKind::IoXml(Some(4))),
        (
            "jhu-dVRK/PSM1-28007.json",
            FileKind::Arm(config::arm::ArmType::Psm),
        ),
        ("jhu-dVRK/system-PSM1.json", FileKind::System),
        ("jhu-dVRK-2.3/console-PSM1.json", FileKind::Console),
        ("share/kinematic/PSM.json", FileKind::Kinematic),
        ("share/tool/LARGE_NEEDLE_DRIVER_400006.json", FileKind::Tool),
        ("share/tool/index.json", FileKind::ToolIndex),
        ("share/pid/sawControllersPID-PSM.json", FileKind::Pid),
        (
            "other/MTML-22723.json",
            FileKind::Arm(config::arm::ArmType::Mtm),
        ),
    ];
    for (f, k) in kinds {
        assert_eq!(detect(&text(f)), k, "{f}");
        config::load(fixture(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
    // the IO files of QLA PSMs drive a PSM
    for f in [PSM1_JSON, PSM2_JSON, PSM1_XML, PSM1_XML_V4] {
        let c = ArmConfig::from_io_file(fixture(f), None).unwrap_or_else(|e| panic!("{f}: {e}"));
        assert_eq!(c.actuators.len(), 7);
        // kinematic, tool, PID file from the built-in copies; the driver's own PID gains
        assert!(
            c.sources.iter().filter(|s| s.fallback).count() == 4,
            "{:?}",
            c.sources
        );
    }
    // system (2.4) and console (2.3) files locate the arm's files by name and serial
    let sys = ArmConfig::from_system_file(fixture("jhu-dVRK/system-PSM1.json"), "PSM1", &[], None)
        .unwrap();
    assert_eq!(
        sys.boards.iter().map(|b| b.id).collect::<Vec<_>>(),
        vec![6, 7]
    );
    let io_src = sys.sources.iter().find(|s| s.what == "IO").unwrap();
    assert!(
        io_src
            .from
            .ends_with("jhu-dVRK/sawRobotIO1394-PSM1-28007.json"),
        "{io_src:?}"
    );
    assert!(sys
        .sources
        .iter()
        .any(|s| s.what == "arm" && s.from.ends_with("PSM1-28007.json")));
    let sys2 = ArmConfig::from_system_file(fixture("jhu-dVRK/system-PSM2.json"), "PSM2", &[], None)
        .unwrap();
    assert_eq!(
        sys2.boards.iter().map(|b| b.id).collect::<Vec<_>>(),
        vec![8, 9]
    );
    let con =
        ArmConfig::from_system_file(fixture("jhu-dVRK-2.3/console-PSM1.json"), "PSM1", &[], None)
            .unwrap();
    assert!(con
        .sources
        .iter()
        .any(|s| s.from.ends_with("sawRobotIO1394-PSM1-28007.xml")));
    // the share folder given: the kinematic, tool and PID files are the lab's, not fallbacks
    let share = vec![fixture("share")];
    let sys =
        ArmConfig::from_system_file(fixture("jhu-dVRK/system-PSM1.json"), "PSM1", &share, None)
            .unwrap();
    assert!(
        sys.sources
            .iter()
            .all(|s| !s.fallback || s.what == "PID gains"),
        "{:?}",
        sys.sources
    );
    // the PID file's gains, when applied
    let mut with_file = sys.clone();
    let pid = config::arm::PidFile::from_str(&text("share/pid/sawControllersPID-PSM.json"), "pid")
        .unwrap();
    with_file.apply_pid_file(&pid, "pid").unwrap();
    assert_eq!((with_file.pid[2].kp, with_file.pid[2].kd), (6000.0, 200.0));
    assert_eq!((with_file.pid[0].kp, with_file.pid[0].kd), (120.0, 6.0));

    // refused by name
    let refuse = |f: &str, want: &str| {
        let e = ArmConfig::from_io_file(fixture(f), None).unwrap_err();
        assert!(
            matches!(&e, ConfigError::File(FileError::Unsupported { reason, .. }) if reason.contains(want)),
            "{f}: {e}"
        );
    };
    refuse("other/sawRobotIO1394-MTML-22723.json", "an MTM, not a PSM");
    refuse(
        "other/sawRobotIO1394-PSM1-292409.json",
        "da Vinci Si arm (dRA1 board, digital potentiometers",
    );
    refuse(
        "other/sawRobotIO1394-PSM1-292409.xml",
        "da Vinci Si arm (dRA1 board, digital potentiometers",
    );
    // the Si and MTM files themselves are valid IO files
    for f in [
        "other/sawRobotIO1394-MTML-22723.json",
        "other/sawRobotIO1394-PSM1-292409.json",
        "other/sawRobotIO1394-PSM1-292409.xml",
    ] {
        IoConfig::from_file(fixture(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
    }
    // an MTM arm file given with a PSM IO file
    let io = IoConfig::from_file(fixture(PSM1_JSON)).unwrap();
    let mtm = config::arm::ArmFile::from_file(fixture("other/MTML-22723.json")).unwrap();
    let e = ArmConfig::from_dvrk(config::build::DvrkSources {
        io: (&io, "io"),
        robot: None,
        arm: Some((&mtm, "MTML-22723.json")),
        kinematic: None,
        tool: None,
        pid: None,
    })
    .unwrap_err();
    assert!(e.to_string().contains("an MTM, not a PSM"), "{e}");
}

/// The v6 JSON read on its own: every value of every actuator compares equal.
#[test]
fn json_v6_values_equal_the_file() {
    for f in [PSM1_JSON, PSM2_JSON] {
        let raw: Value = serde_json::from_str(&text(f)).unwrap();
        let io = IoConfig::from_file(fixture(f)).unwrap();
        let r = &raw["robots"][0];
        let m = &io.robots[0];
        assert_eq!(m.name, r["name"].as_str().unwrap());
        assert_eq!(m.serial_number.as_deref(), r["serial_number"].as_str());
        assert_eq!(
            format!("{:?}", m.hardware_version).to_uppercase(),
            r["hardware_version"].as_str().unwrap()
        );
        let acts = r["actuators"].as_array().unwrap();
        assert_eq!(m.actuators.len(), acts.len());
        v6::assert_actuators_match(f, &m.actuators, acts);
        let num = |v: &Value| v.as_f64().unwrap();
        let tol = r["potentiometers"]["tolerances"].as_array().unwrap();
        let c = ArmConfig::from_io_file(fixture(f), None).unwrap();
        for (i, t) in tol.iter().enumerate() {
            assert!(close(c.actuators[i].pot_tolerance, num(&t["distance"])));
            assert!(close(c.actuators[i].pot_latency, num(&t["latency"])));
            assert!(close(
                c.actuators[i].dac.offset,
                num(&acts[i]["drive"]["current_to_bits"]["offset"])
            ));
            assert!(close(
                c.actuators[i].encoder.scale,
                num(&acts[i]["encoder"]["bits_to_position"]["scale"])
            ));
        }
    }
}

/// The XML read on its own (roxmltree, units converted here): equal to the model's SI values.
#[test]
fn xml_values_are_converted_to_si() {
    for f in [PSM1_XML, PSM1_XML_V4] {
        let t = text(f);
        let io = IoConfig::from_file(fixture(f)).unwrap();
        xml::assert_actuators_match(f, &t, &io);
    }
    // the 2.3 XML and the 2.4 JSON of PSM1 28007 were calibrated apart: same arm, other values
    let x = IoConfig::from_file(fixture(PSM1_XML)).unwrap();
    let j = IoConfig::from_file(fixture(PSM1_JSON)).unwrap();
    let (xa, ja) = (&x.robots[0].actuators[0], &j.robots[0].actuators[0]);
    assert_eq!((xa.board_id, xa.axis_id), (ja.board_id, ja.axis_id));
    assert!(!close(
        xa.drive.current_to_bits.offset,
        ja.drive.current_to_bits.offset
    ));
    assert!((xa.encoder.bits_to_position.scale - ja.encoder.bits_to_position.scale).abs() < 1e-9);
}

/// `--json` shape: the v6 key names whatever the input.
#[test]
fn the_model_serialises_with_v6_keys() {
    for f in [PSM1_JSON, PSM1_XML] {
        let io = IoConfig::from_file(fixture(f)).unwrap();
        let v = serde_json::to_value(&io).unwrap();
        let a = &v["robots"][0]["actuators"][3];
        for path in [
            &a["board_id"],
            &a["axis_id"],
            &a["joint_type"],
            &a["drive"]["current_to_bits"]["scale"],
            &a["drive"]["current_to_bits"]["offset"],
            &a["drive"]["bits_to_current"]["scale"],
            &a["drive"]["effort_to_current"]["scale"],
            &a["drive"]["maximum_current"],
            &a["encoder"]["bits_to_position"]["scale"],
            &a["potentiometer"]["bits_to_voltage"]["scale"],
            &a["potentiometer"]["voltage_to_position"]["offset"],
        ] {
            assert!(!path.is_null(), "{f}: {a}");
        }
        assert_eq!(v["robots"][0]["name"], "PSM1");
        assert_eq!(a["joint_type"], "REVOLUTE");
    }
}

/// cisst's modified DH (robModifiedDH): RotX(α)·TransX(a)·RotZ(θ)·TransZ(d), with the joint
/// value plus `offset` added to θ or d; the chain is the kinematic file's joints then the tool's,
/// times `tooltip_offset`. Written from the files, not from the driver's kinematics.
fn reference_fk(kin: &Value, tool: &Value, q: &[f64; 6]) -> Matrix4<f64> {
    let mut t = Matrix4::<f64>::identity();
    let joints = kin["DH"]["joints"]
        .as_array()
        .unwrap()
        .iter()
        .chain(tool["DH"]["joints"].as_array().unwrap());
    for (j, qi) in joints.zip(q) {
        let g = |k: &str| j[k].as_f64().unwrap_or(0.0);
        let (mut theta, mut d) = (g("theta"), g("D"));
        if j["type"] == "revolute" {
            theta += g("offset") + qi;
        } else {
            d += g("offset") + qi;
        }
        let (ca, sa) = (g("alpha").cos(), g("alpha").sin());
        let (ct, st) = (theta.cos(), theta.sin());
        #[rustfmt::skip]
        let m = Matrix4::new(
            ct,      -st,      0.0,  g("A"),
            st * ca,  ct * ca, -sa,  -sa * d,
            st * sa,  ct * sa,  ca,   ca * d,
            0.0,      0.0,      0.0,  1.0,
        );
        t *= m;
    }
    let tip = &tool["tooltip_offset"];
    let off = Matrix4::<f64>::from_fn(|r, c| tip[r][c].as_f64().unwrap());
    t * off
}

#[test]
fn measured_cp_matches_the_dh_and_tool_files_at_200_poses() {
    let kin = jsonc("share/kinematic/PSM.json");
    let tool = jsonc("share/tool/LARGE_NEEDLE_DRIVER_400006.json");
    let cfg = ArmConfig::from_system_file(
        fixture("jhu-dVRK/system-PSM1.json"),
        "PSM1",
        &[fixture("share")],
        None,
    )
    .unwrap();
    let io = ArmIo::new(&cfg);
    // the tool's coupling, read here: actuators 3..7 → joints 3..7
    let c4 = &tool["coupling"]["ActuatorToJointPosition"];
    let c = Matrix4::from_fn(|r, k| c4[r][k].as_f64().unwrap());
    let c_inv = c.try_inverse().unwrap();
    let mut rng = ChaCha8Rng::seed_from_u64(12);
    let limits: Vec<(f64, f64)> = kin["DH"]["joints"]
        .as_array()
        .unwrap()
        .iter()
        .chain(tool["DH"]["joints"].as_array().unwrap())
        .map(|j| (j["qmin"].as_f64().unwrap(), j["qmax"].as_f64().unwrap()))
        .collect();
    let mut worst: f64 = 0.0;
    for _ in 0..200 {
        let mut q = [0.0; 6];
        for (v, (lo, hi)) in q.iter_mut().zip(&limits) {
            *v = rng.random_range(*lo..*hi);
        }
        let jaw = rng.random_range(0.0..1.0);
        // joints → actuators (the file's coupling) → encoder counts (the file's scales)
        let qt = nalgebra::Vector4::new(q[3], q[4], q[5], jaw);
        let at = c_inv * qt;
        let a = [q[0], q[1], q[2], at[0], at[1], at[2], at[3]];
        let mut counts = [0i64; 7];
        for (i, n) in counts.iter_mut().enumerate() {
            *n = (a[i] / cfg.actuators[i].encoder.scale).round() as i64;
        }
        // the driver's path: counts → actuator positions → joints → measured_cp
        let mut act = [0.0; 7];
        for (i, v) in act.iter_mut().enumerate() {
            *v = io.encoder_position(i, counts[i]);
        }
        let mut joints = [0.0; 7];
        io.actuator_to_joint(&act, &mut joints);
        let mut q6 = [0.0; PSM_JOINTS];
        q6.copy_from_slice(&joints[..PSM_JOINTS]);
        let got = cfg.kinematics.forward(&q6);
        let want = reference_fk(&kin, &tool, &q);
        let p = Vector3::new(want[(0, 3)], want[(1, 3)], want[(2, 3)]);
        let e = (got.translation.vector - p).norm();
        let r = Matrix3::from_fn(|i, j| want[(i, j)]);
        let re = (got.rotation.to_rotation_matrix().matrix() - r).abs().max();
        worst = worst.max(e);
        assert!(e < 1e-5, "position {e} m at {q:?}");
        assert!(re < 1e-3, "rotation {re} at {q:?}");
    }
    println!(
        "worst measured_cp position error over 200 poses: {:.3} µm",
        worst * 1e6
    );
    // the built-in fallback is the same arm and tool
    let lnd = PsmKinematics::large_needle_driver();
    assert_eq!(lnd, cfg.kinematics);
    assert_eq!(cfg.coupling, dvrk_driver::arm::config::psm_coupling());
    // the 2.x tool file has no tool-tip translation
    assert_eq!(
        cfg.kinematics.tool_tip_offset.translation.vector.norm(),
        0.0
    );
}

/// `path` into a JSON fixture, changed by `f`, as text.
fn corrupt(rel: &str, f: impl FnOnce(&mut Value)) -> String {
    let mut v = jsonc(rel);
    f(&mut v);
    serde_json::to_string_pretty(&v).unwrap()
}

fn issues(e: &FileError) -> Vec<String> {
    e.issues().iter().map(|i| i.to_string()).collect()
}

fn has(e: &FileError, path: &str, msg: &str) -> bool {
    e.issues()
        .iter()
        .any(|i| i.path == path && i.message.contains(msg))
}

#[test]
fn corrupted_json_io_files_name_the_field() {
    let load = |t: &str| IoConfig::from_json_str(t, "bad.json").unwrap_err();
    let d = "robots[0].actuators[3].drive";
    let e = load(&corrupt(PSM1_JSON, |v| {
        v["robots"][0]["actuators"][3]["drive"]
            .as_object_mut()
            .unwrap()
            .remove("maximum_current");
    }));
    assert!(has(&e, &format!("{d}.maximum_current"), "missing"), "{e}");
    let e = load(&corrupt(PSM1_JSON, |v| {
        v["robots"][0]["actuators"][3]["drive"]["amps_to_bits"] = serde_json::json!({"scale": 1.0});
    }));
    assert!(has(&e, &format!("{d}.amps_to_bits"), "unknown key"), "{e}");
    let e = load(&corrupt(PSM1_JSON, |v| {
        v["robots"][0]["actuators"][3]["drive"]["current_to_bits"]["scale"] =
            serde_json::json!("big");
    }));
    assert!(
        has(
            &e,
            &format!("{d}.current_to_bits.scale"),
            "expected a finite number"
        ),
        "{e}"
    );
    let e = load(&corrupt(PSM1_JSON, |v| {
        v["robots"][0]["actuators"][3]["board_id"] = serde_json::json!(16);
    }));
    assert!(
        has(
            &e,
            "robots[0].actuators[3].board_id",
            "not a valid board id"
        ),
        "{e}"
    );
    // NaN as written in a file (JsonCpp would refuse it; here it is refused at the field)
    let t = text(PSM1_JSON).replacen("\"maximum_current\": 0.67", "\"maximum_current\": NaN", 1);
    let e = load(&t);
    assert!(
        has(
            &e,
            "robots[0].actuators[2].drive.maximum_current",
            "finite number"
        ),
        "{e}"
    );
    // a missing block
    let e = load(&corrupt(PSM1_JSON, |v| {
        v["robots"][0]["actuators"][5]
            .as_object_mut()
            .unwrap()
            .remove("encoder");
    }));
    assert!(has(&e, "robots[0].actuators[5].encoder", "missing"), "{e}");
    // all at once
    let e = load(&corrupt(PSM1_JSON, |v| {
        let a = &mut v["robots"][0]["actuators"];
        a[0]["drive"]
            .as_object_mut()
            .unwrap()
            .remove("bits_to_current");
        a[1]["axis_id"] = serde_json::json!(12);
        a[6]["encoder"]["velocity_source"] = serde_json::json!("GUESS");
        v["robots"][0]["extra"] = serde_json::json!(1);
    }));
    assert_eq!(e.issues().len(), 4, "{:?}", issues(&e));
    assert!(has(
        &e,
        "robots[0].actuators[0].drive.bits_to_current",
        "missing"
    ));
    assert!(has(&e, "robots[0].actuators[1].axis_id", "axis id"));
    assert!(has(
        &e,
        "robots[0].actuators[6].encoder.velocity_source",
        "not one of"
    ));
    assert!(has(&e, "robots[0].extra", "unknown key"));
    // the old kebab-case keys are unknown keys, named
    let e = load(&corrupt(PSM1_JSON, |v| {
        let d = v["robots"][0]["actuators"][0]["drive"]
            .as_object_mut()
            .unwrap();
        let x = d.remove("current_to_bits").unwrap();
        d.insert("amps-to-bits".into(), x);
    }));
    assert!(
        has(
            &e,
            "robots[0].actuators[0].drive.amps-to-bits",
            "unknown key"
        ),
        "{e}"
    );
    assert!(
        has(
            &e,
            "robots[0].actuators[0].drive.current_to_bits",
            "missing"
        ),
        "{e}"
    );
    // syntax errors say where
    let e = load("{\n  \"robots\": [,]\n}");
    assert!(matches!(e, FileError::Syntax { line: 2, .. }), "{e}");
    // another kind of file
    let e = IoConfig::from_json_str(
        &text("share/tool/LARGE_NEEDLE_DRIVER_400006.json"),
        "t.json",
    )
    .unwrap_err();
    assert_eq!(
        e.to_string(),
        "t.json: this is a tool file, not a sawRobotIO1394 JSON IO file (version 6)"
    );
    let e = IoConfig::from_json_str(&text(PSM1_XML), "x").unwrap_err();
    assert!(e.to_string().contains("this is an XML IO file"), "{e}");
    let e = config::xml::parse_io(&text(PSM1_JSON), "j").unwrap_err();
    assert!(
        e.to_string()
            .contains("this is a sawRobotIO1394 JSON IO file"),
        "{e}"
    );
}

#[test]
fn corrupted_xml_io_files_name_the_element() {
    let load = |t: &str| config::xml::parse_io(t, "bad.xml").unwrap_err();
    let base = text(PSM1_XML);
    // missing: MaxCurrent of actuator 4 (1-based XPath Actuator[4] is actuator 3)
    let t = base.replacen("<MaxCurrent Unit=\"A\" Value=\"0.670\" />", "", 2);
    let e = load(&t);
    assert!(
        e.issues()
            .iter()
            .any(|i| i.path.starts_with("Config/Robot[1]/Actuator[3]/Drive")
                && i.message.contains("missing")),
        "{e}"
    );
    // unknown attribute
    let e = load(&base.replacen(
        "<NmToAmps Scale=\"0.404089\" />",
        "<NmToAmps Scale=\"0.404089\" Gain=\"2\" />",
        1,
    ));
    assert!(
        e.issues().iter().any(|i| i
            .path
            .starts_with("Config/Robot[1]/Actuator[1]/Drive/NmToAmps/@Gain")
            && i.message == "unknown attribute"),
        "{e}"
    );
    // NaN
    let e = load(&base.replacen("Scale=\"-0.00044248\"", "Scale=\"nan\"", 1));
    assert!(
        e.issues().iter().any(|i| i
            .path
            .starts_with("Config/Robot[1]/Actuator[1]/Encoder/BitsToPosSI/@Scale")
            && i.message.contains("not finite")),
        "{e}"
    );
    // wrong type
    let e = load(&base.replacen("AxisID=\"1\"", "AxisID=\"one\"", 1));
    assert!(
        e.issues().iter().any(
            |i| i.path.starts_with("Config/Robot[1]/Actuator[2]/@AxisID")
                && i.message.contains("not an integer")
        ),
        "{e}"
    );
    // bad board id
    let e = load(&base.replacen("BoardID=\"7\" Type", "BoardID=\"16\" Type", 1));
    assert!(
        e.issues().iter().any(
            |i| i.path.starts_with("Config/Robot[1]/Actuator[5]/@BoardID")
                && i.message.contains("board id")
        ),
        "{e}"
    );
    // a unit that does not fit the joint
    let e = load(&base.replacen("Unit=\"mm\"", "Unit=\"deg\"", 1));
    assert!(
        e.to_string().contains("does not fit a prismatic actuator"),
        "{e}"
    );
    // lines are named
    assert!(e.issues().iter().all(|i| i.path.contains("(line ")), "{e}");
    // syntax
    let e = load("<Config Version=\"5\"><Robot></Config>");
    assert!(matches!(e, FileError::Syntax { format: "XML", .. }), "{e}");
    // unknown version
    let e = load("<Config Version=\"3\"></Config>");
    assert!(e.to_string().contains("Versions 4 and 5"), "{e}");
}

#[test]
fn corrupted_arm_tool_kinematic_pid_system_console_files_name_the_field() {
    type Reader = fn(&str) -> Result<(), FileError>;
    let cases: [(&str, Reader, &str); 7] = [
        (
            "jhu-dVRK/PSM1-28007.json",
            |t| config::arm::ArmFile::from_str(t, "f").map(|_| ()),
            "generation",
        ),
        (
            "share/kinematic/PSM.json",
            |t| config::arm::KinematicFile::from_str(t, "f").map(|_| ()),
            "DH",
        ),
        (
            "share/tool/LARGE_NEEDLE_DRIVER_400006.json",
            |t| config::arm::ToolFile::from_str(t, "f").map(|_| ()),
            "coupling",
        ),
        (
            "share/tool/index.json",
            |t| config::arm::ToolIndex::from_str(t, "f").map(|_| ()),
            "instruments",
        ),
        (
            "share/pid/sawControllersPID-PSM.json",
            |t| config::arm::PidFile::from_str(t, "f").map(|_| ()),
            "pid",
        ),
        (
            "jhu-dVRK/system-PSM1.json",
            |t| config::system::SystemFile::from_str(t, "f").map(|_| ()),
            "$id",
        ),
        (
            "jhu-dVRK-2.3/console-PSM1.json",
            |t| config::system::ConsoleFile::from_str(t, "f").map(|_| ()),
            "arms",
        ),
    ];
    for (f, read, key) in cases {
        read(&text(f)).unwrap_or_else(|e| panic!("{f}: {e}"));
        // unknown key
        let e = read(&corrupt(f, |v| {
            v["zzz_unknown"] = serde_json::json!(1);
        }))
        .unwrap_err();
        assert!(has(&e, "zzz_unknown", "unknown key"), "{f}: {e}");
        // missing / wrong type of a required key
        let e = read(&corrupt(f, |v| {
            v[key] = serde_json::json!(true);
        }))
        .unwrap_err();
        assert!(
            e.issues().iter().any(|i| i.path.starts_with(key)),
            "{f}: {e}"
        );
    }
    // deeper: a DH joint's wrong type, a tool's coupling not square, a PID gain NaN
    let e = config::arm::KinematicFile::from_str(
        &corrupt("share/kinematic/PSM.json", |v| {
            v["DH"]["joints"][1]["alpha"] = serde_json::json!("x")
        }),
        "k",
    )
    .unwrap_err();
    assert!(has(&e, "DH.joints[1].alpha", "finite number"), "{e}");
    let e = config::arm::ToolFile::from_str(
        &corrupt("share/tool/LARGE_NEEDLE_DRIVER_400006.json", |v| {
            v["tooltip_offset"][0][0] = serde_json::json!(2.0)
        }),
        "t",
    )
    .unwrap_err();
    assert!(has(&e, "tooltip_offset", "rigid"), "{e}");
    let t = text("share/pid/sawControllersPID-PSM.json").replacen(
        "\"p_gain\": 6000.0",
        "\"p_gain\": NaN",
        1,
    );
    let e = config::arm::PidFile::from_str(&t, "p").unwrap_err();
    assert!(has(&e, "pid[2].p_gain", "finite"), "{e}");
    let e = config::arm::PidFile::from_str(&text("jhu-dVRK/PSM1-28007.json"), "p").unwrap_err();
    assert_eq!(e.to_string(), "p: this is a PSM arm file, not a PID file");
}

#[test]
fn check_reports_every_fixture() {
    let files = [
        PSM1_JSON,
        PSM1_XML,
        "jhu-dVRK/system-PSM1.json",
        "jhu-dVRK-2.3/console-PSM1.json",
        "other/sawRobotIO1394-MTML-22723.json",
        "other/sawRobotIO1394-PSM1-292409.json",
    ];
    let out: Vec<String> = files
        .iter()
        .map(|f| config::report::check_file(&fixture(f), &[]).to_string())
        .collect();
    assert!(
        out[0].contains("OK") && out[0].contains("usable as a PSM"),
        "{}",
        out[0]
    );
    assert!(out[2].contains("arm PSM1: usable as a PSM"), "{}", out[2]);
    assert!(out[3].contains("arm PSM1: usable as a PSM"), "{}", out[3]);
    assert!(out[4].contains("an MTM, not a PSM"), "{}", out[4]);
    assert!(out[5].contains("da Vinci Si"), "{}", out[5]);
    let shown = config::report::show_io(&IoConfig::from_file(fixture(PSM1_XML)).unwrap());
    assert!(shown.contains("actuator 6: board 7 axis 2"), "{shown}");
    assert!(matches!(
        config::load(fixture(PSM1_JSON)).unwrap(),
        Loaded::Io(_)
    ));
}
