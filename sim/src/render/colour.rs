//! Colour space helpers, procedural noise and the fast per-pixel random stream.

use std::sync::OnceLock;

/// sRGB (0..1) to linear light.
pub(crate) fn srgb_to_linear(c: f32) -> f32 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

/// Linear light to sRGB (0..1).
pub(crate) fn linear_to_srgb(c: f32) -> f32 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

pub(crate) fn rgb_to_linear(c: [f32; 3]) -> [f32; 3] {
    [
        srgb_to_linear(c[0]),
        srgb_to_linear(c[1]),
        srgb_to_linear(c[2]),
    ]
}

const ENCODE_STEPS: usize = 4096;

struct Luts {
    /// u8 sRGB → linear.
    decode: [f32; 256],
    /// linear (quantised to 1/4095) → u8 sRGB.
    encode: Vec<u8>,
}

fn luts() -> &'static Luts {
    static L: OnceLock<Luts> = OnceLock::new();
    L.get_or_init(|| {
        let mut decode = [0.0; 256];
        for (i, d) in decode.iter_mut().enumerate() {
            *d = srgb_to_linear(i as f32 / 255.0);
        }
        let encode = (0..=ENCODE_STEPS)
            .map(|i| {
                let l = i as f32 / ENCODE_STEPS as f32;
                (linear_to_srgb(l) * 255.0 + 0.5) as u8
            })
            .collect();
        Luts { decode, encode }
    })
}

/// Linear light to an 8-bit sRGB value (table look-up).
#[cfg(test)]
#[inline]
pub(crate) fn encode(l: f32) -> u8 {
    let i = (l.clamp(0.0, 1.0) * ENCODE_STEPS as f32 + 0.5) as usize;
    luts().encode[i.min(ENCODE_STEPS)]
}

/// An 8-bit sRGB value to linear light (table look-up).
#[cfg(test)]
#[inline]
pub(crate) fn decode(v: u8) -> f32 {
    luts().decode[v as usize]
}

/// The encode/decode tables, borrowed once for a tight loop.
pub(crate) struct Codec {
    decode: &'static [f32; 256],
    encode: &'static [u8],
}

impl Codec {
    pub(crate) fn get() -> Self {
        let l = luts();
        Self {
            decode: &l.decode,
            encode: &l.encode,
        }
    }
    #[inline]
    pub(crate) fn encode(&self, l: f32) -> u8 {
        let i = (l.clamp(0.0, 1.0) * ENCODE_STEPS as f32 + 0.5) as usize;
        self.encode[i.min(ENCODE_STEPS)]
    }
    #[inline]
    pub(crate) fn decode(&self, v: u8) -> f32 {
        self.decode[v as usize]
    }
}

/// HSV (h in degrees 0..360, s and v in 0..1) to RGB (0..1).
pub(crate) fn hsv_to_rgb(h: f32, s: f32, v: f32) -> [f32; 3] {
    let h = h.rem_euclid(360.0) / 60.0;
    let c = v * s;
    let x = c * (1.0 - ((h % 2.0) - 1.0).abs());
    let (r, g, b) = match h as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [r + m, g + m, b + m]
}

/// RGB (0..255) to HSV as OpenCV defines it for 8-bit images: H in 0..180 (degrees / 2),
/// S and V in 0..255.
pub fn rgb8_to_hsv_opencv(p: [u8; 3]) -> [f32; 3] {
    let [r, g, b] = p.map(|c| c as f32);
    let v = r.max(g).max(b);
    let min = r.min(g).min(b);
    let s = if v > 0.0 { 255.0 * (v - min) / v } else { 0.0 };
    let d = v - min;
    let h = if d <= 0.0 {
        0.0
    } else if v == r {
        60.0 * (g - b) / d
    } else if v == g {
        120.0 + 60.0 * (b - r) / d
    } else {
        240.0 + 60.0 * (r - g) / d
    };
    [h.rem_euclid(360.0) / 2.0, s, v]
}

/// SplitMix64 finaliser: a good 64-bit hash of `x`.
#[inline]
pub(crate) fn mix64(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// wyrand: a fast 64-bit generator for per-pixel noise indices.
#[derive(Debug, Clone)]
pub(crate) struct WyRand(pub(crate) u64);

impl WyRand {
    #[inline]
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0xa076_1d64_78bd_642f);
        let t = (self.0 as u128).wrapping_mul((self.0 ^ 0xe703_7ed1_a0b4_28db) as u128);
        ((t >> 64) as u64) ^ (t as u64)
    }
}

/// Lattice value in [0, 1) at integer coordinates.
#[inline]
fn lattice(seed: u64, ix: i64, iy: i64) -> f32 {
    let h = mix64(seed ^ mix64((ix as u64).wrapping_mul(0x9E37) ^ (iy as u64).rotate_left(29)));
    (h >> 40) as f32 / (1u64 << 24) as f32
}

/// Smooth 2D value noise in [0, 1) with unit lattice spacing.
pub(crate) fn value_noise(seed: u64, x: f64, y: f64) -> f32 {
    let fx = x.floor();
    let fy = y.floor();
    let (ix, iy) = (fx as i64, fy as i64);
    let tx = (x - fx) as f32;
    let ty = (y - fy) as f32;
    let sx = tx * tx * (3.0 - 2.0 * tx);
    let sy = ty * ty * (3.0 - 2.0 * ty);
    let a = lattice(seed, ix, iy);
    let b = lattice(seed, ix + 1, iy);
    let c = lattice(seed, ix, iy + 1);
    let d = lattice(seed, ix + 1, iy + 1);
    let top = a + (b - a) * sx;
    let bottom = c + (d - c) * sx;
    top + (bottom - top) * sy
}

/// Fractal value noise (octaves of `value_noise`), roughly in [0, 1), feature size `scale` m.
pub(crate) fn fbm(seed: u64, x: f64, y: f64, scale: f64, octaves: u32) -> f32 {
    let mut sum = 0.0;
    let mut amp = 0.5;
    let mut freq = 1.0 / scale;
    let mut norm = 0.0;
    for o in 0..octaves {
        sum += amp * value_noise(seed.wrapping_add(o as u64 * 7919), x * freq, y * freq);
        norm += amp;
        amp *= 0.5;
        freq *= 2.0;
    }
    sum / norm
}

/// A fixed table of standard normal samples (deterministic: Box–Muller on a fixed hash stream).
pub(crate) fn gaussian_table() -> &'static [f32] {
    static T: OnceLock<Vec<f32>> = OnceLock::new();
    T.get_or_init(|| {
        let n = 1 << 16;
        let mut out = Vec::with_capacity(n);
        let mut rng = WyRand(0x005e_ed0f_9a55);
        while out.len() < n {
            let u1 = ((rng.next_u64() >> 11) as f64 + 0.5) / (1u64 << 53) as f64;
            let u2 = ((rng.next_u64() >> 11) as f64) / (1u64 << 53) as f64;
            let r = (-2.0 * u1.ln()).sqrt();
            let a = std::f64::consts::TAU * u2;
            out.push((r * a.cos()) as f32);
            out.push((r * a.sin()) as f32);
        }
        out.truncate(n);
        out
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn srgb_round_trip() {
        for i in 0..=255u8 {
            assert_eq!(encode(decode(i)), i);
        }
    }

    #[test]
    fn hsv_round_trip() {
        let rgb = hsv_to_rgb(50.0, 0.9, 0.8);
        let px = rgb.map(|c| (c * 255.0).round() as u8);
        let hsv = rgb8_to_hsv_opencv(px);
        assert!((hsv[0] - 25.0).abs() < 1.0, "{hsv:?}");
        assert!((hsv[1] - 0.9 * 255.0).abs() < 3.0);
        assert!((hsv[2] - 0.8 * 255.0).abs() < 1.0);
    }

    #[test]
    fn gaussian_table_is_standard() {
        let t = gaussian_table();
        let n = t.len() as f64;
        let mean = t.iter().map(|&x| x as f64).sum::<f64>() / n;
        let var = t.iter().map(|&x| (x as f64 - mean).powi(2)).sum::<f64>() / n;
        assert!(mean.abs() < 0.02, "{mean}");
        assert!((var - 1.0).abs() < 0.03, "{var}");
    }

    #[test]
    fn value_noise_is_bounded_and_continuous() {
        let a = value_noise(1, 3.2, 4.7);
        let b = value_noise(1, 3.2 + 1e-4, 4.7);
        assert!((0.0..1.0).contains(&a));
        assert!((a - b).abs() < 1e-3);
        assert_ne!(value_noise(1, 3.2, 4.7), value_noise(2, 3.2, 4.7));
    }
}
