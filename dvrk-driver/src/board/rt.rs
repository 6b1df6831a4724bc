//! The real-time cycle: decode block reads into per-axis state, encode block writes, and run
//! one of the three protocols over all boards, without allocating per cycle.
//!
//! The arm layer calls, every control period:
//! ```ignore
//! ctl.read(&mut port)?;                 // fills ctl.states()
//! let cmd = ctl.command_mut(board_index);
//! cmd.set_current(axis, dac_bits);      // raw DAC bits (0x8000 = 0 A)
//! ctl.write(&mut port)?;                // sends, then clears the commands
//! ```

use super::port::{Expect, FlightState, InFlight, Port};
use super::{BoardInfo, Discovery, Error, Result};
use crate::transport::{Dest, Topology, Transport};
use crate::wire::{
    packet::{Packet, Tcode, BROADCAST_NODE},
    regs::{self, dac, encoder, motor_status, status, HUB_DATA},
    rt::{
        BroadcastQuery, HubBuffer, RtFormat, RtLayout, RtRead, RtReadRepr, RtWriteRepr, MAX_BOARDS,
        MAX_MOTORS, MAX_READ_QUADLETS,
    },
};
use std::time::Duration;

/// The three real-time protocols of the host library.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RtProtocol {
    /// `sequential-read-write`: one block read and one block write per board
    SequentialReadWrite,
    /// `sequential-read-broadcast-write`: one block read per board, one broadcast write
    SequentialReadBroadcastWrite,
    /// `broadcast-query-read-write`: broadcast query, one hub read, one broadcast write
    BroadcastQueryReadWrite,
}

impl RtProtocol {
    /// The three, fastest last.
    pub const ALL: [RtProtocol; 3] = [
        RtProtocol::SequentialReadWrite,
        RtProtocol::SequentialReadBroadcastWrite,
        RtProtocol::BroadcastQueryReadWrite,
    ];

    /// The dVRK's name (`BasePort::ProtocolString`), e.g. `broadcast-query-read-write`.
    pub fn name(self) -> &'static str {
        match self {
            Self::SequentialReadWrite => "sequential-read-write",
            Self::SequentialReadBroadcastWrite => "sequential-read-broadcast-write",
            Self::BroadcastQueryReadWrite => "broadcast-query-read-write",
        }
    }

    /// The dVRK's short name: `srw`, `srbw` or `bqrw`.
    pub fn short_name(self) -> &'static str {
        match self {
            Self::SequentialReadWrite => "srw",
            Self::SequentialReadBroadcastWrite => "srbw",
            Self::BroadcastQueryReadWrite => "bqrw",
        }
    }

    /// Whether the boards of `found` can run this protocol over a transport whose largest
    /// read and write are `limits` (as the dVRK library's `BasePort::SetProtocol`: broadcast
    /// needs one real-time format on every board; here also Rev 7+ for the query and a hub
    /// buffer / broadcast write that fits one packet). `Err` says why not.
    ///
    /// # Errors
    /// A one-line reason.
    pub fn check(
        self,
        found: &Discovery,
        limits: crate::transport::Limits,
    ) -> core::result::Result<(), String> {
        let boards = &found.boards;
        let Some(b0) = boards.first() else {
            return Err("no boards".into());
        };
        if self == Self::SequentialReadWrite {
            return Ok(());
        }
        if boards.iter().any(|b| b.layout.format != b0.layout.format) {
            return Err("a mix of Rev 7 and Rev 8+ boards".into());
        }
        let write_len: usize = boards.iter().map(|b| b.layout.write_len()).sum();
        if write_len > limits.max_write {
            return Err(format!(
                "the broadcast write ({write_len} B) exceeds the transport's {} B",
                limits.max_write
            ));
        }
        if self == Self::BroadcastQueryReadWrite {
            if let Some(b) = boards.iter().find(|b| b.firmware < 7) {
                return Err(format!(
                    "board {} has firmware Rev {} (the broadcast query needs Rev 7+)",
                    b.board_id, b.firmware
                ));
            }
            let hub = hub_len(b0.layout.format, boards);
            if hub > limits.max_read {
                return Err(format!(
                    "the hub buffer ({hub} B) exceeds the transport's {} B",
                    limits.max_read
                ));
            }
        }
        Ok(())
    }

    /// The fastest protocol of `preferred` and the ones after it in `srw` ← `srbw` ←
    /// `bqrw` order that the boards support ([`RtProtocol::check`]): `bqrw` falls back to
    /// `srbw`, which falls back to `srw` (always supported).
    pub fn best_supported(
        preferred: RtProtocol,
        found: &Discovery,
        limits: crate::transport::Limits,
    ) -> RtProtocol {
        let start = Self::ALL.iter().position(|&p| p == preferred).unwrap_or(0);
        Self::ALL[..=start]
            .iter()
            .rev()
            .copied()
            .find(|p| p.check(found, limits).is_ok())
            .unwrap_or(Self::SequentialReadWrite)
    }
}

impl std::fmt::Display for RtProtocol {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for RtProtocol {
    type Err = &'static str;
    /// The dVRK's names (`BasePort::ParseProtocol`): `sequential-read-write` / `srw`,
    /// `sequential-read-broadcast-write` / `srbw`, `broadcast-query-read-write` / `bqrw`
    /// (also its older spelling `broadcast-read-write` / `brw`).
    fn from_str(s: &str) -> core::result::Result<Self, Self::Err> {
        match s {
            "srw" | "sequential-read-write" => Ok(Self::SequentialReadWrite),
            "srbw" | "sequential-read-broadcast-write" => Ok(Self::SequentialReadBroadcastWrite),
            "bqrw" | "broadcast-query-read-write" | "brw" | "broadcast-read-write" => {
                Ok(Self::BroadcastQueryReadWrite)
            }
            _ => Err("expected sequential-read-write (srw), sequential-read-broadcast-write (srbw) or broadcast-query-read-write (bqrw)"),
        }
    }
}

/// Bytes of the hub buffer of `boards` (one broadcast-query answer).
fn hub_len(format: RtFormat, boards: &[BoardInfo]) -> usize {
    match format {
        RtFormat::Rev8 => HubBuffer::len_for(boards.iter().map(|b| b.layout.read_quadlets())),
        RtFormat::Rev7 => 4 * (29 * boards.len() + 1),
    }
}

/// One axis of a decoded real-time read (raw values).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct AxisState {
    /// encoder position, counts, offset 0x800000 removed (24-bit signed range)
    pub encoder: i32,
    /// encoder overflow (sticky until preload)
    pub encoder_overflow: bool,
    /// encoder period register (26-bit period at 49.152 MHz, Rev 7+)
    pub period: u32,
    /// period overflow (bit 31): the axis is (nearly) still
    pub period_overflow: bool,
    /// direction bit of the period register
    pub direction: bool,
    /// velocity estimate from the period, counts/s (0 on overflow or direction change);
    /// positive when the direction bit is set (sign convention unconfirmed)
    pub velocity: f64,
    /// latest quarter-cycle period register
    pub qtr1: u32,
    /// quarter-cycle period 5 edges ago
    pub qtr5: u32,
    /// running counter since the last edge
    pub running: u32,
    /// pot ADC bits (16-bit unsigned)
    pub pot: u16,
    /// motor current ADC bits (16-bit unsigned, 0x8000 = 0 A)
    pub current: u16,
    /// amplifier on
    pub amp_on: bool,
    /// amplifier enable requested (Rev 8+ motor status)
    pub amp_requested: bool,
    /// amplifier fault (Rev 8+ motor status)
    pub amp_fault: bool,
    /// FPGA current-safety trip
    pub safety_trip: bool,
    /// last DAC setpoint the board applied (Rev 8+ motor status 15:0)
    pub setpoint: u16,
    /// motor status register (Rev 8+; 0 on Rev 7)
    pub motor_status: u32,
    /// home switch input
    pub home: bool,
    /// positive limit input
    pub pos_limit: bool,
    /// negative limit input
    pub neg_limit: bool,
}

/// One board's decoded real-time read.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoardState {
    /// board id
    pub board_id: u8,
    /// axes in use (4 QLA, 8 DQLA)
    pub num_axes: u8,
    /// ticks since the previous real-time read, minus 1 (49.152 MHz)
    pub timestamp: u32,
    /// status register
    pub status: u32,
    /// digital inputs register
    pub digital_inputs: u32,
    /// temperature sensors, raw bytes (QLA: [s1, s2, 0, 0]; DQLA adds two)
    pub temperature: [u8; 4],
    /// per-axis state
    pub axes: [AxisState; MAX_MOTORS],
    /// whether the last cycle refreshed this state
    pub valid: bool,
    /// the raw block
    pub raw: RtReadRepr,
}

impl BoardState {
    /// An empty state for a board of `layout`.
    pub fn new(board_id: u8, layout: RtLayout) -> Self {
        Self {
            board_id,
            num_axes: layout.motors,
            timestamp: 0,
            status: 0,
            digital_inputs: 0,
            temperature: [0; 4],
            axes: [AxisState::default(); MAX_MOTORS],
            valid: false,
            raw: RtReadRepr::zeroed(layout),
        }
    }
    /// Watchdog timeout flag (status bit 23).
    pub fn watchdog_timeout(&self) -> bool {
        self.status & status::WATCHDOG_TIMEOUT != 0
    }
    /// Board power enabled (status bit 18).
    pub fn power_enabled(&self) -> bool {
        self.status & status::POWER_ENABLE != 0
    }
    /// Motor voltage good (status bit 19).
    pub fn motor_voltage_good(&self) -> bool {
        self.status & status::MV_GOOD != 0
    }
    /// Safety relay feedback (status bit 17).
    pub fn relay_closed(&self) -> bool {
        self.status & status::RELAY_FEEDBACK != 0
    }
    /// Timestamp in seconds (ticks + 1 at 49.152 MHz).
    pub fn timestamp_s(&self) -> f64 {
        (self.timestamp as f64 + 1.0) / regs::SYSCLK_HZ
    }

    /// Decode a block read of `layout` into `self`.
    ///
    /// # Errors
    /// [`Error::WrongBoard`] if the block's status reports another board id;
    /// [`Error::Wire`] if the block is short.
    pub fn decode(&mut self, layout: RtLayout, block: &[u8]) -> Result<()> {
        let v = RtRead::new_checked(block, layout)?;
        let got = status::board_id(v.status());
        if got != self.board_id {
            return Err(Error::WrongBoard {
                expected: self.board_id,
                got,
            });
        }
        self.raw.parse_into(&v);
        let r = &self.raw;
        self.num_axes = layout.motors;
        self.timestamp = r.timestamp;
        self.status = r.status;
        self.digital_inputs = r.digital_inputs;
        let t = r.temperature;
        self.temperature = [(t >> 8) as u8, t as u8, (t >> 24) as u8, (t >> 16) as u8];
        let din = r.digital_inputs;
        for i in 0..layout.motors as usize {
            let a = &mut self.axes[i];
            let adc = r.adc[i];
            a.pot = (adc >> 16) as u16;
            a.current = adc as u16;
            let e = r.enc_position[i.min(layout.encoders as usize - 1)];
            let has_enc = i < layout.encoders as usize;
            a.encoder = if has_enc { encoder::position(e) } else { 0 };
            a.encoder_overflow = has_enc && encoder::overflow(e);
            let p = if has_enc { r.enc_period[i] } else { 0 };
            a.period = encoder::period(p);
            a.period_overflow = encoder::period_overflow(p);
            a.direction = encoder::direction(p);
            a.velocity = velocity(p);
            a.qtr1 = if has_enc { r.enc_qtr1[i] } else { 0 };
            a.qtr5 = if has_enc { r.enc_qtr5[i] } else { 0 };
            a.running = if has_enc { r.enc_running[i] } else { 0 };
            let (home, pos, neg) = if i < 4 {
                (i, 4 + i, 8 + i)
            } else {
                (16 + i - 4, 20 + i - 4, 24 + i - 4)
            };
            a.home = i < 8 && din & (1 << home) != 0;
            a.pos_limit = i < 8 && din & (1 << pos) != 0;
            a.neg_limit = i < 8 && din & (1 << neg) != 0;
            match layout.format {
                RtFormat::Rev8 => {
                    let m = r.motor_status[i];
                    a.motor_status = m;
                    a.amp_on = m & motor_status::AMP_ON != 0;
                    a.amp_requested = m & motor_status::ENABLE_REQUESTED != 0;
                    a.amp_fault = m & motor_status::AMP_FAULT != 0;
                    a.safety_trip = m & motor_status::SAFETY_TRIP != 0;
                    a.setpoint = motor_status::setpoint(m);
                }
                RtFormat::Rev7 => {
                    a.motor_status = 0;
                    a.amp_on = status::amp_on(r.status) & (1 << i) != 0;
                    a.amp_requested = status::amp_enable(r.status) & (1 << i) != 0;
                    a.amp_fault = a.amp_requested && !a.amp_on;
                    a.safety_trip = status::safety_trip(r.status) & (1 << i) != 0;
                    a.setpoint = 0;
                }
            }
        }
        self.valid = true;
        Ok(())
    }
}

/// Velocity in counts/s from a Rev 7+ period register: 4 counts per full period at
/// 49.152 MHz; 0 on overflow, direction change or a zero period.
pub fn velocity(period_reg: u32) -> f64 {
    let p = encoder::period(period_reg);
    if p == 0 || encoder::period_overflow(period_reg) || encoder::dir_change(period_reg) {
        return 0.0;
    }
    let v = 4.0 * regs::SYSCLK_HZ / p as f64;
    if encoder::direction(period_reg) {
        v
    } else {
        -v
    }
}

/// One board's command for the next real-time write.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BoardCommand {
    /// DAC setpoints (raw bits, 0x8000 = 0 A)
    pub dac: [u16; MAX_MOTORS],
    /// bit i: `dac[i]` is valid this cycle
    pub valid: u16,
    /// bit i: request an amp-enable change on axis i this cycle
    pub amp_mask: u16,
    /// bit i: enable (1) or disable (0) axis i (where `amp_mask` is set)
    pub amp_value: u16,
    /// control quadlet (a masked status write; only bits 19:0 act), 0 = none
    pub control: u32,
    /// control mode of valid setpoints (Rev 8+: 0 current, 1 voltage)
    pub mode: u8,
}

impl Default for BoardCommand {
    fn default() -> Self {
        Self {
            dac: [regs::DAC_ZERO; MAX_MOTORS],
            valid: 0,
            amp_mask: 0,
            amp_value: 0,
            control: 0,
            mode: 0,
        }
    }
}

impl BoardCommand {
    /// Command `bits` on `axis` this cycle.
    pub fn set_dac(&mut self, axis: usize, bits: u16) {
        if axis < MAX_MOTORS {
            self.dac[axis] = bits;
            self.valid |= 1 << axis;
        }
    }
    /// Request amplifier `axis` on or off this cycle.
    pub fn set_amp(&mut self, axis: usize, on: bool) {
        if axis < MAX_MOTORS {
            self.amp_mask |= 1 << axis;
            if on {
                self.amp_value |= 1 << axis;
            } else {
                self.amp_value &= !(1 << axis);
            }
        }
    }
    /// Set axis `axis` from a whole Rev 8+ DAC quadlet (as [`dac::command`] builds it): the
    /// setpoint, its valid bit, an amplifier enable request and the control mode (one mode
    /// per board: the last quadlet's). [`BoardCommand::to_repr`] gives the quadlet back.
    pub fn set_quadlet(&mut self, axis: usize, q: u32) {
        if axis >= MAX_MOTORS {
            return;
        }
        let bit = 1 << axis;
        self.dac[axis] = q as u16;
        if q & dac::VALID != 0 {
            self.valid |= bit;
            self.mode = ((q >> 24) & 0xF) as u8;
        } else {
            self.valid &= !bit;
        }
        if q & dac::AMP_ENABLE_MASK != 0 {
            self.amp_mask |= bit;
            if q & dac::AMP_ENABLE != 0 {
                self.amp_value |= bit;
            } else {
                self.amp_value &= !bit;
            }
        } else {
            self.amp_mask &= !bit;
            self.amp_value &= !bit;
        }
    }
    /// Back to "nothing valid" (a pure watchdog refresh).
    pub fn clear(&mut self) {
        *self = Self::default();
    }

    /// Encode for `layout` and `board_id`.
    pub fn to_repr(&self, layout: RtLayout, board_id: u8) -> RtWriteRepr {
        let mut r = RtWriteRepr::idle(layout, board_id);
        r.control = self.control & 0x000F_FFFF;
        for i in 0..layout.motors as usize {
            let en = (self.amp_mask & (1 << i) != 0).then_some(self.amp_value & (1 << i) != 0);
            let valid = self.valid & (1 << i) != 0;
            r.dac[i] = match layout.format {
                RtFormat::Rev8 => {
                    if valid || en.is_some() {
                        let q = dac::command(self.dac[i], self.mode, en);
                        if valid {
                            q
                        } else {
                            q & !dac::VALID
                        }
                    } else {
                        0
                    }
                }
                RtFormat::Rev7 => {
                    if valid {
                        dac::command_rev7(self.dac[i], board_id)
                    } else {
                        ((board_id as u32) << 24) | self.dac[i] as u32
                    }
                }
            };
        }
        if layout.format == RtFormat::Rev7 && self.amp_mask != 0 {
            // Rev 7 enables amplifiers through the control quadlet (status write)
            r.control |= status::write_amps(self.amp_mask as u8, self.amp_value as u8);
        }
        r
    }
}

/// Counters of the real-time loop.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct RtStats {
    /// cycles completed (read + write)
    pub cycles: u64,
    /// board reads that failed (timeout, lost, dropped, wrong board, stale hub entry), after
    /// retries
    pub read_errors: u64,
    /// hub entries rejected for a sequence mismatch or absence
    pub stale_hub: u64,
    /// reads sent again in the same cycle after the first try failed
    pub retries: u64,
    /// blocks rejected because the status reported another board id
    pub wrong_board: u64,
    /// times a board's watchdog-timeout flag was seen rising (status bit 23)
    pub watchdog_events: u64,
    /// times the boards' FireWire bus generation changed (a bus reset: a board rebooted,
    /// was plugged or unplugged)
    pub generation_changes: u64,
}

/// Runs the real-time cycle over discovered boards. All buffers are allocated in `new`.
pub struct RtController {
    boards: Vec<BoardInfo>,
    states: Vec<BoardState>,
    commands: Vec<BoardCommand>,
    protocol: RtProtocol,
    topology: Topology,
    hub_node: u8,
    sequence: u16,
    read_buf: Vec<u8>,
    hub_len: usize,
    write_len: usize,
    broadcast_dest: Dest,
    query_wait: Duration,
    stats: RtStats,
    flights: Vec<InFlight>,
    read_retries: u8,
    watchdog_seen: Vec<bool>,
    generation: Option<u8>,
}

impl RtController {
    /// Set up for the boards of `found` with `protocol`.
    ///
    /// # Errors
    /// [`Error::NoBoards`]; [`Error::MixedFirmware`] when a broadcast protocol meets a mix of
    /// Rev 7 and Rev 8+ boards.
    pub fn new(found: &Discovery, protocol: RtProtocol) -> Result<Self> {
        if found.boards.is_empty() {
            return Err(Error::NoBoards);
        }
        let boards = found.boards.clone();
        let f0 = boards[0].layout.format;
        if protocol != RtProtocol::SequentialReadWrite
            && boards.iter().any(|b| b.layout.format != f0)
        {
            return Err(Error::MixedFirmware { protocol });
        }
        let hub_board = found.hub_board.unwrap_or(boards[0].board_id);
        let hub_node = boards
            .iter()
            .find(|b| b.board_id == hub_board)
            .map_or(boards[0].node, |b| b.node);
        let hub_len = hub_len(f0, &boards);
        let write_len = boards.iter().map(|b| b.layout.write_len()).sum();
        let all9 = boards.iter().all(|b| b.firmware >= 9);
        let broadcast_dest = match found.topology {
            Topology::EthernetOnly if all9 => Dest::Multicast,
            Topology::EthernetOnly => Dest::Broadcast,
            Topology::Bridge { .. } => Dest::Node(hub_node),
        };
        let states = boards
            .iter()
            .map(|b| BoardState::new(b.board_id, b.layout))
            .collect();
        let nb = boards.len() as u64;
        let query_wait = match found.topology {
            Topology::EthernetOnly => Duration::from_micros(3 + 38 * (nb - 1)),
            Topology::Bridge { .. } => Duration::from_micros(10 + 10 * (nb - 1)),
        };
        Ok(Self {
            commands: vec![BoardCommand::default(); boards.len()],
            states,
            protocol,
            topology: found.topology,
            hub_node,
            sequence: 0,
            read_buf: vec![0; hub_len.max(4 * MAX_READ_QUADLETS)],
            hub_len,
            write_len,
            broadcast_dest,
            query_wait,
            stats: RtStats::default(),
            flights: Vec::with_capacity(boards.len()),
            read_retries: 0,
            watchdog_seen: vec![false; boards.len()],
            generation: None,
            boards,
        })
    }

    /// The boards, in board-id order (indices match `states` and `commands`).
    pub fn boards(&self) -> &[BoardInfo] {
        &self.boards
    }
    /// Decoded states of the last read.
    pub fn states(&self) -> &[BoardState] {
        &self.states
    }
    /// Command of board `index` for the next write.
    pub fn command_mut(&mut self, index: usize) -> Option<&mut BoardCommand> {
        self.commands.get_mut(index)
    }
    /// All commands.
    pub fn commands_mut(&mut self) -> &mut [BoardCommand] {
        &mut self.commands
    }
    /// Index of board `board_id`.
    pub fn index_of(&self, board_id: u8) -> Option<usize> {
        self.boards.iter().position(|b| b.board_id == board_id)
    }
    /// The protocol.
    pub fn protocol(&self) -> RtProtocol {
        self.protocol
    }
    /// Counters.
    pub fn stats(&self) -> RtStats {
        self.stats
    }
    /// Override where broadcasts go (default: multicast for Rev 9+ Ethernet-only, subnet
    /// broadcast for older Ethernet-only, the hub in bridge mode).
    pub fn set_broadcast_dest(&mut self, d: Dest) {
        self.broadcast_dest = d;
    }
    /// Send a failed board read (sequential protocols) or the broadcast query and hub read
    /// (`bqrw`) again up to `n` times in the same cycle (default 0, as the dVRK host
    /// library). Counted in [`RtStats::retries`].
    pub fn set_read_retries(&mut self, n: u8) {
        self.read_retries = n;
    }
    /// The boards' FireWire bus generation last seen in an answer (extra byte 1), if any.
    pub fn bus_generation(&self) -> Option<u8> {
        self.generation
    }
    /// Override the wait between broadcast query and hub read (bridge mode).
    pub fn set_query_wait(&mut self, w: Duration) {
        self.query_wait = w;
    }

    fn broadcast_node(&self) -> u8 {
        match (self.topology, self.broadcast_dest) {
            // sent to one board's address: FireWire's "fake broadcast" (node 0), which that
            // board hands on to the others; node 63 there would reach it alone
            (Topology::EthernetOnly, Dest::Node(_)) => 0,
            (Topology::EthernetOnly, _) => BROADCAST_NODE,
            (Topology::Bridge { .. }, _) => 0,
        }
    }

    /// Read every board per the protocol and decode into [`RtController::states`]. A board
    /// whose read fails keeps `valid == false`; the first error is returned after all boards
    /// were tried.
    ///
    /// # Errors
    /// The first per-board error (timeout, wrong board, stale hub entry, transport).
    pub fn read<T: Transport>(&mut self, port: &mut Port<T>) -> Result<()> {
        for s in &mut self.states {
            s.valid = false;
        }
        let r = match self.protocol {
            RtProtocol::SequentialReadWrite | RtProtocol::SequentialReadBroadcastWrite => {
                self.read_sequential(port)
            }
            RtProtocol::BroadcastQueryReadWrite => self.read_hub(port),
        };
        self.after_read(port);
        r
    }

    /// Pipelined sequential read: every board's block read goes out before the first answer
    /// is awaited; answers decode into their board's state in whatever order they arrive.
    fn read_sequential<T: Transport>(&mut self, port: &mut Port<T>) -> Result<()> {
        let mut first: Option<Error> = None;
        let mut todo: u32 = (1u32 << self.boards.len()) - 1;
        let pipelines = port.transport().pipelines();
        for attempt in 0..=self.read_retries {
            let last = attempt == self.read_retries;
            todo = if pipelines {
                self.read_batch(port, todo, attempt > 0, last, &mut first)
            } else {
                let mut failed = 0;
                for i in 0..self.boards.len() {
                    if todo & (1 << i) != 0 {
                        failed |= self.read_batch(port, 1 << i, attempt > 0, last, &mut first);
                    }
                }
                failed
            };
            if todo == 0 {
                break;
            }
        }
        for s in &self.states {
            if !s.valid {
                self.stats.read_errors += 1;
            }
        }
        first.map_or(Ok(()), Err)
    }

    /// Sends the block reads of the boards in `mask` (bit = index), collects their answers
    /// into the states; returns the mask of boards still without a valid state. On the
    /// `last` attempt their errors are kept in `first`.
    fn read_batch<T: Transport>(
        &mut self,
        port: &mut Port<T>,
        mask: u32,
        retry: bool,
        last: bool,
        first: &mut Option<Error>,
    ) -> u32 {
        self.flights.clear();
        let mut sent: u32 = 0;
        let mut failed: u32 = 0;
        for i in 0..self.boards.len() {
            if mask & (1 << i) == 0 {
                continue;
            }
            if retry {
                self.stats.retries += 1;
            }
            let b = self.boards[i];
            match port.start_read_block(b.node, 0, b.layout.read_len()) {
                Ok(f) => {
                    self.flights.push(f);
                    sent |= 1 << i;
                }
                Err(e) => {
                    failed |= 1 << i;
                    if last {
                        first.get_or_insert(Error::from_transport(b.node, e));
                    }
                }
            }
        }
        // flights[j] belongs to the j-th board set in `sent`
        let (boards, states, stats) = (&self.boards, &mut self.states, &mut self.stats);
        let mut wrong = None;
        let res = port.await_all(&mut self.flights, |j, p| {
            let Some(i) = nth_bit(sent, j) else { return };
            let b = boards[i];
            let pkt = Packet::new_unchecked(p);
            if let Err(e) = states[i].decode(b.layout, pkt.data()) {
                if matches!(e, Error::WrongBoard { .. }) {
                    stats.wrong_board += 1;
                }
                wrong.get_or_insert(e);
            }
        });
        if last {
            if let Err(e) = res {
                first.get_or_insert(Error::from_transport(self.hub_node, e));
            }
            if let Some(e) = wrong {
                first.get_or_insert(e);
            }
        }
        for (j, f) in self.flights.iter().enumerate() {
            let Some(i) = nth_bit(sent, j) else { continue };
            if self.states[i].valid {
                continue;
            }
            failed |= 1 << i;
            if last {
                let node = self.boards[i].node;
                let e = match f.state {
                    FlightState::Dropped { flags } => Error::Dropped { node, flags },
                    FlightState::Failed(rc) => Error::Transport(crate::transport::Error::Rcode(rc)),
                    _ => Error::Timeout { node },
                };
                first.get_or_insert(e);
            }
        }
        failed
    }

    /// Watchdog and bus-generation bookkeeping after a read.
    fn after_read<T: Transport>(&mut self, port: &Port<T>) {
        for (s, seen) in self.states.iter().zip(self.watchdog_seen.iter_mut()) {
            if s.valid {
                let wd = s.watchdog_timeout();
                if wd && !*seen {
                    self.stats.watchdog_events += 1;
                }
                *seen = wd;
            }
        }
        if self.states.iter().any(|s| s.valid) {
            let g = port.last_extra().fw_bus_generation;
            if self.generation.is_some_and(|old| old != g) {
                self.stats.generation_changes += 1;
            }
            self.generation = Some(g);
        }
    }

    /// Broadcast query and hub read, sent again (a new query) up to `read_retries` times while
    /// a board's entry is missing; the boards without a valid entry after the last attempt
    /// count as read errors.
    fn read_hub<T: Transport>(&mut self, port: &mut Port<T>) -> Result<()> {
        let mut r = self.read_hub_once(port);
        for _ in 0..self.read_retries {
            if r.is_ok() {
                break;
            }
            self.stats.retries += 1;
            for s in &mut self.states {
                s.valid = false;
            }
            r = self.read_hub_once(port);
        }
        if r.is_err() {
            self.stats.read_errors += self.states.iter().filter(|s| !s.valid).count() as u64;
        }
        r
    }

    fn read_hub_once<T: Transport>(&mut self, port: &mut Port<T>) -> Result<()> {
        self.sequence = BroadcastQuery::next_sequence(self.sequence);
        let mask = self
            .boards
            .iter()
            .fold(0u16, |m, b| m | (1 << (b.board_id as u16 & 0xF)));
        let q = BroadcastQuery {
            sequence: self.sequence,
            board_mask: mask,
        };
        let bnode = self.broadcast_node();
        let hub = self.hub_node;
        let len = self.hub_len;
        let kind = crate::wire::packet::Kind::QuadWrite {
            offset: regs::BROADCAST_QUERY,
            data: q.to_quadlet(),
        };
        let expect = Expect {
            tcode: Tcode::BlockResponse,
            node: Some(hub),
            len,
        };
        let buf = &mut self.read_buf[..len];
        let res = match self.topology {
            Topology::EthernetOnly => {
                // the hub answers the query itself with the same tl
                let tl = port
                    .send_only(self.broadcast_dest, bnode, kind)
                    .map_err(|e| Error::from_transport(bnode, e))?;
                port.await_response(Dest::Node(hub), tl, expect, |p| {
                    buf.copy_from_slice(&Packet::new_unchecked(p).data()[..len])
                })
            }
            Topology::Bridge { .. } => {
                port.send_only(self.broadcast_dest, bnode, kind)
                    .map_err(|e| Error::from_transport(bnode, e))?;
                if !self.query_wait.is_zero() {
                    std::thread::sleep(self.query_wait);
                }
                port.read_block(hub, HUB_DATA as u64, buf)
            }
        };
        if let Err(e) = res {
            return Err(Error::from_transport(hub, e));
        }
        let format = self.boards[0].layout.format;
        let hb = HubBuffer::new_checked(format, &self.read_buf[..len])?;
        let want_seq = match format {
            RtFormat::Rev8 => self.sequence & 0xFF,
            RtFormat::Rev7 => self.sequence,
        };
        for e in hb.entries() {
            let e = e?;
            let Some(id) = e.board_id() else { continue };
            let Some(i) = self.boards.iter().position(|b| b.board_id == id) else {
                continue;
            };
            if e.header.sequence != want_seq || e.header.seq_mismatch {
                self.stats.stale_hub += 1;
                continue;
            }
            let layout = self.boards[i].layout;
            if let Err(Error::WrongBoard { .. }) = self.states[i].decode(layout, e.block) {
                self.stats.wrong_board += 1;
            }
        }
        match self.states.iter().find(|s| !s.valid) {
            Some(s) => Err(Error::StaleHub { board: s.board_id }),
            None => Ok(()),
        }
    }

    /// Write every board's command per the protocol, then clear the commands (valid and
    /// enable bits are consumed once, as on the host library).
    ///
    /// # Errors
    /// Transport errors.
    pub fn write<T: Transport>(&mut self, port: &mut Port<T>) -> Result<()> {
        let r = match self.protocol {
            RtProtocol::SequentialReadWrite => {
                let mut res = Ok(());
                for i in 0..self.boards.len() {
                    let b = self.boards[i];
                    let repr = self.commands[i].to_repr(b.layout, b.board_id);
                    let r = port
                        .write_block_with(Dest::Node(b.node), b.node, 0, repr.buffer_len(), |d| {
                            let _ = repr.emit(d);
                        })
                        .map_err(|e| Error::from_transport(b.node, e));
                    if res.is_ok() {
                        res = r;
                    }
                }
                res
            }
            _ => {
                let bnode = self.broadcast_node();
                let (boards, commands) = (&self.boards, &self.commands);
                port.write_block_with(
                    self.broadcast_dest,
                    bnode,
                    regs::BROADCAST_WRITE,
                    self.write_len,
                    |d| {
                        let mut at = 0;
                        for (b, c) in boards.iter().zip(commands) {
                            let repr = c.to_repr(b.layout, b.board_id);
                            at += repr.emit(&mut d[at..]).unwrap_or(0);
                        }
                    },
                )
                .map_err(|e| Error::from_transport(bnode, e))
            }
        };
        for c in &mut self.commands {
            c.clear();
        }
        self.stats.cycles += 1;
        r
    }

    /// One full cycle: [`RtController::read`] then [`RtController::write`] (the write happens
    /// even if a read failed, to keep the watchdog fed).
    ///
    /// # Errors
    /// The read error if any, else the write error.
    pub fn cycle<T: Transport>(&mut self, port: &mut Port<T>) -> Result<()> {
        let r = self.read(port);
        let w = self.write(port);
        r.and(w)
    }
}

/// Index of the `j`-th set bit of `mask`.
fn nth_bit(mask: u32, j: usize) -> Option<usize> {
    let mut m = mask;
    for _ in 0..j {
        m &= m.wrapping_sub(1);
    }
    (m != 0).then(|| m.trailing_zeros() as usize)
}

/// Encode all boards' commands into one broadcast buffer (no allocation); returns bytes.
///
/// # Errors
/// [`Error::Wire`] if `out` is too short.
pub fn encode_broadcast(
    boards: &[BoardInfo],
    commands: &[BoardCommand],
    out: &mut [u8],
) -> Result<usize> {
    let mut at = 0;
    for (b, c) in boards.iter().zip(commands) {
        let start = at.min(out.len());
        at += c.to_repr(b.layout, b.board_id).emit(&mut out[start..])?;
    }
    Ok(at)
}

/// Most boards one controller handles.
pub const MAX_CONTROLLER_BOARDS: usize = MAX_BOARDS;
