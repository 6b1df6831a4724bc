//! `mts-sim run`: the command line of the main job.

use super::crtk::CrtkOptions;
use super::trial::{
    run_trials_observed, ArmBackend, PerceptionBackend, PlannerBackend, RunOptions, TrialProgress,
};
use crate::plant::ErrorProfile;
use crate::scenario::{random::random_scenario, ErrorLevels, PoseSigma, Scenario};
use std::path::PathBuf;

/// Options of `mts-sim run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// Seed of the first trial (trial k uses seed + k).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Number of trials (Monte Carlo; default 1, or one per random scenario).
    #[arg(long)]
    pub trials: Option<usize>,
    /// Scenario file (JSON, see `sim/scenarios/`); repeat to cycle several over the trials.
    /// Default: the main job's scenario.
    #[arg(long, value_name = "FILE", conflicts_with = "random_scenarios")]
    pub scenario: Vec<PathBuf>,
    /// Run N random scenarios of the generator (`mts-sim scenario --random`): trial k runs
    /// scenario `--seed + k` with seed `--seed + k`.
    #[arg(long, value_name = "N")]
    pub random_scenarios: Option<usize>,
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
    /// Error profile of the arms and the registration (`mts_sim::plant::errors`): `none`,
    /// `today` (constant 1 mm / 1° offsets), `report` (the report's error sources: pot bias,
    /// cable compliance, backlash, coupling error, jaw zero offset, set so that Table 7.1 comes
    /// out in the report's range), `2x-report`. Given, its constant levels replace the
    /// scenario's. Default: `report`'s error sources at the scenario's constant levels (the
    /// default scenario's are `report`'s, 1 mm / 1°).
    #[arg(long, value_enum)]
    pub errors: Option<ErrorProfile>,
    /// Constant kinematic error of each arm, 1σ per axis: "MM,DEG" (default: the profile's,
    /// else the scenario's, 1,1).
    #[arg(long)]
    pub kinematic_error: Option<String>,
    /// Camera-to-robot registration error, 1σ per axis: "MM,DEG" (default: the profile's,
    /// else the scenario's, 1,1).
    #[arg(long)]
    pub registration_error: Option<String>,
    /// The old simulated lab's camera: the renderer's own calibration, a drawn registration
    /// error (--registration-error), no latency, the world's wound line.
    #[arg(long)]
    pub ideal_camera: bool,
    /// Delay from a frame's exposure to its delivery, ms (30 fps camera).
    #[arg(long, default_value_t = 1000.0 / 30.0)]
    pub camera_latency_ms: f64,
    /// Robot top speed, mm/s (the report: 30).
    #[arg(long, default_value_t = 30.0)]
    pub speed_mm_s: f64,
    /// Suture pitch, mm (default: the scenario's, 3).
    #[arg(long)]
    pub pitch_mm: Option<f64>,
    /// Arms: `driver` = two PSMs through the dVRK driver over UDP to simulated QLA boards with
    /// PSM physics (the real stack); `kinematic` = ideal arms (fast, for planner/FSM studies);
    /// `crtk:/PSM1,/PSM2` = the driver's two PSMs served in-process as the dVRK's CRTK topics
    /// over ROS 2 (DDS) under those namespaces (right arm, then left; `crtk` alone: /PSM1,/PSM2)
    /// and driven by the state machine through CRTK clients, which see only what the topics
    /// carry. In simulation the server is always ours: the world is stepped with the true tool
    /// tips of the simulated PSMs behind it, which a foreign console cannot give (against a
    /// lab's dVRK console the same clients run without a world: `mts_crtk_core::client`).
    /// Lockstep: every message is delivered before the clock moves on (deterministic);
    /// `--real-time`: the server on its own thread, DDS's latency part of the run.
    #[arg(long, default_value = "driver", value_parser = parse_arms)]
    pub arms: (ArmBackend, Option<Box<CrtkOptions>>),
    /// DDS domain (ROS_DOMAIN_ID) of `--arms crtk` (trial k: domain + k); default: the
    /// environment's ROS_DOMAIN_ID, else 0.
    #[arg(long)]
    pub crtk_domain: Option<u16>,
    /// Run on the wall clock in real time instead of lockstep (driver and CRTK arms only): the
    /// IO loop at 1.5 kHz, the task at its control period, the simulated boards on the wall
    /// clock.
    #[arg(long)]
    pub real_time: bool,
    /// The arms' real-time protocol, by the dVRK's names: `sequential-read-write` (`srw`),
    /// `sequential-read-broadcast-write` (`srbw`) or `broadcast-query-read-write` (`bqrw`).
    /// Default: the dVRK 2.4's, bqrw, where the boards and the port support it, else the next
    /// slower one. Driver and CRTK arms only.
    #[arg(long, value_name = "NAME")]
    pub protocol: Option<String>,
    /// The driver's port to the simulated boards, in the dVRK's syntax: `udp` (Ethernet-only,
    /// the default) or `udpfw` (the FireWire bridge: Ethernet to the hub board, which forwards
    /// to the others); an address after the colon is ignored (each trial's rig has its own).
    #[arg(long, default_value = "udp")]
    pub port: String,
    /// Faults injected on the driver's port, per packet: e.g.
    /// `loss=0.01,dup=0.001,reorder=0.001,delay=2ms@0.01,flip=1e-5` (seeded by the trial).
    #[arg(long)]
    pub faults: Option<String>,
    /// Capture the driver's port to this pcap file (Wireshark; one file per trial when there
    /// are several: NAME-k.pcap).
    #[arg(long)]
    pub pcap: Option<PathBuf>,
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
    /// The state machine does not read the jaws' angles after closing on the needle (no
    /// missed/unseated-grasp detection).
    #[arg(long)]
    pub no_jaw_sensing: bool,
    /// The lab's wound line is the surgeon's smoothed clicks alone, not traced in the images
    /// from them (the set-up before the trace; for comparison).
    #[arg(long)]
    pub no_wound_trace: bool,
    /// Records both arms' measured joints (and jaws) every SECONDS of task time into each
    /// trial's `joint_log` in report.json (e.g. 0.25: to see a wrist wind into its limit).
    #[arg(long, value_name = "SECONDS")]
    pub joint_log: Option<f64>,
    /// Saves each stereo pair the tracker does not find the needle in, with the state machine's
    /// prediction and the calibration it was given, into DIR/trial-SEED/ (a `needle-track
    /// --pairs` folder with `priors.jsonl`; at most 40 pairs a trial).
    #[arg(long, value_name = "DIR")]
    pub save_lost_frames: Option<std::path::PathBuf>,
    /// Sets one field of the state machine's configuration, `PATH=VALUE` (repeatable): PATH
    /// its dotted keys in the configuration's JSON form, VALUE JSON (a bare word is taken as a
    /// string), e.g. `--task-set insertion.horizon=2 --task-set belief.in_tissue_noise=1.5`.
    #[arg(long = "task-set", value_name = "PATH=VALUE")]
    pub task_set: Vec<String>,
    /// Worker threads (default: the machine's cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// IO file of a driver arm (sawRobotIO1394 JSON v6 or XML v4/v5), matched to PSM1/PSM2 by the
    /// robot name in it (repeatable); default: the repo's copies of the real PSM1 s/n 28007 and
    /// PSM2 s/n 27374 files. The simulated boards and the driver both use it.
    #[arg(long = "io-config")]
    pub io_configs: Vec<PathBuf>,
    /// Record each trial as MCAP (ROS 2 CDR messages with their schemas: Foxglove, PlotJuggler,
    /// the `mcap` Python readers): the arms' CRTK topics (with `--arms crtk` every topic as it
    /// went over DDS, commands included; other arms: their measured state read each period),
    /// the state machine's state changes, its needle estimates and belief, the world's truth
    /// (needle, true tool tips and jaws) on topics of its own, and every stereo pair the task's
    /// camera captured (JPEG). One file per trial when there are several: NAME-k.mcap.
    #[arg(long, value_name = "FILE.mcap")]
    pub record: Option<PathBuf>,
    /// Output folder for report.txt, report.json, paths.svg.
    #[arg(long, default_value = "out/run")]
    pub out: PathBuf,
}

/// `--arms`: `driver`, `kinematic` or `crtk[:/NS1,/NS2]` (the namespaces checked here, the
/// domain set later from `--crtk-domain`).
fn parse_arms(s: &str) -> Result<(ArmBackend, Option<Box<CrtkOptions>>), String> {
    match s {
        "driver" => Ok((ArmBackend::Driver, None)),
        "kinematic" => Ok((ArmBackend::Kinematic, None)),
        s if s.starts_with("crtk") => {
            Ok((ArmBackend::Crtk, Some(Box::new(CrtkOptions::parse(s, 0)?))))
        }
        s => Err(format!("{s:?}: one of driver, kinematic, crtk[:/NS1,/NS2]")),
    }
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

/// One `--task-set PATH=VALUE`: the value as JSON, a bare word as a string.
fn task_setting(s: &str) -> anyhow::Result<(String, serde_json::Value)> {
    let Some((path, value)) = s.split_once('=') else {
        anyhow::bail!("--task-set takes PATH=VALUE, got {s:?}");
    };
    let path = path.trim();
    anyhow::ensure!(
        !path.is_empty() && path.split('.').all(|k| !k.is_empty()),
        "--task-set {s:?}: the path is empty or has an empty key"
    );
    let value = serde_json::from_str(value.trim())
        .unwrap_or_else(|_| serde_json::Value::String(value.trim().to_string()));
    Ok((path.to_string(), value))
}

/// Runs the main job and prints the table.
///
/// # Errors
/// Bad options, or a trial that could not be set up.
pub fn run(args: RunArgs) -> anyhow::Result<()> {
    let mut scenarios: Vec<Scenario> = match args.random_scenarios {
        Some(0) => anyhow::bail!("--random-scenarios must be at least 1"),
        Some(n) => (0..n as u64)
            .map(|k| random_scenario(args.seed.wrapping_add(k)))
            .collect(),
        None if args.scenario.is_empty() => vec![Scenario::default()],
        None => args
            .scenario
            .iter()
            .map(|f| Scenario::from_file(f).map_err(|e| anyhow::anyhow!("{}: {e}", f.display())))
            .collect::<anyhow::Result<_>>()?,
    };
    if let Some(p) = args.pitch_mm {
        anyhow::ensure!(p.is_finite() && p > 0.0, "--pitch-mm must be positive");
        for s in &mut scenarios {
            s.suture.pitch = p * 1e-3;
        }
    }
    // the error levels: the flags, else the profile's, else the scenarios' (one level for the
    // whole run)
    let mut levels = scenarios[0].errors;
    if let Some(p) = args.errors {
        let l = p.levels();
        let of = |(translation, rotation): (f64, f64)| PoseSigma {
            translation,
            rotation,
        };
        levels = ErrorLevels {
            kinematic: of(l.kinematic),
            registration: of(l.registration),
        };
        for s in &mut scenarios {
            s.errors = levels;
        }
    }
    let sigma = |flag: &Option<String>, name: &str, of: PoseSigma| -> anyhow::Result<(f64, f64)> {
        match flag {
            Some(v) => {
                let (m, d) = pair(name, v)?;
                Ok((m * 1e-3, d.to_radians()))
            }
            None => Ok((of.translation, of.rotation)),
        }
    };
    let kinematic = sigma(&args.kinematic_error, "kinematic-error", levels.kinematic)?;
    let registration = sigma(
        &args.registration_error,
        "registration-error",
        levels.registration,
    )?;
    if args.kinematic_error.is_none() || args.registration_error.is_none() {
        anyhow::ensure!(
            scenarios.iter().all(|s| s.errors == levels),
            "the scenarios have different error levels: run them separately or set \
             --kinematic-error and --registration-error"
        );
    }
    let resolved = ErrorLevels {
        kinematic: PoseSigma {
            translation: kinematic.0,
            rotation: kinematic.1,
        },
        registration: PoseSigma {
            translation: registration.0,
            rotation: registration.1,
        },
    };
    for s in &mut scenarios {
        s.errors = resolved;
        s.validate()?;
    }
    let trials = args.trials.unwrap_or(args.random_scenarios.unwrap_or(1));
    let belief_drift = match &args.belief_drift {
        Some(v) => {
            let (m, d) = pair("belief-drift", v)?;
            Some((m * 1e-3, d.to_radians()))
        }
        None => None,
    };
    anyhow::ensure!(trials > 0, "--trials must be at least 1");
    anyhow::ensure!(
        args.speed_mm_s.is_finite() && args.speed_mm_s > 0.0,
        "--speed-mm-s must be positive"
    );
    anyhow::ensure!(
        args.translation_mm.iter().all(|t| t.is_finite()),
        "--translation-mm must be finite"
    );
    let (arms, crtk) = args.arms.clone();
    anyhow::ensure!(
        !args.real_time || arms.drives_boards(),
        "--real-time needs --arms driver or crtk (kinematic arms only run lockstep)"
    );
    let domain = match (args.crtk_domain, std::env::var("ROS_DOMAIN_ID")) {
        (Some(d), _) => d,
        (None, Ok(v)) if !v.is_empty() => v
            .parse()
            .map_err(|_| anyhow::anyhow!("ROS_DOMAIN_ID={v:?} is not a domain id"))?,
        _ => 0,
    };
    let crtk = CrtkOptions {
        domain,
        ..crtk.map(|c| *c).unwrap_or_default()
    };
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    });
    let opts = RunOptions {
        seed: args.seed,
        trials,
        translations: args.translation_mm.iter().map(|t| t * 1e-3).collect(),
        snap: !args.no_snap,
        errors: args.errors.unwrap_or(ErrorProfile::Report),
        kinematic_error: kinematic,
        registration_error: registration,
        speed: args.speed_mm_s * 1e-3,
        scenarios,
        arms,
        crtk,
        real_time: args.real_time,
        port: args.port.parse().map_err(|e: String| anyhow::anyhow!(e))?,
        protocol: args.protocol.clone(),
        faults: args.faults.clone(),
        pcap: args.pcap.clone(),
        lab_events: Vec::new(),
        perception: args.perception,
        planner: args.planner,
        jobs,
        calibration_rounds: args
            .calibration_rounds
            .unwrap_or(if args.no_snap { 0 } else { 1 }),
        belief_drift,
        io_configs: args.io_configs.clone(),
        jaw_sensing: !args.no_jaw_sensing,
        wound_trace: !args.no_wound_trace,
        joint_log: args.joint_log,
        lost_frames: args.save_lost_frames.clone(),
        record: args.record.clone(),
        task_settings: args
            .task_set
            .iter()
            .map(|s| task_setting(s))
            .collect::<anyhow::Result<_>>()?,
        ideal_camera: args.ideal_camera,
        camera_latency: args.camera_latency_ms * 1e-3,
    };
    if opts.arms.drives_boards() {
        // load the arms' files once up front: a bad file is reported before any trial runs
        let names = ["PSM1".to_string(), "PSM2".to_string()];
        let cfgs = super::driver::lab_arm_configs(&names, &opts.io_configs)?;
        for c in &cfgs {
            eprintln!("{}: {}", c.name, c.sources_line());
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
                    "trial {}: throw {}/{} {} at {:.0} s",
                    p.trial + 1,
                    p.throw + 1,
                    p.throws,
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
                "trial {} ({}): {}, {}/{} throws, {:.0} s simulated in {:.1} s wall",
                r.trial + 1,
                r.scenario,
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
        &|f| {
            bar.inc(1);
            let line = format!(
                "trial {} ({}): lab set-up failed: {}",
                f.trial + 1,
                f.scenario,
                f.reason
            );
            if bar.is_hidden() {
                eprintln!("{line}");
            } else {
                bar.println(line);
            }
        },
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
