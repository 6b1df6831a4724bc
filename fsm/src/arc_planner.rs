//! [`ArcPlanner`]: a geometric [`ThrowPlanner`] that follows the needle's natural curvature.
//!
//! The throws' entry and exit points come from `needle-planner`'s throw placement
//! ([`SurgeonInput::suture_row`], `needle_planner::throw_specs`: the row centred on the wound,
//! `pitch` apart, each bite across the wound and turned with it). Each throw's tip path is the
//! arc of the needle's circle through its entry and exit points, in the plane across the
//! wound, its centre above the surface. The depth this gives, r − √(r² − (l/2)²), must match the
//! requested depth within a tolerance, else the throw is infeasible (the SCP planner of
//! `needle-planner` instead bends the path within the γ-cone). Re-planning continues the natural
//! arc from the measured tip pose and is infeasible when that arc misses the exit point.

use crate::geometry::natural_arc;
use crate::planning::{PlanError, SurgeonInput, ThrowPlan, ThrowPlanner};
use mts_hal::SutureNeedle;
use nalgebra::{Isometry3, Matrix3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use needle_planner as np;

/// A constant-curvature planner (see the module docs).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArcPlanner {
    /// Arc length between consecutive tip poses, m.
    pub step: f64,
    /// How far the requested depth may differ from the arc's, m.
    pub depth_tolerance: f64,
    /// Needle arc driven past the exit point so that the tip can be grasped, rad.
    pub protrusion: f64,
    /// A re-planned arc must pass the exit point within this distance, m.
    pub exit_tolerance: f64,
    /// Width of the wound's opening (its stay-out volume, which the entry and exit points
    /// must clear), m.
    pub wound_opening: f64,
}

impl Default for ArcPlanner {
    fn default() -> Self {
        Self {
            step: 1e-3,
            depth_tolerance: 3e-3,
            protrusion: 0.5,
            exit_tolerance: 3e-3,
            wound_opening: 0.001,
        }
    }
}

/// Tip frame on a circle of centre `c` in the plane (u, v), at angle θ, moving towards +θ.
fn tip_frame(
    c: &Point3<f64>,
    u: &Vector3<f64>,
    v: &Vector3<f64>,
    r: f64,
    theta: f64,
) -> Isometry3<f64> {
    let radial = u * theta.cos() + v * theta.sin();
    let x = -u * theta.sin() + v * theta.cos();
    let y = -radial;
    let z = x.cross(&y);
    let rot = Rotation3::from_matrix_unchecked(Matrix3::from_columns(&[x, y, z]));
    Isometry3::from_parts(
        Translation3::from(c.coords + radial * r),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

impl ArcPlanner {
    /// The natural arc of `needle` through the entry and exit points of `spec` (placed by
    /// `needle-planner`), in the spec's needle plane, its centre on the side the tip comes from.
    fn plan_one(
        &self,
        input: &SurgeonInput,
        needle: &SutureNeedle,
        index: usize,
        spec: &np::ThrowSpec,
    ) -> Result<ThrowPlan, PlanError> {
        let r = needle.radius;
        let a = Point3::from(spec.entry.translation.vector);
        let b = Point3::from(spec.exit.translation.vector);
        let chord = b - a;
        let half = 0.5 * chord.norm();
        if half >= r {
            return Err(PlanError::Infeasible {
                reason: format!(
                    "suture width {:.1} mm exceeds the needle's diameter {:.1} mm",
                    2e3 * half,
                    2e3 * r
                ),
            });
        }
        let h = (r * r - half * half).sqrt();
        let depth = r - h;
        if (depth - input.depth).abs() > self.depth_tolerance {
            return Err(PlanError::Infeasible {
                reason: format!(
                    "a natural arc of radius {:.1} mm over width {:.1} mm reaches {:.1} mm deep, \
                     {:.1} mm requested",
                    r * 1e3,
                    2e3 * half,
                    depth * 1e3,
                    input.depth * 1e3
                ),
            });
        }
        // across the wound (entry to exit), and out of the tissue: against the entry tangent,
        // made orthogonal to the chord
        let across = chord / (2.0 * half);
        let inward = spec.entry.rotation * Vector3::x();
        let n = (-inward + across * across.dot(&inward))
            .try_normalize(1e-9)
            .ok_or_else(|| PlanError::Infeasible {
                reason: "the entry tangent runs along the bite".into(),
            })?;
        let centre = Point3::from(0.5 * (a.coords + b.coords)) + n * h;
        let theta_entry = (-h).atan2(-half);
        let theta_exit = (-h).atan2(half);
        let entry = tip_frame(&centre, &across, &n, r, theta_entry);
        let exit = tip_frame(&centre, &across, &n, r, theta_exit);
        let theta_end = theta_exit + self.protrusion;
        let sweep = theta_end - theta_entry;
        if sweep > needle.arc_angle {
            return Err(PlanError::Infeasible {
                reason: format!(
                    "the throw needs {sweep:.2} rad of needle, the needle has {:.2}",
                    needle.arc_angle
                ),
            });
        }
        let steps = ((sweep * r) / self.step).ceil().max(1.0) as usize;
        let tip_path = (0..=steps)
            .map(|k| {
                let th = theta_entry + sweep * k as f64 / steps as f64;
                tip_frame(&centre, &across, &n, r, th)
            })
            .collect();
        Ok(ThrowPlan {
            index,
            entry,
            exit,
            tip_path,
            needle: *needle,
        })
    }
}

impl ThrowPlanner for ArcPlanner {
    fn plan_throws(
        &mut self,
        input: &SurgeonInput,
        needle: &SutureNeedle,
    ) -> Result<Vec<ThrowPlan>, PlanError> {
        let mut wound =
            input
                .suture_row(self.wound_opening)?
                .wound()
                .map_err(|e| PlanError::Infeasible {
                    reason: e.to_string(),
                })?;
        wound.catalogue = Some(np::NeedleCatalogue {
            min_length: needle.length(),
            max_length: needle.length(),
            length_step: 1e-3,
            fractions: vec![needle.arc_angle / std::f64::consts::TAU],
        });
        let specs = np::throw_specs(&wound).map_err(|e| PlanError::Infeasible {
            reason: e.to_string(),
        })?;
        specs
            .iter()
            .enumerate()
            .map(|(j, spec)| self.plan_one(input, needle, j, spec))
            .collect()
    }

    fn replan(
        &mut self,
        plan: &ThrowPlan,
        path: &[Isometry3<f64>],
        progress: usize,
        tip_in_world: &Isometry3<f64>,
    ) -> Result<Vec<Isometry3<f64>>, PlanError> {
        let r = plan.needle.radius;
        let last = path.len().saturating_sub(1);
        let remaining = last.saturating_sub(progress).max(1);
        let exit = Point3::from(plan.exit.translation.vector);
        let path = natural_arc(tip_in_world, r, self.step, remaining);
        let best = path
            .iter()
            .map(|x| (Point3::from(x.translation.vector) - exit).norm())
            .fold(f64::INFINITY, f64::min);
        if best > self.exit_tolerance {
            return Err(PlanError::Infeasible {
                reason: format!(
                    "the natural arc from the measured tip passes {:.1} mm from the exit point",
                    best * 1e3
                ),
            });
        }
        Ok(path)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn input() -> SurgeonInput {
        SurgeonInput {
            wound_path: vec![Point3::new(-0.006, 0.0, 0.2), Point3::new(0.006, 0.0, 0.2)],
            width: 0.0237,
            depth: 0.005,
            pitch: 0.003,
            surface_normal: Vector3::new(0.0, 0.0, -1.0),
            throws: Some(4),
        }
    }

    #[test]
    fn throws_cross_the_wound_at_the_pitch() {
        let needle = SutureNeedle::default();
        let plans = ArcPlanner::default()
            .plan_throws(&input(), &needle)
            .unwrap();
        assert_eq!(plans.len(), 4);
        for (j, p) in plans.iter().enumerate() {
            let e = p.entry.translation.vector;
            let x = p.exit.translation.vector;
            assert!(((x - e).norm() - 0.0237).abs() < 1e-9);
            // the wound runs along x: entry/exit spread across it (along y), on the surface
            assert!((e.x - (-0.0045 + 0.003 * j as f64)).abs() < 1e-9, "{e}");
            assert!((e.z - 0.2).abs() < 1e-9 && (x.z - 0.2).abs() < 1e-9);
            // deepest point of the path: depth ≈ 5 mm below the surface (z grows away from camera)
            let deepest = p
                .tip_path
                .iter()
                .map(|t| t.translation.vector.z)
                .fold(f64::MIN, f64::max);
            assert!((deepest - 0.2 - 0.005).abs() < 3e-4, "deepest {deepest}");
            // consecutive poses follow the needle curvature
            for w in p.tip_path.windows(2) {
                let rel = w[0].inverse() * w[1];
                assert!(rel.translation.vector.x > 0.0);
            }
            assert!(p.exit_index() > 0 && p.exit_index() < p.tip_path.len() - 1);
        }
    }

    #[test]
    fn infeasible_depth_and_replan() {
        let needle = SutureNeedle::default();
        let mut bad = input();
        bad.depth = 0.012;
        assert!(matches!(
            ArcPlanner::default().plan_throws(&bad, &needle),
            Err(PlanError::Infeasible { .. })
        ));
        let mut planner = ArcPlanner::default();
        let plan = planner.plan_throws(&input(), &needle).unwrap().remove(0);
        // from a pose on the plan, the natural arc re-traces it
        let k = 5;
        let rest = planner
            .replan(&plan, &plan.tip_path, k, &plan.tip_path[k])
            .unwrap();
        let d = (rest.last().unwrap().translation.vector
            - plan.tip_path.last().unwrap().translation.vector)
            .norm();
        assert!(d < 1e-3, "{d}");
        // from a pose 5 mm off, the arc misses the exit
        let off = Translation3::new(0.0, 0.005, 0.0) * plan.tip_path[k];
        assert!(planner.replan(&plan, &plan.tip_path, k, &off).is_err());
    }
}
