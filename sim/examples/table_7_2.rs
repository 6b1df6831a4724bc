//! Reproduces Table 7.2 of the report (SNAP evaluation): stationary (10 trials) and ±30°
//! perturbed (19 trials) needle pick-ups, with and without SNAP, through the simulated world.
//!
//! ```text
//! cargo run --release -p mts-sim --example table_7_2 -- [--seed N] [--repeat K] [--errors P]
//! ```
//! `--repeat K` runs each experiment with K seeds and prints the mean of the standard deviations
//! (the report ran each once). `--errors P` (`none`, `today`, `report`, `2x-report`) runs the
//! pick-ups on a PSM with that error profile's sources (`mts_sim::plant::errors`) instead of
//! the default accuracy/repeatability noise.

use clap::ValueEnum;
use mts_sim::plant::ErrorProfile;
use mts_sim::world::pickup::{run_pickups, PickupConfig, PickupStats, REPORT_TABLE_7_2};

fn main() -> anyhow::Result<()> {
    let mut seed = 1u64;
    let mut repeat = 1usize;
    let mut errors: Option<ErrorProfile> = None;
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seed" => {
                seed = args
                    .next()
                    .ok_or_else(|| anyhow::anyhow!("--seed needs a value"))?
                    .parse()?
            }
            "--repeat" => {
                repeat = args
                    .next()
                    .ok_or_else(|| anyhow::anyhow!("--repeat needs a value"))?
                    .parse()?
            }
            "--errors" => {
                let v = args
                    .next()
                    .ok_or_else(|| anyhow::anyhow!("--errors needs a value"))?;
                errors = Some(
                    ErrorProfile::from_str(&v, true)
                        .map_err(|e| anyhow::anyhow!("--errors: {e}"))?,
                );
            }
            other => anyhow::bail!(
                "unknown argument {other} (use --seed N, --repeat K, --errors PROFILE)"
            ),
        }
    }
    let repeat = repeat.max(1);
    println!("Table 7.2: SNAP evaluation — standard deviation of the held needle pose");
    println!(
        "(sim: true N_T pose, seed {seed}, {repeat} run(s) per row; report: tracker estimate)"
    );
    println!();
    println!(
        "{:<26} {:>6} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}",
        "experiment", "", "x mm", "y mm", "z mm", "yaw°", "pitch°", "roll°"
    );
    println!(
        "{:<26} {:>6} {:>8} {:>8} {:>8} {:>8} {:>8} {:>8}",
        "", "succ.", "", "", "", "", "", ""
    );
    let configs: [fn(bool, u64) -> PickupConfig; 2] =
        [PickupConfig::stationary, PickupConfig::perturbed];
    let mut row = 0;
    for make in configs {
        for snap in [false, true] {
            let mut mean = [0.0; 6];
            let mut succ = 0.0;
            let mut last: Option<PickupStats> = None;
            for r in 0..repeat {
                let mut c = make(snap, seed + r as u64);
                c.errors = errors;
                let (_, s) = run_pickups(&c)?;
                for (m, v) in mean.iter_mut().zip(s.std) {
                    *m += v / repeat as f64;
                }
                succ += s.success_rate / repeat as f64;
                last = Some(s);
            }
            let rep = &REPORT_TABLE_7_2[row];
            let trials = last.map(|s| s.trials).unwrap_or(0);
            println!(
                "{:<26} {:>5.1}% {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3}   sim ({} trials)",
                rep.label,
                100.0 * succ,
                mean[0],
                mean[1],
                mean[2],
                mean[3],
                mean[4],
                mean[5],
                trials
            );
            println!(
                "{:<26} {:>5.1}% {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3} {:>8.3}   report",
                "",
                100.0 * rep.success,
                rep.std[0],
                rep.std[1],
                rep.std[2],
                rep.std[3],
                rep.std[4],
                rep.std[5]
            );
            row += 1;
        }
    }
    println!();
    println!("Axes: x along the needle tangent at N_T, y towards the centre of curvature, z the plane normal;");
    println!("yaw about z (in-plane), pitch about y, roll about x (about the tangent).");
    Ok(())
}
