//! The needle pick-up experiments of the report's section 7.3 (Table 7.2), run through
//! [`World::step`](super::World::step).
//!
//! A needle lies flat on a table beside the phantom (placed with small natural perturbations);
//! arm 0 is commanded to one known grasp pose (the pose whose jaw would hold the needle in the
//! SNAP rest pose at mid-arc), closes its jaw, lifts the needle to a known location and the
//! needle's true tip pose `N_T` is recorded. The commanded grasp orientation is either constant
//! (**stationary**, 10 trials) or rotated about the tool-tip axes (**perturbed**, −30°…30° in 10°
//! steps about each of yaw = tip `y`, pitch = tip `x`, roll = tip `z`, one axis at a time: 19
//! trials).
//!
//! Noise (all seeded): the needle's placement (in-plane position and rotation about the vertical);
//! the robot's kinematic error, modelled as an **accuracy** error drawn once per distinct
//! commanded pose (systematic: repeated moves to the same pose share it) plus a per-move
//! **repeatability** error; and the jaw's own closing noise ([`super::grasp`]).
//! With [`PickupConfig::errors`] set, the arm is instead a PSM with that error profile's
//! sources ([`QuasiStaticArm`](crate::plant::errors::QuasiStaticArm): pot bias, coupling error,
//! gravity stretch, backlash, plus the profile's constant offset) moving approach → grasp →
//! lift → home in every trial: its error at the known lift pose then depends on where it came
//! from (backlash), as a real arm's does; the repeatability noise stays. The measured spread
//! is the sample standard deviation, over successful grasps, of the error of the lifted `N_T`
//! relative to the ideal (nominal SNAP grasp at the known location): position along the ideal tip
//! frame's axes (x = tangent, y = towards the centre, z = plane normal), orientation as the
//! roll/pitch/yaw angles about those axes (`UnitQuaternion::euler_angles`). No tracker noise is
//! added: the report's figures include its tracker's error, ours are the true poses.

use super::{
    ArmConfig, ArmInput, InitialNeedle, PoseNoise, SeededNoise, World, WorldConfig, WorldError,
};
use mts_hal::{SnapJaw, SutureNeedle};
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// The report's Table 7.2: `[x, y, z]` mm, `[yaw, pitch, roll]` deg, success rate.
///
/// The extracted text of the report scrambles the "stationary, without SNAP" row; the values are
/// assigned here so that positions are the three smaller (mm) and orientations the three larger
/// (deg) numbers, in the order the text gives them.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ReportRow {
    /// Which experiment.
    pub label: &'static str,
    /// Standard deviations x, y, z (mm), yaw, pitch, roll (deg).
    pub std: [f64; 6],
    /// Success rate, 0..1.
    pub success: f64,
}

const fn row(label: &'static str, std: [f64; 6], success: f64) -> ReportRow {
    ReportRow {
        label,
        std,
        success,
    }
}

/// Table 7.2 of the report.
#[rustfmt::skip]
pub const REPORT_TABLE_7_2: [ReportRow; 4] = [
    row("stationary, without SNAP", [1.434, 2.511, 4.838, 7.584, 6.472, 20.547], 1.0),
    row("stationary, with SNAP", [0.199, 0.158, 0.177, 0.926, 1.094, 0.664], 1.0),
    row("perturbed, without SNAP", [2.01, 2.59, 5.95, 15.54, 12.74, 7.62], 1.0),
    row("perturbed, with SNAP", [5.55, 3.97, 6.34, 1.58, 1.15, 1.19], 0.9166),
];

/// How the grasp pose is commanded.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum PickupKind {
    /// The same grasp pose `trials` times.
    Stationary {
        /// Number of trials (report: 10).
        trials: usize,
    },
    /// The grasp orientation rotated about one tool-tip axis at a time by `−max..=max` in steps
    /// of `step` (rad); the zero rotation once (report: 30°, 10° → 19 trials).
    Perturbed {
        /// Largest rotation, rad.
        max: f64,
        /// Step, rad.
        step: f64,
    },
}

/// One pick-up experiment.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PickupConfig {
    /// Seed.
    pub seed: u64,
    /// SNAP jaw (true) or flat jaw.
    pub snap: bool,
    /// Stationary or perturbed.
    pub kind: PickupKind,
    /// Needle placement noise: position std per in-plane axis (m) and rotation std about the
    /// vertical through the needle's centre (rad).
    pub placement: PoseNoise,
    /// Kinematic accuracy error per distinct commanded pose.
    pub accuracy: PoseNoise,
    /// Kinematic repeatability error per move.
    pub repeatability: PoseNoise,
    /// Grasp arc parameter of the nominal grasp, rad (default mid-arc).
    pub grasp_s: f64,
    /// The arm's error sources as a PSM has them (`None`: the accuracy noise above).
    #[serde(default)]
    pub errors: Option<crate::plant::ErrorProfile>,
}

impl PickupConfig {
    /// The report's experiment with the default noise: placement 0.3 mm / 1°, accuracy 1 mm /
    /// 1°, repeatability 0.05 mm / 0.1° (a dVRK PSM's absolute error is millimetres; a repeated
    /// move returns within a tenth of that).
    pub fn report(snap: bool, kind: PickupKind, seed: u64) -> Self {
        Self {
            seed,
            snap,
            kind,
            placement: PoseNoise::from_mm_deg(0.3, 1.0),
            accuracy: PoseNoise::from_mm_deg(1.0, 1.0),
            repeatability: PoseNoise::from_mm_deg(0.05, 0.1),
            grasp_s: 0.5 * SutureNeedle::default().arc_angle,
            errors: None,
        }
    }

    /// This experiment on a PSM with the error sources of `profile` (see the module docs).
    pub fn with_errors(mut self, profile: crate::plant::ErrorProfile) -> Self {
        self.errors = Some(profile);
        self
    }

    /// The report's stationary experiment (10 trials).
    pub fn stationary(snap: bool, seed: u64) -> Self {
        Self::report(snap, PickupKind::Stationary { trials: 10 }, seed)
    }

    /// The report's perturbed experiment (±30° in 10° steps, 19 trials).
    pub fn perturbed(snap: bool, seed: u64) -> Self {
        Self::report(
            snap,
            PickupKind::Perturbed {
                max: 30f64.to_radians(),
                step: 10f64.to_radians(),
            },
            seed,
        )
    }
}

/// One trial.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PickupTrial {
    /// Commanded rotation of the grasp pose about tip `[y (yaw), x (pitch), z (roll)]`, rad.
    pub perturbation: [f64; 3],
    /// The jaw held the needle after lifting.
    pub held: bool,
    /// The grasp sat in the SNAP groove (always true for a flat jaw that held).
    pub seated: bool,
    /// Error of the lifted `N_T`: x, y, z (m) and roll, pitch, yaw (rad) about the ideal tip
    /// frame's x, y, z; `None` if not held.
    pub error: Option<[f64; 6]>,
}

/// Summary of an experiment.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PickupStats {
    /// Trials run.
    pub trials: usize,
    /// Trials whose grasp held (and, with SNAP, seated).
    pub successes: usize,
    /// `successes / trials`.
    pub success_rate: f64,
    /// Sample standard deviations over successful trials: x, y, z (mm), yaw (about `z`, the
    /// needle normal), pitch (about `y`), roll (about `x`, the tangent), deg — the report's
    /// column order.
    pub std: [f64; 6],
}

/// The commanded perturbations of `kind` (rad, `[yaw, pitch, roll]`).
pub fn perturbations(kind: &PickupKind) -> Vec<[f64; 3]> {
    match *kind {
        PickupKind::Stationary { trials } => vec![[0.0; 3]; trials],
        PickupKind::Perturbed { max, step } => {
            let mut v = vec![[0.0; 3]];
            if step > 0.0 && max > 0.0 {
                let n = (max / step + 1e-9).floor() as i64;
                for axis in 0..3 {
                    for k in (-n..=n).filter(|k| *k != 0) {
                        let mut p = [0.0; 3];
                        p[axis] = k as f64 * step;
                        v.push(p);
                    }
                }
            }
            v
        }
    }
}

fn sample_std(xs: &[f64]) -> f64 {
    if xs.len() < 2 {
        return 0.0;
    }
    let n = xs.len() as f64;
    let m = xs.iter().sum::<f64>() / n;
    (xs.iter().map(|x| (x - m).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
}

/// Runs one pick-up experiment.
///
/// # Errors
/// [`WorldError`] if the world cannot be built (bad SNAP geometry or grasp parameter).
pub fn run_pickups(cfg: &PickupConfig) -> Result<(Vec<PickupTrial>, PickupStats), WorldError> {
    let needle = SutureNeedle::default();
    let arm = ArmConfig::new("PSM1", Isometry3::identity(), cfg.snap);
    let jaw: SnapJaw = arm.jaw;
    let rest = jaw.needle_in_jaw(&needle, cfg.grasp_s)?;
    // nominal needle: flat on the table beside the phantom, normal down (jaw pointing down)
    let table_z = 0.0;
    let needle0 = Isometry3::from_parts(
        Translation3::new(0.10, 0.0, table_z + 0.5 * needle.wire_diameter),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::PI),
    );
    let tip0 = needle0 * rest.inverse() * arm.jaw_in_tip.inverse();
    let known = Translation3::new(0.0, 0.0, 0.05) * tip0;
    let ideal_tip = known * arm.jaw_in_tip * rest * needle.tip_in_needle();
    let mut noise = SeededNoise::new(cfg.seed, 7);
    // systematic error of the two fixed poses (approach at zero perturbation and the known pose)
    let acc_known = noise.pose(&cfg.accuracy);
    let acc_zero = noise.pose(&cfg.accuracy);
    // a PSM whose remote centre stands 0.13 m above the needle
    let base = Isometry3::translation(0.10, 0.0, 0.13);
    let mut psm = cfg.errors.map(|p| {
        use rand::SeedableRng;
        let levels = p.levels();
        let io = dvrk_driver::arm::ArmConfig::psm_default("PSM1", 0, 1);
        let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(cfg.seed ^ 0x7069_636b);
        let arm = crate::plant::errors::QuasiStaticArm::new(&io, levels.arm.realise(&io, &mut rng));
        let constant = noise.pose(&PoseNoise::from_mm_deg(
            levels.kinematic.0 * 1e3,
            levels.kinematic.1.to_degrees(),
        ));
        (arm, constant)
    });
    let mut true_pose = |commanded: &Isometry3<f64>, fallback: Isometry3<f64>| match &mut psm {
        Some((arm, constant)) => base * arm.true_tip(&(base.inverse() * commanded)) * *constant,
        None => fallback,
    };
    let home = Translation3::new(0.0, 0.02, 0.07) * tip0;
    let mut trials = Vec::new();
    for (i, p) in perturbations(&cfg.kind).into_iter().enumerate() {
        let place = Isometry3::from_parts(
            Translation3::new(
                noise.gauss(cfg.placement.position_std),
                noise.gauss(cfg.placement.position_std),
                0.0,
            ),
            UnitQuaternion::from_axis_angle(
                &Vector3::z_axis(),
                noise.gauss(cfg.placement.rotation_std),
            ),
        );
        let centre = needle0.translation.vector;
        let placed = Translation3::from(centre) * place * Translation3::from(-centre) * needle0;
        let mut wc = WorldConfig {
            seed: cfg.seed.wrapping_mul(1000).wrapping_add(i as u64),
            initial_needle: InitialNeedle::Resting {
                needle_in_world: placed,
            },
            table_z,
            ..WorldConfig::default()
        };
        wc.arms[0] = arm.clone();
        wc.arms[1].snap = cfg.snap;
        let mut world = World::new(wc)?;
        let rot = UnitQuaternion::from_axis_angle(&Vector3::y_axis(), p[0])
            * UnitQuaternion::from_axis_angle(&Vector3::x_axis(), p[1])
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), p[2]);
        let commanded = tip0 * rot;
        let acc = if p == [0.0; 3] {
            acc_zero
        } else {
            noise.pose(&cfg.accuracy)
        };
        // approach from above, grasp, lift to the known pose, then home
        let approach = Translation3::new(0.0, 0.0, 0.01) * commanded;
        true_pose(&approach, approach);
        let grasp_tip = true_pose(&commanded, commanded * acc) * noise.pose(&cfg.repeatability);
        let lift_tip = true_pose(&known, known * acc_known) * noise.pose(&cfg.repeatability);
        let away = ArmInput {
            tip_in_world: Isometry3::translation(-0.1, 0.0, 0.1),
            jaw_angle: 1.0,
        };
        let open = ArmInput {
            tip_in_world: grasp_tip,
            jaw_angle: 1.0,
        };
        world.step(0.0, &[open, away])?;
        world.step(
            0.1,
            &[
                ArmInput {
                    jaw_angle: -0.17,
                    ..open
                },
                away,
            ],
        )?;
        world.step(
            0.2,
            &[
                ArmInput {
                    tip_in_world: lift_tip,
                    jaw_angle: -0.17,
                },
                away,
            ],
        )?;
        true_pose(&home, home);
        let held = world.holders()[0];
        let seated = world.grasp_seated(0).unwrap_or(false);
        let error = held.then(|| {
            let e = ideal_tip.inverse() * world.needle_tip_in_world();
            let (r, pi, y) = e.rotation.euler_angles();
            let t = e.translation.vector;
            [t.x, t.y, t.z, r, pi, y]
        });
        trials.push(PickupTrial {
            perturbation: p,
            held,
            seated,
            error,
        });
    }
    let ok: Vec<[f64; 6]> = trials
        .iter()
        .filter(|t| t.held && t.seated)
        .filter_map(|t| t.error)
        .collect();
    let col =
        |j: usize, scale: f64| sample_std(&ok.iter().map(|e| e[j] * scale).collect::<Vec<_>>());
    let deg = 180.0 / std::f64::consts::PI;
    let stats = PickupStats {
        trials: trials.len(),
        successes: ok.len(),
        success_rate: if trials.is_empty() {
            0.0
        } else {
            ok.len() as f64 / trials.len() as f64
        },
        std: [
            col(0, 1e3),
            col(1, 1e3),
            col(2, 1e3),
            col(5, deg),
            col(4, deg),
            col(3, deg),
        ],
    };
    Ok((trials, stats))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn perturbation_set_is_the_reports() {
        let p = perturbations(&PickupKind::Perturbed {
            max: 30f64.to_radians(),
            step: 10f64.to_radians(),
        });
        assert_eq!(p.len(), 19);
        assert_eq!(p.iter().filter(|x| x[2] != 0.0).count(), 6);
        assert_eq!(
            perturbations(&PickupKind::Stationary { trials: 10 }).len(),
            10
        );
    }

    #[test]
    fn ideal_pickup_without_noise_is_exact() {
        let mut c = PickupConfig::stationary(true, 3);
        c.placement = PoseNoise::default();
        c.accuracy = PoseNoise::default();
        c.repeatability = PoseNoise::default();
        let (trials, stats) = run_pickups(&c).unwrap();
        assert_eq!(stats.successes, 10);
        for t in trials {
            let e = t.error.unwrap();
            // only the groove play remains: the wire sits within ±0.15 mm at each contact, so
            // the yaw is at most 0.3/10 rad (1.72°), which moves N_T (18.4 mm from the grasp
            // point) by at most 0.55 mm
            assert!(e[..3].iter().all(|v| v.abs() < 0.6e-3), "{e:?}");
            assert!(
                e[3..].iter().all(|v| v.abs() < 1.75f64.to_radians()),
                "{e:?}"
            );
        }
    }
}
