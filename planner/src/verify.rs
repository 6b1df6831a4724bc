//! Independent verification of a plan: every constraint of the SPP recomputed from the plan's
//! poses and controls alone (not from the solver's statistics), with the stay-out zones checked
//! on densely resampled arcs between the poses.
//!
//! The random-throw benchmark, the tests and callers that receive a plan from elsewhere (a
//! re-plan, a file) use it:
//!
//! ```
//! use needle_planner::{plan_throw, tip_pose, verify_plan, Settings, ThrowSpec};
//! use nalgebra::{Point3, Vector3};
//! let entry = tip_pose(Point3::origin(), -Vector3::z(), -Vector3::y());
//! let exit = tip_pose(Point3::new(0.01, 0.0, 0.0), Vector3::z(), -Vector3::y());
//! let plan = plan_throw(&ThrowSpec::new(entry, exit), &Settings::default()).unwrap();
//! let v = verify_plan(&plan, 50);
//! assert!(v.max() <= 1e-6, "{v:?}");
//! ```

use nalgebra::{Isometry3, Point3};

use crate::lie::{se3_exp, se3_log};
use crate::problem::{PoseConstraint, ThrowPlan, Violations};

/// Worst violation of each constraint group of `plan` (SI units; 0 where satisfied), recomputed
/// from `plan.poses`, `step_length`, `curvature`, `deviations` and `plan.spec`:
/// * kinematics (4.2): largest component of `log(exp(-u_t) X_t⁻¹ X_{t+1})`;
/// * `|γ̄_t| ≤ γ_t` (4.3) with `γ_t` the smaller of `plan.gamma_bounds` and the problem's
///   schedule at the plan's step length;
/// * needle length (4.4): `TΔ + 2 l_g + inserted − L_needle`;
/// * stay-out zones (4.5): `d_s − sd` at `samples_per_step` points per arc (at least 1) along
///   the planned arcs (a re-plan's first arc is skipped: the needle is already there);
/// * entry / exit ε-boxes (4.6), per component of the position and rotation-vector errors.
pub fn verify_plan(plan: &ThrowPlan, samples_per_step: usize) -> Violations {
    let spec = &plan.spec;
    let t_n = plan.steps();
    let mut v = Violations::default();
    // the bounds the plan says it used, and the problem's own schedule at the plan's step
    // length: the deviation must respect both
    let schedule = spec.gamma.bounds_for(t_n, plan.step_length);
    for t in 0..t_n {
        let e = se3_log(
            &(se3_exp(&(-plan.step_twist(t))) * plan.poses[t].inverse() * plan.poses[t + 1]),
        );
        v.kinematic = v.kinematic.max(e.amax());
        let g = plan.deviations.get(t).copied().unwrap_or([0.0, 0.0]);
        let bound = plan
            .gamma_bounds
            .get(t)
            .copied()
            .unwrap_or(0.0)
            .min(schedule.get(t).copied().unwrap_or(0.0));
        v.gamma = v.gamma.max(g[0].hypot(g[1]) - bound);
    }
    let needed = plan.trajectory_length + 2.0 * spec.grip_length + spec.inserted_length;
    v.needle_length = needed - plan.needle.length();
    let fixed_start = matches!(spec.entry_constraint, PoseConstraint::Fixed);
    let ns = samples_per_step.max(1);
    for t in 0..t_n {
        for j in 0..=ns {
            if (fixed_start && t == 0 && j < ns) || (j == ns && t + 1 < t_n) {
                continue;
            }
            let x = plan.pose_at((t as f64 + j as f64 / ns as f64) * plan.step_length);
            let p = Point3::from(x.translation.vector);
            for z in &spec.zones {
                v.collision = v
                    .collision
                    .max(z.margin().unwrap_or(spec.safety_margin) - z.point_distance(&p).distance);
            }
        }
    }
    if let (Some(first), Some(last)) = (plan.poses.first(), plan.poses.last()) {
        v.entry = ball_excess(first, &spec.entry, &spec.entry_constraint);
        v.exit = ball_excess(last, &spec.exit, &spec.exit_constraint);
    }
    v.kinematic = v.kinematic.max(0.0);
    v.gamma = v.gamma.max(0.0);
    v.needle_length = v.needle_length.max(0.0);
    v.collision = v.collision.max(0.0);
    v
}

/// Largest excess of the pose error of `x` against `target` over the ε-box of `c` (m or rad).
fn ball_excess(x: &Isometry3<f64>, target: &Isometry3<f64>, c: &PoseConstraint) -> f64 {
    let dp = (x.translation.vector - target.translation.vector).amax();
    let dr = (target.rotation.inverse() * x.rotation)
        .scaled_axis()
        .amax();
    let excess = match *c {
        PoseConstraint::Position { tolerance } => dp - tolerance,
        PoseConstraint::Pose {
            position_tolerance,
            orientation_tolerance,
        } => (dp - position_tolerance).max(dr - orientation_tolerance),
        PoseConstraint::Fixed => dp.max(dr),
    };
    excess.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::{plan_throw, tip_pose, Settings, ThrowSpec};
    use nalgebra::{Vector3, Vector6};

    #[test]
    fn a_tampered_plan_fails_verification() {
        let entry = tip_pose(Point3::origin(), -Vector3::z(), -Vector3::y());
        let exit = tip_pose(Point3::new(0.01, 0.0, 0.0), Vector3::z(), -Vector3::y());
        let plan = plan_throw(&ThrowSpec::new(entry, exit), &Settings::default()).unwrap();
        assert!(verify_plan(&plan, 20).max() <= 1e-6);
        // one pose moved by 10 µm: the kinematics no longer hold
        let mut bad = plan.clone();
        bad.poses[5] *= se3_exp(&Vector6::new(1e-5, 0.0, 0.0, 0.0, 0.0, 0.0));
        assert!(verify_plan(&bad, 20).kinematic > 5e-6);
        // a needle 2 mm too short for the path and the grips
        let mut bad = plan.clone();
        let needed = plan.trajectory_length + 2.0 * plan.spec.grip_length;
        bad.needle.radius *= (needed - 0.002) / bad.needle.length();
        assert!((verify_plan(&bad, 20).needle_length - 0.002).abs() < 1e-9);
        // a deviation beyond its bound
        let mut bad = plan.clone();
        bad.gamma_bounds = vec![0.0; plan.steps()];
        bad.deviations[0] = [1.0, 0.0];
        assert!(verify_plan(&bad, 20).gamma >= 1.0 - 1e-12);
    }
}
