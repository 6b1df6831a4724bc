//! `dvrk-driver`: a host-side driver for the JHU dVRK FPGA1394/QLA controller boards.
//!
//! Layers, bottom up:
//! - [`wire`]: checked zero-copy views and `Repr` parse/emit for every packet the boards speak
//!   (IEEE-1394 async packets, CRC-32/BZIP2, the Ethernet control word and trailing bytes, raw
//!   Ethernet frames, real-time block layouts, the hub buffer) and the typed register map.
//!   Usable by a host and by a (simulated) board alike.
//! - [`transport`]: one `Transport` trait (UDP, raw Ethernet, CAN FD, in-memory), wrappers
//!   (fault injection, pcap, tracing) and the request/response matcher `Port`.
//! - [`config`]: the dVRK's own configuration files (IO JSON v6 and XML v4/v5, arm, kinematic,
//!   tool, PID, system and console files), read into one model.
//! - [`board`]: discovery, register access, power/amp/watchdog, and the allocation-free
//!   real-time cycle (`board::rt::RtController`) over the three protocols.
//!
//! ```
//! use dvrk_driver::wire::{crc::crc32_bzip2, packet::{Kind, Repr}, CrcMode};
//! assert_eq!(crc32_bzip2(b"123456789"), 0xFC89_1918);
//! let repr = Repr::request(0xFFC0, 0xFFD0, 1, Kind::QuadRead { offset: 4 });
//! let mut buf = [0u8; 16];
//! repr.emit(&mut buf, CrcMode::Full).unwrap();
//! assert_eq!(&buf[12..], &0x9111_E555u32.to_be_bytes());
//! ```
pub mod arm;
pub mod board;
pub mod config;
pub mod transport;
pub mod wire;
