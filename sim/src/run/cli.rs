//! `mts-sim run`: the command line of the main job.

use super::trial::{
    run_trials_observed, ArmBackend, PerceptionBackend, PlannerBackend, RunOptions, TrialProgress,
};
use std::path::PathBuf;

/// Options of `mts-sim run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Seed of the first trial (trial k uses seed + k).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Number of trials (Monte Carlo).
    #[arg(long, default_value_t = 1)]
    pub trials: usize,
    /// Wound translations along its axis in mm, cycled over trials (the report varied −3..6).
    #[arg(
        long,
        value_delimiter = ',',
        default_value = "0",
        allow_hyphen_values = true
    )]
    pub translation_mm: Vec<f64>,
    /// Flat needle drivers instead of SNAP jaws.
    #[arg(long)]
    pub no_snap: bool,
    /// Kinematic error of each arm, 1σ per axis: "MM,DEG".
    #[arg(long, default_value = "1,1")]
    pub kinematic_error: String,
    /// Camera-to-robot registration error, 1σ per axis: "MM,DEG".
    #[arg(long, default_value = "1,1")]
    pub registration_error: String,
    /// Robot top speed, mm/s (the report: 30).
    #[arg(long, default_value_t = 30.0)]
    pub speed_mm_s: f64,
    /// Suture pitch, mm.
    #[arg(long, default_value_t = 3.0)]
    pub pitch_mm: f64,
    /// Arms: `driver` = two PSMs through the dVRK driver over UDP to simulated QLA boards with
    /// PSM physics (the real stack); `kinematic` = ideal arms (fast, for planner/FSM studies).
    #[arg(long, value_enum, default_value_t = ArmBackend::Driver)]
    pub arms: ArmBackend,
    /// Run on the wall clock in real time instead of lockstep (driver arms only): the IO loop
    /// at 1.5 kHz, the task at its control period, the simulated boards on the wall clock.
    #[arg(long)]
    pub real_time: bool,
    /// Perception.
    #[arg(long, value_enum, default_value_t = PerceptionBackend::Tracker)]
    pub perception: PerceptionBackend,
    /// Planner.
    #[arg(long, value_enum, default_value_t = PlannerBackend::Scp)]
    pub planner: PlannerBackend,
    /// Free-space hand-offs before the first throw that measure the left arm's error (0: none;
    /// the camera sees the needle, not the jaws, so the left arm is unobserved until it holds
    /// the needle). Default: 1 with SNAP jaws, 0 with flat jaws (a flat grasp off by the left
    /// arm's unknown error drops the needle in free space).
    #[arg(long)]
    pub calibration_rounds: Option<u32>,
    /// Random walk per estimate of the arm errors in the state machine's belief, 1σ per axis:
    /// "MM,DEG" (default by arms: 0.02,0.05 ideal, 0.05,0.3 driver).
    #[arg(long)]
    pub belief_drift: Option<String>,
    /// Worker threads (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// IO file of a driver arm (sawRobotIO1394 JSON v6 or XML v4/v5), matched to PSM1/PSM2 by the
    /// robot name in it (repeatable); default: the repo's copies of the real PSM1 s/n 28007 and
    /// PSM2 s/n 27374 files. The simulated boards and the driver both use it.
    #[arg(long = "io-config")]
    pub io_configs: Vec<PathBuf>,
    /// Output folder for report.txt, report.json, paths.svg.
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
}

fn pair(field: &str, s: &str) -> anyhow::Result<(f64, f64)> {
    let v: Vec<&str> = s.split(',').collect();
    let parse = |x: &str| -> anyhow::Result<f64> {
        let f: f64 = x
            .trim()
            .parse()
            .map_err(|_| anyhow::anyhow!("--{field}: {x:?} is not a number"))?;
        anyhow::ensure!(
            f.is_finite() && f >= 0.0,
            "--{field}: {f} must be finite and ≥ 0"
        );
        Ok(f)
    };
    anyhow::ensure!(v.len() == 2, "--{field} takes \"MM,DEG\", got {s:?}");
    Ok((parse(v[0])?, parse(v[1])?))
}

/// Runs the main job and prints the table.
///
/// # Errors
/// Bad options, or a trial that could not be set up.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let (km, kd) = pair("kinematic-error", &args.kinematic_error)?;
    let (rm, rd) = pair("registration-error", &args.registration_error)?;
    let belief_drift = match &args.belief_drift {
        Some(v) => {
            let (m, d) = pair("belief-drift", v)?;
            Some((m * 1e-3, d.to_radians()))
        }
        None => None,
    };
    anyhow::ensure!(args.trials > 0, "--trials must be at least 1");
    anyhow::ensure!(
        args.speed_mm_s.is_finite() && args.speed_mm_s > 0.0,
        "--speed-mm-s must be positive"
    );
    anyhow::ensure!(
        args.pitch_mm.is_finite() && args.pitch_mm > 0.0,
        "--pitch-mm must be positive"
    );
    anyhow::ensure!(
        args.translation_mm.iter().all(|t| t.is_finite()),
        "--translation-mm must be finite"
    );
    anyhow::ensure!(
        !args.real_time || args.arms == ArmBackend::Driver,
        "--real-time needs --arms driver (kinematic arms only run lockstep)"
    );
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let opts = RunOptions {
        seed: args.seed,
        trials: args.trials,
        translations: args.translation_mm.iter().map(|t| t * 1e-3).collect(),
        snap: !args.no_snap,
        kinematic_error: (km * 1e-3, kd.to_radians()),
        registration_error: (rm * 1e-3, rd.to_radians()),
        speed: args.speed_mm_s * 1e-3,
        pitch: args.pitch_mm * 1e-3,
        arms: args.arms,
        real_time: args.real_time,
        perception: args.perception,
        planner: args.planner,
        jobs,
        calibration_rounds: args
            .calibration_rounds
            .unwrap_or(if args.no_snap { 0 } else { 1 }),
        belief_drift,
        io_configs: args.io_configs.clone(),
        ..RunOptions::default()
    };
    if opts.arms == ArmBackend::Driver {
        // load the arms' files once up front: a bad file is reported before any trial runs
        let names = ["PSM1".to_string(), "PSM2".to_string()];
        let cfgs = super::driver::lab_arm_configs(&names, &opts.io_configs)?;
        for c in &cfgs {
            eprintln!(
                "{}: {}",
                c.name,
                c.sources
                    .iter()
                    .map(|s| format!(
                        "{} {}{}",
                        s.what,
                        s.from,
                        if s.fallback { " (fallback)" } else { "" }
                    ))
                    .collect::<Vec<_>>()
                    .join("; ")
            );
        }
    }
    let bar = indicatif::ProgressBar::new(opts.trials as u64);
    bar.set_style(
        indicatif::ProgressStyle::with_template(
            "{elapsed_precise} [{bar:20}] {pos}/{len} trials {wide_msg}",
        )
        .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let running = std::sync::Mutex::new(std::collections::BTreeMap::<usize, TrialProgress>::new());
    let observe = |p: &TrialProgress| {
        let mut m = running.lock().unwrap_or_else(|e| e.into_inner());
        m.insert(p.trial, p.clone());
        let line: Vec<String> = m
            .values()
            .map(|p| {
                format!(
                    "trial {}: throw {}/4 {} at {:.0} s",
                    p.trial + 1,
                    p.throw + 1,
                    p.state,
                    p.sim_time
                )
            })
            .collect();
        bar.set_message(line.join(" | "));
    };
    let done = |r: &super::trial::TrialResult| {
        running
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .remove(&r.trial);
    };
    let results = run_trials_observed(
        &opts,
        &|r| {
            done(r);
            bar.inc(1);
            let line = format!(
                "trial {}: {}, {}/{} throws, {:.0} s simulated in {:.1} s wall",
                r.trial + 1,
                if r.success { "success" } else { "failure" },
                r.throws_completed,
                r.throws_attempted,
                r.sim_time,
                r.wall_time
            );
            // a redirected run (no terminal: the bar is hidden) still logs one line per trial
            if bar.is_hidden() {
                eprintln!("{line}");
            } else {
                bar.println(line);
            }
        },
        &observe,
    )?;
    bar.finish_and_clear();
    let text = super::report::write_outputs(&args.out, &opts, &results)?;
    println!("{text}");
    println!(
        "wrote {}/report.txt, report.json, paths.svg",
        args.out.display()
    );
    Ok(())
}
