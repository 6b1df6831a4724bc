//! CRC-32/BZIP2: polynomial 0x04C11DB7, MSB first, init 0xFFFFFFFF, final XOR 0xFFFFFFFF.
//!
//! This is the IEEE-1394 header/data CRC as the boards and the host library compute it, over the
//! big-endian bytes of the quadlets. Check value: `crc32_bzip2(b"123456789") == 0xFC891918`.

const POLY: u32 = 0x04C1_1DB7;

/// `TABLES[0]` is the byte-wise table (the CRC of byte `i` shifted in); `TABLES[k][i]` is the
/// CRC of byte `i` followed by `k` zero bytes, for slicing-by-8 (8 bytes per step).
const fn make_tables() -> [[u32; 256]; 8] {
    let mut t = [[0u32; 256]; 8];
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
        t[0][i] = c;
        i += 1;
    }
    let mut k = 1;
    while k < 8 {
        let mut i = 0;
        while i < 256 {
            let prev = t[k - 1][i];
            t[k][i] = (prev << 8) ^ t[0][(prev >> 24) as usize];
            i += 1;
        }
        k += 1;
    }
    t
}

static TABLES: [[u32; 256]; 8] = make_tables();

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
    ///
    /// Performance: slicing-by-8 (8 KiB of tables), ≈ 1 cycle per byte against ≈ 4–5 for the
    /// byte-wise table; the tail of fewer than 8 bytes goes byte-wise.
    pub fn update(&mut self, bytes: &[u8]) {
        let t = &TABLES;
        let mut c = self.state;
        let mut chunks = bytes.chunks_exact(8);
        for b in &mut chunks {
            let hi = c ^ u32::from_be_bytes([b[0], b[1], b[2], b[3]]);
            c = t[7][(hi >> 24) as usize]
                ^ t[6][((hi >> 16) & 0xFF) as usize]
                ^ t[5][((hi >> 8) & 0xFF) as usize]
                ^ t[4][(hi & 0xFF) as usize]
                ^ t[3][b[4] as usize]
                ^ t[2][b[5] as usize]
                ^ t[1][b[6] as usize]
                ^ t[0][b[7] as usize];
        }
        for &b in chunks.remainder() {
            c = (c << 8) ^ t[0][((c >> 24) as u8 ^ b) as usize];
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

    /// The definition, one bit at a time: the reference the table CRC is checked against.
    fn crc32_bzip2_bitwise(bytes: &[u8]) -> u32 {
        let mut c = 0xFFFF_FFFFu32;
        for &b in bytes {
            c ^= (b as u32) << 24;
            for _ in 0..8 {
                c = if c & 0x8000_0000 != 0 {
                    (c << 1) ^ POLY
                } else {
                    c << 1
                };
            }
        }
        c ^ 0xFFFF_FFFF
    }

    /// The byte-wise table CRC this module used before slicing-by-8 (session 4's).
    fn crc32_bzip2_bytewise(bytes: &[u8]) -> u32 {
        let mut c = 0xFFFF_FFFFu32;
        for &b in bytes {
            c = (c << 8) ^ TABLES[0][((c >> 24) as u8 ^ b) as usize];
        }
        c ^ 0xFFFF_FFFF
    }

    #[test]
    fn reference_check_value() {
        assert_eq!(crc32_bzip2_bitwise(b"123456789"), 0xFC89_1918);
    }

    proptest::proptest! {
        #[test]
        fn fast_equals_reference(data in proptest::collection::vec(proptest::num::u8::ANY, 0..600)) {
            let r = crc32_bzip2_bitwise(&data);
            proptest::prop_assert_eq!(crc32_bzip2(&data), r);
            proptest::prop_assert_eq!(crc32_bzip2_bytewise(&data), r);
        }

        #[test]
        fn incremental_fast_equals_reference(
            data in proptest::collection::vec(proptest::num::u8::ANY, 0..300),
            cuts in proptest::collection::vec(0usize..300, 0..5),
        ) {
            let mut cuts: Vec<usize> = cuts.into_iter().map(|k| k.min(data.len())).collect();
            cuts.sort_unstable();
            let mut c = Crc32::new();
            let mut at = 0;
            for k in cuts {
                c.update(&data[at..k]);
                at = k;
            }
            c.update(&data[at..]);
            proptest::prop_assert_eq!(c.finish(), crc32_bzip2_bitwise(&data));
        }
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
