//! Reproduces the three trajectories of the report's Figure 4.2 on one wound:
//!
//! 1. `γ_t = 0` with orthogonal entry and exit (full pose constraints at both ends);
//! 2. orthogonal entry only, `γ_t` decreasing linearly (exit: position only);
//! 3. no pose constraints (entry and exit positions only), `γ_t = 0`.
//!
//! The needle curvature is optimised continuously in every case; nothing about the shapes is
//! imposed beyond those constraints. Prints the trajectory lengths normalised to #1 and the
//! swept needle volume measure, and writes SVG side views.
//!
//! Exits with an error if a plan fails [`verify_plan`] or the ordering TL1 > TL2 > TL3 and the
//! SNV pattern zero / non-zero / zero do not come out (`tests/cli.rs` runs it).
//!
//! `cargo run -p needle-planner --example figure_4_2 -- [out_dir]`

use std::path::PathBuf;

use nalgebra::{Point3, Vector3};
use needle_planner::output::{side_view_svg, SvgPath};
use needle_planner::{
    plan_throw, tip_pose, verify_plan, GammaSchedule, NeedleModel, PoseConstraint, Settings,
    StayOutZone, ThrowSpec,
};

fn main() -> anyhow::Result<()> {
    let out: PathBuf = std::env::args()
        .nth(1)
        .map(PathBuf::from)
        .unwrap_or_else(|| "planner/out".into());
    std::fs::create_dir_all(&out)?;

    // 10 mm bite across a 2 mm wide, 1.5 mm deep wound; 0.3 mm margin
    let chord = 0.010;
    let entry = tip_pose(Point3::origin(), -Vector3::z(), -Vector3::y());
    let exit = tip_pose(Point3::new(chord, 0.0, 0.0), Vector3::z(), -Vector3::y());
    let wound = StayOutZone::aabb(
        Point3::new(0.5 * chord - 0.001, -0.004, -0.0015),
        Point3::new(0.5 * chord + 0.001, 0.004, 0.01),
    )?;
    let pose = PoseConstraint::Pose {
        position_tolerance: 1e-5,
        orientation_tolerance: 1e-3,
    };
    let position = PoseConstraint::Position { tolerance: 1e-5 };
    let base = {
        let mut s = ThrowSpec::new(entry, exit);
        s.zones = vec![wound];
        s.safety_margin = 0.0003;
        s.grip_length = 0.0005;
        s.needle = NeedleModel::Continuous {
            arc_fraction: 0.625,
            min_radius: 0.001,
            max_radius: 0.05,
        };
        s
    };
    let cases: [(&str, PoseConstraint, PoseConstraint, GammaSchedule, f64); 3] = [
        (
            "#1 gamma=0, orthogonal entry+exit",
            pose,
            pose,
            GammaSchedule::Zero,
            0.1,
        ),
        (
            "#2 orthogonal entry, decreasing gamma",
            pose,
            position,
            GammaSchedule::Linear {
                initial: 4.0 / chord,
            },
            0.1,
        ),
        (
            "#3 no pose constraints",
            position,
            position,
            GammaSchedule::Zero,
            0.0,
        ),
    ];
    let colours = ["#1f77b4", "#d62728", "#2ca02c"];
    let mut plans = Vec::new();
    for (name, ec, xc, gamma, w_entry) in cases.iter().cloned() {
        let mut spec = base.clone();
        spec.entry_constraint = ec;
        spec.exit_constraint = xc;
        spec.gamma = gamma;
        let settings = Settings::builder().weight_entry(w_entry).build()?;
        let plan = plan_throw(&spec, &settings)?;
        plans.push((name, plan));
    }
    let tl1 = plans[0].1.trajectory_length;
    println!(
        "{:<40} {:>8} {:>8} {:>9} {:>9} {:>8} {:>6} {:>5} {:>8}",
        "trajectory", "TL mm", "TL/TL1", "SNV", "SNV/TL1", "r mm", "depth", "QPs", "ms"
    );
    let mut paths = Vec::new();
    for (i, (name, p)) in plans.iter().enumerate() {
        let depth = p.poses.iter().map(|x| -x.translation.z).fold(0.0, f64::max);
        println!(
            "{:<40} {:>8.3} {:>8.3} {:>9.5} {:>9.4} {:>8.3} {:>6.2} {:>5} {:>8.1}",
            name,
            p.trajectory_length * 1e3,
            p.trajectory_length / tl1,
            p.swept_volume * 1e3,
            p.swept_volume / tl1,
            p.needle.radius * 1e3,
            depth * 1e3,
            p.stats.qp_solves,
            p.stats.solve_time * 1e3
        );
        let path = SvgPath::of_plan(name, colours[i], p);
        let svg = side_view_svg(
            name,
            &Point3::origin(),
            &Vector3::x(),
            &Vector3::z(),
            std::slice::from_ref(&path),
            &p.spec.zones,
        );
        std::fs::write(out.join(format!("figure-4-2-{}.svg", i + 1)), svg)?;
        paths.push(path);
    }
    let svg = side_view_svg(
        "Figure 4.2: three SPP trajectories",
        &Point3::origin(),
        &Vector3::x(),
        &Vector3::z(),
        &paths,
        &plans[0].1.spec.zones,
    );
    std::fs::write(out.join("figure-4-2.svg"), svg)?;
    println!(
        "(report: TL/TL1 = 1, 0.72, 0.70; SNV 0, 0.242, 0)  SVGs in {}",
        out.display()
    );
    let tl: Vec<f64> = plans.iter().map(|(_, p)| p.trajectory_length).collect();
    let ordering = tl[0] > tl[1] && tl[1] > tl[2];
    let snv = plans[0].1.swept_volume == 0.0
        && plans[1].1.swept_volume > 0.0
        && plans[2].1.swept_volume == 0.0;
    println!("ordering TL1 > TL2 > TL3: {ordering}; SNV zero/non-zero/zero: {snv}");
    // every plan satisfies its constraints on a dense resampling, checked apart from the solver
    for (name, p) in &plans {
        let v = verify_plan(p, 50);
        anyhow::ensure!(v.max() <= 1e-6, "{name}: violations {v:?}");
    }
    anyhow::ensure!(ordering && snv, "the Figure 4.2 pattern did not come out");
    Ok(())
}
