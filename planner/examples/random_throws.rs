//! Random-throw benchmark: ≥ 200 seeded random feasible throws (random wound curvature, depth,
//! width, bite and entry-pose perturbation), each planned by the SCP solver and then checked
//! independently of the solver's statistics: kinematic residual recomputed from the poses and
//! controls, entry/exit inside their ε-boxes, and `sd ≥ d_s` on arcs resampled 50× per step.
//!
//! `cargo run --release -p needle-planner --example random_throws -- [count] [seed]`

use std::time::Instant;

use nalgebra::{UnitQuaternion, Vector3};
use needle_planner::{
    plan_throw, throw_specs, verify_plan, NeedleModel, PoseSpec, Settings, WoundSpec,
};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn main() -> anyhow::Result<()> {
    let count: usize = std::env::args()
        .nth(1)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(200);
    let seed: u64 = std::env::args()
        .nth(2)
        .map(|s| s.parse())
        .transpose()?
        .unwrap_or(7);
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    // settings may be overridden for experiments: NP_PENALTY, NP_ACCEPT, NP_TRUST, NP_STEPS
    let env = |k: &str, d: f64| {
        std::env::var(k)
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(d)
    };
    let d = Settings::default();
    let set = Settings::builder()
        .penalty_initial(env("NP_PENALTY", d.penalty_initial))
        .accept_ratio(env("NP_ACCEPT", d.accept_ratio))
        .trust_initial(env("NP_TRUST", d.trust_initial))
        .steps(env("NP_STEPS", d.steps as f64) as usize)
        .trust_expand(env("NP_EXPAND", d.trust_expand))
        .trust_shrink(env("NP_SHRINK", d.trust_shrink))
        .min_improvement(env("NP_MINIMP", d.min_improvement))
        .build()?;
    let mut times = Vec::new();
    let mut cpu = Vec::new();
    let mut rel_len = Vec::new();
    let mut setups = Vec::new();
    let mut qp_share = Vec::new();
    let (mut ok, mut converged) = (0usize, 0usize);
    let (mut worst_kin, mut worst_ball, mut worst_sd) = (0.0f64, 0.0f64, 0.0f64);
    let mut zones_total = 0usize;
    let mut qps = Vec::new();
    let mut failures = Vec::new();
    for i in 0..count {
        let bite: f64 = rng.random_range(0.008..0.016);
        let depth = bite * rng.random_range(0.12..0.3);
        let width = bite * rng.random_range(0.1..0.25);
        // wound curvature: a 3-point spline bending sideways by up to ±30 % of its length
        let len = 0.012;
        let bend = len * rng.random_range(-0.3..0.3);
        let spline = vec![
            [0.0, -0.5 * len, 0.0],
            [bend, 0.0, 0.0],
            [0.0, 0.5 * len, 0.0],
        ];
        // entry pose perturbation: tilt up to 0.15 rad, position ±0.3 mm
        let tilt = UnitQuaternion::from_scaled_axis(Vector3::new(
            rng.random_range(-0.15..0.15),
            rng.random_range(-0.15..0.15),
            0.0,
        ));
        let down = tilt * -Vector3::z();
        let n = tilt * -Vector3::y();
        let dx = rng.random_range(-3e-4..3e-4);
        let wound = WoundSpec {
            spline,
            depth,
            width,
            pitch: len,
            entry: PoseSpec {
                position: [bend - 0.5 * bite + dx, 0.0, 0.0],
                tangent: down.into(),
                plane_normal: n.into(),
            },
            exit: PoseSpec {
                position: [bend + 0.5 * bite, 0.0, 0.0],
                tangent: [0.0, 0.0, 1.0],
                plane_normal: [0.0, -1.0, 0.0],
            },
            surface_normal: [0.0, 0.0, 1.0],
            grip_length: 0.002,
            safety_margin: 0.0003,
            gamma0: None,
            catalogue: None,
            orthogonal_exit: false,
            free_entry_angle: false,
            previous_throw_obstacle: false,
        };
        let mut spec = throw_specs(&wound)?.remove(0);
        spec.needle = NeedleModel::Continuous {
            arc_fraction: 0.5,
            min_radius: 0.002,
            max_radius: 0.05,
        };
        zones_total += spec.zones.len();
        let (t0, c0) = (Instant::now(), thread_cpu_time());
        let res = plan_throw(&spec, &set);
        times.push(t0.elapsed().as_secs_f64());
        if let (Some(a), Some(b)) = (c0, thread_cpu_time()) {
            cpu.push(b - a);
        }
        let plan = match res {
            Ok(p) => p,
            Err(e) => {
                failures.push(format!("#{i}: {e}"));
                continue;
            }
        };
        converged += 1;
        qps.push(plan.stats.qp_solves);
        setups.push(plan.stats.solver_setups);
        qp_share.push(plan.stats.qp_time / plan.stats.solve_time.max(1e-12));
        let chord = (spec.exit.translation.vector - spec.entry.translation.vector).norm();
        rel_len.push(plan.trajectory_length / chord);
        // independent checks, recomputed from the plan (not the solver's statistics)
        let v = verify_plan(&plan, 50);
        let (kin, b, sd_v) = (v.kinematic, v.entry.max(v.exit), v.collision);
        worst_kin = worst_kin.max(kin);
        worst_ball = worst_ball.max(b);
        worst_sd = worst_sd.max(sd_v);
        if v.max() <= 1e-6 {
            ok += 1;
        } else {
            failures.push(format!(
                "#{i}: converged but check failed: kin {kin:.2e} ball {b:.2e} sd {sd_v:.2e}"
            ));
        }
    }
    times.sort_by(f64::total_cmp);
    let q = |f: f64| times[((times.len() - 1) as f64 * f).round() as usize] * 1e3;
    println!(
        "random throws: {count} (seed {seed}), T = {}, mean zones per throw {:.1}",
        set.steps,
        zones_total as f64 / count as f64
    );
    println!(
        "converged {converged}/{count}; converged and verified {ok}/{count} ({:.1} %)",
        100.0 * ok as f64 / count as f64
    );
    qps.sort();
    if !qps.is_empty() {
        println!(
            "QP solves per throw: median {}, max {}",
            qps[qps.len() / 2],
            qps[qps.len() - 1]
        );
    }
    println!(
        "time per throw: median {:.1} ms, p95 {:.1} ms, max {:.1} ms",
        q(0.5),
        q(0.95),
        q(1.0)
    );
    setups.sort();
    if !setups.is_empty() {
        println!(
            "clarabel set-ups per throw: median {} (the other solves update in place); \
             share of plan wall time inside clarabel's solve: mean {:.0} %",
            setups[setups.len() / 2],
            100.0 * qp_share.iter().sum::<f64>() / qp_share.len() as f64
        );
    }
    if !rel_len.is_empty() {
        println!(
            "mean trajectory length / chord {:.5} (optimality check across settings)",
            rel_len.iter().sum::<f64>() / rel_len.len() as f64
        );
    }
    if cpu.len() == times.len() {
        cpu.sort_by(f64::total_cmp);
        let c = |f: f64| cpu[((cpu.len() - 1) as f64 * f).round() as usize] * 1e3;
        println!(
            "CPU time per throw: median {:.1} ms, p95 {:.1} ms, max {:.1} ms, mean {:.1} ms",
            c(0.5),
            c(0.95),
            c(1.0),
            cpu.iter().sum::<f64>() / cpu.len() as f64 * 1e3
        );
    }
    println!("worst kinematic residual {worst_kin:.2e} (m/rad), worst entry/exit excess {worst_ball:.2e}, worst d_s - sd {worst_sd:.2e} m");
    for f in failures.iter().take(10) {
        println!("  {f}");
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
