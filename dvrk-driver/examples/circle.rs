//! Drives a PSM over UDP, moves the tool tip in a circle and prints `measured_cp`.
//!
//! Against the simulated boards (in another terminal):
//! ```text
//! mts-sim boards --arm PSM1 --listen per-board        # boards 6 and 7 at 127.0.0.106/107
//! cargo run -p dvrk-driver --example circle -- --system dvrk-driver/config/dvrk/jhu-dVRK/system-PSM1.json
//! ```
//! Options: `--system FILE` and `--arm NAME` (a dVRK system or console file and the arm in it;
//! default the repo's copy of the real `system-PSM1.json`, arm PSM1, boards 6 and 7), `--io
//! FILE` (a sawRobotIO1394 IO file alone, JSON or XML), `--config FILE` (our own JSON of
//! `ArmConfig`), `--share DIR` (the dVRK `share/` folder), `--udp BASE_IP` (default 127.0.0.100),
//! `--port N` (1394), `--lockstep` (when the boards run `--clock lockstep`), `--radius M`
//! (0.01), `--speed M_PER_S` (0.02), `--turns N` (2).

use dvrk_driver::arm::config::ArmConfig;
use dvrk_driver::arm::psm::{IoPort, LoopOptions};
use dvrk_driver::board::port::Port;
use dvrk_driver::transport::udp::UdpTransport;
use mts_hal::{Arm, Clock, OperatingState, StateCommand};
use nalgebra::{Isometry3, Vector3};
use std::time::{Duration, Instant};

struct Args {
    system: String,
    arm: String,
    io: Option<String>,
    config: Option<String>,
    share: Vec<std::path::PathBuf>,
    udp: std::net::Ipv4Addr,
    port: u16,
    lockstep: bool,
    radius: f64,
    speed: f64,
    turns: f64,
}

fn parse() -> Result<Args, String> {
    let mut a = Args {
        system: concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/config/dvrk/jhu-dVRK/system-PSM1.json"
        )
        .into(),
        arm: "PSM1".into(),
        io: None,
        config: None,
        share: Vec::new(),
        udp: std::net::Ipv4Addr::new(127, 0, 0, 100),
        port: 1394,
        lockstep: false,
        radius: 0.01,
        speed: 0.02,
        turns: 2.0,
    };
    let mut it = std::env::args().skip(1);
    while let Some(k) = it.next() {
        let mut val = |name: &str| it.next().ok_or(format!("{name} needs a value"));
        match k.as_str() {
            "--system" => a.system = val("--system")?,
            "--arm" => a.arm = val("--arm")?,
            "--io" => a.io = Some(val("--io")?),
            "--config" => a.config = Some(val("--config")?),
            "--share" => a.share.push(val("--share")?.into()),
            "--udp" => a.udp = val("--udp")?.parse().map_err(|e| format!("--udp: {e}"))?,
            "--port" => a.port = val("--port")?.parse().map_err(|e| format!("--port: {e}"))?,
            "--lockstep" => a.lockstep = true,
            "--radius" => a.radius = val("--radius")?.parse().map_err(|e| format!("--radius: {e}"))?,
            "--speed" => a.speed = val("--speed")?.parse().map_err(|e| format!("--speed: {e}"))?,
            "--turns" => a.turns = val("--turns")?.parse().map_err(|e| format!("--turns: {e}"))?,
            "-h" | "--help" => {
                return Err("usage: circle [--system FILE [--arm NAME] | --io FILE | --config FILE] [--share DIR] [--udp IP] [--port N] [--lockstep] [--radius M] [--speed M/S] [--turns N]".into())
            }
            other => return Err(format!("unknown argument {other:?}")),
        }
    }
    Ok(a)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args = parse()?;
    let cfg = match (&args.config, &args.io) {
        (Some(f), _) => ArmConfig::from_file(f)?,
        (None, Some(f)) => ArmConfig::from_io_file(f, None)?,
        (None, None) => ArmConfig::from_system_file(&args.system, &args.arm, &args.share, None)?,
    };
    for s in &cfg.sources {
        println!("  {s:9}");
    }
    println!(
        "{}: boards {:?} at {}+id:{}",
        cfg.name,
        cfg.boards.iter().map(|b| b.id).collect::<Vec<_>>(),
        args.udp,
        args.port
    );
    let link = Port::new(UdpTransport::new(args.udp, args.port)?);
    let opts = if args.lockstep {
        LoopOptions::lockstep()
    } else {
        LoopOptions::wall()
    };
    let (port, mut arms) = IoPort::start(link, vec![cfg], opts)?;
    let psm = &mut arms[0];
    let clock = psm.clock();
    psm.state_command(StateCommand::Home)?;
    let t0 = Instant::now();
    loop {
        let s = psm.operating_state()?;
        if s.is_ready() {
            break;
        }
        if s.state == OperatingState::Fault || t0.elapsed() > Duration::from_secs(20) {
            return Err(format!("homing failed: {s:?}").into());
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    println!("homed at {:?} loop time", clock.now());
    // start: 13 cm insertion, straight shaft; circle in the base x-y plane around it
    let kin = *psm.kinematics();
    let centre = kin.forward(&[0.0, 0.0, 0.13, 0.0, 0.0, 0.0]);
    let at = |phi: f64| {
        let p = centre.translation.vector
            + Vector3::new(args.radius * phi.cos(), args.radius * phi.sin(), 0.0);
        Isometry3::from_parts(p.into(), centre.rotation)
    };
    psm.move_cp(&at(0.0))?;
    while psm.operating_state()?.is_busy {
        std::thread::sleep(Duration::from_millis(5));
    }
    let omega = args.speed / args.radius;
    let duration = args.turns * std::f64::consts::TAU / omega;
    let start = clock.now();
    let dt = 0.002;
    let mut k = 0u64;
    let mut worst: f64 = 0.0;
    loop {
        let t = k as f64 * dt;
        if t > duration {
            break;
        }
        let goal = at(omega * t);
        psm.servo_cp(&goal)?;
        clock.sleep_until(start + Duration::from_secs_f64(t + dt));
        let m = psm.measured_cp()?;
        let err = (m.tip_in_base.translation.vector - goal.translation.vector).norm();
        if t > 0.2 {
            worst = worst.max(err);
        }
        if k.is_multiple_of(50) {
            let p = m.tip_in_base.translation.vector;
            println!(
                "t={:7.3} s  measured_cp = ({:+.5}, {:+.5}, {:+.5}) m  error {:6.1} µm",
                m.timestamp.as_secs_f64(),
                p.x,
                p.y,
                p.z,
                err * 1e6
            );
        }
        k += 1;
    }
    println!("circle done: worst tracking error {:.1} µm", worst * 1e6);
    psm.state_command(StateCommand::Disable)?;
    std::thread::sleep(Duration::from_millis(50));
    let stats = port.stop();
    println!(
        "IO loop: {} cycles, {} missed deadlines, jitter p99 {:.1} µs",
        stats.cycles,
        stats.missed_deadlines,
        stats.jitter_p99 * 1e6
    );
    Ok(())
}
