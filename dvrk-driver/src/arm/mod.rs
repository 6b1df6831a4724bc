//! The arm layer: from board counts to a CRTK arm.
//!
//! | module | what |
//! |---|---|
//! | [`config`] | [`config::ArmConfig`]: per-arm IO config in SI (ours, and the dVRK's sawRobotIO1394 JSON) |
//! | [`io`] | [`io::ArmIo`]: counts/bits ↔ SI and actuators ↔ joints through the coupling (one place) |
//! | [`kinematics`] | [`kinematics::PsmKinematics`]: modified-DH FK, Jacobian, IK of the PSM + large needle driver |
//! | [`control`] | [`control::Controller`]: states, power sequences, bias, homing, PID, trajectories, safety checks |
//! | [`psm`] | [`psm::IoPort`] (the IO thread, over the board layer's `Port` and `RtController` on any transport) and [`psm::Psm`], which implements `mts_hal::Arm + Gripper` |
//!
//! Start an arm: load an [`config::ArmConfig`], open a port to its boards
//! ([`crate::transport::PortSpec`], [`crate::board::port::Port`]), and
//! [`psm::IoPort::start`] the IO loop on the wall clock ([`psm::LoopOptions::wall`]) or in
//! lockstep with simulated boards (free-running: [`psm::LoopOptions::lockstep`]; gated, so that
//! time only advances when a task sleeps on [`psm::PortClock`] and runs are bit-identical:
//! [`psm::LoopOptions::gated`], [`psm::IoPort::advance_to`]); then use the returned
//! [`psm::Psm`]s through the HAL traits (see [`psm`] for an example).

pub mod config;
pub mod control;
pub mod io;
pub mod kinematics;
pub mod psm;

pub use config::ArmConfig;
pub use control::{ArmState, FaultReason};
pub use kinematics::PsmKinematics;
pub use psm::{
    IoHealth, IoPort, LoopClock, LoopOptions, LoopStats, PeriodStats, PortClock, Psm, PsmError,
    SlowCycle, PERIOD_BIN_EDGES_MS,
};
