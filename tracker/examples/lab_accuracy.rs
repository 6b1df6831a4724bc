//! Accuracy of the tracker on the second scene generator ([`needle_tracker::lab_scene`]), which
//! the tracker was not built with: cold start (no prior) and with a prior 2 mm / 3° off, by
//! occlusion level, for rigs without and with lens distortion.
//!
//! `cargo run --release -p needle-tracker --example lab_accuracy -- [N] [FIRST_SEED] [--dump DIR]`
//!
//! Seeds `FIRST_SEED .. FIRST_SEED + N` (default 20 from 0). Each seed draws its own rig, needle
//! (radius, arc fraction, wire), pose, thread and shaft. The tracker is told the needle's size.
//! Prints a markdown table ("pose off": found with the centre more than 3 mm off, counted among
//! the found; "wrong end": the estimate's tip nearer the true suture end, counted among the found
//! that are not pose off, i.e. the end call itself), then how the cold start's image calls of the
//! tip end fare by their stated confidence (its calibration). With `--dump DIR` writes each pair
//! as `DIR/<case>_<seed>_left.png` and `_right.png` to look at.

use mts_hal::{Image, SutureNeedle};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use needle_tracker::lab_scene::{lab_rig, random_lab_scene, render_lab};
use needle_tracker::{Prior, TipSource, TrackError, Tracker, TrackerConfig};
use std::collections::BTreeMap;

fn save(img: &Image, path: &str) {
    use opencv::core::{Mat, Vector};
    use opencv::prelude::*;
    let mut m = Mat::new_rows_cols_with_default(
        img.height as i32,
        img.width as i32,
        opencv::core::CV_8UC3,
        opencv::core::Scalar::all(0.0),
    )
    .expect("mat");
    // RGB → BGR for imwrite
    for (d, s) in m
        .data_bytes_mut()
        .expect("bytes")
        .chunks_exact_mut(3)
        .zip(img.data.chunks_exact(3))
    {
        d[0] = s[2];
        d[1] = s[1];
        d[2] = s[0];
    }
    opencv::imgcodecs::imwrite(path, &m, &Vector::new()).expect("imwrite");
}

fn error_kind(e: &TrackError) -> &'static str {
    match e {
        TrackError::NoNeedle { .. } => "NoNeedle",
        TrackError::Registration { .. } => "Registration",
        TrackError::DegenerateFit { .. } => "DegenerateFit",
        TrackError::TooFewCorrespondences { .. } => "TooFewCorrespondences",
        TrackError::RadiusMismatch { .. } => "RadiusMismatch",
        TrackError::PoorFit { .. } => "PoorFit",
        TrackError::Gated { .. } => "Gated",
        _ => "other",
    }
}

#[derive(Default)]
struct Row {
    n: usize,
    ok: usize,
    tip_mm: Vec<f64>,
    wrong_end: usize,
    unresolved: usize,
    pose_off: usize,
    errors: BTreeMap<&'static str, usize>,
}

fn q(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 * p) as usize).min(v.len() - 1)]
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut pos = Vec::new();
    let mut dump = None;
    let mut it = args.iter();
    while let Some(a) = it.next() {
        if a == "--dump" {
            dump = it.next().cloned();
        } else {
            pos.push(a.clone());
        }
    }
    let n: u64 = pos.first().and_then(|a| a.parse().ok()).unwrap_or(20);
    let first: u64 = pos.get(1).and_then(|a| a.parse().ok()).unwrap_or(0);
    if let Some(d) = &dump {
        std::fs::create_dir_all(d).expect("dump dir");
    }
    let mut rows: BTreeMap<(bool, u32, bool), Row> = BTreeMap::new();
    // cold-start image calls by stated confidence: (lower bound, calls, wrong)
    let mut bins: Vec<(f64, usize, usize)> =
        vec![(0.9, 0, 0), (0.95, 0, 0), (0.99, 0, 0), (0.999, 0, 0)];
    for distorted in [false, true] {
        for occ in [0u32, 30, 60] {
            for seed in first..first + n {
                let cal = lab_rig(seed, distorted);
                let scene = random_lab_scene(&cal, seed, occ as f64 / 100.0);
                let frame = render_lab(&cal, &scene).expect("render");
                if let Some(d) = &dump {
                    let case = format!("{}_{occ}", if distorted { "dist" } else { "plain" });
                    save(&frame.left, &format!("{d}/{case}_{seed}_left.png"));
                    save(&frame.right, &format!("{d}/{case}_{seed}_right.png"));
                }
                let needle: SutureNeedle = scene.needle;
                let truth = scene.needle_in_left;
                let tip_true = (truth * needle.tip_in_needle()).translation.vector;
                let tail_true = (truth * needle.suture_end_in_needle()).translation.vector;
                // the prior: 2 mm and 3° off in a seeded direction
                let mut guess = truth;
                let a = seed as f64 * 2.399;
                guess.translation.vector += Vector3::new(a.cos(), a.sin(), 0.5).normalize() * 2e-3;
                guess.rotation = UnitQuaternion::from_axis_angle(
                    &nalgebra::Unit::new_normalize(Vector3::new(a.sin(), 1.0, a.cos())),
                    3f64.to_radians(),
                ) * guess.rotation;
                let prior = Prior::Needle {
                    needle_in_left: guess,
                    position_sigma: 0.004,
                };
                for with_prior in [false, true] {
                    let row = rows.entry((distorted, occ, with_prior)).or_default();
                    row.n += 1;
                    let mut tr = Tracker::new(cal.clone(), needle, TrackerConfig::default())
                        .expect("tracker");
                    let p = with_prior.then_some(&prior);
                    match tr.update(&frame, p) {
                        Ok(est) => {
                            row.ok += 1;
                            let tip = est.tip_in_left.translation.vector;
                            row.tip_mm.push((tip - tip_true).norm() * 1e3);
                            let centre_err = (est.needle_in_left.translation.vector
                                - truth.translation.vector)
                                .norm();
                            let wrong = (tip - tail_true).norm() < (tip - tip_true).norm();
                            if centre_err > 3e-3 {
                                row.pose_off += 1;
                            } else if est.tip_source == TipSource::Unresolved {
                                row.unresolved += 1;
                            } else if wrong {
                                row.wrong_end += 1;
                            }
                            if !with_prior
                                && centre_err <= 3e-3
                                && est.tip_source == TipSource::Image
                            {
                                if let Some(b) =
                                    bins.iter_mut().rev().find(|b| est.tip_confidence >= b.0)
                                {
                                    b.1 += 1;
                                    b.2 += usize::from(wrong);
                                }
                            }
                        }
                        Err(e) => {
                            *row.errors.entry(error_kind(&e)).or_default() += 1;
                        }
                    }
                }
                let _ = Isometry3::<f64>::identity();
            }
        }
    }
    println!("seeds {first}..{}", first + n);
    println!("| rig | occluded | prior | found | median tip mm | p90 tip mm | pose off | wrong end | unresolved | typed errors |");
    println!("|---|---|---|---|---|---|---|---|---|---|");
    for ((distorted, occ, with_prior), row) in rows.iter_mut() {
        println!(
            "| {} | {occ} % | {} | {}/{} ({:.0} %) | {:.3} | {:.3} | {} | {} | {} | {:?} |",
            if *distorted { "distorted" } else { "plain" },
            if *with_prior { "2 mm / 3°" } else { "none" },
            row.ok,
            row.n,
            100.0 * row.ok as f64 / row.n.max(1) as f64,
            q(&mut row.tip_mm, 0.5),
            q(&mut row.tip_mm, 0.9),
            row.pose_off,
            row.wrong_end,
            row.unresolved,
            row.errors
        );
    }
    println!();
    println!("cold start, tip end called from the image (pose within 3 mm), by stated confidence:");
    println!("| confidence | calls | wrong | right fraction |");
    println!("|---|---|---|---|");
    for (i, (lo, n, w)) in bins.iter().enumerate() {
        let hi = bins.get(i + 1).map_or(1.0, |b| b.0);
        println!(
            "| {lo}–{hi} | {n} | {w} | {:.3} |",
            if *n > 0 {
                1.0 - *w as f64 / *n as f64
            } else {
                f64::NAN
            }
        );
    }
}
