//! Planning one throw: the needle choice around the SCP solver, warm starts, and re-planning
//! from a measured needle pose mid-insertion (rolling horizon).

use nalgebra::Isometry3;

use crate::error::PlanError;
use crate::needle::NeedleSpec;
use crate::problem::{
    GammaSchedule, NeedleChoice, NeedleModel, PlanStatus, PoseConstraint, Settings, ThrowPlan,
    ThrowSpec,
};
use crate::scp::{self, NeedleBounds, SolveOutcome, Trajectory};
use crate::strategy::{solve_hard, Effort};

/// Plans one throw.
///
/// With [`NeedleModel::Catalogue`] the curvature is first optimised continuously over the
/// catalogue's radius range; then the catalogue needles long enough for the plan are tried in
/// order of closeness to the optimal radius, each re-planned with its curvature fixed, and the
/// first that converges is returned with the reason ([`ThrowPlan::needle_choice`]).
///
/// # Errors
/// [`PlanError::InvalidInput`] / [`PlanError::InvalidSettings`] for bad input,
/// [`PlanError::NotConverged`] when no trajectory satisfying every constraint was found,
/// with what was tried (see [`crate::strategy`]),
/// [`PlanError::Solver`] if the convex solver cannot be set up.
///
/// # Example
/// ```
/// use needle_planner::{plan_throw, Settings, ThrowSpec, tip_pose};
/// use nalgebra::{Point3, Vector3};
/// // entry at the origin going down into tissue (-z), exit 10 mm along +x coming up
/// let entry = tip_pose(Point3::origin(), -Vector3::z(), -Vector3::y());
/// let exit = tip_pose(Point3::new(0.01, 0.0, 0.0), Vector3::z(), -Vector3::y());
/// let plan = plan_throw(&ThrowSpec::new(entry, exit), &Settings::default()).unwrap();
/// assert!(plan.stats.violations.max() <= 1e-6);
/// println!("{} needle, path {:.1} mm", plan.needle.length(), plan.trajectory_length * 1e3);
/// ```
pub fn plan_throw(spec: &ThrowSpec, settings: &Settings) -> Result<ThrowPlan, PlanError> {
    plan_inner(spec, settings, None, Effort::Full)
}

/// Plans one throw warm-started from `previous` (e.g. the previous throw of a wound), moved
/// rigidly so its first pose lies on this throw's entry.
///
/// # Errors
/// As [`plan_throw`].
pub fn plan_throw_warm(
    spec: &ThrowSpec,
    settings: &Settings,
    previous: &ThrowPlan,
) -> Result<ThrowPlan, PlanError> {
    plan_warm(spec, settings, previous, Effort::Full)
}

/// [`plan_throw_warm`] tried as hard as `effort` says.
pub(crate) fn plan_warm(
    spec: &ThrowSpec,
    settings: &Settings,
    previous: &ThrowPlan,
    effort: Effort,
) -> Result<ThrowPlan, PlanError> {
    let m = spec.entry * previous.spec.entry.inverse();
    let init = trajectory_of(previous).moved(&m);
    plan_inner(spec, settings, Some(&init), effort)
}

pub(crate) fn trajectory_of(p: &ThrowPlan) -> Trajectory {
    Trajectory {
        poses: p.poses.clone(),
        delta: p.step_length,
        kappa: p.curvature,
        dev: p.deviations.clone(),
    }
}

fn bounds_of(model: &NeedleModel) -> NeedleBounds {
    match model {
        NeedleModel::Continuous {
            arc_fraction,
            min_radius,
            max_radius,
        } => NeedleBounds {
            kappa_min: 1.0 / max_radius,
            kappa_max: 1.0 / min_radius,
            arc_fraction: *arc_fraction,
        },
        NeedleModel::Fixed(n) => NeedleBounds {
            kappa_min: n.curvature(),
            kappa_max: n.curvature(),
            arc_fraction: n.arc_fraction,
        },
        NeedleModel::Catalogue(c) => {
            let (lo, hi) = c.radius_range().unwrap_or((1e-3, 1.0));
            let f = c.fractions.iter().copied().fold(0.0, f64::max);
            NeedleBounds {
                kappa_min: 1.0 / hi,
                kappa_max: 1.0 / lo,
                arc_fraction: f,
            }
        }
    }
}

fn to_plan(
    spec: &ThrowSpec,
    out: SolveOutcome,
    needle: NeedleSpec,
    choice: Option<NeedleChoice>,
    start_step: usize,
) -> ThrowPlan {
    let tr = out.traj;
    let t_n = tr.dev.len();
    let snv = tr
        .dev
        .iter()
        .enumerate()
        .map(|(t, g)| tr.delta * g[0].hypot(g[1]) * t as f64 * tr.delta)
        .sum();
    ThrowPlan {
        poses: tr.poses,
        step_length: tr.delta,
        curvature: tr.kappa,
        deviations: tr.dev,
        gamma_bounds: out.gamma,
        needle,
        needle_choice: choice,
        trajectory_length: t_n as f64 * tr.delta,
        swept_volume: snv,
        status: out.status,
        stats: out.stats,
        start_step,
        spec: spec.clone(),
        notes: Vec::new(),
    }
}

/// [`scp::solve`], re-solved (warm, at most 3 times) while a γ ramp given in metres was
/// evaluated at a step length other than the plan's: the returned bounds are the schedule's at
/// the plan's own step length (to 1e-9 relative), or the outcome is not converged.
fn solve_consistent(
    spec: &ThrowSpec,
    settings: &Settings,
    nb: &NeedleBounds,
    init: Option<&Trajectory>,
) -> Result<SolveOutcome, PlanError> {
    let mut out = scp::solve(spec, settings, nb, init)?;
    if !spec.gamma.depends_on_step_length() {
        return Ok(out);
    }
    for _ in 0..3 {
        let truth = spec.gamma.bounds_for(out.gamma.len(), out.traj.delta);
        let over = out
            .gamma
            .iter()
            .zip(&truth)
            .zip(&out.traj.dev)
            .any(|((used, true_b), g)| {
                used > true_b && g[0].hypot(g[1]) > true_b + 1e-9 * true_b.max(1.0)
            });
        if !over {
            return Ok(out);
        }
        let again = scp::solve(spec, settings, nb, Some(&out.traj))?;
        out = again;
    }
    let truth = spec.gamma.bounds_for(out.gamma.len(), out.traj.delta);
    if out
        .gamma
        .iter()
        .zip(&truth)
        .zip(&out.traj.dev)
        .any(|((used, t), g)| used > t && g[0].hypot(g[1]) > t + 1e-9 * t.max(1.0))
    {
        out.status = PlanStatus::MaxIterations;
    }
    Ok(out)
}

/// One solve tried as hard as `effort` says (see [`crate::strategy`]).
fn solve_tried(
    spec: &ThrowSpec,
    settings: &Settings,
    nb: &NeedleBounds,
    init: Option<&Trajectory>,
    effort: Effort,
    log: &mut Vec<String>,
) -> Result<SolveOutcome, PlanError> {
    solve_hard(spec, settings, nb, init, effort, log, solve_consistent)
}

/// The refusal after `log`'s attempts, with the best trajectory's violations.
fn not_converged(log: Vec<String>, out: &SolveOutcome) -> PlanError {
    PlanError::NotConverged {
        tried: log,
        violations: out.stats.violations,
    }
}

/// Plans one throw: the asked-for γ schedule and then each fallback with one attempt each,
/// then (with [`Effort::Full`]) each again with the rest of the ladder.
pub(crate) fn plan_inner(
    spec: &ThrowSpec,
    settings: &Settings,
    init: Option<&Trajectory>,
    effort: Effort,
) -> Result<ThrowPlan, PlanError> {
    spec.validate()?;
    settings.validate()?;
    let schedules: Vec<GammaSchedule> = std::iter::once(spec.gamma.clone())
        .chain(spec.gamma_fallbacks.iter().cloned())
        .collect();
    let phases: &[Effort] = match effort {
        Effort::Single => &[Effort::Single],
        _ => &[Effort::Single, Effort::Rest],
    };
    let mut log = Vec::new();
    let mut best = None;
    for &phase in phases {
        for (k, g) in schedules.iter().enumerate() {
            let mut s = spec.clone();
            s.gamma = g.clone();
            s.gamma_fallbacks.clear();
            let what = if schedules.len() > 1 {
                format!("gamma {}: ", schedule_name(g))
            } else {
                String::new()
            };
            let mut sub = Vec::new();
            match plan_one(&s, settings, init, phase, &mut sub) {
                Ok(mut plan) => {
                    if k > 0 {
                        plan.notes.push(format!(
                            "the asked-for gamma schedule ({}) has no plan; planned with the \
                             steered fallback {}",
                            schedule_name(&spec.gamma),
                            schedule_name(g)
                        ));
                    }
                    return Ok(plan);
                }
                Err(PlanError::NotConverged { tried, violations }) => {
                    log.extend(tried.into_iter().map(|t| format!("{what}{t}")));
                    let worse = best
                        .as_ref()
                        .is_none_or(|b: &crate::problem::Violations| violations.max() < b.max());
                    if worse {
                        best = Some(violations);
                    }
                }
                Err(e) => return Err(e),
            }
        }
    }
    Err(PlanError::NotConverged {
        tried: log,
        violations: best.unwrap_or_default(),
    })
}

/// A γ schedule as people read it.
pub(crate) fn schedule_name(g: &GammaSchedule) -> String {
    match g {
        GammaSchedule::Zero => "0 (the natural arc)".into(),
        GammaSchedule::Linear { initial } => format!("linear from {initial:.0} 1/m to 0"),
        GammaSchedule::Ramp {
            start,
            end,
            ramp_length,
        } => match ramp_length {
            Some(r) => format!(
                "from {start:.0} to {end:.0} 1/m over {:.1} mm of path",
                r * 1e3
            ),
            None => format!("linear from {start:.0} to {end:.0} 1/m"),
        },
        GammaSchedule::Custom(v) => format!("custom ({} values)", v.len()),
    }
}

/// One γ schedule, one needle model, tried as hard as `effort` says.
fn plan_one(
    spec: &ThrowSpec,
    settings: &Settings,
    init: Option<&Trajectory>,
    effort: Effort,
    log: &mut Vec<String>,
) -> Result<ThrowPlan, PlanError> {
    let nb = bounds_of(&spec.needle);
    let mut log = std::mem::take(log);
    match &spec.needle {
        NeedleModel::Continuous { arc_fraction, .. } => {
            let out = solve_tried(spec, settings, &nb, init, effort, &mut log)?;
            if out.status != PlanStatus::Converged {
                return Err(not_converged(log, &out));
            }
            let needle = NeedleSpec {
                radius: 1.0 / out.traj.kappa,
                arc_fraction: *arc_fraction,
            };
            Ok(to_plan(spec, out, needle, None, 0))
        }
        NeedleModel::Fixed(n) => {
            let out = solve_tried(spec, settings, &nb, init, effort, &mut log)?;
            if out.status != PlanStatus::Converged {
                return Err(not_converged(log, &out));
            }
            Ok(to_plan(spec, out, *n, None, 0))
        }
        NeedleModel::Catalogue(cat) => {
            // the curvature optimised over the catalogue's radius range first
            let cont = solve_tried(spec, settings, &nb, init, effort, &mut log)?;
            if cont.status != PlanStatus::Converged {
                return Err(not_converged(log, &cont));
            }
            let r_opt = 1.0 / cont.traj.kappa;
            let tl = cont.traj.dev.len() as f64 * cont.traj.delta;
            let required = tl + 2.0 * spec.grip_length + spec.inserted_length;
            let cands = catalogue_candidates(cat, r_opt, required);
            let mut tried = Vec::new();
            let mut last: Option<SolveOutcome> = None;
            // every long-enough needle once (closest curvature first, at most 12), then the
            // two closest again with the whole ladder
            let first_pass = cands.iter().take(12).map(|n| (*n, Effort::Single));
            let second_pass = cands.iter().take(2).map(|n| (*n, Effort::Full));
            let passes: Vec<(NeedleSpec, Effort)> = if effort != Effort::Single {
                first_pass.chain(second_pass).collect()
            } else {
                first_pass.take(6).collect()
            };
            for (n, eff) in passes {
                let mut fixed = spec.clone();
                fixed.needle = NeedleModel::Fixed(n);
                log.push(format!(
                    "catalogue needle {:.0} mm {} circle",
                    n.length() * 1e3,
                    fraction_name(n.arc_fraction)
                ));
                let out = solve_tried(
                    &fixed,
                    settings,
                    &bounds_of(&fixed.needle),
                    Some(&cont.traj),
                    eff,
                    &mut log,
                )?;
                tried.push((n, out.status));
                if out.status == PlanStatus::Converged {
                    let reason =
                        choice_reason(r_opt, tl, required, spec.grip_length, &n, tried.len(), 1);
                    let choice = NeedleChoice {
                        needle: n,
                        optimal_radius: r_opt,
                        required_length: required,
                        tried,
                        reason,
                    };
                    return Ok(to_plan(&fixed, out, n, Some(choice), 0));
                }
                last = Some(out);
            }
            Err(match last {
                Some(out) => not_converged(log, &out),
                None => {
                    log.push(format!(
                        "no catalogue needle is {:.1} mm long (path + grips)",
                        required * 1e3
                    ));
                    PlanError::NotConverged {
                        tried: log,
                        violations: crate::problem::Violations {
                            needle_length: required,
                            ..Default::default()
                        },
                    }
                }
            })
        }
    }
}

/// Catalogue needles at least `required` long, closest in curvature to `r_opt` first (ties:
/// shorter first).
pub(crate) fn catalogue_candidates(
    cat: &crate::needle::NeedleCatalogue,
    r_opt: f64,
    required: f64,
) -> Vec<NeedleSpec> {
    let mut cands: Vec<NeedleSpec> = cat
        .needles()
        .into_iter()
        .filter(|n| n.length() >= required - 1e-9)
        .collect();
    cands.sort_by(|a, b| {
        let ka = (a.radius / r_opt).ln().abs();
        let kb = (b.radius / r_opt).ln().abs();
        ka.total_cmp(&kb).then(a.length().total_cmp(&b.length()))
    });
    cands
}

/// The sentence of a [`NeedleChoice`].
pub(crate) fn choice_reason(
    r_opt: f64,
    tl: f64,
    required: f64,
    grip: f64,
    n: &NeedleSpec,
    tried: usize,
    throws: usize,
) -> String {
    format!(
        "continuous optimum: radius {:.2} mm, longest path {:.2} mm, so the needle must be at \
         least {:.2} mm long (path + 2 x {:.1} mm grip); chose the {:.0} mm {} circle needle \
         (radius {:.2} mm), the closest curvature among long-enough catalogue needles{}; its \
         fixed-curvature plan{} converged",
        r_opt * 1e3,
        tl * 1e3,
        required * 1e3,
        grip * 1e3,
        n.length() * 1e3,
        fraction_name(n.arc_fraction),
        n.radius * 1e3,
        if tried > 1 {
            format!(" for which a plan exists ({tried} tried)")
        } else {
            String::new()
        },
        if throws > 1 {
            format!("s of all {throws} throws")
        } else {
            String::new()
        }
    )
}

/// A fraction of a circle as people write it (3/8, 1/2, ...).
pub fn fraction_name(f: f64) -> String {
    for (num, den) in [(1, 4), (3, 8), (1, 2), (5, 8), (1, 8), (1, 1)] {
        if (f - num as f64 / den as f64).abs() < 1e-9 {
            return format!("{num}/{den}");
        }
    }
    format!("{f:.3}")
}

/// Re-plans the rest of a throw from a measured tip pose `measured` (world frame, m) after
/// `step` steps of `plan` were executed (rolling horizon): the same solver, started from the
/// measured state with the needle in hand (curvature fixed), the remaining γ_t, the needle
/// length already inserted, and the original exit and stay-out zones. Warm-started from the
/// rest of `plan`.
///
/// The returned plan starts exactly at `measured` and has `start_step = plan.start_step + step`.
///
/// # Errors
/// [`PlanError::StepOutOfRange`] if `step >= plan.steps()`; otherwise as [`plan_throw`]
/// ([`PlanError::NoPlan`] if the exit can no longer be reached).
pub fn replan_from(
    plan: &ThrowPlan,
    step: usize,
    measured: &Isometry3<f64>,
    settings: &Settings,
) -> Result<ThrowPlan, PlanError> {
    let t_n = plan.steps();
    if step >= t_n {
        return Err(PlanError::StepOutOfRange { step, steps: t_n });
    }
    let remaining = (t_n - step).max(2);
    let mut spec = plan.spec.clone();
    spec.entry = *measured;
    spec.entry_constraint = PoseConstraint::Fixed;
    spec.gamma = if plan.gamma_bounds.iter().all(|g| *g == 0.0) {
        GammaSchedule::Zero
    } else {
        GammaSchedule::Custom(plan.gamma_bounds.iter().skip(step).copied().collect())
    };
    spec.needle = NeedleModel::Fixed(plan.needle);
    spec.inserted_length = plan.spec.inserted_length + step as f64 * plan.step_length;
    let mut set = settings.clone();
    set.steps = remaining;
    set.weight_entry = 0.0;
    let init = if t_n - step == remaining {
        let m = measured * plan.poses[step].inverse();
        Some(
            Trajectory {
                poses: plan.poses[step..].to_vec(),
                delta: plan.step_length,
                kappa: plan.curvature,
                dev: plan.deviations[step..].to_vec(),
            }
            .moved(&m),
        )
    } else {
        None
    };
    let mut out = plan_inner(&spec, &set, init.as_ref(), Effort::Single)?;
    out.start_step = plan.start_step + step;
    out.needle_choice = plan.needle_choice.clone();
    Ok(out)
}
