//! The lab's set-up over seeds, against the world's truth: the stereo calibration's residuals,
//! the camera-to-robot registration's true error at the workspace centre, the clicked wound's
//! error, and how far the estimated calibration bends the workspace beyond a rigid transform.
//! `cargo run --release -p mts-sim --example lab_setup -- [FIRST_SEED] [COUNT] [random]
//! [clicks]`: with `random`, seed `s` sets up the generator's random scenario `s` (`mts-sim
//! scenario --random s`) instead of the main job's; with `clicks`, the wound's line is the
//! smoothed clicks, not traced in the images (`mts-sim run --no-wound-trace`). The wound columns:
//! the largest error of the line as the task has it (the estimated calibration's rigid offset
//! included), then without that offset across the wound and at its ends, mm.

use mts_sim::run::{audit_trial, ArmBackend, RunOptions};
use mts_sim::scenario::{random::random_scenario, Scenario};

fn main() {
    let mut args = std::env::args().skip(1);
    let first: u64 = args.next().and_then(|s| s.parse().ok()).unwrap_or(1);
    let count: usize = args.next().and_then(|s| s.parse().ok()).unwrap_or(5);
    let rest: Vec<String> = args.collect();
    let random = rest.iter().any(|a| a == "random");
    let trace = !rest.iter().any(|a| a == "clicks");
    println!("seed  calib rms L/R/stereo px  reg rms R/L mm  reg error R/L mm, deg  wound mm (task: across, ends)  normal deg (σ, samples)  calib residual rms/max mm");
    for k in 0..count {
        let seed = first + k as u64;
        let opts = RunOptions {
            arms: ArmBackend::Kinematic,
            seed,
            scenarios: vec![if random {
                random_scenario(seed)
            } else {
                Scenario::default()
            }],
            wound_trace: trace,
            ..RunOptions::default()
        };
        match audit_trial(&opts, 0) {
            Ok((_, r)) => println!(
                "{:4}  {:.3}/{:.3}/{:.3}  {:.3}/{:.3}  {:.2}, {:.2} / {:.2}, {:.2}  {:.2} ({:.2}, {:.2})  {:.2} ({:.2}, {}{})  {:.3}/{:.3}",
                opts.seed,
                r.calibration_rms_px[0],
                r.calibration_rms_px[1],
                r.calibration_rms_px[2],
                r.registration_rms[0] * 1e3,
                r.registration_rms[1] * 1e3,
                r.registration_error_mm_deg[0][0],
                r.registration_error_mm_deg[0][1],
                r.registration_error_mm_deg[1][0],
                r.registration_error_mm_deg[1][1],
                r.wound_error_mm,
                r.wound_error_task_mm[0],
                r.wound_error_task_mm[1],
                r.surface_normal_error_deg,
                r.surface_sigma_deg_mm[0],
                r.surface_samples,
                r.surface_fallback
                    .as_deref()
                    .map(|f| format!(", kept the clicks' plane: {f}"))
                    .unwrap_or_default(),
                r.calibration_residual_mm[0],
                r.calibration_residual_mm[1]
            ),
            Err(e) => println!("{:4}  set-up failed: {e}", opts.seed),
        }
    }
}
