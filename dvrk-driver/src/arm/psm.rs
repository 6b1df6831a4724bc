//! The IO loop and the [`Psm`] handle.
//!
//! [`IoPort::start`] takes a board-layer [`Port`] over any [`Transport`] (UDP, raw Ethernet,
//! CAN FD, in-memory, wrapped in fault injection or pcap capture), finds the arms' boards with
//! the driver's discovery ([`crate::board::discover`]) and spawns one thread that runs every arm
//! on that port at a fixed rate through the board layer's real-time cycle
//! ([`RtController`]) in the protocol [`LoopOptions::protocol`] names (by default the dVRK's,
//! `broadcast-query-read-write`: one broadcast query, one hub answer with every board's block,
//! one broadcast write; `sequential-read-broadcast-write` and `sequential-read-write` read
//! each board's block, pipelined: all requests out before the first answer is awaited; every
//! answer checked for label, source, length and board id), run each arm's [`Controller`]
//! (conversions, checks, states, PID, trajectories), write every board, publish a snapshot. Nothing is allocated per cycle. Three clocks
//! ([`LoopClock`]):
//! - `Wall`: cycles start on deadlines of the OS monotonic clock (default 1.5 kHz);
//! - `Lockstep`: no sleeping, time advances one period per cycle; against simulated boards
//!   whose lockstep clock advances one period per round of real-time writes, the boards see
//!   the same sequence of cycles on every run, as fast as the machine allows. The loop free-runs,
//!   so *how many* cycles pass between two calls of another thread depends on CPU speed.
//! - `Gated` ([`LoopOptions::gated`]): lockstep time, but the loop never runs a cycle at or
//!   past its *horizon*. The horizon starts at 0 and only moves when a thread calls
//!   `PortClock::sleep_until` (`mts_hal::Clock`) or [`IoPort::advance_to`]: it is raised to
//!   the deadline and the caller blocks until the loop has run every cycle before it, i.e.
//!   until `now() >= deadline` (time advances in whole periods: `now()` is always
//!   `cycles × period`). While the gate is closed the loop still takes commands from the
//!   [`Psm`] inboxes, hands them to the controllers and publishes the snapshot (no IO cycle
//!   runs, no time passes), so a caller that polls `operating_state()` until its command was
//!   accepted never deadlocks. A task that only moves time through the port's clock then gets
//!   bit-identical results on every run, whatever the machine's speed or load, against the
//!   simulated boards of `mts_sim::boards` on their lockstep clock (any UDP serving mode: their
//!   servers handle a host's requests in the order it sent them, and the boards only advance
//!   on reads; `hil-tests/tests/arm_hil.rs` checks that per-board and wildcard serving give
//!   the same bits). Reads get a generous timeout (`LoopOptions::read_timeout`) so that a
//!   loaded machine does not turn into lost cycles.
//!
//! Each [`Psm`] implements [`mts_hal::Arm`] and [`mts_hal::Gripper`]; it is `Clone + Send +
//! Sync`, so other threads (the task's state machine) hold their own clones. Commands go
//! through a small queue to the IO thread; queries read the last snapshot.
//!
//! ```no_run
//! use dvrk_driver::arm::{config::ArmConfig, psm::{IoPort, LoopOptions}};
//! use dvrk_driver::board::port::Port;
//! use mts_hal::{Arm, StateCommand};
//! let cfg = ArmConfig::from_system_file(
//!     "dvrk-driver/config/dvrk/jhu-dVRK/system-PSM1.json", "PSM1", &[], None)?;
//! let spec: dvrk_driver::transport::PortSpec = "udp:127.0.0.100".parse()?;
//! let opts = LoopOptions { topology: spec.topology(), ..LoopOptions::wall() };
//! let (port, mut arms) = IoPort::start(Port::new(spec.open()?), vec![cfg], opts)?;
//! let psm = &mut arms[0];
//! psm.state_command(StateCommand::Home)?;
//! while !psm.operating_state()?.is_ready() { std::thread::sleep(std::time::Duration::from_millis(10)); }
//! println!("{:?}", psm.measured_cp()?.tip_in_base);
//! port.stop();
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

use super::config::{ArmConfig, BoardType, ConfigError, MAX_ACTUATORS};
use super::control::{
    ArmState, Controller, FaultReason, Inputs, Outputs, Request, Snapshot, MAX_ARM_BOARDS,
};
use super::kinematics::{joints6, IkError, PsmKinematics, PSM_JOINTS};
use crate::board::port::{Port, PortStats};
use crate::board::rt::{RtController, RtProtocol, RtStats};
use crate::board::{self, DiscoverOptions, Discovery};
use crate::transport::{Dest, Topology, Transport};
use crate::wire::rt::RtLayout;
use mts_hal::{
    Arm, CartesianState, ErrorKind, ErrorType, Gripper, JointInfo, JointKind, JointState,
    OperatingStatus, StateCommand, TrajectoryLimits,
};
use nalgebra::Isometry3;
use std::collections::VecDeque;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Arc, Condvar, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// Which clock the IO loop runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopClock {
    /// Deadlines on the OS monotonic clock.
    Wall,
    /// Virtual time, one period per cycle, no sleeping (free-running).
    Lockstep,
    /// Virtual time, one period per cycle, up to a horizon that `PortClock::sleep_until` /
    /// [`IoPort::advance_to`] raise (see the [module docs](self)).
    Gated,
}

impl LoopClock {
    /// Whether time is virtual (one period per cycle): `Lockstep` or `Gated`.
    pub fn is_virtual(self) -> bool {
        self != LoopClock::Wall
    }
}

/// Options of the IO loop.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopOptions {
    /// Clock.
    pub clock: LoopClock,
    /// Period, s; `None` = the first arm's `timing.period` (1/1500 s by default).
    pub period: Option<f64>,
    /// Wall clock only: busy-wait this long before each deadline instead of sleeping, for
    /// lower jitter at the cost of CPU.
    pub spin: Duration,
    /// The real-time protocol, by the dVRK's names (`"broadcast-query-read-write"`, `"bqrw"`,
    /// ... parse into [`RtProtocol`]). `None`: the dVRK's default — the 2.4 system file's IO
    /// default, [`DEFAULT_PROTOCOL`] (`broadcast-query-read-write`) — where the boards and
    /// the transport support it, else the next slower one ([`RtProtocol::best_supported`]).
    /// Asked for explicitly and not supported, [`IoPort::start`] fails (the dVRK exits).
    pub protocol: Option<RtProtocol>,
    /// Receive timeout of the real-time reads; `None` = the first arm's
    /// `timing.read_timeout` (2 ms). The virtual clocks use 1 s: no time passes while the
    /// loop waits, and a short timeout on a loaded machine (a 2-core CI runner under a parallel
    /// test suite) would lose cycles at random and break determinism.
    pub read_timeout: Option<Duration>,
    /// Failed board reads sent again in the same cycle (virtual clocks: 1, wall: 0 as the dVRK
    /// library; a retry on the wall clock costs another round trip).
    pub read_retries: u8,
    /// How the boards are wired (`None`: discover, as the dVRK library: Ethernet-only when the
    /// hub is FPGA V3 with firmware 9+, else the FireWire bridge).
    pub topology: Option<Topology>,
    /// Wall clock only: ask for a real-time scheduling priority (SCHED_FIFO) for the IO thread
    /// and lock the process's memory (`mlockall`), where the system allows; see
    /// [`IoPort::realtime_note`].
    pub realtime: bool,
}

/// The protocol the dVRK uses when its system file names none: `broadcast-query-read-write`
/// (sawIntuitiveResearchKit 2.4, `IO_proxy_configuration.cdg`; the 2.2–2.3 console files'
/// `firewire-protocol` defaulted to `sequential-read-broadcast-write`). One broadcast
/// query and one hub answer read every board; one broadcast write writes them.
pub const DEFAULT_PROTOCOL: RtProtocol = RtProtocol::BroadcastQueryReadWrite;

/// Read timeout of the virtual clocks.
const VIRTUAL_READ_TIMEOUT: Duration = Duration::from_secs(1);

/// How far one `servo_cp` set point may move a joint: as far as the joint goes in this long at
/// its speed limit (`max_velocity` of its config), s. A stream sends a set point every few
/// milliseconds; 50 ms covers a 20 Hz stream at full speed and still refuses any IK branch
/// change ([`PsmError::Jump`]).
pub const SERVO_JUMP_S: f64 = 0.05;

impl LoopOptions {
    /// Wall clock at the configured rate, no spinning.
    pub fn wall() -> Self {
        Self {
            clock: LoopClock::Wall,
            period: None,
            spin: Duration::ZERO,
            protocol: None,
            read_timeout: None,
            read_retries: 0,
            topology: None,
            realtime: false,
        }
    }
    /// Lockstep with simulated boards, free-running.
    pub fn lockstep() -> Self {
        Self {
            clock: LoopClock::Lockstep,
            read_timeout: Some(VIRTUAL_READ_TIMEOUT),
            read_retries: 1,
            ..Self::wall()
        }
    }
    /// Lockstep with simulated boards, gated: time only advances through
    /// `PortClock::sleep_until` / [`IoPort::advance_to`] (deterministic).
    pub fn gated() -> Self {
        Self {
            clock: LoopClock::Gated,
            read_timeout: Some(VIRTUAL_READ_TIMEOUT),
            read_retries: 1,
            ..Self::wall()
        }
    }
}

/// Errors of the arm API.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PsmError {
    /// The arm is not in a state that accepts the command.
    #[error("{arm}: not ready for {command} in state {state:?}")]
    NotReady {
        /// Arm name.
        arm: String,
        /// The command.
        command: &'static str,
        /// The state.
        state: ArmState,
    },
    /// The arm is in FAULT.
    #[error("{arm}: in FAULT: {reason}")]
    Fault {
        /// Arm name.
        arm: String,
        /// Why.
        reason: FaultReason,
    },
    /// Bad argument (length, NaN).
    #[error("{arm}: invalid argument: {what}")]
    Invalid {
        /// Arm name.
        arm: String,
        /// What is wrong.
        what: String,
    },
    /// A joint goal is outside its limits.
    #[error("{arm}: joint {joint} goal {value} outside [{lower}, {upper}]")]
    JointLimit {
        /// Arm name.
        arm: String,
        /// Joint name.
        joint: String,
        /// Requested value.
        value: f64,
        /// Lower limit.
        lower: f64,
        /// Upper limit.
        upper: f64,
    },
    /// A Cartesian goal has no inverse kinematics solution within the limits.
    #[error("{arm}: goal unreachable: {source}")]
    Unreachable {
        /// Arm name.
        arm: String,
        /// IK failure.
        #[source]
        source: IkError,
    },
    /// A `servo_cp` set point would move a joint farther than a stream can in one step: the
    /// inverse kinematics found the pose only on another branch (a full turn of the roll at its
    /// limit). Nothing was sent; a joint-space move (`move_jp`) can turn it there.
    #[error(
        "{arm}: servo_cp would move joint {joint} from {from:.3} to {to:.3} in one set point          (at most {most:.3} per set point): the pose is on another IK branch; nothing sent"
    )]
    Jump {
        /// Arm name.
        arm: String,
        /// Joint name.
        joint: String,
        /// The joint's set point now, rad or m.
        from: f64,
        /// What the pose needs, rad or m.
        to: f64,
        /// The largest step accepted, rad or m ([`SERVO_JUMP_S`] at its speed limit).
        most: f64,
    },
    /// The IO loop is not running.
    #[error("{arm}: IO loop stopped")]
    Stopped {
        /// Arm name.
        arm: String,
    },
}

impl mts_hal::Error for PsmError {
    fn kind(&self) -> ErrorKind {
        match self {
            PsmError::NotReady { .. } => ErrorKind::NotReady,
            PsmError::Fault { .. } => ErrorKind::Fault,
            PsmError::Invalid { .. } => ErrorKind::InvalidArgument,
            PsmError::JointLimit { .. } | PsmError::Unreachable { .. } | PsmError::Jump { .. } => {
                ErrorKind::LimitViolated
            }
            PsmError::Stopped { .. } => ErrorKind::CommunicationLost,
        }
    }
}

/// Errors starting an IO port.
#[derive(Debug, thiserror::Error)]
pub enum StartError {
    /// An arm's config is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// Two arms use the same board, or more than 4 boards per arm.
    #[error("board {board} used twice or too many boards")]
    Boards {
        /// Board id.
        board: u8,
    },
    /// The thread could not be spawned.
    #[error("cannot spawn the IO thread: {0}")]
    Spawn(#[from] std::io::Error),
    /// Discovery or the real-time set-up failed.
    #[error("boards: {0}")]
    Board(#[from] board::Error),
    /// The protocol asked for ([`LoopOptions::protocol`]) is not supported by the boards or
    /// the transport.
    #[error("protocol {protocol}: {why}")]
    Protocol {
        /// The protocol.
        protocol: RtProtocol,
        /// Why not.
        why: String,
    },
    /// A configured board was not found, or is not the kind the config says.
    #[error("board {board}: {what}")]
    Missing {
        /// Board id.
        board: u8,
        /// What was wrong.
        what: String,
    },
}

/// The IO loop's health: what the board layer's port and real-time cycle counted.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct IoHealth {
    /// board reads that failed after retries (timeout, lost, dropped, wrong board)
    pub read_errors: u64,
    /// reads sent again within a cycle
    pub retries: u64,
    /// answers rejected (wrong label = stale or duplicate, source, length, tcode, malformed)
    pub rejected: u64,
    /// of `rejected`: answers for no request in flight (stale, duplicated, foreign)
    pub stale: u64,
    /// blocks whose status named another board
    pub wrong_board: u64,
    /// reads that timed out
    pub timeouts: u64,
    /// reads given up on at once because the transport dropped or held the answer (virtual
    /// clock with fault injection)
    pub lost: u64,
    /// watchdog-timeout flags seen rising on a board
    pub watchdog_events: u64,
    /// FireWire bus generation changes seen (bus resets: a board rebooted or was replugged)
    pub generation_changes: u64,
}

impl IoHealth {
    fn from_parts(rt: &RtStats, port: &PortStats) -> Self {
        Self {
            read_errors: rt.read_errors,
            retries: rt.retries,
            rejected: port.rejected(),
            stale: port.rejected_tl,
            wrong_board: rt.wrong_board,
            timeouts: port.timeouts,
            lost: port.lost,
            watchdog_events: rt.watchdog_events,
            generation_changes: rt.generation_changes,
        }
    }
}

/// Timing statistics of the IO loop.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopStats {
    /// Cycles run.
    pub cycles: u64,
    /// Cycles whose work ended after the next deadline (wall clock).
    pub missed_deadlines: u64,
    /// Cycles with at least one failed read.
    pub failed_cycles: u64,
    /// Median start lateness, s.
    pub jitter_p50: f64,
    /// 99th-percentile start lateness, s.
    pub jitter_p99: f64,
    /// Largest start lateness, s.
    pub jitter_max: f64,
    /// Mean work time per cycle (read, control, write), s.
    pub mean_work: f64,
    /// Wall time the loop ran, s.
    pub wall_time: f64,
    /// Loop time (virtual in lockstep) at the end, s.
    pub loop_time: f64,
    /// Wall clock: the cycles' periods (start to start), see [`PeriodStats`].
    pub periods: PeriodStats,
    /// What the port and the real-time cycle counted.
    pub io: IoHealth,
}

/// Wall clock: the distribution of the IO loop's cycle periods (one cycle's start to the next
/// one's), and of the real-time read (every board's read sent until the last answer taken):
/// what tells a stall of the loop (a long period) from a slow answer (a long read). All zero on
/// the virtual clocks.
#[derive(Debug, Clone, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PeriodStats {
    /// Median period, s (10 µs resolution).
    pub p50: f64,
    /// 99th-percentile period, s.
    pub p99: f64,
    /// 99.9th-percentile period, s.
    pub p999: f64,
    /// Longest period, s.
    pub max: f64,
    /// Periods above twice the nominal one.
    pub over_2x: u64,
    /// Periods above 10 ms.
    pub over_10ms: u64,
    /// Periods above 30 ms (the dVRK's watchdog period: the boards cut their amplifiers).
    pub over_30ms: u64,
    /// 99th-percentile read time, s.
    pub read_p99: f64,
    /// Longest read time, s.
    pub read_max: f64,
    /// Histogram of the periods: `bins[k]` counts the periods from
    /// [`PERIOD_BIN_EDGES_MS`]`[k - 1]` (0 for the first) up to `[k]` ms; the last bin, those
    /// above the last edge.
    #[serde(default)]
    pub bins: Vec<u64>,
    /// The slowest cycles (longest period first, at most [`SLOWEST_KEPT`]).
    pub slowest: Vec<SlowCycle>,
}

/// Upper edges of [`PeriodStats::bins`], ms.
pub const PERIOD_BIN_EDGES_MS: [f64; 9] = [0.6, 0.65, 0.7, 0.75, 1.0, 2.0, 5.0, 10.0, 30.0];

/// One slow cycle of the IO loop ([`PeriodStats::slowest`]).
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SlowCycle {
    /// When it started, s after the loop started (wall clock).
    pub at: f64,
    /// Its period: from the previous cycle's start to its own, s.
    pub period: f64,
    /// How late it started after its deadline, s (the sleep's overshoot: the thread was
    /// runnable but not run, or the previous cycle's work ran long).
    pub late: f64,
    /// The previous cycle's read time, s.
    pub prev_read: f64,
    /// The previous cycle's work (read, control, write), s.
    pub prev_work: f64,
}

/// Slow cycles kept in [`PeriodStats::slowest`].
pub const SLOWEST_KEPT: usize = 8;

const JITTER_BUCKET_S: f64 = 1e-6;
const JITTER_BUCKETS: usize = 20_000;
const PERIOD_BUCKET_S: f64 = 1e-5;
const PERIOD_BUCKETS: usize = 10_000;

/// Percentile `p` of a histogram of `bucket`-wide bins (`fallback` when it is beyond the
/// last bin).
fn percentile(hist: &[u32], bucket: f64, p: f64, fallback: f64) -> f64 {
    let total: u64 = hist.iter().map(|&c| c as u64).sum();
    if total == 0 {
        return 0.0;
    }
    let want = ((p * total as f64).ceil() as u64).max(1);
    let mut acc = 0u64;
    for (i, &c) in hist.iter().enumerate() {
        acc += c as u64;
        if acc >= want {
            return (i + 1) as f64 * bucket;
        }
    }
    fallback
}

struct Stats {
    cycles: u64,
    missed: u64,
    failed: u64,
    hist: Vec<u32>,
    max_late: f64,
    work_sum: f64,
    wall: f64,
    time: f64,
    io: IoHealth,
    period_hist: Vec<u32>,
    read_hist: Vec<u32>,
    period_max: f64,
    read_max: f64,
    over: [u64; 3],
    slowest: [SlowCycle; SLOWEST_KEPT],
}

impl Stats {
    fn new() -> Self {
        Self {
            cycles: 0,
            missed: 0,
            failed: 0,
            hist: vec![0; JITTER_BUCKETS],
            max_late: 0.0,
            work_sum: 0.0,
            wall: 0.0,
            time: 0.0,
            io: IoHealth::default(),
            period_hist: vec![0; PERIOD_BUCKETS],
            read_hist: vec![0; PERIOD_BUCKETS],
            period_max: 0.0,
            read_max: 0.0,
            over: [0; 3],
            slowest: [SlowCycle::default(); SLOWEST_KEPT],
        }
    }

    /// Wall clock: records one cycle's period (no allocation).
    fn record_period(&mut self, c: SlowCycle, nominal: f64) {
        let b = ((c.period / PERIOD_BUCKET_S) as usize).min(PERIOD_BUCKETS - 1);
        self.period_hist[b] += 1;
        self.period_max = self.period_max.max(c.period);
        for (k, limit) in [2.0 * nominal, 0.010, 0.030].into_iter().enumerate() {
            self.over[k] += (c.period > limit) as u64;
        }
        // keep the slowest, longest first
        if let Some(i) = self.slowest.iter().position(|s| c.period > s.period) {
            self.slowest.copy_within(i..SLOWEST_KEPT - 1, i + 1);
            self.slowest[i] = c;
        }
    }

    fn record_read(&mut self, read: f64) {
        let b = ((read / PERIOD_BUCKET_S) as usize).min(PERIOD_BUCKETS - 1);
        self.read_hist[b] += 1;
        self.read_max = self.read_max.max(read);
    }

    fn report(&self) -> LoopStats {
        let pct = |p: f64| percentile(&self.hist, JITTER_BUCKET_S, p, self.max_late);
        let period = |p: f64| percentile(&self.period_hist, PERIOD_BUCKET_S, p, self.period_max);
        LoopStats {
            cycles: self.cycles,
            missed_deadlines: self.missed,
            failed_cycles: self.failed,
            jitter_p50: pct(0.5),
            jitter_p99: pct(0.99),
            jitter_max: self.max_late,
            mean_work: if self.cycles > 0 {
                self.work_sum / self.cycles as f64
            } else {
                0.0
            },
            wall_time: self.wall,
            loop_time: self.time,
            periods: PeriodStats {
                p50: period(0.5),
                p99: period(0.99),
                p999: period(0.999),
                max: self.period_max,
                over_2x: self.over[0],
                over_10ms: self.over[1],
                over_30ms: self.over[2],
                read_p99: percentile(&self.read_hist, PERIOD_BUCKET_S, 0.99, self.read_max),
                read_max: self.read_max,
                bins: {
                    let mut bins = vec![0u64; PERIOD_BIN_EDGES_MS.len() + 1];
                    for (i, &c) in self.period_hist.iter().enumerate() {
                        // bucket i holds periods in [i, i + 1) × 10 µs
                        let lo_ms = i as f64 * PERIOD_BUCKET_S * 1e3;
                        let k = PERIOD_BIN_EDGES_MS
                            .iter()
                            .position(|&e| lo_ms < e - 1e-9)
                            .unwrap_or(PERIOD_BIN_EDGES_MS.len());
                        bins[k] += c as u64;
                    }
                    bins
                },
                slowest: self
                    .slowest
                    .iter()
                    .copied()
                    .filter(|s| s.period > 0.0)
                    .collect(),
            },
            io: self.io,
        }
    }
}

struct ArmShared {
    inbox: Mutex<VecDeque<Request>>,
    snapshot: Mutex<Snapshot>,
    sent: AtomicU64,
    applied: AtomicU64,
}

struct PortShared {
    stop: AtomicBool,
    running: AtomicBool,
    stall_ns: AtomicU64,
    /// Virtual clocks: `cycles × period`, ns (the time of the next cycle).
    time_ns: AtomicU64,
    clock: LoopClock,
    epoch: Instant,
    stats: Mutex<Stats>,
    /// Gated: the loop runs a cycle only if its time is below this, ns.
    horizon_ns: AtomicU64,
    /// Smallest deadline a sleeper waits for, ns (`u64::MAX`: none).
    wake_ns: AtomicU64,
    /// Guards the two condition variables (no data).
    gate: Mutex<()>,
    /// The IO loop waits here while the gate is closed (horizon, commands, stop).
    loop_cv: Condvar,
    /// Sleepers wait here for the loop's time to reach their deadline.
    progress_cv: Condvar,
    /// What the IO thread could not get of [`LoopOptions::realtime`].
    rt_note: Mutex<Option<String>>,
}

impl PortShared {
    fn virtual_time(&self) -> bool {
        self.clock.is_virtual()
    }
    fn gated(&self) -> bool {
        self.clock == LoopClock::Gated
    }
    /// Wakes the loop if it waits at the gate.
    fn kick(&self) {
        if self.gated() {
            let _g = lock(&self.gate);
            self.loop_cv.notify_all();
        }
    }
    /// Called by the loop after publishing its time: wakes the sleepers whose deadline passed.
    fn wake_sleepers(&self, now_ns: u64) {
        if now_ns >= self.wake_ns.load(Ordering::SeqCst) || !self.running.load(Ordering::SeqCst) {
            self.wake_ns.store(u64::MAX, Ordering::SeqCst);
            let _g = lock(&self.gate);
            self.progress_cv.notify_all();
        }
    }
    /// Virtual clocks: blocks until the loop's time reaches `deadline_ns` (or the loop stops).
    fn wait_for_time(&self, deadline_ns: u64) {
        let mut g = lock(&self.gate);
        loop {
            if self.time_ns.load(Ordering::SeqCst) >= deadline_ns
                || !self.running.load(Ordering::SeqCst)
            {
                return;
            }
            self.wake_ns.fetch_min(deadline_ns, Ordering::SeqCst);
            if self.time_ns.load(Ordering::SeqCst) >= deadline_ns {
                return;
            }
            g = self
                .progress_cv
                .wait_timeout(g, Duration::from_millis(10))
                .map(|(g, _)| g)
                .unwrap_or_else(|e| e.into_inner().0);
        }
    }
    fn advance_to(&self, deadline: Duration) {
        if !self.virtual_time() {
            return;
        }
        let d = u64::try_from(deadline.as_nanos()).unwrap_or(u64::MAX);
        if self.gated() {
            self.horizon_ns.fetch_max(d, Ordering::SeqCst);
            self.kick();
        }
        self.wait_for_time(d);
    }
}

fn lock<T>(m: &Mutex<T>) -> MutexGuard<'_, T> {
    m.lock().unwrap_or_else(|e| e.into_inner())
}

/// The IO loop's clock as a [`mts_hal::Clock`]: wall time since the port started, or the
/// virtual time of [`LoopClock::Lockstep`] / [`LoopClock::Gated`] (`cycles × period`; then
/// `sleep_until` waits for the loop to get there, and on the gated clock also lets it go
/// there: see the [module docs](self)).
#[derive(Clone)]
pub struct PortClock(Arc<PortShared>);

impl std::fmt::Debug for PortClock {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("PortClock")
            .field("clock", &self.0.clock)
            .finish()
    }
}

impl mts_hal::Clock for PortClock {
    fn now(&self) -> Duration {
        if self.0.virtual_time() {
            Duration::from_nanos(self.0.time_ns.load(Ordering::Acquire))
        } else {
            self.0.epoch.elapsed()
        }
    }
    /// Wall clock: sleeps. Lockstep: blocks until the loop's time reaches `deadline`. Gated:
    /// raises the loop's horizon to `deadline`, then blocks until the loop got there. Returns
    /// at once when the loop has stopped.
    fn sleep_until(&self, deadline: Duration) {
        if !self.0.virtual_time() {
            let now = self.now();
            if deadline > now {
                std::thread::sleep(deadline - now);
            }
            return;
        }
        self.0.advance_to(deadline);
    }
}

/// A running IO port (its thread). Stop it with [`IoPort::stop`] (or drop).
pub struct IoPort {
    shared: Arc<PortShared>,
    thread: Option<JoinHandle<()>>,
    period: f64,
    period_ns: f64,
    found: Discovery,
    description: String,
    protocol: RtProtocol,
}

impl std::fmt::Debug for IoPort {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("IoPort")
            .field("running", &self.shared.running.load(Ordering::Relaxed))
            .finish()
    }
}

struct ArmSlot {
    ctl: Controller,
    shared: Arc<ArmShared>,
    /// Index in the real-time controller of each of the arm's boards (config order).
    boards: Vec<usize>,
    inputs: Inputs,
    outputs: Outputs,
    popped: u64,
}

impl IoPort {
    /// Finds the arms' boards on `port` ([`board::discover`], scanning only the configured
    /// boards), starts the IO thread for `arms` and returns a [`Psm`] per arm (same order).
    ///
    /// # Errors
    /// [`StartError::Config`] for an invalid config, [`StartError::Boards`] when two arms share
    /// a board, [`StartError::Board`] when discovery fails, [`StartError::Missing`] when a
    /// configured board is absent or of another kind, [`StartError::Spawn`].
    pub fn start<T: Transport + Send + 'static>(
        mut port: Port<T>,
        arms: Vec<ArmConfig>,
        opts: LoopOptions,
    ) -> Result<(IoPort, Vec<Psm>), StartError> {
        let mut used: Vec<u8> = Vec::new();
        for cfg in &arms {
            cfg.validate(&cfg.name)?;
            if cfg.boards.len() > MAX_ARM_BOARDS {
                return Err(StartError::Boards {
                    board: cfg.boards[MAX_ARM_BOARDS].id,
                });
            }
            for b in &cfg.boards {
                if used.contains(&b.id) {
                    return Err(StartError::Boards { board: b.id });
                }
                used.push(b.id);
            }
        }
        let period = opts
            .period
            .or_else(|| arms.first().map(|a| a.timing.period))
            .unwrap_or(1.0 / 1500.0)
            .clamp(1e-5, 0.1);
        let read_timeout = opts
            .read_timeout
            .or_else(|| {
                arms.first()
                    .map(|a| Duration::from_secs_f64(a.timing.read_timeout))
            })
            .unwrap_or(Duration::from_millis(2));
        let (rt, found) = setup_boards(&mut port, &arms, &opts, read_timeout)?;
        let description = port.transport().describe();
        let protocol = rt.protocol();
        let shared_port = Arc::new(PortShared {
            stop: AtomicBool::new(false),
            running: AtomicBool::new(true),
            stall_ns: AtomicU64::new(0),
            time_ns: AtomicU64::new(0),
            clock: opts.clock,
            epoch: Instant::now(),
            horizon_ns: AtomicU64::new(0),
            wake_ns: AtomicU64::new(u64::MAX),
            gate: Mutex::new(()),
            loop_cv: Condvar::new(),
            progress_cv: Condvar::new(),
            rt_note: Mutex::new(None),
            stats: Mutex::new(Stats::new()),
        });
        let mut slots = Vec::new();
        let mut psms = Vec::new();
        for cfg in arms {
            let ctl = Controller::new(&cfg);
            let shared = Arc::new(ArmShared {
                inbox: Mutex::new(VecDeque::with_capacity(256)),
                snapshot: Mutex::new(ctl.snapshot()),
                sent: AtomicU64::new(0),
                applied: AtomicU64::new(0),
            });
            let boards = cfg
                .boards
                .iter()
                .map(|b| rt.index_of(b.id).unwrap_or(0))
                .collect();
            psms.push(Psm::new(&cfg, shared.clone(), shared_port.clone()));
            slots.push(ArmSlot {
                ctl,
                shared,
                boards,
                inputs: Inputs::default(),
                outputs: Outputs::default(),
                popped: 0,
            });
        }
        let p2 = shared_port.clone();
        let thread = std::thread::Builder::new()
            .name("dvrk-io".into())
            .spawn(move || io_loop(port, rt, slots, p2, period, opts))?;
        Ok((
            IoPort {
                shared: shared_port,
                thread: Some(thread),
                period,
                period_ns: period * 1e9,
                found,
                description,
                protocol,
            },
            psms,
        ))
    }

    /// What discovery found (topology, hub, the arms' boards).
    pub fn discovery(&self) -> &Discovery {
        &self.found
    }

    /// The real-time protocol the loop runs ([`LoopOptions::protocol`], or the default the
    /// boards support).
    pub fn protocol(&self) -> RtProtocol {
        self.protocol
    }

    /// The transport, as [`Transport::describe`] gives it (e.g. `fault(udp:127.0.0.100:1394)`).
    pub fn transport(&self) -> &str {
        &self.description
    }

    /// Wall clock with [`LoopOptions::realtime`]: what the IO thread could not get (a
    /// real-time priority, locked memory), once it started; `None` when it got both or was not
    /// asked.
    pub fn realtime_note(&self) -> Option<String> {
        lock(&self.shared.rt_note).clone()
    }

    /// Timing statistics and IO health so far.
    pub fn stats(&self) -> LoopStats {
        lock(&self.shared.stats).report()
    }

    /// The loop's clock.
    pub fn clock(&self) -> PortClock {
        PortClock(self.shared.clone())
    }

    /// Gated clock: lets the loop run every cycle whose time is before `t` (loop time, from
    /// 0) and blocks until it has, i.e. until `clock().now() >= t`; the same as
    /// `clock().sleep_until(t)`. Lockstep: waits for the loop to get there. Wall clock: returns
    /// at once. Returns early if the loop stops.
    pub fn advance_to(&self, t: Duration) {
        self.shared.advance_to(t);
    }

    /// Gated clock: runs exactly `n` more cycles from the current time and blocks until they
    /// ran (see [`IoPort::advance_to`]).
    pub fn advance_cycles(&self, n: u64) {
        let now = self.shared.time_ns.load(Ordering::SeqCst);
        let k = (now as f64 / self.period_ns).round() as u64 + n;
        // the loop's time of cycle k, computed as the loop does
        self.shared
            .advance_to(Duration::from_nanos(cycle_ns(k, self.period)));
    }

    /// The loop's period, s.
    pub fn period(&self) -> f64 {
        self.period
    }

    /// Fault injection: the IO thread stops for `d` at the start of its next cycle, as a host
    /// that stalls: on the wall clock it sleeps `d`; on the virtual clocks its time jumps by `d`
    /// (rounded to whole periods) with no reads or writes, so whatever simulates the boards
    /// must let the same time pass without the host (`mts_sim::boards::Sim::host_stall`).
    pub fn inject_stall(&self, d: Duration) {
        self.shared
            .stall_ns
            .store(d.as_nanos() as u64, Ordering::SeqCst);
    }

    /// Whether the IO thread runs.
    pub fn is_running(&self) -> bool {
        self.shared.running.load(Ordering::Acquire)
    }

    /// Stops the thread (the boards' watchdogs then turn the amplifiers off) and returns the
    /// statistics.
    pub fn stop(mut self) -> LoopStats {
        self.stop_join();
        self.stats()
    }

    fn stop_join(&mut self) {
        self.shared.stop.store(true, Ordering::SeqCst);
        self.shared.kick();
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for IoPort {
    fn drop(&mut self) {
        self.stop_join();
    }
}

/// Discovery of the arms' boards and the real-time controller over them.
fn setup_boards<T: Transport>(
    port: &mut Port<T>,
    arms: &[ArmConfig],
    opts: &LoopOptions,
    read_timeout: Duration,
) -> Result<(RtController, Discovery), StartError> {
    let want: Vec<u8> = arms
        .iter()
        .flat_map(|a| a.boards.iter().map(|b| b.id))
        .collect();
    // discovery answers come at once on a virtual clock, within ms on a real one
    port.set_timeout(read_timeout.max(Duration::from_millis(100)));
    let d = board::discover(
        port,
        &DiscoverOptions {
            topology: opts.topology,
            want: want.clone(),
            ..DiscoverOptions::default()
        },
    )?;
    for a in arms {
        for b in &a.boards {
            let layout = match b.kind {
                BoardType::Qla => RtLayout::QLA,
                BoardType::Dqla => RtLayout::DQLA,
            };
            match d.boards.iter().find(|f| f.board_id == b.id) {
                None => {
                    return Err(StartError::Missing {
                        board: b.id,
                        what: format!("{}: not found on the port", a.name),
                    })
                }
                Some(f) if f.layout.motors != layout.motors => {
                    return Err(StartError::Missing {
                        board: b.id,
                        what: format!(
                            "{}: configured as {:?}, the board is {:?}",
                            a.name, b.kind, f.hw
                        ),
                    })
                }
                Some(_) => {}
            }
        }
    }
    let found = Discovery {
        topology: d.topology,
        hub_board: d.hub_board,
        boards: d
            .boards
            .iter()
            .filter(|b| want.contains(&b.board_id))
            .copied()
            .collect(),
    };
    let limits = port.transport().limits();
    let protocol = match opts.protocol {
        Some(p) => {
            p.check(&found, limits)
                .map_err(|why| StartError::Protocol { protocol: p, why })?;
            p
        }
        None => RtProtocol::best_supported(DEFAULT_PROTOCOL, &found, limits),
    };
    let mut rt = RtController::new(&found, protocol)?;
    if found.topology == Topology::EthernetOnly {
        // the broadcasts (write, query) through the first board (every board on the Ethernet
        // chain takes them): no multicast route or subnet broadcast needed
        rt.set_broadcast_dest(Dest::Node(found.boards[0].node));
    }
    if opts.clock.is_virtual() {
        // bridge: no time passes between the query and the hub read (the boards take the
        // query before the read that follows it)
        rt.set_query_wait(Duration::ZERO);
    }
    rt.set_read_retries(opts.read_retries);
    port.set_timeout(read_timeout);
    port.set_virtual_time(opts.clock.is_virtual());
    Ok((rt, found))
}

/// Fills the arm's inputs from the boards' decoded states (a board whose read failed this
/// cycle is not `ok`: its old values are not passed on).
fn read_arm(rt: &RtController, arm: &mut ArmSlot) {
    let n = arm.ctl.config().actuators.len().min(MAX_ACTUATORS);
    let states = rt.states();
    for (bi, &k) in arm.boards.iter().enumerate() {
        let inb = &mut arm.inputs.boards[bi];
        let st = &states[k];
        inb.ok = st.valid;
        if !st.valid {
            continue;
        }
        inb.status = st.raw.status;
        inb.temperature = st.raw.temperature;
        for i in 0..n {
            let (board, axis) = arm.ctl.actuator_channel(i);
            if board != bi {
                continue;
            }
            let a = &mut arm.inputs.actuators[i];
            let ax = axis as usize;
            a.encoder = st.raw.enc_position.get(ax).copied().unwrap_or(0);
            a.adc = st.raw.adc.get(ax).copied().unwrap_or(0);
            a.motor_status = st.raw.motor_status.get(ax).copied().unwrap_or(0);
        }
    }
}

/// Puts the arm's outputs into the boards' commands for the next real-time write; returns the
/// register writes to send after it.
fn write_arm(rt: &mut RtController, arm: &ArmSlot) {
    let n = arm.ctl.config().actuators.len().min(MAX_ACTUATORS);
    for (bi, &k) in arm.boards.iter().enumerate() {
        let Some(cmd) = rt.command_mut(k) else {
            continue;
        };
        for i in 0..n {
            let (board, axis) = arm.ctl.actuator_channel(i);
            if board == bi {
                cmd.set_quadlet(axis as usize, arm.outputs.dac[i]);
            }
        }
        cmd.control = arm.outputs.control[bi];
    }
}

/// Sends the arm's register writes (after the real-time write).
fn write_quadlets<T: Transport>(port: &mut Port<T>, rt: &RtController, arm: &ArmSlot) {
    for q in arm.outputs.quadlets.iter().flatten() {
        if let Some(&k) = arm.boards.get(q.board) {
            let node = rt.boards()[k].node;
            let _ = board::write_reg(port, node, q.addr, q.value);
        }
    }
}

/// Priority the IO thread asks for with [`LoopOptions::realtime`] (SCHED_FIFO, 1..=99).
pub const IO_THREAD_PRIORITY: i32 = 80;

/// Puts thread `thread` into the real-time scheduling class SCHED_FIFO at `priority`
/// (1..=99). Needs CAP_SYS_NICE or an `rtprio` limit.
///
/// # Errors
/// The OS error (EPERM without the rights, EINVAL for a bad priority).
#[allow(unsafe_code)]
pub fn set_thread_fifo(thread: libc::pthread_t, priority: i32) -> std::io::Result<()> {
    let p = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: `p` is a valid sched_param for the duration of the call; an invalid thread id
    // is reported as an error code, not undefined behaviour, for a thread that was joined
    // only after this call (callers pass live threads).
    let r = unsafe { libc::pthread_setschedparam(thread, libc::SCHED_FIFO, &p) };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::from_raw_os_error(r))
    }
}

/// Locks the process's memory now and in future (`mlockall`), so page faults do not stall a
/// real-time thread.
///
/// # Errors
/// The OS error (EPERM / ENOMEM without the rights or the `memlock` limit).
#[allow(unsafe_code)]
pub fn lock_memory() -> std::io::Result<()> {
    // SAFETY: mlockall takes flags only and touches no memory of ours.
    let r = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if r == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Asks for SCHED_FIFO for the calling thread and locked memory; returns what was refused.
#[allow(unsafe_code)]
fn request_realtime() -> Option<String> {
    let mut refused = Vec::new();
    // SAFETY: pthread_self has no preconditions.
    let me = unsafe { libc::pthread_self() };
    if let Err(e) = set_thread_fifo(me, IO_THREAD_PRIORITY) {
        refused.push(format!(
            "no real-time priority (SCHED_FIFO {IO_THREAD_PRIORITY}): {e}"
        ));
    }
    if let Err(e) = lock_memory() {
        refused.push(format!("memory not locked (mlockall): {e}"));
    }
    (!refused.is_empty()).then(|| refused.join("; "))
}

/// Time of cycle `k` on the virtual clocks, ns.
fn cycle_ns(k: u64, period: f64) -> u64 {
    (k as f64 * period * 1e9) as u64
}

/// Hands queued commands to the controller (`blocking`: wait for the inbox lock instead of
/// leaving the commands for the next cycle when a sender holds it). Returns how many.
fn take_requests(arm: &mut ArmSlot, blocking: bool) -> u64 {
    let q = if blocking {
        Some(lock(&arm.shared.inbox))
    } else {
        arm.shared.inbox.try_lock().ok()
    };
    let mut n = 0;
    if let Some(mut q) = q {
        while let Some(r) = q.pop_front() {
            arm.ctl.request(r);
            n += 1;
        }
    }
    arm.popped += n;
    n
}

/// Publishes the snapshot, then the count of applied commands (in that order, so a caller
/// never sees its command applied with an old snapshot).
fn publish(arm: &mut ArmSlot) {
    *lock(&arm.shared.snapshot) = arm.ctl.snapshot();
    arm.shared.applied.fetch_add(arm.popped, Ordering::AcqRel);
    arm.popped = 0;
}

/// Gated clock: serves commands without running a cycle until the horizon passes `now_ns`
/// (or the port stops). Returns `false` when the port stops.
fn wait_at_gate(arms: &mut [ArmSlot], port: &PortShared, now_ns: u64) -> bool {
    loop {
        if port.stop.load(Ordering::SeqCst) {
            return false;
        }
        if port.horizon_ns.load(Ordering::SeqCst) > now_ns {
            return true;
        }
        let mut served = false;
        for arm in arms.iter_mut() {
            if take_requests(arm, true) > 0 {
                publish(arm);
                served = true;
            }
        }
        if served {
            continue;
        }
        let g = lock(&port.gate);
        let pending = arms.iter().any(|a| {
            a.shared.applied.load(Ordering::SeqCst) < a.shared.sent.load(Ordering::SeqCst)
        });
        if pending
            || port.stop.load(Ordering::SeqCst)
            || port.horizon_ns.load(Ordering::SeqCst) > now_ns
        {
            continue;
        }
        // senders and sleepers notify under `gate` after updating what is checked above, so
        // no wake-up is lost; the timeout is only a safety net
        drop(
            port.loop_cv
                .wait_timeout(g, Duration::from_millis(20))
                .map(|(g, _)| g)
                .unwrap_or_else(|e| e.into_inner().0),
        );
    }
}

fn io_loop<T: Transport>(
    mut link: Port<T>,
    mut rt: RtController,
    mut arms: Vec<ArmSlot>,
    port: Arc<PortShared>,
    period: f64,
    opts: LoopOptions,
) {
    if opts.realtime && !opts.clock.is_virtual() {
        let note = request_realtime();
        if let Some(n) = &note {
            tracing::warn!("dvrk-io: {n}; running without it");
        }
        *lock(&port.rt_note) = note;
    }
    let start = Instant::now();
    let period_d = Duration::from_secs_f64(period);
    let mut next = start;
    let mut cycle: u64 = 0;
    let mut last_time = 0.0;
    // wall clock: the previous cycle's start, read time and work (for the period statistics)
    let mut prev: Option<(Instant, f64, f64)> = None;
    let virtual_time = opts.clock.is_virtual();
    let gated = opts.clock == LoopClock::Gated;
    while !port.stop.load(Ordering::Acquire) {
        if gated && !wait_at_gate(&mut arms, &port, cycle_ns(cycle, period)) {
            break;
        }
        let stall = port.stall_ns.swap(0, Ordering::AcqRel);
        if stall > 0 {
            if virtual_time {
                // the host stops for `stall` of loop time: no reads, no writes, time moves on
                cycle += (stall as f64 / (period * 1e9)).round().max(1.0) as u64;
                let now_ns = cycle_ns(cycle, period);
                // the statistics before the time: a sleeper woken by it reads them complete
                lock(&port.stats).cycles = cycle;
                port.time_ns.store(now_ns, Ordering::SeqCst);
                port.wake_sleepers(now_ns);
                continue;
            }
            std::thread::sleep(Duration::from_nanos(stall));
        }
        let cycle_start = Instant::now();
        let late = if virtual_time {
            0.0
        } else {
            cycle_start.saturating_duration_since(next).as_secs_f64()
        };
        let time = if virtual_time {
            cycle as f64 * period
        } else {
            port.epoch.elapsed().as_secs_f64()
        };
        let dt = if cycle == 0 { period } else { time - last_time };
        last_time = time;
        let mut failed = false;
        // every board's read goes out before the first answer is awaited (one round trip);
        // a board whose read failed is reported not ok in its arm's inputs
        let _ = rt.read(&mut link);
        let read = cycle_start.elapsed().as_secs_f64();
        let bus_resets = rt.stats().generation_changes;
        for arm in arms.iter_mut() {
            read_arm(&rt, arm);
            arm.inputs.time = time;
            arm.inputs.dt = dt;
            arm.inputs.bus_resets = bus_resets;
            take_requests(arm, gated);
            let inputs = arm.inputs;
            arm.ctl.step(&inputs, &mut arm.outputs);
            failed |= !arm.inputs.boards[..arm.boards.len()].iter().all(|b| b.ok);
        }
        for arm in arms.iter() {
            write_arm(&mut rt, arm);
            write_quadlets(&mut link, &rt, arm);
        }
        let _ = rt.write(&mut link);
        for arm in arms.iter_mut() {
            publish(arm);
        }
        cycle += 1;
        let work = cycle_start.elapsed().as_secs_f64();
        {
            let mut s = lock(&port.stats);
            s.cycles = cycle;
            s.failed += failed as u64;
            s.work_sum += work;
            s.wall = start.elapsed().as_secs_f64();
            s.time = time;
            s.io = IoHealth::from_parts(&rt.stats(), link.stats());
            if !virtual_time {
                let b = ((late / JITTER_BUCKET_S) as usize).min(JITTER_BUCKETS - 1);
                s.hist[b] += 1;
                s.max_late = s.max_late.max(late);
                s.record_read(read);
                if let Some((start0, prev_read, prev_work)) = prev {
                    s.record_period(
                        SlowCycle {
                            at: cycle_start.duration_since(start).as_secs_f64(),
                            period: cycle_start.duration_since(start0).as_secs_f64(),
                            late,
                            prev_read,
                            prev_work,
                        },
                        period,
                    );
                }
            }
        }
        if virtual_time {
            // after the statistics: a sleeper that `now()` wakes (the task reading the report
            // right after its last sleep) sees this cycle counted, whatever the scheduling
            let now_ns = cycle_ns(cycle, period);
            port.time_ns.store(now_ns, Ordering::SeqCst);
            port.wake_sleepers(now_ns);
        } else {
            prev = Some((cycle_start, read, work));
        }
        if !virtual_time {
            next += period_d;
            let now = Instant::now();
            if now > next {
                let mut s = lock(&port.stats);
                s.missed += 1;
                // skip the deadlines already passed instead of bursting to catch up
                while next + period_d < now {
                    next += period_d;
                }
            } else {
                let until = next - now;
                if until > opts.spin {
                    std::thread::sleep(until - opts.spin);
                }
                while Instant::now() < next {
                    std::hint::spin_loop();
                }
            }
        }
    }
    port.running.store(false, Ordering::SeqCst);
    port.wake_sleepers(u64::MAX);
}

/// A PSM driven by an [`IoPort`]: implements [`Arm`] (6 joints) and [`Gripper`] (the jaw).
/// Cheap to clone; every clone talks to the same arm.
#[derive(Clone)]
pub struct Psm {
    name: String,
    joints: Vec<JointInfo>,
    jaw_limits: (f64, f64),
    kin: PsmKinematics,
    limits: TrajectoryLimits,
    arm: Arc<ArmShared>,
    port: Arc<PortShared>,
}

impl std::fmt::Debug for Psm {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Psm").field("name", &self.name).finish()
    }
}

impl ErrorType for Psm {
    type Error = PsmError;
}

impl Psm {
    fn new(cfg: &ArmConfig, arm: Arc<ArmShared>, port: Arc<PortShared>) -> Self {
        let joints = cfg
            .joints
            .iter()
            .take(PSM_JOINTS)
            .map(|j| JointInfo {
                name: j.name.clone(),
                kind: match j.kind {
                    super::kinematics::LinkKind::Revolute => JointKind::Revolute,
                    super::kinematics::LinkKind::Prismatic => JointKind::Prismatic,
                },
                lower: j.lower,
                upper: j.upper,
                max_velocity: j.max_velocity,
            })
            .collect();
        let jaw_limits = cfg
            .joints
            .get(PSM_JOINTS)
            .map(|j| (j.lower, j.upper))
            .unwrap_or(cfg.kinematics.jaw_limits);
        Self {
            name: cfg.name.clone(),
            joints,
            jaw_limits,
            kin: cfg.kinematics,
            limits: TrajectoryLimits::default(),
            arm,
            port,
        }
    }

    /// The last snapshot of the controller.
    pub fn snapshot(&self) -> Snapshot {
        *lock(&self.arm.snapshot)
    }

    /// The arm's kinematics.
    pub fn kinematics(&self) -> &PsmKinematics {
        &self.kin
    }

    /// The IO loop's clock (timestamps of this arm's states).
    pub fn clock(&self) -> PortClock {
        PortClock(self.port.clone())
    }

    fn send(&self, r: Request) -> Result<(), PsmError> {
        if !self.port.running.load(Ordering::Acquire) {
            return Err(PsmError::Stopped {
                arm: self.name.clone(),
            });
        }
        let mut q = lock(&self.arm.inbox);
        if q.len() >= 256 {
            // the oldest command is dropped (a flood of servo set points); count it as applied
            q.pop_front();
            self.arm.applied.fetch_add(1, Ordering::AcqRel);
        }
        self.arm.sent.fetch_add(1, Ordering::AcqRel);
        q.push_back(r);
        drop(q);
        self.port.kick();
        Ok(())
    }

    fn ready(&self, command: &'static str) -> Result<Snapshot, PsmError> {
        if !self.port.running.load(Ordering::Acquire) {
            return Err(PsmError::Stopped {
                arm: self.name.clone(),
            });
        }
        let s = self.snapshot();
        match s.state {
            ArmState::Homed => Ok(s),
            ArmState::Fault => Err(PsmError::Fault {
                arm: self.name.clone(),
                reason: s.fault.unwrap_or(FaultReason::AmplifierOff { actuator: 0 }),
            }),
            state => Err(PsmError::NotReady {
                arm: self.name.clone(),
                command,
                state,
            }),
        }
    }

    fn check_joints(&self, q: &[f64]) -> Result<[f64; PSM_JOINTS], PsmError> {
        let Some(q6) = joints6(q) else {
            return Err(PsmError::Invalid {
                arm: self.name.clone(),
                what: format!("{} joint values for {PSM_JOINTS} joints", q.len()),
            });
        };
        for (j, v) in self.joints.iter().zip(q6) {
            if !v.is_finite() {
                return Err(PsmError::Invalid {
                    arm: self.name.clone(),
                    what: format!("joint {} is not finite", j.name),
                });
            }
            if v < j.lower || v > j.upper {
                return Err(PsmError::JointLimit {
                    arm: self.name.clone(),
                    joint: j.name.clone(),
                    value: v,
                    lower: j.lower,
                    upper: j.upper,
                });
            }
        }
        Ok(q6)
    }

    fn ik(&self, goal: &Isometry3<f64>, s: &Snapshot) -> Result<[f64; PSM_JOINTS], PsmError> {
        mts_hal::error::check_pose("goal", goal).map_err(|e| PsmError::Invalid {
            arm: self.name.clone(),
            what: e.message,
        })?;
        let mut seed = [0.0; PSM_JOINTS];
        seed.copy_from_slice(&s.setpoint[..PSM_JOINTS]);
        self.kin
            .inverse(goal, &seed)
            .map(|sol| sol.q)
            .map_err(|source| PsmError::Unreachable {
                arm: self.name.clone(),
                source,
            })
    }

    fn stamp(t: f64) -> Duration {
        if t > 0.0 && t.is_finite() {
            Duration::from_secs_f64(t)
        } else {
            Duration::ZERO
        }
    }

    fn js(&self, s: &Snapshot, setpoint: bool, range: std::ops::Range<usize>) -> JointState {
        let src = if setpoint { &s.setpoint } else { &s.position };
        JointState {
            position: src[range.clone()].to_vec(),
            velocity: if setpoint {
                Vec::new()
            } else {
                s.velocity[range.clone()].to_vec()
            },
            effort: if setpoint {
                Vec::new()
            } else {
                s.effort[range].to_vec()
            },
            timestamp: Self::stamp(if setpoint { s.time } else { s.measured_time }),
        }
    }
}

impl Arm for Psm {
    fn name(&self) -> &str {
        &self.name
    }

    fn configuration_js(&self) -> &[JointInfo] {
        &self.joints
    }

    fn operating_state(&mut self) -> Result<OperatingStatus, PsmError> {
        let s = self.snapshot();
        let pending =
            self.arm.applied.load(Ordering::Acquire) < self.arm.sent.load(Ordering::Acquire);
        Ok(OperatingStatus {
            state: s.state.crtk(),
            is_homed: s.is_homed,
            is_busy: s.is_busy || pending,
            fault_reason: s.fault.map(|f| f.to_string()),
        })
    }

    fn state_command(&mut self, command: StateCommand) -> Result<(), PsmError> {
        self.send(Request::State(command))
    }

    fn measured_js(&mut self) -> Result<JointState, PsmError> {
        let s = self.snapshot();
        Ok(self.js(&s, false, 0..PSM_JOINTS))
    }

    fn setpoint_js(&mut self) -> Result<JointState, PsmError> {
        let s = self.snapshot();
        Ok(self.js(&s, true, 0..PSM_JOINTS))
    }

    fn measured_cp(&mut self) -> Result<CartesianState, PsmError> {
        let s = self.snapshot();
        let mut q = [0.0; PSM_JOINTS];
        q.copy_from_slice(&s.position[..PSM_JOINTS]);
        Ok(CartesianState {
            tip_in_base: self.kin.forward(&q),
            timestamp: Self::stamp(s.measured_time),
        })
    }

    fn setpoint_cp(&mut self) -> Result<CartesianState, PsmError> {
        let s = self.snapshot();
        let mut q = [0.0; PSM_JOINTS];
        q.copy_from_slice(&s.setpoint[..PSM_JOINTS]);
        Ok(CartesianState {
            tip_in_base: self.kin.forward(&q),
            timestamp: Self::stamp(s.time),
        })
    }

    fn servo_jp(&mut self, position: &[f64]) -> Result<(), PsmError> {
        let q = self.check_joints(position)?;
        self.ready("servo_jp")?;
        self.send(Request::ServoJp(q))
    }

    fn servo_cp(&mut self, tip_in_base: &Isometry3<f64>) -> Result<(), PsmError> {
        let s = self.ready("servo_cp")?;
        let q = self.ik(tip_in_base, &s)?;
        // A stream's set points are a period's motion apart. A joint asked to move farther than
        // it can in SERVO_JUMP_S at its speed limit is the IK changing branches (the roll at its
        // ±260° limit, where the same pose is a full turn back): the PID would chase the step
        // at full torque, spinning the tool and what it holds. The dVRK's PID refuses such a
        // step as a tracking error; so does this arm, before anything is sent.
        for (j, (joint, (to, from))) in self
            .joints
            .iter()
            .zip(q.iter().zip(&s.setpoint))
            .enumerate()
        {
            let most = joint.max_velocity * SERVO_JUMP_S;
            if j < PSM_JOINTS && (to - from).abs() > most {
                return Err(PsmError::Jump {
                    arm: self.name.clone(),
                    joint: joint.name.clone(),
                    from: *from,
                    to: *to,
                    most,
                });
            }
        }
        self.send(Request::ServoJp(q))
    }

    fn move_jp(&mut self, goal: &[f64]) -> Result<(), PsmError> {
        let q = self.check_joints(goal)?;
        self.ready("move_jp")?;
        self.send(Request::MoveJp(q))
    }

    fn move_cp(&mut self, goal_tip_in_base: &Isometry3<f64>) -> Result<(), PsmError> {
        let s = self.ready("move_cp")?;
        self.ik(goal_tip_in_base, &s)?;
        self.send(Request::MoveCp(*goal_tip_in_base))
    }

    fn hold(&mut self) -> Result<(), PsmError> {
        self.send(Request::Hold)
    }

    fn trajectory_limits(&self) -> TrajectoryLimits {
        self.limits
    }

    fn set_trajectory_limits(&mut self, limits: TrajectoryLimits) -> Result<(), PsmError> {
        let ok = [
            limits.linear_speed,
            limits.angular_speed,
            limits.joint_speed_ratio,
        ]
        .iter()
        .all(|v| v.is_finite() && *v > 0.0)
            && limits.joint_speed_ratio <= 1.0;
        if !ok {
            return Err(PsmError::Invalid {
                arm: self.name.clone(),
                what: format!("trajectory limits {limits:?}"),
            });
        }
        self.limits = limits;
        self.send(Request::Limits(limits))
    }
}

impl Gripper for Psm {
    fn jaw_measured_js(&mut self) -> Result<JointState, PsmError> {
        let s = self.snapshot();
        Ok(self.js(&s, false, PSM_JOINTS..PSM_JOINTS + 1))
    }

    fn jaw_setpoint_js(&mut self) -> Result<JointState, PsmError> {
        let s = self.snapshot();
        Ok(self.js(&s, true, PSM_JOINTS..PSM_JOINTS + 1))
    }

    fn jaw_servo_jp(&mut self, angle: f64) -> Result<(), PsmError> {
        self.check_jaw(angle)?;
        self.ready("jaw_servo_jp")?;
        self.send(Request::JawServoJp(angle))
    }

    fn jaw_move_jp(&mut self, angle: f64) -> Result<(), PsmError> {
        self.check_jaw(angle)?;
        self.ready("jaw_move_jp")?;
        self.send(Request::JawMoveJp(angle))
    }
}

impl Psm {
    fn check_jaw(&self, angle: f64) -> Result<(), PsmError> {
        if !angle.is_finite() {
            return Err(PsmError::Invalid {
                arm: self.name.clone(),
                what: "jaw angle is not finite".into(),
            });
        }
        let (lo, hi) = self.jaw_limits;
        if angle < lo || angle > hi {
            return Err(PsmError::JointLimit {
                arm: self.name.clone(),
                joint: "jaw".into(),
                value: angle,
                lower: lo,
                upper: hi,
            });
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cycle(at: f64, period: f64) -> SlowCycle {
        SlowCycle {
            at,
            period,
            late: period - 1.0 / 1500.0,
            prev_read: 1e-4,
            prev_work: 2e-4,
        }
    }

    #[test]
    fn period_statistics_keep_the_slowest_and_the_tail() {
        let nominal = 1.0 / 1500.0;
        let mut s = Stats::new();
        for k in 0..9_990 {
            s.record_period(cycle(k as f64 * nominal, nominal), nominal);
        }
        // ten slow ones: 2, 4, ..., 20 ms, the 31 ms one a watchdog's worth
        for k in 1..=9 {
            s.record_period(cycle(100.0 + k as f64, 2e-3 * k as f64), nominal);
        }
        s.record_period(cycle(200.0, 0.031), nominal);
        let r = s.report().periods;
        assert!((r.p50 - 0.00067).abs() < 1.5e-5, "{}", r.p50);
        assert!((r.p99 - 0.00067).abs() < 1.5e-5, "{}", r.p99);
        // the 99.9th percentile is the 9 990th period, the last nominal one
        assert!((r.p999 - 0.00067).abs() < 1.5e-5, "{}", r.p999);
        assert_eq!(r.max, 0.031);
        assert_eq!((r.over_2x, r.over_10ms, r.over_30ms), (10, 5, 1));
        let periods_us: Vec<i64> = r
            .slowest
            .iter()
            .map(|c| (c.period * 1e6).round() as i64)
            .collect();
        assert_eq!(
            periods_us,
            [31_000, 18_000, 16_000, 14_000, 12_000, 10_000, 8_000, 6_000]
        );
        assert_eq!(r.slowest[0].at, 200.0);
        // the bins add up, and the slow ones sit where they belong
        assert_eq!(r.bins.iter().sum::<u64>(), 10_000);
        assert_eq!(r.bins[2], 9_990, "[0.65, 0.7) ms: {:?}", r.bins);
        assert_eq!(
            r.bins[PERIOD_BIN_EDGES_MS.len()],
            1,
            "above 30 ms: {:?}",
            r.bins
        );
    }

    #[test]
    fn virtual_clocks_report_no_periods() {
        let s = Stats::new();
        let r = s.report();
        assert_eq!(r.periods.p99, 0.0);
        assert!(r.periods.slowest.is_empty());
    }
}
