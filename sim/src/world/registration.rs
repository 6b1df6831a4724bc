//! Camera-to-robot registration with error.
//!
//! The world knows the true poses: the left camera `camera_in_world` and each arm's base
//! `base_in_world`, so the true registration is `left_camera_in_base = base_in_world⁻¹ ·
//! camera_in_world`. The stack only ever gets an **estimated** registration, the true one
//! perturbed by a seeded error: `estimated = E · true` with `E` drawn once per arm from the
//! world's [`PoseNoise`](super::PoseNoise) (a small pose in the arm's base frame). Hand the
//! estimated registrations to the tracker/FSM ([`Registration::estimated_hal`]); the renderer uses
//! the true camera pose.

use mts_hal::camera::RobotRegistration;
use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

/// True and estimated registrations of the left camera to both arms.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Registration {
    /// Arm names, as in the world's arm configs.
    pub robots: [String; 2],
    /// True `left_camera_in_base` per arm.
    pub true_left_camera_in_base: [Isometry3<f64>; 2],
    /// What the stack believes (true, perturbed by the seeded registration error).
    pub estimated_left_camera_in_base: [Isometry3<f64>; 2],
}

impl Registration {
    /// The estimated registrations in the HAL's form (for a `StereoCalibration`).
    pub fn estimated_hal(&self) -> Vec<RobotRegistration> {
        (0..2)
            .map(|i| RobotRegistration {
                robot: self.robots[i].clone(),
                left_camera_in_base: self.estimated_left_camera_in_base[i],
            })
            .collect()
    }

    /// The error of arm `arm`'s estimate: `estimated · true⁻¹` (in the base frame); `None` for an
    /// arm index other than 0 or 1.
    pub fn error(&self, arm: usize) -> Option<Isometry3<f64>> {
        Some(
            self.estimated_left_camera_in_base.get(arm)?
                * self.true_left_camera_in_base.get(arm)?.inverse(),
        )
    }
}
