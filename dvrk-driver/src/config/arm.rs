//! The other files an arm needs (sawIntuitiveResearchKit 2.x): the arm file (`PSM1-28007.json`:
//! kinematic file, generation, tool detection), kinematic DH files (`share/kinematic/*.json`),
//! tool files (`share/tool/*.json`: DH of the tool joints, jaw, `tooltip_offset`, coupling,
//! engage positions) with the tool index (`share/tool/index.json`), and PID files
//! (`share/pid/sawControllersPID-*.json`).
//!
//! DH files use the modified (Craig) convention, as `robManipulator` reads `"convention":
//! "modified"`: link *i* is `RotX(alpha) · TransX(A) · RotZ(theta) · TransZ(D)`, the joint value
//! plus `offset` added to `theta` (revolute) or `D` (prismatic). Values are SI as in the files.

use super::json::{self, Obj};
use super::{FileError, FileKind, Issues};
use serde::Serialize;
use serde_json::Value;
use std::path::Path;

/// The arm kind an arm file's `$id` names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum ArmType {
    /// Patient side manipulator.
    Psm,
    /// Master tool manipulator.
    Mtm,
    /// Endoscope camera manipulator.
    Ecm,
}

impl ArmType {
    /// "a PSM", "an MTM", "an ECM".
    pub fn article(self) -> &'static str {
        match self {
            ArmType::Psm => "a PSM",
            ArmType::Mtm => "an MTM",
            ArmType::Ecm => "an ECM",
        }
    }
    /// From an arm name (`PSM1`, `MTML`, `ECM`).
    pub fn from_name(name: &str) -> Option<Self> {
        let n = name.to_ascii_uppercase();
        if n.starts_with("PSM") {
            Some(ArmType::Psm)
        } else if n.starts_with("MTM") {
            Some(ArmType::Mtm)
        } else if n.starts_with("ECM") {
            Some(ArmType::Ecm)
        } else {
            None
        }
    }
}

/// Hardware generation.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum Generation {
    /// The first da Vinci (the dVRK's QLA arms).
    Classic,
    /// da Vinci Si.
    Si,
}

/// How the tool is found.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum ToolDetection {
    /// From the tool's Dallas chip.
    Automatic,
    /// Chosen by the user.
    Manual,
    /// The arm file's `tool`.
    Fixed,
}

/// An arm file (`dvrk-psm/mtm/ecm.schema.json` v1).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ArmFile {
    /// Kind from `$id`.
    pub arm_type: ArmType,
    /// Kinematic file, relative to the dVRK's search path (`kinematic/PSM.json`).
    pub kinematic: String,
    /// Generation.
    pub generation: Generation,
    /// Tool detection (PSM; the dVRK's default is AUTOMATIC).
    pub tool_detection: ToolDetection,
    /// The tool of `FIXED` detection.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tool: Option<String>,
    /// A custom tool index file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub custom_tool_index: Option<String>,
    /// Mounting pitch, rad (Si PSMs on the SUJ).
    pub mounting_pitch: f64,
    /// Keys this driver reads but does not use, as given (MTM gravity compensation, …).
    #[serde(skip_serializing_if = "serde_json::Map::is_empty")]
    pub unused: serde_json::Map<String, Value>,
}

fn read_json(
    text: &str,
    file: &str,
    kind: FileKind,
    same: impl Fn(FileKind) -> bool,
) -> Result<Value, FileError> {
    super::expect_kind(text, file, kind, same)?;
    json::parse(text, file)
}

fn schema_header(o: &mut Obj<'_>, is: &mut Issues, ids: &[&str]) {
    let _ = o.req("$id", is, |v, p, is| json::one_of(v, p, is, ids));
    let _ = o.req("$version", is, |v, p, is| {
        let s = json::string(v, p, is)?;
        (s == "1").then_some(()).or_else(|| {
            is.push(p, format!("version {s:?}; this reader knows version \"1\""));
            None
        })
    });
}

impl ArmFile {
    /// Reads an arm file.
    ///
    /// # Errors
    /// [`FileError`] with every problem.
    pub fn from_str(text: &str, file: &str) -> Result<Self, FileError> {
        let v = read_json(text, file, FileKind::Arm(ArmType::Psm), |k| {
            matches!(k, FileKind::Arm(_))
        })?;
        let mut is = Issues::new();
        let r = (|| {
            let mut o = json::obj(&v, "", &mut is)?;
            // dVRK ≤ 2.3 arm files have kebab-case keys (`tool-detection`), 2.4's snake_case
            // (`tool_detection`, port-utils/2.4.dict); neither dVRK checks `$id`, so the
            // spelling is told by the keys
            let v23 = v
                .as_object()
                .is_some_and(|o| o.keys().any(|k| !k.starts_with('$') && k.contains('-')));
            let id = o.get("$id").and_then(Value::as_str).unwrap_or("");
            let kin_name = v
                .get("kinematic")
                .and_then(Value::as_str)
                .unwrap_or("")
                .to_ascii_lowercase();
            let arm_type = match id {
                "dvrk-mtm.schema.json" => ArmType::Mtm,
                "dvrk-ecm.schema.json" => ArmType::Ecm,
                "" if kin_name.contains("mtm") => ArmType::Mtm,
                "" if kin_name.contains("ecm") => ArmType::Ecm,
                _ => ArmType::Psm,
            };
            if v.get("$id").is_some() || v.get("$version").is_some() {
                schema_header(
                    &mut o,
                    &mut is,
                    &[
                        "dvrk-psm.schema.json",
                        "dvrk-mtm.schema.json",
                        "dvrk-ecm.schema.json",
                    ],
                );
            }
            let k = |snake: &'static str, kebab: &'static str| if v23 { kebab } else { snake };
            let kinematic = o.req("kinematic", &mut is, json::string);
            let generation = o.opt("generation", &mut is, |v, p, is| {
                json::one_of(v, p, is, &["Classic", "Si"])
                    .map(|i| [Generation::Classic, Generation::Si][i])
            });
            let generation = match generation {
                Some(None) => {
                    // sawIntuitiveResearchKit 2.2 and later stop without it; 2.0–2.1 had no key
                    is.push(
                        "generation",
                        "missing (required: dVRK 2.2 and later stop without it; the arm files \
                         of dVRK 2.0–2.1, which had no Si arms, have none: add \"generation\": \
                         \"Classic\")",
                    );
                    None
                }
                g => g.flatten(),
            };
            let psm = |o: &mut Obj<'_>, is: &mut Issues| {
                let td = o.opt(k("tool_detection", "tool-detection"), is, |v, p, is| {
                    json::one_of(v, p, is, &["AUTOMATIC", "MANUAL", "FIXED"]).map(|i| {
                        [
                            ToolDetection::Automatic,
                            ToolDetection::Manual,
                            ToolDetection::Fixed,
                        ][i]
                    })
                });
                let tool = o.opt("tool", is, json::string);
                let cti = o.opt(
                    k("custom_tool_index", "custom-tool-index"),
                    is,
                    json::string,
                );
                (td, tool, cti)
            };
            let (td, tool, cti) = if arm_type == ArmType::Psm {
                psm(&mut o, &mut is)
            } else {
                (Some(None), Some(None), Some(None))
            };
            let pitch = o.opt(k("mounting_pitch", "mounting-pitch"), &mut is, json::num);
            let mut unused = serde_json::Map::new();
            let extra: &[&str] = match arm_type {
                ArmType::Mtm => &[
                    "gravity_compensation",
                    "platform_gain",
                    "gripper_events_debounce",
                    "gripper_events_zero",
                    "kinematic_type",
                ],
                ArmType::Ecm => &["endoscope"],
                ArmType::Psm => &[],
            };
            let extra23: &[&str] = &[
                "gravity-compensation",
                "platform-gain",
                "gripper-events-debounce",
                "gripper-events-zero",
                "endoscope",
                "re-home",
                "homing-zero-position",
                "mounting-pitch",
                "kinematic-gc",
            ];
            for key in extra
                .iter()
                .chain(&[
                    "skip_gravity_compensation",
                    "kinematic_gc",
                    "re_home",
                    "homing_zero_position",
                ])
                .chain(if v23 { extra23 } else { &[] })
            {
                if let Some(x) = o.get(key) {
                    unused.insert((*key).into(), x.clone());
                }
            }
            o.finish(&mut is);
            let tool_detection = td?.unwrap_or(ToolDetection::Automatic);
            let tool = tool?;
            if tool_detection == ToolDetection::Fixed && tool.is_none() {
                is.push(
                    "tool",
                    "missing: tool_detection FIXED needs the tool's name",
                );
            }
            Some(ArmFile {
                arm_type,
                kinematic: kinematic?,
                generation: generation?,
                tool_detection,
                tool,
                custom_tool_index: cti?,
                mounting_pitch: pitch?.unwrap_or(0.0),
                unused,
            })
        })();
        is.into_result(file, r)
    }

    /// Reads an arm file from disk.
    ///
    /// # Errors
    /// As [`ArmFile::from_str`].
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, FileError> {
        let (t, f) = super::read_text(path.as_ref())?;
        Self::from_str(&t, &f)
    }
}

/// DH convention.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DhConvention {
    /// Craig's modified DH.
    Modified,
    /// Standard DH.
    Standard,
}

/// Joint type of a DH joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "lowercase")]
pub enum DhType {
    /// rad.
    Revolute,
    /// m.
    Prismatic,
}

/// One DH joint as in the file (SI).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DhJoint {
    /// Name.
    pub name: String,
    /// Twist, rad.
    pub alpha: f64,
    /// Length, m (`"A"`).
    #[serde(rename = "A")]
    pub a: f64,
    /// Angle, rad.
    pub theta: f64,
    /// Offset, m (`"D"`).
    #[serde(rename = "D")]
    pub d: f64,
    /// Revolute or prismatic.
    #[serde(rename = "type")]
    pub kind: DhType,
    /// `active` or `passive`.
    pub mode: String,
    /// Added to the joint value, rad or m.
    pub offset: f64,
    /// Lower limit (absent in the dVRK's gravity-compensation `*_physical.json` files; cisst
    /// reads it as 0 there, a PSM built here requires it).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub qmin: Option<f64>,
    /// Upper limit (as `qmin`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub qmax: Option<f64>,
    /// Largest effort, N·m or N.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ftmax: Option<f64>,
}

/// A DH chain.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DhChain {
    /// Convention.
    pub convention: DhConvention,
    /// Joints.
    pub joints: Vec<DhJoint>,
}

fn dh_joint(v: &Value, p: &str, is: &mut Issues) -> Option<DhJoint> {
    let mut o = json::obj(v, p, is)?;
    let name = o.req("name", is, json::string);
    let alpha = o.req("alpha", is, json::num);
    let a = o.req("A", is, json::num);
    let theta = o.req("theta", is, json::num);
    let d = o.req("D", is, json::num);
    let kind = o.req("type", is, |v, p, is| {
        json::one_of(v, p, is, &["revolute", "prismatic"])
            .map(|i| [DhType::Revolute, DhType::Prismatic][i])
    });
    let mode = o.req("mode", is, |v, p, is| {
        json::one_of(v, p, is, &["active", "passive"]).map(|i| ["active", "passive"][i].to_string())
    });
    let offset = o.opt("offset", is, json::num);
    let qmin = o.opt("qmin", is, json::num);
    let qmax = o.opt("qmax", is, json::num);
    let ftmax = o.opt("ftmax", is, json::num);
    // dynamics (mass, centre of mass, principal moments and axes of inertia, as cisst's robMass
    // reads them): used by the dVRK for gravity compensation only
    for k in [
        "mass", "cx", "cy", "cz", "Ixx", "Iyy", "Izz", "Ixy", "Ixz", "Iyz", "x1", "x2", "x3", "y1",
        "y2", "y3", "z1", "z2", "z3",
    ] {
        let _ = o.opt(k, is, json::num);
    }
    o.finish(is);
    let (qmin, qmax) = (qmin?, qmax?);
    if let (Some(lo), Some(hi)) = (qmin, qmax) {
        if lo > hi {
            is.push(format!("{p}.qmin"), "above qmax");
        }
    }
    Some(DhJoint {
        name: name?,
        alpha: alpha?,
        a: a?,
        theta: theta?,
        d: d?,
        kind: kind?,
        mode: mode?,
        offset: offset?.unwrap_or(0.0),
        qmin,
        qmax,
        ftmax: ftmax?,
    })
}

fn dh_chain(v: &Value, p: &str, is: &mut Issues) -> Option<DhChain> {
    let mut o = json::obj(v, p, is)?;
    let conv = o.req("convention", is, |v, p, is| {
        json::one_of(v, p, is, &["modified", "standard"])
            .map(|i| [DhConvention::Modified, DhConvention::Standard][i])
    });
    // cisst's robManipulator takes the links as `links` or `joints`
    let joints = o.opt("joints", is, |v, p, is| json::array(v, p, is, dh_joint));
    let links = o.opt("links", is, |v, p, is| json::array(v, p, is, dh_joint));
    let joints = match (joints?, links?) {
        (Some(j), None) | (None, Some(j)) => Some(j),
        (Some(_), Some(_)) => {
            is.push(o.at("links"), "both `joints` and `links`: give one");
            None
        }
        (None, None) => {
            is.push(o.at("joints"), "missing (required; or `links`)");
            None
        }
    };
    o.finish(is);
    Some(DhChain {
        convention: conv?,
        joints: joints?,
    })
}

/// A kinematic file (`share/kinematic/PSM.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct KinematicFile {
    /// The chain (`"DH"`).
    #[serde(rename = "DH")]
    pub dh: DhChain,
}

impl KinematicFile {
    /// Reads a kinematic file.
    ///
    /// # Errors
    /// [`FileError`] with every problem.
    pub fn from_str(text: &str, file: &str) -> Result<Self, FileError> {
        let v = read_json(text, file, FileKind::Kinematic, |k| {
            k == FileKind::Kinematic
        })?;
        let mut is = Issues::new();
        let r = (|| {
            let mut o = json::obj(&v, "", &mut is)?;
            let dh = o.req("DH", &mut is, dh_chain);
            // an MTM's platform coupling (its kinematic files have one); not used by a PSM
            o.ignore(&["coupling"]);
            o.finish(&mut is);
            Some(KinematicFile { dh: dh? })
        })();
        is.into_result(file, r)
    }
}

/// Jaw limits of a tool.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Jaw {
    /// Lower, rad.
    pub qmin: f64,
    /// Upper, rad.
    pub qmax: f64,
    /// Largest effort, N·m.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub ftmax: Option<f64>,
}

/// Engage positions of the tool joints (roll, wrist pitch, wrist yaw, jaw), rad.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct EngagePosition {
    /// Lower.
    pub lower: Vec<f64>,
    /// Upper.
    pub upper: Vec<f64>,
}

/// A tool file (`share/tool/LARGE_NEEDLE_DRIVER_400006.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ToolFile {
    /// DH of the tool joints (appended to the arm's chain).
    #[serde(rename = "DH")]
    pub dh: DhChain,
    /// Jaw (absent on tools without one).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub jaw: Option<Jaw>,
    /// Tool tip in the last DH frame, 4×4 homogeneous.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tooltip_offset: Option<[[f64; 4]; 4]>,
    /// Actuator → joint position coupling of the tool actuators (`ActuatorToJointPosition`).
    pub coupling: Vec<Vec<f64>>,
    /// Engage positions.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tool_engage_position: Option<EngagePosition>,
    /// A snake-like tool (`"snake-like": true`: 5 DH joints of its own, 8 in all).
    #[serde(rename = "snake-like")]
    pub snake_like: bool,
}

fn homogeneous(v: &Value, p: &str, is: &mut Issues) -> Option<[[f64; 4]; 4]> {
    let m = json::matrix(v, p, is)?;
    if m.len() != 4 || m[0].len() != 4 {
        is.push(p, "must be a 4×4 matrix");
        return None;
    }
    let mut out = [[0.0; 4]; 4];
    for (r, row) in m.iter().enumerate() {
        out[r].copy_from_slice(row);
    }
    // a rigid transform: orthonormal rotation, last row 0 0 0 1
    let rot = nalgebra::Matrix3::from_fn(|r, c| out[r][c]);
    let err = (rot.transpose() * rot - nalgebra::Matrix3::identity())
        .abs()
        .max();
    if err > 1e-3 || rot.determinant() < 0.0 || out[3] != [0.0, 0.0, 0.0, 1.0] {
        is.push(
            p,
            "not a rigid transform (rotation must be orthonormal, last row 0 0 0 1)",
        );
        return None;
    }
    Some(out)
}

impl ToolFile {
    /// Reads a tool file.
    ///
    /// # Errors
    /// [`FileError`] with every problem.
    pub fn from_str(text: &str, file: &str) -> Result<Self, FileError> {
        let v = read_json(text, file, FileKind::Tool, |k| k == FileKind::Tool)?;
        let mut is = Issues::new();
        let r = (|| {
            let mut o = json::obj(&v, "", &mut is)?;
            let dh = o.req("DH", &mut is, dh_chain);
            let snake = o.opt("snake-like", &mut is, json::boolean);
            let jaw = o.opt("jaw", &mut is, |v, p, is| {
                let mut j = json::obj(v, p, is)?;
                let lo = j.req("qmin", is, json::num);
                let hi = j.req("qmax", is, json::num);
                let ft = j.opt("ftmax", is, json::num);
                j.finish(is);
                Some(Jaw {
                    qmin: lo?,
                    qmax: hi?,
                    ftmax: ft?,
                })
            });
            // dVRK 2.3 tool files spell the keys with dashes
            let v23 = v.get("tooltip-offset").is_some() || v.get("tool-engage-position").is_some();
            let k = |snake: &'static str, kebab: &'static str| if v23 { kebab } else { snake };
            let tip = o.opt(k("tooltip_offset", "tooltip-offset"), &mut is, homogeneous);
            let coupling = o.req("coupling", &mut is, |v, p, is| {
                let mut c = json::obj(v, p, is)?;
                let m = c.req("ActuatorToJointPosition", is, json::matrix);
                c.finish(is);
                let m = m?;
                if m.len() != m.first().map_or(0, Vec::len) {
                    is.push(format!("{p}.ActuatorToJointPosition"), "must be square");
                    return None;
                }
                Some(m)
            });
            let engage = o.opt(
                k("tool_engage_position", "tool-engage-position"),
                &mut is,
                |v, p, is| {
                    let mut e = json::obj(v, p, is)?;
                    let lo = e.req("lower", is, json::numbers);
                    let hi = e.req("upper", is, json::numbers);
                    e.finish(is);
                    Some(EngagePosition {
                        lower: lo?,
                        upper: hi?,
                    })
                },
            );
            o.finish(&mut is);
            Some(ToolFile {
                dh: dh?,
                jaw: jaw?,
                tooltip_offset: tip?,
                coupling: coupling?,
                tool_engage_position: engage?,
                snake_like: snake?.unwrap_or(false),
            })
        })();
        is.into_result(file, r)
    }

    /// Reads a tool file from disk.
    ///
    /// # Errors
    /// As [`ToolFile::from_str`].
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, FileError> {
        let (t, f) = super::read_text(path.as_ref())?;
        Self::from_str(&t, &f)
    }
}

/// One instrument of the tool index.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Instrument {
    /// Model number, e.g. `400006`.
    pub model: String,
    /// Names, e.g. `LARGE_NEEDLE_DRIVER`.
    pub names: Vec<String>,
    /// Description.
    pub description: String,
    /// Generation.
    pub generation: Generation,
    /// Tool file, relative to the index.
    pub file: String,
    /// Lowest instrument version this entry covers.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub version_min: Option<u32>,
    /// Highest.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub version_max: Option<u32>,
}

/// The tool index (`share/tool/index.json`).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ToolIndex {
    /// Instruments.
    pub instruments: Vec<Instrument>,
}

impl ToolIndex {
    /// Reads the tool index.
    ///
    /// # Errors
    /// [`FileError`] with every problem.
    pub fn from_str(text: &str, file: &str) -> Result<Self, FileError> {
        let v = read_json(text, file, FileKind::ToolIndex, |k| {
            k == FileKind::ToolIndex
        })?;
        let mut is = Issues::new();
        let r = (|| {
            let mut o = json::obj(&v, "", &mut is)?;
            let list = o.req("instruments", &mut is, |v, p, is| {
                json::array(v, p, is, |v, p, is| {
                    let mut i = json::obj(v, p, is)?;
                    let model = i.req("model", is, json::string);
                    let names = i.req("names", is, |v, p, is| json::array(v, p, is, json::string));
                    let desc = i.req("description", is, json::string);
                    // the 2.4 index spells Si instruments' generation "S"
                    let generation = i.req("generation", is, |v, p, is| {
                        json::one_of(v, p, is, &["Classic", "Si", "S"])
                            .map(|i| [Generation::Classic, Generation::Si, Generation::Si][i])
                    });
                    let f = i.req("file", is, json::string);
                    let vmin = i.opt("version_min", is, |v, p, is| {
                        json::int_in(v, p, is, 0, 1 << 30, "version").map(|n| n as u32)
                    });
                    let vmax = i.opt("version_max", is, |v, p, is| {
                        json::int_in(v, p, is, 0, 1 << 30, "version").map(|n| n as u32)
                    });
                    i.finish(is);
                    Some(Instrument {
                        model: model?,
                        names: names?,
                        description: desc?,
                        generation: generation?,
                        file: f?,
                        version_min: vmin?,
                        version_max: vmax?,
                    })
                })
            });
            o.finish(&mut is);
            Some(ToolIndex { instruments: list? })
        })();
        is.into_result(file, r)
    }

    /// The instrument called `name` (`LARGE_NEEDLE_DRIVER`, `LARGE_NEEDLE_DRIVER_400006`, or
    /// a model number `400006`), of `generation`.
    pub fn find(&self, name: &str, generation: Generation) -> Option<&Instrument> {
        // dVRK 2.3 names: NAME:MODEL[VERSION]
        let name = match name.split_once(':') {
            Some((n, m)) => {
                let model = m.split('[').next().unwrap_or("").trim();
                return self
                    .instruments
                    .iter()
                    .filter(|i| i.generation == generation)
                    .find(|i| {
                        i.model == model && i.names.iter().any(|x| x.eq_ignore_ascii_case(n.trim()))
                    });
            }
            None => name,
        };
        let n = name.trim().to_ascii_uppercase();
        self.instruments
            .iter()
            .filter(|i| i.generation == generation)
            .find(|i| {
                i.model == n
                    || i.names.iter().any(|x| {
                        x.eq_ignore_ascii_case(&n)
                            || format!("{x}_{}", i.model).eq_ignore_ascii_case(&n)
                    })
                    || i.file.trim_end_matches(".json").eq_ignore_ascii_case(&n)
            })
    }
}

/// PID gains of one joint, as sawControllersPID (`mtsPIDConfiguration.cdg`) defines them.
///
/// sawControllersPID's law, per IO cycle: `e = setpoint − measured` less the dead band; the
/// error sum `Σ ← i_forget_rate·Σ + e`, clamped to ±`i_limit`; effort `p_gain·e + d_gain·ė +
/// i_gain·Σ`, clamped to ±`pid_max_output` when that is ≥ 0; then `offset` and the arm's
/// feed-forward are added. The sum is per cycle, not per second.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PidJoint {
    /// Joint index.
    pub index: u32,
    /// Name.
    pub name: String,
    /// Joint type.
    #[serde(rename = "type")]
    pub kind: DhType,
    /// P gain, N·m/rad or N/m.
    pub p_gain: f64,
    /// D gain, N·m·s/rad or N·s/m.
    pub d_gain: f64,
    /// I gain, N·m/rad (or N/m) per cycle of summed error.
    pub i_gain: f64,
    /// Bound on the summed error, rad or m (sawControllersPID's default 0: no integral).
    pub i_limit: f64,
    /// Factor on the summed error each cycle (default 1: no forgetting).
    pub i_forget_rate: f64,
    /// Bound on the PID's effort, N·m or N (< 0: none; the dVRK's files give −1).
    pub pid_max_output: f64,
    /// Largest |setpoint − measured| before a fault, rad or m (0: no check).
    pub p_measured_setpoint_tolerance: f64,
    /// Position dead band, rad or m.
    pub p_deadband: f64,
    /// Outer edge of the soft dead band (≤ `p_deadband`: a hard dead band).
    pub p_deadband_outer: f64,
    /// Constant effort added to the PID's, N·m or N.
    pub offset: f64,
    /// Low-pass weight on the setpoint velocity, (0, 1] (default 1: none).
    pub v_low_pass_cutoff: f64,
    /// Disturbance observer (not used by this driver).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub use_disturbance_observer: Option<bool>,
}

/// A PID file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PidFile {
    /// One per joint.
    pub pid: Vec<PidJoint>,
}

impl PidFile {
    /// Reads a PID file.
    ///
    /// # Errors
    /// [`FileError`] with every problem.
    pub fn from_str(text: &str, file: &str) -> Result<Self, FileError> {
        let v = read_json(text, file, FileKind::Pid, |k| k == FileKind::Pid)?;
        let mut is = Issues::new();
        let r = (|| {
            let mut o = json::obj(&v, "", &mut is)?;
            // dVRK 2.2–2.3 PID files have no header; 2.4 requires it
            if v.get("$id").is_some() || v.get("$version").is_some() {
                schema_header(&mut o, &mut is, &["saw-controllers-pid.schema.json"]);
            }
            let list = o.req("pid", &mut is, |v, p, is| {
                json::array(v, p, is, |v, p, is| {
                    let mut j = json::obj(v, p, is)?;
                    let index = j.req("index", is, |v, p, is| {
                        json::int_in(v, p, is, 0, 63, "joint index").map(|n| n as u32)
                    });
                    let name = j.req("name", is, json::string);
                    let kind = j.req("type", is, |v, p, is| {
                        json::one_of(v, p, is, &["REVOLUTE", "PRISMATIC"])
                            .map(|i| [DhType::Revolute, DhType::Prismatic][i])
                    });
                    let pg = j.req("p_gain", is, json::num);
                    let dg = j.req("d_gain", is, json::num);
                    let ig = j.req("i_gain", is, json::num);
                    let il = j.opt("i_limit", is, json::num);
                    let ifr = j.opt("i_forget_rate", is, json::num);
                    let mo = j.opt("pid_max_output", is, json::num);
                    let tol = j.opt("p_measured_setpoint_tolerance", is, json::num);
                    let db = j.opt("p_deadband", is, json::num);
                    let dbo = j.opt("p_deadband_outer", is, json::num);
                    let off = j.opt("offset", is, json::num);
                    let vlp = j.opt("v_low_pass_cutoff", is, json::num);
                    let udo = j.opt("use_disturbance_observer", is, json::boolean);
                    let _ = j.opt("nominal_mass", is, json::num);
                    let _ = j.opt("disturbance_cutoff", is, json::num);
                    j.finish(is);
                    for (k, g) in [
                        ("p_gain", &pg),
                        ("d_gain", &dg),
                        ("i_gain", &ig),
                        ("i_limit", &il.flatten()),
                        ("p_deadband", &db.flatten()),
                        ("p_measured_setpoint_tolerance", &tol.flatten()),
                    ] {
                        if g.is_some_and(|g| g < 0.0) {
                            is.push(format!("{p}.{k}"), "must be ≥ 0");
                        }
                    }
                    if ifr.flatten().is_some_and(|r| !(0.0..=1.0).contains(&r)) {
                        is.push(format!("{p}.i_forget_rate"), "must be in [0, 1]");
                    }
                    // sawControllersPID stops on a cut-off outside ]0, 1]
                    if vlp.flatten().is_some_and(|c| !(c > 0.0 && c <= 1.0)) {
                        is.push(format!("{p}.v_low_pass_cutoff"), "must be in ]0, 1]");
                    }
                    Some(PidJoint {
                        index: index?,
                        name: name?,
                        kind: kind?,
                        p_gain: pg?,
                        d_gain: dg?,
                        i_gain: ig?,
                        i_limit: il?.unwrap_or(0.0),
                        i_forget_rate: ifr?.unwrap_or(1.0),
                        // sawControllersPID's default (0) would clamp the PID's effort to 0;
                        // every dVRK file that has the key gives −1, files before it had none
                        // and no bound
                        pid_max_output: mo?.unwrap_or(-1.0),
                        p_measured_setpoint_tolerance: tol?.unwrap_or(0.0),
                        p_deadband: db?.unwrap_or(0.0),
                        p_deadband_outer: dbo?.unwrap_or(0.0),
                        offset: off?.unwrap_or(0.0),
                        v_low_pass_cutoff: vlp?.unwrap_or(1.0),
                        use_disturbance_observer: udo?,
                    })
                })
            });
            o.finish(&mut is);
            let list = list?;
            for (i, j) in list.iter().enumerate() {
                if j.index as usize != i {
                    is.push(
                        format!("pid[{i}].index"),
                        format!("{}; joints must be in order", j.index),
                    );
                }
            }
            Some(PidFile { pid: list })
        })();
        is.into_result(file, r)
    }
}
