//! The cold start (no prior, no track) on the second scene generator's pairs
//! ([`needle_tracker::lab_scene`], 1024 × 768): the needle's size given, at 0, 30 and 60 %
//! occlusion and with lens distortion; and the size chosen from the catalogue
//! ([`needle_tracker::choose_needle`], nine candidates).
//!
//! `cargo bench -p needle-tracker --bench cold_start -- --warm-up-time 1 --measurement-time 5`

use criterion::{criterion_group, criterion_main, Criterion};
use needle_tracker::lab_scene::{lab_rig, random_lab_scene, render_lab};
use needle_tracker::{choose_needle, common_needles, Tracker, TrackerConfig};
use std::hint::black_box;

fn bench(c: &mut Criterion) {
    let mut g = c.benchmark_group("cold start");
    g.sample_size(20);
    for (distorted, occ) in [(false, 0.0), (false, 0.3), (false, 0.6), (true, 0.3)] {
        let seed = 730;
        let cal = lab_rig(seed, distorted);
        let scene = random_lab_scene(&cal, seed, occ);
        let frame = render_lab(&cal, &scene).expect("render");
        let mut tr = Tracker::new(cal, scene.needle, TrackerConfig::default()).expect("tracker");
        let name = format!(
            "size given, {} rig, {:.0} % occluded",
            if distorted { "distorted" } else { "plain" },
            occ * 100.0
        );
        g.bench_function(name, |b| {
            b.iter(|| {
                tr.reset();
                black_box(tr.update(black_box(&frame), None).ok())
            })
        });
    }
    let cal = lab_rig(731, false);
    let catalogue = common_needles();
    let mut scene = random_lab_scene(&cal, 731, 0.0);
    scene.needle = catalogue[2].needle;
    let frame = render_lab(&cal, &scene).expect("render");
    let needles: Vec<_> = catalogue.iter().map(|c| c.needle).collect();
    let config = TrackerConfig::default();
    g.bench_function("size from the catalogue (9 needles), plain rig, 0 %", |b| {
        b.iter(|| black_box(choose_needle(&cal, black_box(&frame), &needles, &config).ok()))
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
