//! Time per 1280×960 stereo pair of the renderer (background cached), and the one-off
//! background build.
//!
//! `cargo bench -p mts-sim --bench render -- --warm-up-time 1 --measurement-time 3`

use criterion::{criterion_group, criterion_main, Criterion};
use mts_hal::SutureNeedle;
use mts_sim::render::{NeedleInstance, Renderer, Scene, StereoRig, ToolShape};
use nalgebra::{Isometry3, Point3, Vector3};
use std::hint::black_box;

fn scene() -> Scene {
    let mut scene = Scene::default();
    let pose = Isometry3::new(Vector3::new(0.0, 0.0, 0.03), Vector3::new(0.9, 0.2, 0.3));
    let needle = NeedleInstance::new(SutureNeedle::default(), pose);
    let ns = needle.point_in_world(0.0);
    scene.thread.points_in_world = vec![
        ns,
        Point3::new(-0.02, 0.0, 0.0102),
        Point3::new(-0.04, -0.01, 0.0102),
    ];
    let jaw = Isometry3::new(ns.coords, Vector3::new(2.3, 0.4, 0.0));
    scene
        .tools
        .extend(ToolShape::needle_driver(&jaw, 0.0, 0.25));
    let jaw2 = Isometry3::new(
        Vector3::new(-0.03, 0.01, 0.03),
        Vector3::new(-2.2, 0.3, 0.0),
    );
    scene
        .tools
        .extend(ToolShape::needle_driver(&jaw2, 0.5, 0.25));
    scene.needle = Some(needle);
    scene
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
