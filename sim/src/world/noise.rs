//! Seeded noise: every random draw of the world comes from a [`ChaCha8Rng`] seeded from the
//! world's seed and a stream number, so a run is reproducible from its seed alone.

use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};

/// Isotropic Gaussian pose noise: each position axis has standard deviation `position_std` (m),
/// and the rotation is `exp(ω)` with each component of `ω` of standard deviation `rotation_std`
/// (rad).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct PoseNoise {
    /// Standard deviation per position axis, m.
    pub position_std: f64,
    /// Standard deviation per rotation axis, rad.
    pub rotation_std: f64,
}

impl PoseNoise {
    /// Noise from a position std in mm and a rotation std in degrees (a convenience for configs
    /// written in the report's units).
    pub fn from_mm_deg(position_mm: f64, rotation_deg: f64) -> Self {
        Self {
            position_std: position_mm * 1e-3,
            rotation_std: rotation_deg.to_radians(),
        }
    }

    pub(crate) fn is_valid(&self) -> bool {
        self.position_std.is_finite()
            && self.position_std >= 0.0
            && self.rotation_std.is_finite()
            && self.rotation_std >= 0.0
    }
}

/// A seeded random source (one per independent noise process of the world).
#[derive(Debug, Clone)]
pub struct SeededNoise {
    rng: ChaCha8Rng,
}

impl SeededNoise {
    /// The noise stream `stream` of seed `seed`: different streams of one seed are independent.
    pub fn new(seed: u64, stream: u64) -> Self {
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        rng.set_stream(stream);
        Self { rng }
    }

    /// A normal draw with mean 0 and standard deviation `std`.
    pub fn gauss(&mut self, std: f64) -> f64 {
        let z: f64 = self.rng.sample(StandardNormal);
        z * std
    }

    /// A uniform draw in `[-half, half]` (0 when `half` is not positive).
    pub fn uniform(&mut self, half: f64) -> f64 {
        if half > 0.0 {
            self.rng.random_range(-half..=half)
        } else {
            0.0
        }
    }

    /// A Gaussian vector with `std` per axis.
    pub fn vector(&mut self, std: f64) -> Vector3<f64> {
        Vector3::new(self.gauss(std), self.gauss(std), self.gauss(std))
    }

    /// A pose drawn from `noise` (see [`PoseNoise`]).
    pub fn pose(&mut self, noise: &PoseNoise) -> Isometry3<f64> {
        let t = self.vector(noise.position_std);
        let w = self.vector(noise.rotation_std);
        Isometry3::from_parts(Translation3::from(t), UnitQuaternion::from_scaled_axis(w))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn streams_are_reproducible_and_independent() {
        let mut a = SeededNoise::new(7, 1);
        let mut b = SeededNoise::new(7, 1);
        let mut c = SeededNoise::new(7, 2);
        let xa: Vec<f64> = (0..5).map(|_| a.gauss(1.0)).collect();
        let xb: Vec<f64> = (0..5).map(|_| b.gauss(1.0)).collect();
        let xc: Vec<f64> = (0..5).map(|_| c.gauss(1.0)).collect();
        assert_eq!(xa, xb);
        assert_ne!(xa, xc);
    }

    #[test]
    fn gaussian_std_is_right() {
        let mut n = SeededNoise::new(3, 0);
        let k = 20_000;
        let v: f64 = (0..k).map(|_| n.gauss(2.0).powi(2)).sum::<f64>() / k as f64;
        assert!((v.sqrt() - 2.0).abs() < 0.05, "{}", v.sqrt());
    }
}
