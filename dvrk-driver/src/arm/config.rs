//! IO and control configuration of one arm, in SI units, read from JSON.
//!
//! Two formats:
//! - our own [`ArmConfig`] (serde, SI: rad, m, A, V, s), e.g. `dvrk-driver/config/psm1-sim.json`,
//!   read with [`ArmConfig::from_file`];
//! - the dVRK's `sawRobotIO1394` JSON (the lab's existing files), read with
//!   [`ArmConfig::from_saw_robot_io_file`], which maps its `robots[].actuators[]` entries (drive
//!   `amps-to-bits`, `bits-to-feedback-amps`, `nm-to-amps`, `maximum-current`; encoder
//!   `bits-to-position`; pot `bits-to-voltage`, `voltage-to-position`; potentiometer
//!   `tolerances`; optional `coupling`) onto an [`ArmConfig`] and fills what that format does not
//!   hold (joint limits, PID gains, trajectory limits) with the PSM defaults.
//!
//! Every error names the file and the field (`actuators[3].encoder.scale`).
//!
//! ```
//! use dvrk_driver::arm::config::ArmConfig;
//! let cfg = ArmConfig::psm_default("PSM1", 0, 1);
//! cfg.validate("built-in").unwrap();
//! assert_eq!(cfg.actuators.len(), 7);
//! let text = serde_json::to_string(&cfg).unwrap();
//! let back = ArmConfig::from_json_str(&text, "inline").unwrap();
//! assert_eq!(back, cfg);
//! ```

use super::kinematics::{LinkKind, PsmKinematics, PSM_JOINTS};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// Most actuators an arm may have (a PSM has 7, an MTM 8).
pub const MAX_ACTUATORS: usize = 8;

/// A configuration problem, naming the file and the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{file}: cannot read: {reason}")]
    Read {
        /// File name.
        file: String,
        /// OS error text.
        reason: String,
    },
    /// The JSON does not parse or a field has the wrong type / is missing.
    #[error("{file}:{line}:{column}: {field}: {reason}")]
    Parse {
        /// File name.
        file: String,
        /// Field path where parsing failed (best effort, e.g. `actuators[2].drive`).
        field: String,
        /// 1-based line.
        line: usize,
        /// 1-based column.
        column: usize,
        /// What serde said.
        reason: String,
    },
    /// A field parses but its value is unusable.
    #[error("{file}: field {field}: {reason}")]
    Invalid {
        /// File name.
        file: String,
        /// Field path, e.g. `actuators[3].max_current`.
        field: String,
        /// What is wrong.
        reason: String,
    },
}

/// `y = offset + scale · x`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Linear {
    /// Gain.
    pub scale: f64,
    /// Offset.
    #[serde(default)]
    pub offset: f64,
}

impl Linear {
    /// Applies the map.
    #[inline]
    pub fn apply(&self, x: f64) -> f64 {
        self.offset + self.scale * x
    }
    /// Applies the inverse map (`scale` must be non-zero; validated at load).
    #[inline]
    pub fn invert(&self, y: f64) -> f64 {
        (y - self.offset) / self.scale
    }
}

/// Board kind an arm uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum BoardType {
    /// FPGA + QLA, 4 axes.
    Qla,
    /// FPGA + DQLA, 8 axes.
    Dqla,
}

impl BoardType {
    /// Axes of the board.
    pub fn axes(self) -> usize {
        match self {
            BoardType::Qla => 4,
            BoardType::Dqla => 8,
        }
    }
}

/// One board of the arm.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct BoardRef {
    /// Board id (rotary switch), 0..=15.
    pub id: u8,
    /// QLA or DQLA.
    #[serde(rename = "type")]
    pub kind: BoardType,
}

/// IO configuration of one actuator (motor + encoder + pot).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ActuatorConfig {
    /// Board id.
    pub board: u8,
    /// 0-based axis on that board.
    pub axis: u8,
    /// Revolute (rad) or prismatic (m).
    pub kind: LinkKind,
    /// Encoder: signed counts (after removing 0x800000) → rad or m.
    pub encoder: Linear,
    /// Commanded current A → DAC bits.
    pub dac: Linear,
    /// Current ADC bits → measured A.
    pub adc: Linear,
    /// Actuator effort → current, A per N·m (or A per N).
    pub effort_to_current: f64,
    /// Largest current commanded, A (commands are clipped to it).
    pub max_current: f64,
    /// Pot ADC bits → V.
    pub pot_bits_to_volts: Linear,
    /// Pot V → rad or m.
    pub pot_volts_to_position: Linear,
    /// Largest |pot − encoder| tolerated after biasing, rad or m.
    pub pot_tolerance: f64,
    /// How long the pot/encoder mismatch may last before a fault, s.
    pub pot_latency: f64,
}

/// One joint (6 arm joints, then the jaw).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointConfig {
    /// CRTK name.
    pub name: String,
    /// Revolute or prismatic.
    pub kind: LinkKind,
    /// Lower limit, rad or m.
    pub lower: f64,
    /// Upper limit, rad or m.
    pub upper: f64,
    /// Trajectory speed limit, rad/s or m/s.
    pub max_velocity: f64,
    /// Trajectory acceleration limit, rad/s² or m/s².
    pub max_acceleration: f64,
}

/// PID gains of one joint (efforts in N·m or N).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PidGains {
    /// Proportional gain, N·m/rad or N/m.
    pub kp: f64,
    /// Integral gain, N·m/(rad·s) or N/(m·s).
    pub ki: f64,
    /// Derivative gain, N·m·s/rad or N·s/m.
    pub kd: f64,
    /// Position errors below this are treated as zero, rad or m.
    #[serde(default)]
    pub deadband: f64,
    /// Bound on the integral term's effort, N·m or N.
    pub integral_limit: f64,
    /// Constant feed-forward effort added to the output, N·m or N.
    #[serde(default)]
    pub feed_forward: f64,
    /// Velocity filter: weight of the newest finite-difference sample (0, 1].
    #[serde(default = "default_velocity_filter")]
    pub velocity_filter: f64,
}

fn default_velocity_filter() -> f64 {
    0.3
}

/// Timing of the IO loop and of the power/homing sequences, s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TimingConfig {
    /// IO period, s (default 1/1500).
    pub period: f64,
    /// Board watchdog period set on power-up, s (default 0.03).
    pub watchdog: f64,
    /// Time allowed for motor voltage good after power enable, s (0.2).
    pub mv_good_timeout: f64,
    /// Time allowed for all amplifiers to report on, s (3).
    pub power_timeout: f64,
    /// Pot samples averaged for the encoder bias (sawIntuitiveResearchKit: 1970).
    pub bias_samples: u32,
    /// Homing tolerance per joint, rad or m (doc: 3°).
    pub homing_tolerance: f64,
    /// Time allowed past the homing trajectory's end, s (2).
    pub homing_timeout: f64,
    /// Receive timeout of one real-time read, s.
    pub read_timeout: f64,
    /// Consecutive failed cycles before the link is declared lost.
    pub max_read_failures: u32,
}

/// Host safety checks (sawRobotIO1394 `CheckState`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SafetyConfig {
    /// Feedback limit = factor · max_current + margin while enabled (1.2).
    pub current_factor: f64,
    /// Added to the feedback limit, A (0.05).
    pub current_margin: f64,
    /// Feedback limit while amplifiers are off, A (0.1).
    pub current_disabled: f64,
    /// Consecutive over-current cycles before a fault (100).
    pub current_violations: u32,
    /// Temperature warning, °C (60).
    pub temperature_warning: f64,
    /// Temperature error ⇒ power off, °C (65).
    pub temperature_error: f64,
    /// Fault when the averaged IO period exceeds this multiple of the configured period (2).
    pub io_period_factor: f64,
}

/// Configuration of one arm: boards, actuators, coupling, joints, control, timing, safety.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmConfig {
    /// Arm name, e.g. `"PSM1"`.
    pub name: String,
    /// Boards, in the order the IO loop reads them.
    pub boards: Vec<BoardRef>,
    /// Actuators (PSM: yaw, pitch, insertion, 4 tool disks).
    pub actuators: Vec<ActuatorConfig>,
    /// Actuator → joint position matrix, row-major, `actuators × actuators`
    /// (`q = C · a`; efforts map by `τ_a = Cᵀ · τ_q`).
    pub coupling: Vec<Vec<f64>>,
    /// Joints in the coupling's row order (PSM: 6 arm joints, then the jaw).
    pub joints: Vec<JointConfig>,
    /// PID gains per joint.
    pub pid: Vec<PidGains>,
    /// Kinematics (PSM with the large needle driver by default).
    #[serde(default)]
    pub kinematics: PsmKinematics,
    /// Homing goal per joint; `None` = stay where the arm is (the PSM default).
    #[serde(default)]
    pub homing_goal: Option<Vec<f64>>,
    /// Timing.
    pub timing: TimingConfig,
    /// Safety checks.
    pub safety: SafetyConfig,
}

const DEG: f64 = std::f64::consts::PI / 180.0;

impl Default for TimingConfig {
    fn default() -> Self {
        Self {
            period: 1.0 / 1500.0,
            watchdog: 0.03,
            mv_good_timeout: 0.2,
            power_timeout: 3.0,
            bias_samples: 1970,
            homing_tolerance: 3.0 * DEG,
            homing_timeout: 2.0,
            read_timeout: 0.002,
            max_read_failures: 15,
        }
    }
}

impl Default for SafetyConfig {
    fn default() -> Self {
        Self {
            current_factor: 1.2,
            current_margin: 0.05,
            current_disabled: 0.1,
            current_violations: 100,
            temperature_warning: 60.0,
            temperature_error: 65.0,
            io_period_factor: 2.0,
        }
    }
}

/// The PSM actuator→joint coupling of `dvrk-protocol.md` §5 (7 × 7).
pub fn psm_coupling() -> Vec<Vec<f64>> {
    let mut c = vec![vec![0.0; 7]; 7];
    c[0][0] = 1.0;
    c[1][1] = 1.0;
    c[2][2] = 1.0;
    c[3][3] = -1.5632;
    c[4][4] = 1.0186;
    c[5][4] = -0.8306;
    c[5][5] = 0.6089;
    c[5][6] = 0.6089;
    c[6][5] = -1.2177;
    c[6][6] = 1.2177;
    c
}

impl ArmConfig {
    /// A PSM on two QLA boards (`board_a`: actuators 1–4, `board_b`: 5–7) with the values of
    /// `dvrk-protocol.md` §4 (PSM1 s/n 28007, converted to SI) and §5 (limits, coupling), and
    /// PID gains tuned for the simulated PSM plant.
    pub fn psm_default(name: &str, board_a: u8, board_b: u8) -> Self {
        let nominal_pot = Linear {
            scale: 4.5 / 65535.0,
            offset: 0.0,
        };
        #[allow(clippy::too_many_arguments)]
        let act = |board: u8,
                   axis: u8,
                   kind,
                   enc: f64,
                   dac: (f64, f64),
                   adc: (f64, f64),
                   e2c: f64,
                   max: f64,
                   pot: (f64, f64),
                   tol: f64| ActuatorConfig {
            board,
            axis,
            kind,
            encoder: Linear {
                scale: enc,
                offset: 0.0,
            },
            dac: Linear {
                scale: dac.0,
                offset: dac.1,
            },
            adc: Linear {
                scale: adc.0,
                offset: adc.1,
            },
            effort_to_current: e2c,
            max_current: max,
            pot_bits_to_volts: nominal_pot,
            pot_volts_to_position: Linear {
                scale: pot.0,
                offset: pot.1,
            },
            pot_tolerance: tol,
            pot_latency: 0.01,
        };
        let r = LinkKind::Revolute;
        let disk_enc = 7.68574e-3 * DEG;
        let disk = |axis: u8, sign: f64, dac_off: f64, pot_scale: f64, pot_off: f64| {
            act(
                board_b,
                axis,
                r,
                sign * disk_enc,
                (sign * 5242.88, dac_off),
                (sign * 1.90738e-4, -sign * dac_off * 1.90738e-4),
                1.949705,
                0.67,
                (pot_scale * DEG, pot_off * DEG),
                10.0 * DEG,
            )
        };
        let actuators = vec![
            act(
                board_a,
                0,
                r,
                -4.4248e-4 * DEG,
                (-5242.88, 32886.0),
                (-1.90738e-4, 6.2672),
                0.404089,
                1.34,
                (-43.75 * DEG, 99.18 * DEG),
                5.0 * DEG,
            ),
            act(
                board_a,
                1,
                r,
                -4.4248e-4 * DEG,
                (-5242.88, 32933.0),
                (-1.90738e-4, 6.2592),
                0.404089,
                1.34,
                (-28.69 * DEG, 65.13 * DEG),
                5.0 * DEG,
            ),
            act(
                board_a,
                2,
                LinkKind::Prismatic,
                1.29629e-6,
                (5242.88, 32872.0),
                (1.90738e-4, -6.2467),
                0.067828,
                0.67,
                (58.75e-3, -12.41e-3),
                5e-3,
            ),
            disk(3, -1.0, 32830.0, -78.4, 176.0),
            disk(0, 1.0, 32914.0, -79.3, 178.5),
            disk(1, -1.0, 32860.0, -78.9, 177.2),
            disk(2, 1.0, 32845.0, -78.6, 175.4),
        ];
        // the disk actuators: the 4th sits on board A axis 3, the rest on board B axes 0–2
        let mut actuators = actuators;
        actuators[3].board = board_a;
        let k = PsmKinematics::large_needle_driver();
        let names = [
            "outer_yaw",
            "outer_pitch",
            "outer_insertion",
            "outer_roll",
            "outer_wrist_pitch",
            "outer_wrist_yaw",
            "jaw",
        ];
        let vmax = [
            90.0 * DEG,
            90.0 * DEG,
            0.2,
            1080.0 * DEG,
            1080.0 * DEG,
            1080.0 * DEG,
            1080.0 * DEG,
        ];
        let amax = [
            90.0 * DEG,
            90.0 * DEG,
            0.2,
            1080.0 * DEG,
            1080.0 * DEG,
            1080.0 * DEG,
            1080.0 * DEG,
        ];
        let mut joints = Vec::new();
        for i in 0..7 {
            let (kind, lower, upper) = if i < PSM_JOINTS {
                (k.links[i].kind, k.links[i].lower, k.links[i].upper)
            } else {
                (LinkKind::Revolute, k.jaw_limits.0, k.jaw_limits.1)
            };
            joints.push(JointConfig {
                name: names[i].into(),
                kind,
                lower,
                upper,
                max_velocity: vmax[i],
                max_acceleration: amax[i],
            });
        }
        let pid = |kp: f64, ki: f64, kd: f64, il: f64| PidGains {
            kp,
            ki,
            kd,
            deadband: 0.0,
            integral_limit: il,
            feed_forward: 0.0,
            velocity_filter: 0.3,
        };
        let pid = vec![
            pid(60.0, 300.0, 3.0, 1.5),
            pid(60.0, 300.0, 3.0, 1.5),
            pid(1500.0, 8000.0, 60.0, 6.0),
            pid(1.0, 10.0, 0.015, 0.1),
            pid(1.0, 10.0, 0.015, 0.1),
            pid(1.0, 10.0, 0.015, 0.1),
            pid(0.8, 8.0, 0.012, 0.1),
        ];
        Self {
            name: name.into(),
            boards: vec![
                BoardRef {
                    id: board_a,
                    kind: BoardType::Qla,
                },
                BoardRef {
                    id: board_b,
                    kind: BoardType::Qla,
                },
            ],
            actuators,
            coupling: psm_coupling(),
            joints,
            pid,
            kinematics: k,
            homing_goal: None,
            timing: TimingConfig::default(),
            safety: SafetyConfig::default(),
        }
    }

    /// The PSM of [`ArmConfig::psm_default`] on one DQLA board (`board`): actuators 1–4 on axes
    /// 0–3, actuators 5–7 on axes 4–6.
    pub fn psm_dqla(name: &str, board: u8) -> Self {
        let mut c = Self::psm_default(name, board, board);
        for a in c.actuators.iter_mut().skip(4) {
            a.axis += 4;
        }
        c.boards = vec![BoardRef {
            id: board,
            kind: BoardType::Dqla,
        }];
        c
    }

    /// Parses our JSON format; `file` names the source in errors.
    ///
    /// # Errors
    /// [`ConfigError::Parse`] or [`ConfigError::Invalid`] naming the field.
    pub fn from_json_str(text: &str, file: &str) -> Result<Self, ConfigError> {
        let cfg: ArmConfig = parse_json(text, file)?;
        cfg.validate(file)?;
        Ok(cfg)
    }

    /// Reads our JSON format from a file.
    ///
    /// # Errors
    /// [`ConfigError::Read`], [`ConfigError::Parse`], [`ConfigError::Invalid`].
    pub fn from_file(path: impl AsRef<Path>) -> Result<Self, ConfigError> {
        let (text, file) = read(path.as_ref())?;
        Self::from_json_str(&text, &file)
    }

    /// Reads a dVRK `sawRobotIO1394` JSON file (the robot named `robot`, or the first one when
    /// `None`), completing it with the PSM defaults for what the format does not hold.
    ///
    /// # Errors
    /// As [`ArmConfig::from_saw_robot_io_str`].
    pub fn from_saw_robot_io_file(
        path: impl AsRef<Path>,
        robot: Option<&str>,
    ) -> Result<Self, ConfigError> {
        let (text, file) = read(path.as_ref())?;
        Self::from_saw_robot_io_str(&text, &file, robot)
    }

    /// Parses sawRobotIO1394 JSON text (see the module docs for the fields read).
    ///
    /// # Errors
    /// [`ConfigError::Parse`] for malformed JSON or missing fields, [`ConfigError::Invalid`] for
    /// unusable values or an unknown robot name.
    pub fn from_saw_robot_io_str(
        text: &str,
        file: &str,
        robot: Option<&str>,
    ) -> Result<Self, ConfigError> {
        let io: saw::IoFile = parse_json(text, file)?;
        let (ri, r) = match robot {
            Some(name) => io
                .robots
                .iter()
                .enumerate()
                .find(|(_, r)| r.name == name)
                .ok_or_else(|| invalid(file, "robots", format!("no robot named {name:?}")))?,
            None => io
                .robots
                .iter()
                .enumerate()
                .next()
                .ok_or_else(|| invalid(file, "robots", "empty list".into()))?,
        };
        let n = r.actuators.len();
        if n != 7 {
            return Err(invalid(
                file,
                &format!("robots[{ri}].actuators"),
                format!("{n} actuators; a PSM has 7"),
            ));
        }
        let mut boards: Vec<BoardRef> = Vec::new();
        let kind = match r.hardware_version.as_deref() {
            Some("DQLA") => BoardType::Dqla,
            _ => BoardType::Qla,
        };
        let mut cfg = ArmConfig::psm_default(&r.name, 0, 1);
        for (i, a) in r.actuators.iter().enumerate() {
            if !boards.iter().any(|b| b.id == a.board_id) {
                boards.push(BoardRef {
                    id: a.board_id,
                    kind,
                });
            }
            let field = |f: &str| format!("robots[{ri}].actuators[{i}].{f}");
            let c = &mut cfg.actuators[i];
            c.board = a.board_id;
            c.axis = a.axis_id;
            c.kind = match a.kind.as_deref() {
                Some("PRISMATIC") | Some("prismatic") => LinkKind::Prismatic,
                Some("REVOLUTE") | Some("revolute") | None => LinkKind::Revolute,
                Some(other) => {
                    return Err(invalid(file, &field("type"), format!("unknown {other:?}")))
                }
            };
            c.dac = a.drive.amps_to_bits;
            c.adc = a.drive.bits_to_feedback_amps;
            c.effort_to_current = a.drive.nm_to_amps.scale;
            c.max_current = a.drive.maximum_current;
            c.encoder = a.encoder.bits_to_position;
            if let Some(p) = &a.pot {
                c.pot_bits_to_volts = p.bits_to_voltage;
                c.pot_volts_to_position = p.voltage_to_position;
            }
            if let Some(t) = r.potentiometers.as_ref().and_then(|p| p.tolerances.get(i)) {
                c.pot_tolerance = t.distance;
                c.pot_latency = t.latency;
            }
        }
        cfg.boards = boards;
        if let Some(c) = &r.coupling {
            if let Some(m) = &c.actuator_to_joint_position {
                cfg.coupling = m.clone();
            }
        }
        cfg.validate(file)?;
        Ok(cfg)
    }

    /// Checks every value; errors name `file` and the field.
    ///
    /// # Errors
    /// [`ConfigError::Invalid`] for the first unusable value.
    pub fn validate(&self, file: &str) -> Result<(), ConfigError> {
        let bad = |field: String, reason: &str| Err(invalid(file, &field, reason.into()));
        // the first of `fields` (named `prefix` + name) that breaks `rule`
        let check = |prefix: &str, rule: Rule, fields: &[(&str, f64)]| match fields
            .iter()
            .find(|(_, v)| !rule.holds(*v))
        {
            Some((name, _)) => bad(format!("{prefix}{name}"), rule.reason()),
            None => Ok(()),
        };
        let n = self.actuators.len();
        if n == 0 || n > MAX_ACTUATORS {
            return bad("actuators".into(), "needs 1 to 8 actuators");
        }
        if self.boards.is_empty() {
            return bad("boards".into(), "needs at least one board");
        }
        for (i, b) in self.boards.iter().enumerate() {
            if b.id > 15 {
                return bad(format!("boards[{i}].id"), "board ids are 0..=15");
            }
            if self.boards[..i].iter().any(|o| o.id == b.id) {
                return bad(format!("boards[{i}].id"), "duplicate board id");
            }
        }
        for (i, a) in self.actuators.iter().enumerate() {
            let f = |s: &str| format!("actuators[{i}].{s}");
            let Some(b) = self.boards.iter().find(|b| b.id == a.board) else {
                return bad(f("board"), "not listed in boards");
            };
            if a.axis as usize >= b.kind.axes() {
                return bad(f("axis"), "beyond the board's axes");
            }
            if self.actuators[..i]
                .iter()
                .any(|o| o.board == a.board && o.axis == a.axis)
            {
                return bad(f("axis"), "two actuators on one board axis");
            }
            let at = f("");
            let scales = [
                ("encoder", a.encoder),
                ("dac", a.dac),
                ("adc", a.adc),
                ("pot_bits_to_volts", a.pot_bits_to_volts),
                ("pot_volts_to_position", a.pot_volts_to_position),
            ];
            for (name, l) in scales {
                check(
                    &format!("{at}{name}."),
                    Rule::NonZero,
                    &[("scale", l.scale)],
                )?;
                check(
                    &format!("{at}{name}."),
                    Rule::Finite,
                    &[("offset", l.offset)],
                )?;
            }
            check(
                &at,
                Rule::Positive,
                &[
                    ("effort_to_current", a.effort_to_current),
                    ("max_current", a.max_current),
                    ("pot_tolerance", a.pot_tolerance),
                ],
            )?;
            if a.max_current > 6.25 {
                return bad(f("max_current"), "above the QLA's 6.25 A full scale");
            }
            check(&at, Rule::NonNegative, &[("pot_latency", a.pot_latency)])?;
        }
        if self.coupling.len() != n || self.coupling.iter().any(|r| r.len() != n) {
            return bad(
                "coupling".into(),
                "must be a square matrix, one row per actuator",
            );
        }
        if self.coupling.iter().flatten().any(|v| !v.is_finite()) {
            return bad("coupling".into(), "has a non-finite entry");
        }
        let m = nalgebra::DMatrix::from_fn(n, n, |r, c| self.coupling[r][c]);
        if m.determinant().abs() < 1e-9 {
            return bad("coupling".into(), "is singular");
        }
        if self.joints.len() != n {
            return bad("joints".into(), "one joint per coupling row");
        }
        for (i, j) in self.joints.iter().enumerate() {
            let f = |s: &str| format!("joints[{i}].{s}");
            if !(j.lower.is_finite() && j.upper.is_finite() && j.lower < j.upper) {
                return bad(f("lower"), "limits must be finite with lower < upper");
            }
            check(
                &f(""),
                Rule::Positive,
                &[
                    ("max_velocity", j.max_velocity),
                    ("max_acceleration", j.max_acceleration),
                ],
            )?;
        }
        if self.pid.len() != n {
            return bad("pid".into(), "one PID per joint");
        }
        for (i, p) in self.pid.iter().enumerate() {
            let f = |s: &str| format!("pid[{i}].{s}");
            check(
                &f(""),
                Rule::NonNegative,
                &[
                    ("kp", p.kp),
                    ("ki", p.ki),
                    ("kd", p.kd),
                    ("deadband", p.deadband),
                    ("integral_limit", p.integral_limit),
                ],
            )?;
            check(&f(""), Rule::Finite, &[("feed_forward", p.feed_forward)])?;
            if !(p.velocity_filter > 0.0 && p.velocity_filter <= 1.0) {
                return bad(f("velocity_filter"), "must be in (0, 1]");
            }
        }
        if let Some(g) = &self.homing_goal {
            if g.len() != n || g.iter().any(|v| !v.is_finite()) {
                return bad("homing_goal".into(), "one finite value per joint");
            }
        }
        let t = &self.timing;
        check(
            "timing.",
            Rule::Positive,
            &[
                ("period", t.period),
                ("watchdog", t.watchdog),
                ("mv_good_timeout", t.mv_good_timeout),
                ("power_timeout", t.power_timeout),
                ("homing_tolerance", t.homing_tolerance),
                ("homing_timeout", t.homing_timeout),
                ("read_timeout", t.read_timeout),
            ],
        )?;
        if t.period > 0.1 {
            return bad("timing.period".into(), "above 100 ms");
        }
        if t.watchdog * 49.152e6 / 256.0 > 65535.0 {
            return bad(
                "timing.watchdog".into(),
                "above the 16-bit register (341 ms)",
            );
        }
        if t.bias_samples == 0 || t.max_read_failures == 0 {
            return bad("timing.bias_samples".into(), "counts must be ≥ 1");
        }
        let s = &self.safety;
        check(
            "safety.",
            Rule::Positive,
            &[
                ("current_factor", s.current_factor),
                ("current_disabled", s.current_disabled),
                ("temperature_warning", s.temperature_warning),
                ("temperature_error", s.temperature_error),
                ("io_period_factor", s.io_period_factor),
            ],
        )?;
        check(
            "safety.",
            Rule::NonNegative,
            &[("current_margin", s.current_margin)],
        )
    }
}

/// What a numeric config value must be.
#[derive(Debug, Clone, Copy)]
enum Rule {
    Finite,
    NonZero,
    Positive,
    NonNegative,
}

impl Rule {
    fn holds(self, v: f64) -> bool {
        v.is_finite()
            && match self {
                Rule::Finite => true,
                Rule::NonZero => v != 0.0,
                Rule::Positive => v > 0.0,
                Rule::NonNegative => v >= 0.0,
            }
    }
    fn reason(self) -> &'static str {
        match self {
            Rule::Finite => "must be finite",
            Rule::NonZero => "must be finite and non-zero",
            Rule::Positive => "must be positive",
            Rule::NonNegative => "must be finite and ≥ 0",
        }
    }
}

fn invalid(file: &str, field: &str, reason: String) -> ConfigError {
    ConfigError::Invalid {
        file: file.into(),
        field: field.into(),
        reason,
    }
}

fn read(path: &Path) -> Result<(String, String), ConfigError> {
    let file = path.display().to_string();
    match std::fs::read_to_string(path) {
        Ok(t) => Ok((t, file)),
        Err(e) => Err(ConfigError::Read {
            file,
            reason: e.to_string(),
        }),
    }
}

/// Parses JSON, tracking the field path so errors name it.
fn parse_json<T: serde::de::DeserializeOwned>(text: &str, file: &str) -> Result<T, ConfigError> {
    let mut de = serde_json::Deserializer::from_str(text);
    let mut track = serde_path_to_error::Track::new();
    let pd = serde_path_to_error::Deserializer::new(&mut de, &mut track);
    match T::deserialize(pd).and_then(|v| de.end().map(|_| v)) {
        Ok(v) => Ok(v),
        Err(e) => {
            let path = track.path().to_string();
            Err(ConfigError::Parse {
                file: file.into(),
                field: if path.is_empty() { ".".into() } else { path },
                line: e.line(),
                column: e.column(),
                reason: e.to_string(),
            })
        }
    }
}

/// The sawRobotIO1394 JSON schema (the part we read).
mod saw {
    use super::Linear;
    use serde::Deserialize;

    #[derive(Deserialize)]
    pub(super) struct IoFile {
        pub(super) robots: Vec<Robot>,
    }

    #[derive(Deserialize)]
    #[serde(rename_all = "kebab-case")]
    pub(super) struct Robot {
        pub(super) name: String,
        #[serde(default)]
        pub(super) hardware_version: Option<String>,
        pub(super) actuators: Vec<Actuator>,
        #[serde(default)]
        pub(super) potentiometers: Option<Pots>,
        #[serde(default)]
        pub(super) coupling: Option<Coupling>,
    }

    #[derive(Deserialize)]
    #[serde(rename_all = "kebab-case")]
    pub(super) struct Actuator {
        #[serde(alias = "board")]
        pub(super) board_id: u8,
        #[serde(alias = "axis")]
        pub(super) axis_id: u8,
        #[serde(rename = "type", default)]
        pub(super) kind: Option<String>,
        pub(super) drive: Drive,
        pub(super) encoder: Encoder,
        #[serde(default)]
        pub(super) pot: Option<Pot>,
    }

    #[derive(Deserialize)]
    #[serde(rename_all = "kebab-case")]
    pub(super) struct Drive {
        pub(super) amps_to_bits: Linear,
        pub(super) bits_to_feedback_amps: Linear,
        #[serde(alias = "effort-to-current")]
        pub(super) nm_to_amps: Linear,
        pub(super) maximum_current: f64,
    }

    #[derive(Deserialize)]
    #[serde(rename_all = "kebab-case")]
    pub(super) struct Encoder {
        pub(super) bits_to_position: Linear,
    }

    #[derive(Deserialize)]
    #[serde(rename_all = "kebab-case")]
    pub(super) struct Pot {
        pub(super) bits_to_voltage: Linear,
        pub(super) voltage_to_position: Linear,
    }

    #[derive(Deserialize)]
    pub(super) struct Pots {
        #[serde(default)]
        pub(super) tolerances: Vec<Tolerance>,
    }

    #[derive(Deserialize)]
    pub(super) struct Tolerance {
        pub(super) distance: f64,
        pub(super) latency: f64,
    }

    #[derive(Deserialize)]
    #[serde(rename_all = "kebab-case")]
    pub(super) struct Coupling {
        #[serde(default)]
        pub(super) actuator_to_joint_position: Option<Vec<Vec<f64>>>,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn example_file_parses_and_matches_default() {
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/config/psm1-sim.json");
        let cfg = ArmConfig::from_file(path).unwrap();
        assert_eq!(cfg, ArmConfig::psm_default("PSM1", 6, 7));
        // the doc's SI conversion of the encoder scale
        assert!((cfg.actuators[0].encoder.scale - -7.723e-6).abs() < 1e-9);
    }

    #[test]
    fn errors_name_file_and_field() {
        let mut v = serde_json::to_value(ArmConfig::psm_default("PSM1", 0, 1)).unwrap();
        v["actuators"][3]["max_current"] = serde_json::json!(-1.0);
        let e = ArmConfig::from_json_str(&v.to_string(), "x.json").unwrap_err();
        assert!(
            matches!(&e, ConfigError::Invalid { file, field, .. }
            if file == "x.json" && field == "actuators[3].max_current"),
            "{e}"
        );
        v["actuators"][3]["max_current"] = serde_json::json!("big");
        let e = ArmConfig::from_json_str(&v.to_string(), "x.json").unwrap_err();
        assert!(
            matches!(&e, ConfigError::Parse { field, .. }
            if field == "actuators[3].max_current"),
            "{e}"
        );
        let e = ArmConfig::from_file("/nonexistent/psm.json").unwrap_err();
        assert!(matches!(e, ConfigError::Read { .. }));
        let mut c = ArmConfig::psm_default("PSM1", 0, 1);
        c.coupling[3][3] = 0.0;
        let e = c.validate("c").unwrap_err();
        assert!(e.to_string().contains("coupling"), "{e}");
    }

    #[test]
    fn reads_saw_robot_io_json() {
        let deg = DEG;
        let mut acts = Vec::new();
        for i in 0..7 {
            acts.push(serde_json::json!({
                "board-id": if i < 4 { 6 } else { 7 },
                "axis-id": i % 4,
                "type": if i == 2 { "PRISMATIC" } else { "REVOLUTE" },
                "drive": {
                    "amps-to-bits": { "scale": -5242.88, "offset": 32886 },
                    "bits-to-feedback-amps": { "scale": -1.90738e-4, "offset": 6.2672 },
                    "nm-to-amps": { "scale": 0.404089 },
                    "maximum-current": 1.34
                },
                "encoder": { "bits-to-position": { "scale": -4.4248e-4 * deg } },
                "pot": {
                    "bits-to-voltage": { "scale": 6.8665e-5, "offset": 0 },
                    "voltage-to-position": { "scale": -43.75 * deg, "offset": 99.18 * deg }
                }
            }));
        }
        let tol: Vec<_> = (0..7)
            .map(|_| serde_json::json!({"distance": 0.1, "latency": 0.02}))
            .collect();
        let doc = serde_json::json!({"robots": [{
            "name": "PSM1", "hardware-version": "QLA1", "actuators": acts,
            "potentiometers": {"tolerances": tol}
        }]});
        let cfg = ArmConfig::from_saw_robot_io_str(&doc.to_string(), "saw.json", None).unwrap();
        assert_eq!(
            cfg.boards.iter().map(|b| b.id).collect::<Vec<_>>(),
            vec![6, 7]
        );
        assert_eq!(cfg.actuators[2].kind, LinkKind::Prismatic);
        assert_eq!(cfg.actuators[5].board, 7);
        assert_eq!(cfg.actuators[5].axis, 1);
        assert_eq!(cfg.actuators[0].dac.offset, 32886.0);
        assert_eq!(cfg.actuators[6].pot_latency, 0.02);
        let e = ArmConfig::from_saw_robot_io_str(&doc.to_string(), "saw.json", Some("PSM2"))
            .unwrap_err();
        assert!(matches!(e, ConfigError::Invalid { ref field, .. } if field == "robots"));
        let mut broken = doc.clone();
        broken["robots"][0]["actuators"][4]["drive"]
            .as_object_mut()
            .unwrap()
            .remove("maximum-current");
        let e =
            ArmConfig::from_saw_robot_io_str(&broken.to_string(), "saw.json", None).unwrap_err();
        assert!(
            e.to_string().contains("robots[0].actuators[4].drive"),
            "{e}"
        );
    }
}

#[cfg(test)]
mod write_example {
    /// Regenerates `config/psm1-sim.json` from [`super::ArmConfig::psm_default`]:
    /// `cargo test -p dvrk-driver --lib write_psm1_sim_json -- --ignored`.
    #[test]
    #[ignore]
    fn write_psm1_sim_json() {
        // boards 6 and 7: PSM1 in the dVRK numbering (what `mts-sim boards --arm PSM1` serves)
        let cfg = super::ArmConfig::psm_default("PSM1", 6, 7);
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/config/psm1-sim.json");
        std::fs::create_dir_all(concat!(env!("CARGO_MANIFEST_DIR"), "/config")).unwrap();
        std::fs::write(path, serde_json::to_string_pretty(&cfg).unwrap() + "\n").unwrap();
    }
}
