//! The dVRK-driver arm backend of the main job: two PSMs driven by `dvrk_driver::arm` over a
//! real transport (UDP loopback by default) to simulated Rev 9 QLA boards whose registers are
//! driven by the PSM plant.
//!
//! [`DriverLab::start`] builds the rig of the report's set-up from the arms' real dVRK IO files
//! ([`lab_arm_configs`]: PSM1 s/n 28007 on boards 6 and 7, PSM2 s/n 27374 on boards 8 and 9, by
//! default; the driver and the plants use the same files): Ethernet-only, addressed at
//! `base + id` as on a real rig and served by one wildcard socket on a port of the rig's own,
//! [`udp_port`]; or, with [`LabPort::UdpBridge`], the FireWire bridge: the host talks to the hub
//! board at `base`, which forwards to the others by node id. It wraps the host's transport in
//! the fault injector and the pcap writer when asked ([`LabSpec::faults`], [`LabSpec::pcap`]),
//! attaches a
//! [`PsmPlant`](crate::plant::PsmPlant) to each arm's channels, starts the driver's IO loop
//! (`IoPort`) on the gated lockstep clock, powers, biases and homes both arms and moves each
//! tool tip to where the task starts. The state machine then drives the two [`Psm`]s through
//! the HAL like any other arm; the runner reads the *true* tool tip from each plant (not what
//! the driver believes) to move the needle in the world.
//!
//! Faults of the lab itself ([`LabEvent`], [`LabSpec::events`]) are played at their task time
//! by [`DriverLab::run_events`], between two cycles of the gated loop (so a run is still
//! deterministic): a host stall (the IO loop stops; the boards' lockstep clock lets the same time
//! pass without it, so their watchdogs trip as on a real rig) and a board reboot (power-up
//! state, encoders back at their preload, FireWire bus generation + 1). What each did to the
//! boards is recorded in [`IoReport::events`], and each arm's faults and homings in
//! [`IoReport::arms`].
//!
//! Kinematic error on this backend is physical: each plant's true joints are its sensed joints
//! plus seeded offsets ([`joint_offsets`]), so the driver's forward kinematics is wrong by
//! about the requested tool-tip error, as on a real rig; on top of that come the plant's pot
//! offsets and noise (the bias from the pots) and encoder quantisation.

use crate::boards::{
    self, BoardConfig, ClockMode, Rig, RigConfig, RigError, ServerHandle, SharedSim, UdpConfig,
    UdpMode,
};
use crate::plant::{attach_psm, ArmErrorModel, PlantHandle, PsmPlantConfig, PSM_ACTUATORS};
use dvrk_driver::arm::config::ConfigError;
use dvrk_driver::arm::psm::{IoPort, LoopOptions, PortClock, Psm, StartError};
use dvrk_driver::arm::ArmConfig;
use dvrk_driver::board::port::Port;
use dvrk_driver::transport::fault::{FaultConfig, FaultHandle, FaultInjector, FaultStats};
use dvrk_driver::transport::pcap::PcapWriter;
use dvrk_driver::transport::udp::UdpTransport;
use dvrk_driver::transport::{self, Transport};
use mts_hal::{Arm, Clock, Gripper, HalError, OperatingState, StateCommand};
use nalgebra::Isometry3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::net::Ipv4Addr;
use std::path::PathBuf;
use std::sync::{Arc, Mutex, OnceLock};
use std::time::Duration;

/// The two arms' configurations, each the driver's and its plant's (one source of truth): the
/// IO file of `io_configs` whose robot is the arm's name (sawRobotIO1394 JSON v6 or XML v4/v5;
/// kinematic, tool and PID from the built-in dVRK share copies), else the repo's copy of the
/// real arm's file ([`ArmConfig::bundled_psm`]: PSM1 s/n 28007 on boards 6 and 7, PSM2 s/n
/// 27374 on boards 8 and 9).
///
/// # Errors
/// [`DriverLabError::Config`] for a file that does not load or is not a PSM, or an arm name
/// with neither a file nor a bundled one.
pub fn lab_arm_configs(
    names: &[String],
    io_configs: &[std::path::PathBuf],
) -> Result<Vec<ArmConfig>, DriverLabError> {
    use dvrk_driver::config::io::IoConfig;
    let mut loaded = Vec::new();
    for p in io_configs {
        let io = IoConfig::from_file(p).map_err(ConfigError::from)?;
        loaded.push((p, io));
    }
    let mut out = Vec::new();
    for n in names {
        let given = loaded.iter().find(|(_, io)| io.robot(Some(n)).is_some());
        let cfg = match given {
            Some((p, _)) => ArmConfig::from_io_file(p, Some(n))?,
            None => ArmConfig::bundled_psm(n).ok_or_else(|| ConfigError::Invalid {
                file: "--io-config".into(),
                field: n.clone(),
                reason: "no IO file names this arm and none is bundled".into(),
            })?,
        };
        out.push(cfg);
    }
    Ok(out)
}

/// Insertion depth at which the tool-tip error of a yaw/pitch offset is computed, m (the tips of
/// the task sit about this far below the remote centre of motion).
const LEVER_M: f64 = 0.13;

/// Simulated time the set-up (power, bias, homing, move to the start) may take, s.
const SETUP_BUDGET_S: f64 = 60.0;

/// Real time: the arms fault on an averaged IO period above this many periods (the dVRK's
/// check is 2×, kept on the lockstep clock, where the period is exact). On this project's
/// shared 2-core virtual machine, whose kernel does not preempt (`PREEMPT_NONE`), a SCHED_FIFO
/// IO thread is woken up to 8–10 ms late while another process is in a long system call or
/// page fault; ten such cycles in a row (a compiler writing its output) put the 64-cycle
/// average above 2× with no stall of the loop itself (BENCHMARKS.md, "Real time"). The same
/// limit as `mts_crtk::sim::SIM_IO_PERIOD_FACTOR`. The boards' 30 ms watchdog is unchanged.
pub const REAL_TIME_IO_PERIOD_FACTOR: f64 = 5.0;

/// Real time: how long the host's UDP receive polls for an answer before it sleeps
/// ([`UdpTransport::set_spin`]): an answer takes 30–60 µs on loopback.
const REAL_TIME_READ_SPIN: Duration = Duration::from_micros(150);

/// Why the driver lab could not be set up.
#[derive(Debug, thiserror::Error)]
pub enum DriverLabError {
    /// The simulated rig refused its boards or a plant's channels.
    #[error("simulated rig: {0}")]
    Rig(#[from] RigError),
    /// A UDP socket could not be opened (server or driver side).
    #[error("UDP on {base}: {error}")]
    Udp {
        /// Base address of the rig.
        base: Ipv4Addr,
        /// The OS error.
        error: std::io::Error,
    },
    /// The driver's IO loop refused its configuration.
    #[error("IO loop: {0}")]
    Start(#[from] StartError),
    /// The host transport could not be opened (pcap file, socket).
    #[error("transport: {0}")]
    Transport(#[from] transport::Error),
    /// An arm's configuration files.
    #[error("configuration: {0}")]
    Config(#[from] ConfigError),
    /// An arm did not reach a state during the set-up.
    #[error(
        "{arm}: {what} not reached within {budget_s} s simulated (state {state:?}{})",
        fault.as_ref().map(|f| format!(": {f}")).unwrap_or_default()
    )]
    NotReached {
        /// Arm name.
        arm: String,
        /// What was waited for.
        what: &'static str,
        /// The budget, simulated s.
        budget_s: f64,
        /// The arm's state at the end.
        state: OperatingState,
        /// Its fault, in words, when the state is FAULT.
        fault: Option<String>,
    },
    /// An arm refused a command during the set-up.
    #[error("{arm}: {error}")]
    Arm {
        /// Arm name.
        arm: String,
        /// The HAL error (kind and text kept).
        error: HalError,
    },
}

/// Seeded joint offsets (true = sensed + offset) giving a tool-tip error of about
/// `(linear m, angular rad)` per axis (1σ): yaw and pitch by `linear / 0.13 m` (the lever of the
/// task's insertion depth), insertion by `linear`, the three wrist joints by `angular`; the jaw
/// has none.
pub fn joint_offsets(rng: &mut ChaCha8Rng, (linear, angular): (f64, f64)) -> [f64; PSM_ACTUATORS] {
    let mut out = [0.0; PSM_ACTUATORS];
    let sd = [
        linear / LEVER_M,
        linear / LEVER_M,
        linear,
        angular,
        angular,
        angular,
        0.0,
    ];
    for (o, s) in out.iter_mut().zip(sd) {
        if let Ok(n) = Normal::new(0.0, s.abs()) {
            *o = n.sample(rng);
        }
    }
    out
}

/// A loopback base address for a rig, 127.X.Y.100 with X in 100..=199, away from the addresses
/// the test suite uses (127.0.*.*). `slot` picks one of 25 600; [`DriverLab::start_free`] walks
/// the slots from one derived from the process id and the trial until the sockets bind, so
/// parallel jobs and parallel processes each get their own boards.
pub fn base_address(slot: usize) -> Ipv4Addr {
    let slot = slot % 25_600;
    Ipv4Addr::new(127, 100 + (slot / 256) as u8, (slot % 256) as u8, 100)
}

/// The UDP port of the rig at `base` (56000..=64999, one per base address slot): the servers
/// bind the wildcard address, so each rig needs its own port.
pub fn udp_port(base: Ipv4Addr) -> u16 {
    let o = base.octets();
    56_000 + ((o[1] as u32 * 256 + o[2] as u32) % 9_000) as u16
}

/// How the host reaches the simulated boards (the dVRK's port kinds that a lab on one machine
/// can serve).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
pub enum LabPort {
    /// `udp`: Ethernet-only, board *n* at base + n.
    #[default]
    Udp,
    /// `udpfw`: the FireWire bridge: Ethernet to the hub board at base, which forwards to the
    /// others over (simulated) FireWire by node id.
    UdpBridge,
}

impl std::str::FromStr for LabPort {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s.split(':').next().unwrap_or("") {
            "udp" => Ok(Self::Udp),
            "udpfw" => Ok(Self::UdpBridge),
            other => Err(format!(
                "--port {other:?}: the simulated rig serves udp (Ethernet-only) or udpfw (the \
                 FireWire bridge); raw Ethernet (eth:) needs an interface pair: see \
                 `mts-sim boards --port`"
            )),
        }
    }
}

/// A clock handed to the fault injector before the IO loop (whose clock it is) exists.
#[derive(Clone, Default)]
struct LateClock(Arc<OnceLock<PortClock>>);

impl Clock for LateClock {
    fn now(&self) -> Duration {
        self.0.get().map_or(Duration::ZERO, |c| c.now())
    }
    fn sleep_until(&self, deadline: Duration) {
        if let Some(c) = self.0.get() {
            c.sleep_until(deadline);
        }
    }
}

/// A fault of the lab played during the task ([`LabSpec::events`]).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LabEvent {
    /// When, s after the task starts (task time).
    pub at: f64,
    /// What.
    pub kind: LabEventKind,
}

/// What a [`LabEvent`] does.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub enum LabEventKind {
    /// The host's IO loop stops for this long, s (no reads, no writes); the boards' time
    /// passes without it.
    HostStall {
        /// Duration, s.
        seconds: f64,
    },
    /// A board reboots (power-up state, encoders at their preload, bus generation + 1).
    BoardReboot {
        /// Board id.
        board: u8,
    },
}

impl LabEventKind {
    /// Checks the values; the reason names the field.
    ///
    /// # Errors
    /// A non-finite or negative stall.
    pub fn validate(&self) -> Result<(), String> {
        match self {
            LabEventKind::HostStall { seconds } if !(seconds.is_finite() && *seconds >= 0.0) => {
                Err(format!("HostStall.seconds {seconds}: not a duration"))
            }
            _ => Ok(()),
        }
    }
}

/// One board right after a [`LabEvent`], as the simulated rig saw it.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct BoardAfterEvent {
    /// Board id.
    pub board: u8,
    /// Its watchdog period, s.
    pub watchdog_period: f64,
    /// When its watchdog cut the amplifiers, s after the host's last write to it (`None`: it
    /// did not trip).
    pub watchdog_tripped_after: Option<f64>,
    /// Every amplifier of the board is off.
    pub amps_off: bool,
}

/// A [`LabEvent`] as played.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LabEventRecord {
    /// The event.
    pub event: LabEvent,
    /// The IO loop's time when it was played, s.
    pub loop_time: f64,
    /// What it did, in words.
    pub what: String,
    /// The boards right after it (lockstep clock; empty on the wall clock, where a stall
    /// happens later, in the IO thread).
    pub boards: Vec<BoardAfterEvent>,
}

/// An arm at the end of a trial, as the driver reported it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ArmRecord {
    /// Arm name.
    pub name: String,
    /// The controller's state at the end.
    pub state: dvrk_driver::arm::control::ArmState,
    /// Its fault at the end, in words.
    pub fault: Option<String>,
    /// Faults over the trial.
    pub faults: u32,
    /// Homings (encoder biasing from the pots) over the trial, the set-up's included.
    pub homings: u32,
}

/// The IO loop's health over a trial, for the report.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct IoReport {
    /// The host transport as the driver describes it (e.g. `fault(pcap(udp:…))`).
    pub transport: String,
    /// The real-time protocol the IO loop ran, by the dVRK's name (e.g.
    /// `broadcast-query-read-write`).
    #[serde(default)]
    pub protocol: String,
    /// IO cycles run.
    pub cycles: u64,
    /// Wall clock: cycles whose work ended after the next deadline.
    pub missed_deadlines: u64,
    /// Cycles with at least one failed board read.
    pub failed_cycles: u64,
    /// Wall clock: 99th-percentile start lateness, s.
    pub jitter_p99: f64,
    /// Wall clock: the cycles' periods and read times, and the slowest cycles (what tells a
    /// stall of the IO loop from slow answers of the boards).
    #[serde(default)]
    pub periods: dvrk_driver::arm::PeriodStats,
    /// What the board layer counted (retries, rejected and stale answers, watchdog events, …).
    pub health: dvrk_driver::arm::psm::IoHealth,
    /// Faults injected (zero without `--faults`).
    pub injected: InjectedFaults,
    /// What the IO thread could not get of the real-time mode (priority, locked memory).
    pub realtime_note: Option<String>,
    /// The lab's faults played during the task ([`LabSpec::events`]).
    #[serde(default)]
    pub events: Vec<LabEventRecord>,
    /// Each arm at the end.
    #[serde(default)]
    pub arms: Vec<ArmRecord>,
}

/// [`FaultStats`] for the report.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct InjectedFaults {
    /// Requests dropped.
    pub dropped_tx: u64,
    /// Answers dropped.
    pub dropped_rx: u64,
    /// Answers duplicated.
    pub duplicated: u64,
    /// Answers reordered.
    pub reordered: u64,
    /// Answers delayed.
    pub delayed: u64,
    /// Payloads with a flipped bit (either direction).
    pub corrupted: u64,
}

impl From<FaultStats> for InjectedFaults {
    fn from(f: FaultStats) -> Self {
        Self {
            dropped_tx: f.dropped_tx,
            dropped_rx: f.dropped_rx,
            duplicated: f.duplicated,
            reordered: f.reordered,
            delayed: f.delayed,
            corrupted: f.corrupted_tx + f.corrupted_rx,
        }
    }
}

/// Two simulated PSMs behind the dVRK driver. Dropping it stops the IO loop, then the servers.
pub struct DriverLab {
    port: Option<IoPort>,
    faults: Option<FaultHandle>,
    server_note: Option<String>,
    server: Option<ServerHandle>,
    plants: [PlantHandle; 2],
    arms: Vec<Psm>,
    /// Clones of the arms, for the report (the task holds the others).
    watch: Vec<Psm>,
    clock: PortClock,
    base: Ipv4Addr,
    sim: SharedSim,
    /// Events not yet played (sorted by time) and those played.
    events: Mutex<(Vec<LabEvent>, Vec<LabEventRecord>)>,
}

impl std::fmt::Debug for DriverLab {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("DriverLab")
            .field("base", &self.base)
            .finish_non_exhaustive()
    }
}

/// What a [`DriverLab`] is built with.
#[derive(Debug, Clone)]
pub struct LabSpec {
    /// Arm names (right = PSM1 on boards 6/7, left = PSM2 on boards 8/9).
    pub names: [String; 2],
    /// Seed of the plants' noise and joint offsets.
    pub seed: u64,
    /// Tool-tip error of each arm, (m, rad) 1σ per axis, realised as joint offsets.
    pub kinematic_error: (f64, f64),
    /// The pose-varying error sources of each arm's plant (drawn per arm).
    pub arm_errors: ArmErrorModel,
    /// Where each arm's tool tip starts, in its base frame (as the driver reports it).
    pub start_in_base: [Isometry3<f64>; 2],
    /// Each arm's jaw angle at the start, rad.
    pub jaws: [f64; 2],
    /// Top speed of the set-up moves, m/s.
    pub speed: f64,
    /// Boards and IO loop on the wall clock (1.5 kHz) instead of the gated lockstep clock.
    pub real_time: bool,
    /// The IO loop's real-time protocol (`None`: the dVRK's default where supported,
    /// [`LoopOptions::protocol`]).
    pub protocol: Option<dvrk_driver::board::rt::RtProtocol>,
    /// How the host reaches the boards.
    pub port: LabPort,
    /// Faults injected between the driver and the boards (`None`: none).
    pub faults: Option<FaultConfig>,
    /// Capture every packet of the arms' port to this pcap file.
    pub pcap: Option<PathBuf>,
    /// IO files of the arms (`--io-config`; see [`lab_arm_configs`]); empty: the real files.
    pub io_configs: Vec<std::path::PathBuf>,
    /// The lab's faults to play during the task (host stalls, board reboots).
    pub events: Vec<LabEvent>,
}

impl DriverLab {
    /// Builds the rig at `base`, starts the IO loop, homes both arms and moves them to the
    /// start of `spec`.
    ///
    /// # Errors
    /// [`DriverLabError`] naming the part that failed.
    pub fn start(spec: &LabSpec, base: Ipv4Addr) -> Result<Self, DriverLabError> {
        let LabSpec {
            names,
            seed,
            kinematic_error,
            arm_errors,
            start_in_base,
            jaws,
            speed,
            real_time,
            protocol,
            port: lab_port,
            faults,
            pcap,
            io_configs,
            events,
        } = spec.clone();
        let mut events = events;
        events.sort_by(|a, b| a.at.total_cmp(&b.at));
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ 0x7073_6d5f_6f66_6673);
        let mut cfgs = lab_arm_configs(&names, &io_configs)?;
        for c in &mut cfgs {
            // the jaw squeezes the needle's wire (the plant's jaw stops on it): with the
            // default gains the squeeze (≈ 0.3 N·m) would saturate disks 3 and 4 (0.67 A,
            // 0.34 N·m) and leave the wrist's yaw without authority; the lab's jaw gains
            // keep it at about half the disks' current
            if let Some(jaw) = c.pid.get_mut(PSM_ACTUATORS - 1) {
                jaw.kp = 0.5;
                jaw.integral_limit = 0.02;
            }
            if real_time {
                c.safety.io_period_factor =
                    c.safety.io_period_factor.max(REAL_TIME_IO_PERIOD_FACTOR);
            }
        }
        let period = cfgs[0].timing.period;
        let board_cfgs = cfgs.iter().flat_map(BoardConfig::for_arm).collect();
        let rig_cfg = match lab_port {
            LabPort::Udp => RigConfig::ethernet_only(board_cfgs),
            LabPort::UdpBridge => RigConfig::bridge(board_cfgs),
        };
        let mut rig = Rig::new(rig_cfg)?;
        let mut plant = |k: usize, rng: &mut ChaCha8Rng| {
            let offsets = joint_offsets(rng, kinematic_error);
            // the pots' calibration error biases the encoders (`arm_errors.pot_bias_fraction`
            // of the pot tolerance; none in the `today` profile: the kinematic error asked for
            // is then the joint offsets alone), plus compliance, backlash, coupling, jaw zero
            let errors = arm_errors.realise(&cfgs[k], rng);
            let cfg = PsmPlantConfig {
                joint_offsets: offsets,
                seed: seed.wrapping_mul(31).wrapping_add(k as u64),
                ..PsmPlantConfig::default()
            }
            .with_errors(&errors);
            attach_psm(&mut rig, &cfgs[k], cfg)
        };
        let plants = [plant(0, &mut rng)?, plant(1, &mut rng)?];
        let (board_clock, mut loop_clock) = if real_time {
            (
                ClockMode::Wall,
                LoopOptions {
                    realtime: true,
                    ..LoopOptions::wall()
                },
            )
        } else {
            (
                ClockMode::Lockstep {
                    period: Duration::from_secs_f64(period),
                },
                LoopOptions::gated(),
            )
        };
        loop_clock.protocol = protocol;
        let sim = boards::shared(rig, board_clock);
        let sim_handle = sim.clone();
        let udp = |error| DriverLabError::Udp { base, error };
        // one wildcard socket (the dVRK library's addressing, boards told apart by destination
        // address): it keeps the host's packets in the order sent, which the gated clock's
        // determinism needs; per-board sockets can reorder a write and a read under load
        let ucfg = UdpConfig {
            base,
            port: udp_port(base),
            mode: UdpMode::LibraryCompatible,
        };
        let server = boards::serve_udp(&sim, ucfg).map_err(udp)?;
        // real time: the simulated boards must not be descheduled longer than their watchdog
        // (a real FPGA never is), nor the IO loop (which asks for itself)
        let server_note = if real_time {
            server.set_realtime_priority(dvrk_driver::arm::psm::IO_THREAD_PRIORITY)
        } else {
            None
        };
        let mut host = UdpTransport::new(base, ucfg.port).map_err(|e| match e {
            transport::Error::Io { source, .. } => DriverLabError::Udp {
                base,
                error: source,
            },
            e => DriverLabError::Transport(e),
        })?;
        if real_time {
            host.set_spin(REAL_TIME_READ_SPIN);
        }
        if lab_port == LabPort::UdpBridge {
            loop_clock.topology = Some(transport::Topology::Bridge { hub: None });
        }
        // the wire (pcap) innermost, then the faults: the capture shows what really travelled
        let mut t: Box<dyn Transport + Send> = Box::new(host);
        if let Some(path) = &pcap {
            let f = std::fs::File::create(path).map_err(|source| transport::Error::Io {
                op: "create pcap file",
                source,
            })?;
            t = Box::new(PcapWriter::new(t, std::io::BufWriter::new(f))?);
        }
        let late = LateClock::default();
        let mut fault_handle = None;
        if let Some(cfg) = faults.filter(|f| !f.is_none()) {
            let cfg = FaultConfig {
                seed: cfg.seed ^ seed,
                ..cfg
            };
            let inj = FaultInjector::with_clock(t, cfg, late.clone());
            fault_handle = Some(inj.handle());
            t = Box::new(inj);
        }
        let (port, arms) = IoPort::start(Port::new(t), cfgs, loop_clock)?;
        let clock = port.clock();
        let _ = late.0.set(clock.clone());
        let mut lab = Self {
            server_note,
            faults: fault_handle,
            port: Some(port),
            server: Some(server),
            plants,
            watch: arms.clone(),
            arms,
            clock,
            base,
            sim: sim_handle,
            events: Mutex::new((events, Vec::new())),
        };
        lab.prepare(start_in_base, jaws, speed)?;
        Ok(lab)
    }

    /// [`DriverLab::start`] on the first free loopback base address from a slot derived from
    /// the process id and `trial` (up to 64 tries).
    ///
    /// # Errors
    /// As [`DriverLab::start`]; [`DriverLabError::Udp`] when no address was free.
    pub fn start_free(spec: &LabSpec, trial: usize) -> Result<Self, DriverLabError> {
        let first = (std::process::id() as usize).wrapping_mul(97) + trial * 7;
        let mut last = None;
        for k in 0..64 {
            let base = base_address(first + k * 131);
            match Self::start(spec, base) {
                Err(DriverLabError::Udp { base, error })
                    if error.kind() == std::io::ErrorKind::AddrInUse =>
                {
                    last = Some(DriverLabError::Udp { base, error });
                }
                other => return other,
            }
        }
        Err(last.unwrap_or(DriverLabError::Udp {
            base: base_address(first),
            error: std::io::ErrorKind::AddrInUse.into(),
        }))
    }

    /// Power, bias, home, then move to the start poses and jaw angles.
    fn prepare(
        &mut self,
        start_in_base: [Isometry3<f64>; 2],
        jaws: [f64; 2],
        speed: f64,
    ) -> Result<(), DriverLabError> {
        self.each_arm(|_, arm| arm.state_command(StateCommand::Home))?;
        self.wait_all("homed", |s| s.is_ready())?;
        let limits = mts_hal::TrajectoryLimits {
            linear_speed: speed.max(0.01) * 2.0,
            angular_speed: 1.0,
            joint_speed_ratio: 1.0,
        };
        self.each_arm(|i, arm| {
            arm.set_trajectory_limits(limits)?;
            arm.move_cp(&start_in_base[i])
        })?;
        self.wait_all("start pose", |s| !s.is_busy)?;
        self.each_arm(|i, arm| arm.jaw_move_jp(jaws[i]))?;
        self.wait_all("jaw", |s| !s.is_busy)?;
        // let the PID settle on the final set points
        let t = self.clock.now();
        self.clock.sleep_until(t + Duration::from_millis(300));
        Ok(())
    }

    /// Sends `command` to each arm, naming the arm that refuses.
    fn each_arm(
        &mut self,
        mut command: impl FnMut(usize, &mut Psm) -> Result<(), <Psm as mts_hal::ErrorType>::Error>,
    ) -> Result<(), DriverLabError> {
        for (i, arm) in self.arms.iter_mut().enumerate() {
            command(i, arm).map_err(|e| DriverLabError::Arm {
                arm: arm.name().to_string(),
                error: HalError::from_error(&e),
            })?;
        }
        Ok(())
    }

    fn wait_all(
        &mut self,
        what: &'static str,
        done: impl Fn(&mts_hal::OperatingStatus) -> bool,
    ) -> Result<(), DriverLabError> {
        let deadline = self.clock.now() + Duration::from_secs_f64(SETUP_BUDGET_S);
        loop {
            let mut all = true;
            for arm in &mut self.arms {
                let s = arm.operating_state().map_err(|e| DriverLabError::Arm {
                    arm: arm.name().to_string(),
                    error: HalError::from_error(&e),
                })?;
                if s.state == OperatingState::Fault || self.clock.now() > deadline {
                    return Err(DriverLabError::NotReached {
                        arm: arm.name().to_string(),
                        what,
                        budget_s: SETUP_BUDGET_S,
                        state: s.state,
                        fault: arm.snapshot().fault.map(|f| f.to_string()),
                    });
                }
                all &= done(&s);
            }
            if all {
                return Ok(());
            }
            let t = self.clock.now();
            self.clock.sleep_until(t + Duration::from_millis(10));
        }
    }

    /// The two arms (right = PSM1, left = PSM2), to hand to the state machine.
    pub fn take_arms(&mut self) -> Vec<Psm> {
        std::mem::take(&mut self.arms)
    }

    /// The IO loop's (lockstep) clock: the task's clock on this backend.
    pub fn clock(&self) -> PortClock {
        self.clock.clone()
    }

    /// Plays every [`LabEvent`] due at task time `task_time` (s) that was not played yet. Call
    /// it between two steps of the task (the gated loop then waits at its horizon, so the
    /// event falls between the same two cycles on every run).
    pub fn run_events(&self, task_time: f64) {
        let mut g = self.events.lock().unwrap_or_else(|e| e.into_inner());
        while g.0.first().is_some_and(|e| e.at <= task_time) {
            let e = g.0.remove(0);
            let rec = self.play(e);
            g.1.push(rec);
        }
    }

    fn play(&self, event: LabEvent) -> LabEventRecord {
        let loop_time = self.clock.now().as_secs_f64();
        let mut boards_after = Vec::new();
        let what = match event.kind {
            LabEventKind::HostStall { seconds } => {
                let d = Duration::from_secs_f64(seconds.max(0.0));
                let mut g = boards::lock(&self.sim);
                let virtual_clock = matches!(g.clock(), boards::RigClock::Lockstep(_));
                g.host_stall(d);
                if virtual_clock {
                    boards_after = g
                        .rig()
                        .boards()
                        .iter()
                        .map(|b| BoardAfterEvent {
                            board: b.id(),
                            watchdog_period: b.watchdog_period().as_secs_f64(),
                            watchdog_tripped_after: b
                                .watchdog_tripped_at()
                                .filter(|t| *t >= b.last_write())
                                .map(|t| (t - b.last_write()).as_secs_f64()),
                            amps_off: (0..b.axes()).all(|a| !b.amp_on(a)),
                        })
                        .collect();
                }
                drop(g);
                if let Some(p) = &self.port {
                    p.inject_stall(d);
                }
                format!("host stall of {:.0} ms", seconds * 1e3)
            }
            LabEventKind::BoardReboot { board } => {
                let mut g = boards::lock(&self.sim);
                let before = g.rig().fw_generation();
                match g.rig_mut().reboot_board(board) {
                    Ok(after) => {
                        format!("board {board} rebooted (bus generation {before} → {after})")
                    }
                    Err(e) => format!("board {board} not rebooted: {e}"),
                }
            }
        };
        LabEventRecord {
            event,
            loop_time,
            what,
            boards: boards_after,
        }
    }

    /// The IO loop's health so far (or at its stop).
    pub fn io_report(&self) -> IoReport {
        let Some(p) = &self.port else {
            return IoReport::default();
        };
        let (stats, transport, note) = (p.stats(), p.transport().to_string(), p.realtime_note());
        IoReport {
            transport,
            protocol: p.protocol().name().to_string(),
            cycles: stats.cycles,
            missed_deadlines: stats.missed_deadlines,
            failed_cycles: stats.failed_cycles,
            jitter_p99: stats.jitter_p99,
            periods: stats.periods,
            health: stats.io,
            injected: self
                .faults
                .as_ref()
                .map(|f| f.stats().into())
                .unwrap_or_default(),
            realtime_note: match (note, &self.server_note) {
                (Some(a), Some(b)) => Some(format!("{a}; {b}")),
                (a, b) => a.or_else(|| b.clone()),
            },
            events: self
                .events
                .lock()
                .unwrap_or_else(|e| e.into_inner())
                .1
                .clone(),
            arms: self
                .watch
                .iter()
                .map(|a| {
                    let s = a.snapshot();
                    ArmRecord {
                        name: a.name().to_string(),
                        state: s.state,
                        fault: s.fault.map(|f| f.to_string()),
                        faults: s.faults,
                        homings: s.homings,
                    }
                })
                .collect(),
        }
    }

    /// Change the injected faults while the task runs (a lab started without faults has no
    /// injector: `false`).
    pub fn set_faults(&self, cfg: FaultConfig) -> bool {
        match &self.faults {
            Some(f) => {
                f.set_config(cfg);
                true
            }
            None => false,
        }
    }

    /// Tells arm `i`'s plant where the needle's wire is between its jaws (the world's
    /// [`jaw_obstacle`](crate::world::World::jaw_obstacle)).
    pub fn set_jaw_obstacle(&self, i: usize, obstacle: Option<f64>) {
        self.plants[i.min(1)].set_jaw_obstacle(obstacle);
    }

    /// Arm `i`'s true tool tip in its base frame and true jaw angle, from the plant.
    pub fn truth(&self, i: usize) -> (Isometry3<f64>, f64) {
        let t = self.plants[i.min(1)].truth();
        (t.tip_in_base, t.jaw)
    }
}

impl Drop for DriverLab {
    fn drop(&mut self) {
        if let Some(p) = self.port.take() {
            p.stop();
        }
        if let Some(s) = self.server.take() {
            s.shutdown();
        }
    }
}
