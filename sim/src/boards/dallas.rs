//! The Dallas DS2505 1-wire memory inside a da Vinci instrument, and the QLA's interface to it
//! (firmware Rev 9, the direct 1-wire interface of QLA 1.4+), so that a host's automatic tool
//! detection reads the instrument's model number as on a real arm.
//!
//! Host view (`dvrk-protocol.md` §2.2, register 13 and space 6):
//! - Register 13 write: bits 1:0 = 00 release the line, 01 take it, 10 take it, reset the
//!   1-wire bus and read 256 bytes from the 11-bit address in bits 26:16, 11 read the next 256
//!   bytes. Bit 3 ends a DS2480B transfer (not used by the direct interface).
//! - Register 13 read: 31:24 family code of the chip that answered the reset (0x0B for a
//!   DS2505), 23:16 the measured rise time of the line (sysclk ticks), 15 DS2480B in use (0
//!   here), 13 busy, 8:4 state (0 idle), 3 bidirectional DOUT available (1 on QLA 1.4+), 2:1
//!   reset result (0 not tried, 1 chip answered, 3 no answer: no instrument), 0 interface
//!   enabled.
//! - Space 6 (`0x6000 + i`, i < 64): the 256 bytes read, first byte in bits 31:24.
//!
//! The chip's memory holds, as the dVRK host library reads it: "997" (the start of the
//! company statement) at 0x80, the model number as a 32-bit big-endian number at 0xA4, the
//! version byte at 0xA8 and the instrument's name (ASCII, NUL padded) at 0x160–0x17B. Erased
//! bytes read 0xFF. A read completes at once (a real one takes about 35 ms per 256 bytes; the
//! host polls the busy bit, so the difference is not visible to it).

use std::fmt;

/// Memory size of a DS2505, bytes.
pub const DS2505_BYTES: usize = 2048;
/// 1-wire family code of the DS2505.
pub const DS2505_FAMILY: u8 = 0x0B;
/// Where the company statement starts.
pub const COMPANY_OFFSET: usize = 0x80;
/// Where the model number (32-bit big-endian) is.
pub const MODEL_OFFSET: usize = 0xA4;
/// Where the version byte is.
pub const VERSION_OFFSET: usize = 0xA8;
/// Where the name starts.
pub const NAME_OFFSET: usize = 0x160;
/// One past the last byte of the name field.
pub const NAME_END: usize = 0x17C;
/// Bytes one read fetches into the interface's buffer.
pub const BLOCK_BYTES: usize = 256;
/// Rise time of the 1-wire line the interface reports, sysclk ticks (≈ 0.3 µs: a pull-up as on
/// a QLA 1.4+ with an instrument inserted).
pub const RISE_TIME_TICKS: u8 = 16;

/// An instrument's identity as its DS2505 holds it.
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct Instrument {
    /// Model number (e.g. 400006 for the Large Needle Driver), < 2^24.
    pub model: u32,
    /// Version byte.
    pub version: u8,
    name: [u8; NAME_END - NAME_OFFSET],
}

/// An instrument identity that does not fit the chip's fields.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum InstrumentError {
    /// The model number has more than 24 bits.
    #[error("instrument model {model} does not fit 24 bits")]
    Model {
        /// the model given
        model: u32,
    },
    /// The name is longer than the field or not printable ASCII.
    #[error("instrument name {name:?}: at most 27 printable ASCII bytes")]
    Name {
        /// the name given
        name: String,
    },
}

impl Instrument {
    /// An instrument with the given model, version and name (as printed on the instrument,
    /// e.g. "LARGE NEEDLE DRIVER"; the host replaces spaces by '_').
    ///
    /// # Errors
    /// [`InstrumentError::Model`], [`InstrumentError::Name`].
    pub fn new(model: u32, version: u8, name: &str) -> Result<Self, InstrumentError> {
        if model >= 1 << 24 {
            return Err(InstrumentError::Model { model });
        }
        let mut field = [0u8; NAME_END - NAME_OFFSET];
        // One byte is left for the terminating NUL the host puts at NAME_END.
        if name.len() >= field.len() || !name.bytes().all(|b| b.is_ascii_graphic() || b == b' ') {
            return Err(InstrumentError::Name {
                name: name.to_owned(),
            });
        }
        field[..name.len()].copy_from_slice(name.as_bytes());
        Ok(Self {
            model,
            version,
            name: field,
        })
    }
    /// The Large Needle Driver, model 400006 (version 1), the tool of the project's PSMs.
    pub fn large_needle_driver() -> Self {
        let mut name = [0u8; NAME_END - NAME_OFFSET];
        name[..19].copy_from_slice(b"LARGE NEEDLE DRIVER");
        Self {
            model: 400_006,
            version: 1,
            name,
        }
    }
    /// The name.
    pub fn name(&self) -> &str {
        let end = self
            .name
            .iter()
            .position(|&b| b == 0)
            .unwrap_or(self.name.len());
        std::str::from_utf8(&self.name[..end]).unwrap_or("")
    }
    /// The chip's whole memory for this instrument.
    pub fn memory(&self) -> [u8; DS2505_BYTES] {
        let mut m = [0xFFu8; DS2505_BYTES];
        m[COMPANY_OFFSET..COMPANY_OFFSET + 3].copy_from_slice(b"997");
        m[MODEL_OFFSET..MODEL_OFFSET + 4].copy_from_slice(&self.model.to_be_bytes());
        m[VERSION_OFFSET] = self.version;
        m[NAME_OFFSET..NAME_END].copy_from_slice(&self.name);
        m
    }
}

impl fmt::Debug for Instrument {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}:{}[{}]", self.name(), self.model, self.version)
    }
}

/// Reset result field (status bits 2:1).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum ResetResult {
    NotTried = 0,
    Answered = 1,
    NoAnswer = 3,
}

/// The board's DS2505 interface and the instrument (if any) on its line.
#[derive(Clone, PartialEq, Eq)]
pub struct DallasPort {
    instrument: Option<Instrument>,
    memory: Option<Box<[u8; DS2505_BYTES]>>,
    enabled: bool,
    reset: ResetResult,
    family: u8,
    rise_time: u8,
    next_addr: usize,
    buffer: [u32; BLOCK_BYTES / 4],
}

impl fmt::Debug for DallasPort {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("DallasPort")
            .field("instrument", &self.instrument)
            .field("enabled", &self.enabled)
            .field("reset", &self.reset)
            .finish()
    }
}

impl DallasPort {
    /// An interface at power-up with nothing on its line.
    pub(crate) fn new() -> Self {
        Self {
            instrument: None,
            memory: None,
            enabled: false,
            reset: ResetResult::NotTried,
            family: 0,
            rise_time: 0xFF,
            next_addr: 0,
            buffer: [0; BLOCK_BYTES / 4],
        }
    }
    /// Insert (`Some`) or remove (`None`) an instrument.
    pub(crate) fn set_instrument(&mut self, instrument: Option<Instrument>) {
        self.instrument = instrument;
        self.memory = instrument.map(|i| Box::new(i.memory()));
    }
    /// The instrument on the line.
    pub fn instrument(&self) -> Option<Instrument> {
        self.instrument
    }
    /// Register 13 written.
    pub(crate) fn control(&mut self, v: u32) {
        match v & 0x3 {
            0 => self.enabled = false,
            1 => self.enabled = true,
            2 => {
                self.enabled = true;
                self.rise_time = 0xFF;
                self.reset = ResetResult::NotTried;
                match &self.memory {
                    Some(_) => {
                        self.reset = ResetResult::Answered;
                        self.rise_time = RISE_TIME_TICKS;
                        self.family = DS2505_FAMILY;
                        self.read_block(((v >> 16) & 0x7FF) as usize);
                    }
                    None => self.reset = ResetResult::NoAnswer,
                }
            }
            _ => {
                if self.enabled && self.reset == ResetResult::Answered {
                    self.read_block(self.next_addr);
                }
            }
        }
    }
    fn read_block(&mut self, addr: usize) {
        let Some(mem) = &self.memory else { return };
        for (i, q) in self.buffer.iter_mut().enumerate() {
            let b = |k: usize| mem.get(addr + 4 * i + k).copied().unwrap_or(0xFF);
            *q = u32::from_be_bytes([b(0), b(1), b(2), b(3)]);
        }
        self.next_addr = addr + BLOCK_BYTES;
    }
    /// Register 13 read (`bidir`: the board has a bidirectional DOUT, QLA 1.4+).
    pub(crate) fn status(&self, bidir: bool) -> u32 {
        ((self.family as u32) << 24)
            | ((self.rise_time as u32) << 16)
            | ((bidir as u32) << 3)
            | ((self.reset as u32) << 1)
            | self.enabled as u32
    }
    /// Quadlet `i` (0..=63) of the read buffer (space 6).
    pub(crate) fn data(&self, i: usize) -> u32 {
        self.buffer[i & 0x3F]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn bytes(p: &DallasPort) -> Vec<u8> {
        (0..64).flat_map(|i| p.data(i).to_be_bytes()).collect()
    }

    #[test]
    fn tool_read_as_the_host_does() {
        let mut p = DallasPort::new();
        p.set_instrument(Some(Instrument::large_needle_driver()));
        assert_eq!(p.status(true) & 1, 0);
        p.control((0x80 << 16) | 2);
        let s = p.status(true);
        assert_eq!(s >> 24, 0x0B);
        assert_eq!((s >> 1) & 3, 1);
        assert_eq!(s & 0x20F0, 0, "idle");
        assert_eq!(s & 0x8000, 0, "direct 1-wire");
        assert_eq!(s & 1, 1);
        let b = bytes(&p);
        assert_eq!(&b[..3], b"997");
        let model = u32::from_be_bytes(b[0x24..0x28].try_into().unwrap()) & 0x00FF_FFFF;
        assert_eq!(model, 400_006);
        assert_eq!(b[0x28], 1);
        let name: Vec<u8> = b[0xE0..0xFC]
            .iter()
            .copied()
            .take_while(|&c| c != 0)
            .collect();
        assert_eq!(name, b"LARGE NEEDLE DRIVER");
        // continue: the next 256 bytes (0x180..0x280) are erased
        p.control(3);
        assert!(bytes(&p).iter().all(|&c| c == 0xFF));
    }

    #[test]
    fn no_instrument_no_answer() {
        let mut p = DallasPort::new();
        p.control(2);
        let s = p.status(true);
        assert_eq!((s >> 1) & 3, 3);
        assert_eq!(s >> 24, 0);
        assert!(Instrument::new(1 << 24, 0, "X").is_err());
        assert!(Instrument::new(400_006, 0, &"X".repeat(28)).is_err());
        let i = Instrument::new(420_006, 3, "LARGE NEEDLE DRIVER").unwrap();
        assert_eq!(format!("{i:?}"), "LARGE NEEDLE DRIVER:420006[3]");
    }
}
