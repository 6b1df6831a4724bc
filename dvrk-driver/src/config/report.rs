//! What `dvrk config check` and `dvrk config show` print: per file, whether it loads, what kind
//! it is, and whether this driver can drive what it describes (with the reason when not); per
//! actuator, the IO values in SI.

use super::arm::ArmType;
use super::build::psm_refusal;
use super::io::{IoConfig, IoFormat, JointType, LinearMap};
use super::{detect, load, FileError, FileKind, Loaded};
use crate::arm::config::ArmConfig;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// The outcome of checking one file.
#[derive(Debug, Clone, PartialEq)]
pub struct Check {
    /// The file.
    pub file: String,
    /// Its kind (by content).
    pub kind: FileKind,
    /// `Ok(summary)` when it loads, else the error.
    pub result: Result<String, FileError>,
    /// Notes: whether the driver can use it, files it names that were (not) found.
    pub notes: Vec<String>,
}

impl Check {
    /// Whether the file loaded.
    pub fn ok(&self) -> bool {
        self.result.is_ok()
    }
}

impl std::fmt::Display for Check {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match &self.result {
            Ok(s) => write!(f, "{}: OK: {} ({s})", self.file, self.kind)?,
            Err(e) => write!(f, "ERROR: {e}")?,
        }
        for n in &self.notes {
            write!(f, "\n  {n}")?;
        }
        Ok(())
    }
}

fn boards(r: &super::io::Robot) -> String {
    let mut ids: Vec<u8> = Vec::new();
    for a in &r.actuators {
        if !ids.contains(&a.board_id) {
            ids.push(a.board_id);
        }
    }
    ids.iter()
        .map(|b| b.to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

fn io_summary(io: &IoConfig) -> String {
    let fmt = match io.format {
        IoFormat::Json(v) => format!("JSON v{v}"),
        IoFormat::Xml(v) => format!("XML Config Version {v}"),
    };
    let robots: Vec<String> = io
        .robots
        .iter()
        .map(|r| {
            format!(
                "{}{} on {:?} boards {} with {} actuators",
                r.name,
                r.serial_number
                    .as_ref()
                    .map(|s| format!(" s/n {s}"))
                    .unwrap_or_default(),
                r.hardware_version,
                boards(r),
                r.actuators.len()
            )
        })
        .collect();
    format!(
        "{fmt}; {}{}",
        if robots.is_empty() {
            "no robots".to_string()
        } else {
            robots.join("; ")
        },
        if io.digital_inputs.is_empty() {
            String::new()
        } else {
            format!("; {} digital inputs", io.digital_inputs.len())
        }
    )
}

/// Checks one file: loads it by its kind and says whether this driver can use it.
/// `share` are dVRK `share/` folders for files that name others.
pub fn check_file(path: &Path, share: &[PathBuf]) -> Check {
    let file = path.display().to_string();
    let kind = std::fs::read_to_string(path)
        .map(|t| detect(&t))
        .unwrap_or(FileKind::Unknown);
    let mut notes = Vec::new();
    let result = load(path).map(|l| match &l {
        Loaded::Io(io) => {
            for r in &io.robots {
                match psm_refusal(io, Some(&r.name)) {
                    Ok(_) => match ArmConfig::from_io_file(path, Some(&r.name)) {
                        Ok(c) => notes.push(format!(
                            "{}: usable as a PSM (boards {}); kinematic, tool and PID from {}",
                            r.name,
                            c.boards
                                .iter()
                                .map(|b| b.id.to_string())
                                .collect::<Vec<_>>()
                                .join(", "),
                            "the built-in share copies unless a system file names them"
                        )),
                        Err(e) => notes.push(format!("{}: not usable as a PSM: {e}", r.name)),
                    },
                    Err(reason) => {
                        notes.push(format!("{}: not usable by this driver: {reason}", r.name))
                    }
                }
            }
            io_summary(io)
        }
        Loaded::Arm(a) => {
            if a.arm_type != ArmType::Psm {
                notes.push(format!(
                    "not usable by this driver: {}, not a PSM",
                    a.arm_type.article()
                ));
            }
            format!(
                "kinematic {:?}, generation {:?}{}",
                a.kinematic,
                a.generation,
                if a.arm_type == ArmType::Psm {
                    format!(
                        ", tool detection {}",
                        serde_json::to_value(a.tool_detection)
                            .ok()
                            .and_then(|v| v.as_str().map(String::from))
                            .unwrap_or_default()
                    )
                } else {
                    String::new()
                }
            )
        }
        Loaded::Kinematic(k) => format!(
            "{} DH joints, {:?} convention",
            k.dh.joints.len(),
            k.dh.convention
        ),
        Loaded::Tool(t) => format!(
            "{} DH joints, jaw {}, tool-tip offset {}, {}×{} coupling",
            t.dh.joints.len(),
            if t.jaw.is_some() { "yes" } else { "no" },
            if t.tooltip_offset.is_some() {
                "given"
            } else {
                "none"
            },
            t.coupling.len(),
            t.coupling.len()
        ),
        Loaded::ToolIndex(i) => format!("{} instruments", i.instruments.len()),
        Loaded::Pid(p) => format!("{} joints", p.pid.len()),
        Loaded::System(s) => {
            arm_notes(
                path,
                s.arms.iter().map(|a| (&a.name, &a.kind)),
                share,
                &mut notes,
            );
            format!(
                "IOs {}; arms {}",
                if s.ios.is_empty() {
                    "none (simulated or remote arms only)".to_string()
                } else {
                    s.ios
                        .iter()
                        .map(|i| format!("{} ({})", i.name, i.port))
                        .collect::<Vec<_>>()
                        .join(", ")
                },
                s.arms
                    .iter()
                    .map(|a| a.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
        Loaded::Console(c) => {
            arm_notes(
                path,
                c.arms.iter().map(|a| (&a.name, &a.kind)),
                share,
                &mut notes,
            );
            format!(
                "arms {}",
                c.arms
                    .iter()
                    .map(|a| a.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            )
        }
    });
    Check {
        file,
        kind,
        result,
        notes,
    }
}

fn arm_notes<'a>(
    path: &Path,
    arms: impl Iterator<Item = (&'a String, &'a String)>,
    share: &[PathBuf],
    notes: &mut Vec<String>,
) {
    for (name, kind) in arms {
        if ArmType::from_name(kind) != Some(ArmType::Psm) {
            notes.push(format!(
                "arm {name}: not usable by this driver: type {kind}, not a PSM"
            ));
            continue;
        }
        match ArmConfig::from_system_file(path, name, share, None) {
            Ok(c) => notes.push(format!(
                "arm {name}: usable as a PSM; files: {}",
                c.sources_line()
            )),
            Err(e) => notes.push(format!("arm {name}: {e}")),
        }
    }
}

fn lin(m: &LinearMap, unit_in: &str, unit_out: &str) -> String {
    format!(
        "{:+.9e} {unit_out}/{unit_in} · x {:+.9} {unit_out}",
        m.scale, m.offset
    )
}

/// The IO model per actuator in SI, as text.
pub fn show_io(io: &IoConfig) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "{}", io_summary(io));
    for r in &io.robots {
        let _ = writeln!(
            s,
            "robot {}{} ({:?}{})",
            r.name,
            r.serial_number
                .as_ref()
                .map(|x| format!(" s/n {x}"))
                .unwrap_or_default(),
            r.hardware_version,
            if r.only_io { ", IO only" } else { "" }
        );
        for (i, a) in r.actuators.iter().enumerate() {
            let pos = if a.joint_type == JointType::Revolute {
                "rad"
            } else {
                "m"
            };
            let _ = writeln!(
                s,
                "  actuator {i}: board {} axis {}, {:?}",
                a.board_id, a.axis_id, a.joint_type
            );
            let d = &a.drive;
            let _ = writeln!(
                s,
                "    drive.current_to_bits      {}",
                lin(&d.current_to_bits, "A", "bits")
            );
            let _ = writeln!(
                s,
                "    drive.bits_to_current      {}",
                lin(&d.bits_to_current, "bits", "A")
            );
            let _ = writeln!(
                s,
                "    drive.effort_to_current    {:.10} A/{}",
                d.effort_to_current.scale,
                if a.joint_type == JointType::Revolute {
                    "(N·m)"
                } else {
                    "N"
                }
            );
            let _ = writeln!(
                s,
                "    drive.maximum_current      {:.4} A",
                d.maximum_current
            );
            let _ = writeln!(
                s,
                "    encoder.bits_to_position   {}",
                lin(&a.encoder.bits_to_position, "bit", pos)
            );
            if let Some(l) = a.encoder.position_limits_soft {
                let _ = writeln!(
                    s,
                    "    encoder.position_limits_soft [{:.9}, {:.9}] {pos}",
                    l.lower, l.upper
                );
            }
            if let Some(p) = &a.potentiometer {
                let _ = writeln!(
                    s,
                    "    potentiometer.bits_to_voltage     {}",
                    lin(&p.bits_to_voltage, "bit", "V")
                );
                let _ = writeln!(
                    s,
                    "    potentiometer.voltage_to_position {}",
                    lin(&p.voltage_to_position, "V", pos)
                );
            }
            if let Some(t) = r.potentiometers.as_ref().and_then(|p| p.tolerances.get(i)) {
                if t.distance == 0.0 {
                    let _ = writeln!(s, "    pot/encoder check          disabled (distance 0)");
                } else {
                    let _ = writeln!(
                        s,
                        "    pot/encoder check          |pot − encoder| > {:.6} {pos} for {:.3} s cuts power",
                        t.distance, t.latency
                    );
                }
            }
        }
        if let Some(p) = &r.potentiometers {
            let _ = writeln!(
                s,
                "  potentiometers: {:?}{}",
                p.potentiometers_type,
                p.lookup_table_file
                    .as_ref()
                    .map(|f| format!(", lookup table {f}"))
                    .unwrap_or_default()
            );
        }
    }
    s
}
