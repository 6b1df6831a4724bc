//! The board layer: typed access to FPGA1394/QLA boards over a [`Port`] (the request/response
//! matcher over any transport, [`port`]): discovery, register
//! and block access, power/relay/amplifier/watchdog control, and the real-time cycle
//! ([`rt::RtController`]). Values stay raw (counts, DAC/ADC bits); unit conversion belongs to
//! the arm layer.
//!
//! ```
//! # use dvrk_driver::board::{discover, DiscoverOptions};
//! # fn demo<T: dvrk_driver::transport::Transport>(port: &mut dvrk_driver::board::Port<T>) -> Result<(), dvrk_driver::board::Error> {
//! let found = discover(port, &DiscoverOptions::default())?;
//! for b in &found.boards {
//!     println!("board {} {:?} rev {} {:?}", b.board_id, b.hw, b.firmware, b.fpga);
//! }
//! # Ok(()) }
//! ```

pub mod port;
pub mod rt;

pub use port::Port;

use crate::transport::{self, Dest, Topology, Transport};
use crate::wire::{
    self,
    eth::ip_to_reg,
    packet::BROADCAST_NODE,
    regs::{self, status, BoardReg, ChannelReg, FpgaGen, HwVersion},
    rt::{RtFormat, RtLayout, MAX_BOARDS},
};
use std::net::Ipv4Addr;
use std::time::Duration;

/// Errors of the board layer.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A reply came from a board other than the one addressed (board id in the status).
    #[error("wrong board: expected {expected}, got {got}")]
    WrongBoard {
        /// board id addressed
        expected: u8,
        /// board id reported
        got: u8,
    },
    /// No acceptable reply.
    #[error("timeout waiting for node {node}")]
    Timeout {
        /// node addressed
        node: u8,
    },
    /// A CRC check failed.
    #[error("bad CRC")]
    BadCrc,
    /// The firmware revision is not supported (Rev < 7).
    #[error("firmware revision {rev} unsupported (need Rev 7 or later)")]
    FirmwareUnsupported {
        /// firmware revision (register 7)
        rev: u32,
    },
    /// The hardware version is not a motor board this driver knows.
    #[error("node {node}: unknown hardware version {hw:#010x}")]
    UnknownHardware {
        /// node
        node: u8,
        /// register 4
        hw: u32,
    },
    /// Discovery found nothing.
    #[error("no boards found")]
    NoBoards,
    /// Broadcast protocols need a consistent firmware mix.
    #[error("protocol {protocol:?} needs all boards Rev 7 or all Rev 8+")]
    MixedFirmware {
        /// the requested protocol
        protocol: rt::RtProtocol,
    },
    /// The board dropped the request (FireWire bus reset / generation mismatch).
    #[error("node {node}: request dropped (flags {flags:#04x})")]
    Dropped {
        /// node
        node: u8,
        /// extra byte 0
        flags: u8,
    },
    /// The hub buffer lacked a fresh entry for a board.
    #[error("hub buffer: no fresh entry for board {board}")]
    StaleHub {
        /// board id
        board: u8,
    },
    /// A value was out of range.
    #[error("{what} out of range: {value}")]
    OutOfRange {
        /// what
        what: &'static str,
        /// value
        value: f64,
    },
    /// A transport error.
    #[error(transparent)]
    Transport(transport::Error),
    /// A wire-format error.
    #[error(transparent)]
    Wire(wire::Error),
}

impl Error {
    /// Map a transport error for a transaction with `node`.
    pub fn from_transport(node: u8, e: transport::Error) -> Self {
        match e {
            transport::Error::Timeout(_) => Error::Timeout { node },
            transport::Error::Dropped { flags } => Error::Dropped { node, flags },
            transport::Error::Wire(w) => Error::from(w),
            e => Error::Transport(e),
        }
    }
}

impl From<wire::Error> for Error {
    fn from(e: wire::Error) -> Self {
        match e {
            wire::Error::BadHeaderCrc { .. } | wire::Error::BadDataCrc { .. } => Error::BadCrc,
            wire::Error::UnsupportedRevision { rev } => Error::FirmwareUnsupported { rev },
            e => Error::Wire(e),
        }
    }
}

/// Result alias of the board layer.
pub type Result<T> = core::result::Result<T, Error>;

/// What discovery learnt about one board.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoardInfo {
    /// board id (rotary switch)
    pub board_id: u8,
    /// node id used to address it (= board id in Ethernet-only mode; FireWire node in bridge)
    pub node: u8,
    /// hardware version
    pub hw: HwVersion,
    /// firmware revision (register 7)
    pub firmware: u32,
    /// FPGA generation (register 12)
    pub fpga: FpgaGen,
    /// git description (register 15)
    pub git: u32,
    /// real-time block layout
    pub layout: RtLayout,
}

/// Result of [`discover`].
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Discovery {
    /// the topology chosen (the port and transport are set to it)
    pub topology: Topology,
    /// board id of the hub (the board on the host's link), if it answered
    pub hub_board: Option<u8>,
    /// the boards, in board-id order
    pub boards: Vec<BoardInfo>,
}

/// Options of [`discover`].
#[derive(Debug, Clone, PartialEq)]
pub struct DiscoverOptions {
    /// broadcast this base IP to register 11 first (UDP set-up), then wait `ip_wait`
    pub assign_ip: Option<Ipv4Addr>,
    /// wait after the IP assignment (the library waits 200 ms)
    pub ip_wait: Duration,
    /// highest node number to scan (inclusive; ≤ 15)
    pub max_node: u8,
    /// force a topology instead of deciding from the hub's FPGA generation and firmware
    pub topology: Option<Topology>,
    /// board ids wanted (empty: every board). Ethernet-only scans only these nodes (node =
    /// board id); the bridge scans nodes from 0 until all of them answered. With a forced
    /// `topology` the hub probe by broadcast is skipped too.
    pub want: Vec<u8>,
}

impl Default for DiscoverOptions {
    fn default() -> Self {
        Self {
            assign_ip: None,
            ip_wait: Duration::from_millis(200),
            max_node: 15,
            topology: None,
            want: Vec::new(),
        }
    }
}

/// Layout for a board's firmware and hardware.
///
/// # Errors
/// [`Error::FirmwareUnsupported`] for Rev < 7; [`Error::UnknownHardware`] for non-motor
/// boards or Rev 7 DQLA/dRAC (Rev 7 has only the 4-axis layout).
pub fn layout_for(node: u8, hw: HwVersion, firmware: u32) -> Result<RtLayout> {
    let format = RtFormat::for_revision(firmware)?;
    let (m, e) = hw.axes().ok_or(Error::UnknownHardware {
        node,
        hw: hw.to_reg(),
    })?;
    RtLayout::new(format, m, e).map_err(|_| Error::UnknownHardware {
        node,
        hw: hw.to_reg(),
    })
}

/// Read a quadlet register of `node` (63: whichever board is the hub).
///
/// # Errors
/// [`Error::Timeout`], [`Error::Dropped`], [`Error::Transport`].
pub fn read_reg<T: Transport>(port: &mut Port<T>, node: u8, addr: u16) -> Result<u32> {
    port.read_quadlet(node, addr as u64)
        .map_err(|e| Error::from_transport(node, e))
}

/// Write a quadlet register of `node` (no reply over Ethernet).
///
/// # Errors
/// [`Error::Transport`].
pub fn write_reg<T: Transport>(port: &mut Port<T>, node: u8, addr: u16, value: u32) -> Result<()> {
    port.write_quadlet(node, addr as u64, value)
        .map_err(|e| Error::from_transport(node, e))
}

/// Block-read `out.len()` bytes from `node` at `addr`.
///
/// # Errors
/// As [`read_reg`]; [`Error::Transport`] if larger than the transport allows.
pub fn read_block<T: Transport>(
    port: &mut Port<T>,
    node: u8,
    addr: u16,
    out: &mut [u8],
) -> Result<()> {
    port.read_block(node, addr as u64, out)
        .map_err(|e| Error::from_transport(node, e))
}

/// Block-write `data` to `node` at `addr`.
///
/// # Errors
/// [`Error::Transport`].
pub fn write_block<T: Transport>(
    port: &mut Port<T>,
    node: u8,
    addr: u16,
    data: &[u8],
) -> Result<()> {
    port.write_block(node, addr as u64, data)
        .map_err(|e| Error::from_transport(node, e))
}

/// Scan the boards: the library's start-up sequence (section 1.5/1.7 of the protocol notes).
///
/// 1. optionally broadcast the base IP to register 11 and wait;
/// 2. read register 4 from node 63 (the hub answers), broadcast 0 to register 1, read the
///    hub's registers 0 and 7, and register 12 (multicast when firmware ≥ 9);
/// 3. FPGA V3 with firmware ≥ 9 ⇒ Ethernet-only (NOFORWARD, node = board id), else bridge;
/// 4. scan nodes 0..=max_node reading registers 4, 7, 12, 0, 15; silent nodes are skipped.
///
/// # Errors
/// [`Error::NoBoards`] if nothing answers; [`Error::WrongBoard`] if in Ethernet-only mode a
/// node reports another board id; transport errors other than timeouts.
pub fn discover<T: Transport>(port: &mut Port<T>, opts: &DiscoverOptions) -> Result<Discovery> {
    port.set_no_forward(true);
    if let Some(ip) = opts.assign_ip {
        port.write_quadlet(
            BROADCAST_NODE,
            BoardReg::IpAddress.addr() as u64,
            ip_to_reg(ip),
        )
        .map_err(|e| Error::from_transport(BROADCAST_NODE, e))?;
        std::thread::sleep(opts.ip_wait);
    }
    let soft = |r: Result<u32>| -> Result<Option<u32>> {
        match r {
            Ok(v) => Ok(Some(v)),
            Err(Error::Timeout { .. }) | Err(Error::Dropped { .. }) => Ok(None),
            Err(e) => Err(e),
        }
    };
    let skip_hub = opts.topology.is_some() && !opts.want.is_empty();
    let hub_hw = if skip_hub {
        None
    } else {
        soft(read_reg(port, BROADCAST_NODE, BoardReg::HwVersion.addr()))?
    };
    let mut hub_board = None;
    let mut topology = opts.topology.unwrap_or(Topology::EthernetOnly);
    if hub_hw.is_some() {
        write_reg(port, BROADCAST_NODE, BoardReg::PhyRequest.addr(), 0)?;
        let st = soft(read_reg(port, BROADCAST_NODE, BoardReg::Status.addr()))?;
        let fw = soft(read_reg(port, BROADCAST_NODE, BoardReg::FwVersion.addr()))?;
        hub_board = st.map(status::board_id);
        let fw = fw.unwrap_or(0);
        let eth = if fw >= 9 {
            port.read_quadlet_via(
                Dest::Multicast,
                BROADCAST_NODE,
                BoardReg::EthStatus.addr() as u64,
            )
            .map_err(|e| Error::from_transport(BROADCAST_NODE, e))
        } else {
            read_reg(port, BROADCAST_NODE, BoardReg::EthStatus.addr())
        };
        let mut eth = soft(eth)?;
        if eth.is_none() && fw >= 9 {
            // no multicast route (e.g. loopback without 224.0.0.0/4): fall back to broadcast
            eth = soft(read_reg(port, BROADCAST_NODE, BoardReg::EthStatus.addr()))?;
        }
        if opts.topology.is_none() {
            let v3 = eth.map(FpgaGen::from_eth_status) == Some(FpgaGen::V3);
            topology = if v3 && fw >= 9 {
                Topology::EthernetOnly
            } else {
                Topology::Bridge { hub: None }
            };
        }
    }
    if hub_hw.is_none() && opts.topology.is_none() && !skip_hub {
        // No answer to broadcasts (boards served on unicast addresses only): ask node 0 at the
        // base address, which is the hub in bridge topology, what generation it is.
        let fw = soft(read_reg(port, 0, BoardReg::FwVersion.addr()))?;
        let eth = soft(read_reg(port, 0, BoardReg::EthStatus.addr()))?;
        if let (Some(fw), Some(eth)) = (fw, eth) {
            if !(FpgaGen::from_eth_status(eth) == FpgaGen::V3 && fw >= 9) {
                topology = Topology::Bridge { hub: None };
            }
        }
    }
    apply_topology(port, topology);
    let mut boards: Vec<BoardInfo> = Vec::new();
    for node in 0..=opts.max_node.min(MAX_BOARDS as u8 - 1) {
        if !opts.want.is_empty() {
            if topology == Topology::EthernetOnly && !opts.want.contains(&node) {
                continue;
            }
            if opts
                .want
                .iter()
                .all(|w| boards.iter().any(|b| b.board_id == *w))
            {
                break;
            }
        }
        let hw = match read_reg(port, node, BoardReg::HwVersion.addr()) {
            // a forwarded request carrying an old FireWire bus generation is dropped (the
            // answer's extra bytes gave the port the boards' generation): once more
            Err(Error::Dropped { .. }) => soft(read_reg(port, node, BoardReg::HwVersion.addr()))?,
            r => soft(r)?,
        };
        let Some(hw) = hw else {
            continue;
        };
        let fw = read_reg(port, node, BoardReg::FwVersion.addr())?;
        let eth = read_reg(port, node, BoardReg::EthStatus.addr())?;
        let st = read_reg(port, node, BoardReg::Status.addr())?;
        let git = soft(read_reg(port, node, BoardReg::GitDescription.addr()))?.unwrap_or(0);
        let board_id = status::board_id(st);
        if topology == Topology::EthernetOnly && board_id != node {
            return Err(Error::WrongBoard {
                expected: node,
                got: board_id,
            });
        }
        let hw = HwVersion::from_reg(hw);
        let layout = layout_for(node, hw, fw)?;
        boards.push(BoardInfo {
            board_id,
            node,
            hw,
            firmware: fw,
            fpga: FpgaGen::from_eth_status(eth),
            git,
            layout,
        });
    }
    if boards.is_empty() {
        return Err(Error::NoBoards);
    }
    boards.sort_by_key(|b| b.board_id);
    Ok(Discovery {
        topology,
        hub_board,
        boards,
    })
}

/// Put port and transport into `topology` (NOFORWARD on for Ethernet-only, off for bridge).
pub fn apply_topology<T: Transport>(port: &mut Port<T>, topology: Topology) {
    port.set_topology(topology);
    port.set_no_forward(topology == Topology::EthernetOnly);
}

/// Watchdog register value for `period` (counts of 256 sysclk ticks ≈ 5.2083 µs; 0 = off).
///
/// # Errors
/// [`Error::OutOfRange`] beyond 0xFFFF counts (≈ 341 ms).
pub fn watchdog_counts(period: Duration) -> Result<u16> {
    let c = (period.as_secs_f64() / regs::WATCHDOG_TICK_S).round();
    if !(0.0..=65535.0).contains(&c) {
        return Err(Error::OutOfRange {
            what: "watchdog period (s)",
            value: period.as_secs_f64(),
        });
    }
    Ok(c as u16)
}

/// Set the watchdog period of `node` (`Duration::ZERO` disables it).
///
/// # Errors
/// [`Error::OutOfRange`]; transport errors.
pub fn set_watchdog<T: Transport>(port: &mut Port<T>, node: u8, period: Duration) -> Result<()> {
    let c = watchdog_counts(period)?;
    write_reg(port, node, BoardReg::Watchdog.addr(), c as u32)
}

/// Switch board power (motor supply enable) of `node`.
///
/// # Errors
/// Transport errors.
pub fn set_power<T: Transport>(port: &mut Port<T>, node: u8, on: bool) -> Result<()> {
    write_reg(port, node, BoardReg::Status.addr(), status::write_power(on))
}

/// Close or open the safety relay of `node`.
///
/// # Errors
/// Transport errors.
pub fn set_relay<T: Transport>(port: &mut Port<T>, node: u8, on: bool) -> Result<()> {
    write_reg(port, node, BoardReg::Status.addr(), status::write_relay(on))
}

/// Enable (or disable) the amplifiers in `mask` (bit i = axis i; QLA 4 bits) of `node`.
///
/// # Errors
/// Transport errors.
pub fn set_amps<T: Transport>(port: &mut Port<T>, node: u8, mask: u8, on: bool) -> Result<()> {
    let v = status::write_amps(mask, if on { 0xF } else { 0 });
    write_reg(port, node, BoardReg::Status.addr(), v)
}

/// Preload the encoder of `axis` so that it reads `count` (the host writes count + 0x800000).
///
/// # Errors
/// [`Error::OutOfRange`] beyond ±2^23; transport errors.
pub fn preload_encoder<T: Transport>(
    port: &mut Port<T>,
    node: u8,
    axis: u8,
    count: i32,
) -> Result<()> {
    if !(-0x80_0000..0x80_0000).contains(&count) {
        return Err(Error::OutOfRange {
            what: "encoder preload (counts)",
            value: count as f64,
        });
    }
    let v = (count + regs::ENC_MIDRANGE as i32) as u32 & 0xFF_FFFF;
    write_reg(port, node, regs::channel(axis, ChannelReg::EncPreload), v)
}
