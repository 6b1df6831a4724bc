//! [`ScpPlanner`]: the SCP needle path planner of `needle-planner` as a [`ThrowPlanner`].
//!
//! The surgeon's input becomes a `needle_planner::WoundSpec` through the planner's one throw
//! placement (`needle_planner::SutureRow`: the row centred on the wound, each bite across it,
//! orthogonal entry). The catalogue is narrowed to the needle the arms hold, so the planner
//! plans for it. Each planned throw ends at the exit point; the adapter
//! continues it along the needle's natural arc by `protrusion` (as much as the needle's length
//! allows) so that the tip stands out for the re-grasp.
//!
//! Re-planning calls `needle_planner::replan_from` on the plan being executed (the original or
//! the latest re-plan of that throw), from the measured tip pose.

use crate::geometry::{natural_arc, pose_error};
use crate::planning::{PlanError, SurgeonInput, ThrowPlan, ThrowPlanner};
use mts_hal::SutureNeedle;
use nalgebra::Isometry3;
use needle_planner as np;

/// The SCP planner behind the state machine's [`ThrowPlanner`] (see the module docs).
#[derive(Debug, Clone)]
pub struct ScpPlanner {
    /// Solver settings.
    pub settings: np::Settings,
    /// Needle length each gripper needs at each end, m (`l_g`, eq. 4.4).
    pub grip_length: f64,
    /// Margin to the wound volume, m.
    pub safety_margin: f64,
    /// Width of the wound's opening (the stay-out volume across the centre line), m.
    pub wound_opening: f64,
    /// Needle arc driven past the exit point, m (limited by the needle's length).
    pub protrusion: f64,
    /// Require an orthogonal exit as well as an orthogonal entry.
    pub orthogonal_exit: bool,
    /// Entry orientation free (see `needle_planner::WoundSpec::free_entry_angle`).
    pub free_entry_angle: bool,
    /// Plan the needle's natural arc first (`γ = 0`, entry angle free): in tissue any motion
    /// off the needle's own arc cuts sideways. Only if no natural arc fits the wound (too deep
    /// for the bite and needle) is the plan made with the settings above (steered: the
    /// curvature may deviate by `gamma0`).
    pub natural_arc_first: bool,
    /// When no natural arc meets the bite points within the planner's default 0.1 mm, natural
    /// arcs are tried again with the entry and exit free by this much per axis, m, before a
    /// steered plan (`None`: straight to the steered plan). A natural arc whose bite is half a
    /// millimetre wider or deeper does not cut the tissue; a steered path does (1.5 mm off the
    /// needle's circle on seeds 9301 and 9304, where a clicked wound's 3 mm bite needed the
    /// needle 0.6 mm past its reach: every throw tore the skin).
    pub natural_arc_tolerance: Option<f64>,
    /// Treat each planned throw as an obstacle for the next.
    pub previous_throw_obstacle: bool,
    /// `γ_0` of the linear curvature-deviation schedule, 1/m (`None`: 4 / bite).
    pub gamma0: Option<f64>,
    /// When no plan keeps the whole `safety_margin` (a clicked wound line that bends, throws
    /// crowding each other on its inside), the wound is planned again with this fraction of it
    /// before the task gives up (`None`: it gives up). On fresh seeds 9201–9220 the refusals
    /// were all keep-out violations of 0.03–0.13 mm into the 0.5 mm margin.
    pub reduced_margin: Option<f64>,
    originals: Vec<np::ThrowPlan>,
    margin_used: f64,
    current: Option<(usize, np::ThrowPlan, usize)>,
}

impl Default for ScpPlanner {
    fn default() -> Self {
        Self {
            settings: np::Settings::default(),
            grip_length: 0.003,
            safety_margin: 0.0005,
            wound_opening: 0.001,
            protrusion: 0.008,
            orthogonal_exit: false,
            free_entry_angle: false,
            natural_arc_first: true,
            natural_arc_tolerance: Some(0.0005),
            previous_throw_obstacle: true,
            gamma0: None,
            reduced_margin: Some(0.5),
            originals: Vec::new(),
            margin_used: 0.0,
            current: None,
        }
    }
}

fn convert(e: np::PlanError) -> PlanError {
    match e {
        np::PlanError::InvalidInput { .. }
        | np::PlanError::InvalidSettings { .. }
        | np::PlanError::InvalidZone { .. } => PlanError::Other(e.to_string()),
        _ => PlanError::Infeasible {
            reason: e.to_string(),
        },
    }
}

impl ScpPlanner {
    /// The margin to the wound volume and the earlier throws the last `plan_throws` kept, m:
    /// `safety_margin`, or its `reduced_margin` fraction.
    pub fn margin_used(&self) -> f64 {
        self.margin_used
    }

    /// Plans `wound`: its natural arcs first (`natural_arc_first`), then natural arcs with the
    /// bite points `natural_arc_tolerance` free, else steered.
    fn plan_wound(&self, wound: &np::WoundSpec) -> Result<np::MultiThrowPlan, np::PlanError> {
        if self.natural_arc_first {
            let natural = np::WoundSpec {
                gamma0: Some(0.0),
                free_entry_angle: true,
                ..wound.clone()
            };
            if let Ok(m) = np::plan_wound(&natural, &self.settings) {
                return Ok(m);
            }
            if let Some(tol) = self.natural_arc_tolerance {
                let free = Some(np::ToleranceSpec {
                    position: tol,
                    orientation: None,
                });
                let loose = np::WoundSpec {
                    entry_tolerance: free,
                    exit_tolerance: free,
                    ..natural
                };
                if let Ok(m) = np::plan_wound(&loose, &self.settings) {
                    return Ok(m);
                }
            }
        }
        // no natural arc fits: the steered plan (or its refusal) is the answer
        np::plan_wound(wound, &self.settings)
    }

    /// The planner's own plans of the last `plan_throws` (statistics, needle choice).
    pub fn scp_plans(&self) -> &[np::ThrowPlan] {
        &self.originals
    }

    /// The planner's wound specification for `input` (what [`ThrowPlanner::plan_throws`]
    /// solves).
    ///
    /// # Errors
    /// [`PlanError::InvalidInput`] for unusable input.
    pub fn wound_spec(
        &self,
        input: &SurgeonInput,
        needle: &SutureNeedle,
    ) -> Result<np::WoundSpec, PlanError> {
        let mut wound = input
            .suture_row(self.wound_opening)?
            .wound()
            .map_err(convert)?;
        let fraction = needle.arc_angle / std::f64::consts::TAU;
        wound.grip_length = self.grip_length;
        wound.safety_margin = self.safety_margin;
        wound.gamma0 = self.gamma0;
        wound.catalogue = Some(np::NeedleCatalogue {
            min_length: needle.length(),
            max_length: needle.length(),
            length_step: 1e-3,
            fractions: vec![fraction],
        });
        wound.orthogonal_exit = self.orthogonal_exit;
        wound.free_entry_angle = self.free_entry_angle;
        wound.previous_throw_obstacle = self.previous_throw_obstacle;
        Ok(wound)
    }

    /// The plan's poses continued past the exit along the natural arc.
    fn extended(&self, p: &np::ThrowPlan, needle: &SutureNeedle) -> Vec<Isometry3<f64>> {
        let mut poses = p.poses.clone();
        let inserted = p.spec.inserted_length + p.trajectory_length;
        let room = (needle.length() - inserted - self.grip_length).max(0.0);
        let ext = self.protrusion.min(room);
        if let (Some(last), true) = (p.poses.last(), p.step_length > 0.0) {
            let n = (ext / p.step_length).round() as usize;
            if n > 0 {
                let arc = natural_arc(last, 1.0 / p.curvature, p.step_length, n);
                poses.extend_from_slice(&arc[1..]);
            }
        }
        poses
    }
}

impl ThrowPlanner for ScpPlanner {
    fn plan_throws(
        &mut self,
        input: &SurgeonInput,
        needle: &SutureNeedle,
    ) -> Result<Vec<ThrowPlan>, PlanError> {
        let wound = self.wound_spec(input, needle)?;
        let (multi, margin) = match self.plan_wound(&wound) {
            Ok(m) => (m, wound.safety_margin),
            Err(full) => {
                let Some(f) = self.reduced_margin.filter(|f| *f > 0.0 && *f < 1.0) else {
                    return Err(convert(full));
                };
                let reduced = np::WoundSpec {
                    safety_margin: wound.safety_margin * f,
                    ..wound.clone()
                };
                // the refusal with the whole margin is the one reported if this fails too
                let m = self.plan_wound(&reduced).map_err(|_| convert(full))?;
                (m, reduced.safety_margin)
            }
        };
        self.margin_used = margin;
        if (multi.needle.radius - needle.radius).abs() > 1e-6 * needle.radius {
            return Err(PlanError::Other(format!(
                "the planner chose a {:.1} mm needle, the arms hold a {:.1} mm one",
                multi.needle.length() * 1e3,
                needle.length() * 1e3
            )));
        }
        self.originals = multi.throws;
        self.current = None;
        let plans = self
            .originals
            .iter()
            .enumerate()
            .map(|(index, p)| {
                let tip_path = self.extended(p, needle);
                ThrowPlan {
                    index,
                    entry: p.poses.first().copied().unwrap_or(p.spec.entry),
                    exit: p.poses.last().copied().unwrap_or(p.spec.exit),
                    tip_path,
                    needle: *needle,
                }
            })
            .collect();
        Ok(plans)
    }

    fn replan(
        &mut self,
        plan: &ThrowPlan,
        path: &[Isometry3<f64>],
        progress: usize,
        tip_in_world: &Isometry3<f64>,
    ) -> Result<Vec<Isometry3<f64>>, PlanError> {
        let original = self.originals.get(plan.index).ok_or_else(|| {
            PlanError::Other(format!("throw {} was not planned here", plan.index))
        })?;
        // continue from the latest re-plan of this throw if the executed path still follows it
        let (base, step) = match &self.current {
            Some((index, p, offset))
                if *index == plan.index
                    && progress >= *offset
                    && path
                        .get(*offset)
                        .zip(p.poses.first())
                        .is_some_and(|(a, b)| {
                            let (t, r) = pose_error(a, b);
                            t < 1e-9 && r < 1e-9
                        }) =>
            {
                (p, progress - offset)
            }
            _ => (original, progress),
        };
        if step >= base.steps() {
            return Err(PlanError::Infeasible {
                reason: "the tip is past the planned exit: nothing left to re-plan".into(),
            });
        }
        let new = np::replan_from(base, step, tip_in_world, &self.settings).map_err(convert)?;
        let rest = self.extended(&new, &plan.needle);
        self.current = Some((plan.index, new, progress));
        Ok(rest)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use nalgebra::{Point3, Vector3};

    /// The report's wound: 8 mm straight along `x` on a surface facing `−z` at 0.2 m, a 20 mm
    /// bite `depth` m deep, two throws 3 mm apart.
    fn straight_wound(depth: f64) -> SurgeonInput {
        SurgeonInput {
            wound_path: vec![Point3::new(-0.004, 0.0, 0.2), Point3::new(0.004, 0.0, 0.2)],
            width: 0.02,
            depth,
            pitch: 0.003,
            surface_normal: Vector3::new(0.0, 0.0, -1.0),
            throws: Some(2),
        }
    }

    /// Largest distance of the needle's centre along `plan` from where it starts, m (0 for a
    /// natural arc: a turn about one fixed centre).
    fn centre_travel(needle: &SutureNeedle, plan: &ThrowPlan) -> f64 {
        let tip_in_needle_inv = needle.tip_in_needle().inverse();
        let centre = |x: &Isometry3<f64>| (x * tip_in_needle_inv).translation.vector;
        let c0 = centre(&plan.tip_path[0]);
        plan.tip_path
            .iter()
            .map(|x| (centre(x) - c0).norm())
            .fold(0.0, f64::max)
    }

    /// Where a natural arc fits (the main job's 3 mm deep bite), the planned motion in tissue is
    /// a turn about one fixed needle centre: the needle never moves off its own channel.
    #[test]
    fn a_bite_the_needle_can_reach_is_planned_as_its_natural_arc() {
        let needle = SutureNeedle::default();
        let input = straight_wound(0.003);
        let mut planner = ScpPlanner::default();
        let plans = planner
            .plan_throws(&input, &needle)
            .expect("a natural arc fits");
        for p in &plans {
            let off = centre_travel(&needle, p);
            assert!(off < 1e-4, "the needle centre moved {off} m along the plan");
        }
        // steered planning is the explicit choice
        let mut steered = ScpPlanner {
            natural_arc_first: false,
            ..ScpPlanner::default()
        };
        let plans = steered.plan_throws(&input, &needle).expect("steered plan");
        let off = centre_travel(&needle, &plans[0]);
        assert!(
            off > 1e-4,
            "the steered plan follows the natural arc ({off} m)"
        );
    }

    /// A bite a little deeper than the needle's natural arc reaches between the two bite points
    /// (the 20 mm chord of the 39 mm needle sags 3.36 mm; 3.1 mm plus the 0.5 mm margin is
    /// asked): with the bite points free by half a millimetre the plan is still the natural arc,
    /// without that slack it is steered (which cuts the tissue sideways).
    #[test]
    fn a_bite_just_past_the_natural_arc_is_reached_by_widening_it_not_by_steering() {
        let needle = SutureNeedle::default();
        let input = straight_wound(0.0031);
        let mut planner = ScpPlanner::default();
        let plans = planner.plan_throws(&input, &needle).expect("planned");
        for p in &plans {
            let off = centre_travel(&needle, p);
            assert!(off < 1e-4, "the needle centre moved {off} m: steered");
            // the bite points moved by at most the slack (0.5 mm per axis)
            let bite = (p.exit.translation.vector - p.entry.translation.vector).norm();
            assert!(
                (bite - 0.02).abs() < 2.0 * 0.0005 * 3f64.sqrt(),
                "bite {bite} m"
            );
        }
        let mut strict = ScpPlanner {
            natural_arc_tolerance: None,
            ..ScpPlanner::default()
        };
        let plans = strict.plan_throws(&input, &needle).expect("steered plan");
        let off = centre_travel(&needle, &plans[0]);
        assert!(off > 1e-4, "no slack, yet a natural arc ({off} m)");
    }

    /// A wound line bent on an 8 mm radius: four throws 3 mm apart crowd each other on its
    /// inside, and no plan keeps the 0.5 mm margin; with half of it they fit.
    #[test]
    fn a_margin_no_plan_keeps_is_reduced_before_the_task_gives_up() {
        let needle = SutureNeedle::default();
        let radius = 0.008;
        let input = SurgeonInput {
            wound_path: (0..=8)
                .map(|k| {
                    let a = k as f64 / 8.0 * 1.2;
                    Point3::new(radius * a.sin(), radius * (1.0 - a.cos()), 0.2)
                })
                .collect(),
            width: 0.02,
            depth: 0.003,
            pitch: 0.003,
            surface_normal: Vector3::new(0.0, 0.0, -1.0),
            throws: Some(4),
        };
        let mut strict = ScpPlanner {
            reduced_margin: None,
            ..ScpPlanner::default()
        };
        let r = strict.plan_throws(&input, &needle);
        assert!(matches!(r, Err(PlanError::Infeasible { .. })), "{r:?}");
        let mut planner = ScpPlanner::default();
        let plans = planner
            .plan_throws(&input, &needle)
            .expect("planned with half the margin");
        assert_eq!(plans.len(), 4);
        assert_eq!(planner.margin_used(), 0.5 * planner.safety_margin);
        // a straight wound keeps the whole margin
        let straight = SurgeonInput {
            wound_path: vec![Point3::new(-0.006, 0.0, 0.2), Point3::new(0.006, 0.0, 0.2)],
            ..input
        };
        planner.plan_throws(&straight, &needle).expect("plans");
        assert_eq!(planner.margin_used(), planner.safety_margin);
    }

    #[test]
    fn plans_the_report_wound_with_the_held_needle() {
        let needle = SutureNeedle::default();
        let input = straight_wound(0.004);
        let mut planner = ScpPlanner::default();
        let plans = match planner.plan_throws(&input, &needle) {
            Ok(p) => p,
            Err(e) => panic!("{e}"),
        };
        assert_eq!(plans.len(), 2);
        for (j, p) in plans.iter().enumerate() {
            let e = p.tip_path[0].translation.vector;
            // entries 3 mm apart along the wound (x), 10 mm to one side (y), on the surface
            assert!((e.x - (-0.0015 + 0.003 * j as f64)).abs() < 2e-4, "{e}");
            assert!((e.z - 0.2).abs() < 2e-4);
            // the path dips below the surface (z grows into the tissue) at least the depth
            let deepest = p
                .tip_path
                .iter()
                .map(|x| x.translation.vector.z)
                .fold(0.0, f64::max);
            assert!(deepest > 0.2 + input.depth, "deepest {deepest}");
            // continued past the exit
            assert!(p.exit_index() < p.tip_path.len() - 1);
        }
        // a re-plan from a pose on the plan reaches the same exit
        let p = &plans[0];
        let k = 3;
        let rest = planner.replan(p, &p.tip_path, k, &p.tip_path[k]).unwrap();
        let exit = p.exit.translation.vector;
        let nearest = rest
            .iter()
            .map(|x| (x.translation.vector - exit).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(nearest < 1e-3, "{nearest}");
    }
}
