//! The machine's memory, grouped by what shares it: the grasp geometry fixed at set-up
//! ([`Grips`]), the hardware and how it is driven ([`Rig`]), what the machine believes about the
//! arms and the needle ([`Belief`]), the last look at it ([`Sensing`]), the left arm's calibration
//! ([`Calibration`], S0 and every first grasp by the left arm), the insertion in progress
//! ([`Insertion`], S2), the pull through the tissue ([`Pulling`], S3), the thread budget
//! ([`Thread`], S4) and the bookkeeping of the task ([`Bookkeeping`]).

use super::phase::Phase;
use super::Guarded;
use crate::belief::ArmErrors;
use crate::motion::{Lane, MotionParams};
use crate::perception::NeedleEstimate;
use crate::planning::{SurgeonInput, ThrowPlan};
use crate::report::{FailureCause, Role};
use mts_hal::{Arm, Clock, Gripper, SnapJaw, StereoFrame};
use nalgebra::{Isometry3, Vector3};
use std::sync::Arc;
use std::time::Duration;

/// The grasp geometry, fixed at set-up.
#[derive(Debug, Clone, Copy)]
pub(super) struct Grips {
    /// The jaw's SNAP geometry (the default one when the config has none).
    pub(super) snap: SnapJaw,
    /// Arc parameter of `N_S`, where the right arm holds the needle, rad.
    pub(super) suture_s: f64,
    /// Arc parameter of `N_T`, where the left arm grasps the needle, rad.
    pub(super) tip_s: f64,
    /// The SNAP's graspable arc parameters `(lo, hi)`, rad.
    pub(super) graspable: (f64, f64),
}

/// The hardware as the machine drives it: both arms (right = index 0, left = index 1) inside
/// their safety decorators, a motion lane each, the camera and the clock.
pub(super) struct Rig<A: Arm + Gripper, S> {
    pub(super) arms: [Guarded<A>; 2],
    pub(super) lanes: [Lane; 2],
    /// Each arm's base in the world (left camera) frame, from the camera's registration.
    pub(super) base_in_world: [Isometry3<f64>; 2],
    pub(super) params: MotionParams,
    pub(super) camera: S,
    pub(super) clock: Arc<dyn Clock>,
}

/// The correction of an arm's error along the needle that an unseated grasp near an end of the
/// graspable range suggests (applied at most once per arm).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) enum AlongArcShift {
    /// Not tried yet.
    Untried,
    /// Applied (the jaw-frame shift, m); the next jaw check confirms or takes it back.
    Applied(Vector3<f64>),
    /// Confirmed by a seated grasp, or taken back.
    Settled,
}

/// What the machine believes about the arms and the needle.
#[derive(Debug, Clone)]
pub(super) struct Belief {
    /// Each arm's error belief (registration, kinematics, grasp).
    pub(super) errors: [ArmErrors; 2],
    /// The point the world-frame errors turn about (the wound's centre).
    pub(super) pivot: Vector3<f64>,
    /// Which arm holds the needle.
    pub(super) holder: Option<Role>,
    /// The nominal needle-in-jaw pose of the current grasp.
    pub(super) grasp_nominal: Isometry3<f64>,
    /// The believed needle-in-jaw pose of the current grasp (nominal corrected by the belief).
    pub(super) needle_in_jaw: Isometry3<f64>,
    /// The needle as seen when the last grasp approach was queued.
    pub(super) grasp_needle: Isometry3<f64>,
    /// The needle before the last motion (to tell a needle left behind).
    pub(super) before_motion: Option<Isometry3<f64>>,
    /// Each arm's correction along the needle after an unseated grasp (see `jaw_check`).
    pub(super) along_arc: [AlongArcShift; 2],
    /// The right arm's error belief just after it last took the needle in a hand-off: its
    /// next hand-off grasp is made at about the same configuration (the wrist unwound), where
    /// the error of a cable-driven wrist is what it was then, not what the insertion left.
    pub(super) at_hand_off: Option<ArmErrors>,
}

/// The last look at the needle.
#[derive(Debug, Default)]
pub(super) struct Sensing {
    /// The frame buffer the camera captures into.
    pub(super) frame: StereoFrame,
    /// Misses in a row (against `perception.retries`).
    pub(super) misses: u32,
    /// The last accepted estimate.
    pub(super) last_estimate: Option<NeedleEstimate>,
    /// A new grasp since the last accepted estimate (a hint to the tracker).
    pub(super) regrasped: bool,
    /// The oldest a delivered frame has been when captured (exposure to capture): after an
    /// arm comes to rest, a frame exposed since is delivered by then.
    pub(super) frame_age: Duration,
    /// Waits in a row for a frame exposed after the arms came to rest.
    pub(super) stale_waits: u32,
}

/// Each jaw's zero reference, taken at set-up (`jaw_zero`): a closed jaw is classified by how
/// far its reading is from the reading at a known contact, not by the reading's absolute value.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct JawZero {
    /// Per arm (right, left): the reading minus the contact angle at the reference, rad; `None`
    /// until taken (or when refused), and readings are taken as they are.
    pub(super) offset: [Option<f64>; 2],
    /// The set-up has run (taken or refused).
    pub(super) done: bool,
}

/// The left arm's calibration (S0), and the grasp search before it is calibrated.
#[derive(Debug, Clone, Copy)]
pub(super) struct Calibration {
    /// A grasp by the left arm has held (the S0 check, or S3's).
    pub(super) left_calibrated: bool,
    /// S0 is under way (its hand-off back runs through S5).
    pub(super) calibrating: bool,
    /// S0 rounds done.
    pub(super) rounds: u32,
    /// The left arm's residual at the last round, m (0 within the servo tolerances).
    pub(super) residual: f64,
    /// Index of the grasp-search offset of the left arm's next grasp.
    pub(super) grasp_search: usize,
    /// Per arm (right, left): grasps the jaw check refused in a row while the other arm held
    /// the needle; the next approach is moved by the search offset of this index (a retry
    /// aimed as before closes where the refused one did: same belief, same estimate).
    pub(super) retry_search: [usize; 2],
}

/// The insertion under way (S2).
#[derive(Debug, Clone, Default)]
pub(super) struct Insertion {
    /// The tip path to follow (the plan, re-anchored and re-planned as the insertion goes).
    pub(super) path: Vec<Isometry3<f64>>,
    /// Index of the last path pose queued.
    pub(super) progress: usize,
    /// A rolling-horizon check is due before the next piece.
    pub(super) check_due: bool,
    /// The approach's goals in the right arm's base frame (retraced on a retraction).
    pub(super) approach_goals: Vec<Isometry3<f64>>,
    /// The goals queued in the tissue, base frame (retraced on a retraction).
    pub(super) inserted: Vec<Isometry3<f64>>,
    /// Visual-servo iterations at the pre-entry pose.
    pub(super) servo_iter: u32,
    /// Consecutive rolling checks whose estimate lay beyond the abort deviation (one is
    /// refused as a wrong estimate; a second in a row aborts the insertion).
    pub(super) far_estimates: u32,
}

/// The pull of the needle through the tissue (S3).
#[derive(Debug, Clone, Default)]
pub(super) struct Pulling {
    /// The angle still to turn about the centre of curvature, rad.
    pub(super) remaining: f64,
    /// The needle where the insertion left it, as the right arm believed it when S3 began: the
    /// channel the pull must follow (every piece of the pull aims at this pose turned about its
    /// centre, so that belief errors do not add up along the pull).
    pub(super) channel: Option<Isometry3<f64>>,
    /// The left arm's belief before the test pull's update (restored if the grasp did not hold).
    pub(super) snapshot: Option<ArmErrors>,
    /// Grasps at `N_T` re-made in this throw because the needle moved as the left jaw closed
    /// ([`crate::HandlingConfig::second_grip_check`]).
    pub(super) second_grip_retries: u32,
}

/// The thread budget (S4).
#[derive(Debug, Clone, Copy)]
pub(super) struct Thread {
    /// Thread still free to use, m.
    pub(super) free: f64,
    /// What will be free once the running pull is confirmed, m.
    pub(super) pending: f64,
}

/// Attempts of each recovery class in the current throw.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Attempts {
    pub(super) insertion: u32,
    pub(super) grasp: u32,
    pub(super) handoff: u32,
}

/// Where the task is: the input, the plans, the current throw and state, retries and times.
#[derive(Debug, Clone)]
pub(super) struct Bookkeeping {
    pub(super) input: Option<SurgeonInput>,
    pub(super) plans: Vec<ThrowPlan>,
    /// Index of the current throw.
    pub(super) throw: usize,
    pub(super) phase: Phase,
    pub(super) attempts: Attempts,
    /// The failure being recovered from.
    pub(super) pending: Option<FailureCause>,
    pub(super) started_at: Duration,
    pub(super) last_step: Duration,
    pub(super) throw_started: Duration,
}
