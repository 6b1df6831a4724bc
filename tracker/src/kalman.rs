//! A Kalman filter on the needle tip pose (position and orientation), error-state on SE(3).
//!
//! State: the tip pose `T = (R, p)` in the left camera frame and a 6 × 6 covariance of the
//! perturbation `δ = (δp, δθ)` with `p_true = p + δp`, `R_true = exp(δθ) R` (metres, radians,
//! left-camera axes). Prediction:
//!
//! * **held** — the needle moves rigidly with the gripper holding it: `T ← Δ T` with `Δ` the
//!   gripper's commanded motion since the last frame, expressed in the left camera frame
//!   (`Δ = jaw_in_left(k) · jaw_in_left(k−1)⁻¹`); the covariance is rotated and grows by a
//!   process noise proportional to the motion plus a small constant per second;
//! * **free** — constant pose, process noise per second.
//!
//! A measurement whose innovation exceeds the χ² gate is rejected and counted as a miss, as is a
//! frame without a measurement; after `lost_after` consecutive misses the filter is
//! [`FilterStatus::Lost`] and the next accepted measurement re-initialises it.

use nalgebra::{Isometry3, Matrix6, Translation3, UnitQuaternion, Vector3, Vector6};
use serde::{Deserialize, Serialize};

use crate::error::ConfigError;

/// Filter settings (1-σ values).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct KalmanConfig {
    /// Position random walk when free, m/√s.
    pub position_noise: f64,
    /// Orientation random walk when free, rad/√s.
    pub rotation_noise: f64,
    /// Position noise of a held prediction per metre of commanded motion (slip, kinematics).
    pub held_position_per_m: f64,
    /// Orientation noise of a held prediction per radian of commanded rotation.
    pub held_rotation_per_rad: f64,
    /// Floor of the measurement 1-σ position, m.
    pub min_measurement_position: f64,
    /// Floor of the measurement 1-σ orientation, rad.
    pub min_measurement_rotation: f64,
    /// χ² gate (6 degrees of freedom) on the innovation; 22.46 is the 99.9 % quantile.
    pub gate: f64,
    /// Consecutive misses after which the track is lost.
    pub lost_after: u32,
}

impl Default for KalmanConfig {
    fn default() -> Self {
        Self {
            position_noise: 0.005,
            rotation_noise: 0.1,
            held_position_per_m: 0.1,
            held_rotation_per_rad: 0.1,
            min_measurement_position: 1.0e-3,
            min_measurement_rotation: 4f64.to_radians(),
            gate: 22.46,
            lost_after: 5,
        }
    }
}

impl KalmanConfig {
    /// Checks the ranges.
    ///
    /// # Errors
    /// [`ConfigError::OutOfRange`].
    pub fn validate(&self) -> Result<(), ConfigError> {
        let all = [
            self.position_noise,
            self.rotation_noise,
            self.held_position_per_m,
            self.held_rotation_per_rad,
            self.min_measurement_position,
            self.min_measurement_rotation,
        ];
        if all.iter().any(|v| !(v.is_finite() && *v >= 0.0)) {
            return Err(ConfigError::OutOfRange {
                field: "kalman noise",
                reason: "finite, ≥ 0",
            });
        }
        if !(self.gate.is_finite() && self.gate > 0.0) || self.lost_after == 0 {
            return Err(ConfigError::OutOfRange {
                field: "kalman.gate/lost_after",
                reason: "gate > 0, lost_after ≥ 1",
            });
        }
        Ok(())
    }
}

/// Track status.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum FilterStatus {
    /// No measurement accepted yet.
    Uninitialised,
    /// Tracking; `misses` consecutive frames without an accepted measurement.
    Tracking {
        /// Consecutive misses.
        misses: u32,
    },
    /// More than `lost_after` misses: the state is stale.
    Lost,
}

/// What an update did.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum UpdateOutcome {
    /// The state was (re)initialised from the measurement.
    Initialised,
    /// The measurement was fused; squared Mahalanobis distance of the innovation.
    Fused {
        /// νᵀ S⁻¹ ν.
        d2: f64,
    },
    /// The measurement was rejected by the gate.
    Rejected {
        /// νᵀ S⁻¹ ν.
        d2: f64,
    },
}

/// The tip-pose filter.
#[derive(Debug, Clone, PartialEq)]
pub struct PoseFilter {
    config: KalmanConfig,
    pose: Isometry3<f64>,
    cov: Matrix6<f64>,
    status: FilterStatus,
}

/// SO(3) log of `R_a R_bᵀ` (the left rotation error), rad.
fn rot_error(a: &UnitQuaternion<f64>, b: &UnitQuaternion<f64>) -> Vector3<f64> {
    (a * b.inverse()).scaled_axis()
}

impl PoseFilter {
    /// A filter with `config` (validated by the tracker).
    pub fn new(config: KalmanConfig) -> Self {
        Self {
            config,
            pose: Isometry3::identity(),
            cov: Matrix6::identity(),
            status: FilterStatus::Uninitialised,
        }
    }

    /// The status.
    pub fn status(&self) -> FilterStatus {
        self.status
    }

    /// True while tracking (initialised and not lost).
    pub fn is_tracking(&self) -> bool {
        matches!(self.status, FilterStatus::Tracking { .. })
    }

    /// The tip pose estimate in the left camera frame (meaningless while uninitialised).
    pub fn pose(&self) -> &Isometry3<f64> {
        &self.pose
    }

    /// The covariance of `(δp, δθ)`, m² and rad², left-camera axes.
    pub fn covariance(&self) -> &Matrix6<f64> {
        &self.cov
    }

    /// Prediction over `dt` seconds, with the holding gripper's motion `held` (left camera frame)
    /// or free (`None`).
    pub fn predict(&mut self, dt: f64, held: Option<&Isometry3<f64>>) {
        if matches!(self.status, FilterStatus::Uninitialised) {
            return;
        }
        let dt = if dt.is_finite() { dt.max(0.0) } else { 0.0 };
        let c = &self.config;
        let mut q = Matrix6::zeros();
        let qp = c.position_noise * c.position_noise * dt;
        let qr = c.rotation_noise * c.rotation_noise * dt;
        if let Some(delta) = held {
            let r = delta.rotation.to_rotation_matrix().into_inner();
            let mut f = Matrix6::zeros();
            f.fixed_view_mut::<3, 3>(0, 0).copy_from(&r);
            f.fixed_view_mut::<3, 3>(3, 3).copy_from(&r);
            // the translation of Δ also moves the position error through R_Δ only (Δ known)
            self.cov = f * self.cov * f.transpose();
            let p = delta * nalgebra::Point3::from(self.pose.translation.vector);
            self.pose =
                Isometry3::from_parts(Translation3::from(p), delta.rotation * self.pose.rotation);
            let moved = delta.translation.vector.norm();
            let turned = delta.rotation.angle();
            let sp = c.held_position_per_m * moved + c.held_rotation_per_rad * turned * 0.01;
            let sr = c.held_rotation_per_rad * turned;
            // held motion: the free random walk is replaced by a small fraction of it
            for i in 0..3 {
                q[(i, i)] = sp * sp + 0.01 * qp;
                q[(i + 3, i + 3)] = sr * sr + 0.01 * qr;
            }
        } else {
            for i in 0..3 {
                q[(i, i)] = qp;
                q[(i + 3, i + 3)] = qr;
            }
        }
        self.cov += q;
    }

    /// Records a frame without a measurement.
    pub fn miss(&mut self) {
        self.status = match self.status {
            FilterStatus::Uninitialised => FilterStatus::Uninitialised,
            FilterStatus::Lost => FilterStatus::Lost,
            FilterStatus::Tracking { misses } if misses + 1 >= self.config.lost_after => {
                FilterStatus::Lost
            }
            FilterStatus::Tracking { misses } => FilterStatus::Tracking { misses: misses + 1 },
        };
    }

    /// Fuses a measured tip pose with covariance `r` (same convention as the state).
    pub fn update(&mut self, z: &Isometry3<f64>, r: &Matrix6<f64>) -> UpdateOutcome {
        let c = &self.config;
        let mut r = *r;
        for i in 0..3 {
            r[(i, i)] = r[(i, i)].max(c.min_measurement_position.powi(2));
            r[(i + 3, i + 3)] = r[(i + 3, i + 3)].max(c.min_measurement_rotation.powi(2));
        }
        if !matches!(self.status, FilterStatus::Tracking { .. }) {
            self.pose = *z;
            self.cov = r;
            self.status = FilterStatus::Tracking { misses: 0 };
            return UpdateOutcome::Initialised;
        }
        let mut nu = Vector6::zeros();
        nu.fixed_rows_mut::<3>(0)
            .copy_from(&(z.translation.vector - self.pose.translation.vector));
        nu.fixed_rows_mut::<3>(3)
            .copy_from(&rot_error(&z.rotation, &self.pose.rotation));
        let s = self.cov + r;
        let Some(s_inv) = s.try_inverse() else {
            self.pose = *z;
            self.cov = r;
            return UpdateOutcome::Initialised;
        };
        let d2 = (nu.transpose() * s_inv * nu)[(0, 0)];
        if d2.is_nan() || d2 > c.gate {
            self.miss();
            return UpdateOutcome::Rejected { d2 };
        }
        let k = self.cov * s_inv;
        let dx = k * nu;
        let p = self.pose.translation.vector + dx.fixed_rows::<3>(0);
        let rot = UnitQuaternion::from_scaled_axis(dx.fixed_rows::<3>(3).into_owned())
            * self.pose.rotation;
        self.pose = Isometry3::from_parts(Translation3::from(p), rot);
        let i_k = Matrix6::identity() - k;
        // Joseph form keeps the covariance symmetric positive definite
        self.cov = i_k * self.cov * i_k.transpose() + k * r * k.transpose();
        self.status = FilterStatus::Tracking { misses: 0 };
        UpdateOutcome::Fused { d2 }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn pose(x: f64, yaw: f64) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(x, 0.01, 0.2),
            UnitQuaternion::from_euler_angles(0.0, 0.0, yaw),
        )
    }

    #[test]
    fn held_prediction_follows_the_gripper() {
        let mut f = PoseFilter::new(KalmanConfig::default());
        let r = Matrix6::identity() * 1e-8;
        assert_eq!(f.update(&pose(0.0, 0.0), &r), UpdateOutcome::Initialised);
        let delta = Isometry3::from_parts(
            Translation3::new(0.005, 0.0, 0.0),
            UnitQuaternion::from_euler_angles(0.0, 0.0, 0.1),
        );
        f.predict(0.03, Some(&delta));
        let expect = delta * pose(0.0, 0.0);
        assert!((f.pose().translation.vector - expect.translation.vector).norm() < 1e-12);
        assert!(f.pose().rotation.angle_to(&expect.rotation) < 1e-12);
        // a measurement at the predicted pose passes the gate
        assert!(matches!(
            f.update(&expect, &r),
            UpdateOutcome::Fused { d2 } if d2 < 1.0
        ));
    }

    #[test]
    fn fusing_reduces_variance_and_averages() {
        let mut f = PoseFilter::new(KalmanConfig::default());
        let r = Matrix6::identity() * 1e-6;
        f.update(&pose(0.0, 0.0), &r);
        let v0 = f.covariance()[(0, 0)];
        f.predict(0.0, None);
        f.update(&pose(0.001, 0.0), &r);
        assert!(f.covariance()[(0, 0)] < v0);
        let x = f.pose().translation.vector.x;
        assert!((x - 0.0005).abs() < 1e-6, "{x}");
    }

    #[test]
    fn outliers_are_gated_and_the_track_is_lost_after_n_misses() {
        let cfg = KalmanConfig {
            lost_after: 3,
            ..KalmanConfig::default()
        };
        let mut f = PoseFilter::new(cfg);
        let r = Matrix6::identity() * 1e-8;
        f.update(&pose(0.0, 0.0), &r);
        assert!(matches!(
            f.update(&pose(0.05, 1.0), &r),
            UpdateOutcome::Rejected { .. }
        ));
        assert_eq!(f.status(), FilterStatus::Tracking { misses: 1 });
        f.miss();
        assert!(f.is_tracking());
        f.miss();
        assert_eq!(f.status(), FilterStatus::Lost);
        // the next measurement re-initialises
        assert_eq!(f.update(&pose(0.05, 1.0), &r), UpdateOutcome::Initialised);
        assert!(f.is_tracking());
    }
}
