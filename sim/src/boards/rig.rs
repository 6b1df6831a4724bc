//! A rig of simulated boards: the boards, the plants behind them, the topology that connects
//! them to the host, and the request handler that answers the host's Ethernet payloads exactly
//! as firmware Rev 9 boards do.
//!
//! [`Rig::handle`] is the whole protocol engine as a pure function of (arrival, payload bytes,
//! simulated time): it parses the request with `dvrk_driver::wire`, applies it to the boards and
//! returns the response payload (1394 response + 8 extra bytes) or `None` when a real board would
//! stay silent (every write over Ethernet; malformed or misaddressed requests). Sockets live in
//! [`super::serve`]; nothing here does I/O or reads a clock.
//!
//! # Topologies (`dvrk-protocol.md` §1.3)
//! - [`Topology::EthernetOnly`]: every board is on Ethernet (FPGA V3, Rev 9) at its own address;
//!   node id == board id; the hub (the lowest board id) answers node-63 reads that arrive on a
//!   broadcast/multicast address and sends the hub buffer by itself after a broadcast query.
//! - [`Topology::Bridge`]: only the hub (lowest id) is on Ethernet; the others are reached over
//!   FireWire with node ids 0..n−1 in board-id order. Forwarded responses carry real CRCs; a
//!   forwarded request whose bus generation does not match is answered with the 8 extra bytes
//!   alone ("packet dropped"). Boards report FPGA V2 so the host library picks bridge mode.
//!
//! # Address map (firmware Rev 9: `EthernetIO.v`, `FireWire.v`, `WriteAddressTranslation.v`,
//! `ReadAddressTranslation.v`)
//! - A board decodes only the low 16 bits of the 48-bit offset ([`addr_of`]):
//!   `space << 12 | channel << 4 | reg`, quadlet addressed. A block of N quadlets at A covers
//!   A, A+1, … A+N−1 (the low 12 bits count; the space stays).
//! - A block write to the main space (space 0, any offset) is the real-time write: each board
//!   walks the Rev 8+ blocks (`id << 8 | len`, len−2 DAC quadlets, a control quadlet) and
//!   applies the one whose header carries its id — DACs to the channels' motor-command
//!   registers, the control quadlet as a full status write. The dVRK host library's broadcast
//!   form is node 63, offset 0, to the multicast group (Ethernet-only) or the hub (bridge).
//! - A block read of the main space is the real-time read (the firmware's read map from
//!   entry `offset & 0x3F`).
//! - Space 1: hub memory 0x1000–0x17FF (filled by the boards after a query), the query
//!   register 0x1800 (a quadlet write `seq << 16 | mask`). Space 2: FPGA PROM (serial
//!   number), space 3: QLA EEPROM (serial number), space 6: the Dallas DS2505 buffer (the
//!   instrument's tool chip); see [`super::prom`] and [`super::dallas`].
//! - A write to node 63 reaches every board that sees the datagram (all of them at a
//!   broadcast/multicast address; the addressed one at a unicast address); a read of node 63
//!   is answered by the hub alone, and only with the NOFORWARD flag. Nodes that are not there
//!   never answer.
//! - One compatibility rule beyond the firmware: FireWire's "fake broadcast" real-time write
//!   (node 0, offset 0xFFFF_FFFF_0000) and broadcast query (node 0, quadlet write to 0x1800),
//!   which Rev 9 honours on FireWire only, reach every board from any link (the project's
//!   arm layer sends them to the first board's address in Ethernet-only mode, so that it needs
//!   no multicast route; the dVRK host library sends node 63 to the multicast group). In
//!   Ethernet-only mode the hub answers such a query as it answers a broadcast one.

use super::board::{ticks, Board, BoardConfig, FpgaGen, SimTime, StatusEffect};
use super::plant::{ActuatorCommand, ActuatorSense, MotorInertiaPlant, Plant};
use dvrk_driver::wire::eth::{split_request, ControlWord, Extra, EXTRA_LEN};
use dvrk_driver::wire::packet::{
    emit_block_header, node_id, Kind, Rcode, Repr, BROADCAST_NODE, LOCAL_BUS, MAX_BLOCK_DATA,
};
use dvrk_driver::wire::rt::{BroadcastQuery, HubHeader, RtFormat, MAX_READ_QUADLETS};
use dvrk_driver::wire::CrcMode;
use std::time::Duration;

/// Offset of FireWire's "fake broadcast" real-time block write (bwrite to node 0). Over
/// Ethernet the host library sends it to node 63 at offset 0: both decode to address 0.
pub const BROADCAST_WRITE_OFFSET: u64 = 0xFFFF_FFFF_0000;
/// Register 11: the IP address (its broadcast write makes every board announce itself).
pub const IP_ADDR_REG: u16 = 11;
/// Hub data (space 1).
pub const HUB_DATA_ADDR: u16 = 0x1000;
/// Hub control: the broadcast query register.
pub const HUB_QUERY_ADDR: u16 = 0x1800;
/// Configuration ROM base.
pub const CONFIG_ROM_OFFSET: u64 = 0xFFFF_F000_0400;
/// Longest plant integration step the rig takes, s (interlocks are evaluated at this grain).
pub const MAX_STEP: Duration = Duration::from_micros(250);

/// How the boards are connected to the host.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Topology {
    /// All boards on Ethernet (V3, Rev 9): node id = board id.
    EthernetOnly,
    /// One hub board on Ethernet bridging to the others over FireWire.
    Bridge,
}

/// Where a request arrived.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Arrival {
    /// At the unicast address (IP or MAC) of the board with this id.
    Board(u8),
    /// At a broadcast or multicast address (every board on Ethernet sees it).
    Broadcast,
}

/// Errors building or wiring a rig.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum RigError {
    /// No boards given.
    #[error("a rig needs at least one board")]
    Empty,
    /// Two boards share an id.
    #[error("duplicate board id {id}")]
    DuplicateBoardId {
        /// the id
        id: u8,
    },
    /// Board ids are 0..=15.
    #[error("board id {id} out of range 0..=15")]
    BoardIdOutOfRange {
        /// the id
        id: u8,
    },
    /// A channel names a board that is not in the rig.
    #[error("no board with id {id}")]
    UnknownBoard {
        /// the id
        id: u8,
    },
    /// A channel names an axis the board does not have.
    #[error("board {board} has no axis {axis}")]
    AxisOutOfRange {
        /// board id
        board: u8,
        /// 0-based axis
        axis: usize,
    },
    /// The plant's actuator count differs from the channel count.
    #[error("plant has {plant} actuators but {channels} channels were given")]
    PlantSizeMismatch {
        /// actuators of the plant
        plant: usize,
        /// channels given
        channels: usize,
    },
}

/// Static configuration of a rig.
#[derive(Debug, Clone, PartialEq)]
pub struct RigConfig {
    /// The boards (any order; the rig sorts them by id).
    pub boards: Vec<BoardConfig>,
    /// Topology.
    pub topology: Topology,
    /// Verify the header/data CRCs of requests (drop on mismatch). Hosts must send correct CRCs
    /// (`dvrk-protocol.md` §1.3), so this is on by default.
    pub check_crc: bool,
    /// FireWire bus generation the boards report (extra byte 1).
    pub fw_generation: u8,
}

impl RigConfig {
    /// Ethernet-only rig of the given boards, CRC checking on, generation 1.
    pub fn ethernet_only(boards: Vec<BoardConfig>) -> Self {
        Self {
            boards,
            topology: Topology::EthernetOnly,
            check_crc: true,
            fw_generation: 1,
        }
    }
    /// Bridge rig of the given boards (they are switched to FPGA V2).
    pub fn bridge(mut boards: Vec<BoardConfig>) -> Self {
        for b in &mut boards {
            b.fpga = FpgaGen::V2;
        }
        Self {
            boards,
            topology: Topology::Bridge,
            check_crc: true,
            fw_generation: 1,
        }
    }
}

/// Counters of what the rig did with requests.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RigStats {
    /// Payloads handed to [`Rig::handle`].
    pub requests: u64,
    /// Responses produced.
    pub responses: u64,
    /// Requests dropped: too short, unknown tcode, bad length, or response tcodes.
    pub malformed: u64,
    /// Requests dropped for a CRC mismatch.
    pub bad_crc: u64,
    /// Requests dropped for a destination bus other than 0x3FF.
    pub dest_errors: u64,
    /// Requests for a node that is not at the arrival address (silently ignored).
    pub not_for_us: u64,
    /// Real-time block writes applied (per board).
    pub rt_writes: u64,
    /// Broadcast queries handled.
    pub queries: u64,
}

struct PlantSlot {
    plant: Box<dyn Plant>,
    channels: Vec<(usize, usize)>,
    cmds: Vec<ActuatorCommand>,
    senses: Vec<ActuatorSense>,
}

/// Most quadlets a hub buffer can hold (one block response).
const HUB_MAX_QUADLETS: usize = MAX_BLOCK_DATA / 4;

struct Hub {
    seq: u16,
    mask: u16,
    query_time: SimTime,
    buf: Vec<u32>,
    len: usize,
}

/// A set of simulated boards behind one host link. See the [module docs](self).
pub struct Rig {
    boards: Vec<Board>,
    topology: Topology,
    check_crc: bool,
    fw_generation: u8,
    plants: Vec<PlantSlot>,
    owner: Vec<Vec<usize>>,
    time: SimTime,
    hub: Hub,
    resp: Vec<u8>,
    scratch: Vec<u32>,
    last_rt_writes: u16,
    stats: RigStats,
    /// Whether the boards' Ethernet switches know where the other boards are (after the first
    /// IP-address write); until then every board takes itself for the hub.
    fdb_ready: bool,
}

impl std::fmt::Debug for Rig {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Rig")
            .field(
                "boards",
                &self.boards.iter().map(|b| b.id()).collect::<Vec<_>>(),
            )
            .field("topology", &self.topology)
            .field("time", &self.time)
            .field("stats", &self.stats)
            .finish()
    }
}

impl Rig {
    /// Build a rig at simulated time 0; every board gets a default [`MotorInertiaPlant`] for its
    /// axes (replace any channels with [`Rig::attach_plant`]).
    ///
    /// # Errors
    /// [`RigError::Empty`], [`RigError::DuplicateBoardId`], [`RigError::BoardIdOutOfRange`].
    pub fn new(config: RigConfig) -> Result<Self, RigError> {
        let mut cfgs = config.boards;
        if cfgs.is_empty() {
            return Err(RigError::Empty);
        }
        cfgs.sort_by_key(|c| c.id);
        for w in cfgs.windows(2) {
            if w[0].id == w[1].id {
                return Err(RigError::DuplicateBoardId { id: w[0].id });
            }
        }
        if let Some(c) = cfgs.iter().find(|c| c.id > 15) {
            return Err(RigError::BoardIdOutOfRange { id: c.id });
        }
        let mut boards: Vec<Board> = cfgs.iter().map(|c| Board::new(*c)).collect();
        for (i, b) in boards.iter_mut().enumerate() {
            let node = match config.topology {
                Topology::EthernetOnly => b.id(),
                Topology::Bridge => i as u8,
            };
            b.set_node_id(node);
            b.set_udp_mode(true);
        }
        let n = boards.len();
        for (i, b) in boards.iter_mut().enumerate() {
            match config.topology {
                // A daisy chain in id order from the host.
                Topology::EthernetOnly => b.set_eth_links(true, i + 1 < n),
                Topology::Bridge => b.set_eth_links(i == 0, false),
            }
        }
        let mut rig = Self {
            owner: boards.iter().map(|b| vec![0; b.axes()]).collect(),
            boards,
            topology: config.topology,
            check_crc: config.check_crc,
            fw_generation: config.fw_generation,
            plants: Vec::new(),
            time: Duration::ZERO,
            hub: Hub {
                seq: 0,
                mask: 0,
                query_time: Duration::ZERO,
                buf: vec![0; HUB_MAX_QUADLETS],
                len: 0,
            },
            resp: vec![0; MAX_BLOCK_DATA + 64],
            scratch: vec![0; HUB_MAX_QUADLETS],
            last_rt_writes: 0,
            stats: RigStats::default(),
            fdb_ready: false,
        };
        for bi in 0..rig.boards.len() {
            let n = rig.boards[bi].axes();
            let channels: Vec<(usize, usize)> = (0..n).map(|a| (bi, a)).collect();
            rig.add_slot(Box::new(MotorInertiaPlant::new(n)), channels);
        }
        Ok(rig)
    }

    fn add_slot(&mut self, plant: Box<dyn Plant>, channels: Vec<(usize, usize)>) {
        let n = channels.len();
        let slot = self.plants.len();
        let mut senses = vec![ActuatorSense::default(); n];
        plant.sense(&mut senses);
        for (k, &(bi, axis)) in channels.iter().enumerate() {
            self.owner[bi][axis] = slot;
            self.boards[bi].init_sense(axis, senses[k]);
        }
        self.plants.push(PlantSlot {
            plant,
            channels,
            cmds: vec![ActuatorCommand::default(); n],
            senses,
        });
    }

    /// Drive the given channels (`(board id, 0-based axis)`, one per plant actuator, in the
    /// plant's order) from `plant` instead of their current plant. The encoders of those
    /// channels restart at the preload value (0x800000) at the plant's current position.
    ///
    /// # Errors
    /// [`RigError::UnknownBoard`], [`RigError::AxisOutOfRange`], [`RigError::PlantSizeMismatch`].
    pub fn attach_plant(
        &mut self,
        plant: Box<dyn Plant>,
        channels: &[(u8, usize)],
    ) -> Result<(), RigError> {
        if plant.actuators() != channels.len() {
            return Err(RigError::PlantSizeMismatch {
                plant: plant.actuators(),
                channels: channels.len(),
            });
        }
        let mut mapped = Vec::with_capacity(channels.len());
        for &(id, axis) in channels {
            let bi = self.index_of(id).ok_or(RigError::UnknownBoard { id })?;
            if axis >= self.boards[bi].axes() {
                return Err(RigError::AxisOutOfRange { board: id, axis });
            }
            mapped.push((bi, axis));
        }
        self.add_slot(plant, mapped);
        Ok(())
    }

    fn index_of(&self, id: u8) -> Option<usize> {
        self.boards.iter().position(|b| b.id() == id)
    }

    /// The boards, sorted by id.
    pub fn boards(&self) -> &[Board] {
        &self.boards
    }
    /// Mutable access to the board with `id` (fault injection, inspection).
    pub fn board_mut(&mut self, id: u8) -> Option<&mut Board> {
        let i = self.index_of(id)?;
        self.boards.get_mut(i)
    }
    /// The board with `id`.
    pub fn board(&self, id: u8) -> Option<&Board> {
        self.boards.iter().find(|b| b.id() == id)
    }
    /// Topology.
    pub fn topology(&self) -> Topology {
        self.topology
    }
    /// Board id of the hub (the board on the host's link).
    pub fn hub_id(&self) -> u8 {
        self.boards[0].id()
    }
    /// Simulated time the rig has advanced to.
    pub fn time(&self) -> SimTime {
        self.time
    }
    /// Counters.
    pub fn stats(&self) -> RigStats {
        self.stats
    }
    /// Bit mask (bit = board id) of the boards that received a real-time block write in the
    /// last [`Rig::handle`] call (what a lockstep clock counts).
    pub fn last_rt_writes(&self) -> u16 {
        self.last_rt_writes
    }
    /// The first `n` bytes of the response buffer (the last response [`Rig::handle`] returned).
    pub fn response(&self, n: usize) -> &[u8] {
        &self.resp[..n.min(self.resp.len())]
    }
    /// Bit mask of all board ids in the rig.
    pub fn board_mask(&self) -> u16 {
        self.boards.iter().fold(0, |m, b| m | (1 << b.id()))
    }

    /// Checks every board's registers ([`Board::check_invariants`]) and the hub buffer's
    /// bounds (what the request-handler fuzz target asserts after every datagram).
    ///
    /// # Errors
    /// A description of the first violation.
    pub fn check_invariants(&self) -> Result<(), String> {
        for b in &self.boards {
            b.check_invariants()?;
        }
        if self.hub.len > self.hub.buf.len() {
            return Err(format!(
                "hub buffer holds {} of {} quadlets",
                self.hub.len,
                self.hub.buf.len()
            ));
        }
        Ok(())
    }

    /// Board `id` reboots now (as after a power glitch or a reboot request): back to its
    /// power-up state, encoder counters at their preload where the axes are, amplifiers off.
    /// The boards' FireWire bus is reset as the node leaves and rejoins: the bus generation
    /// the boards report goes up by one (on an Ethernet-only rig too: the boards keep their
    /// FireWire side). Returns the new generation.
    ///
    /// # Errors
    /// [`RigError::UnknownBoard`] for an id not in the rig.
    pub fn reboot_board(&mut self, id: u8) -> Result<u8, RigError> {
        let bi = self
            .boards
            .iter()
            .position(|b| b.id() == id)
            .ok_or(RigError::UnknownBoard { id })?;
        let now = self.time;
        self.boards[bi].reboot(now);
        self.fw_generation = self.fw_generation.wrapping_add(1);
        Ok(self.fw_generation)
    }

    /// The FireWire bus generation the boards report.
    pub fn fw_generation(&self) -> u8 {
        self.fw_generation
    }

    /// Advance boards and plants to `now` (no-op if `now` is not later than [`Rig::time`]).
    /// Plants are stepped in steps of at most [`MAX_STEP`]; interlocks (watchdog, enable delays,
    /// safety trip) are evaluated at every step.
    pub fn advance(&mut self, now: SimTime) {
        while self.time < now {
            let h = (now - self.time).min(MAX_STEP);
            let t0 = self.time;
            let t1 = t0 + h;
            for b in &mut self.boards {
                b.advance(t0);
            }
            for slot in &mut self.plants {
                for (k, &(bi, axis)) in slot.channels.iter().enumerate() {
                    slot.cmds[k] = self.boards[bi].axis_command(axis);
                }
                slot.plant.step(&slot.cmds, h.as_secs_f64());
            }
            for (si, slot) in self.plants.iter_mut().enumerate() {
                slot.plant.sense(&mut slot.senses);
                for (k, &(bi, axis)) in slot.channels.iter().enumerate() {
                    if self.owner[bi][axis] == si {
                        self.boards[bi].set_sense(axis, slot.senses[k], t1, h);
                    }
                }
            }
            self.time = t1;
        }
        let t = self.time.max(now);
        for b in &mut self.boards {
            b.advance(t);
        }
    }

    /// Handle one host→board Ethernet payload (2-byte control word + 1394 request) that arrived
    /// at `arrival`, at simulated time `now`. Returns the response payload (1394 response + 8
    /// extra bytes, or the 8 extra bytes alone for a dropped forwarded request), or `None` when
    /// the boards send nothing (writes, malformed or misaddressed requests).
    ///
    /// Never panics on any input; does not allocate.
    pub fn handle(&mut self, arrival: Arrival, payload: &[u8], now: SimTime) -> Option<&[u8]> {
        self.stats.requests += 1;
        self.last_rt_writes = 0;
        self.advance(now);
        let now = self.time.max(now);
        let rx = match arrival {
            Arrival::Board(id) => self.index_of(id)?,
            Arrival::Broadcast => 0,
        };
        let Ok((cw, packet)) = split_request(payload) else {
            self.stats.malformed += 1;
            self.boards[rx].note_packet_error();
            return None;
        };
        let mode = if self.check_crc {
            CrcMode::Full
        } else {
            CrcMode::Zero
        };
        let req = match Repr::parse_bytes(packet, mode) {
            Ok(r) => r,
            Err(e) => {
                if matches!(
                    e,
                    dvrk_driver::wire::Error::BadHeaderCrc { .. }
                        | dvrk_driver::wire::Error::BadDataCrc { .. }
                ) {
                    self.stats.bad_crc += 1;
                } else {
                    self.stats.malformed += 1;
                }
                self.boards[rx].note_packet_error();
                return None;
            }
        };
        if req.dest_id >> 6 != LOCAL_BUS {
            self.stats.dest_errors += 1;
            self.boards[rx].note_dest_error();
            return None;
        }
        let out = self.dispatch(arrival, rx, cw, &req, payload.len(), now);
        if out.is_some() {
            self.stats.responses += 1;
        }
        out.map(|n| &self.resp[..n])
    }

    /// Route and apply a parsed request; returns the response length in `self.resp`.
    ///
    /// What a board does with a request follows firmware Rev 9 (`EthernetIO.v`, `FireWire.v`):
    /// only the low 16 bits of the destination offset are decoded (see [`addr_of`]); a
    /// request is *local* to a board when its node matches (the board id when the NOFORWARD
    /// flag is set, else the FireWire node id), or when it is a write to node 63, or a read of
    /// node 63 with NOFORWARD at the hub; without NOFORWARD a request whose bus generation
    /// differs from the board's (and is not for node 63) is dropped with the extra bytes alone.
    fn dispatch(
        &mut self,
        arrival: Arrival,
        rx: usize,
        cw: ControlWord,
        req: &Repr<'_>,
        req_len: usize,
        now: SimTime,
    ) -> Option<usize> {
        let node = (req.dest_id & 0x3F) as u8;
        let broadcast_node = node == BROADCAST_NODE;
        let is_write = match req.kind {
            Kind::QuadWrite { .. } | Kind::BlockWrite { .. } => true,
            Kind::QuadRead { .. } | Kind::BlockRead { .. } => false,
            _ => {
                self.stats.malformed += 1;
                self.boards[rx].note_packet_error();
                return None;
            }
        };
        if !cw.no_forward() && !broadcast_node && cw.fw_bus_generation != self.fw_generation {
            // Generation mismatch on a packet that may go to FireWire: dropped, extra bytes only.
            let extra = self.extra(rx, cw, req_len, 0, now, Extra::FLAG_PACKET_DROPPED, false);
            let _ = extra.emit(&mut self.resp[..EXTRA_LEN]);
            return Some(EXTRA_LEN);
        }
        // FireWire's "fake broadcast": node 0, the real-time write at 0xFFFF_FFFF_0000 or the
        // query at 0x1800, processed by every node. Firmware Rev 9 honours them on FireWire
        // only (over Ethernet they are packets for node 0; the dVRK host library sends node
        // 63); the rig accepts them from any link, reaching every board, so that hosts written
        // for the FireWire form keep working (see the module docs).
        let fake_broadcast = node == 0
            && match req.kind {
                Kind::BlockWrite { offset, .. } => offset == BROADCAST_WRITE_OFFSET,
                Kind::QuadWrite { offset, .. } => addr_of(offset) == HUB_QUERY_ADDR,
                _ => false,
            };
        if is_write && (broadcast_node || fake_broadcast) {
            let targets = if fake_broadcast && self.topology == Topology::EthernetOnly {
                BoardSet((1u32 << self.boards.len()) - 1)
            } else {
                self.broadcast_targets(arrival, rx, cw)
            };
            let query = matches!(req.kind, Kind::QuadWrite { offset, .. } if addr_of(offset) == HUB_QUERY_ADDR);
            self.apply_broadcast_write(req, targets, now);
            if query && self.topology == Topology::EthernetOnly && cw.no_forward() {
                // Ethernet-only: the participating board nearest the host sends the hub
                // buffer by itself once every participating board has sent its block.
                let hub = self.bc_hub(targets)?;
                return self.emit_hub_response(hub, cw, req, req_len, now, None);
            }
            return None;
        }
        // Which board does the request reach, and does it cross FireWire?
        let (target, forwarded) = match self.topology {
            Topology::EthernetOnly => {
                let seen = self.seen_by(arrival, rx);
                let t = if broadcast_node {
                    // Reads of node 63: the hub (the board nearest the host) answers, and only
                    // with NOFORWARD. Until the switches have learnt where the boards are (the
                    // first IP write) any board takes itself for the hub: a read sent to one
                    // board's address is answered by that board (and a broadcast one by all,
                    // of which this model sends the first answer; hosts write the IP first).
                    let hub = if self.fdb_ready {
                        Some(0)
                    } else {
                        seen.first()
                    };
                    hub.filter(|&h| seen.contains(h) && cw.no_forward())
                } else {
                    (0..self.boards.len())
                        .find(|&i| seen.contains(i) && self.boards[i].node_id() == node)
                };
                (t, false)
            }
            Topology::Bridge => {
                let hub_node = if cw.no_forward() {
                    self.boards[0].id()
                } else {
                    self.boards[0].node_id()
                };
                if rx != 0 {
                    (None, false)
                } else if broadcast_node {
                    (cw.no_forward().then_some(0), false)
                } else if hub_node == node {
                    (Some(0), false)
                } else if cw.no_forward() {
                    (None, false)
                } else {
                    (self.boards.iter().position(|b| b.node_id() == node), true)
                }
            }
        };
        let Some(target) = target else {
            // Not for any board that saw it (or forwarded onto FireWire to a node that does
            // not exist): no answer.
            self.stats.not_for_us += 1;
            return None;
        };
        let crc = if forwarded {
            CrcMode::Full
        } else {
            CrcMode::Zero
        };
        let src = if cw.no_forward() {
            self.boards[target].id()
        } else {
            self.boards[target].node_id()
        };
        match req.kind {
            Kind::QuadWrite { offset, data } => {
                let addr = addr_of(offset);
                if addr == HUB_QUERY_ADDR {
                    // A query addressed to one board: only that board takes part.
                    self.broadcast_query(data, BoardSet(1 << target), now);
                    if self.topology == Topology::EthernetOnly && cw.no_forward() {
                        let hub = self.bc_hub(BoardSet(1 << target))?;
                        return self.emit_hub_response(hub, cw, req, req_len, now, None);
                    }
                } else {
                    self.write_quadlet(target, addr, data, now);
                }
                None
            }
            Kind::BlockWrite { offset, data } => {
                self.write_block(target, addr_of(offset), data, now);
                None
            }
            Kind::QuadRead { offset } => {
                let v = if forwarded && offset >> 12 == CONFIG_ROM_OFFSET >> 12 {
                    config_rom(offset)
                } else {
                    self.read_quadlet(target, addr_of(offset), now)
                };
                let rep = Repr::response_to(
                    req,
                    node_id(src),
                    Kind::QuadResponse {
                        rcode: Rcode::Complete,
                        data: v,
                    },
                );
                let n = rep.emit(&mut self.resp, crc).ok()?;
                self.finish(rx, cw, req_len, n, now, forwarded)
            }
            Kind::BlockRead { offset, len } => {
                let len = len as usize;
                if len > MAX_BLOCK_DATA {
                    self.stats.malformed += 1;
                    return None;
                }
                let addr = addr_of(offset);
                if addr >> 12 == 1 && addr < HUB_QUERY_ADDR {
                    return self.emit_hub_response(
                        target,
                        cw,
                        req,
                        req_len,
                        now,
                        Some((len, forwarded, addr - HUB_DATA_ADDR)),
                    );
                }
                let nq = len.div_ceil(4);
                self.scratch[..nq].fill(0);
                if addr >> 12 == 0 {
                    // The real-time block read: quadlet i is entry (addr + i) & 0x3F of the
                    // firmware's read map (entries past the board's layout read 0).
                    let r = self.boards[target].rt_read(now);
                    let mut tmp = [0u8; 4 * MAX_READ_QUADLETS];
                    let got = r.emit(&mut tmp).unwrap_or(0) / 4;
                    for i in 0..nq {
                        let k = (addr as usize + i) & 0x3F;
                        if k < got {
                            let c = &tmp[4 * k..4 * k + 4];
                            self.scratch[i] = u32::from_be_bytes([c[0], c[1], c[2], c[3]]);
                        }
                    }
                } else {
                    for i in 0..nq {
                        self.scratch[i] = self.read_quadlet(target, step(addr, i), now);
                    }
                }
                self.emit_block_response(
                    target, src, req, len, crc, rx, cw, req_len, now, forwarded,
                )
            }
            _ => None,
        }
    }

    /// A block write to board `bi` at (16-bit) `addr`: to the main space it is the real-time
    /// write (the board walks the Rev 8+ headers, see `Board::rt_block_write`); elsewhere
    /// quadlet i goes to `addr + i` (the low 12 bits count, the space stays).
    fn write_block(&mut self, bi: usize, addr: u16, data: &[u8], now: SimTime) {
        let quads = data
            .chunks_exact(4)
            .map(|c| u32::from_be_bytes([c[0], c[1], c[2], c[3]]));
        if addr >> 12 == 0 {
            let fx = self.boards[bi].rt_block_write(quads, now);
            if fx.applied {
                self.stats.rt_writes += 1;
                self.last_rt_writes |= 1 << self.boards[bi].id();
            }
            if fx.reboot {
                self.boards[bi].reboot(now);
            }
        } else if addr >> 12 == 1 {
            // Hub memory is filled by the boards themselves; host writes are not applied.
        } else {
            for (i, v) in quads.enumerate() {
                self.write_quadlet(bi, step(addr, i), v, now);
            }
        }
    }

    /// The boards (indices) that see a request arriving at `arrival` (Ethernet-only): every
    /// board for broadcast/multicast, else the one addressed.
    fn seen_by(&self, arrival: Arrival, rx: usize) -> BoardSet {
        match arrival {
            Arrival::Broadcast => BoardSet((1u32 << self.boards.len()) - 1),
            Arrival::Board(_) => BoardSet(1 << rx),
        }
    }

    /// The board that answers a broadcast query among `targets`: the first participating
    /// board on the host's side of the chain (boards are chained in id order from the hub).
    fn bc_hub(&self, targets: BoardSet) -> Option<usize> {
        (0..self.boards.len())
            .find(|&i| targets.contains(i) && self.hub.mask & (1 << self.boards[i].id()) != 0)
    }

    fn broadcast_targets(&self, arrival: Arrival, rx: usize, cw: ControlWord) -> BoardSet {
        let all = BoardSet((1u32 << self.boards.len()) - 1);
        match self.topology {
            Topology::EthernetOnly => self.seen_by(arrival, rx),
            Topology::Bridge => {
                if rx != 0 {
                    BoardSet(0)
                } else if cw.no_forward() {
                    BoardSet(1)
                } else {
                    all
                }
            }
        }
    }

    fn apply_broadcast_write(&mut self, req: &Repr<'_>, targets: BoardSet, now: SimTime) {
        match req.kind {
            Kind::QuadWrite { offset, data } if addr_of(offset) == HUB_QUERY_ADDR => {
                self.broadcast_query(data, targets, now);
            }
            Kind::QuadWrite { offset, data } => {
                let addr = addr_of(offset);
                if addr == IP_ADDR_REG {
                    // Each board announces itself: the switches learn where the boards are.
                    self.fdb_ready = true;
                }
                for bi in 0..self.boards.len() {
                    if targets.contains(bi) {
                        self.write_quadlet(bi, addr, data, now);
                    }
                }
            }
            Kind::BlockWrite { offset, data } => {
                for bi in 0..self.boards.len() {
                    if targets.contains(bi) {
                        self.write_block(bi, addr_of(offset), data, now);
                    }
                }
            }
            _ => {}
        }
    }

    /// Broadcast query: every selected board (mask bit = board id) latches its real-time block
    /// into the hub buffer, in board-id order; the query refreshes their watchdogs.
    fn broadcast_query(&mut self, data: u32, targets: BoardSet, now: SimTime) {
        self.stats.queries += 1;
        let q = BroadcastQuery::from_quadlet(data);
        let (seq, mask) = (q.sequence, q.board_mask);
        self.hub.seq = seq;
        self.hub.mask = mask;
        self.hub.query_time = now;
        let mut at = 0;
        let mut k = 0u64;
        let mut block = [0u8; 4 * MAX_READ_QUADLETS];
        for bi in 0..self.boards.len() {
            let id = self.boards[bi].id();
            if mask & (1 << id) == 0 || !targets.contains(bi) {
                continue;
            }
            self.boards[bi].note_write(now);
            let n = self.boards[bi].rt_layout().read_quadlets();
            if at + n + 2 > self.hub.buf.len() {
                break;
            }
            let r = self.boards[bi].rt_read(now);
            let got = r.emit(&mut block).unwrap_or(0) / 4;
            let header = HubHeader {
                size_quadlets: (got + 1) as u8,
                sequence: seq,
                seq_mismatch: false,
                update_time: self.hub_update_ticks(k) as u16,
            };
            self.hub.buf[at] = header.to_quadlet(RtFormat::Rev8);
            for (i, c) in block.chunks_exact(4).take(got).enumerate() {
                self.hub.buf[at + 1 + i] = u32::from_be_bytes([c[0], c[1], c[2], c[3]]);
            }
            at += got + 1;
            k += 1;
        }
        self.hub.len = at;
    }

    /// Ticks of the hub's timing fields: 125 MHz for V3 Ethernet-only, else sysclk.
    fn hub_ticks(&self, d: Duration) -> u64 {
        match self.topology {
            Topology::EthernetOnly => (d.as_nanos() / 8) as u64,
            Topology::Bridge => ticks(d),
        }
    }

    fn hub_update_ticks(&self, k: u64) -> u32 {
        let d = match self.topology {
            Topology::EthernetOnly => Duration::from_micros(3 + 38 * k),
            Topology::Bridge => Duration::from_nanos(3_050 + 10_000 * k),
        };
        self.hub_ticks(d) as u32
    }

    /// The hub buffer as a block response from board `target`: after a broadcast query
    /// (`read` = None: the whole buffer and its timing quadlet) or for a block read of hub
    /// memory (`read` = (bytes, forwarded, first quadlet)).
    #[allow(clippy::too_many_arguments)]
    fn emit_hub_response(
        &mut self,
        target: usize,
        cw: ControlWord,
        req: &Repr<'_>,
        req_len: usize,
        now: SimTime,
        read: Option<(usize, bool, u16)>,
    ) -> Option<usize> {
        let (len, forwarded, first) = read.unwrap_or(((self.hub.len + 1) * 4, false, 0));
        let nq = len.div_ceil(4);
        if nq > self.scratch.len() {
            return None;
        }
        let since = self.hub_ticks(now.saturating_sub(self.hub.query_time));
        let t = (since & 0xFFFF) as u32;
        for i in 0..nq {
            // Hub memory addresses are 11 bits (0x1000-0x17FF).
            let k = (first as usize + i) & 0x7FF;
            self.scratch[i] = match k.cmp(&self.hub.len) {
                std::cmp::Ordering::Less => self.hub.buf[k],
                std::cmp::Ordering::Equal => (t << 16) | t,
                std::cmp::Ordering::Greater => 0,
            };
        }
        let crc = if forwarded {
            CrcMode::Full
        } else {
            CrcMode::Zero
        };
        let src = if cw.no_forward() {
            self.boards[target].id()
        } else {
            self.boards[target].node_id()
        };
        self.emit_block_response(target, src, req, len, crc, 0, cw, req_len, now, forwarded)
    }

    #[allow(clippy::too_many_arguments)]
    fn emit_block_response(
        &mut self,
        target: usize,
        src: u8,
        req: &Repr<'_>,
        len: usize,
        crc: CrcMode,
        rx: usize,
        cw: ControlWord,
        req_len: usize,
        now: SimTime,
        forwarded: bool,
    ) -> Option<usize> {
        let _ = target;
        let header = Repr::response_to(
            req,
            node_id(src),
            Kind::BlockResponse {
                rcode: Rcode::Complete,
                data: &[],
            },
        );
        let n = {
            let mut p = emit_block_header(&mut self.resp, &header, len).ok()?;
            let d = p.data_mut();
            for (i, chunk) in d.chunks_mut(4).enumerate() {
                let b = self.scratch[i].to_be_bytes();
                chunk.copy_from_slice(&b[..chunk.len()]);
            }
            p.fill_crc(crc);
            p.total_len()
        };
        self.finish(rx, cw, req_len, n, now, forwarded)
    }

    /// Append the 8 extra bytes after a response of `n` bytes.
    fn finish(
        &mut self,
        rx: usize,
        cw: ControlWord,
        req_len: usize,
        n: usize,
        now: SimTime,
        fwd: bool,
    ) -> Option<usize> {
        let extra = self.extra(rx, cw, req_len, n, now, 0, fwd);
        extra.emit(self.resp.get_mut(n..n + EXTRA_LEN)?).ok()?;
        Some(n + EXTRA_LEN)
    }

    /// The 8 trailing bytes, with receive/respond times from frame sizes at the link rate.
    #[allow(clippy::too_many_arguments)]
    fn extra(
        &self,
        rx: usize,
        cw: ControlWord,
        req_len: usize,
        resp_len: usize,
        _now: SimTime,
        flags: u8,
        fwd: bool,
    ) -> Extra {
        let b = &self.boards[rx];
        // Ethernet + IPv4 + UDP + FCS + preamble overhead per frame.
        const OVERHEAD: u64 = 14 + 20 + 8 + 4 + 8;
        let ns_per_byte = match b.config().fpga {
            FpgaGen::V3 => 8,
            FpgaGen::V2 => 80,
        };
        let rx_ns = (req_len as u64 + OVERHEAD) * ns_per_byte;
        let mut total_ns =
            rx_ns + 1_000 + (resp_len as u64 + EXTRA_LEN as u64 + OVERHEAD) * ns_per_byte;
        if fwd {
            // FireWire round trip at 400 Mb/s plus arbitration.
            total_ns += 5_000 + (req_len as u64 + resp_len as u64) * 20;
        }
        let t = |ns: u64| ticks(Duration::from_nanos(ns)).min(0xFFFF) as u16;
        let mut f = flags;
        if cw.no_forward() {
            f |= Extra::FLAG_NOFORWARD;
        }
        Extra {
            flags: f,
            fw_bus_generation: self.fw_generation,
            debug_count: 0,
            packet_error_count: b.packet_errors(),
            receive_time: t(rx_ns),
            total_time: t(total_ns),
        }
    }

    /// A quadlet write to board `bi` at (16-bit) `addr`; every register write refreshes the
    /// watchdog.
    fn write_quadlet(&mut self, bi: usize, addr: u16, v: u32, now: SimTime) {
        if addr >> 12 == 1 {
            // Hub space: 0x1800 is the query (handled by the caller), the rest is filled by
            // the boards.
            return;
        }
        self.boards[bi].note_write(now);
        if self.boards[bi].write_quadlet(addr, v, now) == StatusEffect::Reboot {
            self.boards[bi].reboot(now);
        }
    }

    /// A quadlet read of board `bi` at (16-bit) `addr`: the hub space is the rig's.
    fn read_quadlet(&mut self, bi: usize, addr: u16, now: SimTime) -> u32 {
        match addr >> 12 {
            1 if addr >= HUB_QUERY_ADDR => match addr {
                HUB_QUERY_ADDR => ((self.hub.seq as u32) << 16) | self.hub.mask as u32,
                _ => 0,
            },
            1 => {
                let i = ((addr - HUB_DATA_ADDR) & 0x7FF) as usize;
                if i < self.hub.len {
                    self.hub.buf[i]
                } else if i == self.hub.len {
                    let t =
                        (self.hub_ticks(now.saturating_sub(self.hub.query_time)) & 0xFFFF) as u32;
                    (t << 16) | t
                } else {
                    0
                }
            }
            _ => self.boards[bi].read_quadlet(addr),
        }
    }
}

/// The part of a 48-bit destination offset the FPGA decodes: the low 16 bits
/// (`space << 12 | channel << 4 | reg`, quadlet addressed).
pub fn addr_of(offset: u64) -> u16 {
    offset as u16
}

/// Address of quadlet `i` of a block starting at `addr`: the low 12 bits count (and wrap), the
/// space (bits 15:12) stays.
fn step(addr: u16, i: usize) -> u16 {
    (addr & 0xF000) | (addr.wrapping_add(i as u16) & 0x0FFF)
}

/// The FireWire configuration ROM (bus info block: "1394" and the LCSR company id), read only
/// over FireWire (Ethernet decodes the low 16 bits alone).
fn config_rom(offset: u64) -> u32 {
    match offset {
        CONFIG_ROM_OFFSET => 0x0404_0000,
        o if o == CONFIG_ROM_OFFSET + 4 => 0x3133_3934,
        o if o == CONFIG_ROM_OFFSET + 12 => 0xFA61_0E00,
        _ => 0,
    }
}

/// A set of board indices (bit i = boards[i]).
#[derive(Debug, Clone, Copy)]
struct BoardSet(u32);

impl BoardSet {
    fn contains(self, i: usize) -> bool {
        i < 32 && self.0 & (1 << i) != 0
    }
    fn first(self) -> Option<usize> {
        (self.0 != 0).then(|| self.0.trailing_zeros() as usize)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::boards::board::BoardKind;
    use dvrk_driver::wire::eth::split_response;
    use dvrk_driver::wire::packet::HOST_ETH_ID;

    fn hex(s: &str) -> Vec<u8> {
        let s: String = s.chars().filter(|c| c.is_ascii_hexdigit()).collect();
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
            .collect()
    }

    fn req(flags: u8, gen: u8, r: Repr<'_>) -> Vec<u8> {
        let mut b = vec![0u8; 2 + r.buffer_len()];
        b[0] = flags;
        b[1] = gen;
        r.emit(&mut b[2..], CrcMode::Full).unwrap();
        b
    }

    fn qread(node: u8, tl: u8, addr: u64) -> Vec<u8> {
        req(
            1,
            0,
            Repr::request(
                node_id(node),
                HOST_ETH_ID,
                tl,
                Kind::QuadRead { offset: addr },
            ),
        )
    }

    fn qwrite(node: u8, tl: u8, addr: u64, data: u32) -> Vec<u8> {
        req(
            1,
            0,
            Repr::request(
                node_id(node),
                HOST_ETH_ID,
                tl,
                Kind::QuadWrite { offset: addr, data },
            ),
        )
    }

    fn quad(resp: &[u8]) -> (Repr<'_>, u32) {
        let (p, _) = split_response(resp).unwrap();
        let r = Repr::parse_bytes(p, CrcMode::Zero).unwrap();
        match r.kind {
            Kind::QuadResponse { data, .. } => (r, data),
            k => panic!("not a qresp: {k:?}"),
        }
    }

    fn two_qla() -> Rig {
        Rig::new(RigConfig::ethernet_only(vec![
            BoardConfig::new(0, BoardKind::Qla),
            BoardConfig::new(1, BoardKind::Qla),
        ]))
        .unwrap()
    }

    #[test]
    fn library_startup_fixtures() {
        let mut rig = two_qla();
        let ip = hex("0100 ffff0400 ffd00000 0000000b 6400007f 8aa236ce");
        assert!(rig
            .handle(Arrival::Broadcast, &ip, Duration::ZERO)
            .is_none());
        assert_eq!(rig.board(1).unwrap().ip_register(), 0x6500_007F);
        let rd = hex("0100 ffff0840 ffd00000 00000004 58ffb182");
        let resp = rig
            .handle(Arrival::Broadcast, &rd, Duration::from_millis(200))
            .unwrap()
            .to_vec();
        assert_eq!(resp.len(), 28);
        let (r, v) = quad(&resp);
        assert_eq!(v, 0x514C_4131);
        assert_eq!(r.tl, 2);
        assert_eq!(r.dest_id, 0xFFD0);
        assert_eq!(r.src_id, 0xFFC0);
        // Locally generated over Ethernet: zero header CRC.
        assert_eq!(&resp[16..20], &[0, 0, 0, 0]);
        assert_eq!(resp[20] & Extra::FLAG_NOFORWARD, Extra::FLAG_NOFORWARD);
    }

    #[test]
    fn bad_crc_and_bad_bus_dropped() {
        let mut rig = two_qla();
        let mut rd = qread(1, 5, 4);
        rd[10] ^= 0x01;
        assert!(rig.handle(Arrival::Board(1), &rd, Duration::ZERO).is_none());
        assert_eq!(rig.stats().bad_crc, 1);
        let r = req(
            1,
            0,
            Repr::request(0x0001, HOST_ETH_ID, 1, Kind::QuadRead { offset: 4 }),
        );
        assert!(rig.handle(Arrival::Board(1), &r, Duration::ZERO).is_none());
        assert_eq!(rig.stats().dest_errors, 1);
        // wrong node at a board's own address: ignored
        assert!(rig
            .handle(Arrival::Board(1), &qread(0, 1, 4), Duration::ZERO)
            .is_none());
        let ok = rig
            .handle(Arrival::Board(1), &qread(1, 9, 0), Duration::ZERO)
            .unwrap()
            .to_vec();
        let (r, v) = quad(&ok);
        assert_eq!((v >> 24) & 0xF, 1);
        assert_eq!(r.src_id, 0xFFC1);
        assert_eq!(r.tl, 9);
    }

    #[test]
    fn writes_are_silent_and_refresh_watchdog() {
        let mut rig = two_qla();
        let t = Duration::from_millis(10);
        assert!(rig
            .handle(Arrival::Board(0), &qwrite(0, 1, 0, 0), t)
            .is_none());
        rig.advance(Duration::from_millis(39));
        assert!(!rig.board(0).unwrap().watchdog_timed_out());
        assert!(rig.board(1).unwrap().watchdog_timed_out());
    }

    #[test]
    fn broadcast_query_ethernet_only_hub_answers_with_same_tl() {
        let mut rig = two_qla();
        let q = qwrite(63, 17, 0x1800, (7 << 16) | 0b11);
        let resp = rig
            .handle(Arrival::Broadcast, &q, Duration::from_millis(1))
            .unwrap()
            .to_vec();
        let (p, _) = split_response(&resp).unwrap();
        let r = Repr::parse_bytes(p, CrcMode::Zero).unwrap();
        assert_eq!(r.tl, 17);
        let Kind::BlockResponse { data, .. } = r.kind else {
            panic!()
        };
        assert_eq!(data.len(), (2 * 33 + 1) * 4);
        let h0 = u32::from_be_bytes(data[0..4].try_into().unwrap());
        assert_eq!(h0 >> 24, 33);
        assert_eq!((h0 >> 16) & 0xFF, 7);
        let st1 = u32::from_be_bytes(data[33 * 4 + 8..33 * 4 + 12].try_into().unwrap());
        assert_eq!((st1 >> 24) & 0xF, 1);
    }

    #[test]
    fn bridge_forwarding_generation_and_crc() {
        let mut rig = Rig::new(RigConfig::bridge(vec![
            BoardConfig::new(4, BoardKind::Qla),
            BoardConfig::new(6, BoardKind::Qla),
        ]))
        .unwrap();
        // node 1 = board 6, forwarded; generation 0 != 1 -> dropped, extra bytes only
        let r = req(
            0,
            0,
            Repr::request(node_id(1), HOST_ETH_ID, 3, Kind::QuadRead { offset: 0 }),
        );
        let resp = rig
            .handle(Arrival::Board(4), &r, Duration::ZERO)
            .unwrap()
            .to_vec();
        assert_eq!(resp.len(), 8);
        assert_ne!(resp[0] & Extra::FLAG_PACKET_DROPPED, 0);
        assert_eq!(resp[1], 1);
        let r = req(
            0,
            1,
            Repr::request(node_id(1), HOST_ETH_ID, 3, Kind::QuadRead { offset: 0 }),
        );
        let resp = rig
            .handle(Arrival::Board(4), &r, Duration::ZERO)
            .unwrap()
            .to_vec();
        let (p, _) = split_response(&resp).unwrap();
        let parsed = Repr::parse_bytes(p, CrcMode::Full).expect("forwarded response has real CRC");
        let Kind::QuadResponse { data, .. } = parsed.kind else {
            panic!()
        };
        assert_eq!((data >> 24) & 0xF, 6);
        // reg 12 says V2 -> host library picks bridge mode
        let resp = rig
            .handle(Arrival::Broadcast, &qread(63, 4, 12), Duration::ZERO)
            .unwrap()
            .to_vec();
        assert_eq!(quad(&resp).1 >> 30, 0b10);
    }

    #[test]
    fn broadcast_rt_write_walks_headers() {
        let mut rig = two_qla();
        let mut data = Vec::new();
        for id in [0u32, 1] {
            data.extend_from_slice(&((id << 8) | 6).to_be_bytes());
            for a in 0..4u32 {
                data.extend_from_slice(&((1 << 31) | (0x8100 + id * 16 + a)).to_be_bytes());
            }
            data.extend_from_slice(&0u32.to_be_bytes());
        }
        let r = req(
            1,
            0,
            Repr::request(
                node_id(63),
                HOST_ETH_ID,
                1,
                Kind::BlockWrite {
                    offset: BROADCAST_WRITE_OFFSET,
                    data: &data,
                },
            ),
        );
        assert!(rig
            .handle(Arrival::Broadcast, &r, Duration::from_millis(1))
            .is_none());
        assert_eq!(rig.last_rt_writes(), 0b11);
        assert_eq!(rig.board(1).unwrap().dac(3), Some(0x8113));
        assert_eq!(rig.board(0).unwrap().dac(0), Some(0x8100));
    }

    /// Boards 6 and 7 (PSM1's), as `mts-sim boards --arm PSM1` serves them.
    fn psm1_boards() -> Rig {
        Rig::new(RigConfig::ethernet_only(vec![
            BoardConfig::new(6, BoardKind::Qla),
            BoardConfig::new(7, BoardKind::Qla),
        ]))
        .unwrap()
    }

    /// Replays the host library's requests of a capture (`sim/tests/fixtures/dvrk-host-library`)
    /// at their times and checks every answer's 1394 response against the recorded one, and
    /// that requests with no recorded answer (nodes that are not there, writes) get none.
    /// Returns the number of answers.
    fn replay(rig: &mut Rig, capture: &str) -> usize {
        let lines: Vec<(char, Duration, String, Vec<u8>)> = capture
            .lines()
            .filter(|l| !l.starts_with('#') && !l.trim().is_empty())
            .map(|l| {
                let f: Vec<&str> = l.split_whitespace().collect();
                let t = Duration::from_secs_f64(f[1].parse().unwrap());
                (f[0].chars().next().unwrap(), t, f[2].to_string(), hex(f[3]))
            })
            .collect();
        let mut answers = 0;
        for (i, (dir, t, addr, bytes)) in lines.iter().enumerate() {
            if *dir != '>' {
                continue;
            }
            let arrival = match addr.as_str() {
                "127.255.255.255" | "224.0.0.100" => Arrival::Broadcast,
                a => Arrival::Board(a.rsplit('.').next().unwrap().parse::<u8>().unwrap() - 100),
            };
            let got = rig.handle(arrival, bytes, *t).map(|r| r.to_vec());
            match lines.get(i + 1) {
                Some(('<', _, from, want)) => {
                    let got = got.unwrap_or_else(|| panic!("line {i}: no answer to {addr}"));
                    assert_eq!(got.len(), want.len(), "line {i}: answer length");
                    assert_eq!(got[..20], want[..20], "line {i}: 1394 response from {from}");
                    answers += 1;
                }
                _ => assert!(
                    got.is_none(),
                    "line {i}: unexpected answer to {addr}: {got:02x?}"
                ),
            }
        }
        answers
    }

    #[test]
    fn host_library_startup_replay() {
        let mut rig = psm1_boards();
        let n = replay(
            &mut rig,
            include_str!("../../tests/fixtures/dvrk-host-library/qlacommand-close-relays.txt"),
        );
        // hub: registers 4, 0, 7, 12; each board: 4, 7, 12, 0, 15; nodes 0-5, 8-15 silent.
        assert_eq!(n, 4 + 2 * 5);
        for id in [6, 7] {
            assert_ne!(
                rig.board(id).unwrap().status() & (1 << 16),
                0,
                "board {id} relay"
            );
        }
    }

    #[test]
    fn host_library_broadcast_rt_write_replay() {
        let mut rig = psm1_boards();
        replay(
            &mut rig,
            include_str!("../../tests/fixtures/dvrk-host-library/fpgatest-write-all-boards.txt"),
        );
        // The last request: block write to node 63 at offset 0, concatenated Rev 8+ blocks
        // `id << 8 | 6`, four DAC quadlets with valid | amp-enable mask | amp-enable, and the
        // control quadlet 0x0003_0000 (close the relay).
        for id in [6u16, 7] {
            let b = rig.board_mut(id as u8).unwrap();
            assert!(b.power_enabled(), "board {id}: power (quadlet write)");
            assert_ne!(
                b.status() & (1 << 16),
                0,
                "board {id}: relay (control quadlet)"
            );
            for axis in 0..4u16 {
                assert_eq!(b.dac(axis as usize), Some(0x8000 + 16 * id + axis));
                // motor status (channel axis+1, register 12): bit 28 = enable requested
                let ms = b.read_quadlet(((axis + 1) << 4) | 12);
                assert_ne!(
                    ms & (1 << 28),
                    0,
                    "board {id} axis {axis}: amp enable requested"
                );
            }
        }
        assert_eq!(rig.last_rt_writes(), (1 << 6) | (1 << 7));
    }

    #[test]
    fn absent_nodes_and_non_hub_boards_are_silent() {
        let mut rig = psm1_boards();
        let ip = hex("0100 ffff0400 ffd00000 0000000b 6400007f 8aa236ce");
        assert!(rig
            .handle(Arrival::Broadcast, &ip, Duration::ZERO)
            .is_none());
        let t = Duration::from_millis(1);
        for node in (0..16).filter(|n| ![6, 7].contains(n)) {
            assert!(rig
                .handle(Arrival::Board(node), &qread(node, 1, 4), t)
                .is_none());
            assert!(rig
                .handle(Arrival::Broadcast, &qread(node, 1, 4), t)
                .is_none());
        }
        // a node-63 read at board 7's own address: only the hub answers those
        assert!(rig.handle(Arrival::Board(7), &qread(63, 2, 4), t).is_none());
        // and without NOFORWARD nobody does (it would go to FireWire)
        let mut r = qread(63, 3, 4);
        r[0] = 0;
        r[1] = 1;
        assert!(rig.handle(Arrival::Broadcast, &r, t).is_none());
        let hub = rig
            .handle(Arrival::Broadcast, &qread(63, 4, 4), t)
            .unwrap()
            .to_vec();
        assert_eq!(quad(&hub).0.src_id, 0xFFC6);
    }

    #[test]
    fn ethernet_status_v3_chain() {
        let mut rig = psm1_boards();
        let t = Duration::ZERO;
        let v6 = quad(rig.handle(Arrival::Board(6), &qread(6, 1, 12), t).unwrap()).1;
        let v7 = quad(rig.handle(Arrival::Board(7), &qread(7, 2, 12), t).unwrap()).1;
        // V3, 125/200 MHz clocks ok, UDP; hub: both ports linked at 1 Gb/s; last board: port 2 down
        assert_eq!(v6, 0x40B0_F0F0);
        assert_eq!(v7, 0x40B0_C0F0);
    }

    #[test]
    fn block_writes_are_quadlet_addressed() {
        let mut rig = psm1_boards();
        let t = Duration::from_millis(1);
        let words = [0x5154_4131u32, 0x2D39_3939];
        let mut data = Vec::new();
        for w in words {
            data.extend_from_slice(&w.to_be_bytes());
        }
        // The QLA EEPROM's data block at 0x3100: quadlet i at 0x3100 + i.
        let w = req(
            1,
            0,
            Repr::request(
                node_id(6),
                HOST_ETH_ID,
                1,
                Kind::BlockWrite {
                    offset: 0x3100,
                    data: &data,
                },
            ),
        );
        assert!(rig.handle(Arrival::Board(6), &w, t).is_none());
        for (i, want) in words.iter().enumerate() {
            let r = rig
                .handle(
                    Arrival::Board(6),
                    &qread(6, 2 + i as u8, 0x3100 + i as u64),
                    t,
                )
                .unwrap()
                .to_vec();
            assert_eq!(quad(&r).1, *want);
        }
        // A main-space block write at a non-zero offset is still the real-time write.
        let mut rt = Vec::new();
        for q in [0x0606u32, 0x8000_9000, 0, 0, 0, 0] {
            rt.extend_from_slice(&q.to_be_bytes());
        }
        let w = req(
            1,
            0,
            Repr::request(
                node_id(6),
                HOST_ETH_ID,
                5,
                Kind::BlockWrite {
                    offset: 0x10,
                    data: &rt,
                },
            ),
        );
        assert!(rig.handle(Arrival::Board(6), &w, t).is_none());
        assert_eq!(rig.board(6).unwrap().dac(0), Some(0x9000));
        assert_eq!(rig.board(6).unwrap().dac(1), Some(0x8000));
    }

    #[test]
    fn query_answered_by_first_participating_board() {
        let mut rig = psm1_boards();
        let q = qwrite(63, 9, 0x1800, (5 << 16) | (1 << 7));
        let r = rig
            .handle(Arrival::Broadcast, &q, Duration::from_millis(1))
            .unwrap()
            .to_vec();
        let (p, _) = split_response(&r).unwrap();
        let parsed = Repr::parse_bytes(p, CrcMode::Zero).unwrap();
        assert_eq!(
            parsed.src_id, 0xFFC7,
            "board 6 is not in the mask: board 7 answers"
        );
        assert_eq!(parsed.tl, 9);
        let Kind::BlockResponse { data, .. } = parsed.kind else {
            panic!()
        };
        assert_eq!(data.len(), (33 + 1) * 4);
    }

    #[test]
    fn garbage_never_panics() {
        let mut rig = two_qla();
        let mut x: u64 = 0x1234_5678;
        for len in 0..300usize {
            let mut buf = vec![0u8; len];
            for b in &mut buf {
                x ^= x << 13;
                x ^= x >> 7;
                x ^= x << 17;
                *b = x as u8;
            }
            if len > 3 {
                buf[2] = 0xFF;
                buf[3] = 0xC0 | (x as u8 & 0x3F);
            }
            let _ = rig.handle(Arrival::Broadcast, &buf, Duration::from_micros(len as u64));
            let _ = rig.handle(Arrival::Board(1), &buf, Duration::from_micros(len as u64));
            rig.check_invariants().unwrap();
        }
    }
}
