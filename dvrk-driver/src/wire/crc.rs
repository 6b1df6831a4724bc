//! CRC-32/BZIP2: polynomial 0x04C11DB7, MSB first, init 0xFFFFFFFF, final XOR 0xFFFFFFFF.
//!
//! This is the IEEE-1394 header/data CRC as the boards and the host library compute it, over the
//! big-endian bytes of the quadlets. Check value: `crc32_bzip2(b"123456789") == 0xFC891918`.

const POLY: u32 = 0x04C1_1DB7;

const fn make_table() -> [u32; 256] {
    let mut t = [0u32; 256];
    let mut i = 0;
    while i < 256 {
        let mut c = (i as u32) << 24;
        let mut k = 0;
        while k < 8 {
            c = if c & 0x8000_0000 != 0 {
                (c << 1) ^ POLY
            } else {
                c << 1
            };
            k += 1;
        }
        t[i] = c;
        i += 1;
    }
    t
}

static TABLE: [u32; 256] = make_table();

/// Incremental CRC-32/BZIP2 state.
#[derive(Debug, Clone, Copy)]
pub struct Crc32 {
    state: u32,
}

impl Default for Crc32 {
    fn default() -> Self {
        Self::new()
    }
}

impl Crc32 {
    /// A fresh CRC (init 0xFFFFFFFF).
    pub const fn new() -> Self {
        Self { state: 0xFFFF_FFFF }
    }

    /// Feed bytes.
    pub fn update(&mut self, bytes: &[u8]) {
        let mut c = self.state;
        for &b in bytes {
            c = (c << 8) ^ TABLE[((c >> 24) as u8 ^ b) as usize];
        }
        self.state = c;
    }

    /// The CRC of everything fed so far (final XOR applied).
    pub const fn finish(&self) -> u32 {
        self.state ^ 0xFFFF_FFFF
    }
}

/// CRC-32/BZIP2 of `bytes`.
pub fn crc32_bzip2(bytes: &[u8]) -> u32 {
    let mut c = Crc32::new();
    c.update(bytes);
    c.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn check_value() {
        assert_eq!(crc32_bzip2(b"123456789"), 0xFC89_1918);
    }

    #[test]
    fn qread_vector_from_doc() {
        let hdr = [0xFF, 0xC0, 0x04, 0x40, 0xFF, 0xD0, 0, 0, 0, 0, 0, 4];
        assert_eq!(crc32_bzip2(&hdr), 0x9111_E555);
    }

    #[test]
    fn incremental_equals_oneshot() {
        let data: Vec<u8> = (0..=255u8).collect();
        let mut c = Crc32::new();
        c.update(&data[..100]);
        c.update(&data[100..]);
        assert_eq!(c.finish(), crc32_bzip2(&data));
    }
}
