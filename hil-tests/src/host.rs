//! Starting simulated rigs for tests, and the host side of them, which is the driver's own
//! board layer: discovery ([`board::discover`]), the real-time cycle ([`RtController`]) and the
//! power sequence, over a [`Port`] on any transport. Nothing of the protocol is written here a
//! second time.

use dvrk_driver::board::port::Port;
use dvrk_driver::board::rt::{RtController, RtProtocol};
use dvrk_driver::board::{self, DiscoverOptions, Discovery};
use dvrk_driver::transport::udp::UdpTransport;
use dvrk_driver::transport::{self, Dest, Transport};
use dvrk_driver::wire::regs::status;
use dvrk_driver::wire::rt::RtLayout;
use mts_sim::boards::{
    self, BoardConfig, BoardKind, ClockMode, Rig, RigConfig, ServerHandle, SharedSim, Topology,
    UdpConfig, UdpMode,
};
use std::net::Ipv4Addr;
use std::sync::atomic::{AtomicU32, Ordering};
use std::time::Duration;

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

/// Discover every board on `port` (nodes 0..=`max_node`; the topology decided as the dVRK
/// library does unless `topology` forces it).
///
/// # Errors
/// As [`board::discover`].
pub fn discover<T: Transport>(
    port: &mut Port<T>,
    max_node: u8,
    topology: Option<transport::Topology>,
) -> board::Result<Discovery> {
    board::discover(
        port,
        &DiscoverOptions {
            max_node,
            topology,
            ..DiscoverOptions::default()
        },
    )
}

/// The real-time cycle over the boards of `found` with `protocol`; broadcasts go to the subnet
/// broadcast address (Ethernet-only; no multicast route needed) or the hub (bridge).
///
/// # Errors
/// As [`RtController::new`].
pub fn controller(found: &Discovery, protocol: RtProtocol) -> board::Result<RtController> {
    let mut rt = RtController::new(found, protocol)?;
    if found.topology == transport::Topology::EthernetOnly {
        rt.set_broadcast_dest(Dest::Broadcast);
    }
    Ok(rt)
}

/// Watchdog off (`watchdog_off`), relay closed and power on for every board of `found` (the
/// host power-on sequence's first steps).
///
/// # Errors
/// Transport errors.
pub fn power_on<T: Transport>(
    port: &mut Port<T>,
    found: &Discovery,
    watchdog_off: bool,
) -> board::Result<()> {
    for b in &found.boards {
        if watchdog_off {
            board::set_watchdog(port, b.node, Duration::ZERO)?;
        }
        board::set_relay(port, b.node, true)?;
        board::set_power(port, b.node, true)?;
    }
    Ok(())
}

/// Next cycle's command of every board: each axis at `bits(board_id)` DAC bits, and (with
/// `amps`) the amplifiers switched on through the control quadlet.
pub fn command_all(rt: &mut RtController, bits: impl Fn(u8) -> u16, amps: bool) {
    let ids: Vec<(u8, u8)> = rt
        .boards()
        .iter()
        .map(|b| (b.board_id, b.layout.motors))
        .collect();
    for (c, (id, motors)) in rt.commands_mut().iter_mut().zip(ids) {
        for a in 0..motors as usize {
            c.set_dac(a, bits(id));
        }
        if amps {
            c.control = status::write_amps(0xF, 0xF);
        }
    }
}

/// Amp-on bits of a QLA status (11:8).
pub fn qla_amps(st: u32) -> u8 {
    status::amp_on(st)
}
