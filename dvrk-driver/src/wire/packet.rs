//! IEEE-1394 asynchronous packets as the FPGA1394 boards use them (requests and responses).
//!
//! Layout (quadlets, big-endian):
//!
//! | q | requests | responses |
//! |---|---|---|
//! | 0 | dest_id(16) · tl(6) · rt(2) · tcode(4) · pri(4) | same (dest = requester) |
//! | 1 | src_id(16) · offset\[47:32\] | src_id(16) · rcode(4) · 0(12) |
//! | 2 | offset\[31:0\] | 0 |
//! | 3 | qwrite data / block data_length(16)·ext_tcode(16) / qread: header CRC | qresp data / bresp data_length·0 |
//! | 4 | header CRC (not qread) | header CRC |
//! | 5.. | bwrite: data quadlets, data CRC | bresp: data quadlets, data CRC |
//!
//! [`Packet`] is the checked view; [`Repr`] the parsed value. A board parses requests and emits
//! responses with the same types a host uses to emit requests and parse responses.

use super::crc::crc32_bzip2;
use super::{need, rd16, rd32, wr16, wr32, CrcMode, Error, Result};

/// Local bus id (all ten bits set): full node ids are `0xFFC0 | node`.
pub const LOCAL_BUS: u16 = 0x3FF;
/// Node number 63: broadcast (and "the hub" for reads over Ethernet).
pub const BROADCAST_NODE: u8 = 0x3F;
/// Full 1394 id of the broadcast node on the local bus (0xFFFF).
pub const BROADCAST_ID: u16 = 0xFFFF;
/// Source id the host library uses over Ethernet.
pub const HOST_ETH_ID: u16 = 0xFFD0;
/// Maximum block data of a 1394 packet the boards accept (2048 − 24).
pub const MAX_BLOCK_DATA: usize = 2024;
/// Largest total packet: 20-byte header + data + 4-byte data CRC.
pub const MAX_PACKET_LEN: usize = 20 + MAX_BLOCK_DATA + 4;

/// Full 1394 id for `node` on the local bus (`0xFFC0 | node`).
pub const fn node_id(node: u8) -> u16 {
    (LOCAL_BUS << 6) | (node as u16 & 0x3F)
}

/// Node number (6 low bits) of a full 1394 id.
pub const fn node_of(id: u16) -> u8 {
    (id & 0x3F) as u8
}

/// Bus number (10 high bits) of a full 1394 id.
pub const fn bus_of(id: u16) -> u16 {
    id >> 6
}

/// Transaction code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Tcode {
    /// 0: quadlet write request
    QuadWrite,
    /// 1: block write request
    BlockWrite,
    /// 2: write response (the FPGA never sends it)
    WriteResponse,
    /// 4: quadlet read request
    QuadRead,
    /// 5: block read request
    BlockRead,
    /// 6: quadlet read response
    QuadResponse,
    /// 7: block read response
    BlockResponse,
    /// 8: cycle start
    CycleStart,
    /// any other value
    Unknown(u8),
}

impl From<u8> for Tcode {
    fn from(v: u8) -> Self {
        match v & 0xF {
            0 => Tcode::QuadWrite,
            1 => Tcode::BlockWrite,
            2 => Tcode::WriteResponse,
            4 => Tcode::QuadRead,
            5 => Tcode::BlockRead,
            6 => Tcode::QuadResponse,
            7 => Tcode::BlockResponse,
            8 => Tcode::CycleStart,
            n => Tcode::Unknown(n),
        }
    }
}

impl From<Tcode> for u8 {
    fn from(t: Tcode) -> u8 {
        match t {
            Tcode::QuadWrite => 0,
            Tcode::BlockWrite => 1,
            Tcode::WriteResponse => 2,
            Tcode::QuadRead => 4,
            Tcode::BlockRead => 5,
            Tcode::QuadResponse => 6,
            Tcode::BlockResponse => 7,
            Tcode::CycleStart => 8,
            Tcode::Unknown(n) => n & 0xF,
        }
    }
}

impl Tcode {
    /// Bytes of header quadlets covered by the header CRC (12 for qread and write response,
    /// 16 otherwise; 12 for unknown codes).
    pub const fn header_len(self) -> usize {
        match self {
            Tcode::QuadRead | Tcode::WriteResponse | Tcode::Unknown(_) => 12,
            _ => 16,
        }
    }

    /// Whether packets with this code carry a data block (length in quadlet 3).
    pub const fn has_block(self) -> bool {
        matches!(self, Tcode::BlockWrite | Tcode::BlockResponse)
    }

    /// Whether this is a response code.
    pub const fn is_response(self) -> bool {
        matches!(
            self,
            Tcode::WriteResponse | Tcode::QuadResponse | Tcode::BlockResponse
        )
    }
}

/// Response code.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Rcode {
    /// 0: complete
    Complete,
    /// 4: conflict error
    ConflictError,
    /// 5: data error
    DataError,
    /// 6: type error
    TypeError,
    /// 7: address error
    AddressError,
    /// any other value
    Unknown(u8),
}

impl From<u8> for Rcode {
    fn from(v: u8) -> Self {
        match v & 0xF {
            0 => Rcode::Complete,
            4 => Rcode::ConflictError,
            5 => Rcode::DataError,
            6 => Rcode::TypeError,
            7 => Rcode::AddressError,
            n => Rcode::Unknown(n),
        }
    }
}

impl From<Rcode> for u8 {
    fn from(r: Rcode) -> u8 {
        match r {
            Rcode::Complete => 0,
            Rcode::ConflictError => 4,
            Rcode::DataError => 5,
            Rcode::TypeError => 6,
            Rcode::AddressError => 7,
            Rcode::Unknown(n) => n & 0xF,
        }
    }
}

const fn pad4(n: usize) -> usize {
    (n + 3) & !3
}

/// A checked view of one 1394 asynchronous packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Packet<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> Packet<T> {
    /// Wrap without checking; accessors may panic until [`Packet::check_len`] succeeds.
    pub const fn new_unchecked(buffer: T) -> Self {
        Self { buffer }
    }

    /// Wrap and check that the buffer holds the whole packet its tcode and length announce.
    ///
    /// # Errors
    /// [`Error::Truncated`] if the buffer is too short for the header, the data block or the
    /// CRCs; [`Error::BadLength`] if a block length exceeds [`MAX_BLOCK_DATA`].
    pub fn new_checked(buffer: T) -> Result<Self> {
        let p = Self::new_unchecked(buffer);
        p.check_len()?;
        Ok(p)
    }

    /// Check the buffer length against the packet's announced size (see [`Packet::new_checked`]).
    ///
    /// # Errors
    /// As [`Packet::new_checked`].
    pub fn check_len(&self) -> Result<()> {
        let b = self.buffer.as_ref();
        need(b.len(), 12)?;
        let tc = Tcode::from(b[3] >> 4);
        need(b.len(), tc.header_len() + 4)?;
        if tc.has_block() {
            let len = rd16(b, 12) as usize;
            if len > MAX_BLOCK_DATA {
                return Err(Error::BadLength {
                    len,
                    expected: MAX_BLOCK_DATA,
                });
            }
            need(b.len(), 20 + pad4(len) + 4)?;
        }
        Ok(())
    }

    /// The underlying buffer.
    pub fn into_inner(self) -> T {
        self.buffer
    }

    fn b(&self) -> &[u8] {
        self.buffer.as_ref()
    }

    /// Destination id (bus·node).
    pub fn dest_id(&self) -> u16 {
        rd16(self.b(), 0)
    }
    /// Transaction label (6 bits).
    pub fn tl(&self) -> u8 {
        self.b()[2] >> 2
    }
    /// Retry code (2 bits).
    pub fn retry(&self) -> u8 {
        self.b()[2] & 3
    }
    /// Transaction code.
    pub fn tcode(&self) -> Tcode {
        Tcode::from(self.b()[3] >> 4)
    }
    /// Priority (4 bits).
    pub fn priority(&self) -> u8 {
        self.b()[3] & 0xF
    }
    /// Source id.
    pub fn src_id(&self) -> u16 {
        rd16(self.b(), 4)
    }
    /// 48-bit destination offset (requests).
    pub fn offset(&self) -> u64 {
        ((rd16(self.b(), 6) as u64) << 32) | rd32(self.b(), 8) as u64
    }
    /// Response code (responses).
    pub fn rcode(&self) -> Rcode {
        Rcode::from(self.b()[6] >> 4)
    }
    /// Quadlet 3 (quadlet data of qwrite/qresp; header CRC of qread).
    pub fn quadlet3(&self) -> u32 {
        rd32(self.b(), 12)
    }
    /// Block data length in bytes (bread/bwrite/bresp: high half of quadlet 3).
    pub fn data_length(&self) -> u16 {
        rd16(self.b(), 12)
    }
    /// Extended tcode (low half of quadlet 3 of block packets).
    pub fn ext_tcode(&self) -> u16 {
        rd16(self.b(), 14)
    }
    /// The header CRC field.
    pub fn header_crc(&self) -> u32 {
        rd32(self.b(), self.tcode().header_len())
    }
    /// CRC-32/BZIP2 computed over the header quadlets.
    pub fn compute_header_crc(&self) -> u32 {
        crc32_bzip2(&self.b()[..self.tcode().header_len()])
    }
    /// Block data (empty for packets without a block), `data_length` bytes.
    pub fn data(&self) -> &[u8] {
        if self.tcode().has_block() {
            &self.b()[20..20 + self.data_length() as usize]
        } else {
            &[]
        }
    }
    fn data_padded(&self) -> &[u8] {
        if self.tcode().has_block() {
            &self.b()[20..20 + pad4(self.data_length() as usize)]
        } else {
            &[]
        }
    }
    /// The data CRC field (0 for packets without a block).
    pub fn data_crc(&self) -> u32 {
        if self.tcode().has_block() {
            rd32(self.b(), 20 + pad4(self.data_length() as usize))
        } else {
            0
        }
    }
    /// CRC-32/BZIP2 computed over the (quadlet-padded) data block.
    pub fn compute_data_crc(&self) -> u32 {
        crc32_bzip2(self.data_padded())
    }
    /// Total bytes of the packet (header, CRCs and data); for unknown tcodes, 16.
    pub fn total_len(&self) -> usize {
        match self.tcode() {
            t if t.has_block() => 20 + pad4(self.data_length() as usize) + 4,
            t => t.header_len() + 4,
        }
    }
    /// Verify header and data CRCs.
    ///
    /// # Errors
    /// [`Error::BadHeaderCrc`] / [`Error::BadDataCrc`] on mismatch.
    pub fn verify_crc(&self) -> Result<()> {
        let (got, computed) = (self.header_crc(), self.compute_header_crc());
        if got != computed {
            return Err(Error::BadHeaderCrc { got, computed });
        }
        if self.tcode().has_block() {
            let (got, computed) = (self.data_crc(), self.compute_data_crc());
            if got != computed {
                return Err(Error::BadDataCrc { got, computed });
            }
        }
        Ok(())
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> Packet<T> {
    fn bm(&mut self) -> &mut [u8] {
        self.buffer.as_mut()
    }
    /// Set the destination id.
    pub fn set_dest_id(&mut self, v: u16) {
        wr16(self.bm(), 0, v)
    }
    /// Set tl (6 bits) and retry (2 bits).
    pub fn set_tl(&mut self, tl: u8) {
        let b = self.bm();
        b[2] = (tl << 2) | (b[2] & 3);
    }
    /// Set tcode and priority.
    pub fn set_tcode(&mut self, t: Tcode, pri: u8) {
        self.bm()[3] = (u8::from(t) << 4) | (pri & 0xF);
    }
    /// Set the source id.
    pub fn set_src_id(&mut self, v: u16) {
        wr16(self.bm(), 4, v)
    }
    /// Set the 48-bit offset (requests).
    pub fn set_offset(&mut self, off: u64) {
        wr16(self.bm(), 6, (off >> 32) as u16);
        wr32(self.bm(), 8, off as u32);
    }
    /// Set quadlet 3.
    pub fn set_quadlet3(&mut self, v: u32) {
        wr32(self.bm(), 12, v)
    }
    /// Mutable block data (`data_length` bytes); empty for packets without a block.
    pub fn data_mut(&mut self) -> &mut [u8] {
        if self.tcode().has_block() {
            let n = self.data_length() as usize;
            &mut self.bm()[20..20 + n]
        } else {
            &mut []
        }
    }
    /// Fill the header CRC and (block packets) the data CRC, computed or zero per `mode`.
    pub fn fill_crc(&mut self, mode: CrcMode) {
        let hl = self.tcode().header_len();
        let h = match mode {
            CrcMode::Full => self.compute_header_crc(),
            CrcMode::Zero => 0,
        };
        wr32(self.bm(), hl, h);
        if self.tcode().has_block() {
            let at = 20 + pad4(self.data_length() as usize);
            let d = match mode {
                CrcMode::Full => self.compute_data_crc(),
                CrcMode::Zero => 0,
            };
            wr32(self.bm(), at, d);
        }
    }
}

/// What a packet carries, by transaction code.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kind<'a> {
    /// quadlet read request of `offset`
    QuadRead {
        /// 48-bit destination offset
        offset: u64,
    },
    /// quadlet write request
    QuadWrite {
        /// 48-bit destination offset
        offset: u64,
        /// the quadlet
        data: u32,
    },
    /// block read request of `len` bytes
    BlockRead {
        /// 48-bit destination offset
        offset: u64,
        /// bytes requested
        len: u16,
    },
    /// block write request
    BlockWrite {
        /// 48-bit destination offset
        offset: u64,
        /// data block
        data: &'a [u8],
    },
    /// write response (unused by the FPGA; parsed for completeness)
    WriteResponse {
        /// response code
        rcode: Rcode,
    },
    /// quadlet read response
    QuadResponse {
        /// response code
        rcode: Rcode,
        /// the quadlet
        data: u32,
    },
    /// block read response
    BlockResponse {
        /// response code
        rcode: Rcode,
        /// data block
        data: &'a [u8],
    },
}

impl Kind<'_> {
    /// The transaction code of this kind.
    pub const fn tcode(&self) -> Tcode {
        match self {
            Kind::QuadRead { .. } => Tcode::QuadRead,
            Kind::QuadWrite { .. } => Tcode::QuadWrite,
            Kind::BlockRead { .. } => Tcode::BlockRead,
            Kind::BlockWrite { .. } => Tcode::BlockWrite,
            Kind::WriteResponse { .. } => Tcode::WriteResponse,
            Kind::QuadResponse { .. } => Tcode::QuadResponse,
            Kind::BlockResponse { .. } => Tcode::BlockResponse,
        }
    }
}

/// A parsed 1394 asynchronous packet.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Repr<'a> {
    /// destination id (bus·node)
    pub dest_id: u16,
    /// source id
    pub src_id: u16,
    /// transaction label, 0..=63
    pub tl: u8,
    /// priority, 0..=15 (0 for host traffic; 0xA for board-to-board hub traffic)
    pub priority: u8,
    /// tcode-specific content
    pub kind: Kind<'a>,
}

impl<'a> Repr<'a> {
    /// A request (or any packet) with priority 0.
    pub const fn request(dest_id: u16, src_id: u16, tl: u8, kind: Kind<'a>) -> Self {
        Self {
            dest_id,
            src_id,
            tl,
            priority: 0,
            kind,
        }
    }

    /// The response a board with id `src_id` sends to `request` (dest = requester, same tl).
    pub const fn response_to(request: &Repr<'_>, src_id: u16, kind: Kind<'a>) -> Self {
        Self {
            dest_id: request.src_id,
            src_id,
            tl: request.tl,
            priority: 0,
            kind,
        }
    }

    /// Parse a checked packet, verifying CRCs when `crc` is [`CrcMode::Full`].
    ///
    /// # Errors
    /// [`Error::UnsupportedTcode`] for cycle start and unknown codes; CRC errors (Full mode).
    pub fn parse<T: AsRef<[u8]> + ?Sized>(packet: &Packet<&'a T>, crc: CrcMode) -> Result<Self> {
        let tc = packet.tcode();
        if matches!(tc, Tcode::Unknown(_) | Tcode::CycleStart) {
            return Err(Error::UnsupportedTcode(tc));
        }
        if crc == CrcMode::Full {
            packet.verify_crc()?;
        }
        let buf: &'a [u8] = packet.buffer.as_ref();
        let data_block = |len: usize| -> &'a [u8] { &buf[20..20 + len] };
        let kind = match tc {
            Tcode::QuadRead => Kind::QuadRead {
                offset: packet.offset(),
            },
            Tcode::QuadWrite => Kind::QuadWrite {
                offset: packet.offset(),
                data: packet.quadlet3(),
            },
            Tcode::BlockRead => Kind::BlockRead {
                offset: packet.offset(),
                len: packet.data_length(),
            },
            Tcode::BlockWrite => Kind::BlockWrite {
                offset: packet.offset(),
                data: data_block(packet.data_length() as usize),
            },
            Tcode::WriteResponse => Kind::WriteResponse {
                rcode: packet.rcode(),
            },
            Tcode::QuadResponse => Kind::QuadResponse {
                rcode: packet.rcode(),
                data: packet.quadlet3(),
            },
            Tcode::BlockResponse => Kind::BlockResponse {
                rcode: packet.rcode(),
                data: data_block(packet.data_length() as usize),
            },
            Tcode::CycleStart | Tcode::Unknown(_) => return Err(Error::UnsupportedTcode(tc)),
        };
        Ok(Self {
            dest_id: packet.dest_id(),
            src_id: packet.src_id(),
            tl: packet.tl(),
            priority: packet.priority(),
            kind,
        })
    }

    /// Convenience: check and parse `bytes` in one step.
    ///
    /// # Errors
    /// As [`Packet::new_checked`] and [`Repr::parse`].
    pub fn parse_bytes(bytes: &'a [u8], crc: CrcMode) -> Result<Self> {
        let p = Packet::new_checked(bytes)?;
        Self::parse(&p, crc)
    }

    /// Bytes [`Repr::emit`] writes.
    pub const fn buffer_len(&self) -> usize {
        match self.kind {
            Kind::QuadRead { .. } | Kind::WriteResponse { .. } => 16,
            Kind::QuadWrite { .. } | Kind::BlockRead { .. } | Kind::QuadResponse { .. } => 20,
            Kind::BlockWrite { data, .. } | Kind::BlockResponse { data, .. } => {
                20 + pad4(data.len()) + 4
            }
        }
    }

    /// Write the packet into the front of `buf`; returns the bytes written.
    ///
    /// # Errors
    /// [`Error::Truncated`] if `buf` is shorter than [`Repr::buffer_len`];
    /// [`Error::OutOfRange`] for tl > 63, priority > 15, offset ≥ 2^48 or a block > 2024 bytes.
    pub fn emit(&self, buf: &mut [u8], crc: CrcMode) -> Result<usize> {
        let n = self.buffer_len();
        need(buf.len(), n)?;
        if self.tl > 63 {
            return Err(Error::OutOfRange {
                field: "tl",
                value: self.tl as u32,
            });
        }
        if self.priority > 15 {
            return Err(Error::OutOfRange {
                field: "priority",
                value: self.priority as u32,
            });
        }
        let buf = &mut buf[..n];
        buf.fill(0);
        let mut p = Packet::new_unchecked(&mut *buf);
        p.set_dest_id(self.dest_id);
        p.set_tl(self.tl);
        p.set_tcode(self.kind.tcode(), self.priority);
        p.set_src_id(self.src_id);
        let check_off = |o: u64| {
            if o >> 48 != 0 {
                Err(Error::OutOfRange {
                    field: "offset",
                    value: (o >> 32) as u32,
                })
            } else {
                Ok(())
            }
        };
        let check_block = |d: &[u8]| {
            if d.len() > MAX_BLOCK_DATA {
                Err(Error::OutOfRange {
                    field: "data_length",
                    value: d.len() as u32,
                })
            } else {
                Ok(())
            }
        };
        match self.kind {
            Kind::QuadRead { offset } => {
                check_off(offset)?;
                p.set_offset(offset);
            }
            Kind::QuadWrite { offset, data } => {
                check_off(offset)?;
                p.set_offset(offset);
                p.set_quadlet3(data);
            }
            Kind::BlockRead { offset, len } => {
                check_off(offset)?;
                p.set_offset(offset);
                p.set_quadlet3((len as u32) << 16);
            }
            Kind::BlockWrite { offset, data } => {
                check_off(offset)?;
                check_block(data)?;
                p.set_offset(offset);
                p.set_quadlet3((data.len() as u32) << 16);
                p.data_mut().copy_from_slice(data);
            }
            Kind::WriteResponse { rcode } => {
                p.bm()[6] = u8::from(rcode) << 4;
            }
            Kind::QuadResponse { rcode, data } => {
                p.bm()[6] = u8::from(rcode) << 4;
                p.set_quadlet3(data);
            }
            Kind::BlockResponse { rcode, data } => {
                check_block(data)?;
                p.bm()[6] = u8::from(rcode) << 4;
                p.set_quadlet3((data.len() as u32) << 16);
                p.data_mut().copy_from_slice(data);
            }
        }
        p.fill_crc(crc);
        Ok(n)
    }
}

/// Emit the header of a block packet (bwrite or bresp) of `len` data bytes and return a view
/// whose [`Packet::data_mut`] the caller fills in place, then [`Packet::fill_crc`]. This is the
/// zero-copy path for real-time writes and hub/real-time responses.
///
/// # Errors
/// [`Error::Truncated`] if `buf` cannot hold the packet; [`Error::OutOfRange`] for bad fields.
pub fn emit_block_header<'b>(
    buf: &'b mut [u8],
    header: &Repr<'_>,
    len: usize,
) -> Result<Packet<&'b mut [u8]>> {
    if len > MAX_BLOCK_DATA {
        return Err(Error::OutOfRange {
            field: "data_length",
            value: len as u32,
        });
    }
    let total = 20 + pad4(len) + 4;
    need(buf.len(), total)?;
    if header.tl > 63 {
        return Err(Error::OutOfRange {
            field: "tl",
            value: header.tl as u32,
        });
    }
    let tcode = header.kind.tcode();
    if !tcode.has_block() {
        return Err(Error::UnsupportedTcode(tcode));
    }
    let buf = &mut buf[..total];
    buf[..20].fill(0);
    buf[20 + len..].fill(0);
    let mut p = Packet::new_unchecked(buf);
    p.set_dest_id(header.dest_id);
    p.set_tl(header.tl);
    p.set_tcode(tcode, header.priority);
    p.set_src_id(header.src_id);
    match header.kind {
        Kind::BlockWrite { offset, .. } => p.set_offset(offset & 0xFFFF_FFFF_FFFF),
        Kind::BlockResponse { rcode, .. } => p.bm()[6] = u8::from(rcode) << 4,
        _ => {}
    }
    p.set_quadlet3((len as u32) << 16);
    Ok(p)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hex(s: &str) -> Vec<u8> {
        let s: String = s
            .chars()
            .filter(|c| !c.is_whitespace() && *c != '|')
            .collect();
        (0..s.len())
            .step_by(2)
            .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
            .collect()
    }

    #[test]
    fn doc_qread_vector() {
        let r = Repr::request(0xFFC0, HOST_ETH_ID, 1, Kind::QuadRead { offset: 4 });
        let mut b = [0u8; 16];
        assert_eq!(r.emit(&mut b, CrcMode::Full).unwrap(), 16);
        assert_eq!(b.to_vec(), hex("FFC00440 FFD00000 00000004 9111E555"));
    }

    #[test]
    fn fixture_ip_write_section_1_7() {
        // control word 01 00 stripped: the 1394 part
        let bytes = hex("ffff0400 ffd00000 0000000b 6400007f 8aa236ce");
        let r = Repr::parse_bytes(&bytes, CrcMode::Full).unwrap();
        assert_eq!(r.dest_id, 0xFFFF);
        assert_eq!(r.src_id, 0xFFD0);
        assert_eq!(r.tl, 1);
        assert_eq!(
            r.kind,
            Kind::QuadWrite {
                offset: 11,
                data: 0x6400_007F
            }
        );
        let mut out = [0u8; 20];
        r.emit(&mut out, CrcMode::Full).unwrap();
        assert_eq!(out.to_vec(), bytes);
    }

    #[test]
    fn fixture_hub_read_section_1_7() {
        let bytes = hex("ffff0840 ffd00000 00000004 58ffb182");
        let p = Packet::new_checked(&bytes[..]).unwrap();
        assert_eq!(p.tcode(), Tcode::QuadRead);
        assert_eq!(node_of(p.dest_id()), BROADCAST_NODE);
        assert_eq!(p.tl(), 2);
        p.verify_crc().unwrap();
        let r = Repr::parse(&p, CrcMode::Full).unwrap();
        assert_eq!(r.kind, Kind::QuadRead { offset: 4 });
    }

    #[test]
    fn bad_crc_detected_and_ignorable() {
        let mut bytes = hex("ffff0840 ffd00000 00000004 58ffb182");
        bytes[15] ^= 1;
        assert!(matches!(
            Repr::parse_bytes(&bytes, CrcMode::Full),
            Err(Error::BadHeaderCrc { .. })
        ));
        assert!(Repr::parse_bytes(&bytes, CrcMode::Zero).is_ok());
    }

    #[test]
    fn block_response_roundtrip_and_truncation() {
        let data = [1u8, 2, 3, 4, 5, 6, 7, 8];
        let r = Repr::request(
            HOST_ETH_ID,
            node_id(2),
            5,
            Kind::BlockResponse {
                rcode: Rcode::Complete,
                data: &data,
            },
        );
        let mut b = [0u8; 64];
        let n = r.emit(&mut b, CrcMode::Full).unwrap();
        assert_eq!(n, 32);
        assert_eq!(Repr::parse_bytes(&b[..n], CrcMode::Full).unwrap(), r);
        assert!(matches!(
            Packet::new_checked(&b[..n - 1]),
            Err(Error::Truncated { .. })
        ));
    }

    #[test]
    fn unknown_tcode() {
        let b = [0xFF, 0xC0, 0x00, 0x30, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0];
        let p = Packet::new_checked(&b[..]).unwrap();
        assert_eq!(p.tcode(), Tcode::Unknown(3));
        assert_eq!(
            Repr::parse(&p, CrcMode::Zero),
            Err(Error::UnsupportedTcode(Tcode::Unknown(3)))
        );
    }
}
