//! Random-throw benchmark: seeded random feasible throws of each wound family
//! ([`needle_planner::families`]: baseline, straight, curved, S-shaped, tilted, deep), each
//! laid out by `throw_specs` (the wound's first throw), planned by `plan_throw` (the whole
//! strategy ladder, curvature optimised continuously for a 1/2-circle needle of radius 2–50 mm)
//! and then checked by `verify_plan`, independently of the solver's statistics: kinematic
//! residual recomputed from the poses and controls, γ bounds, needle length, entry/exit inside
//! their ε-boxes, and `sd ≥ d_s` to every zone (wound, surface) on arcs resampled 50× per step.
//!
//! `cargo run --release -p needle-planner --example random_throws -- [count] [seed] [family|all]`

use needle_planner::families::Family;
use needle_planner::{plan_throw, throw_specs, verify_plan, NeedleModel, Settings};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

struct Figures {
    ok: usize,
    converged: usize,
    count: usize,
    cpu: Vec<f64>,
    wall: Vec<f64>,
    qps: Vec<usize>,
    rel_len: Vec<f64>,
    steered: usize,
    finer: usize,
    worst: [f64; 3],
    failures: Vec<String>,
}

fn run(family: Family, count: usize, seed: u64, set: &Settings) -> anyhow::Result<Figures> {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    let mut f = Figures {
        ok: 0,
        converged: 0,
        count,
        cpu: Vec::new(),
        wall: Vec::new(),
        qps: Vec::new(),
        rel_len: Vec::new(),
        steered: 0,
        finer: 0,
        worst: [0.0; 3],
        failures: Vec::new(),
    };
    for i in 0..count {
        let mut u = [0.0; Family::DRAWS];
        for x in &mut u {
            *x = rng.random_range(0.0..1.0);
        }
        let wound = family.wound(&u);
        let mut spec = match throw_specs(&wound) {
            Ok(mut s) => s.remove(0),
            Err(e) => {
                f.failures.push(format!("#{i}: layout refused: {e}"));
                continue;
            }
        };
        spec.needle = NeedleModel::Continuous {
            arc_fraction: 0.5,
            min_radius: 0.002,
            max_radius: 0.05,
        };
        let (t0, c0) = (std::time::Instant::now(), thread_cpu_time());
        let res = plan_throw(&spec, set);
        f.wall.push(t0.elapsed().as_secs_f64());
        if let (Some(a), Some(b)) = (c0, thread_cpu_time()) {
            f.cpu.push(b - a);
        }
        let plan = match res {
            Ok(p) => p,
            Err(e) => {
                let mut msg = e.to_string();
                let chars: Vec<char> = msg.chars().collect();
                if chars.len() > 400 {
                    let head: String = chars[..300].iter().collect();
                    let tail: String = chars[chars.len() - 200..].iter().collect();
                    msg = format!("{head} ... {tail}");
                }
                f.failures.push(format!("#{i}: {msg}"));
                continue;
            }
        };
        f.converged += 1;
        f.qps.push(plan.stats.qp_solves);
        if !plan.notes.is_empty() {
            f.steered += 1;
        }
        if plan.steps() != set.steps {
            f.finer += 1;
        }
        let chord = (spec.exit.translation.vector - spec.entry.translation.vector).norm();
        f.rel_len.push(plan.trajectory_length / chord);
        // the independent check, recomputed from the plan (not the solver's statistics)
        let v = verify_plan(&plan, 50);
        f.worst[0] = f.worst[0].max(v.kinematic);
        f.worst[1] = f.worst[1].max(v.entry.max(v.exit));
        f.worst[2] = f.worst[2].max(v.collision);
        if v.max() <= 1e-6 {
            f.ok += 1;
        } else {
            f.failures
                .push(format!("#{i}: converged but the check failed: {v:?}"));
        }
    }
    Ok(f)
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * q).round() as usize]
}

fn main() -> anyhow::Result<()> {
    let arg = |i: usize| std::env::args().nth(i);
    let count: usize = arg(1).map(|s| s.parse()).transpose()?.unwrap_or(200);
    let seed: u64 = arg(2).map(|s| s.parse()).transpose()?.unwrap_or(7);
    let which = arg(3).unwrap_or_else(|| "all".into());
    let families: Vec<Family> = if which == "all" {
        Family::ALL.to_vec()
    } else {
        vec![Family::from_name(&which).ok_or_else(|| anyhow::anyhow!("unknown family {which}"))?]
    };
    let steps = std::env::var("NP_STEPS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(Settings::default().steps);
    // NP_TRUST: the initial trust region (a knob for speed studies; default the planner's)
    let trust = std::env::var("NP_TRUST")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(Settings::default().trust_initial);
    let set = Settings::builder()
        .steps(steps)
        .trust_initial(trust)
        .build()?;
    println!(
        "random throws: {count} per family (seed {seed}), T = {}, initial trust region {}; CPU = this thread's CPU time",
        set.steps, set.trust_initial
    );
    println!(
        "| family | planned and verified | CPU per throw median / p95 / max (ms) | wall median (ms) | QPs median | finer T | steered γ | TL/chord |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for fam in families {
        let mut f = run(fam, count, seed, &set)?;
        let mut qps: Vec<f64> = f.qps.iter().map(|q| *q as f64).collect();
        println!(
            "| {} | {}/{} ({:.1} %) | {:.1} / {:.1} / {:.0} | {:.1} | {:.0} | {} | {} | {:.3} |",
            fam.name(),
            f.ok,
            f.count,
            100.0 * f.ok as f64 / f.count as f64,
            quantile(&mut f.cpu, 0.5) * 1e3,
            quantile(&mut f.cpu, 0.95) * 1e3,
            quantile(&mut f.cpu, 1.0) * 1e3,
            quantile(&mut f.wall, 0.5) * 1e3,
            quantile(&mut qps, 0.5),
            f.finer,
            f.steered,
            f.rel_len.iter().sum::<f64>() / f.rel_len.len().max(1) as f64,
        );
        if f.converged > f.ok || f.ok < f.count {
            for msg in f.failures.iter().take(5) {
                println!("    {msg}");
            }
        }
        eprintln!(
            "{}: worst kinematic residual {:.1e}, entry/exit excess {:.1e}, d_s - sd {:.1e}",
            fam.name(),
            f.worst[0],
            f.worst[1],
            f.worst[2]
        );
    }
    Ok(())
}

/// CPU time of this thread, s (Linux `/proc/thread-self/schedstat`; `None` elsewhere). The
/// shared machine is often loaded, so wall time alone overstates the cost of a plan.
fn thread_cpu_time() -> Option<f64> {
    let s = std::fs::read_to_string("/proc/thread-self/schedstat").ok()?;
    let ns: f64 = s.split_whitespace().next()?.parse().ok()?;
    Some(ns * 1e-9)
}
