//! Real-time block layouts: the block read (firmware Rev 7 and Rev 8/9, QLA/DQLA/dRAC), the
//! block write (Rev 7 and Rev 8+, unicast and broadcast concatenation), the broadcast query
//! quadlet and the hub buffer.
//!
//! Block read index (quadlets): 0 timestamp, 1 status, 2 digital inputs, 3 temperature, then
//! ADC ×M, encoder position ×E, period ×E, qtr1 ×E, qtr5 ×E, running ×E and (Rev 8+) motor
//! status ×M. Rev 7 is fixed at M = E = 4 without motor status (28 quadlets).

use super::{need, rd32, wr32, Error, Result};

/// Most motor channels of any board (dRAC).
pub const MAX_MOTORS: usize = 10;
/// Most encoder channels of any board.
pub const MAX_ENCODERS: usize = 10;
/// Largest real-time read block in quadlets (4 + 2·10 + 5·10).
pub const MAX_READ_QUADLETS: usize = 4 + 2 * MAX_MOTORS + 5 * MAX_ENCODERS;
/// Most boards on one port.
pub const MAX_BOARDS: usize = 16;

/// The firmware's real-time format family.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RtFormat {
    /// firmware Rev 7: 28-quadlet read, 5-quadlet write with board id in DAC bits 27:24
    Rev7,
    /// firmware Rev 8 and 9: `4 + 2M + 5E` read, `board_id << 8 | len` write header
    Rev8,
}

impl RtFormat {
    /// Format for firmware revision `rev`.
    ///
    /// # Errors
    /// [`Error::UnsupportedRevision`] for Rev < 7.
    pub const fn for_revision(rev: u32) -> Result<Self> {
        match rev {
            7 => Ok(RtFormat::Rev7),
            r if r >= 8 => Ok(RtFormat::Rev8),
            rev => Err(Error::UnsupportedRevision { rev }),
        }
    }
}

/// Layout of one board's real-time blocks.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub struct RtLayout {
    /// format family
    pub format: RtFormat,
    /// motor channels M
    pub motors: u8,
    /// encoder channels E
    pub encoders: u8,
}

impl RtLayout {
    /// QLA (4 axes), Rev 8/9.
    pub const QLA: RtLayout = RtLayout {
        format: RtFormat::Rev8,
        motors: 4,
        encoders: 4,
    };
    /// DQLA (8 axes), Rev 8/9.
    pub const DQLA: RtLayout = RtLayout {
        format: RtFormat::Rev8,
        motors: 8,
        encoders: 8,
    };
    /// QLA, Rev 7.
    pub const QLA_REV7: RtLayout = RtLayout {
        format: RtFormat::Rev7,
        motors: 4,
        encoders: 4,
    };

    /// A validated layout.
    ///
    /// # Errors
    /// [`Error::OutOfRange`] if M or E exceeds 10 (or is not 4 for Rev 7).
    pub const fn new(format: RtFormat, motors: u8, encoders: u8) -> Result<Self> {
        if motors as usize > MAX_MOTORS || motors == 0 {
            return Err(Error::OutOfRange {
                field: "motors",
                value: motors as u32,
            });
        }
        if encoders as usize > MAX_ENCODERS {
            return Err(Error::OutOfRange {
                field: "encoders",
                value: encoders as u32,
            });
        }
        if matches!(format, RtFormat::Rev7) && (motors != 4 || encoders != 4) {
            return Err(Error::OutOfRange {
                field: "motors",
                value: motors as u32,
            });
        }
        Ok(Self {
            format,
            motors,
            encoders,
        })
    }

    /// Quadlets of the block read.
    pub const fn read_quadlets(&self) -> usize {
        match self.format {
            RtFormat::Rev7 => 28,
            RtFormat::Rev8 => 4 + 2 * self.motors as usize + 5 * self.encoders as usize,
        }
    }
    /// Bytes of the block read.
    pub const fn read_len(&self) -> usize {
        4 * self.read_quadlets()
    }
    /// Quadlets of one board's block write (Rev 7: 5; Rev 8+: M + 2).
    pub const fn write_quadlets(&self) -> usize {
        match self.format {
            RtFormat::Rev7 => 5,
            RtFormat::Rev8 => self.motors as usize + 2,
        }
    }
    /// Bytes of one board's block write.
    pub const fn write_len(&self) -> usize {
        4 * self.write_quadlets()
    }
    const fn m(&self) -> usize {
        self.motors as usize
    }
    const fn e(&self) -> usize {
        self.encoders as usize
    }
    const fn adc_at(&self) -> usize {
        4
    }
    const fn enc_at(&self) -> usize {
        4 + self.m()
    }
    const fn period_at(&self) -> usize {
        self.enc_at() + self.e()
    }
    const fn qtr1_at(&self) -> usize {
        self.period_at() + self.e()
    }
    const fn qtr5_at(&self) -> usize {
        self.qtr1_at() + self.e()
    }
    const fn run_at(&self) -> usize {
        self.qtr5_at() + self.e()
    }
    const fn mstat_at(&self) -> usize {
        self.run_at() + self.e()
    }
}

/// A checked view of one real-time block read.
#[derive(Debug, Clone, Copy)]
pub struct RtRead<T: AsRef<[u8]>> {
    buffer: T,
    layout: RtLayout,
}

impl<T: AsRef<[u8]>> RtRead<T> {
    /// Wrap and check the length against `layout`.
    ///
    /// # Errors
    /// [`Error::Truncated`] if the buffer is shorter than the layout's block.
    pub fn new_checked(buffer: T, layout: RtLayout) -> Result<Self> {
        need(buffer.as_ref().len(), layout.read_len())?;
        Ok(Self { buffer, layout })
    }
    /// The layout.
    pub fn layout(&self) -> RtLayout {
        self.layout
    }
    fn q(&self, i: usize) -> u32 {
        rd32(self.buffer.as_ref(), 4 * i)
    }
    /// Quadlet 0: sysclk ticks since the previous real-time read, minus 1.
    pub fn timestamp(&self) -> u32 {
        self.q(0)
    }
    /// Quadlet 1: status register.
    pub fn status(&self) -> u32 {
        self.q(1)
    }
    /// Quadlet 2: digital inputs.
    pub fn digital_inputs(&self) -> u32 {
        self.q(2)
    }
    /// Quadlet 3: temperature.
    pub fn temperature(&self) -> u32 {
        self.q(3)
    }
    fn ch(&self, at: usize, n: usize, i: usize) -> Option<u32> {
        (i < n).then(|| self.q(at + i))
    }
    /// ADC quadlet of motor `i` (None if out of range).
    pub fn adc(&self, i: usize) -> Option<u32> {
        self.ch(self.layout.adc_at(), self.layout.m(), i)
    }
    /// Encoder position quadlet of encoder `i`.
    pub fn enc_position(&self, i: usize) -> Option<u32> {
        self.ch(self.layout.enc_at(), self.layout.e(), i)
    }
    /// Encoder period quadlet of encoder `i`.
    pub fn enc_period(&self, i: usize) -> Option<u32> {
        self.ch(self.layout.period_at(), self.layout.e(), i)
    }
    /// Latest quarter-cycle period of encoder `i`.
    pub fn enc_qtr1(&self, i: usize) -> Option<u32> {
        self.ch(self.layout.qtr1_at(), self.layout.e(), i)
    }
    /// Quarter-cycle period 5 edges ago of encoder `i`.
    pub fn enc_qtr5(&self, i: usize) -> Option<u32> {
        self.ch(self.layout.qtr5_at(), self.layout.e(), i)
    }
    /// Running counter of encoder `i`.
    pub fn enc_running(&self, i: usize) -> Option<u32> {
        self.ch(self.layout.run_at(), self.layout.e(), i)
    }
    /// Motor status of motor `i` (Rev 8+ only).
    pub fn motor_status(&self, i: usize) -> Option<u32> {
        match self.layout.format {
            RtFormat::Rev7 => None,
            RtFormat::Rev8 => self.ch(self.layout.mstat_at(), self.layout.m(), i),
        }
    }
}

/// Parsed real-time block read (raw quadlets; unused channel slots are zero).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RtReadRepr {
    /// the layout it was parsed with / is emitted in
    pub layout: RtLayout,
    /// ticks since previous read − 1
    pub timestamp: u32,
    /// status register
    pub status: u32,
    /// digital inputs
    pub digital_inputs: u32,
    /// temperature
    pub temperature: u32,
    /// ADC quadlets (31:16 pot, 15:0 current)
    pub adc: [u32; MAX_MOTORS],
    /// encoder position quadlets
    pub enc_position: [u32; MAX_ENCODERS],
    /// encoder period quadlets
    pub enc_period: [u32; MAX_ENCODERS],
    /// latest quarter-cycle periods
    pub enc_qtr1: [u32; MAX_ENCODERS],
    /// quarter-cycle periods 5 edges ago
    pub enc_qtr5: [u32; MAX_ENCODERS],
    /// running counters
    pub enc_running: [u32; MAX_ENCODERS],
    /// motor status (Rev 8+; zero for Rev 7)
    pub motor_status: [u32; MAX_MOTORS],
}

impl RtReadRepr {
    /// All-zero block of `layout`.
    pub const fn zeroed(layout: RtLayout) -> Self {
        Self {
            layout,
            timestamp: 0,
            status: 0,
            digital_inputs: 0,
            temperature: 0,
            adc: [0; MAX_MOTORS],
            enc_position: [0; MAX_ENCODERS],
            enc_period: [0; MAX_ENCODERS],
            enc_qtr1: [0; MAX_ENCODERS],
            enc_qtr5: [0; MAX_ENCODERS],
            enc_running: [0; MAX_ENCODERS],
            motor_status: [0; MAX_MOTORS],
        }
    }

    /// Parse a checked view.
    pub fn parse<T: AsRef<[u8]>>(v: &RtRead<T>) -> Self {
        let l = v.layout;
        let mut r = Self::zeroed(l);
        r.parse_into(v);
        r
    }

    /// Parse a checked view into `self` (in place, for the control loop).
    ///
    /// Performance: one pass over the block's quadlets (no per-channel range checks); the
    /// channel slots beyond the layout's M and E are zeroed.
    pub fn parse_into<T: AsRef<[u8]>>(&mut self, v: &RtRead<T>) {
        let l = v.layout;
        let (m, e) = (l.m(), l.e());
        // `new_checked` guaranteed `read_len()` bytes; the `get` keeps this panic-free anyway.
        let Some(b) = v.buffer.as_ref().get(..l.read_len()) else {
            *self = Self::zeroed(l);
            return;
        };
        let mut q = b
            .chunks_exact(4)
            .map(|c| u32::from_be_bytes([c[0], c[1], c[2], c[3]]));
        let mut next = || q.next().unwrap_or(0);
        self.layout = l;
        self.timestamp = next();
        self.status = next();
        self.digital_inputs = next();
        self.temperature = next();
        fn fill(dst: &mut [u32], n: usize, next: &mut impl FnMut() -> u32) {
            let (used, rest) = dst.split_at_mut(n.min(dst.len()));
            used.iter_mut().for_each(|d| *d = next());
            rest.fill(0);
        }
        fill(&mut self.adc, m, &mut next);
        fill(&mut self.enc_position, e, &mut next);
        fill(&mut self.enc_period, e, &mut next);
        fill(&mut self.enc_qtr1, e, &mut next);
        fill(&mut self.enc_qtr5, e, &mut next);
        fill(&mut self.enc_running, e, &mut next);
        match l.format {
            RtFormat::Rev7 => self.motor_status = [0; MAX_MOTORS],
            RtFormat::Rev8 => fill(&mut self.motor_status, m, &mut next),
        }
    }

    /// Parse bytes with a layout.
    ///
    /// # Errors
    /// [`Error::Truncated`] if `b` is too short.
    pub fn parse_bytes(b: &[u8], layout: RtLayout) -> Result<Self> {
        Ok(Self::parse(&RtRead::new_checked(b, layout)?))
    }

    /// Bytes [`RtReadRepr::emit`] writes.
    pub const fn buffer_len(&self) -> usize {
        self.layout.read_len()
    }

    /// Write the block into the front of `buf` (board side); returns the bytes written.
    ///
    /// # Errors
    /// [`Error::Truncated`] if `buf` is too short.
    pub fn emit(&self, buf: &mut [u8]) -> Result<usize> {
        let l = self.layout;
        let n = l.read_len();
        need(buf.len(), n)?;
        wr32(buf, 0, self.timestamp);
        wr32(buf, 4, self.status);
        wr32(buf, 8, self.digital_inputs);
        wr32(buf, 12, self.temperature);
        for i in 0..l.m() {
            wr32(buf, 4 * (l.adc_at() + i), self.adc[i]);
            if l.format == RtFormat::Rev8 {
                wr32(buf, 4 * (l.mstat_at() + i), self.motor_status[i]);
            }
        }
        for i in 0..l.e() {
            wr32(buf, 4 * (l.enc_at() + i), self.enc_position[i]);
            wr32(buf, 4 * (l.period_at() + i), self.enc_period[i]);
            wr32(buf, 4 * (l.qtr1_at() + i), self.enc_qtr1[i]);
            wr32(buf, 4 * (l.qtr5_at() + i), self.enc_qtr5[i]);
            wr32(buf, 4 * (l.run_at() + i), self.enc_running[i]);
        }
        Ok(n)
    }
}

/// One board's real-time write command.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct RtWriteRepr {
    /// format and channel count
    pub layout: RtLayout,
    /// board id (Rev 8+: in the header; Rev 7: bits 27:24 of the DAC quadlets, set on emit)
    pub board_id: u8,
    /// DAC/motor-command quadlets (see [`super::regs::dac`]); quadlets without the valid bit
    /// are ignored by the board
    pub dac: [u32; MAX_MOTORS],
    /// control quadlet: a masked status-register write (only bits 19:0 act); 0 = no-op
    pub control: u32,
}

impl RtWriteRepr {
    /// A write with no valid setpoint and no control action (a pure watchdog refresh).
    pub const fn idle(layout: RtLayout, board_id: u8) -> Self {
        Self {
            layout,
            board_id,
            dac: [0; MAX_MOTORS],
            control: 0,
        }
    }

    /// Bytes [`RtWriteRepr::emit`] writes.
    pub const fn buffer_len(&self) -> usize {
        self.layout.write_len()
    }

    /// Write this board's block into the front of `buf`; returns the bytes written.
    ///
    /// Rev 7 tags every DAC quadlet with the board id in bits 27:24 (as the firmware filters on
    /// them in broadcast).
    ///
    /// # Errors
    /// [`Error::Truncated`] if `buf` is too short; [`Error::OutOfRange`] if board id > 15.
    pub fn emit(&self, buf: &mut [u8]) -> Result<usize> {
        if self.board_id > 15 {
            return Err(Error::OutOfRange {
                field: "board_id",
                value: self.board_id as u32,
            });
        }
        let l = self.layout;
        let n = l.write_len();
        need(buf.len(), n)?;
        match l.format {
            RtFormat::Rev7 => {
                for i in 0..4 {
                    let q = (self.dac[i] & !0x0F00_0000) | ((self.board_id as u32) << 24);
                    wr32(buf, 4 * i, q);
                }
                wr32(buf, 16, self.control);
            }
            RtFormat::Rev8 => {
                wr32(
                    buf,
                    0,
                    ((self.board_id as u32) << 8) | l.write_quadlets() as u32,
                );
                for i in 0..l.m() {
                    wr32(buf, 4 * (1 + i), self.dac[i]);
                }
                wr32(buf, 4 * (1 + l.m()), self.control);
            }
        }
        Ok(n)
    }

    /// Parse one board's block from the front of `buf` (board side). For Rev 8+ the header's
    /// length gives the motor count; for Rev 7 it is 4 and the id comes from DAC quadlet 0.
    ///
    /// # Errors
    /// [`Error::Truncated`]; [`Error::BadLength`] for a Rev 8 header length outside 3..=12.
    pub fn parse(format: RtFormat, buf: &[u8]) -> Result<Self> {
        match format {
            RtFormat::Rev7 => {
                need(buf.len(), 20)?;
                let mut dac = [0; MAX_MOTORS];
                for (i, d) in dac.iter_mut().take(4).enumerate() {
                    *d = rd32(buf, 4 * i);
                }
                Ok(Self {
                    layout: RtLayout::QLA_REV7,
                    board_id: ((dac[0] >> 24) & 0xF) as u8,
                    dac,
                    control: rd32(buf, 16),
                })
            }
            RtFormat::Rev8 => {
                need(buf.len(), 4)?;
                let h = rd32(buf, 0);
                let len = (h & 0xFF) as usize;
                if !(3..=MAX_MOTORS + 2).contains(&len) {
                    return Err(Error::BadLength { len, expected: 0 });
                }
                need(buf.len(), 4 * len)?;
                let m = len - 2;
                let mut dac = [0; MAX_MOTORS];
                for (i, d) in dac.iter_mut().take(m).enumerate() {
                    *d = rd32(buf, 4 * (1 + i));
                }
                Ok(Self {
                    layout: RtLayout {
                        format,
                        motors: m as u8,
                        encoders: m as u8,
                    },
                    board_id: ((h >> 8) & 0xFF) as u8,
                    dac,
                    control: rd32(buf, 4 * (1 + m)),
                })
            }
        }
    }
}

/// Iterator over the per-board blocks of a (broadcast) real-time write buffer: for Rev 8+ it
/// walks the `board_id << 8 | len` headers, for Rev 7 it steps 5-quadlet groups. Yields an
/// error once and stops if the buffer is malformed.
#[derive(Debug, Clone)]
pub struct RtWriteBlocks<'a> {
    format: RtFormat,
    buf: &'a [u8],
    done: bool,
}

impl<'a> RtWriteBlocks<'a> {
    /// Iterate the blocks of `buf`.
    pub const fn new(format: RtFormat, buf: &'a [u8]) -> Self {
        Self {
            format,
            buf,
            done: false,
        }
    }

    /// The block for `board_id`, if present (what a board does with a broadcast write).
    ///
    /// # Errors
    /// The first framing error met before the block is found.
    pub fn find(format: RtFormat, buf: &'a [u8], board_id: u8) -> Result<Option<RtWriteRepr>> {
        for b in Self::new(format, buf) {
            let b = b?;
            if b.board_id == board_id {
                return Ok(Some(b));
            }
        }
        Ok(None)
    }
}

impl Iterator for RtWriteBlocks<'_> {
    type Item = Result<RtWriteRepr>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.done || self.buf.is_empty() {
            return None;
        }
        match RtWriteRepr::parse(self.format, self.buf) {
            Ok(r) => {
                let n = r.layout.write_len();
                self.buf = &self.buf[n.min(self.buf.len())..];
                Some(Ok(r))
            }
            Err(e) => {
                self.done = true;
                Some(Err(e))
            }
        }
    }
}

/// Broadcast-read query quadlet: `seq << 16 | board_mask`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct BroadcastQuery {
    /// 16-bit sequence (the host wraps 65535 → 1)
    pub sequence: u16,
    /// bit b = board b participates
    pub board_mask: u16,
}

impl BroadcastQuery {
    /// Encode.
    pub const fn to_quadlet(self) -> u32 {
        ((self.sequence as u32) << 16) | self.board_mask as u32
    }
    /// Decode.
    pub const fn from_quadlet(q: u32) -> Self {
        Self {
            sequence: (q >> 16) as u16,
            board_mask: q as u16,
        }
    }
    /// Next sequence number (wraps 65535 → 1, never 0).
    pub const fn next_sequence(seq: u16) -> u16 {
        if seq == u16::MAX {
            1
        } else {
            seq + 1
        }
    }
}

/// Header quadlet of one board's entry in the hub buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HubHeader {
    /// Rev 8+: entry size in quadlets including this header (Rev 7: always 29)
    pub size_quadlets: u8,
    /// sequence received with the query (Rev 8+: low byte; Rev 7: all 16 bits)
    pub sequence: u16,
    /// Rev 8+: sequence mismatch flag
    pub seq_mismatch: bool,
    /// update time since the query, ticks (15 bits Rev 9; Rev 7: 16 bits)
    pub update_time: u16,
}

impl HubHeader {
    /// Decode a header quadlet.
    pub const fn from_quadlet(format: RtFormat, q: u32) -> Self {
        match format {
            RtFormat::Rev7 => Self {
                size_quadlets: 29,
                sequence: (q >> 16) as u16,
                seq_mismatch: false,
                update_time: q as u16,
            },
            RtFormat::Rev8 => Self {
                size_quadlets: (q >> 24) as u8,
                sequence: ((q >> 16) & 0xFF) as u16,
                seq_mismatch: q & 0x8000 != 0,
                update_time: (q & 0x7FFF) as u16,
            },
        }
    }
    /// Encode as a header quadlet.
    pub const fn to_quadlet(self, format: RtFormat) -> u32 {
        match format {
            RtFormat::Rev7 => ((self.sequence as u32) << 16) | self.update_time as u32,
            RtFormat::Rev8 => {
                ((self.size_quadlets as u32) << 24)
                    | (((self.sequence & 0xFF) as u32) << 16)
                    | if self.seq_mismatch { 0x8000 } else { 0 }
                    | (self.update_time & 0x7FFF) as u32
            }
        }
    }
}

/// One board's entry of the hub buffer.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct HubEntry<'a> {
    /// the header
    pub header: HubHeader,
    /// the board's real-time read block (header excluded)
    pub block: &'a [u8],
}

impl HubEntry<'_> {
    /// Board id from the block's status quadlet (bits 27:24), if the block has one.
    pub fn board_id(&self) -> Option<u8> {
        (self.block.len() >= 8).then(|| super::regs::status::board_id(rd32(self.block, 4)))
    }
}

/// A view of the hub buffer (Rev 7 and Rev 8/9): entries, then one timing quadlet.
#[derive(Debug, Clone, Copy)]
pub struct HubBuffer<'a> {
    format: RtFormat,
    entries: &'a [u8],
    trailer: u32,
}

impl<'a> HubBuffer<'a> {
    /// Wrap a hub read. The last quadlet is the timing trailer.
    ///
    /// # Errors
    /// [`Error::Truncated`] if shorter than one quadlet; [`Error::BadLength`] if not a
    /// multiple of 4.
    pub fn new_checked(format: RtFormat, buf: &'a [u8]) -> Result<Self> {
        need(buf.len(), 4)?;
        if !buf.len().is_multiple_of(4) {
            return Err(Error::BadLength {
                len: buf.len(),
                expected: 0,
            });
        }
        let at = buf.len() - 4;
        Ok(Self {
            format,
            entries: &buf[..at],
            trailer: rd32(buf, at),
        })
    }
    /// Trailer: (time the host started reading the hub, time now), ticks.
    pub fn timing(&self) -> (u16, u16) {
        ((self.trailer >> 16) as u16, self.trailer as u16)
    }
    /// Iterate the entries.
    pub fn entries(&self) -> HubEntries<'a> {
        HubEntries {
            format: self.format,
            buf: self.entries,
            done: false,
        }
    }
    /// Bytes of a Rev 8+ hub read for boards with the given block sizes in quadlets:
    /// Σ(N_b + 1) + 1 quadlets.
    pub fn len_for(block_quadlets: impl IntoIterator<Item = usize>) -> usize {
        4 * (block_quadlets.into_iter().map(|n| n + 1).sum::<usize>() + 1)
    }
}

/// Iterator over hub entries; stops with one error on malformed sizes.
#[derive(Debug, Clone)]
pub struct HubEntries<'a> {
    format: RtFormat,
    buf: &'a [u8],
    done: bool,
}

impl<'a> Iterator for HubEntries<'a> {
    type Item = Result<HubEntry<'a>>;
    fn next(&mut self) -> Option<Self::Item> {
        if self.done || self.buf.len() < 4 {
            return None;
        }
        let h = HubHeader::from_quadlet(self.format, rd32(self.buf, 0));
        let size = h.size_quadlets as usize;
        if size < 2 {
            self.done = true;
            return Some(Err(Error::BadLength {
                len: size,
                expected: 0,
            }));
        }
        if self.buf.len() < 4 * size {
            self.done = true;
            return Some(Err(Error::Truncated {
                need: 4 * size,
                have: self.buf.len(),
            }));
        }
        let block = &self.buf[4..4 * size];
        self.buf = &self.buf[4 * size..];
        Some(Ok(HubEntry { header: h, block }))
    }
}

/// Write one Rev 8+ (or Rev 7) hub entry (header + block) at the front of `buf` (board side);
/// returns bytes written.
///
/// # Errors
/// [`Error::Truncated`] if `buf` is too short; [`Error::OutOfRange`] if the block exceeds 254
/// quadlets.
pub fn emit_hub_entry(
    format: RtFormat,
    buf: &mut [u8],
    sequence: u16,
    seq_mismatch: bool,
    update_time: u16,
    block: &[u8],
) -> Result<usize> {
    let nq = block.len().div_ceil(4);
    if nq + 1 > 255 {
        return Err(Error::OutOfRange {
            field: "hub block quadlets",
            value: nq as u32,
        });
    }
    let n = 4 * (nq + 1);
    need(buf.len(), n)?;
    let h = HubHeader {
        size_quadlets: (nq + 1) as u8,
        sequence,
        seq_mismatch,
        update_time,
    };
    wr32(buf, 0, h.to_quadlet(format));
    buf[4..4 + block.len()].copy_from_slice(block);
    buf[4 + block.len()..n].fill(0);
    Ok(n)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::regs::dac;

    #[test]
    fn layout_sizes() {
        assert_eq!(RtLayout::QLA.read_quadlets(), 32);
        assert_eq!(RtLayout::DQLA.read_quadlets(), 60);
        assert_eq!(
            RtLayout::new(RtFormat::Rev8, 10, 7)
                .unwrap()
                .read_quadlets(),
            59
        );
        assert_eq!(RtLayout::QLA_REV7.read_quadlets(), 28);
        assert_eq!(RtLayout::QLA.write_quadlets(), 6);
        assert_eq!(RtLayout::DQLA.write_quadlets(), 10);
        assert_eq!(RtLayout::QLA_REV7.write_quadlets(), 5);
        assert!(RtFormat::for_revision(6).is_err());
        assert_eq!(RtFormat::for_revision(9).unwrap(), RtFormat::Rev8);
    }

    #[test]
    fn read_indexing_rev8_qla() {
        let mut b = [0u8; 128];
        for i in 0..32 {
            wr32(&mut b, 4 * i, i as u32);
        }
        let v = RtRead::new_checked(&b[..], RtLayout::QLA).unwrap();
        assert_eq!(v.adc(0), Some(4));
        assert_eq!(v.enc_position(0), Some(8));
        assert_eq!(v.enc_period(3), Some(15));
        assert_eq!(v.enc_running(3), Some(27));
        assert_eq!(v.motor_status(0), Some(28));
        assert_eq!(v.motor_status(3), Some(31));
        assert_eq!(v.adc(4), None);
        let r = RtReadRepr::parse(&v);
        let mut out = [0u8; 128];
        r.emit(&mut out).unwrap();
        assert_eq!(out, b);
    }

    #[test]
    fn read_rev7_has_no_motor_status() {
        let b = [0u8; 112];
        let v = RtRead::new_checked(&b[..], RtLayout::QLA_REV7).unwrap();
        assert_eq!(v.motor_status(0), None);
        assert!(RtRead::new_checked(&b[..100], RtLayout::QLA_REV7).is_err());
    }

    #[test]
    fn broadcast_write_walk() {
        let mut buf = [0u8; 64];
        let a = RtWriteRepr {
            layout: RtLayout::QLA,
            board_id: 2,
            dac: [
                dac::command(0x9000, 0, Some(true)),
                0,
                0,
                0,
                0,
                0,
                0,
                0,
                0,
                0,
            ],
            control: 0,
        };
        let mut b = RtWriteRepr::idle(RtLayout::DQLA, 5);
        b.dac[7] = dac::command(0x7000, 0, None);
        let n1 = a.emit(&mut buf).unwrap();
        let n2 = b.emit(&mut buf[n1..]).unwrap();
        assert_eq!(n1 + n2, 64);
        assert_eq!(&buf[..4], &[0, 0, 2, 6]);
        let blocks: Vec<_> = RtWriteBlocks::new(RtFormat::Rev8, &buf[..n1 + n2])
            .collect::<Result<_>>()
            .unwrap();
        assert_eq!(blocks, vec![a, b]);
        assert_eq!(
            RtWriteBlocks::find(RtFormat::Rev8, &buf, 5).unwrap(),
            Some(b)
        );
    }

    #[test]
    fn rev7_write_tags_board_id() {
        let mut r = RtWriteRepr::idle(RtLayout::QLA_REV7, 3);
        r.dac[0] = dac::command_rev7(0x8100, 3);
        let mut buf = [0u8; 20];
        r.emit(&mut buf).unwrap();
        let p = RtWriteRepr::parse(RtFormat::Rev7, &buf).unwrap();
        assert_eq!(p.board_id, 3);
        assert_eq!(dac::setpoint(p.dac[0]), 0x8100);
        assert_eq!(dac::mode_or_board(p.dac[1]), 3);
    }

    #[test]
    fn hub_roundtrip() {
        let block = [0xAAu8; 128];
        let mut buf = [0u8; 4 * 67];
        let mut at = 0;
        at += emit_hub_entry(RtFormat::Rev8, &mut buf[at..], 0x1234, false, 77, &block).unwrap();
        at += emit_hub_entry(RtFormat::Rev8, &mut buf[at..], 0x1234, true, 99, &block).unwrap();
        wr32(&mut buf, at, 0x0010_0020);
        assert_eq!(at + 4, HubBuffer::len_for([32, 32]));
        let h = HubBuffer::new_checked(RtFormat::Rev8, &buf[..at + 4]).unwrap();
        let e: Vec<_> = h.entries().collect::<Result<_>>().unwrap();
        assert_eq!(e.len(), 2);
        assert_eq!(e[0].header.size_quadlets, 33);
        assert_eq!(e[0].header.sequence, 0x34);
        assert_eq!(e[1].header.update_time, 99);
        assert!(e[1].header.seq_mismatch);
        assert_eq!(h.timing(), (0x10, 0x20));
    }

    #[test]
    fn query_sequence_wraps_to_one() {
        assert_eq!(BroadcastQuery::next_sequence(65535), 1);
        let q = BroadcastQuery {
            sequence: 7,
            board_mask: 0b1010,
        };
        assert_eq!(q.to_quadlet(), 0x0007_000A);
        assert_eq!(BroadcastQuery::from_quadlet(0x0007_000A), q);
    }
}
