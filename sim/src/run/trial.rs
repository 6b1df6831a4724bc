//! One trial of the four-throw task, and many of them.

use super::bridge::SceneBridge;
use super::calibration::{
    calibrate_cached, workspace_residual, CalibrationError, CalibrationSession,
};
use super::crtk::{CrtkError, CrtkLink, CrtkOptions};
use super::driver::{DriverLab, DriverLabError, IoReport, LabEvent, LabPort, LabSpec};
use super::hand_eye::{self, RegistrationPlan};
use super::lab::{LabAudit, LabInputs, Truth};
use super::surgeon::{clicked_wound, Clicks, SurfaceSource, WoundSource};
use crate::plant::{ErrorProfile, JawMechanics, ModelledJawArm};
use crate::render::{self, SceneFeed, SharedFeed, SharedScene, SimStereoCamera};
use crate::scenario::Scenario;
use crate::world::{self, ArmInput, SutureIntent, World, WorldConfig};
use dvrk_driver::arm::kinematics::LND_JAW_LENGTH;
use mts_fsm::{
    ArcPlanner, Manipulator, NeedlePerception, OpenLoopPerception, Role, RunReport, SurgeonInput,
    TaskConfig, TaskStatus, ThrowPlanner,
};
use mts_hal::mock::{IdealArm, ManualClock};
use mts_hal::{Clock, Gripper, HalError, RobotRegistration, StereoCamera};
use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use needle_tracker::WoundTraceConfig;
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

/// Which arms the task drives.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum ArmBackend {
    /// Ideal kinematic arms (the HAL's ideal arm) with a seeded kinematic error.
    Kinematic,
    /// The dVRK driver over UDP to simulated QLA boards with PSM physics.
    Driver,
    /// The driver's arms served in-process as the dVRK's CRTK topics over ROS 2 (DDS), driven
    /// through CRTK clients ([`super::crtk`]; where: [`RunOptions::crtk`]).
    Crtk,
}

impl ArmBackend {
    /// Whether the arms are the driver lab's (simulated boards behind `dvrk-driver`): the
    /// driver's and the CRTK arms.
    pub fn drives_boards(self) -> bool {
        matches!(self, ArmBackend::Driver | ArmBackend::Crtk)
    }
}

/// Where needle pose estimates come from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum PerceptionBackend {
    /// The stereo tracker on the rendered images (`needle-tracker`).
    Tracker,
    /// Open loop: the pose predicted from kinematics and the grasp belief (no camera).
    OpenLoop,
}

/// Which planner plans the throws.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
pub enum PlannerBackend {
    /// Sequential convex programming over SE(3) (`needle-planner`): the needle's natural arc
    /// where one fits the bite, else a steered path.
    Scp,
    /// Constant-curvature arcs (the state machine's fallback planner).
    Arc,
}

/// Everything a run is told.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunOptions {
    /// Seed of the first trial; trial `k` uses `seed + k`.
    pub seed: u64,
    /// Number of trials.
    pub trials: usize,
    /// Wound translations along the wound axis, m, cycled over the trials (the report: −3…6 mm).
    pub translations: Vec<f64>,
    /// SNAP on both jaws (`false`: flat needle drivers).
    pub snap: bool,
    /// The arms' pose-varying error sources (`crate::plant::errors`); the constant terms are
    /// the two fields below ([`RunOptions::with_errors`] sets all three from a profile).
    #[serde(default)]
    pub errors: ErrorProfile,
    /// Constant kinematic error of each arm (1σ per axis of the tool-tip offset, in the tool
    /// frame), m and rad.
    pub kinematic_error: (f64, f64),
    /// Camera-to-robot registration error (1σ per axis), m and rad: used only with
    /// [`Self::ideal_camera`] (the lab's registration is estimated, its error is what it is).
    pub registration_error: (f64, f64),
    /// The camera as the old simulated lab had it: the renderer's own calibration, a drawn
    /// registration error, no latency, the world's wound line (for measuring what the honest
    /// camera costs). `false` (the default): calibration and registration estimated, frames a
    /// latency late, the wound clicked.
    pub ideal_camera: bool,
    /// Delay from a frame's exposure to its delivery, s (the lab camera runs at 30 fps).
    pub camera_latency: f64,
    /// Robot top speed, m/s (the report: 0.03).
    pub speed: f64,
    /// What is sutured (phantom, wound, needle, suture, camera), cycled over the trials: trial
    /// `k` runs `scenarios[k % len]`. The scenarios' error levels are not read here (the run's
    /// are `kinematic_error` and `registration_error`; `mts-sim run` sets those from them).
    pub scenarios: Vec<Scenario>,
    /// Arms.
    pub arms: ArmBackend,
    /// Wall clock in real time instead of lockstep (driver and CRTK arms only).
    pub real_time: bool,
    /// Where the CRTK arms are served (CRTK arms only): namespaces, DDS domain.
    #[serde(default)]
    pub crtk: CrtkOptions,
    /// How the driver reaches the simulated boards (driver arms only).
    #[serde(default)]
    pub port: LabPort,
    /// The arms' real-time protocol by the dVRK's name (`--protocol`: `sequential-read-write` /
    /// `srw`, `sequential-read-broadcast-write` / `srbw`, `broadcast-query-read-write` / `bqrw`;
    /// driver and CRTK arms only). `None`: the dVRK 2.4's default, broadcast-query-read-write,
    /// where the boards and the port support it, else the next slower one; asked for and not
    /// supported, the lab's set-up fails (as the dVRK exits).
    #[serde(default)]
    pub protocol: Option<String>,
    /// Faults injected on the driver's port (`--faults`, e.g. `loss=0.01,delay=2ms@0.01`;
    /// driver arms only).
    #[serde(default)]
    pub faults: Option<String>,
    /// Capture the driver's port to this pcap file (trial *k* of several: `NAME-k.pcap`).
    #[serde(default)]
    pub pcap: Option<std::path::PathBuf>,
    /// Faults of the lab played during the task: host stalls, board reboots (driver arms
    /// only; [`LabEvent`]).
    #[serde(default)]
    pub lab_events: Vec<LabEvent>,
    /// Perception.
    pub perception: PerceptionBackend,
    /// Planner.
    pub planner: PlannerBackend,
    /// Number of worker threads for many trials.
    pub jobs: usize,
    /// Free-space hand-offs before the first throw that measure the left arm's error
    /// (`TaskConfig::handling.calibration_rounds`; 0 = none).
    pub calibration_rounds: u32,
    /// The state machine reads each jaw's angle after it closes on the needle
    /// (`HandlingConfig::jaw_sensing`; `false`: it never looks).
    #[serde(default = "yes")]
    pub jaw_sensing: bool,
    /// The lab traces the wound's line in the images from the surgeon's clicks
    /// ([`needle_tracker::trace_wound`]; `false`: the smoothed clicks are the line).
    #[serde(default = "yes")]
    pub wound_trace: bool,
    /// Random walk of the arm errors per estimate the FSM's belief allows (1σ per axis), m and
    /// rad. `None`: by backend ([`default_belief_drift`]).
    pub belief_drift: Option<(f64, f64)>,
    /// IO files of the driver arms (`--io-config`, matched by robot name); empty: the repo's
    /// copies of the real PSM1 28007 and PSM2 27374 files ([`super::driver::lab_arm_configs`]).
    pub io_configs: Vec<std::path::PathBuf>,
    /// Record both arms' measured joints every this many seconds of task time into the trial's
    /// [`TrialResult::joint_log`] (`--joint-log SECONDS`); `None`: no log.
    #[serde(default)]
    pub joint_log: Option<f64>,
    /// The operator's own settings of the state machine (`--task-set insertion.horizon=2`):
    /// dotted paths into [`TaskConfig`]'s JSON form with their new values, applied last, over
    /// what the runner sets ([`apply_task_settings`]). They show in the lab audit's
    /// `config_changes` like any other choice.
    #[serde(default)]
    pub task_settings: Vec<(String, serde_json::Value)>,
    /// Save the stereo pairs the perception fails on, with the state machine's prediction and
    /// the calibration, into `DIR/trial-SEED/` (`--save-lost-frames DIR`; see
    /// [`super::lost_frames`]); `None`: nothing saved.
    #[serde(default)]
    pub lost_frames: Option<std::path::PathBuf>,
    /// Record each trial as MCAP to this file (`--record FILE.mcap`; trial *k* of several:
    /// `NAME-k.mcap`; [`super::recording`]); `None`: no recording.
    #[serde(default)]
    pub record: Option<std::path::PathBuf>,
}

/// `cfg` with each `(path, value)` of `settings` set: `path` names a field of [`TaskConfig`]'s
/// JSON form by its dotted keys (`belief.in_tissue_noise`), `value` replaces it whole.
///
/// # Errors
/// [`RunError::Option`] (field `task_settings`) naming the setting: a path that is not a field
/// of the configuration, or a value of the wrong type.
pub fn apply_task_settings(
    cfg: &TaskConfig,
    settings: &[(String, serde_json::Value)],
) -> Result<TaskConfig, RunError> {
    let bad = |reason: String| RunError::Option {
        field: "task_settings",
        reason,
    };
    if settings.is_empty() {
        return Ok(cfg.clone());
    }
    let mut value =
        serde_json::to_value(cfg).map_err(|e| bad(format!("configuration to JSON: {e}")))?;
    for (path, v) in settings {
        let mut node = &mut value;
        let mut at = String::new();
        for key in path.split('.') {
            let here = if at.is_empty() {
                "the task configuration".to_string()
            } else {
                format!("`{at}`")
            };
            let serde_json::Value::Object(map) = node else {
                return Err(bad(format!("`{path}`: {here} has no fields")));
            };
            if !map.contains_key(key) {
                let mut known: Vec<&str> = map.keys().map(String::as_str).collect();
                known.sort_unstable();
                return Err(bad(format!(
                    "`{path}`: {here} has no field `{key}` (it has: {})",
                    known.join(", ")
                )));
            }
            let Some(next) = map.get_mut(key) else {
                return Err(bad(format!("`{path}`: no field `{key}`")));
            };
            node = next;
            if !at.is_empty() {
                at.push('.');
            }
            at.push_str(key);
        }
        *node = v.clone();
    }
    serde_json::from_value(value).map_err(|e| {
        let names: Vec<&str> = settings.iter().map(|(p, _)| p.as_str()).collect();
        bad(format!("{}: {e}", names.join(", ")))
    })
}

fn yes() -> bool {
    true
}

/// The belief drift the main job gives each arm backend, (m, rad) per estimate: the ideal arms'
/// error is one fixed pose (a small walk: 0.02 mm / 0.05°, [`BeliefConfig`]'s default); the
/// driver's is made of joint offsets whose effect on the jaw changes with the wrist's pose
/// (1° on each wrist joint: tenths of a degree as the pull turns the wrist), 0.05 mm / 0.3°
/// (measured in BENCHMARKS.md: it mattered before the pull followed the insertion's channel,
/// 70 % → 85 % four-throw on 20 trials; now within the noise of the small walk).
///
/// [`BeliefConfig`]: mts_fsm::belief::BeliefConfig
pub fn default_belief_drift(arms: ArmBackend) -> (f64, f64) {
    match arms {
        ArmBackend::Kinematic => (0.02e-3, 0.05f64.to_radians()),
        ArmBackend::Driver | ArmBackend::Crtk => (0.05e-3, 0.3f64.to_radians()),
    }
}

impl Default for RunOptions {
    fn default() -> Self {
        Self {
            seed: 1,
            trials: 1,
            translations: vec![0.0],
            snap: true,
            errors: ErrorProfile::Today,
            kinematic_error: (1.0e-3, 1f64.to_radians()),
            registration_error: (1.0e-3, 1f64.to_radians()),
            speed: 0.03,
            scenarios: vec![Scenario::default()],
            arms: ArmBackend::Driver,
            real_time: false,
            crtk: CrtkOptions::default(),
            port: LabPort::Udp,
            protocol: None,
            faults: None,
            pcap: None,
            lab_events: Vec::new(),
            perception: PerceptionBackend::Tracker,
            planner: PlannerBackend::Scp,
            jobs: 1,
            calibration_rounds: 1,
            jaw_sensing: true,
            wound_trace: true,
            belief_drift: None,
            io_configs: Vec::new(),
            task_settings: Vec::new(),
            joint_log: None,
            lost_frames: None,
            record: None,
            ideal_camera: false,
            camera_latency: 1.0 / 30.0,
        }
    }
}

impl RunOptions {
    /// These options with the error profile `profile`: its pose-varying terms and its constant
    /// kinematic and registration errors.
    pub fn with_errors(mut self, profile: ErrorProfile) -> Self {
        let l = profile.levels();
        self.errors = profile;
        self.kinematic_error = l.kinematic;
        self.registration_error = l.registration;
        self
    }

    /// The scenario trial `trial` runs.
    pub fn scenario_of(&self, trial: usize) -> &Scenario {
        static DEFAULT: std::sync::OnceLock<Scenario> = std::sync::OnceLock::new();
        match self.scenarios.len() {
            0 => DEFAULT.get_or_init(Scenario::default),
            n => &self.scenarios[trial % n],
        }
    }

    /// Checks every field a trial uses.
    ///
    /// # Errors
    /// [`RunError::Option`] naming the first bad field.
    pub fn validate(&self) -> Result<(), RunError> {
        let bad = |field: &'static str, reason: String| Err(RunError::Option { field, reason });
        let positive = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                bad(field, format!("{v} must be finite and > 0"))
            }
        };
        let non_negative = |field: &'static str, v: f64| {
            if v.is_finite() && v >= 0.0 {
                Ok(())
            } else {
                bad(field, format!("{v} must be finite and ≥ 0"))
            }
        };
        if self.trials == 0 {
            return bad("trials", "at least one trial".into());
        }
        if let Some(t) = self.translations.iter().find(|t| !t.is_finite()) {
            return bad("translations", format!("{t} is not finite"));
        }
        non_negative("kinematic_error.0", self.kinematic_error.0)?;
        non_negative("kinematic_error.1", self.kinematic_error.1)?;
        non_negative("registration_error.0", self.registration_error.0)?;
        non_negative("registration_error.1", self.registration_error.1)?;
        if let Some((lin, ang)) = self.belief_drift {
            non_negative("belief_drift.0", lin)?;
            non_negative("belief_drift.1", ang)?;
        }
        non_negative("camera_latency", self.camera_latency)?;
        if let Some(every) = self.joint_log {
            positive("joint_log", every)?;
        }
        apply_task_settings(&TaskConfig::default(), &self.task_settings)?;
        positive("speed", self.speed)?;
        if let Some(f) = &self.faults {
            if let Err(e) = f.parse::<dvrk_driver::transport::fault::FaultConfig>() {
                return bad("faults", e.to_string());
            }
        }
        if let Some(p) = &self.protocol {
            if let Err(e) = p.parse::<dvrk_driver::board::rt::RtProtocol>() {
                return bad("protocol", format!("{p:?}: {e}"));
            }
            if !self.arms.drives_boards() {
                return bad(
                    "protocol",
                    "--protocol is the driver's real-time protocol: use the driver or CRTK arms"
                        .into(),
                );
            }
        }
        for e in &self.lab_events {
            if let Err(r) = e.kind.validate() {
                return bad("lab_events", r);
            }
        }
        let port_opts = self.faults.is_some()
            || self.pcap.is_some()
            || self.port != LabPort::Udp
            || !self.lab_events.is_empty();
        if port_opts && !self.arms.drives_boards() {
            return bad(
                "faults",
                "--port, --faults and --pcap act on the driver's port: use the driver arms".into(),
            );
        }
        if self.scenarios.is_empty() {
            return bad("scenarios", "at least one scenario".into());
        }
        for s in &self.scenarios {
            s.validate().map_err(|e| RunError::Option {
                field: "scenarios",
                reason: format!("{}: {e}", s.name),
            })?;
        }
        if self.arms == ArmBackend::Crtk {
            if let Err(r) = self.crtk.validate() {
                return bad("crtk", r);
            }
        }
        if self.real_time && !self.arms.drives_boards() {
            return bad(
                "real_time",
                "real time needs the driver arms (kinematic arms only run lockstep)".into(),
            );
        }
        Ok(())
    }
}

/// Why a trial could not run (failures *during* the task are results, not errors).
#[derive(Debug, thiserror::Error)]
pub enum RunError {
    /// A run option is out of range.
    #[error("option {field}: {reason}")]
    Option {
        /// The field of [`RunOptions`].
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// The world refused its configuration.
    #[error("world: {0}")]
    World(#[from] world::WorldError),
    /// The renderer refused its rig or scene.
    #[error("render: {0}")]
    Render(#[from] render::RenderError),
    /// The state machine refused its set-up.
    #[error("state machine: {0}")]
    Task(#[from] mts_fsm::TaskError),
    /// An arm failed while the runner read its true state.
    #[error("arm {arm}: {error}")]
    Arm {
        /// Which arm.
        arm: &'static str,
        /// The HAL error.
        error: mts_hal::HalError,
    },
    /// The dVRK-driver backend could not be set up (boards, sockets, IO loop, homing).
    #[error("driver backend: {0}")]
    Driver(#[from] DriverLabError),
    /// The CRTK arms could not be set up, or DDS stopped delivering.
    #[error("CRTK arms: {0}")]
    Crtk(#[from] CrtkError),
    /// The run's recording (`--record`) could not be written.
    #[error("{0}")]
    Record(#[from] super::recording::RecordingError),
    /// The lab's stereo calibration failed.
    #[error("stereo calibration: {0}")]
    Calibration(#[from] CalibrationError),
    /// The lab's camera-to-robot registration failed.
    #[error("camera-to-robot registration: {0}")]
    Registration(String),
    /// The requested backend is not available in this build.
    #[error("{0}")]
    Unavailable(String),
}

/// The task's clock and how the runner moves it on by one control period.
enum Stepper {
    /// Kinematic arms: a manual clock the runner advances.
    Manual(Arc<ManualClock>),
    /// Driver arms: the IO loop's lockstep clock; advancing waits for the loop to get there.
    Port(dvrk_driver::arm::psm::PortClock),
    /// CRTK arms: the same clock, the server's messages delivered on the way
    /// ([`CrtkLink::advance`]).
    Crtk(CrtkLink),
}

impl Stepper {
    fn clock(&self) -> Arc<dyn Clock> {
        match self {
            Stepper::Manual(c) => c.clone(),
            Stepper::Port(c) => Arc::new(c.clone()),
            Stepper::Crtk(l) => Arc::new(l.clock()),
        }
    }
    fn advance(&self, d: Duration) -> Result<(), RunError> {
        match self {
            Stepper::Manual(c) => c.advance(d),
            Stepper::Port(c) => c.sleep_until(c.now() + d),
            Stepper::Crtk(l) => l.advance(d)?,
        }
        Ok(())
    }
}

/// One needle estimate the state machine accepted, judged against the world's truth.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PerceptionSample {
    /// Task time of the estimate, s.
    pub time: f64,
    /// The state that asked for it (e.g. `"s2 insert/advance"`).
    pub state: String,
    /// How old the estimate's frame was when the machine got it, s.
    pub age: f64,
    /// Tip `N_T` position error of the estimate against the needle when its frame was exposed, m
    /// (the estimate carried from the task's frame into the true camera frame by
    /// [`LabRecord::estimated_in_camera`]).
    pub estimate_tip_error: f64,
    /// Needle frame rotation error of the estimate, rad.
    pub estimate_rotation_error: f64,
    /// The estimate's tip minus the true tip, in the true left camera's axes, m.
    #[serde(default)]
    pub estimate_tip_offset: [f64; 3],
    /// Tip position error of the machine's belief after it used the estimate, m (the holding
    /// arm's corrected kinematics and grasp belief).
    pub belief_tip_error: f64,
    /// Needle frame rotation error of the belief, rad.
    pub belief_rotation_error: f64,
}

/// One grasp as the world saw it close, against where the state machine aimed it: the true
/// jaw relative to the true needle, against the jaw the machine believed relative to the needle
/// pose it aimed at (frame-free: the calibration's rigid offset cancels).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GraspAimSample {
    /// Task time of the grasp, s.
    pub time: f64,
    /// The state that closed the jaw.
    pub state: String,
    /// `"right"` or `"left"`.
    pub arm: String,
    /// Arc parameter at which the world's jaw took the needle, rad.
    pub grasp_s: f64,
    /// Where the true jaw sat relative to the needle against where the machine believed its
    /// jaw sat relative to the needle it aimed at: position (m, at the jaw origin) and rotation
    /// (rad).
    pub aim_error: (f64, f64),
    /// The same with the arm's reported jaw, uncorrected by the machine's error belief.
    pub raw_error: (f64, f64),
    /// The aim error as a motion of the believed jaw, in its own axes: translation (m) and
    /// rotation vector (rad), `[x, y, z, rx, ry, rz]`.
    #[serde(default)]
    pub aim_offset: [f64; 6],
}

/// Tip position error (m) and needle-frame rotation error (rad) of `estimate` against `truth`.
fn needle_errors(
    needle: &mts_hal::SutureNeedle,
    estimate: &Isometry3<f64>,
    truth: &Isometry3<f64>,
) -> (f64, f64) {
    let tip = needle.tip_in_needle();
    let dt = ((estimate * tip).translation.vector - (truth * tip).translation.vector).norm();
    let dr = estimate.rotation.angle_to(&truth.rotation);
    (dt, dr)
}

/// What one trial produced.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct TrialResult {
    /// Trial number (0-based).
    pub trial: usize,
    /// Seed.
    pub seed: u64,
    /// Name of the scenario the trial ran.
    pub scenario: String,
    /// Wound translation along its axis, m.
    pub translation: f64,
    /// Four-throw success: the task completed every throw and the world agrees each throw
    /// crossed the wound, entered and came out within tolerance of its intended bite, and held
    /// its thread ([`world::judge`]).
    pub success: bool,
    /// Throws completed by the world's judgement.
    pub throws_completed: usize,
    /// Throws attempted.
    pub throws_attempted: usize,
    /// The failure mode of the first failed throw ("N.I.", "G.P.", "H.O."), as the world judges
    /// it by what physically happened ([`world::judge`]).
    pub failure_mode: Option<String>,
    /// The state machine's own view of its first failure ("N.I.", "G.P.", "H.O.", ...).
    #[serde(default)]
    pub fsm_failure_mode: Option<String>,
    /// The state machine's own report.
    pub task: RunReport,
    /// The world's records of each throw (ground truth).
    pub world_throws: Vec<world::ThrowRecord>,
    /// World outcome of each throw.
    pub world_outcomes: Vec<world::ThrowOutcome>,
    /// Every world event (grasps, releases, entries, exits, drops, tears), in order, on the
    /// world's clock (which includes the arms' set-up: subtract [`Self::task_start`] to compare
    /// with the task's transitions).
    pub world_events: Vec<world::WorldEvent>,
    /// The left camera (the task's frame) in the world.
    pub camera_in_world: Isometry3<f64>,
    /// World clock time at which the task started, s (0 on ideal arms; the driver's set-up
    /// — power, bias, homing — comes before it).
    pub task_start: f64,
    /// Simulated task time, s.
    pub sim_time: f64,
    /// Wall time of the trial, s.
    pub wall_time: f64,
    /// Frames rendered.
    pub frames: u64,
    /// Every accepted needle estimate against the truth (empty in open loop).
    pub perception: Vec<PerceptionSample>,
    /// Every grasp the world saw close, against the machine's aim.
    #[serde(default)]
    pub grasp_aims: Vec<GraspAimSample>,
    /// The driver's IO loop over the trial (driver arms): cycles, missed deadlines, retries,
    /// rejected and stale answers, watchdog events, faults injected.
    #[serde(default)]
    pub io: Option<IoReport>,
    /// How well the lab's calibration, registration and clicked wound came out.
    pub lab: LabRecord,
    /// Both arms' measured joints through the task ([`RunOptions::joint_log`]; empty without).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub joint_log: Vec<JointLogRow>,
}

/// One row of a trial's joint log.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct JointLogRow {
    /// Task time, s.
    pub time: f64,
    /// The state machine's state.
    pub state: String,
    /// The right arm's measured joints (rad, m; the jaw last), as its `measured_js` reports.
    pub right: Vec<f64>,
    /// The left arm's.
    pub left: Vec<f64>,
}

/// The lab's set-up as it came out in one trial, against the world's truth (zeros with
/// [`RunOptions::ideal_camera`]).
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct LabRecord {
    /// RMS reprojection error of the left, right and stereo calibrations, px.
    pub calibration_rms_px: [f64; 3],
    /// RMS residual of each arm's registration fit (right, left), m.
    pub registration_rms: [f64; 2],
    /// Poses at which each arm's bead was seen.
    pub registration_poses: [usize; 2],
    /// The registration's true error per arm: where the task believes the workspace centre is
    /// (mm) and the rotation (degrees).
    pub registration_error_mm_deg: [[f64; 2]; 2],
    /// Largest distance of a point of the task's wound line from the true centre line, mm (the
    /// line as the task has it, in the estimated camera frame, against the truth in the true
    /// one: includes the estimated calibration's rigid offset, which moves the needle's estimates
    /// alike).
    pub wound_error_mm: f64,
    /// With that offset removed (the line carried by `estimated_in_camera`), what the bites
    /// inherit: the largest distance of the line's interior points from the true centre line
    /// (across the wound), and of its two ends from the true ends, mm.
    #[serde(default)]
    pub wound_error_task_mm: [f64; 2],
    /// Why the wound's line is the smoothed clicks and not traced in the images, when it is.
    #[serde(default)]
    pub wound_fallback: Option<String>,
    /// How far the trace in the images moved the clicked line, at most, mm.
    #[serde(default)]
    pub wound_trace_moved_mm: f64,
    /// Angle between the surface normal the task is told and the true one, degrees.
    pub surface_normal_error_deg: f64,
    /// Pixels the stereo pair aligned to measure the surface plane (0: the clicks' plane was
    /// kept, see `surface_fallback`).
    #[serde(default)]
    pub surface_samples: usize,
    /// The measured plane's own uncertainty: its normal (degrees) and its distance at the
    /// wound (mm), one standard deviation.
    #[serde(default)]
    pub surface_sigma_deg_mm: [f64; 2],
    /// Why the stereo measurement of the surface failed, when it did.
    #[serde(default)]
    pub surface_fallback: Option<String>,
    /// How far the estimated stereo calibration bends space in a 40 mm box around the
    /// workspace centre, beyond a rigid transform: RMS and largest residual, mm
    /// ([`super::calibration::workspace_residual`]).
    #[serde(default)]
    pub calibration_residual_mm: [f64; 2],
    /// The rigid transform that best carries the task's frame (the left camera as the
    /// estimated calibration triangulates it) onto the true left camera frame
    /// ([`super::calibration::WorkspaceFit`]): for judging the task's plans and estimates in
    /// the world, never handed to the task. `None` with the renderer's calibration.
    #[serde(default)]
    pub estimated_in_camera: Option<Isometry3<f64>>,
}

/// The error belief's prior for a noise level `(m, rad)`: the level, at least 0.1 mm / 0.1°.
fn prior_sigma((lin, ang): (f64, f64)) -> mts_fsm::belief::PoseSigma {
    mts_fsm::belief::PoseSigma {
        translation: lin.max(1e-4),
        rotation: ang.max(0.1f64.to_radians()),
    }
}

fn gaussian(rng: &mut ChaCha8Rng, std: f64) -> f64 {
    // Box–Muller: two uniforms → one standard normal
    let u1: f64 = rng.random::<f64>().max(1e-300);
    let u2: f64 = rng.random::<f64>();
    std * (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
}

fn pose_error(rng: &mut ChaCha8Rng, (lin, ang): (f64, f64)) -> Isometry3<f64> {
    let t = Vector3::new(gaussian(rng, lin), gaussian(rng, lin), gaussian(rng, lin));
    let r = Vector3::new(gaussian(rng, ang), gaussian(rng, ang), gaussian(rng, ang));
    Isometry3::from_parts(Translation3::from(t), UnitQuaternion::from_scaled_axis(r))
}

/// A tool-tip pose at `tip` whose jaw axis (`z`) points from `base` towards `tip`.
fn tool_pose(base: &Point3<f64>, tip: &Point3<f64>) -> Isometry3<f64> {
    let z = (tip - base).normalize();
    let x0 = Vector3::z().cross(&z);
    let x = if x0.norm() > 1e-6 {
        x0.normalize()
    } else {
        Vector3::x()
    };
    let y = z.cross(&x);
    Isometry3::from_parts(
        Translation3::from(tip.coords),
        UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[x, y, z])),
    )
}

/// Where a running trial is, reported about once per simulated second.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialProgress {
    /// Trial number (0-based).
    pub trial: usize,
    /// Current throw (0-based).
    pub throw: usize,
    /// Throws of the trial's scenario.
    pub throws: usize,
    /// The state machine's state, e.g. `s2 insert/follow`.
    pub state: String,
    /// Simulated time, s.
    pub sim_time: f64,
}

/// Runs one trial.
///
/// # Errors
/// [`RunError`] if the simulated lab cannot be set up; anything that goes wrong during the task
/// is part of the result.
pub fn run_trial(opts: &RunOptions, trial: usize) -> Result<TrialResult, RunError> {
    run_trial_observed(opts, trial, &|_| {})
}

/// [`run_trial`], calling `observe` about once per simulated second.
///
/// # Errors
/// As [`run_trial`].
pub fn run_trial_observed(
    opts: &RunOptions,
    trial: usize,
    observe: &dyn Fn(&TrialProgress),
) -> Result<TrialResult, RunError> {
    match trial_inner(opts, trial, observe, false)? {
        Outcome::Ran(t) => Ok(*t),
        Outcome::Audited(_) => Err(RunError::Unavailable(
            "the trial stopped at its set-up".into(),
        )),
    }
}

/// Sets trial `trial` up as [`run_trial`] does (world, arms, the lab's calibration,
/// registration and clicked wound) and returns what the state machine would be handed, with the
/// world's truth beside it and the lab's record, without running the task.
///
/// # Errors
/// As [`run_trial`].
pub fn audit_trial(opts: &RunOptions, trial: usize) -> Result<(LabAudit, LabRecord), RunError> {
    match trial_inner(opts, trial, &|_| {}, true)? {
        Outcome::Audited(a) => Ok(*a),
        Outcome::Ran(_) => Err(RunError::Unavailable(
            "the trial ran instead of stopping".into(),
        )),
    }
}

/// What [`trial_inner`] ends with.
enum Outcome {
    Ran(Box<TrialResult>),
    Audited(Box<(LabAudit, LabRecord)>),
}

/// The accuracy the lab states for its camera-to-robot registration (the error belief's prior
/// when the registration is estimated): measured over the lab's procedure (BENCHMARKS.md).
pub const LAB_REGISTRATION_PRIOR: mts_fsm::belief::PoseSigma = mts_fsm::belief::PoseSigma {
    translation: 1.0e-3,
    rotation: 0.017_453_292_519_943_295,
};

fn trial_inner(
    opts: &RunOptions,
    trial: usize,
    observe: &dyn Fn(&TrialProgress),
    audit_only: bool,
) -> Result<Outcome, RunError> {
    opts.validate()?;
    let wall = Instant::now();
    let seed = opts.seed.wrapping_add(trial as u64);
    let translation = if opts.translations.is_empty() {
        0.0
    } else {
        opts.translations[trial % opts.translations.len()]
    };
    let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6d74_735f_7275_6e00);
    let scenario = opts.scenario_of(trial);

    // --- the world of the scenario, with the wound moved along its axis
    let mut wcfg = WorldConfig::with_snap(opts.snap);
    if opts.arms.drives_boards() {
        // the dVRK 2.x tool tip (`measured_cp`) is the wrist-yaw frame: the jaw is the Large
        // Needle Driver's jaw length beyond it
        for a in &mut wcfg.arms {
            a.jaw_in_tip = Isometry3::translation(0.0, 0.0, LND_JAW_LENGTH) * a.jaw_in_tip;
        }
    }
    wcfg.seed = seed;
    wcfg.registration_error = world::PoseNoise::from_mm_deg(
        opts.registration_error.0 * 1e3,
        opts.registration_error.1.to_degrees(),
    );
    scenario.configure_world(&mut wcfg);
    wcfg.tissue = scenario.tissue_translated(translation);
    let phantom = wcfg.tissue.surface_in_world;
    let bridge = SceneBridge::new(wcfg.tissue.skin_thickness + wcfg.tissue.foam_thickness);
    let rig_render = scenario.camera.rig(&bridge.world_in_render)?;
    // the world's camera is the renderer's left camera, expressed in W
    wcfg.camera_in_world = bridge.world_in_render.inverse() * rig_render.left_camera_in_world;
    let mut world = World::new(wcfg.clone())?;
    // the world judges each throw against the suture the surgeon asks for, laid out on its own
    // wound (not against the state machine's plan)
    world.lay_out_suture(&SutureIntent {
        width: scenario.suture.bite_width,
        pitch: scenario.suture.pitch,
        depth: scenario.suture.depth,
        throws: scenario.suture.throws,
    });
    // the task's world frame is the left camera frame C (as the lab's calibration has it)
    let camera_in_world = wcfg.camera_in_world;
    let world_in_camera = camera_in_world.inverse();
    let period = TaskConfig::default().period;

    // --- the arms, starting with the right arm's needle above the wound
    let bases = [wcfg.arms[0].base_in_world, wcfg.arms[1].base_in_world];
    let mut start_tips = [
        tool_pose(
            &Point3::from(bases[0].translation.vector),
            &(phantom * Point3::new(0.012, -0.012, 0.035)),
        ),
        tool_pose(
            &Point3::from(bases[1].translation.vector),
            &(phantom * Point3::new(-0.03, -0.012, 0.04)),
        ),
    ];
    if opts.arms.drives_boards() {
        // the same jaw poses with the jaw `LND_JAW_LENGTH` past the dVRK's tool tip
        for t in &mut start_tips {
            *t *= Isometry3::translation(0.0, 0.0, -LND_JAW_LENGTH);
        }
    }
    let kin_error = [
        pose_error(&mut rng, opts.kinematic_error),
        pose_error(&mut rng, opts.kinematic_error),
    ];
    // the arm reports `reported = error⁻¹ · true`; it starts truly at `start_tips`
    // the kinematic error acts in the tool frame (`true = reported · K`), so "1 mm / 1°" is what
    // it means at the tool tip, not a rotation about the far-away arm base
    let reported0 = |i: usize| (bases[i].inverse() * start_tips[i]) * kin_error[i].inverse();
    let jaws0 = [
        mts_hal::gripper::JAW_CLOSED_RAD,
        mts_hal::gripper::JAW_OPEN_RAD,
    ];
    // the jaws stop on the needle's wire where the world says it is (`plant::jaw`); the ideal
    // arms' jaws get the same mechanics and error terms as the plant's
    let arm_errors = opts.errors.levels().arm;
    let mut jaw_rng = ChaCha8Rng::seed_from_u64(seed ^ 0x6a61_775f_6d6f_6465);
    let mut jaw_mech = || {
        let (lo, hi) = arm_errors.jaw_zero_offset;
        let zero = if hi > 0.0 {
            let m = jaw_rng.random_range(lo.min(hi)..=hi);
            if jaw_rng.random::<bool>() {
                m
            } else {
                -m
            }
        } else {
            0.0
        };
        JawMechanics {
            compliance: arm_errors.compliance[6],
            backlash: arm_errors.backlash[6],
            zero_offset: zero,
            ..JawMechanics::default()
        }
    };
    let mut jaw_handles = Vec::new();
    // ideal arms: the profile's joint-space error terms without dynamics
    // (`plant::errors::QuasiStaticArm`), when the profile has any
    let quasi_static = (opts.arms == ArmBackend::Kinematic
        && arm_errors != crate::plant::ArmErrorModel::default())
    .then(|| {
        let mut r = ChaCha8Rng::seed_from_u64(seed ^ 0x7173_5f61_726d_7300);
        [0, 1].map(|i| {
            let io = dvrk_driver::arm::ArmConfig::psm_default(&wcfg.arms[i].name, 0, 1);
            let e = arm_errors.realise(&io, &mut r);
            crate::plant::errors::QuasiStaticArm::new(&io, e)
        })
    })
    .map(std::cell::RefCell::new);
    let (right, left, lab, stepper) = match opts.arms {
        ArmBackend::Kinematic => {
            let clock = Arc::new(ManualClock::new());
            let dyn_clock: Arc<dyn Clock> = clock.clone();
            let mut right =
                IdealArm::ready_at(&wcfg.arms[0].name, dyn_clock.clone(), &reported0(0));
            let left = IdealArm::ready_at(&wcfg.arms[1].name, dyn_clock, &reported0(1));
            // the right arm holds the needle at N_S when the task starts (Figure 6.1)
            right
                .jaw_servo_jp(jaws0[0])
                .map_err(|error| RunError::Arm {
                    arm: "right",
                    error,
                })?;
            let arm = |a: IdealArm, mech: JawMechanics| {
                ModelledJawArm::new(a, mech).map_err(|error| RunError::Arm {
                    arm: "right",
                    error,
                })
            };
            let right = arm(right, jaw_mech())?;
            let left = arm(left, jaw_mech())?;
            jaw_handles = vec![right.handle(), left.handle()];
            (
                mts_fsm::erase(right),
                mts_fsm::erase(left),
                None,
                Stepper::Manual(clock),
            )
        }
        ArmBackend::Driver | ArmBackend::Crtk => {
            // the driver commands what it believes; the plants' joint offsets make the truth
            // differ from it by about the kinematic error
            let spec = LabSpec {
                names: [wcfg.arms[0].name.clone(), wcfg.arms[1].name.clone()],
                seed,
                kinematic_error: opts.kinematic_error,
                arm_errors,
                start_in_base: [
                    bases[0].inverse() * start_tips[0],
                    bases[1].inverse() * start_tips[1],
                ],
                jaws: jaws0,
                speed: opts.speed,
                real_time: opts.real_time,
                protocol: match &opts.protocol {
                    Some(p) => Some(p.parse().map_err(|e: &'static str| RunError::Option {
                        field: "protocol",
                        reason: e.to_string(),
                    })?),
                    None => None,
                },
                port: opts.port,
                faults: match &opts.faults {
                    Some(f) => Some(f.parse().map_err(
                        |e: dvrk_driver::transport::fault::FaultSpecError| RunError::Option {
                            field: "faults",
                            reason: e.to_string(),
                        },
                    )?),
                    None => None,
                },
                pcap: opts
                    .pcap
                    .as_ref()
                    .map(|p| per_trial_path(p, trial, opts.trials, "pcap")),
                io_configs: opts.io_configs.clone(),
                events: opts.lab_events.clone(),
            };
            let mut lab = DriverLab::start_free(&spec, trial)?;
            if opts.arms == ArmBackend::Crtk {
                // the same lab behind a CRTK server; the task gets its clients
                let (link, [r, l]) =
                    super::crtk::serve(&mut lab, &opts.crtk, opts.real_time, trial)?;
                (
                    mts_fsm::erase(r),
                    mts_fsm::erase(l),
                    Some(lab),
                    Stepper::Crtk(link),
                )
            } else {
                let mut arms = lab.take_arms().into_iter();
                let (Some(r), Some(l)) = (arms.next(), arms.next()) else {
                    return Err(RunError::Unavailable("the driver lab has no arms".into()));
                };
                let clock = lab.clock();
                (
                    mts_fsm::erase(r),
                    mts_fsm::erase(l),
                    Some(lab),
                    Stepper::Port(clock),
                )
            }
        }
    };
    let dyn_clock = stepper.clock();
    // the recording, made now so that its subscriptions to CRTK arms match during the set-up
    let mut recorder = match &opts.record {
        Some(p) => Some(super::recording::RunRecorder::create(
            &per_trial_path(p, trial, opts.trials, "mcap"),
            [&wcfg.arms[0].name, &wcfg.arms[1].name],
            (opts.arms == ArmBackend::Crtk).then_some(&opts.crtk),
            trial,
        )?),
        None => None,
    };
    // the world's arm inputs: each arm's true tool tip and jaw
    let truth =
        |i: usize, arm: &mut dyn Manipulator<Error = HalError>| -> Result<ArmInput, RunError> {
            let name = super::arm_name(i);
            match &lab {
                Some(lab) => {
                    let (tip, jaw) = lab.truth(i);
                    Ok(ArmInput {
                        tip_in_world: bases[i] * tip,
                        jaw_angle: jaw,
                    })
                }
                None => {
                    let reported = arm
                        .measured_cp()
                        .map_err(|error| RunError::Arm { arm: name, error })?;
                    // the modelled jaw's true angle (stopped by the wire where the world put it)
                    let jaw = jaw_handles.get(i).map(|h| h.true_angle()).unwrap_or(0.0);
                    let tip = match &quasi_static {
                        Some(q) => q.borrow_mut()[i].true_tip(&reported.tip_in_base),
                        None => reported.tip_in_base,
                    };
                    Ok(ArmInput {
                        tip_in_world: bases[i] * (tip * kin_error[i]),
                        jaw_angle: jaw,
                    })
                }
            }
        };
    let (mut right, mut left) = (right, left);
    let first = [truth(0, &mut *right)?, truth(1, &mut *left)?];
    // where the wire is between each arm's jaws, from the world's geometry, to the jaws'
    // mechanics (the plant's on driver arms, the modelled jaw's on ideal arms)
    let tell_jaws =
        |world: &World, lab: &Option<DriverLab>, jaws: &[crate::plant::jaw::JawHandle]| {
            for i in 0..2 {
                let obstacle = world.jaw_obstacle(i);
                if let Some(lab) = lab {
                    lab.set_jaw_obstacle(i, obstacle);
                }
                if let Some(h) = jaws.get(i) {
                    h.set_obstacle(obstacle);
                }
            }
        };

    // --- the cameras render the world on demand: live (ideal camera) or as a lab camera's feed
    let mut bridge = bridge;
    let mut rscene = render::Scene {
        tissue: Some(bridge.tissue(&world)),
        ..render::Scene::default()
    };
    world.step(0.0, &first)?;
    tell_jaws(&world, &lab, &jaw_handles);
    bridge.markers = !opts.ideal_camera;
    bridge.update(&world.scene(), &mut rscene);
    let shared: SharedScene = Arc::new(Mutex::new(rscene.clone()));
    let feed: SharedFeed = Arc::new(Mutex::new(SceneFeed::new(30.0, opts.camera_latency)?));
    let offer = |feed: &SharedFeed, scene: &render::Scene| {
        feed.lock()
            .unwrap_or_else(|e| e.into_inner())
            .offer(dyn_clock.now(), scene);
    };
    offer(&feed, &rscene);
    let mut lab_record = LabRecord::default();
    let (camera, input) = if opts.ideal_camera {
        // the old simulated lab: the renderer's calibration, a drawn registration error, the
        // world's wound line
        let mut calibration = rig_render.calibration.clone();
        calibration.registrations = world
            .registration()
            .estimated_hal()
            .into_iter()
            .collect::<Vec<RobotRegistration>>();
        let line = world.wound_centre_line();
        let input = SurgeonInput {
            wound_path: line.iter().map(|p| world_in_camera * p).collect(),
            width: scenario.suture.bite_width,
            depth: scenario.suture.depth,
            pitch: scenario.suture.pitch,
            surface_normal: world_in_camera * world.surface_normal(),
            throws: Some(scenario.suture.throws),
        };
        let camera = SimStereoCamera::new(rig_render.clone(), shared.clone(), seed, calibration)?
            .with_clock(dyn_clock.clone());
        (camera, input)
    } else {
        // --- the lab calibrates its cameras with a checkerboard ...
        let estimate = calibrate_cached(&rig_render, &CalibrationSession::lab_default(seed))?;
        lab_record.calibration_rms_px =
            [estimate.rms_left, estimate.rms_right, estimate.rms_stereo];
        let centre = bridge.world_in_render * Point3::origin();
        let fit = workspace_residual(&rig_render, &estimate.calibration, &centre, 0.02)?;
        lab_record.calibration_residual_mm = [fit.rms * 1e3, fit.worst * 1e3];
        lab_record.estimated_in_camera = Some(fit.estimated_in_camera);
        let mut camera = SimStereoCamera::delayed(
            rig_render.clone(),
            feed.clone(),
            dyn_clock.clone(),
            seed,
            estimate.calibration.clone(),
        )?;
        // ... registers them to the arms with a bead on each jaw ...
        let marker_in_tip = [0, 1].map(|i| {
            let [x, y, z] = hand_eye::MARKER_IN_JAW;
            wcfg.arms[i].jaw_in_tip * Isometry3::translation(x, y, z)
        });
        let registration = {
            let mut tick =
                |arms: &mut [&mut dyn Manipulator<Error = HalError>; 2]| -> Result<(), RunError> {
                    stepper.advance(Duration::from_secs_f64(period))?;
                    let t = dyn_clock.now().as_secs_f64();
                    let inputs = [truth(0, &mut *arms[0])?, truth(1, &mut *arms[1])?];
                    world.step(t, &inputs)?;
                    tell_jaws(&world, &lab, &jaw_handles);
                    bridge.update(&world.scene(), &mut rscene);
                    offer(&feed, &rscene);
                    Ok(())
                };
            let mut arms: [&mut dyn Manipulator<Error = HalError>; 2] = [&mut *right, &mut *left];
            hand_eye::register(
                &mut arms,
                &mut camera,
                &estimate.calibration,
                &marker_in_tip,
                &RegistrationPlan {
                    period,
                    ..RegistrationPlan::lab_default()
                },
                &*dyn_clock,
                &mut tick,
            )?
        };
        bridge.markers = false;
        bridge.update(&world.scene(), &mut rscene);
        offer(&feed, &rscene);
        let mut calibration = estimate.calibration.clone();
        calibration.registrations = (0..2)
            .map(|i| RobotRegistration {
                robot: wcfg.arms[i].name.clone(),
                left_camera_in_base: registration.left_camera_in_base[i],
            })
            .collect();
        lab_record.registration_rms = registration.rms;
        lab_record.registration_poses = registration.poses_seen;
        for (i, out) in lab_record.registration_error_mm_deg.iter_mut().enumerate() {
            // the registration's error as the world sees it: where the task believes the
            // workspace centre (W's origin) is, against where it is, through each arm
            let believed_base = camera_in_world * registration.left_camera_in_base[i].inverse();
            let e = believed_base * bases[i].inverse();
            *out = [
                (e * Point3::origin()).coords.norm() * 1e3,
                e.rotation.angle().to_degrees(),
            ];
        }
        // ... and the surgeon clicks the wound on the two images
        let line: Vec<Point3<f64>> = world
            .wound_centre_line()
            .iter()
            .map(|p| bridge.world_in_render * p)
            .collect();
        let up = bridge.world_in_render.rotation * world.surface_normal();
        // a frame of the tissue, in which the lab measures its surface: the first exposed after
        // the beads came off (the camera delivers a frame late)
        let beads_off = dyn_clock.now();
        let mut waited = 0.0;
        let tissue_frame = loop {
            stepper.advance(Duration::from_secs_f64(period))?;
            waited += period;
            let t = dyn_clock.now().as_secs_f64();
            let inputs = [truth(0, &mut *right)?, truth(1, &mut *left)?];
            world.step(t, &inputs)?;
            tell_jaws(&world, &lab, &jaw_handles);
            bridge.update(&world.scene(), &mut rscene);
            offer(&feed, &rscene);
            // no frame exposed since can have arrived before a frame period and the latency
            if waited < 1.0 / 30.0 + opts.camera_latency {
                continue;
            }
            match camera.capture() {
                Ok(f) if f.timestamp >= beads_off => break f,
                Ok(_) | Err(render::RenderError::NoExposure) if waited < 1.0 => {}
                Ok(_) | Err(render::RenderError::NoExposure) => {
                    return Err(render::RenderError::NoExposure.into())
                }
                Err(e) => return Err(e.into()),
            }
        };
        let wound = clicked_wound(
            &rig_render,
            &line,
            &up,
            &calibration,
            &tissue_frame,
            &Clicks::lab_default(seed),
            opts.wound_trace.then(WoundTraceConfig::default).as_ref(),
        )?;
        match &wound.surface {
            SurfaceSource::Stereo {
                samples,
                normal_sigma,
                offset_sigma,
                ..
            } => {
                lab_record.surface_samples = *samples;
                lab_record.surface_sigma_deg_mm = [normal_sigma.to_degrees(), offset_sigma * 1e3];
            }
            SurfaceSource::Clicks { reason } => lab_record.surface_fallback = Some(reason.clone()),
        }
        let true_line: Vec<Point3<f64>> = world
            .wound_centre_line()
            .iter()
            .map(|p| world_in_camera * p)
            .collect();
        let line_error = |carry: &Isometry3<f64>, points: &[Point3<f64>]| {
            points
                .iter()
                .map(|p| {
                    needle_tracker::polyline::project_onto(&true_line, &(carry * p))
                        .map_or(f64::INFINITY, |(_, d)| d * 1e3)
                })
                .fold(0.0, f64::max)
        };
        lab_record.wound_error_mm = line_error(&Isometry3::identity(), &wound.path);
        let carry = lab_record
            .estimated_in_camera
            .unwrap_or_else(Isometry3::identity);
        let n = wound.path.len();
        let ends = match (
            wound.path.first(),
            wound.path.last(),
            true_line.first(),
            true_line.last(),
        ) {
            (Some(a), Some(b), Some(ta), Some(tb)) => {
                1e3 * ((carry * a - ta).norm()).max((carry * b - tb).norm())
            }
            _ => f64::NAN,
        };
        lab_record.wound_error_task_mm = [
            line_error(
                &carry,
                wound.path.get(1..n.saturating_sub(1)).unwrap_or(&[]),
            ),
            ends,
        ];
        match &wound.trace {
            WoundSource::Traced { moved, .. } => lab_record.wound_trace_moved_mm = moved * 1e3,
            WoundSource::Clicks { reason } => lab_record.wound_fallback = Some(reason.clone()),
        }
        lab_record.surface_normal_error_deg = wound
            .surface_normal
            .angle(&(world_in_camera * world.surface_normal()))
            .to_degrees();
        let input = SurgeonInput {
            wound_path: wound.path,
            width: scenario.suture.bite_width,
            depth: scenario.suture.depth,
            pitch: scenario.suture.pitch,
            surface_normal: wound.surface_normal,
            throws: Some(scenario.suture.throws),
        };
        (camera.with_reported_calibration(calibration.clone()), input)
    };
    let tracker_calibration = camera.calibration().clone();

    // --- the state machine
    let cfg = TaskConfig {
        snap: opts.snap.then_some(wcfg.arms[0].jaw),
        needle: wcfg.needle,
        speeds: mts_fsm::Speeds {
            free: opts.speed,
            ..mts_fsm::Speeds::default()
        },
        jaw_in_tip: wcfg.arms[0].jaw_in_tip,
        handling: mts_fsm::HandlingConfig {
            suture_grasp_s: match wcfg.initial_needle {
                world::InitialNeedle::InJaw { grasp_s, .. } => Some(grasp_s),
                world::InitialNeedle::Resting { .. } => None,
            },
            calibration_rounds: opts.calibration_rounds,
            jaw_sensing: opts.jaw_sensing,
            ..mts_fsm::HandlingConfig::default()
        },
        // the lab tells the error belief how good its calibration is (the noise levels of the
        // run, with a floor: a belief certain of zero error would ignore the camera)
        belief: mts_fsm::belief::BeliefConfig {
            registration: if opts.ideal_camera {
                prior_sigma(opts.registration_error)
            } else {
                LAB_REGISTRATION_PRIOR
            },
            kinematic: prior_sigma(opts.kinematic_error),
            drift: {
                let (lin, ang) = opts
                    .belief_drift
                    .unwrap_or_else(|| default_belief_drift(opts.arms));
                mts_fsm::belief::PoseSigma {
                    translation: lin,
                    rotation: ang,
                }
            },
            ..mts_fsm::belief::BeliefConfig::default()
        },
        // the thread the lab loaded (the world's), as its packet states it
        thread: mts_fsm::ThreadConfig {
            length: wcfg.thread.length,
            ..mts_fsm::ThreadConfig::default()
        },
        ..TaskConfig::default()
    };
    let planner: Box<dyn ThrowPlanner> = match opts.planner {
        PlannerBackend::Arc => Box::new(ArcPlanner::default()),
        PlannerBackend::Scp => Box::new(mts_fsm::adapters::planner::ScpPlanner::default()),
    };
    let perception_calibration =
        (opts.perception == PerceptionBackend::Tracker).then(|| tracker_calibration.clone());
    let perception: Box<dyn NeedlePerception> = match opts.perception {
        PerceptionBackend::OpenLoop => Box::new(OpenLoopPerception::new(cfg.needle)),
        PerceptionBackend::Tracker => {
            let tracker = needle_tracker::Tracker::new(
                tracker_calibration,
                cfg.needle,
                needle_tracker::TrackerConfig::default(),
            )
            .map_err(|e| RunError::Unavailable(format!("tracker set-up: {e}")))?;
            Box::new(mts_fsm::adapters::tracker::TrackerPerception::new(tracker))
        }
    };
    let perception: Box<dyn NeedlePerception> = match &opts.lost_frames {
        Some(dir) => Box::new(super::lost_frames::LostFrameRecorder::new(
            perception,
            dir.join(format!("trial-{seed}")),
        )),
        None => perception,
    };
    let cfg = apply_task_settings(&cfg, &opts.task_settings)?;
    let camera = match &recorder {
        Some(r) => camera.with_tap(r.frame_tap()),
        None => camera,
    };
    let inputs = LabInputs {
        config: cfg,
        arms: [right, left],
        camera,
        planner,
        perception,
        perception_calibration,
        clock: dyn_clock.clone(),
        surgeon: input,
    };
    if audit_only {
        let truth = Truth {
            rig_calibration: rig_render.calibration.clone(),
            left_camera_in_base: world.registration().true_left_camera_in_base,
            wound_path: world
                .wound_centre_line()
                .iter()
                .map(|p| world_in_camera * p)
                .collect(),
            surface_normal: world_in_camera * world.surface_normal(),
        };
        return Ok(Outcome::Audited(Box::new((
            inputs.audit(truth),
            lab_record,
        ))));
    }
    let task_start = dyn_clock.now().as_secs_f64();
    let mut task = inputs.start()?;
    let task_in_camera = lab_record
        .estimated_in_camera
        .unwrap_or_else(Isometry3::identity);

    // --- lockstep loop
    let mut last_throw = usize::MAX;
    let roles = [Role::Right, Role::Left];
    let mut next_report = 0.0;
    let mut samples: Vec<PerceptionSample> = Vec::new();
    let mut grasp_aims: Vec<GraspAimSample> = Vec::new();
    let mut joint_log: Vec<JointLogRow> = Vec::new();
    let mut next_joint_log = 0.0;
    let mut last_stamp: Option<Duration> = None;
    let mut needle_history: std::collections::VecDeque<(Duration, Isometry3<f64>)> =
        std::collections::VecDeque::with_capacity(65);
    let open_loop = opts.perception == PerceptionBackend::OpenLoop;
    loop {
        let status = task.step();
        if !open_loop {
            let est = task
                .last_estimate()
                .map(|e| (e.timestamp, e.needle_in_world));
            if let Some((stamp, est)) = est.filter(|(s, _)| Some(*s) != last_stamp) {
                last_stamp = Some(stamp);
                // the needle as it was when the frame was exposed
                let then = needle_history
                    .iter()
                    .min_by_key(|(t, _)| (*t).abs_diff(stamp))
                    .map(|(_, p)| *p)
                    .unwrap_or_else(|| world.needle_in_world());
                let truth = world_in_camera * then;
                // the task's frame is the left camera as its calibration triangulates it
                let believed = task.believed_needle_in_world();
                if let Some(r) = &mut recorder {
                    r.estimate(dyn_clock.now(), stamp, &est, &believed)?;
                }
                let est = task_in_camera * est;
                let belief = task_in_camera * believed;
                let needle = &wcfg.needle;
                let (et, er) = needle_errors(needle, &est, &truth);
                let (bt, br) = needle_errors(needle, &belief, &truth);
                let tip = needle.tip_in_needle().translation.vector;
                let offset = (est * Point3::from(tip)) - (truth * Point3::from(tip));
                samples.push(PerceptionSample {
                    estimate_tip_offset: offset.into(),
                    age: (dyn_clock.now().saturating_sub(stamp)).as_secs_f64(),
                    time: dyn_clock.now().as_secs_f64() - task_start,
                    state: task.state_label(),
                    estimate_tip_error: et,
                    estimate_rotation_error: er,
                    belief_tip_error: bt,
                    belief_rotation_error: br,
                });
            }
        }
        stepper.advance(Duration::from_secs_f64(period))?;
        let t = dyn_clock.now().as_secs_f64();
        if let Some(l) = &lab {
            l.run_events(t - task_start);
        }
        if t >= next_report {
            next_report = t + 1.0;
            observe(&TrialProgress {
                trial,
                throw: task.current_throw(),
                throws: scenario.suture.throws,
                state: task.state_label(),
                sim_time: t,
            });
        }
        // the task moving on to its next throw ends the world's current one
        let k = task.current_throw();
        if k != last_throw {
            if last_throw != usize::MAX {
                world.end_throw();
            }
            last_throw = k;
        }
        let mut inputs = first;
        for (i, role) in roles.into_iter().enumerate() {
            inputs[i] = truth(i, &mut **task.arm_mut(role))?;
        }
        if let Some(every) = opts.joint_log {
            if t - task_start >= next_joint_log {
                next_joint_log = t - task_start + every;
                let mut joints = |role| -> Vec<f64> {
                    let arm = task.arm_mut(role);
                    let mut q = arm.measured_js().map(|j| j.position).unwrap_or_default();
                    q.extend(
                        arm.jaw_measured_js()
                            .map(|j| j.position)
                            .unwrap_or_default(),
                    );
                    q
                };
                let (right, left) = (joints(Role::Right), joints(Role::Left));
                joint_log.push(JointLogRow {
                    time: t - task_start,
                    state: task.state_label(),
                    right,
                    left,
                });
            }
        }
        let events_before = world.events().len();
        world.step(t, &inputs)?;
        for k in events_before..world.events().len() {
            let world::EventKind::Grasped { arm, grasp_s, .. } = world.events()[k].kind else {
                continue;
            };
            let Some(b) = task.jaw_belief(roles[arm]) else {
                continue;
            };
            // the needle before this step: the history's newest entry (the step moved it)
            let needle_before = needle_history
                .back()
                .map_or_else(|| world.needle_in_world(), |(_, p)| *p);
            let truth = needle_before.inverse() * world.tools()[arm].jaw_in_world;
            // where the true jaw is, seen from the one believed, both relative to the needle
            let offset =
                |believed: &Isometry3<f64>| (b.aimed_needle.inverse() * believed).inverse() * truth;
            let size = |e: &Isometry3<f64>| (e.translation.vector.norm(), e.rotation.angle());
            let (aim, raw) = (offset(&b.believed), offset(&b.raw));
            let (v, w) = (aim.translation.vector, aim.rotation.scaled_axis());
            grasp_aims.push(GraspAimSample {
                time: t - task_start,
                state: task.state_label(),
                arm: super::arm_name(arm).to_string(),
                grasp_s,
                aim_error: size(&aim),
                raw_error: size(&raw),
                aim_offset: [v.x, v.y, v.z, w.x, w.y, w.z],
            });
        }
        tell_jaws(&world, &lab, &jaw_handles);
        if let Some(r) = &mut recorder {
            let now = dyn_clock.now();
            if !r.takes_arm_topics() {
                for (i, role) in roles.into_iter().enumerate() {
                    r.arm_state(i, now, &mut **task.arm_mut(role))?;
                }
            }
            let state = format!("throw {}: {}", task.current_throw() + 1, task.state_label());
            r.period(now, state, &world, &inputs)?;
        }
        if opts.ideal_camera {
            let mut s = shared.lock().unwrap_or_else(|e| e.into_inner());
            bridge.update(&world.scene(), &mut s);
        } else {
            bridge.update(&world.scene(), &mut rscene);
            offer(&feed, &rscene);
        }
        needle_history.push_back((dyn_clock.now(), world.needle_in_world()));
        while needle_history.len() > 64 {
            needle_history.pop_front();
        }
        if status == TaskStatus::Finished {
            break;
        }
    }
    world.end_throw();
    if let Some(r) = recorder {
        r.finish(dyn_clock.now())?;
    }

    let report = task.report().clone();
    let outcomes = world.outcomes();
    let completed = outcomes
        .iter()
        .take_while(|o| matches!(o, world::ThrowOutcome::Succeeded))
        .count()
        .min(report.throws_completed);
    // the surgeon's throws, not the plan's, are what the task had to do
    let intended = scenario.suture.throws;
    let success = completed >= intended && report.throws_planned >= intended;
    // the state machine's view of its first failure, and the world's by what physically
    // happened (world::judge); the world's is the trial's
    let fsm_failure_mode = report
        .throws
        .iter()
        .find_map(|t| t.failure_mode.map(|m| m.label().to_string()));
    let failure_mode = if success {
        None
    } else if report.throws_planned == 0 {
        fsm_failure_mode.clone()
    } else {
        let physical = world::judge::classify(intended, world.throws(), &outcomes, world.events());
        physical
            .map(|(_, class)| class.label().to_string())
            .or_else(|| fsm_failure_mode.clone())
            .or_else(|| Some("N.I.".to_string()))
    };
    let driver_io = lab.as_ref().map(|l| l.io_report());
    Ok(Outcome::Ran(Box::new(TrialResult {
        trial,
        seed,
        scenario: scenario.name.clone(),
        translation,
        success,
        throws_completed: completed,
        throws_attempted: report.throws_attempted,
        failure_mode,
        fsm_failure_mode,
        sim_time: report.total_time,
        task: report,
        world_throws: world.throws().to_vec(),
        world_outcomes: outcomes,
        world_events: world.events().to_vec(),
        camera_in_world,
        task_start,
        wall_time: wall.elapsed().as_secs_f64(),
        frames: task.camera_mut().frames_captured(),
        perception: samples,
        grasp_aims,
        io: driver_io,
        lab: lab_record,
        joint_log,
    })))
}

/// The capture or recording file of trial `trial` of `trials`: `path` itself for one trial,
/// else `STEM-(trial+1).EXT` (`ext` where `path` has none).
fn per_trial_path(
    path: &std::path::Path,
    trial: usize,
    trials: usize,
    ext: &str,
) -> std::path::PathBuf {
    if trials <= 1 {
        return path.to_path_buf();
    }
    let stem = path
        .file_stem()
        .map(|s| s.to_string_lossy().into_owned())
        .unwrap_or_else(|| "capture".into());
    let ext = path
        .extension()
        .map(|e| e.to_string_lossy().into_owned())
        .unwrap_or_else(|| ext.into());
    path.with_file_name(format!("{stem}-{}.{ext}", trial + 1))
}

/// A trial whose lab set-up failed ([`RunError::is_lab_setup`]: the stereo calibration or the
/// camera-to-robot registration came out unusable), as a lab would log it: the trial is a failed
/// trial of the run, not the end of the run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SetupFailure {
    /// Trial number (0-based).
    pub trial: usize,
    /// Seed.
    pub seed: u64,
    /// Name of the scenario the trial was to run.
    pub scenario: String,
    /// What failed, as the lab's procedure said it.
    pub reason: String,
}

impl SetupFailure {
    fn of(opts: &RunOptions, trial: usize, error: &RunError) -> Self {
        Self {
            trial,
            seed: opts.seed.wrapping_add(trial as u64),
            scenario: opts.scenario_of(trial).name.clone(),
            reason: error.to_string(),
        }
    }
}

/// What [`run_trials`] ends with: the trials that ran, and those whose lab set-up failed (each
/// counts as a failed trial in the summary).
#[derive(Debug, Clone, Default)]
pub struct TrialRuns {
    /// The trials that ran, in trial order.
    pub results: Vec<TrialResult>,
    /// The trials whose lab set-up failed, in trial order.
    pub setup_failures: Vec<SetupFailure>,
}

impl RunError {
    /// Whether the error is a failure of the lab's own set-up procedures (stereo calibration,
    /// camera-to-robot registration) — an outcome of the trial, as it would be in a lab — rather
    /// than a bad option, an unavailable backend or a broken simulation.
    pub fn is_lab_setup(&self) -> bool {
        matches!(self, RunError::Calibration(_) | RunError::Registration(_))
    }
}

/// Runs `opts.trials` trials on `opts.jobs` threads, calling `progress` after each.
///
/// # Errors
/// The first set-up error of any trial that is not a lab set-up failure (those are recorded in
/// [`TrialRuns::setup_failures`] and the run goes on).
pub fn run_trials(
    opts: &RunOptions,
    progress: &(dyn Fn(&TrialResult) + Sync),
) -> Result<TrialRuns, RunError> {
    run_trials_observed(opts, progress, &|_| {}, &|_| {})
}

/// [`run_trials`], also calling `observe` with each running trial's progress and `failed` with
/// each lab set-up failure.
///
/// # Errors
/// As [`run_trials`].
pub fn run_trials_observed(
    opts: &RunOptions,
    progress: &(dyn Fn(&TrialResult) + Sync),
    observe: &(dyn Fn(&TrialProgress) + Sync),
    failed: &(dyn Fn(&SetupFailure) + Sync),
) -> Result<TrialRuns, RunError> {
    let jobs = opts.jobs.max(1).min(opts.trials.max(1));
    let next = std::sync::atomic::AtomicUsize::new(0);
    let results: Mutex<Vec<(usize, Result<TrialResult, RunError>)>> = Mutex::new(Vec::new());
    std::thread::scope(|s| {
        for _ in 0..jobs {
            s.spawn(|| loop {
                let k = next.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                if k >= opts.trials {
                    break;
                }
                let r = run_trial_observed(opts, k, observe);
                match &r {
                    Ok(t) => progress(t),
                    Err(e) if e.is_lab_setup() => failed(&SetupFailure::of(opts, k, e)),
                    Err(_) => {}
                }
                results
                    .lock()
                    .unwrap_or_else(|e| e.into_inner())
                    .push((k, r));
            });
        }
    });
    let mut out = TrialRuns::default();
    let mut all = results.into_inner().unwrap_or_else(|e| e.into_inner());
    all.sort_by_key(|(k, _)| *k);
    for (k, r) in all {
        match r {
            Ok(t) => out.results.push(t),
            Err(e) if e.is_lab_setup() => out.setup_failures.push(SetupFailure::of(opts, k, &e)),
            Err(e) => return Err(e),
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn task_settings_set_fields_and_refuse_unknown_paths_by_name() {
        let cfg = TaskConfig::default();
        let set = |p: &str, v: serde_json::Value| vec![(p.to_string(), v)];
        let c = apply_task_settings(&cfg, &set("insertion.horizon", serde_json::json!(2)))
            .expect("a known field");
        assert_eq!(c.insertion.horizon, 2);
        assert_eq!(c.belief, cfg.belief);
        let e = apply_task_settings(&cfg, &set("insertion.nope", serde_json::json!(2)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("insertion.nope") && e.contains("horizon"), "{e}");
        let e = apply_task_settings(&cfg, &set("insertion.horizon.x", serde_json::json!(2)))
            .unwrap_err()
            .to_string();
        assert!(e.contains("has no fields"), "{e}");
        let e = apply_task_settings(&cfg, &set("insertion.horizon", serde_json::json!("two")))
            .unwrap_err()
            .to_string();
        assert!(e.contains("insertion.horizon"), "{e}");
        assert_eq!(apply_task_settings(&cfg, &[]).expect("nothing to set"), cfg);
        // the same paths are checked before any trial runs
        let bad = RunOptions {
            task_settings: set("insertion.nope", serde_json::json!(2)),
            ..RunOptions::default()
        };
        assert!(matches!(
            bad.validate(),
            Err(RunError::Option {
                field: "task_settings",
                ..
            })
        ));
    }

    #[test]
    fn a_protocol_is_taken_by_the_dvrk_names_and_only_for_arms_on_boards() {
        for name in ["srw", "sequential-read-broadcast-write", "bqrw"] {
            let o = RunOptions {
                protocol: Some(name.into()),
                ..RunOptions::default()
            };
            assert!(o.validate().is_ok(), "{name}");
        }
        for (protocol, arms) in [("fast", ArmBackend::Driver), ("srw", ArmBackend::Kinematic)] {
            let o = RunOptions {
                protocol: Some(protocol.into()),
                arms,
                ..RunOptions::default()
            };
            let e = o.validate().unwrap_err();
            assert!(
                matches!(
                    e,
                    RunError::Option {
                        field: "protocol",
                        ..
                    }
                ),
                "{protocol} {arms:?}: {e}"
            );
        }
    }

    #[test]
    fn a_joint_log_period_must_be_positive() {
        for every in [0.0, -1.0, f64::NAN] {
            let o = RunOptions {
                joint_log: Some(every),
                ..RunOptions::default()
            };
            assert!(
                matches!(
                    o.validate(),
                    Err(RunError::Option {
                        field: "joint_log",
                        ..
                    })
                ),
                "{every}"
            );
        }
        let o = RunOptions {
            joint_log: Some(0.25),
            ..RunOptions::default()
        };
        assert!(o.validate().is_ok());
    }
}
