//! The simulated suturing world: two PSM tool tips with needle-driver jaws (one SNAP each, or
//! flat), a rigid 39 mm 3/8-circle needle with suture thread, a tissue phantom (1 mm skin over
//! foam) with a wound, and a camera whose registration to the robots carries a seeded error.
//!
//! The world owns no arm physics: whoever simulates the PSMs (the plant) passes each arm's true
//! tool-tip pose and jaw angle to [`World::step`] every control period, with the simulated time.
//! The world answers with the needle's true pose, which jaw holds it, the thread, the tissue and
//! the per-throw records and failure events. Everything is deterministic for a given
//! [`WorldConfig::seed`] and input sequence.
//!
//! # Frames
//! - **World `W`**: origin at the centre of the default (level) phantom's top (skin) surface, `z`
//!   up (out of the tissue, against gravity), `x` along the default wound. All poses the world
//!   takes and reports are in `W`, in metres. The default phantom occupies `|x| ≤ size_x/2,
//!   |y| ≤ size_y/2, −thickness ≤ z ≤ 0`; a tilted or moved one is placed by its surface frame
//!   `P` ([`tissue::TissuePhantom::surface_in_world`]) and occupies that box in `P`.
//! - **Arm base `B_i`**: [`ArmConfig::base_in_world`]; `tip_in_world = base_in_world ·
//!   tip_in_base` ([`ArmConfig::tip_in_world`]).
//! - **Tool tip `T_i`**: the dVRK tool-tip frame (`z` along the jaws towards their tips, jaws
//!   opening in the `y–z` plane) — the pose the plant reports.
//! - **Jaw `J_i`**: the HAL's jaw frame (origin at the SNAP groove, `y` the closing direction
//!   normal to the SNAP face, `z` along the jaw; see `mts_hal::gripper`):
//!   `jaw_in_world = tip_in_world · jaw_in_tip` ([`ArmConfig::jaw_in_tip`], default: the groove
//!   3 mm behind the tool-tip origin along `−z`).
//! - **Needle `N`**: the HAL's needle frame (centre of curvature, `z` normal, arc from the suture
//!   end `N_S` at `+x` counter-clockwise to the tip `N_T`; `mts_hal::needle`). A held needle's pose
//!   is `needle_in_world = jaw_in_world · needle_in_jaw`.
//! - **Wound `D`**: [`tissue::Wound::wound_in_phantom`] (in `P`), origin at the wound's first
//!   centre-line point on the surface, `x` along the wound, `z` = `P`'s `z`; the **left** tissue
//!   boundary is `+y` of the centre line ([`Side::Left`]).
//! - **Camera `C`**: the left camera, OpenCV convention (`z` forward, `x` right, `y` down),
//!   [`WorldConfig::camera_in_world`]. See [`registration`] for the registration error.
//!
//! # Use
//! ```
//! use mts_sim::world::{ArmInput, World, WorldConfig};
//! use nalgebra::Isometry3;
//!
//! let mut world = World::new(WorldConfig::default())?;
//! // the default config starts with the needle held by arm 0 at its suture end
//! let tip = Isometry3::translation(0.0, -0.01, 0.03);
//! let arms = [
//!     ArmInput { tip_in_world: tip, jaw_angle: -0.17 },
//!     ArmInput { tip_in_world: Isometry3::translation(0.05, 0.0, 0.05), jaw_angle: 1.0 },
//! ];
//! world.step(0.001, &arms)?;
//! assert_eq!(world.holders(), [true, false]);
//! let needle_tip = world.needle_tip_in_world();
//! assert!(needle_tip.translation.z > 0.0);
//! # Ok::<(), mts_sim::world::WorldError>(())
//! ```

pub mod grasp;
pub mod insertion;
pub mod judge;
pub mod noise;
pub mod pickup;
pub mod registration;
pub mod thread;
pub mod tissue;

pub use grasp::{FlatClosing, GraspConfig, MissReason};
pub use insertion::{
    InsertionConfig, SurfacePoint, ThreadAtThrow, ThrowCriteria, ThrowFailure, ThrowOutcome,
    ThrowRecord, ThrowTarget,
};
pub use judge::{PhysicalFailure, SutureIntent};
pub use noise::{PoseNoise, SeededNoise};
pub use registration::Registration;
pub use thread::{helical_loop_length, ThreadConfig, ThreadFault};
pub use tissue::{Region, Side, TissuePhantom, Wound, WoundCoords};

use insertion::ChannelPoint;
use mts_hal::{SnapJaw, SutureNeedle};
use nalgebra::{Isometry3, Point3, Rotation3, Translation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};
use thread::Segment;
use tissue::TissueModel;

/// One arm of the world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ArmConfig {
    /// Name (the HAL's robot name, e.g. `"PSM1"`).
    pub name: String,
    /// The arm's base frame in the world (used for registration and by
    /// [`ArmConfig::tip_in_world`]).
    pub base_in_world: Isometry3<f64>,
    /// The jaw frame (SNAP groove) in the tool-tip frame.
    pub jaw_in_tip: Isometry3<f64>,
    /// Whether the jaw carries a SNAP; `false` is a standard flat needle driver.
    pub snap: bool,
    /// SNAP geometry (also gives the jaw width and opening for a flat jaw).
    pub jaw: SnapJaw,
    /// Grasp and hold parameters.
    pub grasp: GraspConfig,
}

impl ArmConfig {
    /// An arm with a SNAP jaw (or a flat one when `snap` is false) at `base_in_world`.
    pub fn new(name: &str, base_in_world: Isometry3<f64>, snap: bool) -> Self {
        Self {
            name: name.to_string(),
            base_in_world,
            jaw_in_tip: Isometry3::translation(0.0, 0.0, -3.0e-3),
            snap,
            jaw: SnapJaw::default(),
            grasp: if snap {
                GraspConfig::snap()
            } else {
                GraspConfig::flat()
            },
        }
    }

    /// The tool tip in the world from the tool tip in the arm's base frame.
    pub fn tip_in_world(&self, tip_in_base: &Isometry3<f64>) -> Isometry3<f64> {
        self.base_in_world * tip_in_base
    }

    fn hold_capacity(&self, seated: bool) -> (f64, f64) {
        let k = if self.snap && !seated {
            self.grasp.unseated_hold_factor
        } else {
            1.0
        };
        (k * self.grasp.hold_force, k * self.grasp.hold_torque)
    }
}

/// Where the needle is at the start.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum InitialNeedle {
    /// Held by arm `arm` in the SNAP rest pose at arc parameter `grasp_s` (rad from the suture
    /// end); the world pose follows at the first step.
    InJaw {
        /// 0 or 1.
        arm: usize,
        /// Grasp arc parameter, rad.
        grasp_s: f64,
    },
    /// Lying free at a pose.
    Resting {
        /// The needle frame in the world.
        needle_in_world: Isometry3<f64>,
    },
}

/// Everything that defines a world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct WorldConfig {
    /// Seed of every random draw.
    pub seed: u64,
    /// The needle.
    pub needle: SutureNeedle,
    /// The two arms: index 0 is PSM1 (the right arm, which inserts), 1 is PSM2 (left).
    pub arms: [ArmConfig; 2],
    /// The phantom and its wound.
    pub tissue: TissuePhantom,
    /// Tissue–needle interaction.
    pub insertion: InsertionConfig,
    /// What makes a throw successful.
    pub criteria: ThrowCriteria,
    /// The thread.
    pub thread: ThreadConfig,
    /// The left camera in the world (OpenCV frame).
    pub camera_in_world: Isometry3<f64>,
    /// Error of the camera-to-robot registration (drawn once per arm).
    pub registration_error: PoseNoise,
    /// The needle at the start.
    pub initial_needle: InitialNeedle,
    /// Height of the surface a dropped needle lands on, m (the phantom's top by default).
    pub table_z: f64,
}

/// A camera pose looking from `eye` at `target` (OpenCV frame: `z` forward, `y` down, with the
/// world's `+z` up in the image).
pub fn look_at(eye: Point3<f64>, target: Point3<f64>) -> Isometry3<f64> {
    let z = (target - eye).normalize();
    let x0 = z.cross(&Vector3::z());
    let x = if x0.norm() > 1e-9 {
        x0.normalize()
    } else {
        Vector3::x()
    };
    let y = z.cross(&x);
    let rot = Rotation3::from_basis_unchecked(&[x, y, z]);
    Isometry3::from_parts(
        Translation3::from(eye.coords),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

impl Default for WorldConfig {
    /// The report's set-up: both arms with SNAP, PSM1 to the right (+x) and PSM2 to the left of
    /// the phantom, the default phantom and wound, the left camera 25 cm above and 12 cm in front
    /// of the wound looking at its centre, registration error 1 mm / 1° per axis, the needle in
    /// PSM1's jaw near its suture end.
    fn default() -> Self {
        let needle = SutureNeedle::default();
        let snap = SnapJaw::default();
        let grasp_s = snap
            .graspable_range(&needle)
            .map(|r| r.0 + mts_fsm::GRASP_MARGIN_RAD)
            .unwrap_or(0.35);
        Self {
            seed: 1,
            needle,
            arms: [
                ArmConfig::new("PSM1", Isometry3::translation(0.10, -0.05, 0.12), true),
                ArmConfig::new("PSM2", Isometry3::translation(-0.10, -0.05, 0.12), true),
            ],
            tissue: TissuePhantom::default(),
            insertion: InsertionConfig::default(),
            criteria: ThrowCriteria::default(),
            thread: ThreadConfig::default(),
            camera_in_world: look_at(Point3::new(0.0, -0.12, 0.25), Point3::origin()),
            registration_error: PoseNoise::from_mm_deg(1.0, 1.0),
            initial_needle: InitialNeedle::InJaw { arm: 0, grasp_s },
            table_z: 0.0,
        }
    }
}

impl WorldConfig {
    /// The default world with SNAP on both jaws (`true`) or flat jaws on both (`false`).
    pub fn with_snap(snap: bool) -> Self {
        let mut c = Self::default();
        for a in &mut c.arms {
            *a = ArmConfig::new(&a.name, a.base_in_world, snap);
        }
        c
    }
}

/// Errors of the world.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum WorldError {
    /// A configuration value is invalid.
    #[error("invalid world configuration: {field}")]
    InvalidConfig {
        /// What is wrong.
        field: &'static str,
    },
    /// The SNAP geometry does not fit the needle.
    #[error("SNAP geometry: {0}")]
    Snap(#[from] mts_hal::SnapError),
    /// Time went backwards.
    #[error("time went backwards: {now} s after {previous} s")]
    TimeWentBackwards {
        /// The time passed in, s.
        now: f64,
        /// The previous time, s.
        previous: f64,
    },
    /// An input is NaN or infinite.
    #[error("non-finite input for arm {arm}")]
    NonFiniteInput {
        /// The arm index.
        arm: usize,
    },
}

/// One arm's true state, passed in each step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmInput {
    /// The true tool-tip pose in the world, m.
    pub tip_in_world: Isometry3<f64>,
    /// The true jaw opening angle, rad (0 closed, positive open, negative squeezing).
    pub jaw_angle: f64,
}

/// What happened, with when.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WorldEvent {
    /// Simulated time, s.
    pub time: f64,
    /// What.
    pub kind: EventKind,
}

/// Why a grasp was lost.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum LossCause {
    /// Tissue forces exceeded the jaw's holding force.
    TissueForce,
    /// Thread tension exceeded the jaw's holding force.
    ThreadTension,
    /// The two jaws held the needle with too inconsistent poses (failed hand-off).
    HandOffStress,
}

/// The kinds of world events.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum EventKind {
    /// A jaw closed and grasped the needle at arc parameter `grasp_s`; `seated` is false for a
    /// SNAP that pinched the needle outside its capture region (a weak grasp).
    Grasped {
        /// Arm index.
        arm: usize,
        /// Arc parameter at the groove, rad.
        grasp_s: f64,
        /// Whether the needle sits in the groove (always true for a flat jaw).
        seated: bool,
    },
    /// A jaw closed but did not grasp the needle.
    GraspMissed {
        /// Arm index.
        arm: usize,
        /// Why.
        reason: MissReason,
    },
    /// A jaw opened and let go of the needle.
    Released {
        /// Arm index.
        arm: usize,
    },
    /// The needle rotated in a jaw (grip torque exceeded, or re-seated in a hand-off).
    Slipped {
        /// Arm index.
        arm: usize,
    },
    /// A jaw lost the needle.
    GraspLost {
        /// Arm index.
        arm: usize,
        /// Why.
        cause: LossCause,
    },
    /// Both jaws held the needle with inconsistent poses.
    HandOffStress {
        /// Position discrepancy at the grasp points, m.
        position_error: f64,
        /// Orientation discrepancy, rad.
        rotation_error: f64,
    },
    /// The needle fell (held by no jaw, not in tissue).
    NeedleDropped,
    /// The needle's tip entered the skin.
    TissueEntered {
        /// Throw index.
        throw: usize,
        /// Side of the wound.
        side: Side,
    },
    /// The tip passed from one side's tissue into the other's.
    WoundCrossed {
        /// Throw index.
        throw: usize,
    },
    /// The tip left the skin through the top surface.
    TissueExited {
        /// Throw index.
        throw: usize,
        /// Side of the wound.
        side: Side,
    },
    /// The tip left the phantom through its bottom or sides.
    PhantomExited {
        /// Throw index.
        throw: usize,
    },
    /// The needle left the tissue back out of its entry hole without crossing the wound (a
    /// withdrawn insertion): the throw starts again at the next entry.
    NeedleWithdrawn {
        /// Throw index.
        throw: usize,
    },
    /// The needle has been pulled completely through.
    NeedleThrough {
        /// Throw index.
        throw: usize,
    },
    /// The needle tore the skin.
    TissueTorn {
        /// Throw index.
        throw: usize,
    },
    /// A thread loop became taut.
    ThreadTaut {
        /// Throw index whose loop tightened.
        throw: usize,
        /// Tension, N.
        tension: f64,
    },
    /// A loop's tension puckered the wound (above `ThreadConfig::pucker_tension`).
    WoundPuckered {
        /// Throw index whose loop puckered the wound.
        throw: usize,
        /// Tension, N.
        tension: f64,
    },
    /// A loop's tension cut the suture through the tissue.
    SutureCutThrough {
        /// Throw index.
        throw: usize,
    },
    /// The thread broke (the needle is free of it).
    ThreadBroke {
        /// Tension, N.
        tension: f64,
    },
}

/// What supports the needle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum NeedleSupport {
    /// Held by one or both jaws.
    Held,
    /// Held by nothing but lodged in tissue.
    Tissue,
    /// Lying free.
    Resting,
}

/// A tool for the renderer.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ToolState {
    /// Tool tip, world frame.
    pub tip_in_world: Isometry3<f64>,
    /// Jaw (groove) frame, world frame.
    pub jaw_in_world: Isometry3<f64>,
    /// Jaw angle, rad.
    pub jaw_angle: f64,
    /// Whether the jaw is closed.
    pub closed: bool,
    /// Whether it holds the needle.
    pub holding: bool,
    /// Whether it carries a SNAP.
    pub snap: bool,
}

/// What a renderer needs to draw the scene (world frame).
#[derive(Debug, Clone, PartialEq)]
pub struct Scene<'a> {
    /// Time, s.
    pub time: f64,
    /// Needle geometry.
    pub needle: &'a SutureNeedle,
    /// Needle pose.
    pub needle_in_world: Isometry3<f64>,
    /// Both tools.
    pub tools: [ToolState; 2],
    /// Phantom geometry.
    pub tissue: &'a TissuePhantom,
    /// Tissue deflection of each side `[left, right]`, m (translate that side's surface by it).
    pub tissue_deflection: [Vector3<f64>; 2],
    /// The two tissue boundaries on the surface, `[left, right]`.
    pub wound_boundaries: &'a [Vec<Point3<f64>>; 2],
    /// The thread, from its tail to the needle's suture end.
    pub thread: Vec<Point3<f64>>,
    /// The true left camera pose.
    pub camera_in_world: Isometry3<f64>,
}

#[derive(Debug, Clone, Copy)]
struct Hold {
    needle_in_jaw: Isometry3<f64>,
    seated: bool,
    since: f64,
    slipping: bool,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum SegKind {
    Tail,
    /// Loop from the exit of throw k to the entry of throw k+1.
    Loop(usize),
    /// From the exit of throw k to the needle.
    Free(usize),
}

#[derive(Debug, Clone, Default)]
struct ThrowState {
    pts: Vec<ChannelPoint>,
    /// Thread has entered this channel.
    thread_in: bool,
    loop_taut_reported: bool,
    cut_reported: bool,
    pucker_reported: bool,
}

/// The simulated world (see the module docs).
#[derive(Debug, Clone)]
pub struct World {
    cfg: WorldConfig,
    tissue: TissueModel,
    boundaries: [Vec<Point3<f64>>; 2],
    registration: Registration,
    grasp_noise: [SeededNoise; 2],
    time: f64,
    started: bool,
    inputs: [ArmInput; 2],
    jaw_in_world: [Isometry3<f64>; 2],
    closed: [bool; 2],
    holds: [Option<Hold>; 2],
    needle_in_world: Isometry3<f64>,
    support: NeedleSupport,
    deflection: [Vector3<f64>; 2],
    tip_region: Region,
    throws: Vec<ThrowRecord>,
    states: Vec<ThrowState>,
    active: Option<usize>,
    intended: Vec<ThrowTarget>,
    segments: Vec<(SegKind, Segment)>,
    seg_buf: Vec<Segment>,
    thread_broken: bool,
    thread_tension: f64,
    events: Vec<WorldEvent>,
}

fn finite_iso(p: &Isometry3<f64>) -> bool {
    p.translation.vector.iter().all(|v| v.is_finite())
        && p.rotation.coords.iter().all(|v| v.is_finite())
}

/// Arc parameter of the point of the needle (pose `pose`) nearest to `w`, and that point.
fn nearest_on_arc(
    needle: &SutureNeedle,
    pose: &Isometry3<f64>,
    w: &Point3<f64>,
) -> (f64, Point3<f64>) {
    let q = pose.inverse_transform_point(w);
    let tau = std::f64::consts::TAU;
    let mut phi = q.y.atan2(q.x).rem_euclid(tau);
    if phi > needle.arc_angle + 0.5 * (tau - needle.arc_angle) {
        phi -= tau;
    }
    let c = phi.clamp(0.0, needle.arc_angle);
    (phi, pose * needle.point_at(c))
}

/// Orientation with the needle plane flat (normal ±z), keeping the heading.
fn lay_flat(pose: &Isometry3<f64>, z: f64, wire: f64) -> Isometry3<f64> {
    let n = pose.rotation * Vector3::z();
    let target = if n.z >= 0.0 {
        Vector3::z()
    } else {
        -Vector3::z()
    };
    let fix =
        UnitQuaternion::rotation_between(&n, &target).unwrap_or_else(UnitQuaternion::identity);
    let mut p = *pose;
    p.rotation = fix * pose.rotation;
    p.translation.vector.z = z + 0.5 * wire;
    p
}

fn sag(
    out: &mut Vec<Point3<f64>>,
    a: Point3<f64>,
    b: Point3<f64>,
    length: f64,
    up: bool,
    floor: f64,
) {
    let g = (b - a).norm();
    let n = 8;
    let h = if length > g && g > 1e-9 {
        (3.0 * g * (length - g) / 8.0).sqrt()
    } else {
        0.0
    };
    for k in 1..=n {
        let t = k as f64 / n as f64;
        let mut p = a + (b - a) * t;
        let bump = 4.0 * h * t * (1.0 - t);
        p.z += if up { bump } else { -bump };
        p.z = p.z.max(floor);
        out.push(p);
    }
}

impl World {
    /// A world from its configuration.
    ///
    /// # Errors
    /// [`WorldError::InvalidConfig`] naming the bad field, [`WorldError::Snap`] if a jaw's SNAP
    /// does not fit the needle (or the initial grasp parameter is off the graspable range).
    pub fn new(cfg: WorldConfig) -> Result<Self, WorldError> {
        let bad = |field| WorldError::InvalidConfig { field };
        let tissue = TissueModel::new(cfg.tissue.clone()).map_err(bad)?;
        if !cfg.insertion.is_valid() {
            return Err(bad("insertion"));
        }
        if !cfg.thread.is_valid() {
            return Err(bad("thread"));
        }
        if !cfg.registration_error.is_valid() {
            return Err(bad("registration_error"));
        }
        if !cfg.table_z.is_finite() || !finite_iso(&cfg.camera_in_world) {
            return Err(bad("table_z or camera_in_world"));
        }
        for a in &cfg.arms {
            if !a.grasp.is_valid() {
                return Err(bad("arms[].grasp"));
            }
            if !finite_iso(&a.base_in_world) || !finite_iso(&a.jaw_in_tip) {
                return Err(bad("arms[] poses"));
            }
            a.jaw.centre_height(&cfg.needle)?;
        }
        let mut holds = [None, None];
        let mut needle_in_world = Isometry3::identity();
        let mut support = NeedleSupport::Resting;
        match cfg.initial_needle {
            InitialNeedle::InJaw { arm, grasp_s } => {
                let a = cfg.arms.get(arm).ok_or(bad("initial_needle.arm"))?;
                let nj = a.jaw.needle_in_jaw(&cfg.needle, grasp_s)?;
                holds[arm] = Some(Hold {
                    needle_in_jaw: nj,
                    seated: true,
                    since: 0.0,
                    slipping: false,
                });
                support = NeedleSupport::Held;
            }
            InitialNeedle::Resting { needle_in_world: p } => {
                if !finite_iso(&p) {
                    return Err(bad("initial_needle.needle_in_world"));
                }
                needle_in_world = p;
            }
        }
        let closed = [holds[0].is_some(), holds[1].is_some()];
        let mut reg_noise = SeededNoise::new(cfg.seed, 100);
        let true_reg = [0, 1].map(|i| cfg.arms[i].base_in_world.inverse() * cfg.camera_in_world);
        // the error is a small pose about the workspace centre (W's origin): see `registration`
        let est = [0, 1].map(|i| {
            let e = reg_noise.pose(&cfg.registration_error);
            (e * cfg.arms[i].base_in_world).inverse() * cfg.camera_in_world
        });
        let registration = Registration {
            robots: [cfg.arms[0].name.clone(), cfg.arms[1].name.clone()],
            true_left_camera_in_base: true_reg,
            estimated_left_camera_in_base: est,
        };
        let boundaries = tissue.boundaries();
        let grasp_noise = [SeededNoise::new(cfg.seed, 1), SeededNoise::new(cfg.seed, 2)];
        let tail = Segment {
            length: cfg.thread.length,
            span: 0.0,
            tail: true,
        };
        let idle = ArmInput {
            tip_in_world: Isometry3::identity(),
            jaw_angle: 1.0,
        };
        Ok(Self {
            tissue,
            boundaries,
            registration,
            grasp_noise,
            time: 0.0,
            started: false,
            inputs: [idle; 2],
            jaw_in_world: [Isometry3::identity(); 2],
            closed,
            holds,
            needle_in_world,
            support,
            deflection: [Vector3::zeros(); 2],
            tip_region: Region::Outside,
            throws: Vec::new(),
            states: Vec::new(),
            active: None,
            intended: Vec::new(),
            segments: vec![(SegKind::Tail, tail)],
            seg_buf: Vec::with_capacity(16),
            thread_broken: false,
            thread_tension: 0.0,
            events: Vec::with_capacity(256),
            cfg,
        })
    }

    /// The configuration.
    pub fn config(&self) -> &WorldConfig {
        &self.cfg
    }

    /// Simulated time of the last step, s.
    pub fn time(&self) -> f64 {
        self.time
    }

    /// Lays out the suture the surgeon asked for on the world's own wound
    /// ([`judge::intended_bites`]): throw `k`'s record carries the `k`-th intended bite as its
    /// target, and its outcome judges the entry and exit against it. Returns the bites.
    pub fn lay_out_suture(&mut self, intent: &SutureIntent) -> &[ThrowTarget] {
        let line = self.wound_centre_line_on_surface();
        self.intended = judge::intended_bites(&line, &self.cfg.tissue.surface_in_world, intent);
        &self.intended
    }

    /// The intended bites ([`Self::lay_out_suture`]; empty before).
    pub fn intended_bites(&self) -> &[ThrowTarget] {
        &self.intended
    }

    /// Ends the current throw (the task gives up on it or moves on); its outcome is then final:
    /// a throw pulled through whose loop kept more slack than `ThreadConfig::max_slack` is loose.
    pub fn end_throw(&mut self) {
        if let Some(k) = self.active.take() {
            if self.throws[k].ended_at.is_none() {
                self.throws[k].ended_at = Some(self.time);
            }
            self.judge_slack(k);
        }
    }

    /// Records what the thread did to throw `k` (a cut-through overrides a pucker; the first of
    /// the others stays).
    fn thread_fault(&mut self, k: usize, fault: ThreadFault) {
        let Some(rec) = self.throws.get_mut(k) else {
            return;
        };
        let replace = matches!(
            (rec.thread_fault, fault),
            (None, _)
                | (
                    Some(ThreadFault::Puckered { .. }),
                    ThreadFault::CutThrough { .. }
                )
        );
        if replace {
            rec.thread_fault = Some(fault);
        }
    }

    /// Throw `k` has ended: its loop (over the wound from the previous throw; the first throw's
    /// is the tail, anchored by the stopper, not judged) must be taut.
    fn judge_slack(&mut self, k: usize) {
        let rec = &self.throws[k];
        if k == 0 || !rec.needle_through {
            return;
        }
        if let Some(th) = rec.thread {
            if th.slack > self.cfg.thread.max_slack {
                self.thread_fault(k, ThreadFault::Loose { slack: th.slack });
            }
        }
    }

    /// Advances the world to time `t` (s) with both arms' true tool-tip poses and jaw angles, and
    /// returns the events of this step.
    ///
    /// Order within a step: jaws that close grasp the needle at its pose of the previous step
    /// (all closings before all openings, so a hand-off that engages one jaw and disengages the
    /// other in the same step passes the needle over); then the needle follows its holder(s);
    /// then tissue and thread respond.
    ///
    /// # Errors
    /// [`WorldError::TimeWentBackwards`] if `t` is below the previous time,
    /// [`WorldError::NonFiniteInput`] on NaN/infinite inputs. The world is unchanged on error.
    pub fn step(&mut self, t: f64, arms: &[ArmInput; 2]) -> Result<&[WorldEvent], WorldError> {
        if !t.is_finite() || t < self.time {
            return Err(WorldError::TimeWentBackwards {
                now: t,
                previous: self.time,
            });
        }
        for (i, a) in arms.iter().enumerate() {
            if !finite_iso(&a.tip_in_world) || !a.jaw_angle.is_finite() {
                return Err(WorldError::NonFiniteInput { arm: i });
            }
        }
        let first_event = self.events.len();
        let dt = t - self.time;
        self.time = t;
        self.inputs = *arms;
        for ((jw, a), c) in self.jaw_in_world.iter_mut().zip(arms).zip(&self.cfg.arms) {
            *jw = a.tip_in_world * c.jaw_in_tip;
        }
        if !self.started {
            self.started = true;
            if let Some((i, h)) = self
                .holds
                .iter()
                .enumerate()
                .find_map(|(i, h)| h.map(|h| (i, h)))
            {
                self.needle_in_world = self.jaw_in_world[i] * h.needle_in_jaw;
            }
        }
        let prev_pose = self.needle_in_world;
        let was_held = self.holds.iter().any(|h| h.is_some());
        self.update_jaws(t, arms);
        let mut pose = self.held_pose(t).unwrap_or(prev_pose);
        let held = self.holds.iter().any(|h| h.is_some());
        let engaged = self.needle_engaged(&pose);
        if engaged {
            pose = self.tissue_step(t, dt, &prev_pose, pose);
        } else {
            let k = (-dt / self.cfg.insertion.relaxation_time).exp();
            for d in &mut self.deflection {
                *d *= k;
            }
            if !held && was_held {
                self.push(EventKind::NeedleDropped);
            }
            if !held {
                pose = lay_flat(&pose, self.cfg.table_z, self.cfg.needle.wire_diameter);
            }
            if self.tip_region.is_tissue() {
                // the tip left the tissue with nothing of the needle left in it: drawn back
                // out of its entry hole, or out of a channel the body no longer occupies
                let tip = pose * self.cfg.needle.point_at(self.cfg.needle.arc_angle);
                let (m, _) = self.material_tip(&tip);
                self.record_tip_exit(t, &m, self.tip_region);
            }
            self.tip_region = Region::Outside;
        }
        self.needle_in_world = pose;
        let in_tissue = self.needle_engaged(&pose);
        self.support = if self.holds.iter().any(|h| h.is_some()) {
            NeedleSupport::Held
        } else if in_tissue {
            NeedleSupport::Tissue
        } else {
            NeedleSupport::Resting
        };
        self.check_through(t);
        self.thread_step(t);
        Ok(&self.events[first_event..])
    }

    fn push(&mut self, kind: EventKind) {
        self.events.push(WorldEvent {
            time: self.time,
            kind,
        });
    }

    fn update_jaws(&mut self, t: f64, arms: &[ArmInput; 2]) {
        let mut opening = [false; 2];
        for (i, input) in arms.iter().enumerate() {
            let g = &self.cfg.arms[i].grasp;
            // the jaw stops on the wire (plant::jaw): it has closed on it once it reaches the
            // wire's contact angle; closed on nothing, once it is nearly shut
            let now = match (self.closed[i], self.holds[i]) {
                (true, Some(_)) => {
                    input.jaw_angle < self.jaw_obstacle(i).unwrap_or(0.0) + g.release_margin
                }
                (true, None) => input.jaw_angle < g.release_angle,
                (false, _) => match self.jaw_obstacle(i) {
                    Some(stop) => input.jaw_angle <= stop + g.contact_tolerance,
                    None => input.jaw_angle <= g.close_angle,
                },
            };
            if now && !self.closed[i] {
                let a = &self.cfg.arms[i];
                let nj = self.jaw_in_world[i].inverse() * self.needle_in_world;
                match grasp::close_on(
                    &a.jaw,
                    a.snap,
                    &a.grasp,
                    &self.cfg.needle,
                    &nj,
                    &mut self.grasp_noise[i],
                ) {
                    Ok(r) => {
                        self.holds[i] = Some(Hold {
                            needle_in_jaw: r.needle_in_jaw,
                            seated: r.seated,
                            since: t,
                            slipping: false,
                        });
                        self.push(EventKind::Grasped {
                            arm: i,
                            grasp_s: r.grasp_s,
                            seated: r.seated,
                        });
                    }
                    Err(reason) => self.push(EventKind::GraspMissed { arm: i, reason }),
                }
            }
            opening[i] = self.closed[i] && !now;
            self.closed[i] = now;
        }
        for (i, open) in opening.iter().enumerate() {
            if *open && self.holds[i].take().is_some() {
                self.push(EventKind::Released { arm: i });
            }
        }
    }

    /// The pose the holders impose (reconciling two holders), or `None` if nobody holds it.
    fn held_pose(&mut self, _t: f64) -> Option<Isometry3<f64>> {
        match (self.holds[0], self.holds[1]) {
            (None, None) => None,
            (Some(h), None) => Some(self.jaw_in_world[0] * h.needle_in_jaw),
            (None, Some(h)) => Some(self.jaw_in_world[1] * h.needle_in_jaw),
            (Some(a), Some(b)) => {
                let pa = self.jaw_in_world[0] * a.needle_in_jaw;
                let pb = self.jaw_in_world[1] * b.needle_in_jaw;
                let ga = a.needle_in_jaw.inverse() * Point3::origin();
                let gb = b.needle_in_jaw.inverse() * Point3::origin();
                let ep = ((pa * ga) - (pb * ga))
                    .norm()
                    .max(((pa * gb) - (pb * gb)).norm());
                let er = pa.rotation.angle_to(&pb.rotation);
                let ca = &self.cfg.arms[0].grasp;
                let cb = &self.cfg.arms[1].grasp;
                // past the grips' play the wire bends between the grasps and strains both
                // grips; the weaker lets it slip (or go) once the strain passes its hold. Of
                // two equal grips the older gives: the jaw that closed last squeezes the wire
                // into its own groove (the SNAP's capture), which turns it in the other grip
                let span = (ga - gb).norm();
                let (force, torque) = grasp::handoff_strain(ca, cb, ep, er, span);
                let (fa, ta) = self.cfg.arms[0].hold_capacity(a.seated);
                let (fb, tb) = self.cfg.arms[1].hold_capacity(b.seated);
                let weak = if fa < fb || (fa == fb && a.since < b.since) {
                    0
                } else {
                    1
                };
                let (fw, tw) = if weak == 0 { (fa, ta) } else { (fb, tb) };
                let rho = (force / fw).max(torque / tw);
                if rho <= 1.0 {
                    return Some(pa.lerp_slerp(&pb, 0.5));
                }
                let strong = 1 - weak;
                let p = if strong == 0 { pa } else { pb };
                self.push(EventKind::HandOffStress {
                    position_error: ep,
                    rotation_error: er,
                });
                // well past its hold the weak grip is wrenched out of its groove: it still
                // pinches the wire where the strong grip put it if the wire is between its
                // faces, else it has lost it
                let nj = self.jaw_in_world[weak].inverse() * p;
                let a = &self.cfg.arms[weak];
                let between = rho <= 3.0
                    || grasp::wire_between(&a.jaw, a.snap, &self.cfg.needle, &nj).is_some();
                if between {
                    if let Some(h) = self.holds[weak].as_mut() {
                        h.needle_in_jaw = nj;
                        h.seated &= rho <= 3.0;
                    }
                    self.push(EventKind::Slipped { arm: weak });
                } else {
                    self.holds[weak] = None;
                    self.push(EventKind::GraspLost {
                        arm: weak,
                        cause: LossCause::HandOffStress,
                    });
                }
                Some(p)
            }
        }
    }

    fn material_tip(&self, tip: &Point3<f64>) -> (Point3<f64>, Region) {
        let m = tip - self.deflection[0];
        let r = self.tissue.region(&m);
        if r.side() == Some(Side::Right) {
            let m2 = tip - self.deflection[1];
            (m2, self.tissue.region(&m2))
        } else {
            (m, r)
        }
    }

    /// Whether the needle (at `pose`) is in tissue: its tip is, or it occupies the active
    /// throw's channel.
    fn needle_engaged(&self, pose: &Isometry3<f64>) -> bool {
        let tip = pose * self.cfg.needle.point_at(self.cfg.needle.arc_angle);
        if self.material_tip(&tip).1.is_tissue() {
            return true;
        }
        let Some(k) = self.active else { return false };
        let cap = self.cfg.insertion.capture_distance;
        self.states[k].pts.iter().any(|c| {
            let w = c.m + self.deflection[c.side.index()];
            let (phi, n) = nearest_on_arc(&self.cfg.needle, pose, &w);
            (0.0..=self.cfg.needle.arc_angle).contains(&phi) && (n - w).norm() < cap
        })
    }

    fn holder(&self) -> Option<usize> {
        match (self.holds[0], self.holds[1]) {
            (Some(a), Some(b)) => Some(if a.since <= b.since { 0 } else { 1 }),
            (Some(_), None) => Some(0),
            (None, Some(_)) => Some(1),
            (None, None) => None,
        }
    }

    /// The tissue's response: forces, grasp loss/slip, deflection, cutting and the tip's
    /// progress. Returns the needle pose after it.
    fn tissue_step(
        &mut self,
        t: f64,
        dt: f64,
        prev: &Isometry3<f64>,
        pose: Isometry3<f64>,
    ) -> Isometry3<f64> {
        let needle = self.cfg.needle;
        let ic = self.cfg.insertion;
        let mut pose = pose;
        // 1. forces at the candidate pose
        if let Some(k) = self.active {
            let (force, torque) = self.tissue_load(k, prev, &pose, dt);
            let rec = &mut self.throws[k];
            rec.max_tissue_force = rec.max_tissue_force.max(force.norm());
            if let Some(i) = self.holder() {
                if let Some(h) = self.holds[i] {
                    let (fmax, tmax) = self.cfg.arms[i].hold_capacity(h.seated);
                    if force.norm() > fmax {
                        self.holds = [None, None];
                        self.push(EventKind::GraspLost {
                            arm: i,
                            cause: LossCause::TissueForce,
                        });
                        pose = *prev;
                    } else if torque.norm() > tmax {
                        // the needle stays where the tissue holds it; the grip re-seats
                        pose = *prev;
                        let nj = self.jaw_in_world[i].inverse() * pose;
                        let first = !h.slipping;
                        self.holds[i] = Some(Hold {
                            needle_in_jaw: nj,
                            slipping: true,
                            ..h
                        });
                        if first {
                            self.push(EventKind::Slipped { arm: i });
                        }
                    } else if h.slipping {
                        self.holds[i] = Some(Hold {
                            slipping: false,
                            ..h
                        });
                    }
                }
            }
        }
        // 2. deflection and plastic cutting at the final pose
        if let Some(k) = self.active {
            self.deform(k, &pose);
        }
        // 3. the tip
        let tip = pose * needle.point_at(needle.arc_angle);
        let (m, region) = self.material_tip(&tip);
        let prev_region = self.tip_region;
        if region.is_tissue() {
            let new_throw = match self.active {
                None => true,
                Some(k) => self.throws[k].needle_through || self.throws[k].ended_at.is_some(),
            };
            let k = if new_throw && prev_region == Region::Outside {
                if let Some(k) = self.active {
                    if self.throws[k].ended_at.is_none() {
                        self.throws[k].ended_at = Some(t);
                    }
                    self.judge_slack(k);
                }
                let k = self.throws.len();
                let target = self.intended.get(k).copied();
                self.throws.push(ThrowRecord::new(k, t, target));
                self.states.push(ThrowState::default());
                self.active = Some(k);
                Some(k)
            } else if new_throw {
                None
            } else {
                self.active
            };
            if let Some(k) = k {
                let side = region.side().unwrap_or(Side::Right);
                if prev_region == Region::Outside {
                    let surf = self.tissue.surface_point(&m);
                    let sp = SurfacePoint {
                        point: surf,
                        wound: self.tissue.wound_coords(&surf),
                        time: t,
                    };
                    // the intended bite's point on the side the needle entered is its entry
                    let swap = self.throws[k].target.is_some_and(|tg| {
                        Side::of(self.tissue.wound_coords(&tg.entry).lateral) != side
                    });
                    let rec = &mut self.throws[k];
                    if rec.entry.is_none() {
                        if swap {
                            if let Some(tg) = rec.target.as_mut() {
                                std::mem::swap(&mut tg.entry, &mut tg.exit);
                            }
                        }
                        rec.entry = Some(sp);
                        rec.entry_side = Some(side);
                        self.push(EventKind::TissueEntered { throw: k, side });
                    } else {
                        rec.reentries += 1;
                    }
                } else if let Some(ps) = prev_region.side().or(if prev_region == Region::Cleft {
                    self.throws[k].entry_side
                } else {
                    None
                }) {
                    if ps != side
                        && self.throws[k].entry_side.is_some()
                        && !self.throws[k].crossed_wound
                    {
                        self.throws[k].crossed_wound = true;
                        self.push(EventKind::WoundCrossed { throw: k });
                    }
                }
                let st = &mut self.states[k];
                let far = st
                    .pts
                    .last()
                    .map(|c| (c.m - m).norm() >= ic.channel_spacing)
                    .unwrap_or(true);
                if far {
                    let cum = st
                        .pts
                        .last()
                        .map(|c| c.cum + (c.m - m).norm())
                        .unwrap_or(0.0);
                    st.pts.push(ChannelPoint {
                        m,
                        side,
                        skin: matches!(region, Region::Skin(_)),
                        cum,
                        origin: m,
                        occupied: true,
                        phi: needle.arc_angle,
                    });
                    let rec = &mut self.throws[k];
                    rec.channel.push(m);
                    rec.max_depth = rec.max_depth.max(self.tissue.depth(&m));
                }
            }
        } else if prev_region.is_tissue() && region == Region::Outside {
            self.record_tip_exit(t, &m, prev_region);
        }
        self.tip_region = region;
        // 4. protrusion beyond the exit
        if let Some(k) = self.active {
            if let Some(exit) = self.throws[k].exit {
                let side = self.throws[k].exit_side.unwrap_or(Side::Right);
                let w = exit.point + self.deflection[side.index()];
                let (phi, n) = nearest_on_arc(&needle, &pose, &w);
                if (n - w).norm() < ic.capture_distance && (0.0..=needle.arc_angle).contains(&phi) {
                    let p = needle.radius * (needle.arc_angle - phi);
                    let rec = &mut self.throws[k];
                    rec.max_protrusion = rec.max_protrusion.max(p);
                }
            }
            let d = self.deflection[0].norm().max(self.deflection[1].norm());
            let rec = &mut self.throws[k];
            rec.max_deflection = rec.max_deflection.max(d);
        }
        pose
    }

    /// Lateral + axial tissue force on the needle (N, world) and torque about the holder's grasp
    /// point (N·m) at pose `pose`, with the channel of throw `k`.
    fn tissue_load(
        &self,
        k: usize,
        prev: &Isometry3<f64>,
        pose: &Isometry3<f64>,
        dt: f64,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let needle = &self.cfg.needle;
        let ic = &self.cfg.insertion;
        let g = self
            .holder()
            .map(|i| self.jaw_in_world[i] * Point3::origin())
            .unwrap_or(pose * Point3::origin());
        let mut f = Vector3::zeros();
        let mut tq = Vector3::zeros();
        for c in &self.states[k].pts {
            let w = c.m + self.deflection[c.side.index()];
            let (phi, n) = nearest_on_arc(needle, pose, &w);
            if !(0.0..=needle.arc_angle).contains(&phi) || (n - w).norm() >= ic.capture_distance {
                continue;
            }
            let (kk, y) = if c.skin {
                (ic.skin_stiffness, ic.skin_yield)
            } else {
                (ic.foam_stiffness, ic.foam_yield)
            };
            let e = n - w;
            let mag = (kk * e.norm()).min(y) * ic.channel_spacing;
            let mut fi = if e.norm() > 1e-12 {
                -e.normalize() * mag
            } else {
                Vector3::zeros()
            };
            // axial drag against the motion along the tangent
            let tangent = pose.rotation * needle.frame_at(phi).rotation * Vector3::x();
            if dt > 0.0 {
                let before = prev * needle.point_at(phi);
                let v = (n - before) / dt;
                let along = v.dot(&tangent);
                if along.abs() > 1e-9 {
                    fi -= tangent * along.signum() * ic.axial_drag * ic.channel_spacing;
                }
            }
            f += fi;
            tq += (n - g).cross(&fi);
        }
        (f, tq)
    }

    /// Deflection solve and plastic cutting for throw `k` at the needle pose `pose`.
    fn deform(&mut self, k: usize, pose: &Isometry3<f64>) {
        let needle = self.cfg.needle;
        let ic = self.cfg.insertion;
        for pass in 0..2 {
            let mut num = [Vector3::zeros(); 2];
            let mut den = [ic.bulk_stiffness; 2];
            for c in self.states[k].pts.iter_mut() {
                let w = c.m + self.deflection[c.side.index()];
                let (phi, n) = nearest_on_arc(&needle, pose, &w);
                c.phi = phi;
                c.occupied =
                    (0.0..=needle.arc_angle).contains(&phi) && (n - w).norm() < ic.capture_distance;
                if c.occupied {
                    let kk = if c.skin {
                        ic.skin_stiffness
                    } else {
                        ic.foam_stiffness
                    } * ic.channel_spacing;
                    num[c.side.index()] += (n - c.m) * kk;
                    den[c.side.index()] += kk;
                }
            }
            self.deflection = [num[0] / den[0], num[1] / den[1]];
            if pass == 1 {
                break;
            }
            let mut area = 0.0;
            for (idx, c) in self.states[k].pts.iter_mut().enumerate() {
                if !c.occupied {
                    continue;
                }
                let w = c.m + self.deflection[c.side.index()];
                let (_, n) = nearest_on_arc(&needle, pose, &w);
                let e = n - w;
                let (kk, y) = if c.skin {
                    (ic.skin_stiffness, ic.skin_yield)
                } else {
                    (ic.foam_stiffness, ic.foam_yield)
                };
                let en = e.norm();
                if kk * en > y {
                    let cut = en - y / kk;
                    c.m += e * (cut / en);
                    area += cut * ic.channel_spacing;
                    if let Some(p) = self.throws[k].channel.get_mut(idx) {
                        *p = c.m;
                    }
                }
            }
            self.throws[k].lateral_cut_area += area;
            let lim = ic.skin_tear_length;
            let torn_now = self.states[k]
                .pts
                .iter()
                .any(|c| c.skin && (c.m - c.origin).norm() > lim);
            if torn_now && !self.throws[k].torn {
                self.throws[k].torn = true;
                self.push(EventKind::TissueTorn { throw: k });
            }
        }
    }

    /// The active throw's tip left the tissue (from `prev_region`) at material point `m`:
    /// through the skin (an exit) or through the phantom's bottom or sides.
    fn record_tip_exit(&mut self, t: f64, m: &Point3<f64>, prev_region: Region) {
        let Some(k) = self.active else { return };
        if self.tissue.depth(m) < 0.0 {
            let side = prev_region.side().unwrap_or(Side::Right);
            let surf = self.tissue.surface_point(m);
            let wc = self.tissue.wound_coords(&surf);
            let rec = &mut self.throws[k];
            rec.exit = Some(SurfacePoint {
                point: surf,
                wound: wc,
                time: t,
            });
            rec.exit_side = Some(side);
            rec.bite_width = rec.entry.map(|e| (e.wound.lateral - wc.lateral).abs());
            self.push(EventKind::TissueExited { throw: k, side });
        } else {
            self.throws[k].exited_phantom = true;
            self.push(EventKind::PhantomExited { throw: k });
        }
    }

    /// Marks the active throw through once the needle has exited and left the tissue.
    fn check_through(&mut self, t: f64) {
        let Some(k) = self.active else { return };
        let rec = &self.throws[k];
        if rec.needle_through || rec.exit.is_none() || self.tip_region.is_tissue() {
            return;
        }
        if self.needle_engaged(&self.needle_in_world) {
            return;
        }
        if rec.is_withdrawal() {
            // the tip came back out of its own entry hole and the needle left the tissue: the
            // insertion was withdrawn (a retraction to try again, or a touch), not a bite. The
            // throw starts again at the next entry, judged against the same intended bite; the
            // damage done stays with it.
            let rec = &mut self.throws[k];
            rec.withdraw();
            self.states[k] = ThrowState::default();
            self.push(EventKind::NeedleWithdrawn { throw: k });
            return;
        }
        let rec = &mut self.throws[k];
        rec.needle_through = true;
        rec.ended_at = Some(t);
        self.push(EventKind::NeedleThrough { throw: k });
    }

    /// Thread consumed by the channel of throw `k` (m): its whole length once the needle is
    /// through, up to the first point the needle still occupies while its suture end is inside.
    fn consumed(&self, k: usize) -> f64 {
        let st = &self.states[k];
        let total = st.pts.last().map(|c| c.cum).unwrap_or(0.0);
        if self.throws[k].needle_through {
            return total;
        }
        match st.pts.iter().position(|c| c.occupied) {
            Some(0) | None if !st.thread_in => 0.0,
            Some(i) => st.pts[i].cum,
            None => total,
        }
    }

    fn thread_step(&mut self, t: f64) {
        if self.thread_broken {
            return;
        }
        let ns = self.needle_in_world * self.cfg.needle.point_at(0.0);
        // thread entering the active channel, and the segment bookkeeping. `feed`: the segment
        // at the entry of the active channel, which the thread the channels took this step came
        // out of (the last one, unless a free segment is pushed past it below)
        let mut feed = self.segments.len().saturating_sub(1);
        if let Some(k) = self.active {
            // a withdrawn insertion gave its channel's thread back (its state reset): the loop
            // to its entry is the free segment to the needle again, and becomes the loop to the
            // entry the throw makes next (not the withdrawn one's)
            if !self.states[k].thread_in && !self.throws[k].needle_through {
                if let Some((kind, _)) = self.segments.last_mut() {
                    if let SegKind::Loop(j) = *kind {
                        if j + 1 == k {
                            *kind = SegKind::Free(j);
                        }
                    }
                }
            }
            let first_free = self.states[k]
                .pts
                .first()
                .map(|c| !c.occupied)
                .unwrap_or(false);
            if first_free && !self.states[k].thread_in && !self.throws[k].needle_through {
                self.states[k].thread_in = true;
                // the free segment from the previous exit becomes the loop over the wound
                if let Some((kind, seg)) = self.segments.last_mut() {
                    if let SegKind::Free(j) = *kind {
                        *kind = SegKind::Loop(j);
                        if let (Some(x), Some(e)) = (self.throws[j].exit, self.throws[k].entry) {
                            seg.span = (x.point - e.point).norm();
                        }
                    }
                }
            }
            if self.throws[k].needle_through
                && !matches!(self.segments.last(), Some((SegKind::Free(j), _)) if *j == k)
            {
                if !self.states[k].thread_in {
                    self.states[k].thread_in = true;
                }
                // the thread the channel took since the last step came in at its entry, from the
                // segment before; the new free segment starts empty and draws its thread out of
                // the exit through the channel (against its friction) in `relax`
                feed = self.segments.len().saturating_sub(1);
                self.segments.push((
                    SegKind::Free(k),
                    Segment {
                        length: 0.0,
                        span: 0.0,
                        tail: false,
                    },
                ));
            }
        }
        if let Some((SegKind::Free(j), seg)) = self.segments.last_mut() {
            if let Some(x) = self.throws[*j].exit {
                seg.span = (ns - x.point).norm();
            }
        }
        let channels: f64 = (0..self.throws.len()).map(|k| self.consumed(k)).sum();
        let loose = (self.cfg.thread.length - channels).max(0.0);
        // a reused buffer: no allocation per step once the segments exist
        self.seg_buf.clear();
        self.seg_buf.extend(self.segments.iter().map(|s| s.1));
        let tension = thread::relax(&mut self.seg_buf, loose, feed, &self.cfg.thread);
        for (s, n) in self.segments.iter_mut().zip(self.seg_buf.iter()) {
            s.1 = *n;
        }
        self.thread_tension = tension;
        let ea = self.cfg.thread.axial_stiffness;
        // the thread breaks where it is pulled hardest: at the needle, or at a segment its
        // channel overdrew (the tail, with the stopper pulled into the first entry)
        let worst = self
            .seg_buf
            .iter()
            .map(|s| s.tension(ea))
            .fold(tension, f64::max);
        if worst > self.cfg.thread.break_tension {
            self.thread_broken = true;
            self.push(EventKind::ThreadBroke { tension: worst });
            if let Some(k) = self.active.or(self.throws.len().checked_sub(1)) {
                self.thread_fault(k, ThreadFault::Broke { tension: worst });
            }
            return;
        }
        // loop events
        let n = self.segments.len();
        for i in 0..n {
            let (kind, seg) = self.segments[i];
            let closing = match kind {
                SegKind::Loop(j) => Some(j + 1),
                SegKind::Tail => self.throws.first().map(|_| 0),
                SegKind::Free(_) => None,
            };
            let Some(c) = closing else { continue };
            let tn = if seg.tail && seg.length <= 1e-5 && n > i + 1 {
                self.segments[i + 1].1.tension(ea)
            } else {
                seg.tension(ea)
            };
            if c < self.states.len() {
                if tn > self.cfg.thread.taut_tension && !self.states[c].loop_taut_reported {
                    self.states[c].loop_taut_reported = true;
                    self.push(EventKind::ThreadTaut {
                        throw: c,
                        tension: tn,
                    });
                }
                if tn > self.cfg.thread.pucker_tension && !self.states[c].pucker_reported {
                    self.states[c].pucker_reported = true;
                    self.push(EventKind::WoundPuckered {
                        throw: c,
                        tension: tn,
                    });
                    self.thread_fault(c, ThreadFault::Puckered { tension: tn });
                }
                if tn > self.cfg.thread.cut_through_tension && !self.states[c].cut_reported {
                    self.states[c].cut_reported = true;
                    self.push(EventKind::SutureCutThrough { throw: c });
                    self.thread_fault(c, ThreadFault::CutThrough { tension: tn });
                }
            }
        }
        // the needle's grip against the thread
        if let Some(i) = self.holder() {
            if let Some(h) = self.holds[i] {
                if tension > self.cfg.arms[i].hold_capacity(h.seated).0 {
                    self.holds[i] = None;
                    self.push(EventKind::GraspLost {
                        arm: i,
                        cause: LossCause::ThreadTension,
                    });
                }
            }
        }
        // per-throw thread records
        if let Some((SegKind::Free(k), free)) = self.segments.last().copied() {
            let up = self
                .segments
                .len()
                .checked_sub(2)
                .map(|i| self.segments[i].1);
            let (slack, up_t, loop_len) = match up {
                Some(u) if u.tail => (u.length, if u.length <= 1e-5 { tension } else { 0.0 }, 0.0),
                Some(u) => (u.slack(), u.tension(ea), u.length),
                None => (0.0, 0.0, 0.0),
            };
            let channel = self.states[k].pts.last().map(|c| c.cum).unwrap_or(0.0);
            let helical = if k > 0 {
                match (self.throws[k - 1].entry, self.throws[k].entry) {
                    (Some(a), Some(b)) => Some(helical_loop_length(
                        self.cfg.needle.radius,
                        (a.point - b.point).norm(),
                    )),
                    _ => None,
                }
            } else {
                None
            };
            let rec = &mut self.throws[k];
            let prev = rec.thread.unwrap_or_default();
            rec.thread = Some(ThreadAtThrow {
                pulled_through: prev.pulled_through.max(free.length),
                slack,
                tension: up_t,
                max_tension: prev.max_tension.max(up_t),
                consumed: channel + loop_len,
                helical_estimate: helical,
            });
            let _ = t;
        }
    }

    /// The events so far, oldest first.
    pub fn events(&self) -> &[WorldEvent] {
        &self.events
    }

    /// The throws so far.
    pub fn throws(&self) -> &[ThrowRecord] {
        &self.throws
    }

    /// Outcome of each throw under the configured criteria.
    pub fn outcomes(&self) -> Vec<ThrowOutcome> {
        self.throws
            .iter()
            .map(|r| r.outcome(&self.cfg.criteria))
            .collect()
    }

    /// The needle frame in the world (true pose).
    pub fn needle_in_world(&self) -> Isometry3<f64> {
        self.needle_in_world
    }

    /// The needle tip frame `N_T` in the world.
    pub fn needle_tip_in_world(&self) -> Isometry3<f64> {
        self.needle_in_world * self.cfg.needle.tip_in_needle()
    }

    /// The needle's suture-end frame `N_S` in the world.
    pub fn suture_end_in_world(&self) -> Isometry3<f64> {
        self.needle_in_world * self.cfg.needle.suture_end_in_needle()
    }

    /// Which arms hold the needle.
    pub fn holders(&self) -> [bool; 2] {
        [self.holds[0].is_some(), self.holds[1].is_some()]
    }

    /// The needle's pose in arm `arm`'s jaw frame, when that jaw holds it.
    pub fn needle_in_jaw(&self, arm: usize) -> Option<Isometry3<f64>> {
        self.holds.get(arm)?.map(|h| h.needle_in_jaw)
    }

    /// Where the needle's wire is between arm `arm`'s jaws: the jaw angle (rad) at which the
    /// closing jaws touch it — the wire sunk in the SNAP's groove when it holds the needle
    /// seated or the needle lies in the capture region, on the faces when it is pinched or
    /// between flat jaws ([`SnapJaw::contact_angle`]) — or `None` when the wire is not between
    /// the jaws. What the jaw's mechanics take as the obstacle it closes on (`plant::jaw`).
    pub fn jaw_obstacle(&self, arm: usize) -> Option<f64> {
        let a = self.cfg.arms.get(arm)?;
        let wire = self.cfg.needle.wire_diameter;
        let in_groove = match self.holds[arm] {
            Some(h) => h.seated && a.snap,
            None => {
                let nj = self.jaw_in_world[arm].inverse() * self.needle_in_world;
                grasp::wire_between(&a.jaw, a.snap, &self.cfg.needle, &nj)?
            }
        };
        Some(a.jaw.contact_angle(wire, in_groove))
    }

    /// Whether arm `arm`'s grasp sits in its SNAP groove (always true for flat jaws).
    pub fn grasp_seated(&self, arm: usize) -> Option<bool> {
        self.holds.get(arm)?.map(|h| h.seated)
    }

    /// What supports the needle.
    pub fn needle_support(&self) -> NeedleSupport {
        self.support
    }

    /// Tissue deflection of `[left, right]`, m.
    pub fn tissue_deflection(&self) -> [Vector3<f64>; 2] {
        self.deflection
    }

    /// The region the needle's tip is in (material point).
    pub fn tip_region(&self) -> Region {
        self.tip_region
    }

    /// The registrations (true and estimated).
    pub fn registration(&self) -> &Registration {
        &self.registration
    }

    /// Current thread tension at the needle, N.
    pub fn thread_tension(&self) -> f64 {
        self.thread_tension
    }

    /// Thread left loose outside the tissue (tail, loops and free part), m.
    pub fn thread_loose_length(&self) -> f64 {
        self.segments.iter().map(|s| s.1.length).sum()
    }

    /// Thread remaining in the tail before the stopper reaches the first entry, m: what is left
    /// of the thread budget for further throws.
    pub fn thread_remaining(&self) -> f64 {
        self.segments
            .first()
            .map(|s| if s.1.tail { s.1.length } else { 0.0 })
            .unwrap_or(0.0)
    }

    /// Whether the thread has broken.
    pub fn thread_broken(&self) -> bool {
        self.thread_broken
    }

    /// The two tools' states.
    pub fn tools(&self) -> [ToolState; 2] {
        [0, 1].map(|i| ToolState {
            tip_in_world: self.inputs[i].tip_in_world,
            jaw_in_world: self.jaw_in_world[i],
            jaw_angle: self.inputs[i].jaw_angle,
            closed: self.closed[i],
            holding: self.holds[i].is_some(),
            snap: self.cfg.arms[i].snap,
        })
    }

    /// The wound's centre line (world frame, sampled).
    pub fn wound_centre_line(&self) -> Vec<Point3<f64>> {
        self.tissue.centre_line().collect()
    }

    /// The wound's centre line in the phantom's surface frame `P` (sampled, `z = 0`).
    pub fn wound_centre_line_on_surface(&self) -> Vec<Point3<f64>> {
        self.tissue.centre_line_on_surface().collect()
    }

    /// The skin surface's outward normal, world frame.
    pub fn surface_normal(&self) -> Vector3<f64> {
        self.tissue.normal()
    }

    /// Depth of a world point below the skin surface's plane, m (negative above it).
    pub fn depth_below_surface(&self, p: &Point3<f64>) -> f64 {
        self.tissue.depth(p)
    }

    /// Length of the wound's centre line, m.
    pub fn wound_length(&self) -> f64 {
        self.tissue.wound_length()
    }

    /// Region of a material point of the phantom.
    pub fn region_of(&self, p: &Point3<f64>) -> Region {
        self.tissue.region(p)
    }

    /// A point's position relative to the wound.
    pub fn wound_coords(&self, p: &Point3<f64>) -> WoundCoords {
        self.tissue.wound_coords(p)
    }

    /// Writes the thread as a polyline (world frame) into `out` (cleared first): tail, channels
    /// and loops of the throws, then the free part to the needle's suture end.
    pub fn thread_polyline(&self, out: &mut Vec<Point3<f64>>) {
        out.clear();
        let ns: Point3<f64> = self.suture_end_in_world().translation.vector.into();
        let floor = self.cfg.table_z;
        if self.thread_broken {
            return;
        }
        let tail = self.segments.first().map(|s| s.1.length).unwrap_or(0.0);
        match self.throws.first().and_then(|r| r.entry.map(|e| (r, e))) {
            None => {
                // hanging from the needle down to the surface, then lying on it
                let drop = (ns.z - floor).max(0.0).min(tail);
                out.push(ns);
                let down = Point3::new(ns.x, ns.y, ns.z - drop);
                out.push(down);
                let rest = (tail - drop).min(0.05);
                out.push(Point3::new(down.x, down.y - rest, down.z));
                out.reverse();
            }
            Some((r0, e0)) => {
                let dir = r0
                    .channel
                    .get(1)
                    .map(|p| Vector3::new(e0.point.x - p.x, e0.point.y - p.y, 0.0))
                    .filter(|v| v.norm() > 1e-9)
                    .map(|v| v.normalize())
                    .unwrap_or(Vector3::x());
                out.push(e0.point + dir * tail.min(0.05));
                for (k, st) in self.states.iter().enumerate() {
                    if !st.thread_in {
                        break;
                    }
                    let through = self.throws[k].needle_through;
                    for c in &st.pts {
                        if !through && c.occupied {
                            break;
                        }
                        out.push(c.m + self.deflection[c.side.index()]);
                    }
                    if !through {
                        out.push(ns);
                        return;
                    }
                    let seg = self
                        .segments
                        .iter()
                        .find(|s| matches!(s.0, SegKind::Loop(j) | SegKind::Free(j) if j == k));
                    match seg {
                        Some((SegKind::Loop(_), s)) => {
                            if let (Some(a), Some(b)) = (
                                self.throws[k].exit,
                                self.throws.get(k + 1).and_then(|r| r.entry),
                            ) {
                                sag(out, a.point, b.point, s.length, true, floor);
                            }
                        }
                        Some((SegKind::Free(_), s)) => {
                            if let Some(a) = self.throws[k].exit {
                                sag(out, a.point, ns, s.length, false, floor);
                            }
                            return;
                        }
                        _ => {}
                    }
                }
                if out.last() != Some(&ns) {
                    out.push(ns);
                }
            }
        }
    }

    /// Everything a renderer draws.
    pub fn scene(&self) -> Scene<'_> {
        let mut thread = Vec::new();
        self.thread_polyline(&mut thread);
        Scene {
            time: self.time,
            needle: &self.cfg.needle,
            needle_in_world: self.needle_in_world,
            tools: self.tools(),
            tissue: &self.cfg.tissue,
            tissue_deflection: self.deflection,
            wound_boundaries: &self.boundaries,
            thread,
            camera_in_world: self.cfg.camera_in_world,
        }
    }
}

/// Rotation of `pose` about the unit axis `axis` through `point` by `angle` (rad), all in the
/// world frame: a helper for driving the needle about its centre of curvature.
pub fn rotate_about(
    pose: &Isometry3<f64>,
    point: &Point3<f64>,
    axis: &Unit<Vector3<f64>>,
    angle: f64,
) -> Isometry3<f64> {
    Translation3::from(point.coords)
        * UnitQuaternion::from_axis_angle(axis, angle)
        * Translation3::from(-point.coords)
        * pose
}
