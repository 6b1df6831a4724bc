//! Simulated dVRK FPGA1394 boards (firmware Rev 9, QLA and DQLA) that speak the real protocol.
//!
//! Being written; see [`plant`] for the physics interface behind the registers.

pub mod board;
pub mod plant;
