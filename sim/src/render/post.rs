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

/// Applies the sensor to `rgb` in place: `value · gain · vignette + noise`, `gain` in sRGB
/// terms (already raised to 1/2.2), noise from `noise_seed`.
pub(crate) fn apply(rgb: &mut [u8], vig: &[f32], gain: f32, sensor: &SensorModel, noise_seed: u64) {
    let mut sigma = [0.0f32; 256];
    for (v, s) in sigma.iter_mut().enumerate() {
        *s = (sensor.read_noise * sensor.read_noise + sensor.shot_noise * v as f32).sqrt();
    }
    let noisy = sensor.read_noise > 0.0 || sensor.shot_noise > 0.0;
    let table = &gaussian_table()[..4096];
    let mask = 4095;
    let mut rng = WyRand(noise_seed);
    if !noisy && gain == 1.0 && vig.iter().all(|&v| v == 1.0) {
        return;
    }
    if noisy {
        // five 12-bit noise indices per random word
        let mut r = 0u64;
        let mut left = 0;
        for (p, &vg) in rgb.chunks_exact_mut(3).zip(vig.iter()) {
            let f = gain * vg;
            for c in p.iter_mut() {
                if left == 0 {
                    r = rng.next_u64();
                    left = 5;
                }
                let n = table[(r as usize) & mask];
                r >>= 12;
                left -= 1;
                let x = *c as f32 * f + sigma[*c as usize] * n + 0.5;
                *c = x.clamp(0.0, 255.0) as u8;
            }
        }
    } else {
        for (p, &vg) in rgb.chunks_exact_mut(3).zip(vig.iter()) {
            let f = gain * vg;
            for c in p.iter_mut() {
                *c = (*c as f32 * f + 0.5).clamp(0.0, 255.0) as u8;
            }
        }
    }
}
