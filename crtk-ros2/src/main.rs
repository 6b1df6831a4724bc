//! `mts-crtk`: the dVRK's CRTK topics over ROS 2 (DDS, no ROS installation).
//!
//! `mts-crtk serve --sim PSM1,PSM2` starts simulated boards with PSM physics in-process, drives
//! them with `dvrk-driver` and serves each arm under `/PSM1/...` (see `mts_crtk::server`);
//! `mts-crtk serve --port udp:IP --io-config FILE` does the same on real boards. It prints
//! `serving /PSM1 /PSM2 on ROS_DOMAIN_ID N` once its topics exist. `mts-crtk record FILE.mcap
//! --arms PSM1,PSM2` records every arm's topics until SIGINT/SIGTERM or `--duration-s`.

use anyhow::{bail, Context as _};
use clap::{Parser, Subcommand};
use mts_crtk::ros::RosNode;
use mts_crtk::server::{guard, ArmServer, GuardConfig, ServerOptions};
use mts_hal::limits::WorkspaceBox;
use mts_hal::{Arm, Clock, StateCommand, UtcClock};
use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;
use std::time::Duration;

#[derive(Parser)]
#[command(
    name = "mts-crtk",
    about = "CRTK over ROS 2 (DDS): serve arms as the dVRK's topics"
)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

#[derive(Subcommand)]
enum Cmd {
    /// Serve arms as the dVRK's CRTK topics.
    Serve(ServeArgs),
    /// Record arms' CRTK topics (state and commands) to an MCAP file (ROS 2 CDR with schemas).
    Record(RecordArgs),
}

#[derive(clap::Args)]
struct RecordArgs {
    /// The MCAP file to write.
    file: PathBuf,
    /// The arms' namespaces, e.g. `PSM1,PSM2`.
    #[arg(long, value_delimiter = ',', required = true)]
    arms: Vec<String>,
    /// DDS domain (ROS_DOMAIN_ID); default: the environment's, else 0.
    #[arg(long)]
    domain: Option<u16>,
    /// Stop after this many seconds (default: until SIGINT or SIGTERM).
    #[arg(long)]
    duration_s: Option<f64>,
}

#[derive(clap::Args)]
struct ServeArgs {
    /// Simulated PSMs started in-process, e.g. `PSM1` or `PSM1,PSM2`.
    #[arg(long, value_delimiter = ',', conflicts_with = "port")]
    sim: Vec<String>,
    /// A dVRK port to real boards (`udp:IP[:PORT]`, `udpfw:IP`, `eth:IFACE`, `can:IFACE`).
    #[arg(long)]
    port: Option<String>,
    /// sawRobotIO1394 IO files of the arms (repeatable); with `--sim` they replace the
    /// bundled files of the arms they name.
    #[arg(long)]
    io_config: Vec<PathBuf>,
    /// DDS domain (ROS_DOMAIN_ID); default: the environment's, else 0.
    #[arg(long)]
    domain: Option<u16>,
    /// Rate of the state topics, Hz.
    #[arg(long, default_value_t = 100.0)]
    rate_hz: f64,
    /// Refuse commands stamped further than this from now, ms (0: stamps not checked).
    #[arg(long, default_value_t = 250.0)]
    max_command_age_ms: f64,
    /// Streamed `servo_cp`: the tool tip's top speed, m/s.
    #[arg(long, default_value_t = 0.25)]
    max_tip_speed: f64,
    /// The tool tip's box in each arm's base frame, m: `xmin,ymin,zmin,xmax,ymax,zmax`.
    #[arg(long, value_delimiter = ',', num_args = 6)]
    workspace: Option<Vec<f64>>,
    /// `--port`: fault an arm when its averaged IO period exceeds this multiple of the period
    /// (default: the configuration's, the dVRK's 2); `--sim` uses at least
    /// `mts_crtk::sim::SIM_IO_PERIOD_FACTOR`.
    #[arg(long)]
    io_period_factor: Option<f64>,
    /// Home every arm at start (else they start disabled, as the dVRK console does).
    #[arg(long)]
    home: bool,
    /// Seed of the simulated plants' noise.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Stop after this many seconds (default: run until killed).
    #[arg(long)]
    duration_s: Option<f64>,
}

fn main() -> anyhow::Result<()> {
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn")),
        )
        .with_writer(std::io::stderr)
        .init();
    match Cli::parse().command {
        Cmd::Serve(a) => serve(a),
        Cmd::Record(a) => record(a),
    }
}

/// A flag set by SIGINT, SIGTERM or, with `duration_s`, a timer.
fn stop_flag(duration_s: Option<f64>) -> anyhow::Result<Arc<AtomicBool>> {
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("signal handler")?;
    }
    if let Some(s) = duration_s {
        let stop = stop.clone();
        let d = Duration::from_secs_f64(s.max(0.0));
        std::thread::spawn(move || {
            std::thread::sleep(d);
            stop.store(true, std::sync::atomic::Ordering::Release);
        });
    }
    Ok(stop)
}

fn record(a: RecordArgs) -> anyhow::Result<()> {
    let domain = domain(a.domain)?;
    let stop = stop_flag(a.duration_s)?;
    let mut node = RosNode::new(domain, "mts_crtk_record").context("ROS 2 node")?;
    let mut rec = mts_crtk::record::Recorder::create(&a.file)?;
    for ns in &a.arms {
        rec.record_arm(&mut node, ns)
            .with_context(|| format!("arm {ns}"))?;
    }
    println!(
        "recording {} on ROS_DOMAIN_ID {domain} to {}",
        a.arms.join(" "),
        a.file.display()
    );
    let clock = UtcClock;
    while !stop.load(std::sync::atomic::Ordering::Acquire) {
        rec.poll(clock.now())?;
        clock.sleep(Duration::from_millis(2));
    }
    rec.poll(clock.now())?;
    let (summary, mut file) = rec.finish()?;
    std::io::Write::flush(&mut file).context("writing the recording")?;
    for (topic, n) in &summary.messages {
        println!("{topic}: {n} messages");
    }
    Ok(())
}

fn domain(given: Option<u16>) -> anyhow::Result<u16> {
    if let Some(d) = given {
        return Ok(d);
    }
    match std::env::var("ROS_DOMAIN_ID") {
        Ok(v) if !v.is_empty() => v
            .parse()
            .with_context(|| format!("ROS_DOMAIN_ID={v:?} is not a domain id")),
        _ => Ok(0),
    }
}

fn serve(a: ServeArgs) -> anyhow::Result<()> {
    let domain = domain(a.domain)?;
    let mut guard_cfg = GuardConfig {
        max_tip_speed: a.max_tip_speed,
        ..GuardConfig::default()
    };
    if let Some(w) = &a.workspace {
        guard_cfg.workspace = WorkspaceBox {
            min: [w[0], w[1], w[2]],
            max: [w[3], w[4], w[5]],
        };
    }
    if !(a.rate_hz.is_finite() && a.rate_hz > 0.0) {
        bail!("--rate-hz {}: not a rate", a.rate_hz);
    }
    let opts = ServerOptions {
        rate_hz: a.rate_hz,
        max_command_age: (a.max_command_age_ms > 0.0)
            .then(|| Duration::from_secs_f64(a.max_command_age_ms / 1e3)),
        ..ServerOptions::default()
    };
    // the arms: simulated in-process, or the driver on a real port; the handles keep them alive
    #[cfg(feature = "sim")]
    let mut _sim = None;
    let mut _port = None;
    let arms = if !a.sim.is_empty() {
        #[cfg(feature = "sim")]
        {
            let s = mts_crtk::sim::SimArms::start(
                &a.sim,
                &a.io_config,
                a.seed,
                std::process::id() as usize,
            )
            .context("starting the simulated arms")?;
            let arms = s.arms();
            _sim = Some(s);
            arms
        }
        #[cfg(not(feature = "sim"))]
        bail!("--sim needs the `sim` feature of mts-crtk");
    } else if let Some(spec) = &a.port {
        let mut cfgs = mts_crtk::sim::io_file_configs(&a.io_config).context("--io-config")?;
        if let Some(f) = a.io_period_factor {
            if !(f.is_finite() && f >= 1.0) {
                bail!("--io-period-factor {f}: at least 1");
            }
            for c in &mut cfgs {
                c.safety.io_period_factor = f;
            }
        }
        let (port, arms) = mts_crtk::sim::open_port(spec, cfgs).context("opening the port")?;
        _port = Some(port);
        arms
    } else {
        bail!("give --sim PSM1[,PSM2] or --port SPEC --io-config FILE");
    };
    let Some(first) = arms.first() else {
        bail!("no arm to serve");
    };
    let clock = first.clock();
    let ros_epoch = UtcClock.now().saturating_sub(clock.now());
    let node = RosNode::new(domain, "mts_crtk").context("ROS 2 node")?;
    let mut served = Vec::new();
    for mut arm in arms {
        if a.home {
            arm.state_command(StateCommand::Home)
                .with_context(|| format!("{}: home", arm.name()))?;
        }
        let name = arm.name().to_string();
        let c = arm.clock();
        served.push((name, guard(arm, c, &guard_cfg)));
    }
    let mut server = ArmServer::new(node, served, opts, ros_epoch).context("ROS 2 topics")?;
    println!(
        "serving {} on ROS_DOMAIN_ID {domain}",
        server.namespaces().join(" ")
    );
    let stop = stop_flag(a.duration_s)?;
    server.run(&clock, &stop);
    Ok(())
}
