//! IO and control configuration of one arm, in SI units.
//!
//! An [`ArmConfig`] is built from the dVRK's own files, as a lab has them
//! ([`ArmConfig::from_system_file`], [`ArmConfig::from_io_file`], [`ArmConfig::from_dvrk`]; the
//! readers are in [`crate::config`]), or read from our own serde JSON of this type
//! ([`ArmConfig::from_file`]). [`ArmConfig::psm_default`] is the real PSM1 s/n 28007 (its
//! dVRK 2.4 IO file, the sawIntuitiveResearchKit 2.4.0 kinematic, Large Needle Driver and PID
//! files, all built in) on the boards asked for. [`ArmConfig::sources`] names every file a
//! configuration came from, and which were fallbacks.
//!
//! Every error names the file and the field (`actuators[3].encoder.scale`, or for the dVRK's
//! files the path in that file, `robots[0].actuators[3].drive`).
//!
//! ```
//! use dvrk_driver::arm::config::ArmConfig;
//! let cfg = ArmConfig::psm_default("PSM1", 6, 7);
//! cfg.validate("built-in").unwrap();
//! assert_eq!(cfg.actuators.len(), 7);
//! assert_eq!(cfg.serial_number.as_deref(), Some("28007"));
//! let text = serde_json::to_string(&cfg).unwrap();
//! let back = ArmConfig::from_json_str(&text, "inline").unwrap();
//! assert_eq!(back, cfg);
//! ```

use super::kinematics::{LinkKind, PsmKinematics};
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
    /// A dVRK configuration file (IO, arm, kinematic, tool, PID, system, console).
    #[error(transparent)]
    File(#[from] crate::config::FileError),
}

/// One file an [`ArmConfig`] was built from.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ConfigSource {
    /// What it gave: `IO`, `arm`, `kinematic`, `tool`, `PID`, `system`.
    pub what: String,
    /// The file (or the built-in copy, named).
    pub from: String,
    /// Whether it is a built-in fallback, used because no file was given.
    pub fallback: bool,
}

/// `IO /path/to/file.json`, `tool built-in LARGE_NEEDLE_DRIVER_400006 (fallback)`: what it gave,
/// the file, and whether it is a fallback. A width (`{:9}`) pads what it gave, for aligned
/// lists.
impl std::fmt::Display for ConfigSource {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{:w$} {}{}",
            self.what,
            self.from,
            if self.fallback { " (fallback)" } else { "" },
            w = f.width().unwrap_or(0)
        )
    }
}

/// An [`ArmConfig`]'s sources on one line, `; `-separated ([`ArmConfig::sources_line`]).
#[derive(Debug, Clone, Copy)]
pub struct SourcesLine<'a>(&'a [ConfigSource]);

impl std::fmt::Display for SourcesLine<'_> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        for (k, s) in self.0.iter().enumerate() {
            if k > 0 {
                f.write_str("; ")?;
            }
            write!(f, "{s}")?;
        }
        Ok(())
    }
}

impl ConfigSource {
    /// A file given by the user.
    pub fn file(what: &str, from: &str) -> Self {
        Self {
            what: what.into(),
            from: from.into(),
            fallback: false,
        }
    }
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
    /// Largest |pot − encoder| tolerated after biasing, rad or m; 0 disables the check (as the
    /// dVRK's tolerance `distance` 0).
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
    /// Bound on the PID's own effort (P + I + D, before the feed-forward), N·m or N; `None`:
    /// unbounded (sawControllersPID's `pid_max_output`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub max_output: Option<f64>,
    /// Velocity filter: weight of the newest finite-difference sample (0, 1].
    #[serde(default = "default_velocity_filter")]
    pub velocity_filter: f64,
}

/// Weight of the newest velocity sample when a configuration does not say.
pub const DEFAULT_VELOCITY_FILTER: f64 = 0.3;

fn default_velocity_filter() -> f64 {
    DEFAULT_VELOCITY_FILTER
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
    /// Serial number of the arm (from its IO file).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub serial_number: Option<String>,
    /// The files this configuration was built from (empty for our own JSON format).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub sources: Vec<ConfigSource>,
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
    /// The files this configuration was built from, on one line (`IO …; arm …; tool … (fallback)`).
    pub fn sources_line(&self) -> SourcesLine<'_> {
        SourcesLine(&self.sources)
    }

    /// The real PSM1 s/n 28007 on two QLA boards (`board_a`: actuators 1–4, `board_b`: 5–7):
    /// its dVRK 2.4 IO file and the sawIntuitiveResearchKit 2.4.0 kinematic, Large Needle Driver
    /// 400006 and PID files, built into this crate (`dvrk-driver/config/dvrk/`), with the board
    /// ids 6 and 7 of the file replaced by `board_a` and `board_b`.
    pub fn psm_default(name: &str, board_a: u8, board_b: u8) -> Self {
        use crate::config::build::{PSM1_28007_IO, PSM1_28007_IO_NAME};
        // the built-in files are constant data, loaded by the tests of `crate::config`
        let mut c = Self::from_io_str(PSM1_28007_IO, PSM1_28007_IO_NAME, None)
            .expect("the built-in PSM1 28007 files are valid");
        let map = |id: u8| if id == 6 { board_a } else { board_b };
        for a in &mut c.actuators {
            a.board = map(a.board);
        }
        for b in &mut c.boards {
            b.id = map(b.id);
        }
        if board_a == board_b {
            c.boards.truncate(1);
        }
        c.name = name.into();
        if (board_a, board_b) != (6, 7) {
            if let Some(s) = c.sources.first_mut() {
                s.from = format!("{} (boards 6, 7 as {board_a}, {board_b})", s.from);
            }
        }
        c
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
                ],
            )?;
            check(
                &at,
                Rule::NonNegative,
                &[("pot_tolerance", a.pot_tolerance)],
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
            if let Some(m) = p.max_output {
                check(&f(""), Rule::NonNegative, &[("max_output", m)])?;
            }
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn psm_default_is_the_real_psm1_on_the_boards_asked_for() {
        let c = ArmConfig::psm_default("PSM2", 8, 9);
        assert_eq!(c.name, "PSM2");
        assert_eq!(
            c.boards.iter().map(|b| b.id).collect::<Vec<_>>(),
            vec![8, 9]
        );
        assert_eq!(c.actuators[3].board, 8);
        assert_eq!(c.actuators[4].board, 9);
        // sawRobotIO1394-PSM1-28007.json, actuator 0
        assert_eq!(c.actuators[0].dac.offset, 33032.43877763718);
        assert_eq!(c.actuators[0].encoder.scale, -7.722695805e-06);
        // actuators 4 and 5 have opposite signs in the real file
        assert!(c.actuators[4].encoder.scale < 0.0 && c.actuators[5].encoder.scale > 0.0);
        assert!(c.sources.iter().any(|s| s.what == "tool" && s.fallback));
        let d = ArmConfig::psm_dqla("PSM1", 6);
        assert_eq!(d.boards.len(), 1);
        d.validate("dqla").unwrap();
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
}
