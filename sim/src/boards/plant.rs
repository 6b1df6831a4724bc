//! The physical world behind the simulated boards' registers.
//!
//! A simulated QLA/DQLA board only knows bits: DAC setpoints, ADC readings, encoder counters and
//! switch inputs. What those bits *mean* physically is supplied by a [`Plant`]: the board turns the
//! host's DAC setpoints into commanded motor currents (amperes) and the amplifier state into an
//! `amp_on` flag, hands them to the plant, steps the plant by the elapsed simulated time, and turns
//! what the plant senses back into register values:
//!
//! ```text
//!   host ──DAC bits──► board ──ActuatorCommand{current_a, amp_on}──► Plant::step(dt_s)
//!   host ◄─ADC/encoder bits── board ◄──ActuatorSense{encoder_counts, pot_v, current_a, …}── Plant::sense
//! ```
//!
//! Conversions used by the board (the QLA's nominal hardware scaling, `dvrk-protocol.md` §4):
//! DAC and current ADC are 16 bit over ±6.25 A (5242.88 bit/A, 0x8000 = 0 A); the pot ADC is 16 bit
//! over 0–4.5 V; encoder counts are quadrature counts (4 per line), reported by the board as a 24-bit
//! counter offset by 0x800000 from the last preload, with a sticky overflow bit.
//!
//! # Contract for implementors
//! - A plant covers a fixed number of actuators ([`Plant::actuators`]); the slices passed to
//!   [`Plant::step`] and [`Plant::sense`] have exactly that length. Actuator *i* of a plant is mapped
//!   by the caller (see `boards::Rig`) to some board channel; one plant may span several boards (a
//!   PSM's 7 actuators + spare channel span two QLAs or one DQLA).
//! - `step` must be deterministic: the same sequence of commands and `dt_s` values gives the same
//!   outputs. No wall clock, no unseeded randomness. `dt_s` may be 0 (then nothing should move) and
//!   may be large after an idle period (sub-step internally if your integrator needs it).
//! - When `amp_on` is false the amplifier produces no current: the plant should report
//!   `current_a ≈ 0` and apply no motor torque, whatever `current_a` is commanded.
//! - `sense` reports the state *after* the last `step`; it must not change the state.
//! - Plants are `Send` so a rig can be moved to a serving thread.
//!
//! The arm-physics model (a PSM with its cable coupling) implements this trait and is plugged in
//! with `Rig::attach_plant`; [`MotorInertiaPlant`] is the default used when nothing else is given.

/// What a board's amplifier delivers to one actuator during a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorCommand {
    /// Commanded motor current in amperes (from the DAC setpoint, ±6.25 A range).
    pub current_a: f64,
    /// Whether the amplifier is actually on (enabled, powered, not tripped, watchdog fine).
    pub amp_on: bool,
}

/// What the board's sensors read from one actuator.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ActuatorSense {
    /// Absolute encoder position in quadrature counts (the board applies preload and 24-bit wrap).
    pub encoder_counts: i64,
    /// Encoder velocity in counts per second (the board derives the period registers from it).
    pub encoder_velocity_cps: f64,
    /// Potentiometer voltage in volts (0–4.5 V is the ADC's range; values outside are clamped).
    pub pot_v: f64,
    /// Measured motor current in amperes (what the current ADC reads).
    pub current_a: f64,
    /// Home switch input (true = active).
    pub home: bool,
    /// Positive limit switch (true = active).
    pub pos_limit: bool,
    /// Negative limit switch (true = active).
    pub neg_limit: bool,
}

/// A simulated physical system driven by motor currents and observed through encoders, pots,
/// current sensors and switches. See the [module docs](self) for the contract.
pub trait Plant: Send {
    /// Number of actuators this plant simulates.
    fn actuators(&self) -> usize;

    /// Advance the plant by `dt_s` seconds with `commands` held constant over the step.
    ///
    /// `commands.len() == self.actuators()`; implementations may ignore extra entries and treat
    /// missing ones as "amplifier off".
    fn step(&mut self, commands: &[ActuatorCommand], dt_s: f64);

    /// Write the current sensor readings into `out` (`out.len() == self.actuators()`; extra
    /// entries are left untouched).
    fn sense(&self, out: &mut [ActuatorSense]);
}

impl<P: Plant + ?Sized> Plant for Box<P> {
    fn actuators(&self) -> usize {
        (**self).actuators()
    }
    fn step(&mut self, commands: &[ActuatorCommand], dt_s: f64) {
        (**self).step(commands, dt_s)
    }
    fn sense(&self, out: &mut [ActuatorSense]) {
        (**self).sense(out)
    }
}

/// Parameters of one actuator of the [`MotorInertiaPlant`] (SI units).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorParams {
    /// Motor torque constant, N·m/A.
    pub torque_constant_nm_per_a: f64,
    /// Rotor + reflected load inertia, kg·m².
    pub inertia_kg_m2: f64,
    /// Viscous damping, N·m·s/rad.
    pub damping_nm_s_per_rad: f64,
    /// Coulomb friction torque, N·m.
    pub coulomb_nm: f64,
    /// Current loop time constant of the amplifier, s (measured current follows the command).
    pub current_tau_s: f64,
    /// Encoder counts per motor radian (quadrature counts).
    pub counts_per_rad: f64,
    /// Pot voltage at position 0, V.
    pub pot_offset_v: f64,
    /// Pot gain, V/rad.
    pub pot_v_per_rad: f64,
    /// Position of the hard stops / limit switches, ±rad.
    pub limit_rad: f64,
    /// Home switch is active while |position| is below this, rad.
    pub home_window_rad: f64,
}

impl Default for MotorParams {
    /// A small dVRK-like brushed DC motor (Maxon RE-class) with a 2000-line encoder.
    fn default() -> Self {
        Self {
            torque_constant_nm_per_a: 0.0438,
            inertia_kg_m2: 1.0e-5,
            damping_nm_s_per_rad: 2.0e-5,
            coulomb_nm: 0.0,
            current_tau_s: 1.0e-4,
            counts_per_rad: 4.0 * 2000.0 / (2.0 * std::f64::consts::PI),
            pot_offset_v: 2.25,
            pot_v_per_rad: 0.05,
            limit_rad: 40.0,
            home_window_rad: 0.01,
        }
    }
}

/// Per-actuator state of the [`MotorInertiaPlant`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct MotorState {
    /// Motor position, rad.
    pub position_rad: f64,
    /// Motor velocity, rad/s.
    pub velocity_rad_s: f64,
    /// Current actually flowing, A.
    pub current_a: f64,
}

/// The default plant: independent DC motors driving pure inertias with viscous (and optional
/// Coulomb) friction, hard stops at ±`limit_rad`, a first-order current loop, a linear pot and
/// switches. Integrated with semi-implicit Euler in sub-steps of at most 100 µs.
#[derive(Debug, Clone)]
pub struct MotorInertiaPlant {
    params: Vec<MotorParams>,
    state: Vec<MotorState>,
}

impl MotorInertiaPlant {
    /// Maximum integration sub-step, s.
    pub const MAX_SUBSTEP_S: f64 = 1.0e-4;

    /// `n` identical actuators with [`MotorParams::default`], all at rest at position 0.
    pub fn new(n: usize) -> Self {
        Self::with_params(vec![MotorParams::default(); n])
    }

    /// One actuator per entry of `params`, all at rest at position 0.
    pub fn with_params(params: Vec<MotorParams>) -> Self {
        let state = vec![MotorState::default(); params.len()];
        Self { params, state }
    }

    /// Current state of every actuator.
    pub fn state(&self) -> &[MotorState] {
        &self.state
    }

    /// Overwrite the state of actuator `i` (e.g. to start away from zero). Out-of-range `i` is
    /// ignored.
    pub fn set_state(&mut self, i: usize, s: MotorState) {
        if let Some(slot) = self.state.get_mut(i) {
            *slot = s;
        }
    }
}

impl Plant for MotorInertiaPlant {
    fn actuators(&self) -> usize {
        self.params.len()
    }

    fn step(&mut self, commands: &[ActuatorCommand], dt_s: f64) {
        if dt_s.is_nan() || dt_s <= 0.0 || !dt_s.is_finite() {
            return;
        }
        let n_sub = (dt_s / Self::MAX_SUBSTEP_S - 1e-9).ceil().clamp(1.0, 1.0e7) as u64;
        let h = dt_s / n_sub as f64;
        for (i, (p, s)) in self.params.iter().zip(self.state.iter_mut()).enumerate() {
            let cmd = commands.get(i).copied().unwrap_or_default();
            let target = if cmd.amp_on && cmd.current_a.is_finite() {
                cmd.current_a
            } else {
                0.0
            };
            let alpha = if p.current_tau_s > 0.0 {
                (h / p.current_tau_s).min(1.0)
            } else {
                1.0
            };
            for _ in 0..n_sub {
                s.current_a += alpha * (target - s.current_a);
                let mut torque = p.torque_constant_nm_per_a * s.current_a
                    - p.damping_nm_s_per_rad * s.velocity_rad_s;
                if p.coulomb_nm > 0.0 {
                    if s.velocity_rad_s.abs() > 1e-9 {
                        torque -= p.coulomb_nm * s.velocity_rad_s.signum();
                    } else if torque.abs() <= p.coulomb_nm {
                        torque = 0.0;
                    } else {
                        torque -= p.coulomb_nm * torque.signum();
                    }
                }
                if p.inertia_kg_m2 > 0.0 {
                    s.velocity_rad_s += h * torque / p.inertia_kg_m2;
                }
                s.position_rad += h * s.velocity_rad_s;
                if s.position_rad > p.limit_rad {
                    s.position_rad = p.limit_rad;
                    s.velocity_rad_s = s.velocity_rad_s.min(0.0);
                } else if s.position_rad < -p.limit_rad {
                    s.position_rad = -p.limit_rad;
                    s.velocity_rad_s = s.velocity_rad_s.max(0.0);
                }
            }
        }
    }

    fn sense(&self, out: &mut [ActuatorSense]) {
        for ((p, s), o) in self.params.iter().zip(&self.state).zip(out.iter_mut()) {
            *o = ActuatorSense {
                encoder_counts: (s.position_rad * p.counts_per_rad).round() as i64,
                encoder_velocity_cps: s.velocity_rad_s * p.counts_per_rad,
                pot_v: p.pot_offset_v + p.pot_v_per_rad * s.position_rad,
                current_a: s.current_a,
                home: s.position_rad.abs() < p.home_window_rad,
                pos_limit: s.position_rad >= p.limit_rad,
                neg_limit: s.position_rad <= -p.limit_rad,
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn motor_accelerates_with_current_and_not_without_amp() {
        let mut p = MotorInertiaPlant::new(2);
        let cmd = [
            ActuatorCommand {
                current_a: 0.5,
                amp_on: true,
            },
            ActuatorCommand {
                current_a: 0.5,
                amp_on: false,
            },
        ];
        for _ in 0..100 {
            p.step(&cmd, 1e-3);
        }
        let mut out = [ActuatorSense::default(); 2];
        p.sense(&mut out);
        assert!(out[0].encoder_counts > 1000, "{:?}", out[0]);
        assert!((out[0].current_a - 0.5).abs() < 1e-6);
        assert_eq!(out[1].encoder_counts, 0);
        assert_eq!(out[1].current_a, 0.0);
        assert!(out[1].home);
    }

    #[test]
    fn deterministic_and_substep_independent_enough() {
        let cmd = [ActuatorCommand {
            current_a: -0.2,
            amp_on: true,
        }];
        let mut a = MotorInertiaPlant::new(1);
        let mut b = MotorInertiaPlant::new(1);
        for _ in 0..10 {
            a.step(&cmd, 1e-3);
        }
        b.step(&cmd, 1e-2);
        let (sa, sb) = (a.state()[0], b.state()[0]);
        assert!((sa.position_rad - sb.position_rad).abs() < 1e-9 * (1.0 + sa.position_rad.abs()));
        assert!(a.state()[0].position_rad < 0.0);
    }
}
