//! Where the time of one 1280×960 stereo pair goes: each stage timed with `Instant` (wall) and
//! the process CPU clock, medians over repeated runs on the crate's synthetic scenes.
//!
//! `cargo bench -p needle-tracker --bench stages [-- RUNS]`
//!
//! Stages: segmentation of both images inside the prior's search region (full resolution) and
//! over the whole frame (reduced, the lost case); affine CPD of the 12 model points to one
//! image's thinned needle points; the whole `Tracker::update` with a prior (segmentation +
//! model-to-image refinement + ends) and without one (adds CPD, correspondences, triangulation
//! and a second, full-resolution segmentation around the CPD estimate).

use mts_hal::SutureNeedle;
use nalgebra::DMatrix;
use needle_tracker::synth::{self, Scene};
use needle_tracker::{Cpd, Prior, SearchRegion, Segmenter, Side, Tracker, TrackerConfig};
use std::hint::black_box;
use std::time::Instant;

/// CPU time of this process (all threads), s.
fn cpu() -> f64 {
    cpu_time::ProcessTime::now().as_duration().as_secs_f64()
}

fn median(v: &mut [f64]) -> f64 {
    v.sort_by(f64::total_cmp);
    v[v.len() / 2]
}

fn time(name: &str, runs: usize, mut f: impl FnMut()) {
    f();
    let (mut wall, mut c) = (Vec::with_capacity(runs), Vec::with_capacity(runs));
    for _ in 0..runs {
        let (t0, c0) = (Instant::now(), cpu());
        f();
        wall.push(t0.elapsed().as_secs_f64() * 1e3);
        c.push((cpu() - c0) * 1e3);
    }
    println!(
        "{name:52} wall {:8.3} ms   cpu {:8.3} ms",
        median(&mut wall),
        median(&mut c)
    );
}

fn main() {
    let runs: usize = std::env::args()
        .skip(1)
        .find_map(|a| a.parse().ok())
        .unwrap_or(40);
    let cal = synth::report_rig();
    let needle = SutureNeedle::default();
    let truth = synth::random_pose(42);
    let frame = synth::render(&cal, &Scene::new(truth, 42)).expect("render");
    let cfg = TrackerConfig::default();
    let mut guess = truth;
    guess.translation.vector.x += 0.002;
    let prior = Prior::Needle {
        needle_in_left: guess,
        position_sigma: 0.004,
    };
    println!("1280×960 stereo pair, medians of {runs} runs");

    // segmentation: a search region around the needle (as the tracker derives from a prior)
    let mut region = SearchRegion {
        u_min: f64::MAX,
        v_min: f64::MAX,
        u_max: f64::MIN,
        v_max: f64::MIN,
    };
    for p in needle.sample(24) {
        if let Some(px) = cal.left.project(&(guess * p)) {
            region.u_min = region.u_min.min(px.x - 100.0);
            region.v_min = region.v_min.min(px.y - 100.0);
            region.u_max = region.u_max.max(px.x + 100.0);
            region.v_max = region.v_max.max(px.y + 100.0);
        }
    }
    let mut seg = [Segmenter::default(), Segmenter::default()];
    time(
        "segment both images, search region (full res)",
        runs,
        || {
            for (s, img) in seg.iter_mut().zip([&frame.left, &frame.right]) {
                black_box(
                    s.segment(img, Side::Left, &cfg.segmentation, Some(&region))
                        .ok(),
                );
            }
        },
    );
    time(
        "segment both images, whole frame (reduced ×2)",
        runs,
        || {
            for (s, img) in seg.iter_mut().zip([&frame.left, &frame.right]) {
                black_box(s.segment(img, Side::Left, &cfg.segmentation, None).ok());
            }
        },
    );

    // CPD alone on the thinned needle points of the left image
    let pts = seg[0]
        .segment(&frame.left, Side::Left, &cfg.segmentation, None)
        .expect("needle")
        .points;
    let x = DMatrix::from_fn(
        pts.len(),
        2,
        |i, k| if k == 0 { pts[i].x } else { pts[i].y },
    );
    let alpha = needle.arc_angle;
    let model = DMatrix::from_fn(12, 2, |i, k| {
        let s = alpha * i as f64 / 11.0;
        if k == 0 {
            s.cos()
        } else {
            s.sin()
        }
    });
    let cpd = Cpd::new(cfg.cpd);
    time(
        &format!("affine CPD 12 -> {} points (one image)", pts.len()),
        runs,
        || {
            black_box(cpd.affine(&x, &model, None, None).ok());
        },
    );

    let mut tracker = Tracker::new(cal.clone(), needle, cfg.clone()).expect("tracker");
    match tracker.update(&frame, Some(&prior)) {
        Ok(e) => println!(
            "  (with a prior: CPD used: {}, pixels {:?})",
            e.quality.cpd_points[0] > 0,
            e.quality.pixels
        ),
        Err(e) => println!("  (with a prior: {e})"),
    }
    time("Tracker::update with a prior (end to end)", runs, || {
        tracker.reset();
        black_box(tracker.update(&frame, Some(&prior)).ok());
    });
    time("Tracker::update without a prior (end to end)", runs, || {
        tracker.reset();
        black_box(tracker.update(&frame, None).ok());
    });
}
