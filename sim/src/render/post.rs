//! Sensor effects applied to a finished image: gain, vignetting, read and shot noise.

use super::colour::{gaussian_table, WyRand};
use super::raster::View;
use super::scene::SensorModel;

/// Per-pixel vignetting factors of one camera (1 at the principal point).
pub(crate) fn vignette(view: &View, strength: f32) -> Vec<f32> {
    let k = &view.model.intrinsics;
    // normalised by the distance to the farthest corner
    let rc2 = {
        let dx = k.cx.max(view.w as f64 - 1.0 - k.cx);
        let dy = k.cy.max(view.h as f64 - 1.0 - k.cy);
        (dx * dx + dy * dy).max(1.0)
    };
    let mut out = Vec::with_capacity(view.len());
    for v in 0..view.h {
        for u in 0..view.w {
            let du = u as f64 - k.cx;
            let dv = v as f64 - k.cy;
            let rho2 = ((du * du + dv * dv) / rc2) as f32;
            out.push(1.0 - strength * (0.6 * rho2 + 0.4 * rho2 * rho2));
        }
    }
    out
}

/// Vignetting factors as Q15 fixed point (32768 = 1).
pub(crate) fn vignette_q15(vig: &[f32]) -> Vec<u16> {
    vig.iter()
        .map(|&v| (v.clamp(0.0, 1.0) * 32768.0).round().min(65535.0) as u16)
        .collect()
}

/// Applies the sensor to `rgb` in place: `value · gain · vignette + noise`, `gain` in sRGB
/// terms (already raised to 1/2.2), noise from `noise_seed`. Integer arithmetic: gain and
/// vignetting in Q8, noise in 1/16 of a standard deviation.
pub(crate) fn apply(
    rgb: &mut [u8],
    vig_q15: &[u16],
    gain: f32,
    sensor: &SensorModel,
    noise_seed: u64,
) {
    // noise standard deviation per signal level, Q4
    let mut sigma = [0i32; 256];
    for (v, s) in sigma.iter_mut().enumerate() {
        let sd = (sensor.read_noise * sensor.read_noise + sensor.shot_noise * v as f32).sqrt();
        *s = (sd * 16.0).round().min(4000.0) as i32;
    }
    let noisy = sigma.iter().any(|&s| s > 0);
    let gain_q8 = (gain * 256.0).round().clamp(0.0, 65535.0) as u32;
    if !noisy && gain_q8 == 256 && vig_q15.iter().all(|&v| v == 32768) {
        return;
    }
    let table = noise_table_q4();
    let mut rng = WyRand(noise_seed);
    if noisy {
        // four 16-bit noise-table indices per random word
        let mut r = 0u64;
        let mut left = 0;
        for (p, &vq) in rgb.chunks_exact_mut(3).zip(vig_q15.iter()) {
            let f = ((vq as u32 * gain_q8) >> 15) as i32;
            for c in p.iter_mut() {
                if left == 0 {
                    r = rng.next_u64();
                    left = 4;
                }
                let n = table[(r & 0xffff) as usize] as i32;
                r >>= 16;
                left -= 1;
                let v = *c as i32;
                let y = (v * f + sigma[*c as usize] * n + 128) >> 8;
                *c = y.clamp(0, 255) as u8;
            }
        }
    } else {
        for (p, &vq) in rgb.chunks_exact_mut(3).zip(vig_q15.iter()) {
            let f = (vq as u32 * gain_q8) >> 15;
            for c in p.iter_mut() {
                *c = ((*c as u32 * f + 128) >> 8).min(255) as u8;
            }
        }
    }
}

/// 65536 standard normal samples in 1/16 units (clamped to ±7.9 σ).
fn noise_table_q4() -> &'static [i8; 65536] {
    static T: std::sync::OnceLock<Box<[i8; 65536]>> = std::sync::OnceLock::new();
    T.get_or_init(|| {
        let g = gaussian_table();
        let mut t = Box::new([0i8; 65536]);
        for (o, &x) in t.iter_mut().zip(g.iter()) {
            *o = (x * 16.0).round().clamp(-127.0, 127.0) as i8;
        }
        t
    })
}
