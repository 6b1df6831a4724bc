//! Other labs' real dVRK files (`dvrk-driver/config/dvrk/labs/`, copied byte for byte; its
//! SOURCES.md gives each file's repository, path and commit, and the outcome expected of it):
//! IO files of other serial numbers, boards and hardware (PSM1/2/3 on QLA1 and DQLA boards, Si
//! arms on dRA1, MTMs, ECMs, SUJs), XML Config Versions 2 to 5, JSON v6, arm files of dVRK 2.0 to
//! 2.4, console files of 2.0 to 2.3, system files of 2.4, every tool file of sawIntuitiveResearchKit
//! 2.4.0's `share/tool` and some of 2.3.0's, kinematic and PID files, and files of other kinds.
//!
//! Each file must come out as SOURCES.md says: loaded (and, for what a PSM is built from, built
//! into a PSM with the real PSM1 28007 IO file, or refused with the reason), or refused with its
//! reason. A few files' values are compared with what this test reads from them on its own.

use dvrk_driver::arm::config::{ArmConfig, ConfigError};
use dvrk_driver::config::arm::{KinematicFile, PidFile, ToolFile};
use dvrk_driver::config::build::{psm_refusal, DvrkSources};
use dvrk_driver::config::io::IoConfig;
use dvrk_driver::config::{self, FileError, Loaded};
use std::path::{Path, PathBuf};

mod v6;
mod xml;
use v6::close;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("config/dvrk")
}

fn labs() -> PathBuf {
    root().join("labs")
}

/// `(file, outcome)` of each row of `labs/SOURCES.md`'s table.
fn expected() -> Vec<(String, String)> {
    let t = std::fs::read_to_string(labs().join("SOURCES.md")).unwrap();
    t.lines()
        .filter(|l| l.starts_with("| `"))
        .map(|l| {
            let cells: Vec<&str> = l.trim_matches('|').split(" | ").map(str::trim).collect();
            assert_eq!(cells.len(), 5, "row {l}");
            (cells[0].trim_matches('`').to_string(), cells[4].to_string())
        })
        .collect()
}

/// An error in a few words, without the file's name: the reason of a refusal up to the problems
/// it lists, the first problem of an invalid file (and how many more), the kind of a syntax error.
fn short(e: &FileError) -> String {
    match e {
        FileError::Unsupported { reason, .. } => reason
            .split(" (this reader also found")
            .next()
            .unwrap()
            .to_string(),
        FileError::Invalid { issues, .. } => {
            let n = issues.0.len();
            let first = issues.0[0].to_string();
            // an XML path's `(line N)` stays: it is where the user looks
            if n > 1 {
                format!("{first} (+{} more)", n - 1)
            } else {
                first
            }
        }
        FileError::Syntax { format, .. } => format!("not valid {format}"),
        FileError::WrongKind { found, .. } => format!("this is {found}"),
        FileError::NotFound { what, name, .. } => format!("cannot find {what} {name:?}"),
        FileError::Read { reason, .. } => format!("cannot read: {reason}"),
    }
}

fn short_cfg(e: &ConfigError) -> String {
    match e {
        ConfigError::File(f) => short(f),
        other => other.to_string(),
    }
}

fn psm_or(r: Result<ArmConfig, ConfigError>) -> String {
    match r {
        Ok(_) => "a PSM".into(),
        Err(e) => short_cfg(&e),
    }
}

/// The real PSM1 28007 IO file the tool, kinematic and PID files are tried with.
fn psm1() -> IoConfig {
    IoConfig::from_file(root().join("jhu-dVRK/sawRobotIO1394-PSM1-28007.json")).unwrap()
}

fn with_psm1(
    f: impl FnOnce(DvrkSources<'_>) -> Result<ArmConfig, ConfigError>,
) -> Result<ArmConfig, ConfigError> {
    let io = psm1();
    f(DvrkSources {
        io: (&io, "psm1"),
        robot: None,
        arm: None,
        kinematic: None,
        tool: None,
        pid: None,
    })
}

/// What this driver makes of one file, in one line.
fn outcome(path: &Path) -> String {
    let loaded = match config::load(path) {
        Ok(l) => l,
        Err(e) => return format!("refused: {}", short(&e)),
    };
    match loaded {
        Loaded::Io(io) => {
            let robots: Vec<String> = io
                .robots
                .iter()
                .map(|r| {
                    let what = match psm_refusal(&io, Some(&r.name)) {
                        Ok(_) => psm_or(ArmConfig::from_io_file(path, Some(&r.name))),
                        Err(reason) => reason,
                    };
                    format!("{}: {what}", r.name)
                })
                .collect();
            if robots.is_empty() {
                format!(
                    "IO file; no robots ({} digital inputs, {} outputs)",
                    io.digital_inputs.len(),
                    io.digital_outputs.len()
                )
            } else {
                format!("IO file; {}", robots.join("; "))
            }
        }
        Loaded::Arm(a) => format!("{} arm file", a.arm_type.article()),
        Loaded::Kinematic(k) => format!(
            "kinematic file; with PSM1 28007: {}",
            psm_or(with_psm1(|s| ArmConfig::from_dvrk(DvrkSources {
                kinematic: Some((&k, "k")),
                ..s
            })))
        ),
        Loaded::Tool(t) => format!(
            "tool file; with PSM1 28007: {}",
            psm_or(with_psm1(|s| ArmConfig::from_dvrk(DvrkSources {
                tool: Some((&t, "t")),
                ..s
            })))
        ),
        Loaded::ToolIndex(i) => format!("tool index of {} instruments", i.instruments.len()),
        Loaded::Pid(p) => {
            let applied = with_psm1(|s| {
                let mut c = ArmConfig::from_dvrk(s)?;
                c.apply_pid_file(&p, "p")?;
                Ok(c)
            });
            format!(
                "PID file; applied to PSM1 28007: {}",
                match applied {
                    Ok(_) => "yes".into(),
                    Err(e) => short_cfg(&e),
                }
            )
        }
        Loaded::System(s) => arms_outcome(
            "system file",
            path,
            s.arms.iter().map(|a| (&a.name, &a.kind)),
        ),
        Loaded::Console(c) => arms_outcome(
            "console file",
            path,
            c.arms.iter().map(|a| (&a.name, &a.kind)),
        ),
    }
}

/// Each PSM of a system or console file built (or its refusal); the other arms by their type.
fn arms_outcome<'a>(
    what: &str,
    path: &Path,
    arms: impl Iterator<Item = (&'a String, &'a String)>,
) -> String {
    let mut out = what.to_string();
    let mut others = Vec::new();
    for (name, kind) in arms {
        if config::arm::ArmType::from_name(name) != Some(config::arm::ArmType::Psm) {
            others.push(format!("{name} ({kind})"));
            continue;
        }
        out += &format!(
            "; {name}: {}",
            psm_or(ArmConfig::from_system_file(path, name, &[], None))
        );
    }
    if !others.is_empty() {
        out += &format!("; not PSMs: {}", others.join(", "));
    }
    out
}

#[test]
fn every_lab_file_comes_out_as_its_sources_line_says() {
    let rows = expected();
    assert!(rows.len() >= 30, "{} rows", rows.len());
    // every file of the folder has a row, and every row a file
    let mut on_disk = Vec::new();
    let mut stack = vec![labs()];
    while let Some(d) = stack.pop() {
        for e in std::fs::read_dir(&d).unwrap() {
            let p = e.unwrap().path();
            if p.is_dir() {
                stack.push(p);
            } else if p.file_name().unwrap() != "SOURCES.md" {
                on_disk.push(p.strip_prefix(labs()).unwrap().display().to_string());
            }
        }
    }
    let listed: Vec<&String> = rows.iter().map(|(f, _)| f).collect();
    let unlisted: Vec<&String> = on_disk.iter().filter(|f| !listed.contains(f)).collect();
    let missing: Vec<&&String> = listed.iter().filter(|f| !on_disk.contains(f)).collect();
    let mut twice = listed.clone();
    twice.sort();
    twice.dedup();
    assert!(
        unlisted.is_empty() && missing.is_empty() && twice.len() == listed.len(),
        "labs/SOURCES.md: files without a row {unlisted:?}, rows without a file {missing:?}, \
         {} rows twice",
        listed.len() - twice.len()
    );

    let mut wrong = Vec::new();
    for (f, want) in &rows {
        let got = outcome(&labs().join(f));
        if &got != want {
            wrong.push(format!("{f}\n   expected: {want}\n   got:      {got}"));
        }
    }
    assert!(
        wrong.is_empty(),
        "{} of {} files:\n{}",
        wrong.len(),
        rows.len(),
        wrong.join("\n")
    );
}

/// JSON v6 files of other arms and boards (PSM1 49695, PSM2 32204 on boards 8/9, PSM3 28613 on
/// boards 10/11), read here with serde_json on their own.
#[test]
fn other_psms_json_v6_values_equal_the_file() {
    for f in [
        "dvrk_config_jhu-2.4.0/jhu-daVinci/sawRobotIO1394-PSM1-49695.json",
        "dvrk_config_jhu-2.4.0/jhu-daVinci/sawRobotIO1394-PSM2-32204.json",
        "dvrk_config_jhu-2.4.0/jhu-daVinci/sawRobotIO1394-PSM3-28613.json",
    ] {
        let p = labs().join(f);
        let raw: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(&p).unwrap()).unwrap();
        let io = IoConfig::from_file(&p).unwrap();
        let r = &raw["robots"][0];
        let m = &io.robots[0];
        assert_eq!(m.name, r["name"].as_str().unwrap(), "{f}");
        let acts = r["actuators"].as_array().unwrap();
        v6::assert_actuators_match(f, &m.actuators, acts);
        // the arm built from it drives these boards
        let c = ArmConfig::from_io_file(&p, None).unwrap();
        let mut boards: Vec<u64> = acts
            .iter()
            .map(|a| a["board_id"].as_u64().unwrap())
            .collect();
        boards.dedup();
        let got: Vec<u64> = c.boards.iter().map(|b| b.id as u64).collect();
        assert_eq!(got, boards, "{f}");
    }
}

/// XML IO files of other labs (Config Version 4 with pre-2017 encoder elements, Version 4 on
/// boards 10/11, Version 5 on one DQLA board), read here with roxmltree and converted to SI here.
#[test]
fn other_labs_xml_values_are_converted_to_si() {
    for f in [
        "sawIntuitiveResearchKit-2.1.0/share/bgu-dvrk/sawRobotIO1394-PSM2-28060.xml",
        "dvrk_config_ucl-b091e48/ucl-CBH-dVRK/sawRobotIO1394-PSM3-25389.xml",
        "dvrk_config_vu-54bb776/vu-maple-dVRK/sawRobotIO1394-PSM1-26611.xml",
        "dvrk_config_jhu-2.3.0/jhu-daVinci/sawRobotIO1394-PSM3-28613.xml",
    ] {
        let p = labs().join(f);
        let t = std::fs::read_to_string(&p).unwrap();
        let io = IoConfig::from_file(&p).unwrap();
        xml::assert_actuators_match(f, &t, &io);
    }
}

/// A tool file of another instrument (Mega Needle Driver 400194) gives the arm its tool-tip
/// offset and jaw limits, read here on their own.
#[test]
fn another_tool_file_gives_its_tool_tip_and_jaw() {
    let f = labs().join("sawIntuitiveResearchKit-2.4.0/share/tool/MEGA_NEEDLE_DRIVER_400194.json");
    let t = std::fs::read_to_string(&f).unwrap();
    let raw: serde_json::Value =
        jsonc_parser::parse_to_serde_value(&t, &Default::default()).unwrap();
    let tool = ToolFile::from_str(&t, "mega").unwrap();
    let c = with_psm1(|s| {
        ArmConfig::from_dvrk(DvrkSources {
            tool: Some((&tool, "mega")),
            ..s
        })
    })
    .unwrap();
    let tip = &raw["tooltip_offset"];
    let iso = c.kinematics.tool_tip_offset;
    for (i, want) in [&tip[0][3], &tip[1][3], &tip[2][3]].into_iter().enumerate() {
        assert!(
            close(iso.translation.vector[i], want.as_f64().unwrap()),
            "tip {i}"
        );
    }
    let (lo, hi) = c.kinematics.jaw_limits;
    assert!(close(lo, raw["jaw"]["qmin"].as_f64().unwrap()));
    assert!(close(hi, raw["jaw"]["qmax"].as_f64().unwrap()));
    assert!(c
        .sources
        .iter()
        .any(|s| s.what == "tool" && s.from == "mega" && !s.fallback));
}

/// A PID file applied: the file's gains are the dVRK's actuator (disk) gains; the arm's joint
/// gains are the diagonal of `C⁻ᵀ·K·C⁻¹`, computed here from the tool file's coupling read on
/// its own; sawControllersPID's per-cycle integral becomes a per-second one; the arm names the
/// file.
#[test]
fn a_pid_file_applied_gives_the_arm_its_gains() {
    let f = labs().join("sawIntuitiveResearchKit-2.4.0/share/pid/sawControllersPID-PSM-Si.json");
    let t = std::fs::read_to_string(&f).unwrap();
    let jsonc = |t: &str| -> serde_json::Value {
        jsonc_parser::parse_to_serde_value(t, &Default::default()).unwrap()
    };
    let raw = jsonc(&t);
    let mut pid = PidFile::from_str(&t, "pid-si").unwrap();
    let mut c = with_psm1(ArmConfig::from_dvrk).unwrap();
    assert!(c
        .sources
        .iter()
        .any(|s| s.what == "PID gains" && s.from.starts_with("this driver's gains")));
    // the Si file asks for a disturbance observer: refused by name
    let e = c.clone().apply_pid_file(&pid, "pid-si").unwrap_err();
    assert!(
        e.to_string().contains("pid[0].use_disturbance_observer"),
        "{e}"
    );
    for p in &mut pid.pid {
        p.use_disturbance_observer = None;
        p.i_gain = 2.0;
        p.i_limit = 0.5;
    }
    c.apply_pid_file(&pid, "pid-si").unwrap();
    // the arm's coupling: identity on yaw, pitch, insertion; the default tool's (the Large
    // Needle Driver's) ActuatorToJointPosition on the rest
    let tool = jsonc(
        &std::fs::read_to_string(root().join("share/tool/LARGE_NEEDLE_DRIVER_400006.json"))
            .unwrap(),
    );
    let a2j = &tool["coupling"]["ActuatorToJointPosition"];
    let cm = nalgebra::DMatrix::<f64>::from_fn(7, 7, |r, k| match (r, k) {
        (r, k) if r < 3 || k < 3 => f64::from(u8::from(r == k)),
        (r, k) => a2j[r - 3][k - 3].as_f64().unwrap(),
    });
    let ci = cm.try_inverse().unwrap();
    let joint = |j: usize, key: &str| -> f64 {
        (0..7)
            .map(|k| ci[(k, j)].powi(2) * raw["pid"][k][key].as_f64().unwrap())
            .sum()
    };
    let period = c.timing.period;
    for (j, g) in c.pid.iter().enumerate() {
        assert!(close(g.kp, joint(j, "p_gain")), "joint {j}: kp {}", g.kp);
        assert!(close(g.kd, joint(j, "d_gain")), "joint {j}: kd {}", g.kd);
        let i_sum: f64 = (0..7).map(|k| ci[(k, j)].powi(2) * 2.0).sum();
        assert!(close(g.ki, i_sum / period), "joint {j}");
        assert!(g.max_output.is_none(), "the file gives pid_max_output -1");
    }
    // yaw, pitch, insertion: the file's own gains
    for j in 0..3 {
        assert_eq!(c.pid[j].kp, raw["pid"][j]["p_gain"].as_f64().unwrap());
        assert!(close(c.pid[j].integral_limit, 2.0 * 0.5));
    }
    assert!(c
        .sources
        .iter()
        .any(|s| s.what == "PID gains" && s.from == "pid-si"));
}

/// A real file, changed: parsed here (comments dropped), `f` applied, written back as JSON.
fn corrupt(rel: &str, f: impl FnOnce(&mut serde_json::Value)) -> String {
    let t = std::fs::read_to_string(labs().join(rel)).unwrap();
    let mut v: serde_json::Value =
        jsonc_parser::parse_to_serde_value(&t, &Default::default()).unwrap();
    f(&mut v);
    serde_json::to_string_pretty(&v).unwrap()
}

fn issues_of(e: &FileError) -> Vec<String> {
    e.issues().iter().map(|i| i.to_string()).collect()
}

/// The checks added for other labs' files name the field in the user's file.
#[test]
fn corrupted_lab_files_name_the_field() {
    let pid = "sawIntuitiveResearchKit-2.4.0/share/pid/sawControllersPID-PSM.json";
    let t = corrupt(pid, |v| {
        v["pid"][0]["i_forget_rate"] = 2.0.into();
        v["pid"][3]["v_low_pass_cutoff"] = 0.0.into();
        v["pid"][2]["i_limit"] = (-1.0).into();
    });
    let e = PidFile::from_str(&t, "pid").unwrap_err();
    let is = issues_of(&e);
    assert!(
        is.contains(&"pid[0].i_forget_rate: must be in [0, 1]".to_string()),
        "{is:?}"
    );
    assert!(
        is.contains(&"pid[3].v_low_pass_cutoff: must be in ]0, 1]".to_string()),
        "{is:?}"
    );
    assert!(
        is.contains(&"pid[2].i_limit: must be ≥ 0".to_string()),
        "{is:?}"
    );
    assert_eq!(is.len(), 3, "{is:?}");

    // a PID file this driver reads but whose law it does not have: refused when applied
    let t = corrupt(pid, |v| {
        v["pid"][4]["p_deadband"] = 0.001.into();
        v["pid"][4]["p_deadband_outer"] = 0.002.into();
    });
    let p = PidFile::from_str(&t, "pid").unwrap();
    let e = with_psm1(ArmConfig::from_dvrk)
        .unwrap()
        .apply_pid_file(&p, "pid")
        .unwrap_err();
    assert!(
        e.to_string()
            .contains("pid[4].p_deadband_outer: a soft dead band: not supported"),
        "{e}"
    );

    // a kinematic file with both spellings of its links
    let kin = "sawIntuitiveResearchKit-2.4.0/share/kinematic/PSM.json";
    let t = corrupt(kin, |v| {
        let j = v["DH"]["joints"].clone();
        v["DH"]["links"] = j;
    });
    let e = KinematicFile::from_str(&t, "kin").unwrap_err();
    assert_eq!(
        issues_of(&e),
        ["DH.links: both `joints` and `links`: give one"],
        "{e}"
    );
    // without limits it loads (as cisst reads it) but does not make a PSM
    let t = corrupt(kin, |v| {
        v["DH"]["joints"][1].as_object_mut().unwrap().remove("qmax");
    });
    let k = KinematicFile::from_str(&t, "kin").unwrap();
    let e = with_psm1(|s| {
        ArmConfig::from_dvrk(DvrkSources {
            kinematic: Some((&k, "kin")),
            ..s
        })
    })
    .unwrap_err();
    assert!(
        e.to_string()
            .contains("DH.joints[1].qmax: missing: a PSM's joints need their limits"),
        "{e}"
    );

    // an ECM's IO file with a typo: refused for being an ECM, the typo listed after
    let ecm = "dvrk_config_jhu-2.4.0/jhu-daVinci-Si/sawRobotIO1394-ECM-438610.json";
    let t = corrupt(ecm, |v| {
        v["robots"][0]["actuators"][1]["drive"]["maximum_currrent"] = 1.0.into();
    });
    match IoConfig::from_json_str(&t, "ecm") {
        Err(FileError::Unsupported { reason, .. }) => {
            assert!(reason.starts_with("ECM: an ECM, not a PSM"), "{reason}");
            assert!(
                reason.contains("robots[0].actuators[1].drive.maximum_currrent: unknown key"),
                "{reason}"
            );
        }
        other => panic!("{other:?}"),
    }
    // the same typo in a PSM's file is the error itself
    let psm = "dvrk_config_jhu-2.4.0/jhu-daVinci/sawRobotIO1394-PSM3-28613.json";
    let t = corrupt(psm, |v| {
        v["robots"][0]["actuators"][1]["drive"]["maximum_currrent"] = 1.0.into();
    });
    let e = IoConfig::from_json_str(&t, "psm3").unwrap_err();
    assert_eq!(
        issues_of(&e),
        ["robots[0].actuators[1].drive.maximum_currrent: unknown key"]
    );
}
