//! What the planner tries before it says "not converged" (the numerical side; the wound
//! planner adds steered γ schedules and other catalogue needles, see [`crate::plan_wound`]).
//!
//! Sequential convex programming is a local method: a throw it does not solve from the first
//! initial guess may still have a plan. Before giving up on one solve, the planner tries,
//! in order, cheapest and most often successful first (each attempt is logged):
//! 1. the solve as asked (warm-started if an initial trajectory is given);
//! 2. a cold start (the solver's own arcs through entry and exit) if the warm start failed;
//! 3. finer discretisations, `T` = 30 and 40 (1.5 T and 2 T if `T` is already ≥ 30), warm-started
//!    from the best trajectory so far resampled to the new `T`: long curved paths need the
//!    shorter steps;
//! 4. other initial guesses: circular arcs through entry and exit with a sagitta of 0.7, 0.9
//!    and 1.2 × the bite (deep bites);
//! 5. a relaxed trust region: a small initial region (0.05) with more subproblems, then a
//!    large one (1.0) with a stronger initial penalty.
//!
//! The first attempt that converges is returned; otherwise the best one (smallest worst
//! violation) with the log, which [`crate::PlanError::NotConverged`] reports.

use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};

use crate::error::PlanError;
use crate::lie::se3_exp;
use crate::problem::{PlanStatus, Settings, ThrowSpec};
use crate::scp::{step_twist, NeedleBounds, SolveOutcome, Trajectory};

/// How hard one solve is tried.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Effort {
    /// One attempt (re-planning mid-insertion: an answer now, not the best answer).
    Single,
    /// The whole ladder (see the module docs).
    Full,
    /// The ladder without its first attempt (already made with [`Effort::Single`]).
    Rest,
}

/// One logged attempt.
fn describe(what: &str, out: &SolveOutcome) -> String {
    format!(
        "{what}: {:?} after {} QPs (worst violation {:.1e})",
        out.status,
        out.stats.qp_solves,
        out.stats.violations.max()
    )
}

/// `tr` resampled to `steps` equal steps along its arcs (same length, curvature and the
/// deviation of the step each new step starts in).
pub(crate) fn resample(tr: &Trajectory, steps: usize) -> Trajectory {
    let t_old = tr.dev.len();
    if t_old == 0 || steps == 0 {
        return tr.clone();
    }
    let total = tr.delta * t_old as f64;
    let delta = total / steps as f64;
    let pose_at = |s: f64| {
        let x = (s / tr.delta).clamp(0.0, t_old as f64);
        let t = (x.floor() as usize).min(t_old - 1);
        let f = x - t as f64;
        tr.poses[t] * se3_exp(&(step_twist(tr.delta, tr.kappa, tr.dev[t]) * f))
    };
    let poses = (0..=steps).map(|k| pose_at(k as f64 * delta)).collect();
    let dev = (0..steps)
        .map(|k| {
            let t = ((k as f64 * delta / tr.delta).floor() as usize).min(t_old - 1);
            tr.dev[t]
        })
        .collect();
    Trajectory {
        poses,
        delta,
        kappa: tr.kappa,
        dev,
    }
}

/// The circular arc from the entry position to the exit position whose sagitta is
/// `sagitta` × the chord (a major arc beyond 1/2), in the plane of the chord and the entry
/// tangent, as `steps` equal steps with no deviation: a deep initial guess for a deep bite.
pub(crate) fn arc_guess(spec: &ThrowSpec, steps: usize, sagitta: f64) -> Option<Trajectory> {
    let p0 = spec.entry.translation.vector;
    let c = spec.exit.translation.vector - p0;
    let cl = c.norm();
    let chat = c.try_normalize(1e-12)?;
    let tan = spec.entry.rotation * Vector3::x();
    let d = (tan - chat * chat.dot(&tan)).try_normalize(1e-9)?;
    let h = sagitta * cl;
    if h.is_nan() || h <= 0.0 || steps == 0 {
        return None;
    }
    let r = (h * h + cl * cl / 4.0) / (2.0 * h);
    let mut phi = (cl / (2.0 * r)).clamp(-1.0, 1.0).asin();
    if h > cl / 2.0 {
        phi = std::f64::consts::PI - phi;
    }
    let t0 = chat * phi.cos() + d * phi.sin();
    let y0 = (chat * phi.sin() - d * phi.cos()).normalize();
    let z0 = t0.cross(&y0);
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[t0, y0, z0]));
    let delta = 2.0 * phi * r / steps as f64;
    let kappa = 1.0 / r;
    let mut poses = vec![Isometry3::from_parts(Translation3::from(p0), rot)];
    for t in 0..steps {
        let next = poses[t] * se3_exp(&step_twist(delta, kappa, [0.0, 0.0]));
        poses.push(next);
    }
    Some(Trajectory {
        poses,
        delta,
        kappa,
        dev: vec![[0.0, 0.0]; steps],
    })
}

/// One solve, tried as hard as `effort` says; `solve` is the primitive (one SCP run with the
/// given settings and initial trajectory). Returns the converged outcome, or the best one with
/// `log` holding every attempt.
pub(crate) fn solve_hard(
    spec: &ThrowSpec,
    settings: &Settings,
    nb: &NeedleBounds,
    init: Option<&Trajectory>,
    effort: Effort,
    log: &mut Vec<String>,
    solve: impl Fn(
        &ThrowSpec,
        &Settings,
        &NeedleBounds,
        Option<&Trajectory>,
    ) -> Result<SolveOutcome, PlanError>,
) -> Result<SolveOutcome, PlanError> {
    // a warm start keeps its own discretisation
    let adopted;
    let settings = match init {
        Some(i) if i.dev.len() != settings.steps && (2..=500).contains(&i.dev.len()) => {
            adopted = Settings {
                steps: i.dev.len(),
                ..settings.clone()
            };
            &adopted
        }
        _ => settings,
    };
    let t0 = settings.steps;
    let what = format!(
        "T = {t0}, {}",
        if init.is_some() {
            "warm start"
        } else {
            "cold start"
        }
    );
    let first = if effort == Effort::Rest && init.is_none() {
        // the cold start was the first attempt: go on from the solver's own arcs
        solve(spec, settings, nb, None)?
    } else {
        let out = solve(spec, settings, nb, init)?;
        log.push(describe(&what, &out));
        out
    };
    if first.status == PlanStatus::Converged || effort == Effort::Single {
        return Ok(first);
    }
    let mut best = first;
    let better =
        |a: &SolveOutcome, b: &SolveOutcome| a.stats.violations.max() < b.stats.violations.max();
    macro_rules! attempt {
        ($what:expr, $set:expr, $init:expr) => {{
            let out = solve(spec, &$set, nb, $init)?;
            log.push(describe(&$what, &out));
            if out.status == PlanStatus::Converged {
                return Ok(out);
            }
            if better(&out, &best) {
                best = out;
            }
        }};
    }
    if init.is_some() {
        attempt!(format!("T = {t0}, cold start"), settings.clone(), None);
    }
    let finer: Vec<usize> = if t0 < 30 {
        vec![30, 40]
    } else {
        vec![t0 * 3 / 2, t0 * 2]
    };
    for t in finer.into_iter().filter(|t| *t <= 500) {
        let set = Settings {
            steps: t,
            ..settings.clone()
        };
        let warm = resample(&best.traj, t);
        attempt!(
            format!("T = {t}, warm start from the best so far resampled"),
            set,
            Some(&warm)
        );
    }
    for f in [0.7, 0.9, 1.2] {
        if let Some(guess) = arc_guess(spec, t0, f) {
            attempt!(
                format!("T = {t0}, cold start from the arc of sagitta {f} x the bite"),
                settings.clone(),
                Some(&guess)
            );
        }
    }
    let small = Settings {
        trust_initial: 0.05,
        trust_min: settings.trust_min.min(0.05),
        max_qp_solves: settings.max_qp_solves * 2,
        max_iterations: settings.max_iterations * 2,
        ..settings.clone()
    };
    attempt!(
        format!("T = {t0}, small trust region (0.05), twice the subproblems"),
        small,
        None
    );
    let large = Settings {
        trust_initial: 1.0,
        trust_max: settings.trust_max.max(2.0),
        penalty_initial: settings.penalty_initial * 10.0,
        max_penalty_increases: settings.max_penalty_increases + 2,
        ..settings.clone()
    };
    attempt!(
        format!("T = {t0}, large trust region (1.0), 10x initial penalty"),
        large,
        None
    );
    Ok(best)
}
