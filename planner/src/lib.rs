//! `needle-planner`: suture needle path planning (SPP) by sequential convex programming over
//! SE(3) (being written).

pub mod error;
pub mod lie;
pub mod needle;
pub mod plan;
pub mod problem;
mod scp;
pub mod zones;

pub use error::PlanError;
pub use needle::{NeedleCatalogue, NeedleSpec};
pub use plan::{plan_throw, plan_throw_warm, replan_from};
pub use problem::{
    GammaSchedule, JacobianMode, NeedleChoice, NeedleModel, PlanStatus, PoseConstraint, Settings,
    SettingsBuilder, SolveStats, ThrowPlan, ThrowSpec, Violations,
};
pub use zones::StayOutZone;

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// A needle tip pose from its position, forward tangent and needle-plane normal (world frame):
/// `x` = tangent, `z` = the normal made orthogonal to it, `y = z × x` (towards the centre of
/// curvature for a needle turning about `+z`).
///
/// Degenerate input (zero or parallel vectors) falls back to any orthogonal normal.
pub fn tip_pose(position: Point3<f64>, tangent: Vector3<f64>, normal: Vector3<f64>) -> Isometry3<f64> {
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
    Isometry3::from_parts(Translation3::from(position.coords), UnitQuaternion::from_rotation_matrix(&r))
}
