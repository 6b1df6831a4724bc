//! Camera-to-robot registration: the truth, and a drawn error for the old simulated lab.
//!
//! The main job's lab *estimates* its registration (beads on the jaws seen at a few poses, a
//! rigid fit: `crate::run::hand_eye`) and is judged against [`Registration::true_left_camera_in_base`].
//! The drawn estimate below is only what `--ideal-camera` hands the stack (a number, as the old
//! lab did), kept to measure what the honest registration costs.
//!
//! The world knows the true poses: the left camera `camera_in_world` and each arm's base
//! `base_in_world`, so the true registration is `left_camera_in_base = base_in_world⁻¹ ·
//! camera_in_world`. The stack only ever gets an **estimated** registration: the world draws, once
//! per arm, a small pose `E` (the world's [`PoseNoise`](super::PoseNoise)) **about the workspace
//! centre** — the world origin, the centre of the phantom's top — and the stack believes the arm's
//! base at `E · base_in_world`, so `estimated = (E · base_in_world)⁻¹ · camera_in_world`.
//!
//! Why about the workspace: a camera-to-robot registration is fitted to points the tool touches
//! (or a target it holds) in the workspace, so its error is smallest there; "1 mm / 1°" is the
//! error seen at the workspace, and its rotation part moves a tool 2 cm from the centre by
//! 0.35 mm, not by the 2.6 mm a 1° rotation about the arm's base 15 cm away would. (An error
//! drawn in the base frame, `E · left_camera_in_base`, rotates the camera about the base origin
//! and turns 1° into millimetres at the tool.) Hand the estimated registrations to the
//! tracker/FSM ([`Registration::estimated_hal`]); the renderer uses the true camera pose.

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

    /// The error of arm `arm`'s estimate of `left_camera_in_base`: `estimated · true⁻¹` (in
    /// the base frame); `None` for an arm index other than 0 or 1.
    pub fn error(&self, arm: usize) -> Option<Isometry3<f64>> {
        Some(
            self.estimated_left_camera_in_base.get(arm)?
                * self.true_left_camera_in_base.get(arm)?.inverse(),
        )
    }

    /// The error as the world-frame pose `E` the stack's belief of arm `arm` is off by:
    /// believed `base_in_world` = `E · base_in_world` (`camera_in_world` is the true left camera
    /// pose); `None` for an arm index other than 0 or 1.
    pub fn error_in_world(
        &self,
        arm: usize,
        camera_in_world: &Isometry3<f64>,
    ) -> Option<Isometry3<f64>> {
        let est = self.estimated_left_camera_in_base.get(arm)?;
        let tru = self.true_left_camera_in_base.get(arm)?;
        // base_in_world = camera_in_world · left_camera_in_base⁻¹
        Some((camera_in_world * est.inverse()) * (camera_in_world * tru.inverse()).inverse())
    }
}

#[cfg(test)]
mod tests {
    use crate::world::{PoseNoise, World, WorldConfig};
    use nalgebra::Point3;

    #[test]
    fn error_is_drawn_about_the_workspace_centre() {
        let cfg = WorldConfig {
            registration_error: PoseNoise::from_mm_deg(1.0, 1.0),
            ..WorldConfig::default()
        };
        let world = World::new(cfg.clone()).unwrap();
        let reg = world.registration();
        for arm in 0..2 {
            let e = reg.error_in_world(arm, &cfg.camera_in_world).unwrap();
            // a point at the workspace centre moves by the drawn translation only (≤ 5σ·√3),
            // a point 2 cm away by at most that plus 2 cm × the rotation (≤ 5° here)
            let at_centre = (e * Point3::origin()).coords.norm();
            assert!(at_centre < 8.7e-3, "{at_centre}");
            let p = Point3::new(0.02, 0.0, 0.0);
            let away = (e * p - p).norm();
            assert!(away < at_centre + 0.02 * e.rotation.angle() + 1e-12);
            assert!(e.rotation.angle() > 0.0 && e.rotation.angle() < 5f64.to_radians());
            // consistent with the base-frame form of the error
            let b = cfg.arms[arm].base_in_world;
            let believed_base =
                cfg.camera_in_world * reg.estimated_left_camera_in_base[arm].inverse();
            assert!(((e * b).translation.vector - believed_base.translation.vector).norm() < 1e-12);
        }
        assert!(reg.error(2).is_none() && reg.error_in_world(2, &cfg.camera_in_world).is_none());
    }
}
