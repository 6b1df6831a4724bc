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

use super::board::{ticks, Board, BoardConfig, FpgaGen, SimTime, StatusEffect};
use super::plant::{ActuatorCommand, ActuatorSense, MotorInertiaPlant, Plant};
use dvrk_driver::wire::eth::{split_request, ControlWord, Extra, EXTRA_LEN};
use dvrk_driver::wire::packet::{
    emit_block_header, node_id, Kind, Rcode, Repr, BROADCAST_NODE, LOCAL_BUS, MAX_BLOCK_DATA,
};
use dvrk_driver::wire::rt::{
    BroadcastQuery, HubHeader, RtFormat, RtWriteBlocks, RtWriteRepr, MAX_READ_QUADLETS,
};
use dvrk_driver::wire::CrcMode;
use std::time::Duration;

/// Offset of the broadcast real-time block write (bwrite to node 0 or 63).
pub const BROADCAST_WRITE_OFFSET: u64 = 0xFFFF_FFFF_0000;
/// Offset of the Rev 4–6 broadcast query.
pub const LEGACY_QUERY_OFFSET: u64 = 0xFFFF_FFFF_000F;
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
        // Broadcast writes: node 63, or node 0 at a broadcast offset, or the query register.
        let special = match req.kind {
            Kind::BlockWrite { offset, .. } => offset == BROADCAST_WRITE_OFFSET,
            Kind::QuadWrite { offset, .. } => {
                offset == LEGACY_QUERY_OFFSET || offset & 0xFFFF == HUB_QUERY_ADDR as u64
            }
            _ => false,
        };
        if is_write && (broadcast_node || (special && node == 0)) {
            let targets = self.broadcast_targets(arrival, rx, cw);
            self.apply_broadcast_write(req, targets, now);
            if special
                && self.topology == Topology::EthernetOnly
                && matches!(req.kind, Kind::QuadWrite { .. })
            {
                // Ethernet-only: the hub answers the query with the hub buffer (same tl).
                let hub = 0;
                return self.emit_hub_response(hub, cw, req, req_len, now, None);
            }
            return None;
        }
        // Which board does the request reach, and does it cross FireWire?
        let (target, forwarded) = match self.topology {
            Topology::EthernetOnly => {
                let t = if broadcast_node {
                    Some(rx)
                } else {
                    match arrival {
                        Arrival::Board(_) if self.boards[rx].node_id() == node => Some(rx),
                        Arrival::Board(_) => None,
                        Arrival::Broadcast => self.boards.iter().position(|b| b.node_id() == node),
                    }
                };
                (t, false)
            }
            Topology::Bridge => {
                if rx != 0 {
                    (None, false)
                } else if broadcast_node || self.boards[0].node_id() == node {
                    (Some(0), false)
                } else if cw.no_forward() {
                    (None, false)
                } else {
                    (self.boards.iter().position(|b| b.node_id() == node), true)
                }
            }
        };
        let Some(target) = target else {
            if forwarded || (self.topology == Topology::Bridge && rx == 0 && !cw.no_forward()) {
                // Forwarded onto FireWire to a node that does not exist: no answer.
            }
            self.stats.not_for_us += 1;
            return None;
        };
        if forwarded && cw.fw_bus_generation != self.fw_generation {
            // Generation mismatch on a forwarded non-broadcast packet: dropped, extra bytes only.
            let extra = self.extra(rx, cw, req_len, 0, now, Extra::FLAG_PACKET_DROPPED, false);
            let _ = extra.emit(&mut self.resp[..EXTRA_LEN]);
            return Some(EXTRA_LEN);
        }
        let crc = if forwarded {
            CrcMode::Full
        } else {
            CrcMode::Zero
        };
        match req.kind {
            Kind::QuadWrite { offset, data } => {
                self.write_quadlet(target, offset, data, now);
                None
            }
            Kind::BlockWrite { offset, data } => {
                self.boards[target].note_write(now);
                if offset == 0 {
                    let id = self.boards[target].id();
                    let applied = match RtWriteRepr::parse(RtFormat::Rev8, data) {
                        Ok(w) if w.layout.write_len() == data.len() => {
                            self.boards[target].rt_write(&w, now)
                        }
                        _ => false,
                    };
                    if applied {
                        self.stats.rt_writes += 1;
                        self.last_rt_writes |= 1 << id;
                    }
                } else {
                    for (i, c) in data.chunks_exact(4).enumerate() {
                        let v = u32::from_be_bytes([c[0], c[1], c[2], c[3]]);
                        self.write_quadlet(target, offset + 4 * i as u64, v, now);
                    }
                }
                None
            }
            Kind::QuadRead { offset } => {
                let v = self.read_quadlet(target, offset, now);
                let rep = Repr::response_to(
                    req,
                    node_id(self.boards[target].node_id()),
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
                let nq = len.div_ceil(4);
                if offset & 0xFFFF == HUB_DATA_ADDR as u64 && (offset >> 16) == 0 {
                    return self.emit_hub_response(
                        target,
                        cw,
                        req,
                        req_len,
                        now,
                        Some((len, forwarded)),
                    );
                }
                self.scratch[..nq].fill(0);
                if offset == 0 {
                    let r = self.boards[target].rt_read(now);
                    let mut tmp = [0u8; 4 * MAX_READ_QUADLETS];
                    let got = r.emit(&mut tmp).unwrap_or(0) / 4;
                    for (i, c) in tmp.chunks_exact(4).take(got.min(nq)).enumerate() {
                        self.scratch[i] = u32::from_be_bytes([c[0], c[1], c[2], c[3]]);
                    }
                } else {
                    for i in 0..nq {
                        self.scratch[i] = self.read_quadlet(target, offset + 4 * i as u64, now);
                    }
                }
                self.emit_block_response(target, req, len, crc, rx, cw, req_len, now, forwarded)
            }
            _ => None,
        }
    }

    fn broadcast_targets(&self, arrival: Arrival, rx: usize, cw: ControlWord) -> BoardSet {
        let all = BoardSet((1u32 << self.boards.len()) - 1);
        match self.topology {
            Topology::EthernetOnly => {
                let _ = (arrival, rx);
                all
            }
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
        for bi in 0..self.boards.len() {
            if targets.contains(bi) {
                self.boards[bi].note_write(now);
            }
        }
        match req.kind {
            Kind::BlockWrite { offset, data } if offset == BROADCAST_WRITE_OFFSET => {
                // Concatenated Rev 8+ blocks; each board walks the headers to find its own.
                for blk in RtWriteBlocks::new(RtFormat::Rev8, data) {
                    let Ok(w) = blk else { break };
                    if let Some(bi) = self.index_of(w.board_id) {
                        if targets.contains(bi) && self.boards[bi].rt_write(&w, now) {
                            self.stats.rt_writes += 1;
                            self.last_rt_writes |= 1 << w.board_id;
                        }
                    }
                }
            }
            Kind::QuadWrite { offset, data }
                if offset == LEGACY_QUERY_OFFSET || offset & 0xFFFF == HUB_QUERY_ADDR as u64 =>
            {
                self.broadcast_query(data, targets, now);
            }
            Kind::QuadWrite { offset, data } => {
                for bi in 0..self.boards.len() {
                    if targets.contains(bi) {
                        self.write_quadlet_local(bi, offset, data, now);
                    }
                }
            }
            Kind::BlockWrite { offset, data } => {
                for bi in 0..self.boards.len() {
                    if targets.contains(bi) {
                        for (i, c) in data.chunks_exact(4).enumerate() {
                            let v = u32::from_be_bytes([c[0], c[1], c[2], c[3]]);
                            self.write_quadlet_local(bi, offset + 4 * i as u64, v, now);
                        }
                    }
                }
            }
            _ => {}
        }
    }

    /// Broadcast query: every selected board (mask bit = board id) latches its real-time block
    /// into the hub buffer, in board-id order.
    fn broadcast_query(&mut self, data: u32, targets: BoardSet, now: SimTime) {
        self.stats.queries += 1;
        let q = BroadcastQuery::from_quadlet(data);
        let (seq, mask) = (q.sequence, q.board_mask);
        self.hub.seq = seq;
        self.hub.mask = mask;
        self.hub.query_time = now;
        if self.topology == Topology::EthernetOnly {
            for bi in 0..self.boards.len() {
                if targets.contains(bi) {
                    self.boards[bi].note_write(now);
                }
            }
        }
        let mut at = 0;
        let mut k = 0u64;
        let mut block = [0u8; 4 * MAX_READ_QUADLETS];
        for bi in 0..self.boards.len() {
            let id = self.boards[bi].id();
            if mask & (1 << id) == 0 || !targets.contains(bi) {
                continue;
            }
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

    #[allow(clippy::too_many_arguments)]
    fn emit_hub_response(
        &mut self,
        target: usize,
        cw: ControlWord,
        req: &Repr<'_>,
        req_len: usize,
        now: SimTime,
        read: Option<(usize, bool)>,
    ) -> Option<usize> {
        let (len, forwarded) = read.unwrap_or(((self.hub.len + 1) * 4, false));
        let nq = len.div_ceil(4);
        if nq > self.scratch.len() {
            return None;
        }
        self.scratch[..nq].fill(0);
        let k = self.hub.len.min(nq);
        self.scratch[..k].copy_from_slice(&self.hub.buf[..k]);
        if self.hub.len < nq {
            let since = self.hub_ticks(now.saturating_sub(self.hub.query_time));
            let t = (since & 0xFFFF) as u32;
            self.scratch[self.hub.len] = (t << 16) | t;
        }
        let crc = if forwarded {
            CrcMode::Full
        } else {
            CrcMode::Zero
        };
        self.emit_block_response(target, req, len, crc, 0, cw, req_len, now, forwarded)
    }

    #[allow(clippy::too_many_arguments)]
    fn emit_block_response(
        &mut self,
        target: usize,
        req: &Repr<'_>,
        len: usize,
        crc: CrcMode,
        rx: usize,
        cw: ControlWord,
        req_len: usize,
        now: SimTime,
        forwarded: bool,
    ) -> Option<usize> {
        let header = Repr::response_to(
            req,
            node_id(self.boards[target].node_id()),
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

    fn write_quadlet(&mut self, bi: usize, offset: u64, v: u32, now: SimTime) {
        self.boards[bi].note_write(now);
        self.write_quadlet_local(bi, offset, v, now);
    }

    fn write_quadlet_local(&mut self, bi: usize, offset: u64, v: u32, now: SimTime) {
        if offset >> 16 != 0 {
            return;
        }
        let addr = (offset & 0xFFFF) as u16;
        if addr == HUB_QUERY_ADDR {
            return;
        }
        if self.boards[bi].write_quadlet(addr, v, now) == StatusEffect::Reboot {
            self.boards[bi].reboot(now);
        }
    }

    fn read_quadlet(&mut self, bi: usize, offset: u64, now: SimTime) -> u32 {
        if offset >> 16 != 0 {
            return match offset {
                // Bus info block: "1394" and the LCSR CID in the vendor id.
                CONFIG_ROM_OFFSET => 0x0404_0000,
                o if o == CONFIG_ROM_OFFSET + 4 => 0x3133_3934,
                o if o == CONFIG_ROM_OFFSET + 12 => 0xFA61_0E00,
                _ => 0,
            };
        }
        let addr = (offset & 0xFFFF) as u16;
        match addr >> 12 {
            0 => self.boards[bi].read_quadlet(addr),
            1 if addr >= HUB_QUERY_ADDR => match addr {
                HUB_QUERY_ADDR => ((self.hub.seq as u32) << 16) | self.hub.mask as u32,
                _ => 0,
            },
            1 => {
                let i = (addr - HUB_DATA_ADDR) as usize;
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
            _ => 0,
        }
    }
}

/// A set of board indices (bit i = boards[i]).
#[derive(Debug, Clone, Copy)]
struct BoardSet(u32);

impl BoardSet {
    fn contains(self, i: usize) -> bool {
        i < 32 && self.0 & (1 << i) != 0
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
        }
    }
}
