//! Planner benches: one throw with T = 20 and the 4 wound pieces around it (fixed needle, the
//! case of every throw after the first), the same with the catalogue choice, and a re-plan.
//!
//! `cargo bench -p needle-planner --bench plan -- --warm-up-time 1 --measurement-time 3`

use criterion::{criterion_group, criterion_main, Criterion};
use nalgebra::Vector6;
use needle_planner::lie::se3_exp;
use needle_planner::{plan_throw, replan_from, throw_specs, NeedleModel, Settings, WoundSpec};

fn wound() -> WoundSpec {
    serde_json::from_str(include_str!("../examples/wound.json")).expect("example wound")
}

fn benches(c: &mut Criterion) {
    let set = Settings::default();
    let specs = throw_specs(&wound()).expect("throws");
    let cat_spec = specs[1].clone();
    let first = plan_throw(&cat_spec, &set).expect("plan");
    let mut fixed = cat_spec.clone();
    fixed.needle = NeedleModel::Fixed(first.needle);
    let zones = fixed.zones.len();
    let p = plan_throw(&fixed, &set).expect("fixed plan");
    eprintln!(
        "throw: T = {}, {zones} stay-out zones, needle {:.0} mm, {} SCP iterations, {} QPs",
        set.steps,
        first.needle.length() * 1e3,
        p.stats.iterations,
        p.stats.qp_solves
    );
    c.bench_function(
        &format!("plan_throw fixed needle T=20 zones={zones}"),
        |b| b.iter(|| plan_throw(&fixed, &set).expect("plan")),
    );
    c.bench_function("plan_throw catalogue choice T=20", |b| {
        b.iter(|| plan_throw(&cat_spec, &set).expect("plan"))
    });
    let measured = p.poses[5] * se3_exp(&Vector6::new(0.0, -1e-4, 1e-4, 0.0, 0.005, 0.01));
    c.bench_function("replan_from step 5 (T=15 left)", |b| {
        b.iter(|| replan_from(&p, 5, &measured, &set).expect("replan"))
    });
}

criterion_group! {
    name = planner;
    config = Criterion::default().sample_size(20);
    targets = benches
}
criterion_main!(planner);
