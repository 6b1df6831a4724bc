//! The arm's error sources, as a PSM has them, and the named error profiles of the main job
//! (`mts-sim run --errors none|today|report|2x-report`).
//!
//! A real PSM's reported tool pose is wrong by more than a constant offset: the error changes
//! with the pose, the load and the direction of the last motion. The [`PsmPlant`] models each
//! term in its physics (true joints vs what the encoders see), and the driver, which knows none
//! of them, computes its forward kinematics from the encoders:
//!
//! | term | where in the plant | `report` magnitude | source |
//! |---|---|---|---|
//! | constant joint offsets (today's) | `true = sensed + offset` on the 6 arm joints | 1 mm / 1° at the tip, 1σ per axis ([`joint_offsets`](crate::run::driver::joint_offsets)) | the calibration residual of a homed PSM; the report's "1 mm / 1°" level of the project so far |
//! | pot-to-encoder bias | the pots' calibration error (actuator space) biases the encoders at power-up (the driver's "bias from pots") | uniform within ±20 % of each actuator's pot tolerance from the IO config (yaw, pitch and wrist ±1°, insertion ±1 mm, disk 3 ±1.1°, disk 4 ±1.7°) | `potentiometers.tolerances` of the real `sawRobotIO1394` file `01-io-classic-PSM1-28007.json`: the driver accepts any bias inside the tolerance |
//! | cable compliance | `true = motor side − c·τ`, τ the joint torque the motors apply (from the currents): gravity on the first three joints, friction and squeeze on the cable-driven wrist and jaw | yaw / pitch 0.02 rad/(N·m), insertion 0.2 mm/N, wrist 3 rad/(N·m), jaw 0.03 rad/(N·m) | cable-driven surgical arms deflect by tenths of a millimetre under gravity and by degrees at the wrist (Kwartowitz et al. 2006, da Vinci absolute error ≈ 1 mm; Hwang et al. 2020 and Haghighipanah et al. 2016, wrist joint errors of degrees from cable stretch on the dVRK and RAVEN); values set so that Table 7.1 comes out in the report's range |
//! | backlash | a dead band (play) between the cable-driven joint and its disks: the joint lags the disks by up to half the band, on the side of the last motion | wrist (joints 4–6) 3°, jaw 1° | same sources: direction-dependent hysteresis of degrees on the tool's wrist; set with Table 7.1 |
//! | coupling-matrix error | the tool's true disk-to-joint coupling differs from the config's (`true = (C + δC)·a`): an error that grows with the wrist angles | each non-zero wrist/jaw coupling entry off by 3 % (1σ) | the coupling of `11-tool-LARGE_NEEDLE_DRIVER_400006.json` is nominal (same for every tool of the type), while cable routing and capstan radii vary by instrument |
//! | jaw zero offset | `true jaw = sensed + offset` (per instrument) | 1–2° in magnitude, random sign | the issue's ±1–2°: a tool's jaw zero is not calibrated per instrument |
//!
//! `2x-report` doubles every magnitude; `today` is the constant offsets alone (the project's
//! behaviour before this module: 1 mm / 1° kinematic and registration error, pots unbiased);
//! `none` is a perfect arm. The camera-to-robot registration error is part of the profile
//! ([`ProfileLevels::registration`]; `today` and `report`: 1 mm / 1°).
//!
//! Measured (the whole pipeline, `hil-tests/examples/tracking_table.rs`): see README and
//! BENCHMARKS.md, "Table 7.1".
//!
//! [`PsmPlant`]: super::PsmPlant

use super::PSM_ACTUATORS;
use dvrk_driver::arm::config::ArmConfig;
use nalgebra::Isometry3;
use rand::Rng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

/// Named error profiles of `mts-sim run --errors`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum, Default)]
pub enum ErrorProfile {
    /// A perfect arm and registration.
    None,
    /// Constant offsets only: 1 mm / 1° kinematic (joint offsets) and registration error.
    Today,
    /// The report's error sources (see the module docs), set so that Table 7.1 comes out in
    /// the report's range (the main job's default).
    #[default]
    Report,
    /// Every term of `report` doubled.
    #[value(name = "2x-report")]
    #[serde(rename = "2x-report")]
    TwoXReport,
}

impl ErrorProfile {
    /// The profile's magnitudes.
    pub fn levels(self) -> ProfileLevels {
        let deg = 1f64.to_radians();
        let k = match self {
            ErrorProfile::None => 0.0,
            ErrorProfile::Today => 1.0,
            ErrorProfile::Report => 1.0,
            ErrorProfile::TwoXReport => 2.0,
        };
        let constant = (k * 1.0e-3, k * deg);
        let arm = match self {
            ErrorProfile::None | ErrorProfile::Today => ArmErrorModel::default(),
            ErrorProfile::Report | ErrorProfile::TwoXReport => ArmErrorModel::report().scaled(k),
        };
        ProfileLevels {
            kinematic: constant,
            registration: constant,
            arm,
        }
    }

    /// The profile's name as on the command line.
    pub fn label(self) -> &'static str {
        match self {
            ErrorProfile::None => "none",
            ErrorProfile::Today => "today",
            ErrorProfile::Report => "report",
            ErrorProfile::TwoXReport => "2x-report",
        }
    }
}

/// What a profile sets.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ProfileLevels {
    /// Constant tool-tip error of each arm (1σ per axis), m and rad: joint offsets on the
    /// driver, one fixed pose error on ideal arms.
    pub kinematic: (f64, f64),
    /// Camera-to-robot registration error (1σ per axis), m and rad.
    pub registration: (f64, f64),
    /// The pose-varying terms.
    pub arm: ArmErrorModel,
}

/// The pose-varying error sources of one PSM (see the module docs for each term's source).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ArmErrorModel {
    /// Encoder bias from the pots: uniform within ± this fraction of each actuator's pot
    /// tolerance (IO config).
    pub pot_bias_fraction: f64,
    /// Cable compliance per joint (6 arm joints, jaw), rad/(N·m) or m/N.
    pub compliance: [f64; PSM_ACTUATORS],
    /// Backlash dead band per joint (full width), rad or m.
    pub backlash: [f64; PSM_ACTUATORS],
    /// Relative error (1σ) of each non-zero entry of the wrist and jaw rows (joints 4–7) of the
    /// coupling matrix.
    pub coupling_error: f64,
    /// Magnitude range of the jaw's zero offset, rad (uniform, random sign).
    pub jaw_zero_offset: (f64, f64),
}

impl Default for ArmErrorModel {
    /// No pose-varying error.
    fn default() -> Self {
        Self {
            pot_bias_fraction: 0.0,
            compliance: [0.0; PSM_ACTUATORS],
            backlash: [0.0; PSM_ACTUATORS],
            coupling_error: 0.0,
            jaw_zero_offset: (0.0, 0.0),
        }
    }
}

impl ArmErrorModel {
    /// The `report` profile's magnitudes (module docs).
    pub fn report() -> Self {
        let deg = 1f64.to_radians();
        Self {
            pot_bias_fraction: 0.2,
            compliance: [0.02, 0.02, 2.0e-4, 1.0, 1.0, 1.0, 0.03],
            backlash: [0.0, 0.0, 0.0, 2.0 * deg, 2.0 * deg, 2.0 * deg, 1.0 * deg],
            coupling_error: 0.02,
            jaw_zero_offset: (1.0 * deg, 2.0 * deg),
        }
    }

    /// Every magnitude times `k`.
    pub fn scaled(&self, k: f64) -> Self {
        Self {
            pot_bias_fraction: self.pot_bias_fraction * k,
            compliance: self.compliance.map(|c| c * k),
            backlash: self.backlash.map(|b| b * k),
            coupling_error: self.coupling_error * k,
            jaw_zero_offset: (self.jaw_zero_offset.0 * k, self.jaw_zero_offset.1 * k),
        }
    }

    /// Draws one arm's errors for the arm described by `io` (its pot tolerances and coupling).
    pub fn realise(&self, io: &ArmConfig, rng: &mut ChaCha8Rng) -> RealisedErrors {
        let mut pot_offset = [0.0; PSM_ACTUATORS];
        for (o, a) in pot_offset.iter_mut().zip(&io.actuators) {
            let half = self.pot_bias_fraction * a.pot_tolerance;
            if half > 0.0 {
                *o = rng.random_range(-half..=half);
            }
        }
        let mut coupling_delta = [[0.0; PSM_ACTUATORS]; PSM_ACTUATORS];
        if self.coupling_error > 0.0 {
            if let Ok(n) = Normal::new(0.0, self.coupling_error) {
                for (r, row) in io.coupling.iter().enumerate().take(PSM_ACTUATORS).skip(3) {
                    for (c, v) in row.iter().enumerate().take(PSM_ACTUATORS) {
                        if *v != 0.0 {
                            coupling_delta[r][c] = v * n.sample(rng);
                        }
                    }
                }
            }
        }
        let (lo, hi) = self.jaw_zero_offset;
        let jaw_zero_offset = if hi > 0.0 {
            let m = rng.random_range(lo.min(hi)..=hi);
            if rng.random::<bool>() {
                m
            } else {
                -m
            }
        } else {
            0.0
        };
        RealisedErrors {
            pot_offset,
            compliance: self.compliance,
            backlash: self.backlash,
            coupling_delta,
            jaw_zero_offset,
        }
    }
}

/// One arm's drawn errors, as the plant takes them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct RealisedErrors {
    /// Pot calibration error per actuator (the encoders' bias after biasing from the pots).
    pub pot_offset: [f64; PSM_ACTUATORS],
    /// Compliance per joint.
    pub compliance: [f64; PSM_ACTUATORS],
    /// Backlash per joint.
    pub backlash: [f64; PSM_ACTUATORS],
    /// True coupling minus the config's.
    pub coupling_delta: [[f64; PSM_ACTUATORS]; PSM_ACTUATORS],
    /// Jaw zero offset, rad.
    pub jaw_zero_offset: f64,
}

/// The same error sources on an arm without dynamics (the ideal-arm backend): from the pose
/// the arm reports, the joints it believes (inverse kinematics), then the true joints by the
/// terms that do not need dynamics — the pots' bias of the encoders, the coupling's error,
/// the first three joints' cable stretch under gravity (the motors hold the arm against it at
/// rest: τ = −gravity, [`Gravity`](super::Gravity)) and backlash on the wrist — and the true
/// tool tip by forward kinematics. The wrist's compliance needs the motors' torque against
/// friction, which an ideal arm does not have: it is left out here.
#[derive(Debug, Clone)]
pub struct QuasiStaticArm {
    kin: dvrk_driver::arm::kinematics::PsmKinematics,
    io: dvrk_driver::arm::io::ArmIo,
    c_true: [[f64; PSM_ACTUATORS]; PSM_ACTUATORS],
    errors: RealisedErrors,
    gravity: super::Gravity,
    play: [super::jaw::Backlash; 6],
    seed: [f64; 6],
    started: bool,
}

impl QuasiStaticArm {
    /// An arm described by `io` with the drawn `errors` and the plant's default gravity.
    pub fn new(io: &ArmConfig, errors: RealisedErrors) -> Self {
        let mut c_true = [[0.0; PSM_ACTUATORS]; PSM_ACTUATORS];
        for (r, row) in c_true.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                let nominal = io.coupling.get(r).and_then(|x| x.get(c)).copied();
                *v = nominal.unwrap_or(0.0) + errors.coupling_delta[r][c];
            }
        }
        Self {
            kin: io.kinematics,
            io: dvrk_driver::arm::io::ArmIo::new(io),
            c_true,
            errors,
            gravity: super::PsmPlantConfig::default().gravity,
            play: [0, 1, 2, 3, 4, 5].map(|j| super::jaw::Backlash::new(errors.backlash[j], 0.0)),
            seed: [0.0, 0.0, 0.12, 0.0, 0.0, 0.0],
            started: false,
        }
    }

    /// Where the tool tip truly is when the arm reports `reported` (tip in base), or
    /// `reported` itself if the inverse kinematics finds no joints for it.
    pub fn true_tip(&mut self, reported: &Isometry3<f64>) -> Isometry3<f64> {
        use dvrk_driver::arm::kinematics::PSM_JOINTS;
        let Ok(sol) = self.kin.inverse(reported, &self.seed) else {
            return *reported;
        };
        self.seed = sol.q;
        let mut q = [0.0; PSM_ACTUATORS];
        q[..PSM_JOINTS].copy_from_slice(&sol.q);
        let mut a = [0.0; PSM_ACTUATORS];
        self.io.joint_to_actuator(&q, &mut a);
        // the encoders were biased from the pots: they read the true actuator + the pot error
        for (v, o) in a.iter_mut().zip(&self.errors.pot_offset) {
            *v -= o;
        }
        let g = &self.gravity;
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let m = g.shaft_mass * (q[2] + g.shaft_com) + g.arm_moment;
        let gravity = [
            -g.g * m * s1 * c2,
            -g.g * m * c1 * s2,
            g.g * g.shaft_mass * c1 * c2,
        ];
        let mut q_true = [0.0; PSM_JOINTS];
        for (j, v) in q_true.iter_mut().enumerate() {
            let coupled: f64 = self.c_true[j].iter().zip(&a).map(|(c, a)| c * a).sum();
            let motor = if j < 3 { -gravity[j] } else { 0.0 };
            let drive = coupled - self.errors.compliance[j] * motor;
            if !self.started {
                self.play[j].out = drive;
            }
            *v = self.play[j].update(drive);
        }
        self.started = true;
        self.kin.forward(&q_true)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;

    #[test]
    fn profiles_scale_and_realise_within_the_pot_tolerance() {
        let io = ArmConfig::psm_default("PSM1", 0, 1);
        assert_eq!(ErrorProfile::None.levels().kinematic, (0.0, 0.0));
        assert_eq!(ErrorProfile::Today.levels().arm, ArmErrorModel::default());
        let r = ErrorProfile::Report.levels();
        let r2 = ErrorProfile::TwoXReport.levels();
        assert_eq!(r2.arm.backlash[3], 2.0 * r.arm.backlash[3]);
        assert_eq!(r2.kinematic.0, 2.0 * r.kinematic.0);
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for _ in 0..50 {
            let e = r.arm.realise(&io, &mut rng);
            for (o, a) in e.pot_offset.iter().zip(&io.actuators) {
                assert!(o.abs() <= 0.2 * a.pot_tolerance + 1e-15);
            }
            let z = e.jaw_zero_offset.abs();
            assert!((1f64.to_radians()..=2f64.to_radians() + 1e-12).contains(&z));
            // only non-zero wrist/jaw entries are perturbed
            assert!(e.coupling_delta[..3].iter().flatten().all(|v| *v == 0.0));
            assert_eq!(e.coupling_delta[3][4], 0.0);
        }
        assert!(r.arm.realise(&io, &mut rng).coupling_delta[3][3] != 0.0);
    }

    #[test]
    fn the_quasi_static_arm_is_exact_without_errors_and_varies_with_pose_with_them() {
        let io = ArmConfig::psm_default("PSM1", 0, 1);
        let q0 = [0.1, -0.1, 0.13, 0.2, 0.1, -0.1];
        let q1 = [-0.1, 0.1, 0.11, -0.5, -0.4, 0.4];
        let p0 = io.kinematics.forward(&q0);
        let p1 = io.kinematics.forward(&q1);
        let mut rng = ChaCha8Rng::seed_from_u64(2);
        let mut none = QuasiStaticArm::new(&io, ArmErrorModel::default().realise(&io, &mut rng));
        let t = none.true_tip(&p0);
        assert!((t.translation.vector - p0.translation.vector).norm() < 1e-6);
        let mut arm = QuasiStaticArm::new(&io, ArmErrorModel::report().realise(&io, &mut rng));
        let e = |arm: &mut QuasiStaticArm, p: &Isometry3<f64>| p.inverse() * arm.true_tip(p);
        let (e0, e1) = (e(&mut arm, &p0), e(&mut arm, &p1));
        assert!(e0.translation.vector.norm() > 1e-4, "an error at all");
        let d = e0.inverse() * e1;
        assert!(
            d.rotation.angle() > 0.2f64.to_radians(),
            "the error changes with the pose: {}°",
            d.rotation.angle().to_degrees()
        );
    }
}
