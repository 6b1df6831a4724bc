//! Settings of the state machine ([`TaskConfig`]), with the report's values as defaults and a
//! [`TaskConfig::validate`] that every constructor runs.

use crate::belief::BeliefConfig;
use mts_hal::limits::WorkspaceBox;
use mts_hal::{SnapJaw, SutureNeedle};
use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// Robot speeds (tool tip), m/s and rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Speeds {
    /// Top speed for free-space motion, m/s. Report: 3 cm/s.
    pub free: f64,
    /// Speed while the needle is in tissue (insertion, pull about the centre), m/s.
    pub tissue: f64,
    /// Top angular speed of the tool tip, rad/s.
    pub angular: f64,
    /// Jaw opening/closing speed, rad/s.
    pub jaw: f64,
}

impl Default for Speeds {
    fn default() -> Self {
        Self {
            free: 0.03,
            tissue: 0.01,
            angular: 0.5,
            jaw: 2.0,
        }
    }
}

/// How estimates are used and checked.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PerceptionConfig {
    /// Estimates with a lower quality are treated as "not found".
    pub min_quality: f64,
    /// Captures tried after a miss before the step fails.
    pub retries: u32,
    /// Wait between retries, s.
    pub retry_wait: f64,
    /// A measured needle farther than this from where the grasp says it is means the grasp did
    /// not hold (or the estimate is wrong), m.
    pub consistency_translation: f64,
    /// Same for orientation, rad.
    pub consistency_rotation: f64,
}

impl Default for PerceptionConfig {
    fn default() -> Self {
        Self {
            min_quality: 0.3,
            retries: 3,
            retry_wait: 0.1,
            // a few times the report's tracking spread (Table 7.1: ≤ 2.2 mm, ≤ 4.7°)
            consistency_translation: 0.008,
            consistency_rotation: 25f64.to_radians(),
        }
    }
}

/// Insertion (S2) with rolling-horizon re-planning.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InsertionConfig {
    /// Rolling horizon: trajectory poses executed between two perception/re-plan checks.
    pub horizon: usize,
    /// Re-plan when the perceived tip is farther than this from the plan, m.
    pub replan_threshold: f64,
    /// Abort the insertion (N.I.) when the perceived tip is farther than this from the plan, m.
    pub abort_deviation: f64,
    /// At the end, the tip must be within this of the planned final tip position, m.
    pub exit_tolerance: f64,
    /// Distance before the entry pose (back along the tip tangent) where the approach ends, m.
    pub approach_distance: f64,
    /// The move from afar stops this much farther back along the tip's tangent than the
    /// pre-entry pose, m, and the visual servo closes the rest in free space: a long free move
    /// lands a few millimetres off (the grasp's and the arms' errors at a new pose: 2.5–5 mm on
    /// the random scenarios), and forward of the pre-entry pose that is tissue (seed 6310: every
    /// throw's tip entered the skin during the approach, off the bite, and tore it). Default 0
    /// (off): not yet measured to help, and 5 mm changed the zero-error driver trial's outcome.
    #[serde(default = "default_approach_standoff")]
    pub approach_standoff: f64,
    /// Visual servo at the pre-entry pose (S1's re-estimate in free space): the tip is measured,
    /// the arm's correction set to the measurement and the pose commanded again until the tip is
    /// within this of the pre-entry pose, m.
    pub servo_tolerance: f64,
    /// The same for the tip's orientation, rad.
    pub servo_rotation_tolerance: f64,
    /// Most corrective moves of the visual servo before the insertion starts anyway.
    pub servo_iterations: u32,
    /// How much of the tip's measured deviation from the path a rolling check moves the rest of
    /// the path by (1: all of it, the same motion started from where the needle is believed to
    /// be; 0: none, the arm is driven back onto the planned path, steering the needle a little
    /// off its own circle). On the driver arms a drift of the arm's error while the wrist turns
    /// moves the tip off the plan by 1–2 mm over the first third of an insertion; re-anchored,
    /// the rest of the throw carried it to the exit (2–3 mm past the bite on 5 of 20 first
    /// throws, seeds 9901–9920); steered back, the exits were 0.6 mm (median) from the planned
    /// bite and the sideways cut no larger (BENCHMARKS.md, session 10).
    #[serde(default)]
    pub reanchor: f64,
}

impl Default for InsertionConfig {
    fn default() -> Self {
        Self {
            horizon: 5,
            replan_threshold: 0.001,
            abort_deviation: 0.008,
            exit_tolerance: 0.004,
            approach_distance: 0.005,
            approach_standoff: default_approach_standoff(),
            // about the tracker's accuracy (≈ 0.4 mm / 1°): tighter only chases its noise
            servo_tolerance: 0.0005,
            servo_rotation_tolerance: 2f64.to_radians(),
            // each correction takes out about half of the error (the belief weighs the estimate
            // against its prior): three left the first throw 0.5 mm / 1° off in half the driver
            // trials
            servo_iterations: 6,
            reanchor: 0.0,
        }
    }
}

fn default_approach_standoff() -> f64 {
    // off by default: with 5 mm the zero-error driver trial under 1 % loss and 2 ms delays
    // (hil-tests task_faults) tore its fourth throw, and no trial set measured a gain
    0.0
}

/// Grasp (S3), pull (S4) and hand-off (S5) geometry.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HandlingConfig {
    /// Arc parameter (rad from `N_S`) where the right arm holds the needle, near `N_S`. `None`:
    /// the SNAP's smallest graspable parameter + [`crate::GRASP_MARGIN_RAD`].
    pub suture_grasp_s: Option<f64>,
    /// Arc parameter where the left arm grasps near `N_T`. `None`: the largest graspable − [`crate::GRASP_MARGIN_RAD`].
    pub tip_grasp_s: Option<f64>,
    /// Pre-grasp stand-off along the jaw axis, m.
    pub approach_distance: f64,
    /// Retreat of a released jaw along its axis, m.
    pub retreat_distance: f64,
    /// Small rotation about the centre that tests a grasp before the real pull, rad.
    pub verify_angle: f64,
    /// Extra rotation past the point where `N_S` leaves the tissue, rad.
    pub exit_margin: f64,
    /// Spacing of way-points along the pull about the centre, rad.
    pub waypoint_angle: f64,
    /// The pull about the centre is made in pieces of at most this angle, rad, with an estimate
    /// before each that updates the holder's error belief (the needle turns, so the belief of a
    /// fresh grasp sharpens as it goes; a centre off by the belief's error cuts sideways).
    pub pull_chunk_angle: f64,
    /// Angle of the pull direction from the surface normal towards the exit side, rad.
    pub pull_elevation: f64,
    /// Step of the grasp search (m, jaw frame): until the left arm has held the needle once, its
    /// registration and kinematic error are unobserved (the camera sees the needle, not the
    /// jaw), so after a missed grasp at `N_T` the next approach is offset by this along the jaw
    /// (`±z`) and then across it (`±x`), the two directions in which the SNAP's capture region is
    /// narrowest.
    pub grasp_search_step: f64,
    /// Hand-offs in free space that calibrate the left arm before the first throw (0: none, the
    /// first grasp at `N_T` searches instead). The camera sees the needle, not the jaws, so the
    /// left arm's registration and kinematic error (millimetres) are unobserved until it holds
    /// the needle; the right arm presents the needle, the left grasps it at
    /// `calibration_grasp_s` (in free space a grasp off the groove still pinches it), the
    /// estimate corrects the left arm, and the needle goes back to the right. A second round at
    /// the same pose, now seated in the groove, removes what the first could not tell apart
    /// (a grasp slid along the arc looks like an arm error about the needle's centre). Rounds
    /// stop once the left arm's belief is within the servo tolerances of the measurement.
    pub calibration_rounds: u32,
    /// Arc parameter of the calibration grasp, rad: mid-way between the right arm's grasp and
    /// the end of the graspable range, so that an error along the arc of several millimetres
    /// still lands in the groove.
    pub calibration_grasp_s: f64,
    /// Turn about the needle's centre made by the left arm during a calibration round, between
    /// its two estimates, rad: it separates a registration error from a jaw-frame one, across
    /// the axis the pull about the centre will turn about (1 rad, about half the pull: 0.5 rad
    /// showed too little of the registration error, 72 % vs 79 % four-throw over 100 trials;
    /// 1.5 rad measured worse, 70 % on 30 seeds, not investigated).
    pub calibration_turn: f64,
    /// Read each jaw's angle after it closes on the needle, before the other jaw lets go
    /// (a dVRK jaw's encoder): jaws that met tell a missed grasp, and with SNAP a needle stopped
    /// outside the groove tells an unseated one ([`mts_hal::SnapJaw::jaw_contact`]); either is
    /// re-grasped while the other arm still holds. Off for a rig whose jaw reading does not see
    /// the needle.
    #[serde(default = "default_true")]
    pub jaw_sensing: bool,
    /// After an unseated grasp aimed near an end of the graspable range, the arm's believed
    /// jaw-frame error moves along the needle's tangent by the distance to that end plus this,
    /// rad of arc, and its spread along it widens by this (0.05 rad = 0.8 mm on the report's
    /// needle): the grasp landed past the end by the arm's error along the needle, which the
    /// camera cannot see (it moves the jaw, not the needle) and which stays the same all task.
    #[serde(default = "default_unseated_shift")]
    pub unseated_shift: f64,
    /// Take each jaw's zero reference at set-up (with `jaw_sensing`): the left jaw closes on
    /// nothing and the right reads its grasp of the needle at `N_S` (loaded seated), and every
    /// later reading is told empty / seated / pinched by its change from that reference, not by
    /// its absolute value. A tool's jaw zero is off by a degree or two, and the jaw's backlash
    /// and cable stretch shift every reading of a closed jaw the same way; the thresholds lie
    /// 2.6° (empty–seated) and 1.3° (seated–pinched) from the readings they separate, so an
    /// unreferenced jaw misreads. Off: readings are taken as they are.
    #[serde(default = "default_true")]
    pub jaw_zero_reference: bool,
    /// Largest jaw zero offset the set-up accepts, rad: a reference further off means the jaw
    /// closed on something (or the tool is faulty) and is not used (noted in the log).
    #[serde(default = "default_jaw_zero_limit")]
    pub jaw_zero_limit: f64,
    /// Renew a jaw's zero reference before each grasp (with `jaw_zero_reference`): on its
    /// approach the jaw closes on nothing at twice `approach_distance` short of the grasp and
    /// its reading there becomes the reference for the grasp's check. The tool's coupling error
    /// moves a closed jaw's reading with the wrist's pose (a few percent of the wrist's disk
    /// angles: degrees across the workspace, more than the 1.3° the seated–pinched threshold
    /// allows), so a reference taken once at set-up misreads grasps at other poses; one taken a
    /// few millimetres from the grasp, with the same orientation, does not. A reference outside
    /// `jaw_zero_limit` is not used.
    #[serde(default = "default_true")]
    pub jaw_tare: bool,
    /// Look at the needle once the left jaw has closed on it at `N_T`, before the right jaw lets
    /// go: a needle held by two grips that disagree is pulled part of the way towards the new
    /// grip's groove, and the rest of the way when the old grip opens — through the tissue it is
    /// in, which tears the skin (the first throw's grasp, made with the left arm's error
    /// measured elsewhere, disagreed by 2–3 mm / 5–10° in driver trials: torn skin at the right
    /// jaw's release). If the needle moved more than `second_grip_tolerance` since it was
    /// located, the left jaw opens again, the left arm's error is corrected by where its groove
    /// must have been (the move divided by `second_grip_share`) and the grasp is made again
    /// (at most `second_grip_retries` times a throw; then the hand-over goes on).
    #[serde(default = "default_true")]
    pub second_grip_check: bool,
    /// Largest move of the needle (m, at `N_S`, mid-arc or `N_T`) and turn (rad) the closing left
    /// jaw may cause before the grasp is made again: above the tracker's accuracy in the tissue
    /// and the half-moves of grasps that held without a tear (0.3–0.75 mm, 1–2.5°).
    #[serde(default = "default_second_grip_tolerance")]
    pub second_grip_tolerance: (f64, f64),
    /// Share of two grips' disagreement by which the needle moves towards the new grip while
    /// both hold, in (0, 1]. Two like grips on a free wire would share it half each, a stiffer
    /// old grip or tissue holding the needle less; the default 1 takes the whole move for the
    /// disagreement, which under-corrects wherever the needle moved less (the next look
    /// corrects the rest) and never over-corrects into a miss (a correction twice the error
    /// made the left jaw close beside the needle in every retry of a test).
    #[serde(default = "default_second_grip_share")]
    pub second_grip_share: f64,
    /// Re-made grasps at `N_T` per throw after the needle moved as the left jaw closed.
    #[serde(default = "default_second_grip_retries")]
    pub second_grip_retries: u32,
}

fn default_second_grip_tolerance() -> (f64, f64) {
    (0.0008, 3f64.to_radians())
}

fn default_second_grip_share() -> f64 {
    1.0
}

fn default_second_grip_retries() -> u32 {
    2
}

fn default_jaw_zero_limit() -> f64 {
    0.15
}

fn default_true() -> bool {
    true
}

fn default_unseated_shift() -> f64 {
    0.05
}

impl Default for HandlingConfig {
    fn default() -> Self {
        Self {
            suture_grasp_s: None,
            tip_grasp_s: None,
            approach_distance: 0.006,
            retreat_distance: 0.012,
            verify_angle: 0.3,
            exit_margin: 0.2,
            waypoint_angle: 0.035,
            pull_chunk_angle: 0.45,
            pull_elevation: 45f64.to_radians(),
            grasp_search_step: 0.0025,
            // off by default until it is measured to help on every backend (see the field)
            calibration_rounds: 0,
            calibration_grasp_s: 1.5,
            calibration_turn: 1.0,
            jaw_sensing: true,
            unseated_shift: default_unseated_shift(),
            jaw_zero_reference: true,
            jaw_zero_limit: default_jaw_zero_limit(),
            jaw_tare: true,
            second_grip_check: true,
            second_grip_tolerance: default_second_grip_tolerance(),
            second_grip_share: default_second_grip_share(),
            second_grip_retries: default_second_grip_retries(),
        }
    }
}

/// The suture thread and the running thread budget (section 6.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThreadConfig {
    /// Thread length from the needle's suture end, m.
    pub length: f64,
    /// Tail left out of the first entry point, m.
    pub tail: f64,
    /// Longest pull away from the exit point the workspace allows, m.
    pub max_pull: f64,
}

impl Default for ThreadConfig {
    fn default() -> Self {
        // four throws of the report's needle use ≈ 4 × 104 mm by the helical-loop estimate
        Self {
            length: 0.5,
            tail: 0.03,
            max_pull: 0.05,
        }
    }
}

/// Bounded recovery: how many times each failure class may be retried within one throw.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RecoveryLimits {
    /// N.I.: retract, re-orient, re-insert.
    pub insertion: u32,
    /// G.P.: release, re-estimate, re-grasp.
    pub grasp: u32,
    /// H.O.: release, re-estimate, hand off again.
    pub handoff: u32,
    /// Disable/enable cycles after an arm fault, over the whole task.
    pub arm_resets: u32,
    /// After such a reset, how long the arms may take to be ready again (powered, biased from
    /// their pots, homed again if a board lost its encoders), s.
    #[serde(default = "default_ready_timeout")]
    pub ready_timeout: f64,
}

fn default_ready_timeout() -> f64 {
    30.0
}

impl Default for RecoveryLimits {
    fn default() -> Self {
        Self {
            insertion: 1,
            // the first grasp of the left arm may need the search of `grasp_search_step`
            grasp: 4,
            handoff: 2,
            arm_resets: 2,
            ready_timeout: default_ready_timeout(),
        }
    }
}

/// Safety limits wrapped around one arm (the HAL decorators).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmSafety {
    /// Tool-tip box in the arm's base frame.
    pub workspace: WorkspaceBox,
    /// Joint range margin, rad or m.
    pub joint_margin: f64,
    /// Largest tool-tip speed of streamed set points, m/s.
    pub max_tip_speed: f64,
}

impl Default for ArmSafety {
    fn default() -> Self {
        Self {
            workspace: WorkspaceBox {
                min: [-0.3, -0.3, -0.3],
                max: [0.3, 0.3, 0.3],
            },
            joint_margin: 0.0,
            max_tip_speed: 0.06,
        }
    }
}

/// The instrument roll (the tool's turn about its shaft) and how the task keeps it in range.
///
/// A motion between two poses takes the short way round, and the roll follows: an insertion
/// that starts with the roll near a stop winds it into the stop. Before such a motion the task
/// draws the jaw back along the shaft, turns it the long way round about the shaft, and goes on
/// (`task::reach`). The roll's position and limits come from the arm's `measured_js` and
/// `configuration_js` by name; an arm without a joint of that name (an ideal arm) is never
/// turned so.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct ReachConfig {
    /// Name of the roll joint in the arm's `configuration_js` (the dVRK PSM's `outer_roll`).
    /// `None`: the roll is not watched.
    pub roll_joint: Option<String>,
    /// Direction of a positive roll: +1 when a positive roll turns the tool positively about the
    /// shaft's direction from the remote centre of motion towards the tip (the dVRK PSM's), −1
    /// for the other way.
    pub roll_sign: f64,
    /// Distance from each roll stop the predicted roll must keep, rad. The prediction (the turn
    /// about the shaft) ignores what the wrist's own turn adds, some tenths of a radian at large
    /// bends.
    pub roll_margin: f64,
    /// How far the jaw is drawn back along the shaft (towards the remote centre) before it turns
    /// the long way round, m: clear of the tissue with the needle it holds.
    pub spin_lift: f64,
    /// Largest turn between two way-points of that turn, rad (well under half a turn, so that
    /// every leg goes the way the turn goes).
    pub spin_step: f64,
}

impl Default for ReachConfig {
    fn default() -> Self {
        Self {
            roll_joint: Some("outer_roll".into()),
            roll_sign: 1.0,
            roll_margin: 0.6,
            spin_lift: 0.03,
            spin_step: 0.5,
        }
    }
}

/// Everything the state machine is told.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TaskConfig {
    /// The needle held by the arms.
    pub needle: SutureNeedle,
    /// SNAP geometry on each jaw, or `None` for plain flat jaws.
    pub snap: Option<SnapJaw>,
    /// Speeds.
    pub speeds: Speeds,
    /// Control period: one `step()` per period, s.
    pub period: f64,
    /// Perception use.
    pub perception: PerceptionConfig,
    /// What the arms' and the grasp's error belief assumes (the Kalman filter of
    /// [`crate::belief`]).
    pub belief: BeliefConfig,
    /// Insertion.
    pub insertion: InsertionConfig,
    /// Grasp, pull and hand-off geometry.
    pub handling: HandlingConfig,
    /// The wrists' reach: the instrument roll's range.
    #[serde(default)]
    pub reach: ReachConfig,
    /// Thread.
    pub thread: ThreadConfig,
    /// Recovery bounds.
    pub recovery: RecoveryLimits,
    /// Safety limits of the right arm (holds `N_S`, inserts).
    pub right_safety: ArmSafety,
    /// Safety limits of the left arm (grasps `N_T`, pulls).
    pub left_safety: ArmSafety,
    /// The jaw frame of `mts_hal::gripper` in the arm's tool-tip frame (identity when the driver
    /// reports the jaw frame as the tip).
    pub jaw_in_tip: Isometry3<f64>,
    /// A motion whose measured pose is not within this of its goal is still settling, m.
    pub settle_tolerance: f64,
    /// Longest settling time after a motion's last set point, s.
    pub settle_timeout: f64,
    /// The whole task is stopped after this long, s.
    pub max_task_time: f64,
}

impl Default for TaskConfig {
    fn default() -> Self {
        Self {
            needle: SutureNeedle::default(),
            snap: Some(SnapJaw::default()),
            speeds: Speeds::default(),
            period: 0.01,
            perception: PerceptionConfig::default(),
            belief: BeliefConfig::default(),
            insertion: InsertionConfig::default(),
            handling: HandlingConfig::default(),
            reach: ReachConfig::default(),
            thread: ThreadConfig::default(),
            recovery: RecoveryLimits::default(),
            right_safety: ArmSafety::default(),
            left_safety: ArmSafety::default(),
            jaw_in_tip: Isometry3::identity(),
            settle_tolerance: 0.002,
            settle_timeout: 2.0,
            max_task_time: 1800.0,
        }
    }
}

/// A setting that cannot work.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("invalid setting {field}: {reason}")]
pub struct ConfigError {
    /// Which setting.
    pub field: &'static str,
    /// Why.
    pub reason: String,
}

impl TaskConfig {
    /// The control period as a [`Duration`].
    pub fn period_duration(&self) -> Duration {
        Duration::from_secs_f64(self.period)
    }

    /// Checks every setting.
    ///
    /// # Errors
    /// [`ConfigError`] naming the first bad field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let pos = |field: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(ConfigError {
                    field,
                    reason: format!("{v} must be finite and positive"),
                })
            }
        };
        let unit = |field: &'static str, v: f64| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(ConfigError {
                    field,
                    reason: format!("{v} must lie in [0, 1]"),
                })
            }
        };
        pos("needle.radius", self.needle.radius)?;
        pos("needle.arc_angle", self.needle.arc_angle)?;
        pos("speeds.free", self.speeds.free)?;
        pos("speeds.tissue", self.speeds.tissue)?;
        pos("speeds.angular", self.speeds.angular)?;
        pos("speeds.jaw", self.speeds.jaw)?;
        pos("period", self.period)?;
        if self.period > 1.0 {
            return Err(ConfigError {
                field: "period",
                reason: "a control period above 1 s is not a control loop".into(),
            });
        }
        unit("perception.min_quality", self.perception.min_quality)?;
        if let Some(field) = self.belief.invalid_field() {
            return Err(ConfigError {
                field,
                reason: "must be finite and not negative (the measurement noise and the slip \
                         gate positive)"
                    .into(),
            });
        }
        pos("perception.retry_wait", self.perception.retry_wait)?;
        pos(
            "perception.consistency_translation",
            self.perception.consistency_translation,
        )?;
        pos(
            "perception.consistency_rotation",
            self.perception.consistency_rotation,
        )?;
        if self.insertion.horizon == 0 {
            return Err(ConfigError {
                field: "insertion.horizon",
                reason: "must be at least one pose".into(),
            });
        }
        pos(
            "insertion.replan_threshold",
            self.insertion.replan_threshold,
        )?;
        pos("insertion.abort_deviation", self.insertion.abort_deviation)?;
        unit("insertion.reanchor", self.insertion.reanchor)?;
        pos("insertion.exit_tolerance", self.insertion.exit_tolerance)?;
        pos(
            "insertion.approach_distance",
            self.insertion.approach_distance,
        )?;
        if !(self.insertion.approach_standoff.is_finite()
            && self.insertion.approach_standoff >= 0.0)
        {
            return Err(ConfigError {
                field: "insertion.approach_standoff",
                reason: "must be finite and non-negative".into(),
            });
        }
        pos("insertion.servo_tolerance", self.insertion.servo_tolerance)?;
        pos(
            "insertion.servo_rotation_tolerance",
            self.insertion.servo_rotation_tolerance,
        )?;
        if !(self.handling.grasp_search_step.is_finite() && self.handling.grasp_search_step >= 0.0)
        {
            return Err(ConfigError {
                field: "handling.grasp_search_step",
                reason: "must be finite and non-negative".into(),
            });
        }
        pos(
            "handling.approach_distance",
            self.handling.approach_distance,
        )?;
        pos("handling.retreat_distance", self.handling.retreat_distance)?;
        pos("reach.spin_lift", self.reach.spin_lift)?;
        pos("reach.spin_step", self.reach.spin_step)?;
        if self.reach.spin_step >= std::f64::consts::PI {
            return Err(ConfigError {
                field: "reach.spin_step",
                reason: format!("{} must be under half a turn (π)", self.reach.spin_step),
            });
        }
        if !(self.reach.roll_margin.is_finite() && self.reach.roll_margin >= 0.0) {
            return Err(ConfigError {
                field: "reach.roll_margin",
                reason: format!("{} must be finite and not negative", self.reach.roll_margin),
            });
        }
        if self.reach.roll_sign.abs() != 1.0 {
            return Err(ConfigError {
                field: "reach.roll_sign",
                reason: format!("{} must be 1 or -1", self.reach.roll_sign),
            });
        }
        pos("handling.verify_angle", self.handling.verify_angle)?;
        pos("handling.waypoint_angle", self.handling.waypoint_angle)?;
        pos("handling.pull_chunk_angle", self.handling.pull_chunk_angle)?;
        pos("handling.unseated_shift", self.handling.unseated_shift)?;
        pos("handling.jaw_zero_limit", self.handling.jaw_zero_limit)?;
        pos(
            "handling.second_grip_tolerance.0",
            self.handling.second_grip_tolerance.0,
        )?;
        pos(
            "handling.second_grip_tolerance.1",
            self.handling.second_grip_tolerance.1,
        )?;
        let share = self.handling.second_grip_share;
        if !(share.is_finite() && share > 0.0 && share <= 1.0) {
            return Err(ConfigError {
                field: "handling.second_grip_share",
                reason: "must be in (0, 1]".into(),
            });
        }
        pos("recovery.ready_timeout", self.recovery.ready_timeout)?;
        if !self.handling.calibration_turn.is_finite() {
            return Err(ConfigError {
                field: "handling.calibration_turn",
                reason: "must be a finite angle".into(),
            });
        }
        if !(self.handling.exit_margin.is_finite() && self.handling.exit_margin >= 0.0) {
            return Err(ConfigError {
                field: "handling.exit_margin",
                reason: "must be finite and non-negative".into(),
            });
        }
        pos("thread.length", self.thread.length)?;
        pos("thread.max_pull", self.thread.max_pull)?;
        if !(self.thread.tail >= 0.0 && self.thread.tail < self.thread.length) {
            return Err(ConfigError {
                field: "thread.tail",
                reason: "must be non-negative and shorter than the thread".into(),
            });
        }
        for (field, s) in [
            ("right_safety.max_tip_speed", &self.right_safety),
            ("left_safety.max_tip_speed", &self.left_safety),
        ] {
            pos(field, s.max_tip_speed)?;
            if s.max_tip_speed < self.speeds.free {
                return Err(ConfigError {
                    field,
                    reason: format!(
                        "{} m/s is below the free-space speed {} m/s: every motion would be refused",
                        s.max_tip_speed, self.speeds.free
                    ),
                });
            }
        }
        pos("settle_tolerance", self.settle_tolerance)?;
        pos("settle_timeout", self.settle_timeout)?;
        pos("max_task_time", self.max_task_time)?;
        if let Some(snap) = &self.snap {
            snap.graspable_range(&self.needle)
                .map_err(|e| ConfigError {
                    field: "snap",
                    reason: e.to_string(),
                })?;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_validate_and_bad_values_are_named() {
        TaskConfig::default().validate().unwrap();
        let mut c = TaskConfig::default();
        c.speeds.free = 0.1; // above the guard's tip speed
        assert_eq!(
            c.validate().unwrap_err().field,
            "right_safety.max_tip_speed"
        );
        let c = TaskConfig {
            period: f64::NAN,
            ..TaskConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "period");
        let c = TaskConfig {
            needle: SutureNeedle::from_length(0.01, 0.5, 0.3e-3),
            ..TaskConfig::default()
        };
        assert_eq!(c.validate().unwrap_err().field, "snap");
        let mut c = TaskConfig::default();
        c.handling.unseated_shift = -0.1;
        assert_eq!(c.validate().unwrap_err().field, "handling.unseated_shift");
        let mut c = TaskConfig::default();
        c.handling.second_grip_share = 1.5;
        assert_eq!(
            c.validate().unwrap_err().field,
            "handling.second_grip_share"
        );
        let mut c = TaskConfig::default();
        c.handling.second_grip_tolerance.1 = f64::NAN;
        assert_eq!(
            c.validate().unwrap_err().field,
            "handling.second_grip_tolerance.1"
        );
        // a config file written before the jaw sensing existed still reads, with it on
        let mut v = serde_json::to_value(TaskConfig::default().handling).unwrap();
        let m = v.as_object_mut().unwrap();
        m.remove("jaw_sensing");
        m.remove("unseated_shift");
        m.remove("jaw_zero_reference");
        m.remove("jaw_zero_limit");
        m.remove("second_grip_check");
        m.remove("second_grip_tolerance");
        let h: HandlingConfig = serde_json::from_value(v).unwrap();
        assert!(h.jaw_sensing && h.jaw_zero_reference && h.second_grip_check);
        assert_eq!(h.jaw_zero_limit, HandlingConfig::default().jaw_zero_limit);
        assert_eq!(h.unseated_shift, HandlingConfig::default().unseated_shift);
    }
}
