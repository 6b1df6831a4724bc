//! The dVRK 2.4 `system-*.json` and the ≤ 2.3 `console-*.json`, and locating an arm's files
//! from them as the dVRK does: the IO file is `sawRobotIO1394-<name>-<serial>.json` (2.4) or
//! `.xml` (2.3) unless the arm names one (`IO_file` / `io`), the arm file `<name>-<serial>.json`
//! (unless `arm_file` / `arm`), the PID file `pid/sawControllersPID-PSM.json` (unless `PID_file`
//! / `pid`), each searched for in the system file's folder, then its parent, then the share
//! folders given, then the copies of sawIntuitiveResearchKit 2.4.0's `share/` files built into
//! this crate ([`builtin_share`], named as such wherever they are used).

use super::arm::ArmType;
use super::json::{self, Obj};
use super::{FileError, FileKind, Issues};
use serde::Serialize;
use std::path::{Path, PathBuf};

/// One arm of a system or console file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SystemArm {
    /// Name, e.g. `PSM1`.
    pub name: String,
    /// Type (`PSM`, `MTM`, …, as in the file).
    #[serde(rename = "type")]
    pub kind: String,
    /// Serial number.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub serial: Option<String>,
    /// IO port the arm is on (2.4 `IO`).
    #[serde(rename = "IO", skip_serializing_if = "Option::is_none")]
    pub io: Option<String>,
    /// Name of the arm in its IO file, if not `name` (2.4 `name_on_IO`).
    #[serde(rename = "name_on_IO", skip_serializing_if = "Option::is_none")]
    pub name_on_io: Option<String>,
    /// IO file named explicitly (2.4 `IO_file`, 2.3 `io`).
    #[serde(rename = "IO_file", skip_serializing_if = "Option::is_none")]
    pub io_file: Option<String>,
    /// Arm file named explicitly (2.4 `arm_file`, 2.3 `arm` / `kinematic`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub arm_file: Option<String>,
    /// PID file named explicitly (2.4 `PID_file`, 2.3 `pid`).
    #[serde(rename = "PID_file", skip_serializing_if = "Option::is_none")]
    pub pid_file: Option<String>,
    /// Simulated arm (`KINEMATIC`): no IO file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub simulation: Option<String>,
}

/// One IO port of a 2.4 system file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SystemIo {
    /// Name, e.g. `IO1`.
    pub name: String,
    /// Port, e.g. `fw`, `udp`, `udpfw`.
    pub port: String,
    /// Protocol, if given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub protocol: Option<String>,
    /// Period, s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub period: Option<f64>,
    /// Watchdog, s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub watchdog_timeout: Option<f64>,
}

/// A dVRK 2.4 system file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SystemFile {
    /// IO ports.
    #[serde(rename = "IOs")]
    pub ios: Vec<SystemIo>,
    /// Arms.
    pub arms: Vec<SystemArm>,
}

fn opt_str(o: &mut Obj<'_>, k: &str, is: &mut Issues) -> Option<Option<String>> {
    o.opt(k, is, json::string)
}

impl SystemFile {
    /// Reads a system file.
    ///
    /// # Errors
    /// [`FileError`] with every problem.
    pub fn from_str(text: &str, file: &str) -> Result<Self, FileError> {
        super::expect_kind(text, file, FileKind::System, |k| k == FileKind::System)?;
        let v = json::parse(text, file)?;
        let mut is = Issues::new();
        let r = (|| {
            let mut o = json::obj(&v, "", &mut is)?;
            let _ = o.req("$id", &mut is, |v, p, is| {
                json::one_of(v, p, is, &["dvrk-system.schema.json"])
            });
            let _ = o.req("$version", &mut is, json::string);
            let ios = o.opt("IOs", &mut is, |v, p, is| {
                json::array(v, p, is, |v, p, is| {
                    let mut i = json::obj(v, p, is)?;
                    let name = i.req("name", is, json::string);
                    let port = i.req("port", is, json::string);
                    let protocol = i.opt("protocol", is, |v, p, is| {
                        json::one_of(
                            v,
                            p,
                            is,
                            &[
                                "sequential-read-write",
                                "srw",
                                "sequential-read-broadcast-write",
                                "srbw",
                                "broadcast-query-read-write",
                                "bqrw",
                                "broadcast-read-write",
                                "brw",
                            ],
                        )
                        .and_then(|_| v.as_str().map(String::from))
                    });
                    let period = i.opt("period", is, json::num);
                    let wd = i.opt("watchdog_timeout", is, json::num);
                    let _ = i.opt("configuration_files", is, |v, p, is| {
                        json::array(v, p, is, json::string)
                    });
                    let _ = i.opt("close_all_relays", is, json::boolean);
                    i.finish(is);
                    Some(SystemIo {
                        name: name?,
                        port: port?,
                        protocol: protocol?,
                        period: period?,
                        watchdog_timeout: wd?,
                    })
                })
            });
            let arms = o.opt("arms", &mut is, |v, p, is| {
                json::array(v, p, is, |v, p, is| {
                    let mut a = json::obj(v, p, is)?;
                    let name = a.req("name", is, json::string);
                    let kind = a.req("type", is, json::string);
                    let serial = opt_str(&mut a, "serial", is);
                    let io = opt_str(&mut a, "IO", is);
                    let noi = opt_str(&mut a, "name_on_IO", is);
                    let iof = opt_str(&mut a, "IO_file", is);
                    let af = opt_str(&mut a, "arm_file", is);
                    let pf = opt_str(&mut a, "PID_file", is);
                    let sim = opt_str(&mut a, "simulation", is);
                    // not used here: where the arm is, how it is served
                    a.ignore(&[
                        "base_frame",
                        "period",
                        "component",
                        "interface",
                        "skip_ROS_bridge",
                    ]);
                    a.finish(is);
                    Some(SystemArm {
                        name: name?,
                        kind: kind?,
                        serial: serial?,
                        io: io?,
                        name_on_io: noi?,
                        io_file: iof?,
                        arm_file: af?,
                        pid_file: pf?,
                        simulation: sim?,
                    })
                })
            });
            o.ignore(&[
                "consoles",
                "settings",
                "ISI_focus_controller",
                "component_manager",
            ]);
            o.finish(&mut is);
            let sf = SystemFile {
                ios: ios?.unwrap_or_default(),
                arms: arms?.unwrap_or_default(),
            };
            for (i, a) in sf.arms.iter().enumerate() {
                if let Some(io) = &a.io {
                    if !sf.ios.iter().any(|x| &x.name == io) {
                        is.push(
                            format!("arms[{i}].IO"),
                            format!("{io:?} is not one of the IOs"),
                        );
                    }
                }
            }
            Some(sf)
        })();
        is.into_result(file, r)
    }
}

/// A dVRK ≤ 2.3 console file (kebab-case keys).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ConsoleFile {
    /// The `io` block's port, if given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub port: Option<String>,
    /// The `io` block's `firewire-protocol`, if given.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub firewire_protocol: Option<String>,
    /// Arms.
    pub arms: Vec<SystemArm>,
}

impl ConsoleFile {
    /// Reads a console file.
    ///
    /// # Errors
    /// [`FileError`] with every problem.
    pub fn from_str(text: &str, file: &str) -> Result<Self, FileError> {
        super::expect_kind(text, file, FileKind::Console, |k| k == FileKind::Console)?;
        let v = json::parse(text, file)?;
        let mut is = Issues::new();
        let r = (|| {
            let mut o = json::obj(&v, "", &mut is)?;
            let io = o.opt("io", &mut is, |v, p, is| {
                let mut i = json::obj(v, p, is)?;
                let port = opt_str(&mut i, "port", is);
                let fw = opt_str(&mut i, "firewire-protocol", is);
                let _ = i.opt("period", is, json::num);
                let _ = i.opt("watchdog-timeout", is, json::num);
                i.ignore(&[
                    "footpedals",
                    "physical-footpedals-required",
                    "configuration-files",
                    "close-all-relays",
                    "ethernet-protocol",
                ]);
                i.finish(is);
                Some((port?, fw?))
            });
            let arms = o.opt("arms", &mut is, |v, p, is| {
                json::array(v, p, is, |v, p, is| {
                    let mut a = json::obj(v, p, is)?;
                    let name = a.req("name", is, json::string);
                    let kind = a.req("type", is, json::string);
                    let serial = opt_str(&mut a, "serial", is);
                    let iof = opt_str(&mut a, "io", is);
                    let arm = opt_str(&mut a, "arm", is);
                    let kin = opt_str(&mut a, "kinematic", is);
                    let pf = opt_str(&mut a, "pid", is);
                    let sim = opt_str(&mut a, "simulation", is);
                    a.ignore(&[
                        "base-frame",
                        // the 2.4 spelling (port-utils/2.4.dict), in console files half-ported
                        "base_frame",
                        "period",
                        "component",
                        "interface",
                        "socket-server",
                        "remote-ip",
                        "port",
                        "io-gripper",
                        "skip-ros-bridge",
                        "system",
                    ]);
                    a.finish(is);
                    let arm = arm?;
                    Some(SystemArm {
                        name: name?,
                        kind: kind?,
                        serial: serial?,
                        io: None,
                        name_on_io: None,
                        io_file: iof?,
                        arm_file: arm.or(kin?),
                        pid_file: pf?,
                        simulation: sim?,
                    })
                })
            });
            o.ignore(&[
                "psm-teleops",
                // the spellings of port-utils/2.4.dict, in console files half-ported to 2.4
                "PSM-teleops",
                "teleop_PSMs",
                "teleop_ECMs",
                "ecm-teleop",
                "operator-present",
                "console-inputs",
                "endoscope-focus",
                "chatty",
                "component-manager",
                "audio-volume",
            ]);
            o.finish(&mut is);
            let (port, fw) = io?.unwrap_or((None, None));
            Some(ConsoleFile {
                port,
                firewire_protocol: fw,
                arms: arms?.unwrap_or_default(),
            })
        })();
        is.into_result(file, r)
    }
}

/// A file found by [`locate`]: on disk, or one of the built-in share copies.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Found {
    /// A file on disk.
    Disk(PathBuf),
    /// A built-in copy of a sawIntuitiveResearchKit 2.4.0 `share/` file (its relative path).
    Builtin(&'static str),
}

impl Found {
    /// The text and a name for messages.
    ///
    /// # Errors
    /// [`FileError::Read`].
    pub fn read(&self) -> Result<(String, String), FileError> {
        match self {
            Found::Disk(p) => super::read_text(p),
            Found::Builtin(rel) => Ok((
                builtin_share(rel).unwrap_or_default().to_string(),
                format!("built-in copy of sawIntuitiveResearchKit 2.4.0 share/{rel}"),
            )),
        }
    }
}

/// The copies of sawIntuitiveResearchKit 2.4.0 `share/` files built into this crate (byte for
/// byte; `dvrk-driver/config/dvrk/SOURCES.md` names their source).
pub fn builtin_share(rel: &str) -> Option<&'static str> {
    Some(match rel.trim_start_matches("./") {
        // dVRK 2.3 named it `psm.json`; its content is the same as 2.4.0's `PSM.json`
        "kinematic/PSM.json" | "kinematic/psm.json" => {
            include_str!("../../config/dvrk/share/kinematic/PSM.json")
        }
        "tool/LARGE_NEEDLE_DRIVER_400006.json" => {
            include_str!("../../config/dvrk/share/tool/LARGE_NEEDLE_DRIVER_400006.json")
        }
        "tool/index.json" => include_str!("../../config/dvrk/share/tool/index.json"),
        "pid/sawControllersPID-PSM.json" => {
            include_str!("../../config/dvrk/share/pid/sawControllersPID-PSM.json")
        }
        _ => return None,
    })
}

/// Finds `name` relative to each of `dirs` in turn, then among the built-in share copies.
///
/// # Errors
/// [`FileError::NotFound`] naming `referrer`, what was looked for and where.
pub fn locate(
    name: &str,
    what: &'static str,
    referrer: &str,
    dirs: &[PathBuf],
) -> Result<Found, FileError> {
    let p = Path::new(name);
    if p.is_absolute() {
        if p.is_file() {
            return Ok(Found::Disk(p.to_path_buf()));
        }
    } else {
        for d in dirs {
            let c = d.join(p);
            if c.is_file() {
                return Ok(Found::Disk(c));
            }
        }
    }
    if builtin_share(name).is_some() {
        return Ok(Found::Builtin(match name.trim_start_matches("./") {
            "kinematic/PSM.json" | "kinematic/psm.json" => "kinematic/PSM.json",
            "tool/LARGE_NEEDLE_DRIVER_400006.json" => "tool/LARGE_NEEDLE_DRIVER_400006.json",
            "tool/index.json" => "tool/index.json",
            _ => "pid/sawControllersPID-PSM.json",
        }));
    }
    let mut looked: Vec<String> = dirs.iter().map(|d| d.display().to_string()).collect();
    looked.push("the built-in share copies".into());
    Err(FileError::NotFound {
        file: referrer.into(),
        what,
        name: name.into(),
        looked,
    })
}

/// Where an arm's files are, by the dVRK's rules (see the module docs).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ArmFiles {
    /// Arm name.
    pub name: String,
    /// Name in the IO file.
    pub name_on_io: String,
    /// Kind from the `type`.
    pub arm_type: Option<ArmType>,
    /// The IO file.
    pub io: Found,
    /// The arm file.
    pub arm: Found,
    /// The PID file.
    pub pid: Found,
}

/// Locates the files of arm `name` of a system (2.4) or console (≤ 2.3) file at `path`;
/// `share` are more folders to search (the dVRK's `share/`).
///
/// # Errors
/// The file does not parse, has no arm `name`, the arm has no serial and names no files, or a
/// file is not found.
pub fn locate_arm(path: &Path, name: &str, share: &[PathBuf]) -> Result<ArmFiles, FileError> {
    let (text, file) = super::read_text(path)?;
    let (arms, ext) = match super::detect(&text) {
        FileKind::Console => (ConsoleFile::from_str(&text, &file)?.arms, "xml"),
        _ => (SystemFile::from_str(&text, &file)?.arms, "json"),
    };
    let Some(arm) = arms.iter().find(|a| a.name.eq_ignore_ascii_case(name)) else {
        return Err(FileError::Unsupported {
            file,
            reason: format!(
                "no arm named {name:?} (arms: {})",
                arms.iter()
                    .map(|a| a.name.as_str())
                    .collect::<Vec<_>>()
                    .join(", ")
            ),
        });
    };
    if arm.kind.to_ascii_uppercase().ends_with("_GENERIC") {
        // the dVRK's *_GENERIC arm types are provided by another component (ROS, a haptic
        // device's driver), not by IO boards
        return Err(FileError::Unsupported {
            file,
            reason: format!(
                "arm {name} is of type {}: provided by another component, not driven from an IO \
                 file",
                arm.kind
            ),
        });
    }
    if arm.simulation.is_some() {
        return Err(FileError::Unsupported {
            file,
            reason: format!("arm {name} is a simulated arm (no IO file)"),
        });
    }
    let mut dirs = Vec::new();
    let dir = path.parent().map(Path::to_path_buf).unwrap_or_default();
    dirs.push(if dir.as_os_str().is_empty() {
        PathBuf::from(".")
    } else {
        dir.clone()
    });
    if let Some(up) = dir.parent() {
        dirs.push(if up.as_os_str().is_empty() {
            PathBuf::from(".")
        } else {
            up.to_path_buf()
        });
    }
    dirs.extend(share.iter().cloned());
    let on_io = arm.name_on_io.clone().unwrap_or_else(|| arm.name.clone());
    let by_serial =
        |pattern: &dyn Fn(&str) -> String, given: &Option<String>, what| match (given, &arm.serial)
        {
            (Some(f), _) => Ok(f.clone()),
            (None, Some(s)) => Ok(pattern(s)),
            (None, None) => Err(FileError::Invalid {
                file: file.clone(),
                issues: Issues(vec![super::Issue {
                    path: format!("arms[{name}].serial"),
                    message: format!("missing: without a serial number the {what} cannot be found"),
                }]),
            }),
        };
    let io_name = by_serial(
        &|s| format!("sawRobotIO1394-{on_io}-{s}.{ext}"),
        &arm.io_file,
        "IO file",
    )?;
    let arm_name = by_serial(&|s| format!("{on_io}-{s}.json"), &arm.arm_file, "arm file")?;
    let arm_type = ArmType::from_name(&arm.kind).or_else(|| ArmType::from_name(&arm.name));
    let pid_name = arm.pid_file.clone().unwrap_or_else(|| {
        match arm_type {
            Some(ArmType::Mtm) => "pid/sawControllersPID-MTM.json",
            Some(ArmType::Ecm) => "pid/sawControllersPID-ECM.json",
            _ => "pid/sawControllersPID-PSM.json",
        }
        .to_string()
    });
    Ok(ArmFiles {
        name: arm.name.clone(),
        name_on_io: on_io,
        arm_type,
        io: locate(&io_name, "IO file", &file, &dirs)?,
        arm: locate(&arm_name, "arm file", &file, &dirs)?,
        pid: locate(&pid_name, "PID file", &file, &dirs)?,
    })
}
