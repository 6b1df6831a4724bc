//! The arm controller: operating states, power sequences, encoder bias, homing, joint PID,
//! trajectories and the host safety checks, as one deterministic step function.
//!
//! [`Controller::step`] takes what the boards reported this cycle ([`Inputs`]: raw status,
//! encoder, ADC and motor-status quadlets, and the time) and fills what to send ([`Outputs`]:
//! DAC quadlets, one control quadlet per board, occasional register writes). It reads no clock
//! and does no IO, so the IO loop ([`super::psm`]) can run it against real or simulated boards,
//! on the wall clock or lockstep, and unit tests can run it against synthetic inputs.
//!
//! States (sawIntuitiveResearchKit): `Disabled → Powering → Enabled → Biasing (encoders from
//! pots) → Homing → Homed`, plus `Paused` and `Fault`. Any safety check that trips powers the arm
//! off and enters `Fault` with a [`FaultReason`]; `Disable` clears it.
//!
//! The encoders' bias outlives a power-off: a fault that leaves the encoders counting (a
//! watchdog timeout, an amplifier that went off, an over-current) keeps the arm *homed*
//! (`Snapshot::is_homed`), and `Enable` then powers it back straight to `Homed`; a fault that
//! loses them ([`FaultReason::loses_encoders`]: a board reset, an encoder overflow, a pot/encoder
//! mismatch, lost communication) drops the bias, and the arm must be homed again.
//!
//! A board that reboots (power-up state, encoder counters restarted from their preload) is
//! detected by the boards' FireWire bus generation changing ([`Inputs::bus_resets`]) while the
//! board's power is off though the arm powers it: the arm faults with
//! [`FaultReason::BoardReset`], its encoders lost (the counters restarted). A bus reset while
//! the arm is powered off (disabled or in FAULT) cannot be told apart from another board's: the
//! bias is dropped to be safe. Without a bus generation (an Ethernet-only rig with no FireWire
//! between its boards) a reboot shows as an amplifier that went off, and the pot/encoder check
//! catches the restarted counters.
//!
//! Conversions go through [`ArmIo`]; joints are the coupling's rows (PSM: 6 arm joints + jaw).
//! The encoder bias is kept in software (an offset added to the encoder position) rather than
//! written as a preload, so that a lost write on a lossy link cannot corrupt it.

// index loops over several per-joint arrays read clearer than zipped iterators here
#![allow(clippy::needless_range_loop)]

use super::config::{ArmConfig, MAX_ACTUATORS};
use super::io::ArmIo;
use super::kinematics::{PsmKinematics, PSM_JOINTS};
use crate::wire::regs::{dac, encoder, motor_status, status};
use mts_hal::{StateCommand, TrajectoryLimits};
use nalgebra::{Isometry3, Translation3};

/// Most boards one arm spans.
pub const MAX_ARM_BOARDS: usize = 4;
/// Register writes the controller may ask for in one cycle.
pub const MAX_QUADLET_WRITES: usize = MAX_ARM_BOARDS;
/// Peak linear acceleration of Cartesian trajectories, m/s² (profiles are jerk-limited:
/// [`Profile`]).
pub const CARTESIAN_LINEAR_ACCEL: f64 = 0.2;
/// Angular acceleration of Cartesian trajectories, rad/s².
pub const CARTESIAN_ANGULAR_ACCEL: f64 = 2.0;

/// Operating state of the arm (finer than CRTK's; see [`ArmState::crtk`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum ArmState {
    /// Powered off.
    Disabled,
    /// Power-on sequence running (relay, power, motor voltage, amplifiers).
    Powering,
    /// Powered, PID holding; encoders not biased / not homed.
    Enabled,
    /// Averaging pots to bias the encoders.
    Biasing,
    /// Homing trajectory running.
    Homing,
    /// Homed and ready.
    Homed,
    /// Holding; motion commands ignored until resume.
    Paused,
    /// A safety check tripped; powered off.
    Fault,
}

impl ArmState {
    /// The CRTK state.
    pub fn crtk(self) -> mts_hal::OperatingState {
        use mts_hal::OperatingState as O;
        match self {
            ArmState::Disabled | ArmState::Powering => O::Disabled,
            ArmState::Enabled | ArmState::Biasing | ArmState::Homing | ArmState::Homed => {
                O::Enabled
            }
            ArmState::Paused => O::Paused,
            ArmState::Fault => O::Fault,
        }
    }
}

/// Stage of the power-on sequence that timed out.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, serde::Serialize, serde::Deserialize)]
pub enum PowerStage {
    /// Motor voltage good did not rise.
    MotorVoltage,
    /// Not every amplifier reported on.
    Amplifiers,
}

/// Why the arm went to FAULT.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize, thiserror::Error)]
pub enum FaultReason {
    /// Too many consecutive cycles without a valid read.
    #[error("communication lost with board {board} ({failures} failed cycles)")]
    CommunicationLost {
        /// Board id.
        board: u8,
        /// Consecutive failed cycles.
        failures: u32,
    },
    /// A board's watchdog expired (the host stopped writing for longer than its period).
    #[error("board {board} watchdog timeout")]
    WatchdogTimeout {
        /// Board id.
        board: u8,
    },
    /// The FPGA current safety check tripped.
    #[error("FPGA current safety trip on actuator {actuator}")]
    FpgaCurrentTrip {
        /// 0-based actuator.
        actuator: u8,
    },
    /// An amplifier went off while enabled.
    #[error("amplifier of actuator {actuator} turned off")]
    AmplifierOff {
        /// 0-based actuator.
        actuator: u8,
    },
    /// Measured current above the feedback limit for too long.
    #[error("over-current on actuator {actuator}: {measured:.3} A above {limit:.3} A")]
    OverCurrent {
        /// 0-based actuator.
        actuator: u8,
        /// Measured current, A.
        measured: f64,
        /// Limit, A.
        limit: f64,
    },
    /// Pot and encoder disagree for longer than the latency.
    #[error("pot/encoder mismatch on actuator {actuator}: pot {pot:.4}, encoder {encoder:.4}")]
    PotEncoderMismatch {
        /// 0-based actuator.
        actuator: u8,
        /// Pot position, rad or m.
        pot: f64,
        /// Encoder position, rad or m.
        encoder: f64,
    },
    /// A board is too hot.
    #[error("board {board} temperature {celsius:.1} °C above the limit")]
    Temperature {
        /// Board id.
        board: u8,
        /// Temperature, °C.
        celsius: f64,
    },
    /// An encoder counter overflowed.
    #[error("encoder overflow on actuator {actuator}")]
    EncoderOverflow {
        /// 0-based actuator.
        actuator: u8,
    },
    /// The IO loop ran too slowly.
    #[error("IO period {average:.6} s above {expected:.6} s")]
    IoPeriod {
        /// Averaged period, s.
        average: f64,
        /// Limit, s.
        expected: f64,
    },
    /// The power-on sequence timed out.
    #[error("power-on timed out waiting for {stage:?}")]
    PowerTimeout {
        /// Which stage.
        stage: PowerStage,
    },
    /// Homing did not reach its goal in time.
    #[error("homing failed: joint {joint} is {error:.4} from its goal")]
    HomingFailed {
        /// 0-based joint.
        joint: u8,
        /// Remaining error, rad or m.
        error: f64,
    },
    /// A board came back in its power-up state (it rebooted, or lost power): the bus generation
    /// changed with its power off.
    #[error("board {board} was reset (rebooted){}", if *encoders_lost { "; its encoders were lost: home the arm again" } else { "; encoders kept" })]
    BoardReset {
        /// Board id.
        board: u8,
        /// Its encoder counters restarted from their preload: the bias is gone.
        encoders_lost: bool,
    },
}

impl FaultReason {
    /// Whether the encoders can no longer be trusted after this fault (the arm must be homed
    /// again): a board reset that lost them, an encoder overflow, a pot/encoder mismatch, or
    /// lost communication (the boards may have rebooted unseen).
    pub fn loses_encoders(&self) -> bool {
        match self {
            FaultReason::BoardReset { encoders_lost, .. } => *encoders_lost,
            FaultReason::EncoderOverflow { .. }
            | FaultReason::PotEncoderMismatch { .. }
            | FaultReason::CommunicationLost { .. } => true,
            _ => false,
        }
    }
}

/// One board's raw readings this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct BoardInputs {
    /// The read succeeded.
    pub ok: bool,
    /// Status quadlet.
    pub status: u32,
    /// Temperature quadlet.
    pub temperature: u32,
}

/// One actuator's raw readings this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ActuatorInputs {
    /// Encoder position quadlet (count, overflow bit).
    pub encoder: u32,
    /// ADC quadlet (pot 31:16, current 15:0).
    pub adc: u32,
    /// Motor status quadlet.
    pub motor_status: u32,
}

/// What the boards reported this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Inputs {
    /// Time of the cycle on the loop's clock, s.
    pub time: f64,
    /// Time since the previous cycle, s.
    pub dt: f64,
    /// Per board, in [`ArmConfig::boards`] order.
    pub boards: [BoardInputs; MAX_ARM_BOARDS],
    /// Per actuator.
    pub actuators: [ActuatorInputs; MAX_ACTUATORS],
    /// FireWire bus generation changes the port has seen so far (bus resets: a board rebooted
    /// or was replugged); an increase since the last cycle makes the controller look for a
    /// board in its power-up state.
    pub bus_resets: u64,
}

/// A register write the loop must send.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct QuadletWrite {
    /// Index into [`ArmConfig::boards`].
    pub board: usize,
    /// Register offset.
    pub addr: u16,
    /// Value.
    pub value: u32,
}

/// What to send this cycle.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Outputs {
    /// Full DAC quadlet per actuator.
    pub dac: [u32; MAX_ACTUATORS],
    /// Control quadlet per board (0 = no-op).
    pub control: [u32; MAX_ARM_BOARDS],
    /// Register writes (`None` = nothing).
    pub quadlets: [Option<QuadletWrite>; MAX_QUADLET_WRITES],
}

/// A command from the API.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Request {
    /// CRTK state command.
    State(StateCommand),
    /// Streamed arm joint set point (6 joints).
    ServoJp([f64; PSM_JOINTS]),
    /// Streamed jaw set point, rad.
    JawServoJp(f64),
    /// Joint trajectory of the arm.
    MoveJp([f64; PSM_JOINTS]),
    /// Cartesian trajectory of the tip.
    MoveCp(Isometry3<f64>),
    /// Jaw trajectory, rad.
    JawMoveJp(f64),
    /// Stop trajectories and hold.
    Hold,
    /// New trajectory limits.
    Limits(TrajectoryLimits),
}

/// A copy of the controller's state, for the API.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Snapshot {
    /// State.
    pub state: ArmState,
    /// Encoders biased and homing done.
    pub is_homed: bool,
    /// Powering, biasing, homing or a trajectory running.
    pub is_busy: bool,
    /// Why the arm is in FAULT.
    pub fault: Option<FaultReason>,
    /// A board is above the temperature warning.
    pub temperature_warning: bool,
    /// Time of the last cycle, s.
    pub time: f64,
    /// Cycles run.
    pub cycles: u64,
    /// Cycles with a failed read.
    pub failed_cycles: u64,
    /// Measured joint positions (rad / m), arm joints then the jaw.
    pub position: [f64; MAX_ACTUATORS],
    /// Measured joint velocities.
    pub velocity: [f64; MAX_ACTUATORS],
    /// Measured joint efforts (from currents), N·m / N.
    pub effort: [f64; MAX_ACTUATORS],
    /// Joint set points.
    pub setpoint: [f64; MAX_ACTUATORS],
    /// Time of the last valid measurement, s (0 = none yet).
    pub measured_time: f64,
    /// Measured actuator currents, A.
    pub current: [f64; MAX_ACTUATORS],
    /// Last IK failure during a Cartesian trajectory (the arm then holds).
    pub ik_failed: bool,
    /// Times the encoders were biased from the pots (homings begun), since the start.
    pub homings: u32,
    /// Faults so far.
    pub faults: u32,
}

/// Normalised jerk-limited profile of a path parameter s: 0 → 1 (a "modified trapezoid").
///
/// The rate ds/dt rises from 0 to its peak along a half cosine, cruises, and falls along a half
/// cosine: the acceleration is continuous (a sine arc, peak `a`), so the jerk is bounded, at
/// most `2 a² / v_peak` (π²·v_peak / (2 t_ramp²)). A ramp lasts `t_ramp = π v_peak / (2a)` and
/// covers `v_peak t_ramp / 2`, as a linear ramp of the same duration would. When the path is
/// too short to reach `v`, the peak rate is `sqrt(2a/π)` and there is no cruise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Profile {
    t0: f64,
    ta: f64,
    tc: f64,
    v: f64,
}

impl Profile {
    /// A profile starting at `t0` with peak rate at most `v` (1/s) and peak acceleration `a`
    /// (1/s²).
    pub fn new(t0: f64, v: f64, a: f64) -> Self {
        let (v, a) = (v.max(1e-9), a.max(1e-9));
        let half_pi = std::f64::consts::FRAC_PI_2;
        // both ramps together cover π v² / (2a)
        let (v, tc) = if half_pi * v * v / a >= 1.0 {
            ((a / half_pi).sqrt(), 0.0)
        } else {
            (v, (1.0 - half_pi * v * v / a) / v)
        };
        Self {
            t0,
            ta: half_pi * v / a,
            tc,
            v,
        }
    }
    /// Total duration, s.
    pub fn duration(&self) -> f64 {
        2.0 * self.ta + self.tc
    }
    /// End time, s.
    pub fn end(&self) -> f64 {
        self.t0 + self.duration()
    }
    /// Largest |d³s/dt³| of the profile, 1/s³.
    pub fn max_jerk(&self) -> f64 {
        let w = std::f64::consts::PI / self.ta;
        self.v * w * w / 2.0
    }
    /// `(s, ds/dt)` at time `t`.
    pub fn at(&self, t: f64) -> (f64, f64) {
        let t = (t - self.t0).max(0.0);
        let (ta, tc, v) = (self.ta, self.tc, self.v);
        let w = std::f64::consts::PI / ta;
        // distance and rate `r` into a ramp from rest
        let ramp = |r: f64| {
            (
                0.5 * v * (r - (w * r).sin() / w),
                0.5 * v * (1.0 - (w * r).cos()),
            )
        };
        if t < ta {
            ramp(t)
        } else if t < ta + tc {
            (0.5 * v * ta + v * (t - ta), v)
        } else if t < 2.0 * ta + tc {
            let (d, sd) = ramp(2.0 * ta + tc - t);
            (1.0 - d, sd)
        } else {
            (1.0, 0.0)
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum ArmMotion {
    None,
    Joint {
        start: [f64; PSM_JOINTS],
        goal: [f64; PSM_JOINTS],
        prof: Profile,
    },
    Cart {
        start: Isometry3<f64>,
        goal: Isometry3<f64>,
        prof: Profile,
    },
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct JawMotion {
    start: f64,
    goal: f64,
    prof: Profile,
}

/// The controller. See the [module docs](self).
#[derive(Debug, Clone)]
pub struct Controller {
    cfg: ArmConfig,
    io: ArmIo,
    kin: PsmKinematics,
    n: usize,
    nb: usize,
    act_board: [usize; MAX_ACTUATORS],
    act_axis: [u8; MAX_ACTUATORS],
    amp_mask: [u8; MAX_ARM_BOARDS],
    state: ArmState,
    paused_from: ArmState,
    want_home: bool,
    biased: bool,
    fault: Option<FaultReason>,
    limits: TrajectoryLimits,
    // state timers
    state_since: f64,
    mv_good_at: Option<f64>,
    last_amp_request: f64,
    last_watchdog_write: f64,
    power_off_cycles: u32,
    bias_count: u32,
    bias_sum: [f64; MAX_ACTUATORS],
    homing_goal: [f64; MAX_ACTUATORS],
    homing_end: f64,
    // measurements
    bias: [f64; MAX_ACTUATORS],
    a_meas: [f64; MAX_ACTUATORS],
    a_pot: [f64; MAX_ACTUATORS],
    current: [f64; MAX_ACTUATORS],
    q_meas: [f64; MAX_ACTUATORS],
    q_prev: [f64; MAX_ACTUATORS],
    qd_meas: [f64; MAX_ACTUATORS],
    tau_meas: [f64; MAX_ACTUATORS],
    have_meas: bool,
    measured_time: f64,
    // control
    pid_on: bool,
    q_set: [f64; MAX_ACTUATORS],
    qd_set: [f64; MAX_ACTUATORS],
    integral: [f64; MAX_ACTUATORS],
    last_dac: [u32; MAX_ACTUATORS],
    motion: ArmMotion,
    jaw_motion: Option<JawMotion>,
    ik_failed: bool,
    last_servo_time: f64,
    // safety
    over_current: [u32; MAX_ACTUATORS],
    pot_bad_since: [Option<f64>; MAX_ACTUATORS],
    failures: u32,
    failed_cycles: u64,
    period_avg: f64,
    temperature_warning: bool,
    time: f64,
    cycles: u64,
    // board resets
    bus_resets: u64,
    homings: u32,
    faults: u32,
}

const WATCHDOG_TICK: f64 = 256.0 / 49.152e6;
const AMP_REQUEST_EVERY: f64 = 0.05;
const POWER_OFF_CYCLES: u32 = 30;

impl Controller {
    /// A controller for a validated config, in `Disabled`.
    pub fn new(cfg: &ArmConfig) -> Self {
        let n = cfg.actuators.len().min(MAX_ACTUATORS);
        let nb = cfg.boards.len().min(MAX_ARM_BOARDS);
        let mut act_board = [0; MAX_ACTUATORS];
        let mut act_axis = [0; MAX_ACTUATORS];
        let mut amp_mask = [0u8; MAX_ARM_BOARDS];
        for (i, a) in cfg.actuators.iter().enumerate().take(n) {
            let b = cfg.boards.iter().position(|b| b.id == a.board).unwrap_or(0);
            act_board[i] = b.min(MAX_ARM_BOARDS - 1);
            act_axis[i] = a.axis;
            amp_mask[act_board[i]] |= 1 << (a.axis & 7);
        }
        let io = ArmIo::new(cfg);
        let mut last_dac = [0; MAX_ACTUATORS];
        for (i, d) in last_dac.iter_mut().enumerate().take(n) {
            *d = dac::command(io.dac_bits(i, 0.0), 0, None);
        }
        Self {
            kin: cfg.kinematics,
            cfg: cfg.clone(),
            io,
            n,
            nb,
            act_board,
            act_axis,
            amp_mask,
            state: ArmState::Disabled,
            paused_from: ArmState::Homed,
            want_home: false,
            biased: false,
            fault: None,
            limits: TrajectoryLimits::default(),
            state_since: 0.0,
            mv_good_at: None,
            last_amp_request: f64::NEG_INFINITY,
            last_watchdog_write: f64::NEG_INFINITY,
            power_off_cycles: 0,
            bias_count: 0,
            bias_sum: [0.0; MAX_ACTUATORS],
            homing_goal: [0.0; MAX_ACTUATORS],
            homing_end: 0.0,
            bias: [0.0; MAX_ACTUATORS],
            a_meas: [0.0; MAX_ACTUATORS],
            a_pot: [0.0; MAX_ACTUATORS],
            current: [0.0; MAX_ACTUATORS],
            q_meas: [0.0; MAX_ACTUATORS],
            q_prev: [0.0; MAX_ACTUATORS],
            qd_meas: [0.0; MAX_ACTUATORS],
            tau_meas: [0.0; MAX_ACTUATORS],
            have_meas: false,
            measured_time: 0.0,
            pid_on: false,
            q_set: [0.0; MAX_ACTUATORS],
            qd_set: [0.0; MAX_ACTUATORS],
            integral: [0.0; MAX_ACTUATORS],
            last_dac,
            motion: ArmMotion::None,
            jaw_motion: None,
            ik_failed: false,
            last_servo_time: f64::NEG_INFINITY,
            over_current: [0; MAX_ACTUATORS],
            pot_bad_since: [None; MAX_ACTUATORS],
            failures: 0,
            failed_cycles: 0,
            period_avg: cfg.timing.period,
            temperature_warning: false,
            time: 0.0,
            cycles: 0,
            bus_resets: 0,
            homings: 0,
            faults: 0,
        }
    }

    /// The configuration.
    pub fn config(&self) -> &ArmConfig {
        &self.cfg
    }

    /// Board index and axis of actuator `i`.
    pub fn actuator_channel(&self, i: usize) -> (usize, u8) {
        (self.act_board[i], self.act_axis[i])
    }

    /// Current state.
    pub fn state(&self) -> ArmState {
        self.state
    }

    /// Whether a trajectory (arm or jaw) is running.
    fn moving(&self) -> bool {
        !matches!(self.motion, ArmMotion::None) || self.jaw_motion.is_some()
    }

    /// A copy of the state for the API.
    pub fn snapshot(&self) -> Snapshot {
        let busy = matches!(
            self.state,
            ArmState::Powering | ArmState::Biasing | ArmState::Homing
        ) || (self.state == ArmState::Homed && self.moving())
            || (self.want_home && self.state == ArmState::Enabled);
        Snapshot {
            state: self.state,
            // homed = the encoders' bias holds (also while powered off after a fault that kept
            // them); not while a homing runs
            is_homed: self.biased && !matches!(self.state, ArmState::Homing | ArmState::Biasing),
            is_busy: busy,
            fault: self.fault,
            temperature_warning: self.temperature_warning,
            time: self.time,
            cycles: self.cycles,
            failed_cycles: self.failed_cycles,
            position: self.q_meas,
            velocity: self.qd_meas,
            effort: self.tau_meas,
            setpoint: self.q_set,
            measured_time: self.measured_time,
            current: self.current,
            ik_failed: self.ik_failed,
            homings: self.homings,
            faults: self.faults,
        }
    }

    fn enter(&mut self, s: ArmState) {
        self.state = s;
        self.state_since = self.time;
    }

    fn fault(&mut self, reason: FaultReason) {
        if self.state == ArmState::Fault {
            return;
        }
        self.fault = Some(reason);
        self.faults += 1;
        self.power_off();
        if reason.loses_encoders() {
            self.biased = false;
        }
        self.enter(ArmState::Fault);
    }

    fn power_off(&mut self) {
        self.pid_on = false;
        self.motion = ArmMotion::None;
        self.jaw_motion = None;
        self.want_home = false;
        self.power_off_cycles = POWER_OFF_CYCLES;
    }

    fn hold_here(&mut self) {
        self.motion = ArmMotion::None;
        self.jaw_motion = None;
        self.q_set = self.q_meas;
        self.qd_set = [0.0; MAX_ACTUATORS];
        self.integral = [0.0; MAX_ACTUATORS];
    }

    fn ready_for_motion(&self) -> bool {
        self.state == ArmState::Homed
    }

    /// Applies an API command (ignored when the state does not accept it; the API checks first).
    pub fn request(&mut self, r: Request) {
        match r {
            Request::State(c) => self.state_command(c),
            Request::Limits(l) => self.limits = l,
            _ if !self.ready_for_motion() => {}
            Request::ServoJp(q) => {
                self.motion = ArmMotion::None;
                // velocity feed-forward from consecutive set points of a stream (< 50 ms apart)
                let dt = self.time - self.last_servo_time;
                let streaming = dt > 0.0 && dt < 0.05;
                for (j, v) in q.iter().enumerate() {
                    let v = v.clamp(self.cfg.joints[j].lower, self.cfg.joints[j].upper);
                    self.qd_set[j] = if streaming {
                        (v - self.q_set[j]) / dt
                    } else {
                        0.0
                    };
                    self.q_set[j] = v;
                }
                self.last_servo_time = self.time;
            }
            Request::JawServoJp(a) => {
                self.jaw_motion = None;
                if let Some(j) = self.cfg.joints.get(PSM_JOINTS) {
                    self.q_set[PSM_JOINTS] = a.clamp(j.lower, j.upper);
                    self.qd_set[PSM_JOINTS] = 0.0;
                }
            }
            Request::MoveJp(goal) => {
                let mut start = [0.0; PSM_JOINTS];
                start.copy_from_slice(&self.q_set[..PSM_JOINTS]);
                let mut g = goal;
                for (j, v) in g.iter_mut().enumerate() {
                    *v = v.clamp(self.cfg.joints[j].lower, self.cfg.joints[j].upper);
                }
                let ratio = self.limits.joint_speed_ratio.clamp(1e-3, 1.0);
                let (mut vs, mut as_) = (f64::INFINITY, f64::INFINITY);
                for j in 0..PSM_JOINTS {
                    let d = (g[j] - start[j]).abs();
                    if d > 1e-12 {
                        vs = vs.min(ratio * self.cfg.joints[j].max_velocity / d);
                        as_ = as_.min(ratio * self.cfg.joints[j].max_acceleration / d);
                    }
                }
                if vs.is_finite() {
                    self.motion = ArmMotion::Joint {
                        start,
                        goal: g,
                        prof: Profile::new(self.time, vs, as_),
                    };
                    self.ik_failed = false;
                }
            }
            Request::MoveCp(goal) => {
                let mut q = [0.0; PSM_JOINTS];
                q.copy_from_slice(&self.q_set[..PSM_JOINTS]);
                let start = self.kin.forward(&q);
                let l = (goal.translation.vector - start.translation.vector).norm();
                let th = start.rotation.angle_to(&goal.rotation);
                let (mut vs, mut as_) = (f64::INFINITY, f64::INFINITY);
                if l > 1e-9 {
                    vs = vs.min(self.limits.linear_speed.max(1e-6) / l);
                    as_ = as_.min(CARTESIAN_LINEAR_ACCEL / l);
                }
                if th > 1e-9 {
                    vs = vs.min(self.limits.angular_speed.max(1e-6) / th);
                    as_ = as_.min(CARTESIAN_ANGULAR_ACCEL / th);
                }
                if vs.is_finite() {
                    self.motion = ArmMotion::Cart {
                        start,
                        goal,
                        prof: Profile::new(self.time, vs, as_),
                    };
                    self.ik_failed = false;
                }
            }
            Request::JawMoveJp(goal) => {
                let Some(j) = self.cfg.joints.get(PSM_JOINTS) else {
                    return;
                };
                let start = self.q_set[PSM_JOINTS];
                let goal = goal.clamp(j.lower, j.upper);
                let d = (goal - start).abs();
                if d > 1e-12 {
                    let ratio = self.limits.joint_speed_ratio.clamp(1e-3, 1.0);
                    self.jaw_motion = Some(JawMotion {
                        start,
                        goal,
                        prof: Profile::new(
                            self.time,
                            ratio * j.max_velocity / d,
                            ratio * j.max_acceleration / d,
                        ),
                    });
                }
            }
            Request::Hold => {
                self.motion = ArmMotion::None;
                self.jaw_motion = None;
                self.qd_set = [0.0; MAX_ACTUATORS];
            }
        }
    }

    fn state_command(&mut self, c: StateCommand) {
        match c {
            StateCommand::Enable => {
                if matches!(self.state, ArmState::Disabled) {
                    self.start_power();
                }
            }
            StateCommand::Home => match self.state {
                ArmState::Disabled => {
                    self.start_power();
                    self.want_home = true;
                }
                ArmState::Powering => self.want_home = true,
                ArmState::Enabled | ArmState::Homed => self.start_bias(),
                _ => {}
            },
            StateCommand::Disable => {
                if self.state != ArmState::Disabled {
                    let was_powered = self.state != ArmState::Fault;
                    self.fault = None;
                    if was_powered {
                        self.power_off();
                    }
                    self.enter(ArmState::Disabled);
                }
            }
            StateCommand::Unhome => {
                if matches!(self.state, ArmState::Homed | ArmState::Homing) {
                    self.hold_here();
                    self.biased = false;
                    self.enter(ArmState::Enabled);
                }
            }
            StateCommand::Pause => {
                if matches!(
                    self.state,
                    ArmState::Enabled | ArmState::Homed | ArmState::Homing | ArmState::Biasing
                ) {
                    self.paused_from = if self.state == ArmState::Homed {
                        ArmState::Homed
                    } else {
                        ArmState::Enabled
                    };
                    self.hold_here();
                    self.enter(ArmState::Paused);
                }
            }
            StateCommand::Resume => {
                if self.state == ArmState::Paused {
                    let s = self.paused_from;
                    self.enter(s);
                }
            }
        }
    }

    fn start_power(&mut self) {
        self.fault = None;
        self.mv_good_at = None;
        self.last_amp_request = f64::NEG_INFINITY;
        self.last_watchdog_write = f64::NEG_INFINITY;
        self.power_off_cycles = 0;
        self.over_current = [0; MAX_ACTUATORS];
        self.pot_bad_since = [None; MAX_ACTUATORS];
        self.period_avg = self.cfg.timing.period;
        self.enter(ArmState::Powering);
    }

    fn start_bias(&mut self) {
        self.want_home = false;
        self.biased = false;
        self.bias_count = 0;
        self.bias_sum = [0.0; MAX_ACTUATORS];
        self.motion = ArmMotion::None;
        self.jaw_motion = None;
        self.homings += 1;
        self.enter(ArmState::Biasing);
    }

    fn powered(&self) -> bool {
        !matches!(self.state, ArmState::Disabled | ArmState::Fault)
    }

    /// One control cycle. See the [module docs](self).
    pub fn step(&mut self, inp: &Inputs, out: &mut Outputs) {
        self.time = inp.time;
        self.cycles += 1;
        out.quadlets = [None; MAX_QUADLET_WRITES];
        out.control = [0; MAX_ARM_BOARDS];
        let read_ok = inp.boards[..self.nb].iter().all(|b| b.ok);
        if read_ok {
            self.failures = 0;
            self.measure(inp);
            self.check_board_reset(inp);
        } else {
            self.failures += 1;
            self.failed_cycles += 1;
            if self.powered() && self.failures >= self.cfg.timing.max_read_failures {
                let board = inp.boards[..self.nb]
                    .iter()
                    .position(|b| !b.ok)
                    .map(|b| self.cfg.boards[b].id)
                    .unwrap_or(0);
                self.fault(FaultReason::CommunicationLost {
                    board,
                    failures: self.failures,
                });
            }
        }
        if self.powered() && read_ok {
            self.check_safety(inp);
        }
        if self.powered() && inp.dt > 0.0 {
            self.period_avg += (inp.dt - self.period_avg) / 64.0;
            let limit = self.cfg.safety.io_period_factor * self.cfg.timing.period;
            if self.period_avg > limit {
                let avg = self.period_avg;
                self.fault(FaultReason::IoPeriod {
                    average: avg,
                    expected: limit,
                });
            }
        }
        if read_ok {
            self.run_state(inp);
        }
        self.outputs(inp, out, read_ok);
    }

    fn measure(&mut self, inp: &Inputs) {
        let n = self.n;
        for i in 0..n {
            let a = &inp.actuators[i];
            let counts = encoder::position(a.encoder) as i64;
            self.a_meas[i] = self.io.encoder_position(i, counts) + self.bias[i];
            self.a_pot[i] = self.io.pot_position(i, (a.adc >> 16) as u16);
            self.current[i] = self.io.adc_current(i, a.adc as u16);
        }
        let mut q = [0.0; MAX_ACTUATORS];
        self.io.actuator_to_joint(&self.a_meas[..n], &mut q[..n]);
        let dt = if inp.dt > 0.0 {
            inp.dt
        } else {
            self.cfg.timing.period
        };
        for j in 0..n {
            if self.have_meas {
                let v = (q[j] - self.q_prev[j]) / dt;
                let w = self.cfg.pid[j].velocity_filter;
                self.qd_meas[j] += w * (v - self.qd_meas[j]);
            }
            self.q_prev[j] = q[j];
        }
        self.q_meas = q;
        let mut ta = [0.0; MAX_ACTUATORS];
        for (i, t) in ta.iter_mut().enumerate().take(n) {
            *t = self.io.current_to_effort(i, self.current[i]);
        }
        self.io
            .actuator_effort_to_joint(&ta[..n], &mut self.tau_meas[..n]);
        self.have_meas = true;
        self.measured_time = inp.time;
    }

    /// A board back in its power-up state after a bus reset (see the [module docs](self)).
    fn check_board_reset(&mut self, inp: &Inputs) {
        if inp.bus_resets == self.bus_resets {
            return;
        }
        self.bus_resets = inp.bus_resets;
        if !self.powered() {
            // whose board it was cannot be told: the counters may have restarted
            self.biased = false;
            return;
        }
        if self.state == ArmState::Powering {
            // the boards' power comes up during the sequence, so it is no sign; the counters
            // may have restarted
            self.biased = false;
            return;
        }
        let reset = (0..self.nb).find(|&b| inp.boards[b].status & status::POWER_ENABLE == 0);
        if let Some(b) = reset {
            self.fault(FaultReason::BoardReset {
                board: self.cfg.boards[b].id,
                encoders_lost: true,
            });
        }
    }

    fn check_safety(&mut self, inp: &Inputs) {
        let enabled = !matches!(self.state, ArmState::Powering);
        for b in 0..self.nb {
            let s = inp.boards[b].status;
            let id = self.cfg.boards[b].id;
            let armed = enabled || self.mv_good_at.is_some();
            if armed && s & status::WATCHDOG_TIMEOUT != 0 {
                return self.fault(FaultReason::WatchdogTimeout { board: id });
            }
            let t = inp.boards[b].temperature;
            let hottest = [
                (t >> 8) & 0xFF,
                t & 0xFF,
                (t >> 24) & 0xFF,
                (t >> 16) & 0xFF,
            ]
            .into_iter()
            .map(|v| v as f64 / 2.0)
            .fold(0.0, f64::max);
            if hottest >= self.cfg.safety.temperature_error {
                return self.fault(FaultReason::Temperature {
                    board: id,
                    celsius: hottest,
                });
            }
            self.temperature_warning = hottest >= self.cfg.safety.temperature_warning;
        }
        let sc = self.cfg.safety;
        for i in 0..self.n {
            let ms = inp.actuators[i].motor_status;
            if ms & motor_status::SAFETY_TRIP != 0 {
                return self.fault(FaultReason::FpgaCurrentTrip { actuator: i as u8 });
            }
            if encoder::overflow(inp.actuators[i].encoder) {
                return self.fault(FaultReason::EncoderOverflow { actuator: i as u8 });
            }
            if enabled && ms & motor_status::AMP_ON == 0 {
                return self.fault(FaultReason::AmplifierOff { actuator: i as u8 });
            }
            let limit = if enabled {
                sc.current_factor * self.io.max_current(i) + sc.current_margin
            } else {
                // powering: amplifiers not yet on, no current expected
                sc.current_disabled
            };
            let meas = self.current[i];
            if meas.abs() > limit {
                self.over_current[i] += 1;
                if self.over_current[i] > sc.current_violations {
                    return self.fault(FaultReason::OverCurrent {
                        actuator: i as u8,
                        measured: meas,
                        limit,
                    });
                }
            } else {
                self.over_current[i] = 0;
            }
            if self.biased {
                let a = self.io.actuator(i);
                let (pot, enc) = (self.a_pot[i], self.a_meas[i]);
                // tolerance 0 disables the check, as the dVRK's distance 0
                if a.pot_tolerance > 0.0 && (pot - enc).abs() > a.pot_tolerance {
                    let since = *self.pot_bad_since[i].get_or_insert(self.time);
                    if self.time - since > a.pot_latency {
                        return self.fault(FaultReason::PotEncoderMismatch {
                            actuator: i as u8,
                            pot,
                            encoder: enc,
                        });
                    }
                } else {
                    self.pot_bad_since[i] = None;
                }
            }
        }
    }

    fn run_state(&mut self, inp: &Inputs) {
        let t = self.time;
        match self.state {
            ArmState::Disabled | ArmState::Fault | ArmState::Paused => {}
            ArmState::Powering => {
                let all_mv = inp.boards[..self.nb]
                    .iter()
                    .all(|b| b.status & status::MV_GOOD != 0);
                match self.mv_good_at {
                    None if all_mv => self.mv_good_at = Some(t),
                    None => {
                        if t - self.state_since > self.cfg.timing.mv_good_timeout {
                            self.fault(FaultReason::PowerTimeout {
                                stage: PowerStage::MotorVoltage,
                            });
                        }
                    }
                    Some(_) => {
                        let all_on = (0..self.n)
                            .all(|i| inp.actuators[i].motor_status & motor_status::AMP_ON != 0);
                        if all_on {
                            self.hold_here();
                            self.pid_on = true;
                            self.enter(ArmState::Enabled);
                            if self.want_home {
                                self.start_bias();
                            } else if self.biased {
                                // the encoders kept their bias through the power-off
                                self.enter(ArmState::Homed);
                            }
                        } else if t - self.state_since > self.cfg.timing.power_timeout {
                            self.fault(FaultReason::PowerTimeout {
                                stage: PowerStage::Amplifiers,
                            });
                        }
                    }
                }
            }
            ArmState::Enabled | ArmState::Homed => {}
            ArmState::Biasing => {
                for i in 0..self.n {
                    self.bias_sum[i] += self.a_pot[i] - self.a_meas[i];
                }
                self.bias_count += 1;
                if self.bias_count >= self.cfg.timing.bias_samples {
                    let mut db = [0.0; MAX_ACTUATORS];
                    for (i, d) in db.iter_mut().enumerate().take(self.n) {
                        *d = self.bias_sum[i] / self.bias_count as f64;
                        self.bias[i] += *d;
                        self.a_meas[i] += *d;
                    }
                    let n = self.n;
                    let mut dq = [0.0; MAX_ACTUATORS];
                    self.io.actuator_to_joint(&db[..n], &mut dq[..n]);
                    for j in 0..n {
                        self.q_meas[j] += dq[j];
                        self.q_prev[j] += dq[j];
                        self.q_set[j] += dq[j];
                    }
                    self.biased = true;
                    self.pot_bad_since = [None; MAX_ACTUATORS];
                    self.start_homing();
                }
            }
            ArmState::Homing => {
                let done = self.motion == ArmMotion::None && self.jaw_motion.is_none();
                if done {
                    let tol = self.cfg.timing.homing_tolerance;
                    let worst = (0..self.n)
                        .map(|j| (j, (self.q_meas[j] - self.homing_goal[j]).abs()))
                        .fold((0, 0.0), |a, b| if b.1 > a.1 { b } else { a });
                    if worst.1 <= tol {
                        self.enter(ArmState::Homed);
                    } else if t > self.homing_end + self.cfg.timing.homing_timeout {
                        self.fault(FaultReason::HomingFailed {
                            joint: worst.0 as u8,
                            error: worst.1,
                        });
                    }
                }
            }
        }
    }

    fn start_homing(&mut self) {
        let mut goal = [0.0; MAX_ACTUATORS];
        for j in 0..self.n {
            let jc = &self.cfg.joints[j];
            goal[j] = match &self.cfg.homing_goal {
                Some(g) => g[j],
                None => self.q_meas[j],
            }
            .clamp(jc.lower, jc.upper);
        }
        self.homing_goal = goal;
        self.q_set = self.q_meas;
        self.integral = [0.0; MAX_ACTUATORS];
        self.enter(ArmState::Homing);
        let mut g6 = [0.0; PSM_JOINTS];
        g6.copy_from_slice(&goal[..PSM_JOINTS]);
        let ratio = self.limits.joint_speed_ratio;
        self.limits.joint_speed_ratio = 1.0;
        // trajectories are only accepted when ready; homing sets them directly
        let state = self.state;
        self.state = ArmState::Homed;
        self.request(Request::MoveJp(g6));
        if self.n > PSM_JOINTS {
            self.request(Request::JawMoveJp(goal[PSM_JOINTS]));
        }
        self.state = state;
        self.limits.joint_speed_ratio = ratio;
        let arm_end = match self.motion {
            ArmMotion::Joint { prof, .. } => prof.end(),
            _ => self.time,
        };
        let jaw_end = self.jaw_motion.map(|m| m.prof.end()).unwrap_or(self.time);
        self.homing_end = arm_end.max(jaw_end);
    }

    fn advance_trajectories(&mut self) {
        let t = self.time;
        match self.motion {
            ArmMotion::None => {
                if t - self.last_servo_time > 0.05 {
                    self.qd_set[..PSM_JOINTS].fill(0.0);
                }
            }
            ArmMotion::Joint { start, goal, prof } => {
                let (s, sd) = prof.at(t);
                for j in 0..PSM_JOINTS {
                    self.q_set[j] = start[j] + s * (goal[j] - start[j]);
                    self.qd_set[j] = sd * (goal[j] - start[j]);
                }
                if t >= prof.end() {
                    self.motion = ArmMotion::None;
                    self.qd_set[..PSM_JOINTS].fill(0.0);
                }
            }
            ArmMotion::Cart { start, goal, prof } => {
                let (s, _) = prof.at(t);
                let p = start.translation.vector.lerp(&goal.translation.vector, s);
                let r = start.rotation.slerp(&goal.rotation, s);
                let pose = Isometry3::from_parts(Translation3::from(p), r);
                let mut seed = [0.0; PSM_JOINTS];
                seed.copy_from_slice(&self.q_set[..PSM_JOINTS]);
                match self.kin.inverse(&pose, &seed) {
                    Ok(sol) => {
                        let dt = self.cfg.timing.period;
                        for j in 0..PSM_JOINTS {
                            self.qd_set[j] = (sol.q[j] - self.q_set[j]) / dt;
                            self.q_set[j] = sol.q[j];
                        }
                        if t >= prof.end() {
                            self.motion = ArmMotion::None;
                            self.qd_set[..PSM_JOINTS].fill(0.0);
                        }
                    }
                    Err(_) => {
                        self.ik_failed = true;
                        self.motion = ArmMotion::None;
                        self.qd_set[..PSM_JOINTS].fill(0.0);
                    }
                }
            }
        }
        if let Some(m) = self.jaw_motion {
            let (s, sd) = m.prof.at(t);
            self.q_set[PSM_JOINTS] = m.start + s * (m.goal - m.start);
            self.qd_set[PSM_JOINTS] = sd * (m.goal - m.start);
            if t >= m.prof.end() {
                self.jaw_motion = None;
                self.qd_set[PSM_JOINTS] = 0.0;
            }
        }
    }

    fn outputs(&mut self, inp: &Inputs, out: &mut Outputs, read_ok: bool) {
        let n = self.n;
        let t = self.time;
        match self.state {
            ArmState::Disabled | ArmState::Fault => {
                for i in 0..n {
                    let amp = if self.power_off_cycles > 0 {
                        Some(false)
                    } else {
                        None
                    };
                    self.last_dac[i] = dac::command(self.io.dac_bits(i, 0.0), 0, amp);
                }
                if self.power_off_cycles > 0 {
                    self.power_off_cycles -= 1;
                    for b in 0..self.nb {
                        out.control[b] = status::write_amps(self.amp_mask[b], 0)
                            | status::write_power(false)
                            | status::write_relay(false);
                    }
                }
                out.dac = self.last_dac;
                return;
            }
            ArmState::Powering => {
                for i in 0..n {
                    self.last_dac[i] = dac::command(self.io.dac_bits(i, 0.0), 0, None);
                }
                for b in 0..self.nb {
                    out.control[b] = status::write_relay(true) | status::write_power(true);
                }
                if t - self.last_watchdog_write >= AMP_REQUEST_EVERY {
                    self.last_watchdog_write = t;
                    let wd = (self.cfg.timing.watchdog / WATCHDOG_TICK).round() as u32;
                    for (b, q) in out.quadlets.iter_mut().enumerate().take(self.nb) {
                        *q = Some(QuadletWrite {
                            board: b,
                            addr: 3,
                            value: wd.min(0xFFFF),
                        });
                    }
                }
                if let Some(mv) = self.mv_good_at {
                    if t - self.last_amp_request >= AMP_REQUEST_EVERY && t >= mv {
                        self.last_amp_request = t;
                        for b in 0..self.nb {
                            out.control[b] |=
                                status::write_amps(self.amp_mask[b], self.amp_mask[b]);
                        }
                    }
                }
                out.dac = self.last_dac;
                return;
            }
            _ => {}
        }
        if !read_ok {
            // no fresh measurement: repeat the last command (keeps the watchdog fed)
            out.dac = self.last_dac;
            return;
        }
        if matches!(self.state, ArmState::Homed | ArmState::Homing) {
            self.advance_trajectories();
        }
        if !self.pid_on {
            out.dac = self.last_dac;
            return;
        }
        let dt = if inp.dt > 0.0 {
            inp.dt
        } else {
            self.cfg.timing.period
        };
        let mut tq = [0.0; MAX_ACTUATORS];
        for (j, t) in tq.iter_mut().enumerate().take(n) {
            let g = &self.cfg.pid[j];
            // the dead band as sawControllersPID's: no error (and no damping) inside it, the
            // error less the band outside
            let e = self.q_set[j] - self.q_meas[j];
            let (e, ed) = if g.deadband > 0.0 && e.abs() < g.deadband {
                (0.0, 0.0)
            } else {
                (e - g.deadband.copysign(e), self.qd_set[j] - self.qd_meas[j])
            };
            self.integral[j] =
                (self.integral[j] + g.ki * e * dt).clamp(-g.integral_limit, g.integral_limit);
            let pid = g.kp * e + g.kd * ed + self.integral[j];
            let pid = match g.max_output {
                Some(m) => pid.clamp(-m, m),
                None => pid,
            };
            *t = pid + g.feed_forward;
        }
        let mut ta = [0.0; MAX_ACTUATORS];
        self.io.joint_effort_to_actuator(&tq[..n], &mut ta[..n]);
        for (i, ta) in ta.iter().enumerate().take(n) {
            let amps = self.io.effort_to_current(i, *ta);
            self.last_dac[i] = dac::command(self.io.dac_bits(i, amps), 0, None);
        }
        out.dac = self.last_dac;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn profile_is_continuous_and_respects_limits() {
        for (v, a) in [(0.5, 0.5), (10.0, 2.0), (0.2, 100.0)] {
            let p = Profile::new(1.0, v, a);
            let mut prev = p.at(1.0);
            assert_eq!(prev, (0.0, 0.0));
            let h = 1e-4;
            let mut t = 1.0;
            let mut prev_acc = 0.0;
            let jerk = p.max_jerk();
            while t < p.end() + 0.1 {
                t += h;
                let (s, sd) = p.at(t);
                assert!(sd <= v + 1e-9 && sd >= -1e-12, "{v} {a} {t} {sd}");
                let acc = (sd - prev.1) / h;
                assert!(
                    acc.abs() <= a * (1.0 + 1e-6) + 1e-9,
                    "{v} {a} {t}: accel {acc}"
                );
                // continuous acceleration: the jerk stays bounded (finite differences)
                assert!(
                    (acc - prev_acc).abs() <= jerk * h * 1.01 + 1e-6,
                    "{v} {a} {t}: jerk {}",
                    (acc - prev_acc) / h
                );
                // s is the integral of ds/dt (trapezoid rule, error ≤ h³·jerk/12)
                let err = (s - prev.0 - 0.5 * h * (sd + prev.1)).abs();
                assert!(
                    err <= h * h * h * jerk / 12.0 * 1.1 + 1e-12,
                    "{v} {a} {t}: {err}"
                );
                assert!(s >= prev.0 - 1e-12 && s <= 1.0 + 1e-12);
                prev = (s, sd);
                prev_acc = acc;
            }
            assert_eq!(p.at(p.end() + 1.0), (1.0, 0.0));
            assert!(jerk <= 2.0 * a * a / v.min((a / std::f64::consts::FRAC_PI_2).sqrt()) * 1.0001);
        }
    }

    fn idle_inputs(c: &Controller, t: f64) -> Inputs {
        let mut inp = Inputs {
            time: t,
            dt: c.cfg.timing.period,
            ..Default::default()
        };
        for b in inp.boards.iter_mut() {
            b.ok = true;
            b.status = status::MV_GOOD | status::POWER_ENABLE;
            b.temperature = (60 << 8) | 60; // 30 °C
        }
        for i in 0..c.n {
            let a = &mut inp.actuators[i];
            a.encoder = 0x80_0000;
            let pot_bits = c.io.actuator(i).pot_volts_to_position.invert(0.0)
                / c.io.actuator(i).pot_bits_to_volts.scale;
            a.adc = ((pot_bits.round() as u32) << 16) | c.io.dac_bits(i, 0.0) as u32;
            a.motor_status = motor_status::AMP_ON;
        }
        inp
    }

    fn powered_controller() -> (Controller, f64) {
        let mut cfg = ArmConfig::psm_default("PSM1", 0, 1);
        cfg.timing.bias_samples = 5;
        let mut c = Controller::new(&cfg);
        let mut out = Outputs::default();
        c.request(Request::State(StateCommand::Home));
        let mut t = 0.0;
        for _ in 0..200 {
            t += cfg.timing.period;
            c.step(&idle_inputs(&c, t), &mut out);
        }
        (c, t)
    }

    #[test]
    fn power_bias_home_with_ideal_inputs() {
        let (c, _) = powered_controller();
        assert_eq!(c.state(), ArmState::Homed, "{:?}", c.snapshot().fault);
        let s = c.snapshot();
        assert!(s.is_homed && !s.is_busy);
        // pots read 0 everywhere, so the biased joints are ~0
        assert!(
            s.position.iter().all(|v| v.abs() < 2e-3),
            "{:?}",
            s.position
        );
    }

    #[test]
    fn each_check_faults_with_its_reason_and_powers_off() {
        type Inject = fn(&mut Inputs);
        type Expect = fn(&FaultReason) -> bool;
        let cases: [(Inject, Expect); 6] = [
            (
                |i| i.boards[1].temperature = 140 << 8,
                |f| matches!(f, FaultReason::Temperature { board: 1, .. }),
            ),
            (
                |i| i.actuators[2].encoder |= 1 << 24,
                |f| matches!(f, FaultReason::EncoderOverflow { actuator: 2 }),
            ),
            (
                |i| i.boards[0].status |= status::WATCHDOG_TIMEOUT,
                |f| matches!(f, FaultReason::WatchdogTimeout { board: 0 }),
            ),
            (
                |i| i.actuators[4].motor_status |= motor_status::SAFETY_TRIP,
                |f| matches!(f, FaultReason::FpgaCurrentTrip { actuator: 4 }),
            ),
            (
                |i| i.actuators[0].encoder = 0x80_0000 + 20_000,
                |f| matches!(f, FaultReason::PotEncoderMismatch { actuator: 0, .. }),
            ),
            (
                |i| i.boards[1].ok = false,
                |f| matches!(f, FaultReason::CommunicationLost { board: 1, .. }),
            ),
        ];
        for (k, (inject, expect)) in cases.iter().enumerate() {
            let (mut c, mut t) = powered_controller();
            let mut out = Outputs::default();
            let mut powered_off = false;
            for _ in 0..100 {
                t += c.cfg.timing.period;
                let mut inp = idle_inputs(&c, t);
                inject(&mut inp);
                let before = c.state();
                c.step(&inp, &mut out);
                if before == ArmState::Fault && !powered_off {
                    // the power-off sequence: amps off, power off, relay open
                    let off = status::write_amps(0xF, 0)
                        | status::write_power(false)
                        | status::write_relay(false);
                    assert_eq!(out.control[0] & 0x000F_0F0F, off, "case {k}");
                    powered_off = true;
                }
            }
            assert!(powered_off, "case {k}");
            let s = c.snapshot();
            assert_eq!(s.state, ArmState::Fault, "case {k}");
            let f = s.fault.unwrap();
            assert!(expect(&f), "case {k}: {f}");
        }
    }

    /// Runs `c` for `cycles` idle cycles from `t` with `edit` applied to each input; returns
    /// the time at the end.
    fn run(c: &mut Controller, mut t: f64, cycles: usize, edit: impl Fn(&mut Inputs)) -> f64 {
        let mut out = Outputs::default();
        for _ in 0..cycles {
            t += c.cfg.timing.period;
            let mut inp = idle_inputs(c, t);
            edit(&mut inp);
            c.step(&inp, &mut out);
        }
        t
    }

    #[test]
    fn a_watchdog_fault_keeps_the_bias_and_enable_comes_back_homed() {
        let (mut c, t) = powered_controller();
        let t = run(&mut c, t, 3, |i| {
            i.boards[0].status |= status::WATCHDOG_TIMEOUT
        });
        let s = c.snapshot();
        assert!(matches!(
            s.fault,
            Some(FaultReason::WatchdogTimeout { board: 0 })
        ));
        assert!(s.is_homed, "the encoders kept counting");
        assert_eq!((s.homings, s.faults), (1, 1));
        c.request(Request::State(StateCommand::Disable));
        c.request(Request::State(StateCommand::Enable));
        run(&mut c, t, 200, |_| {});
        let s = c.snapshot();
        assert_eq!(s.state, ArmState::Homed, "{:?}", s.fault);
        assert_eq!(s.homings, 1, "not homed again");
    }

    #[test]
    fn a_board_reset_seen_by_the_bus_generation_loses_the_encoders() {
        let (mut c, t) = powered_controller();
        // a bus reset with every board powered: another arm's board; nothing happens
        let t = run(&mut c, t, 3, |i| i.bus_resets = 1);
        assert_eq!(c.state(), ArmState::Homed);
        // board 1 back in its power-up state, and the bus generation changed
        let t = run(&mut c, t, 3, |i| {
            i.bus_resets = 2;
            i.boards[1].status &= !status::POWER_ENABLE;
        });
        let s = c.snapshot();
        assert_eq!(
            s.fault,
            Some(FaultReason::BoardReset {
                board: 1,
                encoders_lost: true
            })
        );
        assert!(!s.is_homed, "the counters restarted: home again");
        assert!(s.fault.unwrap().to_string().contains("board 1 was reset"));
        // Enable powers up without homing; Home biases again
        c.request(Request::State(StateCommand::Disable));
        c.request(Request::State(StateCommand::Home));
        run(&mut c, t, 200, |i| i.bus_resets = 2);
        let s = c.snapshot();
        assert_eq!(s.state, ArmState::Homed, "{:?}", s.fault);
        assert_eq!(s.homings, 2);
    }

    #[test]
    fn slow_io_faults() {
        let (mut c, mut t) = powered_controller();
        let mut out = Outputs::default();
        for _ in 0..200 {
            t += 0.003;
            let mut inp = idle_inputs(&c, t);
            inp.dt = 0.003;
            c.step(&inp, &mut out);
        }
        assert!(matches!(
            c.snapshot().fault,
            Some(FaultReason::IoPeriod { .. })
        ));
    }
}
