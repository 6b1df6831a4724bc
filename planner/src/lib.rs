//! `needle-planner`: suture needle path planning (SPP) by sequential convex programming over
//! SE(3), after chapters 3–4 and the appendix of the multi-throw suturing report.
//!
//! Given a wound (spline points on the tissue surface, depth, width, suture pitch, first
//! entry/exit poses), the planner computes for every throw an optimised sequence of needle
//! **tip** poses that follows the curvature-constrained kinematic model, stays a margin away
//! from the wound (and other stay-out zones), starts and ends in ε-balls around the entry and
//! exit poses, fits the needle, and chooses the needle (curvature continuously, then a
//! catalogue needle) — or says that no plan exists. It knows nothing of robots.
//!
//! # Frames and units (the FSM and the simulated world rely on these)
//! * **World / wound frame**: any right-handed frame, metres. The examples and the CLI put the
//!   tissue surface at `z = 0` with the outward normal `+z` (`WoundSpec::surface_normal`).
//! * **Tip frame** (every pose the planner takes or returns is a tip pose `tip_in_world`):
//!   origin at the needle tip; **`x` = forward tangent** (the direction the tip moves when the
//!   needle is driven tip-first); **`y` = towards the centre of curvature**; **`z` = normal of
//!   the needle's plane** (`z = x × y`). This is `mts-hal::needle`'s point-frame convention.
//!   [`tip_pose`] builds one from a position, tangent and plane normal.
//! * **Kinematic model** (report eq. 3.1): `X_{t+1} = X_t · exp(u_t^)` with the body twist
//!   `u_t = [Δ, 0, 0, 0, Δ·γ̄ʸ_t, Δ·(κ + γ̄ᶻ_t)]` (`[v; ω]`, translation first): move `Δ`
//!   along `x` while turning by `Δκ` about `z` (plus the bounded deviation `γ̄_t`). The report
//!   writes `exp(u^)·X_t` with `X_t` the world-to-tip transform; it is the same motion.
//!   With `κ > 0` the centre of the needle is at `X_t · (0, 1/κ, 0)`.
//! * Curvature in 1/m, lengths in m, angles in rad; all API values are SI.
//!
//! # Use
//! * One throw: [`plan_throw`]`(&ThrowSpec, &Settings) -> Result<ThrowPlan, PlanError>`.
//! * A wound: [`plan_wound`]`(&WoundSpec, &Settings) -> Result<MultiThrowPlan, PlanError>`.
//! * Rolling horizon: [`replan_from`]`(&ThrowPlan, step, &measured_tip_pose, &Settings)`.
//! * Settings: [`Settings::default`] or [`Settings::builder`]`()...build()?` (validated).
//! * Wound JSON: [`WoundSpec::from_json`] (errors name the field path, e.g. `spline[1][2]`);
//!   the format: [`wound`]; obstacles and the tissue surface: [`scene`].
//! * Independent check of any plan: [`verify_plan`]`(&plan, samples_per_step) -> Violations`.
//! * Results carry a [`PlanStatus`] and [`SolveStats`] (iterations, QP solves, time, worst
//!   violation per constraint group). A throw without a plan is refused with a proof
//!   ([`certificate`]: [`PlanError::BiteTooWide`], [`PlanError::DepthUnreachable`],
//!   [`PlanError::ObstacleCoversBite`]) or as [`PlanError::NotConverged`] listing what was
//!   tried ([`strategy`]).
//!
//! ```
//! use needle_planner::{plan_wound, PoseSpec, Settings, WoundSpec};
//! // a straight 6 mm wound along y, 2 mm deep and 2 mm wide; bites 8 mm across it
//! let wound = WoundSpec::new(
//!     vec![[0.0, 0.0, 0.0], [0.0, 0.006, 0.0]],
//!     0.002, // depth
//!     0.002, // width
//!     0.003, // pitch
//!     PoseSpec { position: [-0.004, 0.0, 0.0], tangent: [0.0, 0.0, -1.0], plane_normal: [0.0, -1.0, 0.0] },
//!     PoseSpec { position: [0.004, 0.0, 0.0], tangent: [0.0, 0.0, 1.0], plane_normal: [0.0, -1.0, 0.0] },
//! );
//! let plan = plan_wound(&wound, &Settings::default()).unwrap();
//! assert_eq!(plan.throws.len(), 3);
//! for t in &plan.throws {
//!     assert!(t.stats.violations.max() <= 1e-6);
//!     // every pose is below the wound except the entry and exit
//!     assert!(t.poses.iter().all(|p| p.translation.z <= 1e-4));
//! }
//! println!("needle {:.0} mm: {}", plan.needle.length() * 1e3,
//!          plan.throws[0].needle_choice.as_ref().unwrap().reason);
//! ```

pub mod certificate;
pub mod error;
pub mod families;
/// SO(3)/SE(3) tools (from `mts-hal`, shared with the state machine).
pub use mts_hal::lie;
pub mod needle;
pub mod output;
pub mod plan;
pub mod problem;
pub mod scene;
mod scp;
pub mod strategy;
pub mod verify;
pub mod wound;
pub mod zones;

pub use error::PlanError;
pub use needle::{NeedleCatalogue, NeedleSpec};
pub use plan::{plan_throw, plan_throw_warm, replan_from};
pub use problem::{
    GammaSchedule, JacobianMode, NeedleChoice, NeedleModel, PlanStatus, PoseConstraint, Settings,
    SettingsBuilder, SolveStats, ThrowPlan, ThrowSpec, Violations,
};
pub use scene::{ObstacleSpec, Surface, SurfaceSpec};
pub use verify::verify_plan;
pub use wound::{
    plan_wound, throw_specs, GammaSpec, MultiThrowPlan, PoseSpec, SutureRow, ThrowOrientation,
    ToleranceSpec, WoundSpec, WoundSpline,
};
pub use zones::StayOutZone;

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// A needle tip pose from its position, forward tangent and needle-plane normal (world frame):
/// `x` = tangent, `z` = the normal made orthogonal to it, `y = z × x` (towards the centre of
/// curvature for a needle turning about `+z`).
///
/// Degenerate input (zero or parallel vectors) falls back to some orthogonal normal.
pub fn tip_pose(
    position: Point3<f64>,
    tangent: Vector3<f64>,
    normal: Vector3<f64>,
) -> Isometry3<f64> {
    let x = tangent.try_normalize(1e-300).unwrap_or_else(Vector3::x);
    let mut z = normal - x * x.dot(&normal);
    if z.norm() < 1e-12 {
        z = x.cross(&Vector3::x());
        if z.norm() < 1e-6 {
            z = x.cross(&Vector3::y());
        }
    }
    let z = z.normalize();
    let y = z.cross(&x);
    let r = Rotation3::from_basis_unchecked(&[x, y, z]);
    Isometry3::from_parts(
        Translation3::from(position.coords),
        UnitQuaternion::from_rotation_matrix(&r),
    )
}
