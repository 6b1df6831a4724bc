//! The stereo rig: the calibration (what the tracker is told) and where the left camera is.

use super::{check_pose, check_positive, RenderError};
use mts_hal::{CameraModel, Distortion, Intrinsics, RobotRegistration, StereoCalibration};
use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Which camera of the pair.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Side {
    /// The left camera (the reference frame of the calibration).
    Left,
    /// The right camera.
    Right,
}

impl Side {
    /// Both sides, left first.
    pub const BOTH: [Side; 2] = [Side::Left, Side::Right];
}

/// A stereo pair placed in the world. The renderer draws with exactly this calibration.
#[derive(Debug, Clone, PartialEq)]
pub struct StereoRig {
    /// Intrinsics, distortion and `left_in_right` of the pair (and robot registrations).
    pub calibration: StereoCalibration,
    /// Left camera frame (OpenCV: `z` forward, `x` right, `y` down) in the world.
    pub left_camera_in_world: Isometry3<f64>,
}

/// A camera frame at `eye` looking at `target`, image `y` pointing down the world's `up`.
fn look_at(eye: &Point3<f64>, target: &Point3<f64>, up: &Vector3<f64>) -> Isometry3<f64> {
    let z = (target - eye).normalize();
    let x = z.cross(up).normalize();
    let y = z.cross(&x);
    let rot = Rotation3::from_basis_unchecked(&[x, y, z]);
    Isometry3::from_parts(
        Translation3::from(eye.coords),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

impl StereoRig {
    /// A toed-in pair of 1280×960, f = 1600 px cameras (Prosilica GC1290C, 6 mm lenses) with
    /// mild barrel distortion, converging on `target`: the midpoint of the optical centres is
    /// `distance` m from the target at `elevation` rad above the table plane (`z = 0`), on the
    /// `−y` side, and the cameras are `baseline` m apart along world `x` (left at `−x`).
    ///
    /// # Errors
    /// [`RenderError::InvalidInput`] for a non-positive distance or baseline, or an elevation
    /// outside (0, π/2).
    pub fn converging(
        target: Point3<f64>,
        distance: f64,
        baseline: f64,
        elevation: f64,
    ) -> Result<Self, RenderError> {
        check_positive("rig.distance", distance)?;
        check_positive("rig.baseline", baseline)?;
        if !(elevation > 0.0 && elevation < std::f64::consts::FRAC_PI_2) {
            return Err(RenderError::InvalidInput {
                what: "rig.elevation",
                reason: "must be in (0, pi/2)",
            });
        }
        let mid = target + distance * Vector3::new(0.0, -elevation.cos(), elevation.sin());
        let half = Vector3::new(0.5 * baseline, 0.0, 0.0);
        let up = Vector3::z();
        let left_in_world = look_at(&(mid - half), &target, &up);
        let right_in_world = look_at(&(mid + half), &target, &up);
        let left = CameraModel {
            intrinsics: Intrinsics::prosilica_gc1290c_6mm(),
            distortion: Distortion {
                k1: -0.12,
                k2: 0.09,
                p1: 4e-4,
                p2: -3e-4,
                k3: 0.0,
            },
        };
        let mut right_k = Intrinsics::prosilica_gc1290c_6mm();
        right_k.fx = 1604.0;
        right_k.fy = 1603.0;
        right_k.cx = 642.0;
        right_k.cy = 477.5;
        let right = CameraModel {
            intrinsics: right_k,
            distortion: Distortion {
                k1: -0.11,
                k2: 0.08,
                p1: -2e-4,
                p2: 5e-4,
                k3: 0.0,
            },
        };
        Ok(Self {
            calibration: StereoCalibration {
                left,
                right,
                left_in_right: right_in_world.inverse() * left_in_world,
                registrations: Vec::new(),
            },
            left_camera_in_world: left_in_world,
        })
    }

    /// The report-like default: converging on the world point (0, 0, 0.01) (the default tissue
    /// surface) from 0.30 m, 0.20 m baseline, 55° above the table.
    pub fn report_default() -> Self {
        // constant, valid arguments: cannot fail
        Self::converging(Point3::new(0.0, 0.0, 0.01), 0.30, 0.20, 55f64.to_radians())
            .unwrap_or_else(|_| unreachable!("constant arguments are valid"))
    }

    /// The same rig with both images scaled by `factor` (intrinsics scaled about the pixel-centre
    /// convention, sizes rounded), e.g. 0.5 for quick 640×480 tests.
    ///
    /// # Errors
    /// [`RenderError::InvalidInput`] unless `factor` is finite and the images keep ≥ 1 pixel.
    pub fn scaled(mut self, factor: f64) -> Result<Self, RenderError> {
        check_positive("scale factor", factor)?;
        for cam in [&mut self.calibration.left, &mut self.calibration.right] {
            let k = &mut cam.intrinsics;
            let w = (k.width as f64 * factor).round();
            let h = (k.height as f64 * factor).round();
            if w < 1.0 || h < 1.0 || w > 16384.0 || h > 16384.0 {
                return Err(RenderError::InvalidInput {
                    what: "scale factor",
                    reason: "image would be empty or too large",
                });
            }
            k.fx *= factor;
            k.fy *= factor;
            k.cx = (k.cx + 0.5) * factor - 0.5;
            k.cy = (k.cy + 0.5) * factor - 0.5;
            k.width = w as u32;
            k.height = h as u32;
        }
        Ok(self)
    }

    /// Adds (or replaces) the registration of `robot`, whose base frame is `base_in_world`.
    pub fn with_registration(mut self, robot: &str, base_in_world: &Isometry3<f64>) -> Self {
        let reg = RobotRegistration {
            robot: robot.to_string(),
            left_camera_in_base: base_in_world.inverse() * self.left_camera_in_world,
        };
        self.calibration.registrations.retain(|r| r.robot != robot);
        self.calibration.registrations.push(reg);
        self
    }

    /// The camera of `side` (intrinsics and distortion).
    pub fn camera(&self, side: Side) -> &CameraModel {
        match side {
            Side::Left => &self.calibration.left,
            Side::Right => &self.calibration.right,
        }
    }

    /// The camera frame of `side` in the world.
    pub fn camera_in_world(&self, side: Side) -> Isometry3<f64> {
        match side {
            Side::Left => self.left_camera_in_world,
            Side::Right => self.left_camera_in_world * self.calibration.left_in_right.inverse(),
        }
    }

    /// Projects a world point into the image of `side` (pixels, with distortion), or `None`
    /// behind the camera.
    pub fn project(&self, side: Side, p_world: &Point3<f64>) -> Option<nalgebra::Point2<f64>> {
        let p = self.camera_in_world(side).inverse_transform_point(p_world);
        self.camera(side).project(&p)
    }

    /// Checks the poses and image sizes.
    ///
    /// # Errors
    /// [`RenderError`] for NaN poses, zero-sized images or non-positive focal lengths.
    pub fn validate(&self) -> Result<(), RenderError> {
        check_pose("rig.left_camera_in_world", &self.left_camera_in_world)?;
        check_pose("rig.left_in_right", &self.calibration.left_in_right)?;
        for side in Side::BOTH {
            let cam = self.camera(side);
            let k = &cam.intrinsics;
            if k.width == 0 || k.height == 0 || k.width > 16384 || k.height > 16384 {
                return Err(RenderError::ImageSize {
                    width: k.width,
                    height: k.height,
                });
            }
            check_positive("intrinsics.fx", k.fx)?;
            check_positive("intrinsics.fy", k.fy)?;
            super::check_finite("intrinsics.c", &[k.cx, k.cy])?;
            super::check_finite("distortion", &cam.distortion.as_opencv())?;
        }
        Ok(())
    }
}

impl Default for StereoRig {
    fn default() -> Self {
        Self::report_default()
    }
}
