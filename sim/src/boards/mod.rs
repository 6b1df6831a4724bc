//! Simulated dVRK FPGA1394 boards (firmware Rev 9, QLA and DQLA) that speak the real protocol
//! on real sockets.
//!
//! Layers, bottom up:
//! - [`plant`]: the [`Plant`] trait (motor currents and amp states in; encoder counts, pot
//!   volts, measured currents, switches out) and the default [`MotorInertiaPlant`].
//! - [`board`]: one board's register file and firmware behaviour (status with masked writes,
//!   power/relay/amp interlocks, watchdog, FPGA current safety trip, encoders, ADCs, DACs,
//!   digital inputs, temperature, IP/Ethernet registers, real-time block layouts) as a
//!   deterministic state machine of a simulated time passed in; [`prom`] (FPGA and QLA serial
//!   numbers) and [`dallas`] (the instrument's DS2505 tool chip) are parts of it.
//! - [`rig`]: boards + plants + topology (Ethernet-only or bridge) and [`Rig::handle`], the pure
//!   request handler (request bytes and time in, response bytes out) built on
//!   `dvrk_driver::wire`. Fuzz it directly.
//! - [`clock`]: wall clock or the deterministic lockstep clock.
//! - [`serve`]: UDP (per-board or dVRK-library-compatible), raw Ethernet (AF_PACKET), CAN FD
//!   (in-memory bus or any `embedded-can` interface) and in-process serving of a [`SharedSim`]
//!   ([`InProcess`] implements the driver's `mem::Responder`).
//!
//! # Example: two QLA boards on loopback UDP, lockstep clock
//! ```no_run
//! use mts_sim::boards::{self, BoardConfig, BoardKind, ClockMode, Rig, RigConfig, UdpConfig};
//! use std::time::Duration;
//!
//! let rig = Rig::new(RigConfig::ethernet_only(vec![
//!     BoardConfig::new(0, BoardKind::Qla),
//!     BoardConfig::new(1, BoardKind::Qla),
//! ]))?;
//! let sim = boards::shared(rig, ClockMode::Lockstep { period: Duration::from_micros(667) });
//! let server = boards::serve_udp(&sim, UdpConfig::per_board("127.0.0.100".parse()?))?;
//! for (id, ep) in server.endpoints() {
//!     println!("board {id}: {ep}");
//! }
//! // ... a host talks to 127.0.0.100:1394 and 127.0.0.101:1394 ...
//! server.shutdown();
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```
//!
//! # Example: the handler as a pure function
//! ```
//! use mts_sim::boards::{Arrival, BoardConfig, BoardKind, Rig, RigConfig};
//! use std::time::Duration;
//!
//! let mut rig = Rig::new(RigConfig::ethernet_only(vec![BoardConfig::new(0, BoardKind::Qla)])).unwrap();
//! // The dVRK library's first read: register 4 of node 63, broadcast (dvrk-protocol.md §1.7).
//! let req = [0x01, 0x00, 0xff, 0xff, 0x08, 0x40, 0xff, 0xd0, 0, 0, 0, 0, 0, 4, 0x58, 0xff, 0xb1, 0x82];
//! let resp = rig.handle(Arrival::Broadcast, &req, Duration::ZERO).unwrap();
//! assert_eq!(resp.len(), 28); // quadlet response (20) + 8 extra bytes
//! assert_eq!(&resp[12..16], b"QLA1");
//! ```

pub mod board;
pub mod cli;
pub mod clock;
pub mod dallas;
pub mod plant;
pub mod prom;
pub mod rig;
pub mod serve;
mod sys;

pub use board::{AxisFault, Board, BoardConfig, BoardKind, FpgaGen, SimTime};
pub use clock::{Clock, ClockMode, LockstepClock};
pub use dallas::{Instrument, InstrumentError};
pub use plant::{ActuatorCommand, ActuatorSense, MotorInertiaPlant, MotorParams, Plant};
pub use prom::{SerialError, SerialNumber};
pub use rig::{Arrival, Rig, RigConfig, RigError, RigStats, Topology};
pub use serve::{
    board_ip, lock, serve_can, serve_raw, serve_udp, shared, InProcess, ServerHandle, SharedSim,
    Sim, UdpConfig, UdpMode,
};
