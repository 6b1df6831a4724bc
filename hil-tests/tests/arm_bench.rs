//! Arm-layer benchmarks over UDP loopback (ignored by default; they print figures):
//!
//! ```text
//! cargo test -p hil-tests --release --test arm_bench -- --ignored --nocapture --test-threads 1
//! ARM_BENCH_WALL_S=60 cargo test -p hil-tests --release --test arm_bench wall_clock -- --ignored --nocapture
//! ```
//! - `lockstep_speed`: two PSMs (4 QLA boards), lockstep: simulated seconds per wall second.
//! - `wall_clock_two_psms`: two PSMs at 1.5 kHz on the wall clock: start jitter p50/p99/max,
//!   missed deadlines (`ARM_BENCH_WALL_S` seconds, default 10).
//! - `wall_clock_real_time`: the main job's real-time set-up (`mts-sim run --real-time`): two
//!   PSMs at 1.5 kHz on the wall clock against the library-compatible board server, both in
//!   SCHED_FIFO with locked memory, the host's reads spinning 150 µs before they sleep; for
//!   `ARM_BENCH_WALL_S` seconds (default 60) per spin setting of the loop's deadline (0 and
//!   200 µs): the period histogram, start jitter, read times, missed deadlines, the boards'
//!   watchdog events, the slowest cycles, and the machine's load and steal time meanwhile.
//! - `max_sustained_rate`: the highest wall-clock rate with < 1 % missed deadlines and no fault.
//! - `move_cp_accuracy`: final `move_cp` error on the plant with ideal sensors, no kinematic error.
//! - `serve_psm1_for_the_circle_example`: serves PSM1's boards (6, 7) with the PSM plant at
//!   127.0.0.106/107:1394 for `ARM_SERVE_S` seconds (default 30), for `examples/circle.rs`.

use dvrk_driver::arm::kinematics::PsmKinematics;
use dvrk_driver::arm::psm::{IoPort, LoopOptions, Psm};
use dvrk_driver::arm::ArmConfig;
use dvrk_driver::board::port::Port;
use dvrk_driver::transport::udp::UdpTransport;
use dvrk_driver::transport::Topology;
use mts_hal::{Arm, Clock, OperatingState, StateCommand};
use mts_sim::boards::{
    self, BoardConfig, BoardKind, ClockMode, Rig, RigConfig, ServerHandle, SharedSim, UdpConfig,
    UdpMode,
};
use mts_sim::plant::{attach_psm, PsmPlantConfig};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use std::net::Ipv4Addr;
use std::time::{Duration, Instant};

const PERIOD: f64 = 1.0 / 1500.0;

fn serve(
    net: u8,
    n_arms: usize,
    clock: ClockMode,
    first_board: u8,
    ideal: bool,
) -> (SharedSim, ServerHandle, Vec<ArmConfig>) {
    let mut bc = Vec::new();
    let mut cfgs = Vec::new();
    for k in 0..n_arms {
        let a = first_board + 2 * k as u8;
        bc.push(BoardConfig::new(a, BoardKind::Qla));
        bc.push(BoardConfig::new(a + 1, BoardKind::Qla));
        cfgs.push(ArmConfig::psm_default(&format!("PSM{}", k + 1), a, a + 1));
    }
    let mut rig = Rig::new(RigConfig::ethernet_only(bc)).unwrap();
    for (k, c) in cfgs.iter().enumerate() {
        let mut pc = PsmPlantConfig {
            seed: k as u64 + 1,
            ..Default::default()
        };
        if ideal {
            pc.pot_offset = [0.0; 7];
            pc.pot_noise = [0.0; 7];
        }
        attach_psm(&mut rig, c, pc).unwrap();
    }
    let sim = boards::shared(rig, clock);
    let server = boards::serve_udp(
        &sim,
        UdpConfig {
            base: Ipv4Addr::new(127, 0, net, 100),
            port: 1394,
            mode: UdpMode::PerBoard,
        },
    )
    .unwrap();
    (sim, server, cfgs)
}

fn home_all(arms: &mut [Psm]) {
    for a in arms.iter_mut() {
        a.state_command(StateCommand::Home).unwrap();
    }
    let t0 = Instant::now();
    for a in arms.iter_mut() {
        loop {
            let s = a.operating_state().unwrap();
            if s.is_ready() {
                break;
            }
            assert!(
                s.state != OperatingState::Fault && t0.elapsed() < Duration::from_secs(60),
                "{s:?}"
            );
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

fn lockstep() -> ClockMode {
    ClockMode::Lockstep {
        period: Duration::from_secs_f64(PERIOD),
    }
}

/// CPU time (user + system) of this process so far, s (from /proc/self/stat; 0 if unreadable).
fn cpu_time() -> f64 {
    let Ok(stat) = std::fs::read_to_string("/proc/self/stat") else {
        return 0.0;
    };
    // fields after the ")" that ends the command name: state is field 3, utime 14, stime 15
    let rest = stat.rsplit(')').next().unwrap_or("");
    let f: Vec<&str> = rest.split_whitespace().collect();
    let ticks = |i: usize| {
        f.get(i - 3)
            .and_then(|v| v.parse::<f64>().ok())
            .unwrap_or(0.0)
    };
    (ticks(14) + ticks(15)) / 100.0
}

/// A port on the rig served at 127.0.`net`.100+id (per-board sockets, Ethernet-only).
fn udp_port(net: u8) -> Port<UdpTransport> {
    Port::new(UdpTransport::new(Ipv4Addr::new(127, 0, net, 100), 1394).unwrap())
}

/// Per-board sockets answer no broadcast: the rig's wiring is given, not probed.
fn per_board(opts: LoopOptions) -> LoopOptions {
    LoopOptions {
        topology: Some(Topology::EthernetOnly),
        ..opts
    }
}

/// Simulated seconds per wall second and per CPU second (host IO thread + board server, the
/// whole process) of two PSMs moving for 5 s of loop time, and wall µs per cycle.
fn lockstep_rate(net: u8) -> (f64, f64, f64) {
    let (_sim, server, cfgs) = serve(net, 2, lockstep(), 0, false);
    let (port, mut arms) =
        IoPort::start(udp_port(net), cfgs, per_board(LoopOptions::lockstep())).unwrap();
    home_all(&mut arms);
    let s0 = port.stats();
    let clock = port.clock();
    let goal = [
        [0.3, 0.2, 0.15, 0.5, 0.2, 0.1],
        [-0.3, -0.2, 0.1, -0.5, -0.2, -0.1],
    ];
    for (a, g) in arms.iter_mut().zip(goal) {
        a.move_jp(&g).unwrap();
    }
    let cpu0 = cpu_time();
    clock.sleep(Duration::from_secs(5));
    let cpu = cpu_time() - cpu0;
    let s1 = port.stats();
    let sim_s = s1.loop_time - s0.loop_time;
    let wall_s = s1.wall_time - s0.wall_time;
    assert!(sim_s > 4.9);
    port.stop();
    server.shutdown();
    (
        sim_s / wall_s,
        sim_s / cpu.max(1e-3),
        wall_s / (s1.cycles - s0.cycles) as f64 * 1e6,
    )
}

#[test]
#[ignore]
fn lockstep_speed() {
    let mut rows = Vec::new();
    for k in 0..2u8 {
        let (x, xc, us) = lockstep_rate(20 + k);
        println!(
            "lockstep, 2 PSMs / 4 QLA over UDP, pipelined reads: {x:.1}x real time ({us:.1} µs per cycle), {xc:.1} sim s per CPU s"
        );
        rows.push(x);
    }
    println!(
        "lockstep speed: {:.1}x real time (mean of {})",
        rows.iter().sum::<f64>() / rows.len() as f64,
        rows.len()
    );
}

fn wall_run(
    net: u8,
    period: f64,
    seconds: f64,
    spin: Duration,
) -> (dvrk_driver::arm::LoopStats, bool) {
    let (_sim, server, mut cfgs) = serve(net, 2, ClockMode::Wall, 0, false);
    for c in &mut cfgs {
        c.timing.period = period;
        c.timing.bias_samples = 300;
    }
    let opts = LoopOptions {
        period: Some(period),
        spin,
        realtime: std::env::var_os("ARM_BENCH_RT").is_some(),
        ..per_board(LoopOptions::wall())
    };
    let (port, mut arms) = IoPort::start(udp_port(net), cfgs, opts).unwrap();
    if let Some(n) = port.realtime_note() {
        println!("real-time mode: {n}");
    }
    home_all(&mut arms);
    let s0 = port.stats();
    let goal = [
        [0.3, 0.2, 0.15, 0.5, 0.2, 0.1],
        [-0.3, -0.2, 0.1, -0.5, -0.2, -0.1],
    ];
    for (a, g) in arms.iter_mut().zip(goal) {
        a.move_jp(&g).unwrap();
    }
    std::thread::sleep(Duration::from_secs_f64(seconds));
    let faulted = arms.iter().any(|a| a.snapshot().fault.is_some());
    let mut s = port.stop();
    s.cycles -= s0.cycles;
    s.missed_deadlines -= s0.missed_deadlines;
    server.shutdown();
    (s, faulted)
}

#[test]
#[ignore]
fn wall_clock_two_psms() {
    let secs: f64 = std::env::var("ARM_BENCH_WALL_S")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(10.0);
    for spin in [Duration::ZERO, Duration::from_micros(200)] {
        let (s, faulted) = wall_run(21, PERIOD, secs, spin);
        println!(
            "wall clock 1.5 kHz, 2 PSMs / 4 QLA, {secs} s, spin {spin:?}: {} cycles, {} missed deadlines, jitter p50 {:.1} µs p99 {:.1} µs max {:.1} µs, mean work {:.1} µs, fault: {faulted}",
            s.cycles,
            s.missed_deadlines,
            s.jitter_p50 * 1e6,
            s.jitter_p99 * 1e6,
            s.jitter_max * 1e6,
            s.mean_work * 1e6
        );
    }
}

/// (load average over 1 min, CPU ticks busy / steal / total of all CPUs) from /proc.
fn machine_load() -> (f64, [u64; 3]) {
    let load = std::fs::read_to_string("/proc/loadavg")
        .ok()
        .and_then(|l| l.split_whitespace().next().and_then(|v| v.parse().ok()))
        .unwrap_or(f64::NAN);
    let stat = std::fs::read_to_string("/proc/stat").unwrap_or_default();
    let cpu: Vec<u64> = stat
        .lines()
        .next()
        .unwrap_or("")
        .split_whitespace()
        .skip(1)
        .filter_map(|v| v.parse().ok())
        .collect();
    let get = |i: usize| cpu.get(i).copied().unwrap_or(0);
    // user nice system idle iowait irq softirq steal
    let total: u64 = cpu.iter().take(8).sum();
    let busy = total - get(3) - get(4) - get(7);
    (load, [busy, get(7), total])
}

#[test]
#[ignore]
fn wall_clock_real_time() {
    use dvrk_driver::arm::psm::IO_THREAD_PRIORITY;
    use dvrk_driver::arm::PERIOD_BIN_EDGES_MS;
    let secs: f64 = std::env::var("ARM_BENCH_WALL_S")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(60.0);
    for (k, spin) in [Duration::ZERO, Duration::from_micros(200)]
        .into_iter()
        .enumerate()
    {
        let net = 24 + k as u8;
        // the main job's rig: library-compatible wildcard socket, SCHED_FIFO server
        let mut bc = Vec::new();
        let mut cfgs = Vec::new();
        for a in 0..2u8 {
            bc.push(BoardConfig::new(2 * a, BoardKind::Qla));
            bc.push(BoardConfig::new(2 * a + 1, BoardKind::Qla));
            let mut c = ArmConfig::psm_default(&format!("PSM{}", a + 1), 2 * a, 2 * a + 1);
            c.timing.bias_samples = 300;
            cfgs.push(c);
        }
        let mut rig = Rig::new(RigConfig::ethernet_only(bc)).unwrap();
        for (i, c) in cfgs.iter().enumerate() {
            let pc = PsmPlantConfig {
                seed: i as u64 + 1,
                ..Default::default()
            };
            attach_psm(&mut rig, c, pc).unwrap();
        }
        let sim = boards::shared(rig, ClockMode::Wall);
        let base = Ipv4Addr::new(127, 0, net, 100);
        let port_no = 56_100 + net as u16;
        let server = boards::serve_udp(
            &sim,
            UdpConfig {
                base,
                port: port_no,
                mode: UdpMode::LibraryCompatible,
            },
        )
        .unwrap();
        let server_note = server.set_realtime_priority(IO_THREAD_PRIORITY);
        let mut host = UdpTransport::new(base, port_no).unwrap();
        host.set_spin(Duration::from_micros(150));
        let opts = LoopOptions {
            spin,
            realtime: true,
            ..LoopOptions::wall()
        };
        let (port, mut arms) = IoPort::start(Port::new(host), cfgs, opts).unwrap();
        home_all(&mut arms);
        if let Some(n) = port.realtime_note().or(server_note) {
            println!("real-time mode refused: {n}");
        }
        let s0 = port.stats();
        let (load0, cpu0) = machine_load();
        let goal = [
            [0.3, 0.2, 0.15, 0.5, 0.2, 0.1],
            [-0.3, -0.2, 0.1, -0.5, -0.2, -0.1],
        ];
        for (a, g) in arms.iter_mut().zip(goal) {
            a.move_jp(&g).unwrap();
        }
        std::thread::sleep(Duration::from_secs_f64(secs));
        let (load1, cpu1) = machine_load();
        let faults: Vec<String> = arms
            .iter()
            .filter_map(|a| a.snapshot().fault.map(|f| format!("{}: {f}", a.name())))
            .collect();
        let s = port.stop();
        server.shutdown();
        let cycles = s.cycles - s0.cycles;
        let p = &s.periods;
        let d = |i: usize| (cpu1[i] - cpu0[i]) as f64;
        println!(
            "wall clock 1.5 kHz, 2 PSMs / 4 QLA, library-compatible server, SCHED_FIFO, {secs} s, deadline spin {spin:?}: {cycles} cycles ({:.1} Hz over the whole run incl. homing: {} cycles in {:.1} s)",
            cycles as f64 / secs,
            s.cycles,
            s.wall_time
        );
        println!(
            "  period p50 {:.3} ms, p99 {:.3} ms, p99.9 {:.3} ms, max {:.3} ms; above 2x: {}, above 10 ms: {}, above 30 ms: {}",
            p.p50 * 1e3,
            p.p99 * 1e3,
            p.p999 * 1e3,
            p.max * 1e3,
            p.over_2x,
            p.over_10ms,
            p.over_30ms
        );
        let mut edges = String::new();
        let mut lo = 0.0;
        for (i, c) in p.bins.iter().enumerate() {
            match PERIOD_BIN_EDGES_MS.get(i) {
                Some(e) => edges += &format!(" [{lo}, {e}) ms: {c};"),
                None => edges += &format!(" >= {lo} ms: {c}"),
            }
            lo = PERIOD_BIN_EDGES_MS.get(i).copied().unwrap_or(lo);
        }
        println!("  period histogram (whole run):{edges}");
        println!(
            "  start jitter p50 {:.1} µs, p99 {:.1} µs, max {:.1} µs; read p99 {:.1} µs, max {:.1} µs; mean work {:.1} µs; missed deadlines {} (whole run); failed cycles {}; watchdog events {}; timeouts {}; faults {:?}",
            s.jitter_p50 * 1e6,
            s.jitter_p99 * 1e6,
            s.jitter_max * 1e6,
            p.read_p99 * 1e6,
            p.read_max * 1e6,
            s.mean_work * 1e6,
            s.missed_deadlines,
            s.failed_cycles,
            s.io.watchdog_events,
            s.io.timeouts,
            faults
        );
        for c in &p.slowest {
            println!(
                "  slow cycle at {:.3} s: period {:.3} ms, started {:.3} ms late, previous read {:.3} ms, work {:.3} ms",
                c.at,
                c.period * 1e3,
                c.late * 1e3,
                c.prev_read * 1e3,
                c.prev_work * 1e3
            );
        }
        println!(
            "  machine meanwhile: load average {load0:.2} → {load1:.2}; CPUs busy {:.0} %, steal {:.1} % (of 2 CPUs, /proc/stat)",
            100.0 * d(0) / d(2).max(1.0),
            100.0 * d(1) / d(2).max(1.0)
        );
    }
}

#[test]
#[ignore]
fn max_sustained_rate() {
    let mut best = 0.0;
    for (k, hz) in [1500.0, 3000.0, 5000.0, 7000.0, 10000.0, 14000.0]
        .into_iter()
        .enumerate()
    {
        let (s, faulted) = wall_run(22 + k as u8, 1.0 / hz, 3.0, Duration::from_micros(100));
        let miss = s.missed_deadlines as f64 / s.cycles.max(1) as f64;
        println!(
            "{hz:6.0} Hz: {} cycles, {:.2} % missed, p99 jitter {:.1} µs, mean work {:.1} µs, fault {faulted}",
            s.cycles,
            100.0 * miss,
            s.jitter_p99 * 1e6,
            s.mean_work * 1e6
        );
        if miss < 0.01 && !faulted {
            best = hz;
        }
    }
    println!("max sustained rate (2 PSMs, < 1 % missed, no fault): {best} Hz");
}

#[test]
#[ignore]
fn move_cp_accuracy() {
    let (_sim, server, cfgs) = serve(30, 1, lockstep(), 0, true);
    let (port, mut arms) =
        IoPort::start(udp_port(30), cfgs, per_board(LoopOptions::lockstep())).unwrap();
    home_all(&mut arms);
    let arm = &mut arms[0];
    let kin = PsmKinematics::large_needle_driver();
    let centre = kin.forward(&[0.0, 0.0, 0.13, 0.0, 0.0, 0.0]);
    let clock = port.clock();
    let (mut worst_p, mut worst_r, mut n) = (0.0f64, 0.0f64, 0);
    for dx in [-0.03, 0.0, 0.03] {
        for dy in [-0.03, 0.0, 0.03] {
            for (dz, ang) in [(-0.02, 0.3), (0.02, -0.3)] {
                let r = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), ang) * centre.rotation;
                let goal = Isometry3::from_parts(
                    (centre.translation.vector + Vector3::new(dx, dy, dz)).into(),
                    r,
                );
                arm.move_cp(&goal).unwrap();
                while arm.operating_state().unwrap().is_busy {
                    std::thread::sleep(Duration::from_millis(1));
                }
                clock.sleep(Duration::from_millis(600));
                let m = arm.measured_cp().unwrap().tip_in_base;
                worst_p = worst_p.max((m.translation.vector - goal.translation.vector).norm());
                worst_r = worst_r.max(m.rotation.angle_to(&goal.rotation));
                n += 1;
            }
        }
    }
    println!(
        "move_cp accuracy over {n} poses (±3 cm, ±2 cm, ±0.3 rad), 0.6 s settle: worst {:.1} µm, {:.4}°",
        worst_p * 1e6,
        worst_r.to_degrees()
    );
    port.stop();
    server.shutdown();
}

#[test]
#[ignore]
fn serve_psm1_for_the_circle_example() {
    let secs: f64 = std::env::var("ARM_SERVE_S")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(30.0);
    let (_sim, server, _) = serve(0, 1, ClockMode::Wall, 6, false);
    println!("serving PSM1 boards 6, 7 with the PSM plant at 127.0.0.106/107:1394 for {secs} s");
    std::thread::sleep(Duration::from_secs_f64(secs));
    server.shutdown();
}
