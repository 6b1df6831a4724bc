//! `hil-tests`: the driver against simulated boards over real transports.
//!
//! The library part holds what the tests and benches share:
//! - [`host`]: starting simulated rigs on unique loopback addresses/ports, and host-side
//!   helpers for discovery and the three real-time protocols written on `dvrk_driver`'s
//!   the driver's board layer (`board::port::Port`, discovery, `RtController`);
//! - [`netns`]: running a closure inside a fresh network namespace (root only), for raw
//!   Ethernet over a veth pair and for port-1394/multicast tests.
//!
//! The tests live in `tests/protocol_*.rs`; the IO-cycle-rate bench in `benches/io_cycle.rs`.

pub mod host;
pub mod netns;
