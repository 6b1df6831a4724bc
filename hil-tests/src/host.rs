//! Starting simulated rigs for tests, and host-side protocol helpers on `dvrk_driver`'s
//! `transport::Port` and `wire::rt`.

use dvrk_driver::transport::udp::UdpTransport;
use dvrk_driver::transport::{self, Dest, Expect, Port, Transport};
use dvrk_driver::wire::packet::{Kind, Tcode, BROADCAST_NODE};
use dvrk_driver::wire::rt::{
    BroadcastQuery, HubHeader, RtFormat, RtLayout, RtReadRepr, RtWriteRepr,
};
use mts_sim::boards::{
    self, BoardConfig, BoardKind, ClockMode, Rig, RigConfig, ServerHandle, SharedSim, Topology,
    UdpConfig, UdpMode,
};
use std::net::Ipv4Addr;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

/// Offset of the broadcast real-time write.
pub const BROADCAST_WRITE: u64 = 0xFFFF_FFFF_0000;
/// Broadcast query register.
pub const QUERY: u64 = 0x1800;
/// Hub buffer.
pub const HUB: u64 = 0x1000;
/// Status: close the safety relay.
pub const RELAY_ON: u32 = 0x0003_0000;
/// Status: enable board power.
pub const POWER_ON: u32 = 0x000C_0000;
/// Status (QLA): enable all four amplifiers.
pub const QLA_AMPS_ON: u32 = 0x0000_0F0F;

static NEXT: AtomicU32 = AtomicU32::new(0);

fn next() -> u32 {
    NEXT.fetch_add(1, Ordering::SeqCst)
}

/// A rig of boards of one kind with the given ids.
///
/// # Panics
/// Invalid ids (duplicates, > 15): a test bug.
pub fn rig(ids: &[u8], kind: BoardKind, topology: Topology) -> Rig {
    let cfgs: Vec<BoardConfig> = ids.iter().map(|&i| BoardConfig::new(i, kind)).collect();
    let rc = match topology {
        Topology::EthernetOnly => RigConfig::ethernet_only(cfgs),
        Topology::Bridge => RigConfig::bridge(cfgs),
    };
    Rig::new(rc).expect("valid rig")
}

/// The wire layout of a board kind.
pub fn layout(kind: BoardKind) -> RtLayout {
    match kind {
        BoardKind::Qla => RtLayout::QLA,
        BoardKind::Dqla => RtLayout::DQLA,
    }
}

/// A rig being served over UDP.
pub struct SimRig {
    /// The shared simulation (inspect, inject faults).
    pub sim: SharedSim,
    /// The server (stops on drop).
    pub server: ServerHandle,
    /// Base address (board b at base + b; bridge: the hub at base).
    pub base: Ipv4Addr,
    /// UDP port.
    pub port: u16,
    /// Topology.
    pub topology: Topology,
}

impl SimRig {
    /// Serve `rig` with one socket per board on a loopback base address unique to this process
    /// and call (127.a.b.100), port 1394.
    ///
    /// # Panics
    /// When no address can be bound.
    pub fn per_board(rig: Rig, clock: ClockMode) -> Self {
        let topology = rig.topology();
        let sim = boards::shared(rig, clock);
        for _ in 0..50 {
            let k = next();
            let a = 1 + (std::process::id() % 200) as u8;
            let b = (k % 250) as u8 + 1;
            let base = Ipv4Addr::new(127, a, b, 100);
            if let Ok(server) = boards::serve_udp(&sim, UdpConfig::per_board(base)) {
                return Self {
                    sim,
                    server,
                    base,
                    port: 1394,
                    topology,
                };
            }
        }
        panic!("no free loopback base address");
    }

    /// Serve `rig` in library-compatible mode (wildcard socket, broadcast, multicast) at `base`
    /// on `port` (0: a free port unique to this process and call).
    ///
    /// # Panics
    /// When no port can be bound.
    pub fn library(rig: Rig, clock: ClockMode, base: Ipv4Addr, port: u16) -> Self {
        let topology = rig.topology();
        let sim = boards::shared(rig, clock);
        for _ in 0..50 {
            let p = if port != 0 {
                port
            } else {
                20_000 + ((std::process::id() % 1000) * 37 + next()) as u16 % 30_000
            };
            if let Ok(server) = boards::serve_udp(
                &sim,
                UdpConfig {
                    base,
                    port: p,
                    mode: UdpMode::LibraryCompatible,
                },
            ) {
                return Self {
                    sim,
                    server,
                    base,
                    port: p,
                    topology,
                };
            }
            if port != 0 {
                break;
            }
        }
        panic!("cannot bind a library-compatible server");
    }

    /// A driver UDP transport for this rig.
    ///
    /// # Panics
    /// When the host socket cannot be opened.
    pub fn transport(&self) -> UdpTransport {
        let mut t = UdpTransport::new(self.base, self.port).expect("host UDP socket");
        if self.topology == Topology::Bridge {
            t.set_topology(transport::Topology::Bridge { hub: None });
        }
        t
    }

    /// A driver port on a fresh UDP transport, with a 200 ms reply timeout (tests share two
    /// cores with other builds) and NOFORWARD set for Ethernet-only, clear for bridge.
    pub fn port(&self) -> Port<UdpTransport> {
        let mut p = Port::new(self.transport());
        p.set_timeout(Duration::from_millis(200));
        p.set_no_forward(self.topology == Topology::EthernetOnly);
        p
    }
}

/// What discovery found at one node.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Found {
    /// node id answered at
    pub node: u8,
    /// board id from status bits 27:24
    pub board_id: u8,
    /// hardware version register
    pub hardware: u32,
    /// firmware revision
    pub firmware: u32,
    /// Ethernet status (FPGA generation in 31:30)
    pub eth_status: u32,
    /// git description
    pub git: u32,
}

/// Scan `nodes`: read registers 4, 7, 12, 0, 15 from each that answers.
pub fn scan<T: Transport>(port: &mut Port<T>, nodes: std::ops::Range<u8>) -> Vec<Found> {
    let mut out = Vec::new();
    for n in nodes {
        let Ok(hw) = port.read_quadlet(n, 4) else {
            continue;
        };
        let fw = port.read_quadlet(n, 7).unwrap_or(0);
        let eth = port.read_quadlet(n, 12).unwrap_or(0);
        let st = port.read_quadlet(n, 0).unwrap_or(0);
        let git = port.read_quadlet(n, 15).unwrap_or(0);
        out.push(Found {
            node: n,
            board_id: ((st >> 24) & 0xF) as u8,
            hardware: hw,
            firmware: fw,
            eth_status: eth,
            git,
        });
    }
    out
}

/// Real-time block read of `node`.
///
/// # Errors
/// Transport errors (timeout, dropped).
pub fn rt_read<T: Transport>(
    port: &mut Port<T>,
    node: u8,
    layout: RtLayout,
) -> transport::Result<RtReadRepr> {
    let mut buf = [0u8; 4 * dvrk_driver::wire::rt::MAX_READ_QUADLETS];
    let n = layout.read_len();
    port.read_block(node, 0, &mut buf[..n])?;
    Ok(RtReadRepr::parse_bytes(&buf[..n], layout)?)
}

/// Real-time block write of one board.
///
/// # Errors
/// Transport errors.
pub fn rt_write<T: Transport>(
    port: &mut Port<T>,
    node: u8,
    w: &RtWriteRepr,
) -> transport::Result<()> {
    port.write_block_with(Dest::Node(node), node, 0, w.buffer_len(), |d| {
        let _ = w.emit(d);
    })
}

/// Broadcast real-time write: the per-board blocks concatenated, to node 63.
///
/// # Errors
/// Transport errors.
pub fn rt_write_broadcast<T: Transport>(
    port: &mut Port<T>,
    dest: Dest,
    ws: &[RtWriteRepr],
) -> transport::Result<()> {
    let total: usize = ws.iter().map(|w| w.buffer_len()).sum();
    port.write_block_with(dest, BROADCAST_NODE, BROADCAST_WRITE, total, |d| {
        let mut at = 0;
        for w in ws {
            let _ = w.emit(&mut d[at..]);
            at += w.buffer_len();
        }
    })
}

/// One board's entry of a hub read.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HubBlock {
    /// entry header
    pub header: HubHeader,
    /// the board's real-time block
    pub block: RtReadRepr,
}

/// Broadcast query + hub read. Ethernet-only: query to node 63 by broadcast, the hub answers
/// by itself with the query's tl. Bridge: query (node 0 at 0x1800) to the hub, then a block
/// read of 0x1000 from `hub_node`. `layouts` = the participating boards in id order.
///
/// # Errors
/// Transport errors; wire errors parsing the hub buffer.
pub fn hub_query_read<T: Transport>(
    port: &mut Port<T>,
    topology: Topology,
    hub_node: u8,
    query: BroadcastQuery,
    layouts: &[RtLayout],
    out: &mut Vec<HubBlock>,
) -> transport::Result<u32> {
    let quads: usize = layouts.iter().map(|l| l.read_quadlets() + 1).sum::<usize>() + 1;
    let len = 4 * quads;
    let mut buf = [0u8; 2048];
    let kind = Kind::QuadWrite {
        offset: QUERY,
        data: query.to_quadlet(),
    };
    match topology {
        Topology::EthernetOnly => {
            let tl = port.send_only(Dest::Broadcast, BROADCAST_NODE, kind)?;
            let expect = Expect {
                tcode: Tcode::BlockResponse,
                node: None,
                len,
            };
            port.await_response(Dest::Broadcast, tl, expect, |p| {
                buf[..len].copy_from_slice(&p[20..20 + len])
            })?;
        }
        Topology::Bridge => {
            port.send_only(Dest::Node(0), 0, kind)?;
            port.read_block(hub_node, HUB, &mut buf[..len])?;
        }
    }
    out.clear();
    let mut at = 0;
    for l in layouts {
        let q = u32::from_be_bytes([buf[at], buf[at + 1], buf[at + 2], buf[at + 3]]);
        let header = HubHeader::from_quadlet(RtFormat::Rev8, q);
        let n = l.read_len();
        let block = RtReadRepr::parse_bytes(&buf[at + 4..at + 4 + n], *l)?;
        out.push(HubBlock { header, block });
        at += 4 + n;
    }
    Ok(u32::from_be_bytes([
        buf[at],
        buf[at + 1],
        buf[at + 2],
        buf[at + 3],
    ]))
}

/// Close the relay and enable power on `nodes` (the host power-on sequence's first steps).
///
/// # Errors
/// Transport errors.
pub fn power_on<T: Transport>(port: &mut Port<T>, nodes: &[u8]) -> transport::Result<()> {
    for &n in nodes {
        port.write_quadlet(n, 0, RELAY_ON)?;
        port.write_quadlet(n, 0, POWER_ON)?;
    }
    Ok(())
}

/// A real-time write for `board_id` with every DAC set to `bits` (valid) and `control`.
pub fn rt_command(layout: RtLayout, board_id: u8, bits: u16, control: u32) -> RtWriteRepr {
    let mut w = RtWriteRepr::idle(layout, board_id);
    for d in w.dac.iter_mut().take(layout.motors as usize) {
        *d = (1 << 31) | bits as u32;
    }
    w.control = control;
    w
}

/// Amp-on bits of a QLA status (11:8).
pub fn qla_amps(status: u32) -> u32 {
    (status >> 8) & 0xF
}
