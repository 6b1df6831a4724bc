//! Wire formats of the FPGA1394/QLA boards, as checked zero-copy views and `Repr`s.
//!
//! Each submodule follows the smoltcp pattern: a `Packet<T: AsRef<[u8]>>`-style view whose
//! `new_checked` validates lengths once (after which no accessor panics), setters on
//! `T: AsMut<[u8]>`, and a plain-value `Repr` with `parse`, `emit` and `buffer_len`. Nothing here
//! allocates. Everything is big-endian on the wire.
//!
//! | module | contents |
//! |---|---|
//! | [`crc`] | CRC-32/BZIP2 used for 1394 header and data CRCs |
//! | [`packet`] | IEEE-1394 asynchronous request/response packets (quadlet/block read/write) |
//! | [`eth`] | Ethernet control word, the 8 trailing "extra" bytes, raw Ethernet frame view |
//! | [`rt`] | real-time block read (Rev 7, Rev 8/9), block write, broadcast and hub layouts |
//! | [`regs`] | typed register map: addresses, status bits, version codes |
//!
//! Both sides use the same code: a host emits requests and parses responses; a (simulated)
//! board parses requests and emits responses.

pub mod crc;
pub mod eth;
pub mod packet;
pub mod regs;
pub mod rt;

/// Errors of the wire layer: malformed or truncated input, CRC mismatch, unsupported codes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// The buffer is shorter than the format requires.
    #[error("truncated: need {need} bytes, have {have}")]
    Truncated {
        /// bytes required
        need: usize,
        /// bytes available
        have: usize,
    },
    /// A header CRC did not match the one computed over the header quadlets.
    #[error("bad header CRC: packet has {got:#010x}, computed {computed:#010x}")]
    BadHeaderCrc {
        /// CRC found in the packet
        got: u32,
        /// CRC computed over the header
        computed: u32,
    },
    /// A data CRC did not match the one computed over the data block.
    #[error("bad data CRC: packet has {got:#010x}, computed {computed:#010x}")]
    BadDataCrc {
        /// CRC found in the packet
        got: u32,
        /// CRC computed over the data
        computed: u32,
    },
    /// The transaction code is known but not representable by this `Repr` (or unknown).
    #[error("unsupported tcode {0:?}")]
    UnsupportedTcode(packet::Tcode),
    /// A length field is inconsistent with the format (e.g. not a multiple of 4, too large).
    #[error("bad length field {len} (expected {expected})")]
    BadLength {
        /// the length found
        len: usize,
        /// what the format expects (0 when there is no single expected value)
        expected: usize,
    },
    /// A field value is out of the range its format allows (e.g. tl > 63, axis count > 10).
    #[error("field {field} out of range: {value}")]
    OutOfRange {
        /// name of the field
        field: &'static str,
        /// offending value
        value: u32,
    },
    /// The firmware revision has no supported layout.
    #[error("firmware revision {rev} has no supported layout")]
    UnsupportedRevision {
        /// firmware revision (register 7)
        rev: u32,
    },
}

/// Result alias of the wire layer.
pub type Result<T> = core::result::Result<T, Error>;

/// What to do with 1394 CRCs.
///
/// On emit, [`CrcMode::Full`] computes them and [`CrcMode::Zero`] writes zero (what an FPGA does
/// for responses it generates locally over Ethernet). On parse, `Full` verifies them and `Zero`
/// ignores them (what the host library does on Ethernet).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CrcMode {
    /// compute on emit, verify on parse
    #[default]
    Full,
    /// write zeros on emit, ignore on parse
    Zero,
}

#[inline]
pub(crate) fn rd32(b: &[u8], at: usize) -> u32 {
    u32::from_be_bytes([b[at], b[at + 1], b[at + 2], b[at + 3]])
}

#[inline]
pub(crate) fn wr32(b: &mut [u8], at: usize, v: u32) {
    b[at..at + 4].copy_from_slice(&v.to_be_bytes());
}

#[inline]
pub(crate) fn rd16(b: &[u8], at: usize) -> u16 {
    u16::from_be_bytes([b[at], b[at + 1]])
}

#[inline]
pub(crate) fn wr16(b: &mut [u8], at: usize, v: u16) {
    b[at..at + 2].copy_from_slice(&v.to_be_bytes());
}

#[inline]
pub(crate) fn need(have: usize, need: usize) -> Result<()> {
    if have < need {
        Err(Error::Truncated { need, have })
    } else {
        Ok(())
    }
}
