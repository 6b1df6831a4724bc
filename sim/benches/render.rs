//! Time per 1280×960 stereo pair of the renderer (background cached), and the one-off
//! background build.
//!
//! `cargo bench -p mts-sim --bench render -- --warm-up-time 1 --measurement-time 3`

use criterion::{criterion_group, criterion_main, Criterion};
use mts_sim::render::{Renderer, Scene, StereoRig};
use std::hint::black_box;

fn scene() -> Scene {
    Scene::benchmark()
}

fn bench(c: &mut Criterion) {
    let scene = scene();
    let mut r = Renderer::new(StereoRig::report_default()).expect("valid rig");
    let mut frame = r.render(&scene, 0).expect("valid scene");
    let mut seed = 1;
    c.bench_function("render stereo pair 1280x960 (cached background)", |b| {
        b.iter(|| {
            seed += 1;
            r.render_into(black_box(&scene), seed, &mut frame)
                .expect("valid scene");
        })
    });
    let mut quiet = scene.clone();
    quiet.sensor = mts_sim::render::SensorModel::ideal();
    c.bench_function("render stereo pair, no sensor noise", |b| {
        b.iter(|| {
            r.render_into(black_box(&quiet), 0, &mut frame)
                .expect("valid scene")
        })
    });
    c.bench_function("needle visibility (100 samples)", |b| {
        b.iter(|| {
            r.needle_visibility(black_box(&scene), 100)
                .expect("valid scene")
        })
    });
    let mut g = c.benchmark_group("background");
    g.sample_size(10);
    g.bench_function("first frame: background ray cast + render", |b| {
        b.iter(|| {
            let mut r = Renderer::new(StereoRig::report_default()).expect("valid rig");
            r.render(black_box(&scene), 0).expect("valid scene")
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
