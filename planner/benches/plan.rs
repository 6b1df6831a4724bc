//! Planner benches: one throw with T = 20 and the wound pieces around it (fixed needle, the
//! case of every throw after the first), the same with the catalogue choice, and a re-plan.
//!
//! Each bench runs twice: `wall/…` measures wall time (criterion's default) and `cpu/…` the
//! CPU time of the benchmarking thread (Linux `/proc/thread-self/schedstat`), which is the
//! figure to compare on the shared, often loaded machine.
//!
//! `cargo bench -p needle-planner --bench plan -- --warm-up-time 1 --measurement-time 3`

use criterion::measurement::{Measurement, ValueFormatter, WallTime};
use criterion::{criterion_group, criterion_main, Criterion, Throughput};
use nalgebra::Vector6;
use needle_planner::lie::se3_exp;
use needle_planner::{plan_throw, replan_from, throw_specs, NeedleModel, Settings, WoundSpec};

fn wound() -> WoundSpec {
    WoundSpec::from_json(include_str!("../examples/wound.json")).expect("example wound")
}

fn benches<M: Measurement>(c: &mut Criterion<M>, group: &str) {
    let set = Settings::default();
    let specs = throw_specs(&wound()).expect("throws");
    let cat_spec = specs[1].clone();
    let first = plan_throw(&cat_spec, &set).expect("plan");
    let mut fixed = cat_spec.clone();
    fixed.needle = NeedleModel::Fixed(first.needle);
    let zones = fixed.zones.len();
    let p = plan_throw(&fixed, &set).expect("fixed plan");
    eprintln!(
        "throw: T = {}, {zones} stay-out zones, needle {:.0} mm, {} SCP iterations, {} QPs, \
         {} solver set-ups",
        set.steps,
        first.needle.length() * 1e3,
        p.stats.iterations,
        p.stats.qp_solves,
        p.stats.solver_setups
    );
    let mut g = c.benchmark_group(group);
    g.bench_function(format!("plan_throw fixed needle T=20 zones={zones}"), |b| {
        b.iter(|| plan_throw(&fixed, &set).expect("plan"))
    });
    g.bench_function("plan_throw catalogue choice T=20", |b| {
        b.iter(|| plan_throw(&cat_spec, &set).expect("plan"))
    });
    let measured = p.poses[5] * se3_exp(&Vector6::new(0.0, -1e-4, 1e-4, 0.0, 0.005, 0.01));
    g.bench_function("replan_from step 5 (T=15 left)", |b| {
        b.iter(|| replan_from(&p, 5, &measured, &set).expect("replan"))
    });
    g.finish();
}

fn wall(c: &mut Criterion<WallTime>) {
    benches(c, "wall");
}

fn cpu(c: &mut Criterion<CpuTime>) {
    benches(c, "cpu");
}

/// CPU time of the current thread, s (0 where `/proc/thread-self/schedstat` is missing).
fn thread_cpu_seconds() -> f64 {
    std::fs::read_to_string("/proc/thread-self/schedstat")
        .ok()
        .and_then(|s| s.split_whitespace().next()?.parse::<f64>().ok())
        .map_or(0.0, |ns| ns * 1e-9)
}

/// Criterion measurement: CPU time of the benchmarking thread, in seconds.
struct CpuTime;

impl Measurement for CpuTime {
    type Intermediate = f64;
    type Value = f64;
    fn start(&self) -> f64 {
        thread_cpu_seconds()
    }
    fn end(&self, start: f64) -> f64 {
        thread_cpu_seconds() - start
    }
    fn add(&self, a: &f64, b: &f64) -> f64 {
        a + b
    }
    fn zero(&self) -> f64 {
        0.0
    }
    fn to_f64(&self, v: &f64) -> f64 {
        // criterion's statistics are in nanoseconds for time-like measurements
        v * 1e9
    }
    fn formatter(&self) -> &dyn ValueFormatter {
        &CpuFormatter
    }
}

/// Formats nanoseconds of CPU time as criterion does wall time.
struct CpuFormatter;

impl ValueFormatter for CpuFormatter {
    fn scale_values(&self, typical: f64, values: &mut [f64]) -> &'static str {
        let (factor, unit) = if typical < 1e3 {
            (1.0, "ns cpu")
        } else if typical < 1e6 {
            (1e-3, "µs cpu")
        } else if typical < 1e9 {
            (1e-6, "ms cpu")
        } else {
            (1e-9, "s cpu")
        };
        for v in values {
            *v *= factor;
        }
        unit
    }
    fn scale_throughputs(
        &self,
        _typical: f64,
        _t: &Throughput,
        values: &mut [f64],
    ) -> &'static str {
        for v in values {
            *v = 0.0;
        }
        "(no throughput)"
    }
    fn scale_for_machines(&self, _values: &mut [f64]) -> &'static str {
        "ns"
    }
}

criterion_group! {
    name = planner_wall;
    config = Criterion::default().sample_size(20);
    targets = wall
}
criterion_group! {
    name = planner_cpu;
    config = Criterion::default().sample_size(20).with_measurement(CpuTime);
    targets = cpu
}
criterion_main!(planner_wall, planner_cpu);
