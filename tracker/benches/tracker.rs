//! Tracker benchmarks: one 1280×960 stereo pair end to end (with and without a prior), the
//! segmentation of one image, and the affine CPD fit alone.
//!
//! `cargo bench -p needle-tracker --bench tracker -- --warm-up-time 1 --measurement-time 3`

use criterion::{criterion_group, criterion_main, Criterion};
use mts_hal::SutureNeedle;
use nalgebra::DMatrix;
use needle_tracker::synth::{self, Scene};
use needle_tracker::{Cpd, Prior, Tracker, TrackerConfig};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let cal = synth::report_rig();
    let needle = SutureNeedle::default();
    let truth = synth::random_pose(42);
    let frame = synth::render(&cal, &Scene::new(truth, 42)).expect("render");
    let mut guess = truth;
    guess.translation.vector.x += 0.002;
    let prior = Prior::Needle {
        needle_in_left: guess,
        position_sigma: 0.004,
    };
    let mut tracker = Tracker::new(cal.clone(), needle, TrackerConfig::default()).expect("tracker");
    c.bench_function("stereo pair 1280x960, prior", |b| {
        b.iter(|| {
            tracker.reset();
            black_box(tracker.update(black_box(&frame), Some(&prior)).ok())
        })
    });
    c.bench_function("stereo pair 1280x960, no prior", |b| {
        b.iter(|| {
            tracker.reset();
            black_box(tracker.update(black_box(&frame), None).ok())
        })
    });

    // CPD alone: 12 model points to 320 arc points with 20 % outliers
    let alpha = needle.arc_angle;
    let model = DMatrix::from_fn(12, 2, |i, k| {
        let s = alpha * i as f64 / 11.0;
        if k == 0 {
            s.cos()
        } else {
            s.sin()
        }
    });
    let mut state = 1u64;
    let mut rnd = move || {
        state = state
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        (state >> 11) as f64 / (1u64 << 53) as f64
    };
    let n_in = 256;
    let n_out = 64;
    let x = DMatrix::from_fn(n_in + n_out, 2, |_, _| 0.0);
    let mut x = x;
    for i in 0..n_in {
        let s = alpha * i as f64 / (n_in - 1) as f64;
        x[(i, 0)] = 600.0 + 110.0 * s.cos() + 30.0 * s.sin() + rnd() * 3.0;
        x[(i, 1)] = 450.0 - 20.0 * s.cos() + 70.0 * s.sin() + rnd() * 3.0;
    }
    for i in n_in..n_in + n_out {
        x[(i, 0)] = 450.0 + rnd() * 300.0;
        x[(i, 1)] = 350.0 + rnd() * 200.0;
    }
    let cpd = Cpd::new(TrackerConfig::default().cpd);
    c.bench_function("affine CPD 12 -> 320 points", |b| {
        b.iter(|| black_box(cpd.affine(black_box(&x), &model, None, None).ok()))
    });
}

criterion_group!(benches, bench);
criterion_main!(benches);
