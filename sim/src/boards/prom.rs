//! The two serial-number memories of a board, as firmware Rev 9 exposes them to a host: the
//! FPGA configuration PROM (the FPGA's serial number) and the QLA's 25AA128 SPI EEPROM (the
//! QLA's serial number; a DQLA carries two QLAs and two EEPROMs).
//!
//! Address map (16-bit offsets, quadlet addressed; see `dvrk-protocol.md` §2.1):
//! - FPGA PROM: register 8 (command, write; status, read: 0 = idle), register 9 (result: the
//!   number of quadlets read, always 64), data at space 2 (`0x2000 + i`). FPGA V3 has no
//!   M25P16: its firmware emulates the one read the host makes, command `0x031F_FF00` (read at
//!   0x1FFF00, where V1/V2 keep the serial number), by serving the serial number in quadlets
//!   0x2000–0x2003 and 0xFFFF_FFFF everywhere else. FPGA V2 has a real 2 MiB M25P16; this
//!   model keeps only its serial-number page (the rest reads erased, 0xFF).
//! - QLA EEPROM (space 3, `0x3000 | prom << 4`, prom 0 on a QLA, 1 and 2 on a DQLA): offset 0
//!   command (write: `cmd << 24 | addr << 8 | n`), 1 status (read: bits 2:0 = state, 0 idle;
//!   bit 8 = I/O released), 2 result (the byte of a single read), and the 16-quadlet data block
//!   at `0x3100 | prom << 4` + i. Commands: 0x03 read byte, 0x02 write byte, 0x06/0x04 write
//!   enable/disable, 0x05 read status register, 0xFE read block (n+1 quadlets), 0xFF write block.
//!
//! Bytes go on the wire in memory order (the first byte in bits 31:24 of a quadlet), so a host
//! reading the block sees the ASCII text in order. Operations complete at once (the real SPI
//! transfers take microseconds, less than a host's next request over Ethernet).

use std::fmt;

/// Where the FPGA V1/V2 PROM keeps the serial number (the host reads 16 bytes there).
pub const FPGA_SERIAL_ADDR: u32 = 0x001F_FF00;
/// The host's FPGA-serial-number read command (read data bytes at [`FPGA_SERIAL_ADDR`]).
pub const FPGA_SERIAL_READ: u32 = 0x0300_0000 | FPGA_SERIAL_ADDR;
/// Size of the 25AA128 EEPROM, bytes.
pub const QLA_PROM_BYTES: usize = 16 * 1024;
/// Bytes of the data block of the QLA EEPROM interface (16 quadlets).
pub const QLA_BLOCK_BYTES: usize = 64;

/// A serial number as the boards store it: ASCII, at most 15 bytes (e.g. `1234-56`).
#[derive(Clone, Copy, PartialEq, Eq, Hash)]
pub struct SerialNumber {
    bytes: [u8; 15],
    len: u8,
}

/// A serial number that cannot be stored.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("serial number {value:?}: {reason}")]
pub struct SerialError {
    /// the value given
    pub value: String,
    /// what is wrong with it
    pub reason: &'static str,
}

impl SerialNumber {
    /// A serial number from printable ASCII text of at most 15 bytes.
    ///
    /// # Errors
    /// [`SerialError`] for non-ASCII or control characters, or more than 15 bytes.
    pub fn new(s: &str) -> Result<Self, SerialError> {
        let err = |reason| SerialError {
            value: s.to_owned(),
            reason,
        };
        if s.len() > 15 {
            return Err(err("longer than 15 bytes"));
        }
        if !s.bytes().all(|b| b.is_ascii_graphic() || b == b' ') {
            return Err(err("not printable ASCII"));
        }
        let mut bytes = [0; 15];
        bytes[..s.len()].copy_from_slice(s.as_bytes());
        Ok(Self {
            bytes,
            len: s.len() as u8,
        })
    }
    /// The text.
    pub fn as_str(&self) -> &str {
        std::str::from_utf8(&self.bytes[..self.len as usize]).unwrap_or("")
    }
    /// The default serial numbers of a simulated board: FPGA `9000-<id>`, QLA `8000-<id>1`
    /// (a DQLA adds `8000-<id>2`), in the real `1234-56` / `1234-567` formats.
    pub(crate) fn defaults(id: u8) -> (Self, [Self; 2]) {
        let mk = |s: String| Self::new(&s).unwrap_or(Self::EMPTY);
        (
            mk(format!("9000-{id:02}")),
            [mk(format!("8000-{id:02}1")), mk(format!("8000-{id:02}2"))],
        )
    }
    const EMPTY: Self = Self {
        bytes: [0; 15],
        len: 0,
    };
}

impl fmt::Debug for SerialNumber {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{:?}", self.as_str())
    }
}

impl fmt::Display for SerialNumber {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.as_str())
    }
}

/// The FPGA configuration PROM interface (registers 8, 9 and space 2).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FpgaProm {
    /// `FPGA <serial>` as stored at [`FPGA_SERIAL_ADDR`], erased (0xFF) after it.
    text: [u8; 16],
    /// V3: only the serial-number read is emulated.
    emulated: bool,
    /// Address of the last read command (V2), or whether it was the serial read (V3).
    read_addr: Option<u32>,
}

impl FpgaProm {
    pub(crate) fn new(serial: SerialNumber, emulated: bool) -> Self {
        let mut text = [0xFF; 16];
        let s = format!("FPGA {serial}");
        let n = s.len().min(16);
        text[..n].copy_from_slice(&s.as_bytes()[..n]);
        Self {
            text,
            emulated,
            read_addr: None,
        }
    }
    /// Register 8 written (a PROM command).
    pub(crate) fn command(&mut self, v: u32) {
        if self.emulated {
            self.read_addr = (v == FPGA_SERIAL_READ).then_some(FPGA_SERIAL_ADDR);
        } else if v >> 24 == 0x03 {
            self.read_addr = Some(v & 0x00FF_FFFF);
        }
    }
    /// Register 8 read: the interface status (0 = idle: every command has finished).
    pub(crate) fn status(&self) -> u32 {
        0
    }
    /// Register 9 read: the result of the last read command, in quadlets.
    pub(crate) fn result(&self) -> u32 {
        64
    }
    /// Quadlet `i` (0..=63) of the data the last read command fetched (space 2).
    pub(crate) fn data(&self, i: usize) -> u32 {
        let Some(addr) = self.read_addr else {
            return 0xFFFF_FFFF;
        };
        if self.emulated && i >= 4 {
            return 0xFFFF_FFFF;
        }
        // Byte k of the read lies at PROM address addr + k; only the serial page is stored.
        let mut q = [0xFFu8; 4];
        for (k, b) in q.iter_mut().enumerate() {
            let a = addr as u64 + 4 * (i as u64 & 0x3F) + k as u64;
            if (FPGA_SERIAL_ADDR as u64..FPGA_SERIAL_ADDR as u64 + 16).contains(&a) {
                *b = self.text[(a - FPGA_SERIAL_ADDR as u64) as usize];
            }
        }
        u32::from_be_bytes(q)
    }
}

/// One 25AA128 EEPROM behind the QLA PROM interface.
#[derive(Clone, PartialEq, Eq)]
pub struct QlaProm {
    mem: Box<[u8]>,
    block: [u32; 16],
    result: u32,
    write_enabled: bool,
}

impl fmt::Debug for QlaProm {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("QlaProm")
            .field("serial", &String::from_utf8_lossy(&self.mem[..12]))
            .field("write_enabled", &self.write_enabled)
            .finish()
    }
}

impl QlaProm {
    /// An EEPROM holding `QLA <serial>` at address 0, the rest erased (0xFF).
    pub(crate) fn new(serial: SerialNumber) -> Self {
        let mut mem = vec![0xFFu8; QLA_PROM_BYTES].into_boxed_slice();
        let s = format!("QLA {serial}");
        let n = s.len().min(16);
        mem[..n].copy_from_slice(&s.as_bytes()[..n]);
        Self {
            mem,
            block: [0; 16],
            result: 0,
            write_enabled: false,
        }
    }
    /// The command register (offset 0) written.
    pub(crate) fn command(&mut self, v: u32) {
        let cmd = v >> 24;
        // 14-bit address (the two MSBs of the 16-bit field are ignored).
        let addr = ((v >> 8) & 0x3FFF) as usize;
        let n = (v & 0xF) as usize + 1;
        match cmd {
            0x06 => self.write_enabled = true,
            0x04 => self.write_enabled = false,
            0x05 => self.result = (self.write_enabled as u32) << 1,
            0x03 => self.result = self.mem[addr] as u32,
            0x02 if self.write_enabled => {
                self.mem[addr] = v as u8;
                self.write_enabled = false;
            }
            0xFE => {
                for (i, q) in self.block.iter_mut().enumerate().take(n) {
                    let b = |k: usize| self.mem[(addr + 4 * i + k) % QLA_PROM_BYTES];
                    *q = u32::from_be_bytes([b(0), b(1), b(2), b(3)]);
                }
            }
            0xFF if self.write_enabled => {
                for i in 0..n {
                    let bytes = self.block[i].to_be_bytes();
                    for (k, &b) in bytes.iter().enumerate() {
                        self.mem[(addr + 4 * i + k) % QLA_PROM_BYTES] = b;
                    }
                }
                self.write_enabled = false;
            }
            _ => {}
        }
    }
    /// Read at offset `reg` (0..=15) of the interface registers.
    pub(crate) fn read_reg(&self, reg: u16) -> u32 {
        match reg {
            // Idle, I/O released (bit 8).
            1 => 1 << 8,
            2 => self.result,
            _ => 0,
        }
    }
    /// Quadlet `i` (0..=15) of the data block.
    pub(crate) fn block(&self, i: usize) -> u32 {
        self.block[i & 0xF]
    }
    /// Quadlet `i` (0..=15) of the data block written by the host.
    pub(crate) fn set_block(&mut self, i: usize, v: u32) {
        self.block[i & 0xF] = v;
    }
    /// The serial-number text the EEPROM holds (what the host prints).
    pub fn serial_text(&self) -> String {
        let end = self.mem[..16]
            .iter()
            .position(|&b| b == 0 || b == 0xFF)
            .unwrap_or(16);
        String::from_utf8_lossy(&self.mem[..end]).into_owned()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serial_number_checks() {
        assert_eq!(SerialNumber::new("1234-56").unwrap().as_str(), "1234-56");
        assert!(SerialNumber::new("1234567890123456").is_err());
        assert!(SerialNumber::new("12\n3").is_err());
    }

    #[test]
    fn v3_emulates_only_the_serial_read() {
        let mut p = FpgaProm::new(SerialNumber::new("1234-56").unwrap(), true);
        assert_eq!(p.data(0), 0xFFFF_FFFF);
        p.command(FPGA_SERIAL_READ);
        let q: Vec<u8> = (0..4).flat_map(|i| p.data(i).to_be_bytes()).collect();
        assert_eq!(&q[..12], b"FPGA 1234-56");
        assert_eq!(q[12..], [0xFF; 4]);
        assert_eq!(p.data(4), 0xFFFF_FFFF);
        p.command(0x0300_0000);
        assert_eq!(p.data(0), 0xFFFF_FFFF);
    }

    #[test]
    fn v2_reads_any_address() {
        let mut p = FpgaProm::new(SerialNumber::new("1234-567").unwrap(), false);
        p.command(0x0300_0000 | (FPGA_SERIAL_ADDR - 4));
        assert_eq!(p.data(0), 0xFFFF_FFFF);
        assert_eq!(p.data(1), u32::from_be_bytes(*b"FPGA"));
    }

    #[test]
    fn qla_block_read_and_write() {
        let mut p = QlaProm::new(SerialNumber::new("4321-09").unwrap());
        p.command(0xFE00_0000 | 2);
        let q: Vec<u8> = (0..3).flat_map(|i| p.block(i).to_be_bytes()).collect();
        assert_eq!(&q[..11], b"QLA 4321-09");
        assert_eq!(q[11], 0xFF);
        p.command(0x0300_0000 | (4 << 8));
        assert_eq!(p.read_reg(2), b'4' as u32);
        // Block write needs write enable first.
        p.set_block(0, u32::from_be_bytes(*b"ABCD"));
        p.command(0xFF00_0000 | (0x100 << 8));
        p.command(0x0300_0000 | (0x100 << 8));
        assert_eq!(p.read_reg(2), 0xFF);
        p.command(0x0600_0000);
        p.command(0xFF00_0000 | (0x100 << 8));
        p.command(0x0300_0000 | (0x101 << 8));
        assert_eq!(p.read_reg(2), b'B' as u32);
        assert_eq!(p.serial_text(), "QLA 4321-09");
    }
}
