//! The full arm stack over UDP loopback: `dvrk_driver::arm` (config → IO loop → controller →
//! `mts_hal::Arm`) against simulated Rev 9 QLA boards (`mts_sim::boards`) whose registers are
//! driven by the PSM plant (`mts_sim::plant`). The gated lockstep clock where possible (the loop
//! only runs while the test sleeps on the port's clock: deterministic and fast, whatever the
//! machine's load), wall clock for the faults that need real time to pass (host stall, link
//! death).
//!
//! Every wait of these tests sleeps on the arm's clock ([`wait_for`]), never on the wall clock
//! alone: on the gated clock nothing moves otherwise, and on the free-running lockstep clock a
//! test thread descheduled by a loaded machine would let the loop run ahead of the set points
//! it streams (`servo_jp` then tracked a sine played faster than asked: 0.044-0.061 rad of
//! error under load instead of < 0.02).

#![allow(clippy::needless_range_loop)]

use dvrk_driver::arm::control::{ArmState, FaultReason};
use dvrk_driver::arm::kinematics::PsmKinematics;
use dvrk_driver::arm::psm::{IoPort, LoopOptions, Psm, PsmError, DEFAULT_PROTOCOL};
use dvrk_driver::arm::ArmConfig;
use dvrk_driver::board::port::Port;
use dvrk_driver::board::rt::RtProtocol;
use dvrk_driver::transport::fault::{FaultConfig, FaultInjector};
use dvrk_driver::transport::udp::UdpTransport;
use dvrk_driver::transport::{PortSpec, Topology, Transport};
use mts_hal::{Arm, Clock, Gripper, OperatingState, StateCommand};
use mts_sim::boards::{
    self, AxisFault, BoardConfig, BoardKind, ClockMode, Rig, RigConfig, ServerHandle, SharedSim,
    UdpConfig, UdpMode,
};
use mts_sim::plant::{PlantHandle, PsmPlant, PsmPlantConfig};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use std::net::Ipv4Addr;
use std::time::{Duration, Instant};

const PERIOD: f64 = 1.0 / 1500.0;

struct Bench {
    sim: SharedSim,
    server: Option<ServerHandle>,
    plants: Vec<PlantHandle>,
    port: Option<IoPort>,
    arms: Vec<Psm>,
}

fn base(net: u8) -> Ipv4Addr {
    Ipv4Addr::new(127, 0, net, 100)
}

/// `n_arms` PSMs (two QLAs each, boards 2k and 2k+1) on one rig served at 127.0.`net`.100+id
/// with one socket per board.
fn bench(
    net: u8,
    n_arms: usize,
    clock: ClockMode,
    plant_cfg: impl Fn(usize) -> PsmPlantConfig,
    arm_cfg: impl Fn(&mut ArmConfig),
    wrap: impl FnOnce(Box<dyn Transport + Send>) -> Box<dyn Transport + Send>,
    opts: LoopOptions,
) -> Bench {
    bench_with(
        net,
        n_arms,
        clock,
        Wiring::Udp(UdpMode::PerBoard),
        plant_cfg,
        arm_cfg,
        wrap,
        opts,
    )
}

/// How the host reaches the simulated boards.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Wiring {
    /// `udp:`: Ethernet-only, served in this mode (library-compatible: one wildcard socket on
    /// a free port).
    Udp(UdpMode),
    /// `udpfw:`: the FireWire bridge, the hub board at the base address (one wildcard socket).
    UdpBridge,
    /// `eth:hostB`: raw Ethernet frames over a veth pair (the boards on `simA`), Ethernet-only;
    /// inside a network namespace.
    Raw,
}

/// As [`bench`], wired as `wiring`; the host's topology is what the dVRK's port spec of that
/// wiring says (`udpfw` the bridge, `udp`/`eth` discovered), except per-board UDP sockets,
/// which answer no broadcast.
#[allow(clippy::too_many_arguments)]
fn bench_with(
    net: u8,
    n_arms: usize,
    clock: ClockMode,
    wiring: Wiring,
    plant_cfg: impl Fn(usize) -> PsmPlantConfig,
    arm_cfg: impl Fn(&mut ArmConfig),
    wrap: impl FnOnce(Box<dyn Transport + Send>) -> Box<dyn Transport + Send>,
    opts: LoopOptions,
) -> Bench {
    let mut boards_cfg = Vec::new();
    let mut cfgs = Vec::new();
    for k in 0..n_arms {
        let (a, b) = (2 * k as u8, 2 * k as u8 + 1);
        boards_cfg.push(BoardConfig::new(a, BoardKind::Qla));
        boards_cfg.push(BoardConfig::new(b, BoardKind::Qla));
        let mut c = ArmConfig::psm_default(&format!("PSM{}", k + 1), a, b);
        arm_cfg(&mut c);
        cfgs.push(c);
    }
    let rig_cfg = if wiring == Wiring::UdpBridge {
        RigConfig::bridge(boards_cfg)
    } else {
        RigConfig::ethernet_only(boards_cfg)
    };
    let mut rig = Rig::new(rig_cfg).unwrap();
    let mut plants = Vec::new();
    for (k, c) in cfgs.iter().enumerate() {
        let p = PsmPlant::new(c, plant_cfg(k));
        plants.push(p.handle());
        let ch: Vec<(u8, usize)> = c
            .actuators
            .iter()
            .map(|a| (a.board, a.axis as usize))
            .collect();
        rig.attach_plant(Box::new(p), &ch).unwrap();
    }
    let sim = boards::shared(rig, clock);
    let (server, link, topology): (_, Box<dyn Transport + Send>, _) = match wiring {
        Wiring::Udp(mode) => {
            let (server, port) = serve_on(&sim, base(net), mode);
            let link = UdpTransport::new(base(net), port).unwrap();
            // per-board sockets answer no broadcast: say how the rig is wired instead of
            // probing
            let top = (mode == UdpMode::PerBoard).then_some(Topology::EthernetOnly);
            (server, Box::new(link), top)
        }
        Wiring::UdpBridge => {
            let (server, port) = serve_on(&sim, base(net), UdpMode::LibraryCompatible);
            let spec: PortSpec = format!("udpfw:{}:{port}", base(net)).parse().unwrap();
            (server, spec.open().unwrap(), spec.topology())
        }
        Wiring::Raw => {
            let server = boards::serve_raw(&sim, "simA").unwrap();
            let spec: PortSpec = "eth:hostB".parse().unwrap();
            (server, spec.open().unwrap(), spec.topology())
        }
    };
    let opts = LoopOptions {
        topology: topology.or(opts.topology),
        ..opts
    };
    let (port, arms) = IoPort::start(Port::new(wrap(link)), cfgs, opts).unwrap();
    Bench {
        sim,
        server: Some(server),
        plants,
        port: Some(port),
        arms,
    }
}

/// Serves `sim` at `base` in `mode`: per-board sockets on port 1394, or a library-compatible
/// wildcard socket on a free port unique to this process. Returns the server and its port.
fn serve_on(sim: &SharedSim, base: Ipv4Addr, mode: UdpMode) -> (ServerHandle, u16) {
    if mode == UdpMode::PerBoard {
        let cfg = UdpConfig {
            base,
            port: 1394,
            mode,
        };
        return (boards::serve_udp(sim, cfg).unwrap(), 1394);
    }
    for k in 0..200u32 {
        let port = 30_000
            + ((std::process::id() * 131 + k * 17 + base.octets()[2] as u32) % 25_000) as u16;
        if let Ok(s) = boards::serve_udp(sim, UdpConfig { base, port, mode }) {
            return (s, port);
        }
    }
    panic!("no free UDP port for the library-compatible server");
}

/// One PSM with the default (noisy) plant at 127.0.`net`.100+id, lockstep, homed.
fn homed_arm(net: u8) -> (Bench, Psm) {
    let b = bench(
        net,
        1,
        lockstep(),
        |_| PsmPlantConfig::default(),
        |_| {},
        |l| l,
        LoopOptions::gated(),
    );
    let mut arm = b.arms[0].clone();
    home(&mut arm);
    (b, arm)
}

fn lockstep() -> ClockMode {
    ClockMode::Lockstep {
        period: Duration::from_secs_f64(PERIOD),
    }
}

fn ideal_sensors(seed: u64) -> PsmPlantConfig {
    PsmPlantConfig {
        pot_offset: [0.0; 7],
        pot_noise: [0.0; 7],
        seed,
        ..Default::default()
    }
}

/// Waits (wall time, bounded) until `pred` holds for the arm's status.
fn wait_for(
    arm: &mut Psm,
    what: &str,
    wall: Duration,
    pred: impl Fn(&mts_hal::OperatingStatus) -> bool,
) {
    let t0 = Instant::now();
    loop {
        let s = arm.operating_state().unwrap();
        if pred(&s) {
            return;
        }
        assert!(
            t0.elapsed() < wall,
            "{}: timed out waiting for {what}: {s:?} {:?}",
            arm.name(),
            arm.snapshot()
        );
        tick(arm, Duration::from_millis(1));
    }
}

/// Lets `d` of the arm's loop time pass (gated clock: runs the loop that far; wall: sleeps).
fn tick(arm: &Psm, d: Duration) {
    let c = arm.clock();
    c.sleep_until(c.now() + d);
}

fn home(arm: &mut Psm) {
    arm.state_command(StateCommand::Home).unwrap();
    wait_for(arm, "homed", Duration::from_secs(60), |s| {
        s.is_ready() || s.state == OperatingState::Fault
    });
    let s = arm.operating_state().unwrap();
    assert!(s.is_ready(), "{} not homed: {s:?}", arm.name());
}

fn settle(arm: &Psm, sim_s: f64) {
    let c = arm.clock();
    c.sleep(Duration::from_secs_f64(sim_s));
}

fn wait_motion(arm: &mut Psm) {
    wait_for(arm, "motion end", Duration::from_secs(60), |s| {
        !s.is_busy || s.state == OperatingState::Fault
    });
    assert_eq!(
        arm.operating_state().unwrap().state,
        OperatingState::Enabled,
        "{:?}",
        arm.snapshot()
    );
}

fn amps_off(sim: &SharedSim) -> bool {
    let g = boards::lock(sim);
    g.rig()
        .boards()
        .iter()
        .all(|b| (0..b.axes()).all(|a| !b.amp_on(a)))
}

fn wait_amps_off(b: &Bench, arm: &Psm) {
    let t0 = Instant::now();
    while !amps_off(&b.sim) {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "amplifiers still on"
        );
        tick(arm, Duration::from_millis(2));
    }
}

fn fault_of(arm: &mut Psm, wall: Duration) -> FaultReason {
    wait_for(arm, "fault", wall, |s| s.state == OperatingState::Fault);
    let s = arm.snapshot();
    assert_eq!(s.state, ArmState::Fault);
    s.fault.unwrap()
}

fn pose_error(a: &Isometry3<f64>, b: &Isometry3<f64>) -> (f64, f64) {
    (
        (a.translation.vector - b.translation.vector).norm(),
        a.rotation.angle_to(&b.rotation),
    )
}

#[test]
fn psm_powers_biases_homes_moves_and_streams_over_udp() {
    let mut b = bench(
        1,
        1,
        lockstep(),
        |_| ideal_sensors(7),
        |_| {},
        |l| l,
        LoopOptions::gated(),
    );
    let arm = &mut b.arms[0].clone();
    assert_eq!(
        arm.operating_state().unwrap().state,
        OperatingState::Disabled
    );
    // motion before homing is refused
    assert_eq!(
        mts_hal::Error::kind(&arm.move_jp(&[0.0, 0.0, 0.1, 0.0, 0.0, 0.0]).unwrap_err()),
        mts_hal::ErrorKind::NotReady
    );
    home(arm);
    // after the bias, measured joints are the plant's (ideal pots, no kinematic error)
    let truth = b.plants[0].truth();
    let js = arm.measured_js().unwrap();
    assert!(js.timestamp > Duration::ZERO);
    for j in 0..6 {
        assert!(
            (js.position[j] - truth.joints[j]).abs() < 2e-3,
            "joint {j}: {} vs {}",
            js.position[j],
            truth.joints[j]
        );
    }

    // move_jp
    let goal = [0.3, -0.2, 0.14, 0.5, 0.3, -0.4];
    arm.move_jp(&goal).unwrap();
    assert!(arm.operating_state().unwrap().is_busy);
    wait_motion(arm);
    settle(arm, 0.5);
    let js = arm.measured_js().unwrap();
    for j in 0..6 {
        assert!(
            (js.position[j] - goal[j]).abs() < 2e-3,
            "move_jp joint {j}: {} vs {}",
            js.position[j],
            goal[j]
        );
    }
    // out of limits: refused
    let e = arm.move_jp(&[0.0, 0.0, 0.5, 0.0, 0.0, 0.0]).unwrap_err();
    assert_eq!(mts_hal::Error::kind(&e), mts_hal::ErrorKind::LimitViolated);

    // move_cp to a grid of tool poses
    let kin = PsmKinematics::large_needle_driver();
    let center = kin.forward(&[0.0, 0.0, 0.13, 0.0, 0.0, 0.0]);
    arm.set_trajectory_limits(mts_hal::TrajectoryLimits {
        linear_speed: 0.1,
        angular_speed: 1.0,
        joint_speed_ratio: 1.0,
    })
    .unwrap();
    let mut worst = (0.0f64, 0.0f64, 0.0f64);
    for (k, (dx, dy, dz)) in [
        (-0.02, -0.02, 0.0),
        (0.02, -0.02, 0.01),
        (0.02, 0.02, -0.01),
        (-0.02, 0.02, 0.0),
        (0.0, 0.0, 0.02),
    ]
    .into_iter()
    .enumerate()
    {
        let rot = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), 0.2 * (k as f64 - 2.0))
            * center.rotation;
        let goal = Isometry3::from_parts(
            (center.translation.vector + Vector3::new(dx, dy, dz)).into(),
            rot,
        );
        arm.move_cp(&goal).unwrap();
        wait_motion(arm);
        settle(arm, 0.6);
        let m = arm.measured_cp().unwrap().tip_in_base;
        let (ep, er) = pose_error(&m, &goal);
        let (tp, _) = pose_error(&b.plants[0].truth().tip_in_base, &goal);
        worst = (worst.0.max(ep), worst.1.max(er), worst.2.max(tp));
    }
    assert!(
        worst.0 < 1e-4 && worst.1 < 0.1f64.to_radians(),
        "move_cp error {worst:?}"
    );
    assert!(worst.2 < 3e-4, "true tip error {worst:?}");
    println!(
        "move_cp worst error: {:.1} µm, {:.4}°, true tip {:.1} µm",
        worst.0 * 1e6,
        worst.1.to_degrees(),
        worst.2 * 1e6
    );

    // servo_jp streaming: a 1 Hz sine on yaw, one set point per 2 ms of loop time
    let clock = arm.clock();
    let q0 = arm.setpoint_js().unwrap().position;
    let t0 = clock.now();
    let mut max_err: f64 = 0.0;
    for i in 0..500 {
        let t = i as f64 * 0.002;
        let mut q = q0.clone();
        q[0] += 0.1 * (std::f64::consts::TAU * t).sin();
        arm.servo_jp(&q).unwrap();
        clock.sleep_until(t0 + Duration::from_secs_f64(t + 0.002));
        if i > 50 {
            let m = arm.measured_js().unwrap().position[0];
            max_err = max_err.max((m - q[0]).abs());
        }
    }
    assert!(max_err < 0.02, "servo_jp tracking error {max_err} rad");

    // jaw
    arm.jaw_move_jp(0.8).unwrap();
    wait_motion(arm);
    settle(arm, 0.3);
    let jaw = arm.jaw_measured_js().unwrap().position[0];
    assert!((jaw - 0.8).abs() < 5e-3, "jaw {jaw}");
    assert!((b.plants[0].truth().jaw - 0.8).abs() < 5e-3);

    // disable: amplifiers off
    arm.state_command(StateCommand::Disable).unwrap();
    wait_for(arm, "disabled", Duration::from_secs(5), |s| {
        s.state == OperatingState::Disabled && !s.is_busy
    });
    wait_amps_off(&b, arm);
    let stats = b.port.take().unwrap().stop();
    assert!(stats.cycles > 1000);
    b.server.take().unwrap().shutdown();
}

#[test]
fn two_psms_power_home_and_move_over_udp() {
    let mut b = bench(
        2,
        2,
        lockstep(),
        |k| ideal_sensors(10 + k as u64),
        |_| {},
        |l| l,
        LoopOptions::gated(),
    );
    let (mut a1, mut a2) = (b.arms[0].clone(), b.arms[1].clone());
    a1.state_command(StateCommand::Home).unwrap();
    a2.state_command(StateCommand::Home).unwrap();
    home(&mut a1);
    home(&mut a2);
    // move both at once, from two threads
    let goals = [
        [0.2, 0.1, 0.15, 0.0, 0.2, 0.0],
        [-0.3, -0.1, 0.1, 0.4, 0.0, 0.3],
    ];
    let hs: Vec<_> = [a1.clone(), a2.clone()]
        .into_iter()
        .zip(goals)
        .map(|(mut a, g)| {
            std::thread::spawn(move || {
                a.move_jp(&g).unwrap();
                wait_motion(&mut a);
                settle(&a, 0.4);
                a.measured_js().unwrap().position
            })
        })
        .collect();
    for (h, (g, plant)) in hs.into_iter().zip(goals.iter().zip(&b.plants)) {
        let q = h.join().unwrap();
        let truth = plant.truth();
        for j in 0..6 {
            assert!(
                (q[j] - g[j]).abs() < 2e-3,
                "joint {j}: {} vs {}",
                q[j],
                g[j]
            );
            assert!((truth.joints[j] - g[j]).abs() < 3e-3, "true joint {j}");
        }
    }
    b.port.take().unwrap().stop();
}

#[test]
fn ten_percent_loss_is_tolerated_and_disable_ends_safe() {
    let b = bench(
        3,
        1,
        lockstep(),
        |_| ideal_sensors(3),
        |_| {},
        |l| {
            Box::new(FaultInjector::new(
                l,
                FaultConfig {
                    loss: 0.10,
                    ..FaultConfig::none(42)
                },
            ))
        },
        LoopOptions::gated(),
    );
    let arm = &mut b.arms[0].clone();
    home(arm);
    let goal = [0.2, 0.2, 0.12, -0.3, 0.2, 0.1];
    arm.move_jp(&goal).unwrap();
    wait_motion(arm);
    settle(arm, 0.5);
    let q = arm.measured_js().unwrap().position;
    for j in 0..6 {
        assert!((q[j] - goal[j]).abs() < 3e-3, "joint {j}");
    }
    let s = arm.snapshot();
    assert!(
        s.failed_cycles > 100,
        "loss was injected ({} failed cycles)",
        s.failed_cycles
    );
    arm.state_command(StateCommand::Disable).unwrap();
    wait_for(arm, "disabled", Duration::from_secs(5), |s| {
        s.state == OperatingState::Disabled
    });
    wait_amps_off(&b, arm);
}

/// A `servo_cp` set point that the IK can only meet on another branch (the roll a full turn
/// back, past its limit) is refused before anything is sent: the PID would spin the tool to it
/// at full torque. A stream of small steps up to the limit is served.
#[test]
fn a_servo_cp_needing_the_roll_a_turn_back_is_refused() {
    let (_b, mut arm) = homed_arm(16);
    let arm = &mut arm;
    let upper = arm.configuration_js()[3].upper;
    let mut q = arm.setpoint_js().unwrap().position;
    q[3] = upper - 0.05;
    arm.move_jp(&q).unwrap();
    wait_motion(arm);
    let kin = *arm.kinematics();
    let mut q6 = [0.0; 6];
    q6.copy_from_slice(&q[..6]);
    // a small step back from the limit is a stream's step: served
    let mut near = q6;
    near[3] -= 0.01;
    arm.servo_cp(&kin.forward(&near))
        .expect("a small step is served");
    tick(arm, Duration::from_millis(5));
    // the same pose as 0.2 rad past the limit is only reachable a turn back
    let mut past = q6;
    past[3] = upper + 0.2;
    let e = arm.servo_cp(&kin.forward(&past)).unwrap_err();
    assert!(matches!(e, PsmError::Jump { .. }), "{e}");
    assert_eq!(mts_hal::Error::kind(&e), mts_hal::ErrorKind::LimitViolated);
    let text = e.to_string();
    assert!(
        text.contains("outer_roll") || text.contains("roll"),
        "{text}"
    );
    // nothing was sent: the roll's set point stayed where the stream left it
    let sp = arm.setpoint_js().unwrap().position;
    assert!((sp[3] - near[3]).abs() < 1e-3, "{} vs {}", sp[3], near[3]);
}

#[test]
fn stuck_encoder_faults_on_pot_mismatch() {
    let (b, mut arm) = homed_arm(4);
    let arm = &mut arm;
    b.plants[0].set_stuck_encoder(0, true);
    let mut g = arm.setpoint_js().unwrap().position;
    g[0] += 0.3;
    arm.move_jp(&g).unwrap();
    let f = fault_of(arm, Duration::from_secs(30));
    assert!(
        matches!(f, FaultReason::PotEncoderMismatch { actuator: 0, .. }),
        "{f}"
    );
    wait_amps_off(&b, arm);
    // motion commands now report the fault
    let e = arm.move_jp(&g).unwrap_err();
    assert_eq!(mts_hal::Error::kind(&e), mts_hal::ErrorKind::Fault);
}

#[test]
fn over_current_faults() {
    let (b, mut arm) = homed_arm(5);
    let arm = &mut arm;
    boards::lock(&b.sim)
        .rig_mut()
        .board_mut(0)
        .unwrap()
        .set_fault(
            1,
            AxisFault {
                current_offset_a: 2.5,
            },
        );
    let f = fault_of(arm, Duration::from_secs(30));
    assert!(
        matches!(
            f,
            FaultReason::OverCurrent { actuator: 1, .. }
                | FaultReason::FpgaCurrentTrip { actuator: 1 }
        ),
        "{f}"
    );
    wait_amps_off(&b, arm);
}

/// The arm configuration of the wall-clock tests. A loaded 2-core CI machine running this
/// binary's other tests beside them stalls the IO loop for tens of ms now and then: neither the
/// IO-period check nor the default 30 ms board watchdog may take that for the injected fault (CI
/// once saw `board 0 watchdog timeout` while homing, before the link was cut). 200 ms is well
/// under the injected 400 ms stall and inside the board's 341 ms maximum.
fn wall_cfg(c: &mut ArmConfig) {
    c.timing.bias_samples = 300;
    c.safety.io_period_factor = 20.0;
    c.timing.watchdog = 0.2;
}

#[test]
fn host_stall_longer_than_watchdog_faults_on_watchdog() {
    // the watchdog of `wall_cfg` (200 ms): the injected stall is twice as long
    let b = bench(
        6,
        1,
        ClockMode::Wall,
        |_| PsmPlantConfig::default(),
        wall_cfg,
        |l| l,
        LoopOptions::wall(),
    );
    let arm = &mut b.arms[0].clone();
    home(arm);
    b.port
        .as_ref()
        .unwrap()
        .inject_stall(Duration::from_millis(400));
    let f = fault_of(arm, Duration::from_secs(10));
    assert!(matches!(f, FaultReason::WatchdogTimeout { .. }), "{f}");
    wait_amps_off(&b, arm);
}

#[test]
fn link_death_faults_and_the_watchdog_turns_the_amps_off() {
    let mut switch = None;
    let b = bench(
        7,
        1,
        ClockMode::Wall,
        |_| PsmPlantConfig::default(),
        wall_cfg,
        |l| {
            let l = FaultInjector::new(l, FaultConfig::none(1));
            switch = Some(l.handle());
            Box::new(l)
        },
        LoopOptions::wall(),
    );
    let arm = &mut b.arms[0].clone();
    home(arm);
    assert!(!amps_off(&b.sim));
    switch.unwrap().cut();
    let f = fault_of(arm, Duration::from_secs(10));
    assert!(matches!(f, FaultReason::CommunicationLost { .. }), "{f}");
    wait_amps_off(&b, arm);
    assert!(boards::lock(&b.sim)
        .rig()
        .boards()
        .iter()
        .all(|b| b.watchdog_timed_out()));
}

/// One gated run of two PSMs with noisy sensors, served in `mode`: the loop only moves when
/// the test sleeps on the port's clock. Returns every measured joint position (as bits) sampled every 5 ms of
/// loop time, the loop time and the cycle count at the end.
fn gated_run(net: u8, mode: UdpMode) -> (Vec<u64>, Duration, u64) {
    gated_run_with(net, mode, None)
}

/// [`gated_run`] in the real-time protocol `protocol` (`None`: the default).
fn gated_run_with(
    net: u8,
    mode: UdpMode,
    protocol: Option<RtProtocol>,
) -> (Vec<u64>, Duration, u64) {
    let mut b = bench_with(
        net,
        2,
        lockstep(),
        Wiring::Udp(mode),
        |k| PsmPlantConfig {
            seed: 50 + k as u64,
            ..Default::default()
        },
        |_| {},
        |l| l,
        LoopOptions {
            protocol,
            ..LoopOptions::gated()
        },
    );
    let port = b.port.take().unwrap();
    assert_eq!(
        port.protocol(),
        protocol.unwrap_or(dvrk_driver::arm::psm::DEFAULT_PROTOCOL)
    );
    let clock = port.clock();
    let period = Duration::from_secs_f64(port.period());
    // the gate is closed: no cycle runs while nobody sleeps on the clock ...
    std::thread::sleep(Duration::from_millis(20));
    assert_eq!(clock.now(), Duration::ZERO);
    assert_eq!(port.stats().cycles, 0);
    // ... but commands are still taken (the controller enters POWERING at once)
    for a in b.arms.iter_mut() {
        a.state_command(StateCommand::Home).unwrap();
    }
    for a in &b.arms {
        let t0 = Instant::now();
        while a.snapshot().state != ArmState::Powering {
            assert!(t0.elapsed() < Duration::from_secs(10), "{:?}", a.snapshot());
            std::thread::sleep(Duration::from_millis(1));
        }
    }
    assert_eq!(clock.now(), Duration::ZERO);
    let mut trace = Vec::new();
    let sample = |arms: &mut [Psm], trace: &mut Vec<u64>| {
        for a in arms.iter_mut() {
            let js = a.measured_js().unwrap();
            trace.extend(js.position.iter().map(|v| v.to_bits()));
            trace.push(js.timestamp.as_nanos() as u64);
        }
    };
    let step = Duration::from_millis(5);
    let mut t = Duration::ZERO;
    while !b
        .arms
        .iter_mut()
        .all(|a| a.operating_state().unwrap().is_ready())
    {
        assert!(
            t < Duration::from_secs(60),
            "homing: {:?}",
            b.arms[0].snapshot()
        );
        t += step;
        clock.sleep_until(t);
        // time advances in whole periods, to the first cycle at or after the deadline
        let now = clock.now();
        assert!(now >= t && now < t + period, "{now:?} for {t:?}");
        sample(&mut b.arms, &mut trace);
    }
    let goals = [
        [0.2, 0.1, 0.15, 0.3, 0.2, -0.1],
        [-0.3, -0.1, 0.1, 0.4, 0.0, 0.3],
    ];
    for (a, g) in b.arms.iter_mut().zip(goals) {
        a.move_jp(&g).unwrap();
    }
    let counted = |port: &IoPort| {
        // the loop's count of cycles as soon as a sleep on its clock returns: every cycle
        // before `now()` (the loop stores its statistics before it publishes its time)
        let k = (clock.now().as_secs_f64() / port.period()).round() as u64;
        assert_eq!(port.stats().cycles, k, "at {:?}", clock.now());
    };
    for _ in 0..300 {
        t += step;
        port.advance_to(t);
        counted(&port);
        sample(&mut b.arms, &mut trace);
    }
    for _ in 0..200 {
        port.advance_cycles(1);
        counted(&port);
    }
    port.advance_cycles(7);
    counted(&port);
    sample(&mut b.arms, &mut trace);
    let end = clock.now();
    let stats = port.stop();
    // the arms moved: the runs compare something
    let q = b.arms[1].measured_js().unwrap().position;
    assert!((q[0] + 0.3).abs() < 0.01, "PSM2 yaw {}", q[0]);
    (trace, end, stats.cycles)
}

#[test]
fn gated_clock_is_deterministic() {
    // two runs on one wildcard socket each: the same bits. (One socket keeps the host's
    // packets in the order sent. With one socket per board, a board's write and another
    // board's read travel on different sockets, and on a loaded machine the read can be
    // served first: the write then lands a cycle later and the runs drift apart. The dVRK's
    // writes carry no answer to wait for, so per-board serving is deterministic only while
    // packets arrive in order; CI's loaded 2-core runner showed it.)
    let (a, ta, ca) = gated_run(11, UdpMode::LibraryCompatible);
    let (b, tb, cb) = gated_run(12, UdpMode::LibraryCompatible);
    assert_eq!((ta, ca), (tb, cb));
    assert_eq!(a.len(), b.len());
    let first = a.iter().zip(&b).position(|(x, y)| x != y);
    assert_eq!(first, None, "runs differ at sample {first:?}");
}

#[test]
fn the_three_protocols_give_the_same_bits() {
    // on the lockstep clock every board is sampled at the cycle's time whether it is read on
    // its own (srw, srbw) or latched into the hub by the broadcast query (bqrw, the default),
    // and a cycle's writes take effect together: the same run, bit for bit
    let (a, ta, ca) = gated_run_with(17, UdpMode::LibraryCompatible, None);
    assert_eq!(DEFAULT_PROTOCOL, RtProtocol::BroadcastQueryReadWrite);
    for (net, p) in [
        (18, RtProtocol::SequentialReadBroadcastWrite),
        (19, RtProtocol::SequentialReadWrite),
    ] {
        let (b, tb, cb) = gated_run_with(net, UdpMode::LibraryCompatible, Some(p));
        assert_eq!((ta, ca), (tb, cb), "{p}");
        assert_eq!(a.len(), b.len(), "{p}");
        let first = a.iter().zip(&b).position(|(x, y)| x != y);
        assert_eq!(first, None, "{p}: differs from bqrw at sample {first:?}");
    }
}

/// Homes PSM1 of `b`, moves it in joint space and checks the measured joints and the plant's.
fn home_and_move(b: &mut Bench) {
    let arm = &mut b.arms[0].clone();
    home(arm);
    let goal = [0.25, -0.15, 0.13, 0.4, -0.2, 0.3];
    arm.move_jp(&goal).unwrap();
    wait_motion(arm);
    settle(arm, 0.4);
    let q = arm.measured_js().unwrap().position;
    let truth = b.plants[0].truth();
    for j in 0..6 {
        assert!(
            (q[j] - goal[j]).abs() < 2e-3,
            "joint {j}: {} vs {}",
            q[j],
            goal[j]
        );
        assert!((truth.joints[j] - goal[j]).abs() < 3e-3, "true joint {j}");
    }
    arm.state_command(StateCommand::Disable).unwrap();
    wait_for(arm, "disabled", Duration::from_secs(5), |s| {
        s.state == OperatingState::Disabled
    });
    wait_amps_off(b, arm);
}

#[test]
fn psm_homes_and_moves_through_the_firewire_bridge_udpfw() {
    let mut b = bench_with(
        14,
        1,
        lockstep(),
        Wiring::UdpBridge,
        |_| ideal_sensors(21),
        |_| {},
        |l| l,
        LoopOptions::gated(),
    );
    let port = b.port.as_ref().unwrap();
    assert!(
        matches!(port.discovery().topology, Topology::Bridge { .. }),
        "{:?}",
        port.discovery()
    );
    assert!(port.transport().contains("udp"), "{}", port.transport());
    home_and_move(&mut b);
    let stats = b.port.take().unwrap().stop();
    assert_eq!(stats.io.wrong_board, 0, "{:?}", stats.io);
}

#[test]
fn psm_homes_and_moves_over_raw_ethernet_eth_in_a_netns() {
    let r = hil_tests::netns::in_netns(|_| -> Result<(), String> {
        use hil_tests::netns::ip;
        if !(ip(&[
            "link", "add", "simA", "type", "veth", "peer", "name", "hostB",
        ]) && ip(&["link", "set", "simA", "up"])
            && ip(&["link", "set", "hostB", "up"]))
        {
            return Err("cannot create a veth pair".into());
        }
        let mut b = bench_with(
            15,
            1,
            lockstep(),
            Wiring::Raw,
            |_| ideal_sensors(22),
            |_| {},
            |l| l,
            LoopOptions::gated(),
        );
        let port = b.port.as_ref().unwrap();
        assert_eq!(port.discovery().topology, Topology::EthernetOnly);
        assert!(port.transport().contains("hostB"), "{}", port.transport());
        home_and_move(&mut b);
        let stats = b.port.take().unwrap().stop();
        assert_eq!(stats.io.wrong_board, 0, "{:?}", stats.io);
        Ok(())
    });
    match r {
        Ok(Ok(())) => {}
        Ok(Err(reason)) | Err(reason) => println!("skipping the arm over raw Ethernet: {reason}"),
    }
}
