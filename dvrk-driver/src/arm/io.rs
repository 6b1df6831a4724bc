//! Unit conversions, in one place: board counts and bits ↔ SI, actuators ↔ joints.
//!
//! The board layer speaks raw values (encoder counts, 16-bit ADC/DAC bits); everything above
//! speaks SI. [`ArmIo`] holds the per-actuator linear maps of an [`ArmConfig`] and the coupling
//! matrix `C` (`q = C·a`), its inverse and the effort maps (`τ_a = Cᵀ·τ_q`, by virtual work).
//! Nothing here allocates after [`ArmIo::new`].
//!
//! ```
//! use dvrk_driver::arm::{config::ArmConfig, io::ArmIo};
//! let io = ArmIo::new(&ArmConfig::psm_default("PSM1", 0, 1));
//! // 1000 encoder counts on the yaw actuator
//! let pos = io.encoder_position(0, 1000);
//! assert!((pos - 1000.0 * -7.7227e-6).abs() < 1e-6);
//! // disks → joints → disks
//! let a = [0.1, 0.2, 0.05, 0.3, -0.2, 0.4, 0.1];
//! let (mut q, mut back) = ([0.0; 7], [0.0; 7]);
//! io.actuator_to_joint(&a, &mut q);
//! io.joint_to_actuator(&q, &mut back);
//! assert!(a.iter().zip(&back).all(|(x, y)| (x - y).abs() < 1e-12));
//! ```

use super::config::{ActuatorConfig, ArmConfig, MAX_ACTUATORS};

/// Encoder counter mid-range (the value a preload of position 0 writes).
pub const ENC_MIDRANGE: i64 = 0x80_0000;

type Mat = [[f64; MAX_ACTUATORS]; MAX_ACTUATORS];

/// The conversions of one arm. See the [module docs](self).
#[derive(Debug, Clone, PartialEq)]
pub struct ArmIo {
    n: usize,
    act: [Option<ActuatorConfig>; MAX_ACTUATORS],
    c: Mat,
    c_inv: Mat,
}

fn invert(m: &Mat, n: usize) -> Mat {
    let d = nalgebra::DMatrix::from_fn(n, n, |r, c| m[r][c]);
    let inv = d
        .try_inverse()
        .unwrap_or_else(|| nalgebra::DMatrix::identity(n, n));
    let mut out = [[0.0; MAX_ACTUATORS]; MAX_ACTUATORS];
    for (r, row) in out.iter_mut().enumerate().take(n) {
        for (c, v) in row.iter_mut().enumerate().take(n) {
            *v = inv[(r, c)];
        }
    }
    out
}

impl ArmIo {
    /// Builds the conversions of a validated config (an invalid coupling falls back to the
    /// identity; [`ArmConfig::validate`] rejects those first).
    pub fn new(cfg: &ArmConfig) -> Self {
        let n = cfg.actuators.len().min(MAX_ACTUATORS);
        let mut act = [None; MAX_ACTUATORS];
        for (slot, a) in act.iter_mut().zip(&cfg.actuators) {
            *slot = Some(*a);
        }
        let mut c = [[0.0; MAX_ACTUATORS]; MAX_ACTUATORS];
        for (r, row) in cfg.coupling.iter().enumerate().take(n) {
            for (k, v) in row.iter().enumerate().take(n) {
                c[r][k] = *v;
            }
        }
        let c_inv = invert(&c, n);
        Self { n, act, c, c_inv }
    }

    /// Number of actuators (= joints incl. the jaw).
    pub fn len(&self) -> usize {
        self.n
    }

    /// Whether there are no actuators.
    pub fn is_empty(&self) -> bool {
        self.n == 0
    }

    fn a(&self, i: usize) -> &ActuatorConfig {
        // `i < n` is the caller's contract (indices come from loops over `len()`); out of range
        // falls back to the first actuator rather than panicking.
        self.act
            .get(i)
            .and_then(|a| a.as_ref())
            .or(self.act[0].as_ref())
            .expect("ArmIo has at least one actuator")
    }

    /// Actuator position (rad or m) from a signed encoder count (register value − 0x800000).
    #[inline]
    pub fn encoder_position(&self, i: usize, counts: i64) -> f64 {
        self.a(i).encoder.apply(counts as f64)
    }

    /// Signed count from a 24-bit encoder register value.
    #[inline]
    pub fn encoder_counts(raw24: u32) -> i64 {
        (raw24 & 0xFF_FFFF) as i64 - ENC_MIDRANGE
    }

    /// Encoder preload register value (24 bit) that makes actuator `i` read `position`.
    pub fn encoder_preload(&self, i: usize, position: f64) -> u32 {
        let c = self.a(i).encoder.invert(position).round();
        let c = if c.is_finite() { c as i64 } else { 0 };
        (c + ENC_MIDRANGE).clamp(0, 0xFF_FFFF) as u32
    }

    /// DAC bits for a commanded current (A), clipped to the actuator's max current and the
    /// 16-bit range.
    #[inline]
    pub fn dac_bits(&self, i: usize, amps: f64) -> u16 {
        let a = self.a(i);
        let amps = if amps.is_finite() {
            amps.clamp(-a.max_current, a.max_current)
        } else {
            0.0
        };
        a.dac.apply(amps).round().clamp(0.0, 65535.0) as u16
    }

    /// Measured current (A) from ADC bits.
    #[inline]
    pub fn adc_current(&self, i: usize, bits: u16) -> f64 {
        self.a(i).adc.apply(bits as f64)
    }

    /// Pot voltage (V) from pot ADC bits.
    #[inline]
    pub fn pot_volts(&self, i: usize, bits: u16) -> f64 {
        self.a(i).pot_bits_to_volts.apply(bits as f64)
    }

    /// Actuator position from the pot (rad or m) from pot ADC bits.
    #[inline]
    pub fn pot_position(&self, i: usize, bits: u16) -> f64 {
        self.a(i)
            .pot_volts_to_position
            .apply(self.pot_volts(i, bits))
    }

    /// Current (A) for an actuator effort (N·m or N), not clipped.
    #[inline]
    pub fn effort_to_current(&self, i: usize, effort: f64) -> f64 {
        effort * self.a(i).effort_to_current
    }

    /// Actuator effort (N·m or N) for a current (A).
    #[inline]
    pub fn current_to_effort(&self, i: usize, amps: f64) -> f64 {
        amps / self.a(i).effort_to_current
    }

    /// Max current of actuator `i`, A.
    pub fn max_current(&self, i: usize) -> f64 {
        self.a(i).max_current
    }

    /// The actuator configs.
    pub fn actuator(&self, i: usize) -> &ActuatorConfig {
        self.a(i)
    }

    fn mul(m: &Mat, n: usize, x: &[f64], y: &mut [f64], transpose: bool) {
        for r in 0..n.min(y.len()) {
            let mut s = 0.0;
            for k in 0..n.min(x.len()) {
                s += if transpose { m[k][r] } else { m[r][k] } * x[k];
            }
            y[r] = s;
        }
    }

    /// Joint positions `q = C·a`.
    pub fn actuator_to_joint(&self, a: &[f64], q: &mut [f64]) {
        Self::mul(&self.c, self.n, a, q, false);
    }

    /// Actuator positions `a = C⁻¹·q`.
    pub fn joint_to_actuator(&self, q: &[f64], a: &mut [f64]) {
        Self::mul(&self.c_inv, self.n, q, a, false);
    }

    /// Actuator efforts `τ_a = Cᵀ·τ_q`.
    pub fn joint_effort_to_actuator(&self, tq: &[f64], ta: &mut [f64]) {
        Self::mul(&self.c, self.n, tq, ta, true);
    }

    /// Joint efforts `τ_q = C⁻ᵀ·τ_a`.
    pub fn actuator_effort_to_joint(&self, ta: &[f64], tq: &mut [f64]) {
        Self::mul(&self.c_inv, self.n, ta, tq, true);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn counts_and_bits_round_trip_and_match_the_document() {
        let cfg = ArmConfig::psm_default("PSM1", 0, 1);
        let io = ArmIo::new(&cfg);
        for i in 0..io.len() {
            for pos in [-0.5, 0.0, 0.01, 0.2] {
                let raw = io.encoder_preload(i, pos);
                let back = io.encoder_position(i, ArmIo::encoder_counts(raw));
                let q = cfg.actuators[i].encoder.scale.abs();
                assert!((back - pos).abs() <= q, "act {i}: {pos} → {back}");
            }
            // zero current → the calibrated DAC offset; feedback of that offset → ~0 A
            let b = io.dac_bits(i, 0.0);
            assert_eq!(b as f64, cfg.actuators[i].dac.offset.round());
            assert!(io.adc_current(i, b).abs() < 0.05, "act {i}");
        }
        // yaw (PSM1 28007's IO file): 1 A → −5242.88 bits from the calibrated zero; clipped at
        // 1.34 A
        let dac = cfg.actuators[0].dac;
        assert_eq!(dac.scale, -5242.88);
        assert_eq!(io.dac_bits(0, 1.0), (dac.offset + dac.scale).round() as u16);
        assert_eq!(io.dac_bits(0, 10.0), io.dac_bits(0, 1.34));
        assert_eq!(io.dac_bits(0, f64::NAN), dac.offset.round() as u16);
        // pot: the voltage the file maps to 0 rad reads ~0 rad
        let p = cfg.actuators[0].pot_volts_to_position;
        let bits = (-p.offset / p.scale / cfg.actuators[0].pot_bits_to_volts.scale).round() as u16;
        assert!(io.pot_position(0, bits).abs() < 1e-3);
    }

    #[test]
    fn coupling_matches_the_document_and_efforts_do_virtual_work() {
        let io = ArmIo::new(&ArmConfig::psm_default("PSM1", 0, 1));
        let a = [0.0, 0.0, 0.0, 1.0, 0.5, 0.2, -0.3];
        let mut q = [0.0; 7];
        io.actuator_to_joint(&a, &mut q);
        assert!((q[3] - -1.5632).abs() < 1e-12);
        assert!((q[4] - 0.5 * 1.0186).abs() < 1e-12);
        assert!((q[5] - (-0.8306 * 0.5 + 0.6089 * 0.2 + 0.6089 * -0.3)).abs() < 1e-12);
        assert!((q[6] - (-1.2177 * 0.2 + 1.2177 * -0.3)).abs() < 1e-12);
        // power is the same in both spaces: τ_qᵀ q̇ = τ_aᵀ ȧ
        let tq = [0.3, -0.2, 1.0, 0.05, -0.02, 0.04, 0.01];
        let mut ta = [0.0; 7];
        io.joint_effort_to_actuator(&tq, &mut ta);
        let pq: f64 = tq.iter().zip(&q).map(|(t, v)| t * v).sum();
        let pa: f64 = ta.iter().zip(&a).map(|(t, v)| t * v).sum();
        assert!((pq - pa).abs() < 1e-12);
        let mut tq2 = [0.0; 7];
        io.actuator_effort_to_joint(&ta, &mut tq2);
        assert!(tq.iter().zip(&tq2).all(|(x, y)| (x - y).abs() < 1e-12));
    }
}
