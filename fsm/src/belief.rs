//! What the state machine believes about its arms' errors and its grasp: a Kalman filter over
//! three pose errors per arm, fed by the tracker's needle estimates.
//!
//! The needle held by arm `i` is, in the world (camera) frame,
//!
//! ```text
//! needle = W_i · B_i · X_i · J · K_i · G_i · N
//! ```
//!
//! with `B_i` the arm's registered base, `X_i` its reported tool tip, `J` the jaw in the tip
//! frame, `N` the nominal needle-in-jaw pose (the SNAP rest pose, or the pose measured at the
//! grasp without SNAP) and three unknown errors, each a small rigid motion:
//!
//! - `W_i`, the **registration** error: a world-frame motion about a pivot (the wound centre),
//!   the same for every pose of the arm;
//! - `K_i`, the **kinematic** error seen at the jaw: a motion in the jaw frame, constant over
//!   the task (joint offsets and calibration errors show up here);
//! - `G_i`, the **grasp** residual: where the needle sits in the jaw against `N` (the SNAP's
//!   residual spread, or a slip); forgotten and re-drawn at every grasp.
//!
//! One estimate cannot tell the three apart (a world-frame and a jaw-frame error look alike at
//! one pose), but estimates at different needle orientations can, and the split matters: an
//! error put in the wrong frame is wrong again once the needle turns, e.g. half way through an
//! insertion or a pull about the centre of curvature. The filter keeps, per arm, the 18-vector
//! `[w, k, g]` (twists `[v; ω]`, see [`mts_hal::lie`]) and its covariance; an estimate of a held
//! needle updates the holder's errors by the usual Kalman gain, with the tracker's noise scaled
//! by its quality. A residual far outside the filter's own confidence (a normalised innovation
//! squared above [`BeliefConfig::slip_gate`]) means the grasp moved: the grasp part is
//! re-opened to its prior and the update made again.
//!
//! ```
//! use mts_fsm::belief::{ArmErrors, BeliefConfig, Outlier};
//! use nalgebra::{Isometry3, Vector3};
//! let cfg = BeliefConfig::default();
//! let mut arm = ArmErrors::new(&cfg);
//! arm.regrasp(&cfg, false, &Isometry3::translation(0.0, 0.0, 0.01));
//! // the jaw is at the origin, the needle 1 cm in front of it, and the camera sees it 1 mm off
//! let jaw = Isometry3::identity();
//! let nominal = Isometry3::translation(0.0, 0.0, 0.01);
//! let seen = Isometry3::translation(0.001, 0.0, 0.01);
//! let pivot = Vector3::zeros();
//! let out = arm.observe(&cfg, &pivot, &jaw, &nominal, &seen, 1.0, Outlier::Slip).unwrap();
//! assert!(out.nis > 0.0);
//! let believed = arm.needle(&jaw, &nominal);
//! // the belief moved most of the way to the measurement (the prior is wider than the noise)
//! assert!((believed.translation.vector.x - 0.001).abs() < 2e-4);
//! ```

use mts_hal::lie::adjoint;
use nalgebra::{
    Isometry3, Matrix6, SMatrix, SVector, Translation3, UnitQuaternion, Vector3, Vector6,
};
use serde::{Deserialize, Serialize};

/// Size of one arm's error state: registration, kinematic and grasp twists.
pub const STATE: usize = 18;

/// One arm's error state vector `[w, k, g]`.
pub type State = SVector<f64, STATE>;

/// Its covariance.
pub type Covariance = SMatrix<f64, STATE, STATE>;

/// Standard deviations of a pose error: position (m, per axis) and rotation (rad, per axis).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseSigma {
    /// Position, m (1σ per axis).
    pub translation: f64,
    /// Rotation, rad (1σ per axis).
    pub rotation: f64,
}

impl PoseSigma {
    /// From millimetres and degrees.
    pub fn mm_deg(mm: f64, deg: f64) -> Self {
        Self {
            translation: mm * 1e-3,
            rotation: deg.to_radians(),
        }
    }

    fn variances(&self) -> Vector6<f64> {
        let (t, r) = (self.translation.powi(2), self.rotation.powi(2));
        Vector6::new(t, t, t, r, r, r)
    }

    pub(crate) fn is_valid(&self) -> bool {
        self.translation.is_finite()
            && self.rotation.is_finite()
            && self.translation >= 0.0
            && self.rotation >= 0.0
    }
}

/// What the filter assumes about the errors and the tracker.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct BeliefConfig {
    /// Prior of each arm's camera-to-robot registration error (world frame, about the pivot).
    pub registration: PoseSigma,
    /// Prior of each arm's kinematic error at the jaw (jaw frame).
    pub kinematic: PoseSigma,
    /// Spread of a SNAP grasp about its rest pose (the residual of Table 7.2).
    pub grasp_with_snap: PoseSigma,
    /// Spread of a flat-jaw grasp about the pose it was closed on.
    pub grasp_without_snap: PoseSigma,
    /// Spread of where along the arc a jaw closed, as a turn of the needle about its centre,
    /// rad: a jaw off along the needle grips it elsewhere on the arc, and the camera, which sees
    /// the needle and not the jaw, cannot tell that from an arm error until the next grasp.
    pub grasp_slide: f64,
    /// Spread of the grasp once an estimate showed it moved (a slip, a re-seat in a hand-off).
    pub slip: PoseSigma,
    /// Noise of one needle estimate of quality 1 (needle frame); quality `q` scales it by `1/q`.
    pub measurement: PoseSigma,
    /// Drift of the arm errors per estimate (random walk): real errors change with the pose.
    pub drift: PoseSigma,
    /// Drift of the arm errors per radian the jaw turned since the arm's last estimate: the
    /// errors of a cable-driven wrist (joint offsets seen through the wrist's own turning,
    /// compliance, backlash) change with its orientation, so a needle turned about its centre,
    /// as the insertion and the pull do, is known less well the further it turned. Without it the
    /// filter grew certain of a split it could not make: on kinematic seed 9404 its rotation
    /// error grew from 0.3° to 3.7° over a 1.9 rad pull while every estimate was within 0.7°, and
    /// the pull tore the skin at the exit. 0.8 mm / 2° a radian: on random scenario 6200
    /// (kinematic arms, `report` error sources) the needle's true centre drifted 1.4 mm and its
    /// plane 3° over a 1.7 rad pull while the belief stayed sure of it, and tore the skin as the
    /// suture end passed (0.25 mm / 1° before); the same order as Table 7.1's spread of the
    /// jaw's error over poses (1.2–2.2 mm, 2.5–4.7°).
    #[serde(default = "default_drift_per_radian")]
    pub drift_per_radian: PoseSigma,
    /// Factor on the measurement noise while the needle is partly in tissue (a shorter visible
    /// arc, partly occluded).
    pub in_tissue_noise: f64,
    /// Normalised innovation squared (6 degrees of freedom) above which the grasp is taken to
    /// have moved (22.5 ≈ the 99.9 % point of χ²₆).
    pub slip_gate: f64,
}

impl Default for BeliefConfig {
    fn default() -> Self {
        Self {
            registration: PoseSigma::mm_deg(1.0, 1.0),
            kinematic: PoseSigma::mm_deg(1.0, 1.0),
            grasp_with_snap: PoseSigma::mm_deg(0.3, 2.0),
            grasp_without_snap: PoseSigma::mm_deg(1.0, 5.0),
            grasp_slide: 0.12,
            slip: PoseSigma::mm_deg(2.0, 15.0),
            measurement: PoseSigma::mm_deg(0.2, 0.6),
            drift: PoseSigma::mm_deg(0.02, 0.05),
            drift_per_radian: default_drift_per_radian(),
            in_tissue_noise: 2.5,
            slip_gate: 22.5,
        }
    }
}

fn default_drift_per_radian() -> PoseSigma {
    PoseSigma::mm_deg(0.8, 2.0)
}

impl BeliefConfig {
    /// The first field that is not a finite, non-negative number (or a non-positive gate).
    pub(crate) fn invalid_field(&self) -> Option<&'static str> {
        let sigmas = [
            ("belief.registration", self.registration),
            ("belief.kinematic", self.kinematic),
            ("belief.grasp_with_snap", self.grasp_with_snap),
            ("belief.grasp_without_snap", self.grasp_without_snap),
            ("belief.slip", self.slip),
            ("belief.measurement", self.measurement),
            ("belief.drift", self.drift),
            ("belief.drift_per_radian", self.drift_per_radian),
        ];
        if let Some((name, _)) = sigmas.iter().find(|(_, s)| !s.is_valid()) {
            return Some(name);
        }
        if !(self.grasp_slide.is_finite() && self.grasp_slide >= 0.0) {
            return Some("belief.grasp_slide");
        }
        if self.measurement.translation <= 0.0 || self.measurement.rotation <= 0.0 {
            return Some("belief.measurement");
        }
        if !(self.in_tissue_noise.is_finite() && self.in_tissue_noise >= 1.0) {
            return Some("belief.in_tissue_noise");
        }
        if !(self.slip_gate.is_finite() && self.slip_gate > 0.0) {
            return Some("belief.slip_gate");
        }
        None
    }
}

/// What one update did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Update {
    /// Normalised innovation squared of the estimate against the belief (before the update).
    pub nis: f64,
    /// Whether the residual was too large for the grasp belief, which was re-opened.
    pub slipped: bool,
    /// Whether the residual was too large and the estimate was refused as an outlier (with
    /// [`Outlier::Reject`]; the belief kept its mean).
    pub rejected: bool,
}

/// What an estimate beyond the slip gate means ([`ArmErrors::observe`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outlier {
    /// The grasp moved in the jaw: re-open the grasp belief and take the estimate.
    Slip,
    /// The estimate is wrong (a needle mostly hidden in tissue, held by tissue and jaw, cannot
    /// have jumped): keep the belief.
    Reject,
}

/// Why an update was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum BeliefError {
    /// The innovation covariance is singular or a number is not finite.
    #[error("the belief update is ill-conditioned (non-finite pose or singular covariance)")]
    IllConditioned,
}

/// Small rigid motion of twist `xi = [v; ω]` (first order in `xi`, exact for pure rotations or
/// translations; the filter's errors are small). A first-order retraction on purpose, not
/// [`mts_hal::lie::se3_exp`]: the filter's Jacobian is first order anyway, and the runs in
/// BENCHMARKS.md were made with this one (the exact exp/log pair gave 74 % / 84.2 % against
/// 79 % / 88.5 % four/single-throw over the same 100 trials, within their noise).
fn motion(xi: &Vector6<f64>) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(xi[0], xi[1], xi[2]),
        UnitQuaternion::from_scaled_axis(Vector3::new(xi[3], xi[4], xi[5])),
    )
}

/// Inverse of [`motion`].
fn twist(x: &Isometry3<f64>) -> Vector6<f64> {
    let w = x.rotation.scaled_axis();
    let v = x.translation.vector;
    Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
}

/// The world-frame motion `xi` about `pivot`: `T(c) · motion(xi) · T(c)⁻¹`.
fn about(pivot: &Vector3<f64>, xi: &Vector6<f64>) -> Isometry3<f64> {
    let c = Translation3::from(*pivot);
    Isometry3::from_parts(c, UnitQuaternion::identity())
        * motion(xi)
        * Isometry3::from_parts(c.inverse(), UnitQuaternion::identity())
}

/// One arm's error belief: the three errors and their joint covariance.
#[derive(Debug, Clone, PartialEq)]
pub struct ArmErrors {
    /// Registration error, world frame about the pivot.
    pub world: Isometry3<f64>,
    /// Kinematic error, jaw frame.
    pub kinematic: Isometry3<f64>,
    /// Grasp residual against the nominal needle-in-jaw pose.
    pub grasp: Isometry3<f64>,
    /// Covariance of `[w, k, g]`.
    pub covariance: Covariance,
    /// The raw jaw pose of the last estimate (for the drift per radian turned).
    pub last_jaw: Option<Isometry3<f64>>,
}

impl ArmErrors {
    /// The prior: no error known, spreads from `cfg`, no grasp (its spread is zero until
    /// [`Self::regrasp`]).
    pub fn new(cfg: &BeliefConfig) -> Self {
        let mut d = State::zeros();
        d.fixed_rows_mut::<6>(0)
            .copy_from(&cfg.registration.variances());
        d.fixed_rows_mut::<6>(6)
            .copy_from(&cfg.kinematic.variances());
        Self {
            world: Isometry3::identity(),
            kinematic: Isometry3::identity(),
            grasp: Isometry3::identity(),
            covariance: Covariance::from_diagonal(&d),
            last_jaw: None,
        }
    }

    /// A new grasp by this arm with the nominal needle-in-jaw pose `nominal`: the grasp
    /// residual is forgotten and re-drawn from its prior (the arm errors are kept). The prior is
    /// set in the needle frame: the grasp spread on every axis, and the slide along the arc (a
    /// turn about the needle's `z` through its centre) on top.
    pub fn regrasp(&mut self, cfg: &BeliefConfig, snap: bool, nominal: &Isometry3<f64>) {
        self.grasp = Isometry3::identity();
        let sigma = if snap {
            cfg.grasp_with_snap
        } else {
            cfg.grasp_without_snap
        };
        let mut v = sigma.variances();
        v[5] += cfg.grasp_slide.powi(2);
        self.reopen_grasp(nominal, &v);
    }

    /// Sets the grasp block of the covariance to the needle-frame variances `v` (seen in the jaw
    /// frame through `Ad(N)`), with no correlation to the arm errors.
    fn reopen_grasp(&mut self, nominal: &Isometry3<f64>, v: &Vector6<f64>) {
        let ad = adjoint(nominal);
        let block = ad * Matrix6::from_diagonal(v) * ad.transpose();
        for i in 12..STATE {
            for j in 0..STATE {
                self.covariance[(i, j)] = 0.0;
                self.covariance[(j, i)] = 0.0;
            }
        }
        self.covariance
            .fixed_view_mut::<6, 6>(12, 12)
            .copy_from(&block);
    }

    /// Moves the kinematic (jaw-frame) error by `shift` (m, jaw frame), something a sensor other
    /// than the camera told (a grasp that landed past the needle's end), and widens its spread
    /// along that direction by `sigma` (m, 1σ).
    pub fn shift_kinematic(&mut self, shift: &Vector3<f64>, sigma: f64) {
        if !(shift.iter().all(|v| v.is_finite()) && sigma.is_finite()) {
            return;
        }
        self.kinematic *= Translation3::from(*shift);
        if let Some(u) = shift.try_normalize(1e-12) {
            let add = u * u.transpose() * sigma.powi(2);
            let mut block = self.covariance.fixed_view_mut::<3, 3>(6, 6);
            block += add;
        }
    }

    /// The jaw pose in the world given the arm's uncorrected jaw pose `raw = B · X · J`:
    /// `W · raw · K`.
    pub fn jaw(&self, raw: &Isometry3<f64>) -> Isometry3<f64> {
        self.world * raw * self.kinematic
    }

    /// The raw jaw pose (`B · X · J`) to command for the corrected jaw pose `jaw`.
    pub fn raw_for(&self, jaw: &Isometry3<f64>) -> Isometry3<f64> {
        self.world.inverse() * jaw * self.kinematic.inverse()
    }

    /// The needle-in-jaw pose the belief holds for the nominal `nominal`: `G · N`.
    pub fn needle_in_jaw(&self, nominal: &Isometry3<f64>) -> Isometry3<f64> {
        self.grasp * nominal
    }

    /// The believed needle for the raw jaw pose `raw` and the nominal grasp `nominal`.
    pub fn needle(&self, raw: &Isometry3<f64>, nominal: &Isometry3<f64>) -> Isometry3<f64> {
        self.jaw(raw) * self.needle_in_jaw(nominal)
    }

    /// The measurement Jacobian at `raw`, `nominal`: `∂ρ/∂[w, k, g]` with
    /// `ρ ≈ Ad(B⁻¹·T(c)) δw + Ad((G·N)⁻¹) δk + Ad(N⁻¹) δg`, `B` the believed needle.
    fn jacobian(
        &self,
        pivot: &Vector3<f64>,
        raw: &Isometry3<f64>,
        nominal: &Isometry3<f64>,
    ) -> SMatrix<f64, 6, STATE> {
        let belief = self.needle(raw, nominal);
        let at_pivot =
            Isometry3::from_parts(Translation3::from(*pivot), UnitQuaternion::identity());
        let mut h = SMatrix::<f64, 6, STATE>::zeros();
        h.fixed_columns_mut::<6>(0)
            .copy_from(&adjoint(&(belief.inverse() * at_pivot)));
        h.fixed_columns_mut::<6>(6)
            .copy_from(&adjoint(&self.needle_in_jaw(nominal).inverse()));
        h.fixed_columns_mut::<6>(12)
            .copy_from(&adjoint(&nominal.inverse()));
        h
    }

    /// Updates the errors from an estimate `seen` (world frame) of the needle this arm holds,
    /// with the arm's raw jaw pose `raw` and the nominal grasp `nominal`; `quality` in (0, 1]
    /// scales the measurement noise by `1/quality`; `outlier` says what an estimate beyond
    /// `cfg.slip_gate` means (a slip of the grasp, or a wrong estimate).
    ///
    /// # Errors
    /// [`BeliefError::IllConditioned`] on non-finite input; the belief is unchanged.
    #[allow(clippy::too_many_arguments)]
    pub fn observe(
        &mut self,
        cfg: &BeliefConfig,
        pivot: &Vector3<f64>,
        raw: &Isometry3<f64>,
        nominal: &Isometry3<f64>,
        seen: &Isometry3<f64>,
        quality: f64,
        outlier: Outlier,
    ) -> Result<Update, BeliefError> {
        let saved = self.clone();
        let result = self.observe_inner(cfg, pivot, raw, nominal, seen, quality, outlier);
        if result.is_err() {
            *self = saved;
        }
        result
    }

    #[allow(clippy::too_many_arguments)]
    fn observe_inner(
        &mut self,
        cfg: &BeliefConfig,
        pivot: &Vector3<f64>,
        raw: &Isometry3<f64>,
        nominal: &Isometry3<f64>,
        seen: &Isometry3<f64>,
        quality: f64,
        outlier: Outlier,
    ) -> Result<Update, BeliefError> {
        // the arm errors drift a little between estimates, and more the further the jaw turned
        let turned = self
            .last_jaw
            .map_or(0.0, |last| (last.rotation.inverse() * raw.rotation).angle());
        let per_rad = cfg.drift_per_radian.variances() * turned.powi(2);
        let drift = cfg.drift.variances() + per_rad;
        for i in 0..12 {
            self.covariance[(i, i)] += drift[i % 6];
        }
        self.last_jaw = Some(*raw);
        let q = if quality.is_finite() {
            quality.clamp(0.05, 1.0)
        } else {
            0.05
        };
        let r = Matrix6::from_diagonal(&(cfg.measurement.variances() / (q * q)));
        let before = self.clone();
        let nis = self.update_once(pivot, raw, nominal, seen, &r)?;
        if nis <= cfg.slip_gate {
            return Ok(Update {
                nis,
                slipped: false,
                rejected: false,
            });
        }
        if outlier == Outlier::Reject {
            *self = before;
            return Ok(Update {
                nis,
                slipped: false,
                rejected: true,
            });
        }
        // the grasp moved (or the belief was badly off): undo, re-open the grasp wide, update
        // again
        *self = before;
        let mut v = cfg.slip.variances();
        v[5] += cfg.grasp_slide.powi(2);
        self.reopen_grasp(nominal, &v);
        self.update_once(pivot, raw, nominal, seen, &r)?;
        Ok(Update {
            nis,
            slipped: true,
            rejected: false,
        })
    }

    /// One Kalman update; returns the normalised innovation squared before it.
    fn update_once(
        &mut self,
        pivot: &Vector3<f64>,
        raw: &Isometry3<f64>,
        nominal: &Isometry3<f64>,
        seen: &Isometry3<f64>,
        r: &Matrix6<f64>,
    ) -> Result<f64, BeliefError> {
        let belief = self.needle(raw, nominal);
        let rho = twist(&(belief.inverse() * seen));
        let h = self.jacobian(pivot, raw, nominal);
        let p = self.covariance;
        let s = h * p * h.transpose() + r;
        let s_inv = s.try_inverse().ok_or(BeliefError::IllConditioned)?;
        let nis = (rho.transpose() * s_inv * rho)[(0, 0)];
        let gain = p * h.transpose() * s_inv;
        let delta = gain * rho;
        if !nis.is_finite() || delta.iter().any(|x| !x.is_finite()) {
            return Err(BeliefError::IllConditioned);
        }
        let dw: Vector6<f64> = delta.fixed_rows::<6>(0).into();
        let dk: Vector6<f64> = delta.fixed_rows::<6>(6).into();
        let dg: Vector6<f64> = delta.fixed_rows::<6>(12).into();
        // the world part was linearised as T(c)·exp(δw)·T(c)⁻¹ on the left
        self.world = about(pivot, &dw) * self.world;
        self.kinematic *= motion(&dk);
        self.grasp *= motion(&dg);
        for x in [&mut self.world, &mut self.kinematic, &mut self.grasp] {
            x.rotation.renormalize();
        }
        // Joseph form keeps the covariance symmetric and positive
        let ikh = Covariance::identity() - gain * h;
        let pc = ikh * p * ikh.transpose() + gain * r * gain.transpose();
        self.covariance = 0.5 * (pc + pc.transpose());
        Ok(nis)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(t: [f64; 3], r: [f64; 3]) -> Isometry3<f64> {
        Isometry3::new(Vector3::from(t), Vector3::from(r))
    }

    /// A filter made certain by many estimates near one jaw orientation follows an estimate taken
    /// after the jaw turned 1.5 rad further with the drift per radian than without it: the
    /// errors of a turning wrist are not the ones it measured.
    #[test]
    fn a_turned_jaw_is_known_less_well_the_further_it_turned() {
        let with = BeliefConfig::default();
        let without = BeliefConfig {
            drift_per_radian: PoseSigma::mm_deg(0.0, 0.0),
            ..BeliefConfig::default()
        };
        let pivot = Vector3::zeros();
        let nominal = Isometry3::translation(0.0, 0.0, 0.01);
        let jaw = Isometry3::identity();
        let turned = pose([0.0, 0.0, 0.0], [0.0, 0.0, 1.5]);
        let moved = |cfg: &BeliefConfig| {
            let mut arm = ArmErrors::new(cfg);
            arm.regrasp(cfg, true, &nominal);
            // estimates at three orientations near the start (the split learned), without error
            for k in 0..30 {
                let at = jaw * pose([0.0, 0.0, 0.0], [0.2 * (k % 3) as f64, 0.0, 0.0]);
                let seen = arm.needle(&at, &nominal);
                arm.observe(cfg, &pivot, &at, &nominal, &seen, 1.0, Outlier::Slip)
                    .unwrap();
            }
            let before = arm.needle(&turned, &nominal);
            let seen = before * pose([0.0005, 0.0, 0.0], [0.0, 0.0, 0.0]);
            let out = arm
                .observe(cfg, &pivot, &turned, &nominal, &seen, 1.0, Outlier::Slip)
                .unwrap();
            let after = arm.needle(&turned, &nominal);
            let followed = (after.translation.vector - before.translation.vector).norm();
            (out.nis, followed)
        };
        let (nis_with, followed_with) = moved(&with);
        let (nis_without, followed_without) = moved(&without);
        assert!(nis_with < nis_without, "{nis_with} vs {nis_without}");
        assert!(
            followed_with > 1.05 * followed_without,
            "{followed_with} vs {followed_without}"
        );
    }

    /// Truth: a world error, a jaw error and a grasp residual. Estimates at several needle
    /// orientations (exact) must drive the belief to the truth at a new, unseen orientation,
    /// which a single world-frame correction cannot do.
    #[test]
    fn errors_are_told_apart_by_estimates_at_several_orientations() {
        let cfg = BeliefConfig {
            measurement: PoseSigma::mm_deg(0.01, 0.02),
            drift: PoseSigma::mm_deg(0.0, 0.0),
            drift_per_radian: PoseSigma::mm_deg(0.0, 0.0),
            ..BeliefConfig::default()
        };
        let pivot = Vector3::new(0.0, 0.0, 0.05);
        let w_true = about(
            &pivot,
            &Vector6::new(0.001, -0.0008, 0.0005, 0.01, -0.015, 0.008),
        );
        let k_true = motion(&Vector6::new(-0.0007, 0.0009, 0.0004, -0.012, 0.01, 0.015));
        let g_true = motion(&Vector6::new(0.0002, -0.0001, 0.0, 0.02, 0.0, -0.03));
        let nominal = pose([0.0, 0.016, 0.0], [0.0, 0.0, -2.0]);
        let truth = |raw: &Isometry3<f64>| w_true * raw * k_true * g_true * nominal;
        let mut arm = ArmErrors::new(&cfg);
        arm.regrasp(&cfg, true, &nominal);
        let raws: Vec<Isometry3<f64>> = (0..8)
            .map(|k| {
                let a = k as f64 * 0.4;
                pose(
                    [0.01 * a.cos(), 0.01 * a.sin(), 0.05],
                    [a * 0.3, -0.5 + a * 0.2, a],
                )
            })
            .collect();
        for _ in 0..3 {
            for raw in &raws {
                let seen = truth(raw);
                arm.observe(&cfg, &pivot, raw, &nominal, &seen, 1.0, Outlier::Slip)
                    .unwrap();
            }
        }
        let unseen = pose([-0.012, 0.004, 0.045], [0.9, 0.4, -1.2]);
        let believed = arm.needle(&unseen, &nominal);
        let (dt, dr) = crate::geometry::pose_error(&believed, &truth(&unseen));
        assert!(dt < 5e-5 && dr < 1e-3, "belief off by {dt} m, {dr} rad");
    }

    #[test]
    fn one_estimate_moves_the_belief_most_of_the_way_and_a_far_one_reopens_the_grasp() {
        let cfg = BeliefConfig::default();
        let pivot = Vector3::zeros();
        let raw = pose([0.0, 0.0, 0.05], [0.0, 0.3, 0.0]);
        let nominal = pose([0.0, 0.016, 0.0], [0.0, 0.0, -2.0]);
        let mut arm = ArmErrors::new(&cfg);
        arm.regrasp(&cfg, true, &nominal);
        let seen =
            motion(&Vector6::new(0.0015, 0.0, 0.0, 0.0, 0.0, 0.0)) * arm.needle(&raw, &nominal);
        let u = arm
            .observe(&cfg, &pivot, &raw, &nominal, &seen, 1.0, Outlier::Slip)
            .unwrap();
        assert!(!u.slipped, "{u:?}");
        let (dt, _) = crate::geometry::pose_error(&arm.needle(&raw, &nominal), &seen);
        assert!(dt < 3e-4, "{dt}");
        // now the needle turns 20° in the jaw: far outside the (now narrow) belief
        let turned =
            arm.needle(&raw, &nominal) * motion(&Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.35));
        let u = arm
            .observe(&cfg, &pivot, &raw, &nominal, &turned, 1.0, Outlier::Slip)
            .unwrap();
        assert!(u.slipped && u.nis > cfg.slip_gate, "{u:?}");
        let (_, dr) = crate::geometry::pose_error(&arm.needle(&raw, &nominal), &turned);
        assert!(dr < 2f64.to_radians(), "{dr}");

        // the same far estimate where the needle cannot have moved (in tissue): refused, the
        // belief's mean unchanged
        let mut held = ArmErrors::new(&cfg);
        held.regrasp(&cfg, true, &nominal);
        held.observe(&cfg, &pivot, &raw, &nominal, &seen, 1.0, Outlier::Slip)
            .unwrap();
        let kept = held.needle(&raw, &nominal);
        let far = kept * motion(&Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.35));
        let u = held
            .observe(&cfg, &pivot, &raw, &nominal, &far, 1.0, Outlier::Reject)
            .unwrap();
        assert!(u.rejected && !u.slipped && u.nis > cfg.slip_gate, "{u:?}");
        let (dt, dr) = crate::geometry::pose_error(&held.needle(&raw, &nominal), &kept);
        assert!(dt < 1e-12 && dr < 1e-12, "{dt} {dr}");
    }

    #[test]
    fn non_finite_estimates_are_refused_and_change_nothing() {
        let cfg = BeliefConfig::default();
        let mut arm = ArmErrors::new(&cfg);
        arm.regrasp(&cfg, true, &Isometry3::identity());
        let before = arm.clone();
        let mut bad = Isometry3::identity();
        bad.translation.vector.x = f64::NAN;
        let r = arm.observe(
            &cfg,
            &Vector3::zeros(),
            &Isometry3::identity(),
            &Isometry3::identity(),
            &bad,
            1.0,
            Outlier::Slip,
        );
        assert_eq!(r, Err(BeliefError::IllConditioned));
        assert_eq!(arm.world, before.world);
        assert_eq!(arm.grasp, before.grasp);
    }
}
