//! Accuracy of the tracker on the crate's own synthetic scenes (not the project renderer).
//!
//! `cargo run --release -p needle-tracker --example synth_accuracy -- [N]`
use mts_hal::SutureNeedle;
use needle_tracker::synth::{self, Occlusion, Scene};
use needle_tracker::{Prior, Tracker, TrackerConfig};

fn main() {
    let n: u64 = std::env::args()
        .nth(1)
        .and_then(|a| a.parse().ok())
        .unwrap_or(20);
    let cal = synth::report_rig();
    let needle = SutureNeedle::default();
    for (name, occ) in [
        ("none", Occlusion::None),
        ("tip 30%", Occlusion::TipInTissue { fraction: 0.3 }),
        ("shaft 30%", Occlusion::Shaft { fraction: 0.3 }),
        ("tip 60%", Occlusion::TipInTissue { fraction: 0.6 }),
    ] {
        for use_prior in [true, false] {
            let mut pos = Vec::new();
            let mut ang = Vec::new();
            let mut fails = 0;
            let mut t_total = 0.0;
            for i in 0..n {
                let truth = synth::random_pose(i);
                let mut scene = Scene::new(truth, i);
                scene.occlusion = occ;
                let frame = synth::render(&cal, &scene).expect("render");
                let mut tr =
                    Tracker::new(cal.clone(), needle, TrackerConfig::default()).expect("tracker");
                let mut guess = truth;
                guess.translation.vector.x += 0.002;
                guess.rotation =
                    nalgebra::UnitQuaternion::from_euler_angles(0.05, -0.05, 0.1) * guess.rotation;
                let prior = Prior::Needle {
                    needle_in_left: guess,
                    position_sigma: 0.004,
                };
                let t0 = std::time::Instant::now();
                let r = tr.update(&frame, if use_prior { Some(&prior) } else { None });
                t_total += t0.elapsed().as_secs_f64();
                match r {
                    Ok(est) => {
                        let tt = truth * needle.tip_in_needle();
                        pos.push(
                            (est.tip_in_left.translation.vector - tt.translation.vector).norm()
                                * 1e3,
                        );
                        ang.push(est.tip_in_left.rotation.angle_to(&tt.rotation).to_degrees());
                    }
                    Err(e) => {
                        fails += 1;
                        if n <= 30 {
                            eprintln!("  {name} seed {i}: {e}");
                        }
                    }
                }
            }
            pos.sort_by(f64::total_cmp);
            ang.sort_by(f64::total_cmp);
            let med = |v: &Vec<f64>| {
                if v.is_empty() {
                    f64::NAN
                } else {
                    v[v.len() / 2]
                }
            };
            let p90 = |v: &Vec<f64>| {
                if v.is_empty() {
                    f64::NAN
                } else {
                    v[(v.len() * 9) / 10]
                }
            };
            println!(
                "{name:10} prior={use_prior:5}: ok {}/{n} ({fails} typed errors) tip pos median {:.3} mm p90 {:.3}; angle median {:.2}° p90 {:.2}°; {:.1} ms/frame",
                pos.len(), med(&pos), p90(&pos), med(&ang), p90(&ang), t_total / n as f64 * 1e3
            );
        }
    }
}
