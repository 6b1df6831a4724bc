//! The IO configuration model (sawRobotIO1394 JSON v6 names, SI values) and its JSON v6 reader.
//!
//! Field names are the v6 keys of `osaConfiguration1394.cdg` (sawRobotIO1394 2.4), so
//! `serde_json::to_string(&IoConfig)` is a v6-shaped file a lab can diff against its own; the
//! XML reader ([`super::xml`]) fills the same model. Values are SI: rad or m for positions,
//! A for currents, V for pot voltages, s for times.
//!
//! Required (an error when missing): `robots[].name`, `hardware_version`, `actuators` (and
//! `number_of_actuators` matching it); per actuator `board_id`, `axis_id`, `joint_type`,
//! `drive.{current_to_bits, bits_to_current, effort_to_current, maximum_current}`,
//! `encoder.{bits_to_position, position_limits_soft, velocity_source}`, and in each linear map
//! its `scale` (`offset` is 0 when absent, as in the format). A potentiometer tolerance whose
//! `distance` is 0 disables that axis' pot/encoder check, as in the dVRK.
//!
//! ```
//! use dvrk_driver::config::io::IoConfig;
//! let text = std::fs::read_to_string(concat!(env!("CARGO_MANIFEST_DIR"),
//!     "/config/dvrk/jhu-dVRK/sawRobotIO1394-PSM1-28007.json")).unwrap();
//! let io = IoConfig::from_json_str(&text, "PSM1").unwrap();
//! let psm1 = &io.robots[0];
//! assert_eq!(psm1.actuators[2].board_id, 6);
//! assert_eq!(psm1.actuators[3].drive.maximum_current, 0.67);
//! ```

use super::json::{self, Obj};
use super::{FileError, FileKind, Issues};
use serde::Serialize;
use serde_json::Value;
use std::path::Path;

/// Most boards on one port (board ids 0–15).
pub const MAX_BOARDS: u8 = 16;
/// Most axes of one board (sawRobotIO1394's `MAX_AXES`).
pub const MAX_AXES: u8 = 10;

/// `y = offset + scale · x` (v6 `osaLinearFunction`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct LinearMap {
    /// Gain.
    pub scale: f64,
    /// Offset.
    pub offset: f64,
}

/// Lower and upper limit, rad or m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Limits {
    /// Lower.
    pub lower: f64,
    /// Upper.
    pub upper: f64,
}

/// Joint type of an actuator.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum JointType {
    /// rad.
    Revolute,
    /// m.
    Prismatic,
}

/// Board hardware of a robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum HardwareVersion {
    /// FPGA + QLA (4 axes).
    #[serde(rename = "QLA1")]
    Qla1,
    /// FPGA + DQLA (8 axes).
    #[serde(rename = "DQLA")]
    Dqla,
    /// da Vinci Si controller (dRA1).
    #[serde(rename = "dRA1")]
    Dra1,
}

/// Where the encoder velocity comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum VelocitySource {
    /// The FPGA's period/velocity registers.
    Firmware,
    /// Finite differences on the host.
    Software,
}

/// Motor drive of an actuator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Drive {
    /// Actuator effort (N·m or N) → current (A); only `scale` is used.
    pub effort_to_current: LinearMap,
    /// Commanded current (A) → DAC bits.
    pub current_to_bits: LinearMap,
    /// Current ADC bits → measured current (A).
    pub bits_to_current: LinearMap,
    /// Largest current commanded, A.
    pub maximum_current: f64,
}

/// Encoder of an actuator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Encoder {
    /// Signed counts → rad or m.
    pub bits_to_position: LinearMap,
    /// Soft position limits, rad or m (absent in XML Config Version 4).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position_limits_soft: Option<Limits>,
    /// Velocity source (absent in XML Config Version 4).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub velocity_source: Option<VelocitySource>,
}

/// Analog potentiometer of an actuator.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Potentiometer {
    /// ADC bits → V.
    pub bits_to_voltage: LinearMap,
    /// V → rad or m.
    pub voltage_to_position: LinearMap,
}

/// One actuator (motor, encoder, pot).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Actuator {
    /// Index the file gives (informational; equals the position in the list when present).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub actuator_id: Option<u32>,
    /// Board id, 0–15.
    pub board_id: u8,
    /// Axis on that board.
    pub axis_id: u8,
    /// Revolute or prismatic.
    pub joint_type: JointType,
    /// Drive.
    pub drive: Drive,
    /// Encoder.
    pub encoder: Encoder,
    /// Analog pot (absent on Si arms, whose pots are digital).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub potentiometer: Option<Potentiometer>,
}

/// Drive of a brake (no effort scale).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct BrakeDrive {
    /// Commanded current (A) → DAC bits.
    pub current_to_bits: LinearMap,
    /// Current ADC bits → A.
    pub bits_to_current: LinearMap,
    /// Largest current, A.
    pub maximum_current: f64,
}

/// An analog brake (Si arms).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Brake {
    /// Board id.
    pub board_id: u8,
    /// Axis on that board.
    pub axis_id: u8,
    /// Drive.
    pub drive: BrakeDrive,
    /// Current to release, A.
    pub release_current: f64,
    /// Time at the release current, s.
    pub release_time: f64,
    /// Current holding it released, A.
    pub released_current: f64,
    /// Current when engaged, A.
    pub engaged_current: f64,
}

/// Potentiometer kind of a robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "SCREAMING_SNAKE_CASE")]
pub enum PotentiometersType {
    /// Not given.
    Undefined,
    /// No pots.
    None,
    /// Analog pots read by the QLA's ADC.
    Analog,
    /// Digital pots with a lookup table (Si).
    Digital,
}

/// Pot/encoder consistency check of one axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Tolerance {
    /// Axis (actuator index).
    pub axis_id: u32,
    /// Largest |pot − encoder|, rad or m; 0 disables the check.
    pub distance: f64,
    /// How long it may be exceeded before power is cut, s.
    pub latency: f64,
}

/// Potentiometers of a robot.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Potentiometers {
    /// Kind.
    pub potentiometers_type: PotentiometersType,
    /// One per actuator.
    pub tolerances: Vec<Tolerance>,
    /// Pot → actuator coupling (MTMs: pots on the joints), as in the file.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub coupling: Option<serde_json::Map<String, Value>>,
    /// Lookup table of digital pots (Si).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub lookup_table_file: Option<String>,
}

/// One robot of an IO file.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Robot {
    /// Name, e.g. `PSM1`.
    pub name: String,
    /// Board hardware.
    pub hardware_version: HardwareVersion,
    /// Serial number, e.g. `28007`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub serial_number: Option<String>,
    /// IO only (no motors driven).
    #[serde(rename = "only_IO")]
    pub only_io: bool,
    /// Whether encoders are preloaded at start.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub has_encoder_preload: Option<bool>,
    /// `actuators.len()`.
    pub number_of_actuators: usize,
    /// `brakes.len()`.
    pub number_of_brakes: usize,
    /// Actuators.
    pub actuators: Vec<Actuator>,
    /// Brakes.
    pub brakes: Vec<Brake>,
    /// Potentiometers (absent: none given).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub potentiometers: Option<Potentiometers>,
    /// Actuator → joint position coupling of XML Config Version 4 (`<Coupling Value="1">`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub actuator_to_joint_position: Option<Vec<Vec<f64>>>,
}

/// A digital input (switch).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DigitalInput {
    /// Name.
    pub name: String,
    /// Board id.
    pub board_id: u8,
    /// Bit.
    pub bit_id: u32,
    /// Value when pressed.
    pub pressed_value: bool,
    /// Event on press.
    pub trigger_when_pressed: bool,
    /// Event on release.
    pub trigger_when_released: bool,
    /// Skip the first event.
    pub skip_first_run: bool,
    /// Debounce, s.
    pub debounce_time: f64,
    /// Click debounce, s.
    pub debounce_time_click: f64,
}

/// A digital output.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DigitalOutput {
    /// Name.
    pub name: String,
    /// Board id.
    pub board_id: u8,
    /// Bit.
    pub bit_id: u32,
    /// High time, s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub high_duration: Option<f64>,
    /// Low time, s.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub low_duration: Option<f64>,
    /// PWM output.
    #[serde(rename = "is_PWM")]
    pub is_pwm: bool,
    /// PWM frequency, Hz.
    #[serde(rename = "PWM_frequency", skip_serializing_if = "Option::is_none")]
    pub pwm_frequency: Option<f64>,
}

/// The Dallas (DS2505) tool chip interface of a board.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DallasChip {
    /// Name.
    pub name: String,
    /// Board id.
    pub board_id: u8,
}

/// Which file format an [`IoConfig`] was read from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
pub enum IoFormat {
    /// sawRobotIO1394 JSON, `$version`.
    Json(u32),
    /// sawRobotIO1394 XML, Config Version.
    Xml(u32),
}

/// An IO configuration file (one port): robots, digital IO, Dallas chips.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IoConfig {
    /// Format read (not a v6 key; `dvrk config show --json` prints it as `$source_format`).
    #[serde(rename = "$source_format")]
    pub format: IoFormat,
    /// Robots.
    pub robots: Vec<Robot>,
    /// Digital inputs.
    pub digital_inputs: Vec<DigitalInput>,
    /// Digital outputs.
    pub digital_outputs: Vec<DigitalOutput>,
    /// Dallas chips.
    pub dallas_chips: Vec<DallasChip>,
}

impl IoConfig {
    /// Reads an IO file of either format (by content).
    ///
    /// # Errors
    /// [`FileError`] with every problem found.
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, FileError> {
        let (text, file) = super::read_text(path.as_ref())?;
        Self::from_str_any(&text, &file)
    }

    /// Reads IO text of either format (XML when it starts with `<`).
    ///
    /// # Errors
    /// As [`IoConfig::from_json_str`] / [`super::xml::parse_io`].
    pub fn from_str_any(text: &str, file: &str) -> Result<Self, FileError> {
        if text
            .trim_start_matches('\u{feff}')
            .trim_start()
            .starts_with('<')
        {
            super::xml::parse_io(text, file)
        } else {
            Self::from_json_str(text, file)
        }
    }

    /// Reads sawRobotIO1394 JSON v6 text; `file` names it in errors.
    ///
    /// # Errors
    /// [`FileError::Syntax`], [`FileError::WrongKind`] (another dVRK file),
    /// [`FileError::Invalid`] listing every missing, unknown or unusable key.
    pub fn from_json_str(text: &str, file: &str) -> Result<Self, FileError> {
        super::expect_kind(text, file, FileKind::IoJson(Some(6)), |k| {
            matches!(k, FileKind::IoJson(_))
        })?;
        let v = json::parse(text, file)?;
        let mut is = Issues::new();
        let cfg = read_port(&v, &mut is);
        if let Some(c) = &cfg {
            c.check(&mut is, &|p: &str| p.to_string());
        }
        is.into_result(file, cfg).map_err(|e| {
            // `type: "io-only"` is what the XML's `Type="io-only"` became in files converted
            // by sawRobotIO1394's xml-to-json (sawRobotIO1394 2.4 does not read it)
            let robots: Vec<(String, bool)> = v
                .get("robots")
                .and_then(Value::as_array)
                .map(|rs| {
                    rs.iter()
                        .map(|r| {
                            let name = r.get("name").and_then(Value::as_str).unwrap_or("");
                            let io_only = r.get("only_IO").and_then(Value::as_bool) == Some(true)
                                || r.get("type").and_then(Value::as_str) == Some("io-only");
                            (name.to_string(), io_only)
                        })
                        .collect()
                })
                .unwrap_or_default();
            super::refuse_non_psm(e, &robots)
        })
    }

    /// The robot named `name`, or the only one when `None`.
    pub fn robot(&self, name: Option<&str>) -> Option<(usize, &Robot)> {
        match name {
            Some(n) => self
                .robots
                .iter()
                .enumerate()
                .find(|(_, r)| r.name.eq_ignore_ascii_case(n)),
            None if self.robots.len() == 1 => Some((0, &self.robots[0])),
            None => None,
        }
    }

    /// Checks values across keys (ids, counts, scales); `path` maps a v6 path to the user's
    /// file's (identity for JSON, XPath for XML).
    pub(crate) fn check(&self, is: &mut Issues, path: &dyn Fn(&str) -> String) {
        for (ri, r) in self.robots.iter().enumerate() {
            let rp = format!("robots[{ri}]");
            if r.number_of_actuators != r.actuators.len() {
                is.push(
                    path(&format!("{rp}.number_of_actuators")),
                    format!(
                        "{} but {} actuators are listed",
                        r.number_of_actuators,
                        r.actuators.len()
                    ),
                );
            }
            if r.number_of_brakes != r.brakes.len() {
                is.push(
                    path(&format!("{rp}.number_of_brakes")),
                    format!(
                        "{} but {} brakes are listed",
                        r.number_of_brakes,
                        r.brakes.len()
                    ),
                );
            }
            let axes = match r.hardware_version {
                HardwareVersion::Qla1 => 4,
                HardwareVersion::Dqla => 8,
                HardwareVersion::Dra1 => MAX_AXES,
            };
            let mut used: Vec<(u8, u8)> = Vec::new();
            for (ai, a) in r.actuators.iter().enumerate() {
                let ap = format!("{rp}.actuators[{ai}]");
                if let Some(id) = a.actuator_id {
                    if id as usize != ai {
                        is.push(
                            path(&format!("{ap}.actuator_id")),
                            format!("{id}, but it is actuator {ai} of the list"),
                        );
                    }
                }
                if a.axis_id >= axes {
                    is.push(
                        path(&format!("{ap}.axis_id")),
                        format!(
                            "axis {} does not exist on a {:?} board ({axes} axes)",
                            a.axis_id, r.hardware_version
                        ),
                    );
                }
                if used.contains(&(a.board_id, a.axis_id)) {
                    is.push(
                        path(&format!("{ap}.axis_id")),
                        format!("board {} axis {} is used twice", a.board_id, a.axis_id),
                    );
                }
                used.push((a.board_id, a.axis_id));
                let d = &a.drive;
                for (k, m) in [
                    ("drive.current_to_bits", d.current_to_bits),
                    ("drive.bits_to_current", d.bits_to_current),
                    ("encoder.bits_to_position", a.encoder.bits_to_position),
                ] {
                    if m.scale == 0.0 && !r.only_io {
                        is.push(path(&format!("{ap}.{k}.scale")), "must not be 0");
                    }
                }
                if !r.only_io && d.effort_to_current.scale <= 0.0 {
                    is.push(
                        path(&format!("{ap}.drive.effort_to_current.scale")),
                        "must be positive",
                    );
                }
                if d.maximum_current < 0.0 {
                    is.push(path(&format!("{ap}.drive.maximum_current")), "must be ≥ 0");
                }
                if let Some(l) = a.encoder.position_limits_soft {
                    if l.lower > l.upper {
                        is.push(
                            path(&format!("{ap}.encoder.position_limits_soft")),
                            "lower is above upper",
                        );
                    }
                }
                if let Some(p) = &a.potentiometer {
                    for (k, m) in [
                        ("bits_to_voltage", p.bits_to_voltage),
                        ("voltage_to_position", p.voltage_to_position),
                    ] {
                        if m.scale == 0.0 {
                            is.push(
                                path(&format!("{ap}.potentiometer.{k}.scale")),
                                "must not be 0",
                            );
                        }
                    }
                }
            }
            if let Some(p) = &r.potentiometers {
                for (ti, t) in p.tolerances.iter().enumerate() {
                    let tp = format!("{rp}.potentiometers.tolerances[{ti}]");
                    if t.axis_id as usize != ti {
                        is.push(
                            path(&format!("{tp}.axis_id")),
                            format!(
                                "{}; tolerances must be given in axis order ({ti})",
                                t.axis_id
                            ),
                        );
                    }
                    if t.distance < 0.0 {
                        is.push(path(&format!("{tp}.distance")), "must be ≥ 0 (0 disables)");
                    }
                    if t.latency < 0.0 {
                        is.push(path(&format!("{tp}.latency")), "must be ≥ 0");
                    }
                }
                if p.potentiometers_type == PotentiometersType::Digital
                    && p.lookup_table_file.is_none()
                {
                    is.push(
                        path(&format!("{rp}.potentiometers.lookup_table_file")),
                        "missing: digital potentiometers need a lookup table",
                    );
                }
            }
        }
    }
}

fn linear(v: &Value, path: &str, is: &mut Issues) -> Option<LinearMap> {
    json::object(v, path, is, |o, is| {
        let scale = o.req("scale", is, json::num);
        let offset = o.opt("offset", is, json::num);
        Some(LinearMap {
            scale: scale?,
            offset: offset?.unwrap_or(0.0),
        })
    })
}

fn limits(v: &Value, path: &str, is: &mut Issues) -> Option<Limits> {
    json::object(v, path, is, |o, is| {
        let lower = o.req("lower", is, json::num);
        let upper = o.req("upper", is, json::num);
        Some(Limits {
            lower: lower?,
            upper: upper?,
        })
    })
}

fn board_id(v: &Value, path: &str, is: &mut Issues) -> Option<u8> {
    json::int_in(v, path, is, 0, MAX_BOARDS as i64 - 1, "board id").map(|n| n as u8)
}

fn axis_id(v: &Value, path: &str, is: &mut Issues) -> Option<u8> {
    json::int_in(v, path, is, 0, MAX_AXES as i64 - 1, "axis id").map(|n| n as u8)
}

/// A reader of a small index (0–63) named `what`: actuator, pot axis and bit ids.
fn index(what: &'static str) -> impl Fn(&Value, &str, &mut Issues) -> Option<u32> {
    move |v, p, is| json::int_in(v, p, is, 0, 63, what).map(|n| n as u32)
}

fn count(v: &Value, path: &str, is: &mut Issues) -> Option<usize> {
    json::int_in(v, path, is, 0, 64, "count").map(|n| n as usize)
}

/// The current maps and limit that a motor's and a brake's `drive` share:
/// (`current_to_bits`, `bits_to_current`, `maximum_current`).
fn current_drive(
    o: &mut Obj<'_>,
    is: &mut Issues,
) -> (Option<LinearMap>, Option<LinearMap>, Option<f64>) {
    (
        o.req("current_to_bits", is, linear),
        o.req("bits_to_current", is, linear),
        o.req("maximum_current", is, json::num),
    )
}

fn drive(v: &Value, path: &str, is: &mut Issues) -> Option<Drive> {
    json::object(v, path, is, |o, is| {
        let e2c = o.req("effort_to_current", is, linear);
        let (c2b, b2c, max) = current_drive(o, is);
        Some(Drive {
            effort_to_current: e2c?,
            current_to_bits: c2b?,
            bits_to_current: b2c?,
            maximum_current: max?,
        })
    })
}

fn velocity_source(v: &Value, path: &str, is: &mut Issues) -> Option<VelocitySource> {
    json::choice(
        v,
        path,
        is,
        &[
            ("FIRMWARE", VelocitySource::Firmware),
            ("SOFTWARE", VelocitySource::Software),
        ],
    )
}

fn encoder(v: &Value, path: &str, is: &mut Issues) -> Option<Encoder> {
    json::object(v, path, is, |o, is| {
        let b2p = o.req("bits_to_position", is, linear);
        let lim = o.req("position_limits_soft", is, limits);
        let vs = o.req("velocity_source", is, velocity_source);
        Some(Encoder {
            bits_to_position: b2p?,
            position_limits_soft: Some(lim?),
            velocity_source: Some(vs?),
        })
    })
}

fn potentiometer(v: &Value, path: &str, is: &mut Issues) -> Option<Potentiometer> {
    json::object(v, path, is, |o, is| {
        let b2v = o.req("bits_to_voltage", is, linear);
        let v2p = o.req("voltage_to_position", is, linear);
        Some(Potentiometer {
            bits_to_voltage: b2v?,
            voltage_to_position: v2p?,
        })
    })
}

fn joint_type(v: &Value, path: &str, is: &mut Issues) -> Option<JointType> {
    json::choice(
        v,
        path,
        is,
        &[
            ("REVOLUTE", JointType::Revolute),
            ("PRISMATIC", JointType::Prismatic),
        ],
    )
}

fn actuator(v: &Value, path: &str, is: &mut Issues) -> Option<Actuator> {
    json::object(v, path, is, |o, is| {
        let id = o.opt("actuator_id", is, index("actuator id"));
        let board = o.req("board_id", is, board_id);
        let axis = o.req("axis_id", is, axis_id);
        let jt = o.req("joint_type", is, joint_type);
        let d = o.req("drive", is, drive);
        let e = o.req("encoder", is, encoder);
        let p = o.opt("potentiometer", is, potentiometer);
        Some(Actuator {
            actuator_id: id?,
            board_id: board?,
            axis_id: axis?,
            joint_type: jt?,
            drive: d?,
            encoder: e?,
            potentiometer: p?,
        })
    })
}

fn brake(v: &Value, path: &str, is: &mut Issues) -> Option<Brake> {
    json::object(v, path, is, |o, is| {
        let board = o.req("board_id", is, board_id);
        let axis = o.req("axis_id", is, axis_id);
        let d = o.req("drive", is, |v, p, is| {
            json::object(v, p, is, |d, is| {
                let (c2b, b2c, max) = current_drive(d, is);
                Some(BrakeDrive {
                    current_to_bits: c2b?,
                    bits_to_current: b2c?,
                    maximum_current: max?,
                })
            })
        });
        let rc = o.req("release_current", is, json::num);
        let rt = o.req("release_time", is, json::num);
        let rdc = o.req("released_current", is, json::num);
        let ec = o.req("engaged_current", is, json::num);
        Some(Brake {
            board_id: board?,
            axis_id: axis?,
            drive: d?,
            release_current: rc?,
            release_time: rt?,
            released_current: rdc?,
            engaged_current: ec?,
        })
    })
}

fn tolerance(v: &Value, path: &str, is: &mut Issues) -> Option<Tolerance> {
    json::object(v, path, is, |o, is| {
        let axis = o.req("axis_id", is, index("axis id"));
        let d = o.req("distance", is, json::num);
        let l = o.req("latency", is, json::num);
        Some(Tolerance {
            axis_id: axis?,
            distance: d?,
            latency: l?,
        })
    })
}

fn potentiometers(v: &Value, path: &str, is: &mut Issues) -> Option<Potentiometers> {
    json::object(v, path, is, |o, is| {
        let t = o.req("potentiometers_type", is, |v, p, is| {
            json::choice(
                v,
                p,
                is,
                &[
                    ("UNDEFINED", PotentiometersType::Undefined),
                    ("NONE", PotentiometersType::None),
                    ("ANALOG", PotentiometersType::Analog),
                    ("DIGITAL", PotentiometersType::Digital),
                ],
            )
        });
        let tol = o.opt("tolerances", is, json::list(tolerance));
        let coupling = o.opt("coupling", is, |v, p, is| {
            json::object(v, p, is, |c, is| {
                let mut ok = true;
                for k in [
                    "ActuatorToJointPosition",
                    "JointToActuatorPosition",
                    "ActuatorToJointEffort",
                    "JointToActuatorEffort",
                ] {
                    if c.opt(k, is, json::matrix).is_none() {
                        ok = false;
                    }
                }
                ok.then(|| v.as_object().cloned()).flatten()
            })
        });
        let lut = o.opt("lookup_table_file", is, json::string);
        Some(Potentiometers {
            potentiometers_type: t?,
            tolerances: tol?.unwrap_or_default(),
            coupling: coupling?,
            lookup_table_file: lut?.filter(|s| !s.is_empty()),
        })
    })
}

fn hardware_version(v: &Value, path: &str, is: &mut Issues) -> Option<HardwareVersion> {
    json::choice(
        v,
        path,
        is,
        &[
            ("QLA1", HardwareVersion::Qla1),
            ("DQLA", HardwareVersion::Dqla),
            ("dRA1", HardwareVersion::Dra1),
        ],
    )
}

fn robot(v: &Value, path: &str, is: &mut Issues) -> Option<Robot> {
    json::object(v, path, is, |o, is| {
        let name = o.req("name", is, json::string);
        let hw = o.req("hardware_version", is, hardware_version);
        let sn = o.opt("serial_number", is, json::string);
        let only = o.opt("only_IO", is, json::boolean);
        let pre = o.opt("has_encoder_preload", is, json::boolean);
        let path_list = o.opt("path", is, json::list(json::string));
        let na = o.req("number_of_actuators", is, count);
        let acts = o.req("actuators", is, json::list(actuator));
        let nb = o.opt("number_of_brakes", is, count);
        let brakes = o.opt("brakes", is, json::list(brake));
        let pots = o.opt("potentiometers", is, potentiometers);
        let _ = path_list?;
        let brakes = brakes?.unwrap_or_default();
        Some(Robot {
            name: name?,
            hardware_version: hw?,
            serial_number: sn?,
            only_io: only?.unwrap_or(false),
            has_encoder_preload: pre?,
            number_of_actuators: na?,
            number_of_brakes: nb?.unwrap_or(brakes.len()),
            actuators: acts?,
            brakes,
            potentiometers: pots?,
            actuator_to_joint_position: None,
        })
    })
}

fn digital_input(v: &Value, path: &str, is: &mut Issues) -> Option<DigitalInput> {
    json::object(v, path, is, |o, is| {
        let name = o.req("name", is, json::string);
        let board = o.req("board_id", is, board_id);
        let bit = o.req("bit_id", is, index("bit id"));
        let pv = o.opt("pressed_value", is, json::boolean);
        let twp = o.opt("trigger_when_pressed", is, json::boolean);
        let twr = o.opt("trigger_when_released", is, json::boolean);
        let sfr = o.opt("skip_first_run", is, json::boolean);
        let db = o.opt("debounce_time", is, json::num);
        let dbc = o.opt("debounce_time_click", is, json::num);
        Some(DigitalInput {
            name: name?,
            board_id: board?,
            bit_id: bit?,
            pressed_value: pv?.unwrap_or(true),
            trigger_when_pressed: twp?.unwrap_or(false),
            trigger_when_released: twr?.unwrap_or(false),
            skip_first_run: sfr?.unwrap_or(false),
            debounce_time: db?.unwrap_or(0.0),
            debounce_time_click: dbc?.unwrap_or(0.0),
        })
    })
}

fn digital_output(v: &Value, path: &str, is: &mut Issues) -> Option<DigitalOutput> {
    json::object(v, path, is, |o, is| {
        let name = o.req("name", is, json::string);
        let board = o.req("board_id", is, board_id);
        let bit = o.req("bit_id", is, index("bit id"));
        let hd = o.opt("high_duration", is, json::num);
        let ld = o.opt("low_duration", is, json::num);
        let pwm = o.opt("is_PWM", is, json::boolean);
        let f = o.opt("PWM_frequency", is, json::num);
        Some(DigitalOutput {
            name: name?,
            board_id: board?,
            bit_id: bit?,
            high_duration: hd?,
            low_duration: ld?,
            is_pwm: pwm?.unwrap_or(false),
            pwm_frequency: f?,
        })
    })
}

fn dallas(v: &Value, path: &str, is: &mut Issues) -> Option<DallasChip> {
    json::object(v, path, is, |o, is| {
        let name = o.req("name", is, json::string);
        let board = o.req("board_id", is, board_id);
        Some(DallasChip {
            name: name?,
            board_id: board?,
        })
    })
}

fn read_port(v: &Value, is: &mut Issues) -> Option<IoConfig> {
    let mut o: Obj<'_> = json::obj(v, "", is)?;
    let version = o.req("$version", is, |v, p, is| {
        let s = json::string(v, p, is)?;
        match s.trim().parse::<u32>() {
            Ok(6) => Some(6),
            Ok(n) => {
                is.push(
                    p,
                    format!(
                        "version {n}; this reader knows sawRobotIO1394 JSON version 6 (dVRK 2.4)"
                    ),
                );
                None
            }
            Err(_) => {
                is.push(p, format!("{s:?} is not a version number"));
                None
            }
        }
    });
    o.ignore(&["$id"]);
    let robots = o.opt("robots", is, json::list(robot));
    let di = o.opt("digital_inputs", is, json::list(digital_input));
    let dout = o.opt("digital_outputs", is, json::list(digital_output));
    let dc = o.opt("dallas_chips", is, json::list(dallas));
    o.finish(is);
    let cfg = IoConfig {
        format: IoFormat::Json(version?),
        robots: robots?.unwrap_or_default(),
        digital_inputs: di?.unwrap_or_default(),
        digital_outputs: dout?.unwrap_or_default(),
        dallas_chips: dc?.unwrap_or_default(),
    };
    if cfg.robots.is_empty()
        && cfg.digital_inputs.is_empty()
        && cfg.digital_outputs.is_empty()
        && cfg.dallas_chips.is_empty()
    {
        is.push(
            "robots",
            "the file has no robots, digital inputs, digital outputs or Dallas chips",
        );
    }
    Some(cfg)
}
