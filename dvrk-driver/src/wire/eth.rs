//! Ethernet framing shared by raw Ethernet and UDP: the 2-byte control word in front of every
//! host request, the 8 "extra" bytes after every board response, and the raw Ethernet frame
//! (destination MAC, source MAC, 16-bit *length*, payload).
//!
//! Host → board payload: `ControlWord` (2 bytes) + 1394 request.
//! Board → host payload: 1394 response + [`Extra`] (8 bytes); a dropped request is answered by
//! the 8 extra bytes alone.

use super::{need, rd16, wr16, Error, Result};
use std::net::Ipv4Addr;

/// Bytes of the control word.
pub const CONTROL_LEN: usize = 2;
/// Bytes of the trailing extra data.
pub const EXTRA_LEN: usize = 8;
/// UDP port of the boards.
pub const UDP_PORT: u16 = 1394;
/// Multicast group the boards join (Rev 9+).
pub const MULTICAST_IP: Ipv4Addr = Ipv4Addr::new(224, 0, 0, 100);
/// Default (link-local) base IP of board 0.
pub const DEFAULT_BASE_IP: Ipv4Addr = Ipv4Addr::new(169, 254, 0, 100);
/// Value of the IP register (11) when no address is assigned.
pub const IP_UNASSIGNED: u32 = 0xFFFF_FFFF;

/// A MAC address.
pub type Mac = [u8; 6];
/// Multicast MAC used for raw-Ethernet broadcasts.
pub const MULTICAST_MAC: Mac = [0xFB, 0x61, 0x0E, 0x13, 0x94, 0xFF];

/// MAC of board `id`: FA:61:0E:13:94:id.
pub const fn board_mac(id: u8) -> Mac {
    [0xFA, 0x61, 0x0E, 0x13, 0x94, id]
}

/// Encode an IPv4 address as register 11 wants it: first octet in bits 7:0
/// (169.254.0.100 → 0x6400FEA9).
pub const fn ip_to_reg(ip: Ipv4Addr) -> u32 {
    u32::from_le_bytes(ip.octets())
}

/// Decode register 11 (inverse of [`ip_to_reg`]).
pub const fn reg_to_ip(v: u32) -> Ipv4Addr {
    let o = v.to_le_bytes();
    Ipv4Addr::new(o[0], o[1], o[2], o[3])
}

/// The host's 2-byte control word.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct ControlWord {
    /// flags (bit 0 = [`ControlWord::NOFORWARD`])
    pub flags: u8,
    /// host's copy of the FireWire bus generation
    pub fw_bus_generation: u8,
}

impl ControlWord {
    /// Flag: do not forward onto FireWire.
    pub const NOFORWARD: u8 = 0x01;

    /// Control word with the NOFORWARD flag set or not, generation 0.
    pub const fn new(no_forward: bool) -> Self {
        Self {
            flags: if no_forward { Self::NOFORWARD } else { 0 },
            fw_bus_generation: 0,
        }
    }
    /// Whether NOFORWARD is set.
    pub const fn no_forward(&self) -> bool {
        self.flags & Self::NOFORWARD != 0
    }
    /// Parse from the first two bytes.
    ///
    /// # Errors
    /// [`Error::Truncated`] if fewer than 2 bytes.
    pub fn parse(b: &[u8]) -> Result<Self> {
        need(b.len(), CONTROL_LEN)?;
        Ok(Self {
            flags: b[0],
            fw_bus_generation: b[1],
        })
    }
    /// Write into the first two bytes.
    ///
    /// # Errors
    /// [`Error::Truncated`] if fewer than 2 bytes.
    pub fn emit(&self, b: &mut [u8]) -> Result<()> {
        need(b.len(), CONTROL_LEN)?;
        b[0] = self.flags;
        b[1] = self.fw_bus_generation;
        Ok(())
    }
}

/// The 8 trailing bytes every board response carries over Ethernet.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Extra {
    /// byte 0: flags (see the `FLAG_*` constants) and source port (bits 6:5)
    pub flags: u8,
    /// byte 1: FPGA's FireWire bus generation
    pub fw_bus_generation: u8,
    /// byte 2: debug counter (state glitches)
    pub debug_count: u8,
    /// byte 3: packet-error counter
    pub packet_error_count: u8,
    /// bytes 4–5: time to receive the request (FPGA ticks)
    pub receive_time: u16,
    /// bytes 6–7: total receive+respond time (FPGA ticks)
    pub total_time: u16,
}

impl Extra {
    /// bit 0: FireWire bus reset active
    pub const FLAG_FW_BUS_RESET: u8 = 0x01;
    /// bit 1: packet dropped
    pub const FLAG_PACKET_DROPPED: u8 = 0x02;
    /// bit 2: internal error
    pub const FLAG_INTERNAL_ERROR: u8 = 0x04;
    /// bit 3: summary protocol error
    pub const FLAG_SUMMARY_ERROR: u8 = 0x08;
    /// bit 4: echo of the request's NOFORWARD flag
    pub const FLAG_NOFORWARD: u8 = 0x10;

    /// FireWire bus reset active.
    pub const fn fw_bus_reset(&self) -> bool {
        self.flags & Self::FLAG_FW_BUS_RESET != 0
    }
    /// The FPGA dropped the request.
    pub const fn packet_dropped(&self) -> bool {
        self.flags & Self::FLAG_PACKET_DROPPED != 0
    }
    /// Internal error flag.
    pub const fn internal_error(&self) -> bool {
        self.flags & Self::FLAG_INTERNAL_ERROR != 0
    }
    /// Summary protocol error flag.
    pub const fn summary_error(&self) -> bool {
        self.flags & Self::FLAG_SUMMARY_ERROR != 0
    }
    /// NOFORWARD echo.
    pub const fn no_forward(&self) -> bool {
        self.flags & Self::FLAG_NOFORWARD != 0
    }
    /// Source port of an FPGA V3 switch (0–2).
    pub const fn source_port(&self) -> u8 {
        (self.flags >> 5) & 3
    }
    /// Parse 8 bytes.
    ///
    /// # Errors
    /// [`Error::Truncated`] if fewer than 8 bytes.
    pub fn parse(b: &[u8]) -> Result<Self> {
        need(b.len(), EXTRA_LEN)?;
        Ok(Self {
            flags: b[0],
            fw_bus_generation: b[1],
            debug_count: b[2],
            packet_error_count: b[3],
            receive_time: rd16(b, 4),
            total_time: rd16(b, 6),
        })
    }
    /// Write 8 bytes.
    ///
    /// # Errors
    /// [`Error::Truncated`] if fewer than 8 bytes.
    pub fn emit(&self, b: &mut [u8]) -> Result<()> {
        need(b.len(), EXTRA_LEN)?;
        b[0] = self.flags;
        b[1] = self.fw_bus_generation;
        b[2] = self.debug_count;
        b[3] = self.packet_error_count;
        wr16(b, 4, self.receive_time);
        wr16(b, 6, self.total_time);
        Ok(())
    }
}

/// Split a host→board Ethernet payload into control word and 1394 request bytes.
///
/// # Errors
/// [`Error::Truncated`] if shorter than the control word.
pub fn split_request(payload: &[u8]) -> Result<(ControlWord, &[u8])> {
    let cw = ControlWord::parse(payload)?;
    Ok((cw, &payload[CONTROL_LEN..]))
}

/// Split a board→host Ethernet payload into 1394 response bytes (possibly empty: a dropped
/// request) and the trailing [`Extra`].
///
/// # Errors
/// [`Error::Truncated`] if shorter than 8 bytes.
pub fn split_response(payload: &[u8]) -> Result<(&[u8], Extra)> {
    need(payload.len(), EXTRA_LEN)?;
    let at = payload.len() - EXTRA_LEN;
    Ok((&payload[..at], Extra::parse(&payload[at..])?))
}

mod field {
    pub(super) const DST: core::ops::Range<usize> = 0..6;
    pub(super) const SRC: core::ops::Range<usize> = 6..12;
    pub(super) const LEN: usize = 12;
    pub(super) const PAYLOAD: usize = 14;
}

/// Bytes of the raw frame header (dst, src, length).
pub const FRAME_HEADER_LEN: usize = field::PAYLOAD;
/// Largest frame the current firmware accepts.
pub const MAX_FRAME_LEN: usize = 1024;
/// Type/length values below this are raw dVRK frames (the FPGA's rule).
pub const RAW_LENGTH_LIMIT: u16 = 0x0400;

/// A checked view of a raw dVRK Ethernet frame: dst MAC, src MAC, 16-bit payload length.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Frame<T: AsRef<[u8]>> {
    buffer: T,
}

impl<T: AsRef<[u8]>> Frame<T> {
    /// Wrap without checking.
    pub const fn new_unchecked(buffer: T) -> Self {
        Self { buffer }
    }
    /// Wrap and check: 14 header bytes, a length field below 0x0400 (not an EtherType), and
    /// at least that many payload bytes (trailing padding is allowed).
    ///
    /// # Errors
    /// [`Error::Truncated`] or [`Error::BadLength`].
    pub fn new_checked(buffer: T) -> Result<Self> {
        let f = Self::new_unchecked(buffer);
        f.check_len()?;
        Ok(f)
    }
    /// See [`Frame::new_checked`].
    ///
    /// # Errors
    /// As [`Frame::new_checked`].
    pub fn check_len(&self) -> Result<()> {
        let b = self.buffer.as_ref();
        need(b.len(), field::PAYLOAD)?;
        let len = rd16(b, field::LEN);
        if len >= RAW_LENGTH_LIMIT {
            return Err(Error::BadLength {
                len: len as usize,
                expected: 0,
            });
        }
        need(b.len(), field::PAYLOAD + len as usize)
    }
    /// The underlying buffer.
    pub fn into_inner(self) -> T {
        self.buffer
    }
    /// Destination MAC.
    pub fn dst(&self) -> Mac {
        let mut m = [0; 6];
        m.copy_from_slice(&self.buffer.as_ref()[field::DST]);
        m
    }
    /// Source MAC.
    pub fn src(&self) -> Mac {
        let mut m = [0; 6];
        m.copy_from_slice(&self.buffer.as_ref()[field::SRC]);
        m
    }
    /// The length field.
    pub fn length(&self) -> u16 {
        rd16(self.buffer.as_ref(), field::LEN)
    }
    /// The payload (`length` bytes; padding excluded).
    pub fn payload(&self) -> &[u8] {
        let n = self.length() as usize;
        &self.buffer.as_ref()[field::PAYLOAD..field::PAYLOAD + n]
    }
}

impl<T: AsRef<[u8]> + AsMut<[u8]>> Frame<T> {
    /// Set the destination MAC.
    pub fn set_dst(&mut self, m: Mac) {
        self.buffer.as_mut()[field::DST].copy_from_slice(&m);
    }
    /// Set the source MAC.
    pub fn set_src(&mut self, m: Mac) {
        self.buffer.as_mut()[field::SRC].copy_from_slice(&m);
    }
    /// Set the length field.
    pub fn set_length(&mut self, n: u16) {
        wr16(self.buffer.as_mut(), field::LEN, n);
    }
    /// Mutable payload (`length` bytes).
    pub fn payload_mut(&mut self) -> &mut [u8] {
        let n = self.length() as usize;
        &mut self.buffer.as_mut()[field::PAYLOAD..field::PAYLOAD + n]
    }
}

/// Parsed raw-frame header.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct FrameRepr {
    /// destination MAC
    pub dst: Mac,
    /// source MAC
    pub src: Mac,
    /// payload bytes
    pub length: u16,
}

impl FrameRepr {
    /// Parse a checked frame.
    pub fn parse<T: AsRef<[u8]>>(f: &Frame<T>) -> Self {
        Self {
            dst: f.dst(),
            src: f.src(),
            length: f.length(),
        }
    }
    /// Header plus payload bytes.
    pub const fn buffer_len(&self) -> usize {
        FRAME_HEADER_LEN + self.length as usize
    }
    /// Write the header; the payload follows at byte 14.
    ///
    /// # Errors
    /// [`Error::Truncated`] if `buf` is shorter than [`FrameRepr::buffer_len`];
    /// [`Error::BadLength`] if `length` ≥ 0x0400.
    pub fn emit(&self, buf: &mut [u8]) -> Result<()> {
        if self.length >= RAW_LENGTH_LIMIT {
            return Err(Error::BadLength {
                len: self.length as usize,
                expected: 0,
            });
        }
        need(buf.len(), self.buffer_len())?;
        let mut f = Frame::new_unchecked(buf);
        f.set_dst(self.dst);
        f.set_src(self.src);
        f.set_length(self.length);
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ip_register_encoding() {
        assert_eq!(ip_to_reg(Ipv4Addr::new(169, 254, 0, 100)), 0x6400_FEA9);
        assert_eq!(ip_to_reg(Ipv4Addr::new(127, 0, 0, 100)), 0x6400_007F);
        assert_eq!(reg_to_ip(0x6400_FEA9), Ipv4Addr::new(169, 254, 0, 100));
    }

    #[test]
    fn extra_roundtrip() {
        let e = Extra {
            flags: 0x31,
            fw_bus_generation: 7,
            debug_count: 1,
            packet_error_count: 2,
            receive_time: 0x1234,
            total_time: 0xABCD,
        };
        let mut b = [0u8; 8];
        e.emit(&mut b).unwrap();
        assert_eq!(b, [0x31, 7, 1, 2, 0x12, 0x34, 0xAB, 0xCD]);
        let p = Extra::parse(&b).unwrap();
        assert_eq!(p, e);
        assert!(p.fw_bus_reset() && p.no_forward() && !p.packet_dropped());
        assert_eq!(p.source_port(), 1);
    }

    #[test]
    fn frame_check() {
        let mut b = [0u8; 60];
        let r = FrameRepr {
            dst: board_mac(3),
            src: [2, 0, 0, 0, 0, 1],
            length: 18,
        };
        r.emit(&mut b).unwrap();
        let f = Frame::new_checked(&b[..]).unwrap();
        assert_eq!(FrameRepr::parse(&f), r);
        assert_eq!(f.payload().len(), 18);
        assert!(Frame::new_checked(&b[..20]).is_err());
        b[12] = 0x08; // EtherType IPv4
        assert!(matches!(
            Frame::new_checked(&b[..]),
            Err(Error::BadLength { .. })
        ));
    }
}
