//! The [`StereoCamera`] trait: a synchronised left/right RGB8 frame pair and its calibration.
//!
//! Camera frames follow OpenCV: `z` forward along the optical axis, `x` right, `y` down (metres).
//! Pixel coordinates: `u` right, `v` down; as in OpenCV, the centre of the top-left pixel is (0, 0).
//! Distortion is OpenCV's plumb-bob model `(k1, k2, p1, p2, k3)`.
//!
//! The stereo extrinsics are `left_in_right`: the transform taking a point in the left camera frame
//! to the right camera frame (OpenCV `stereoCalibrate`'s `R, T`: `p_r = R p_l + T`). The
//! registration to each robot is `left_camera_in_base` per arm.

use crate::error::ErrorType;
use nalgebra::{Isometry3, Point2, Point3};
use serde::{Deserialize, Serialize};
use std::time::Duration;

/// An RGB8 image, row-major, 3 bytes per pixel, no padding.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Image {
    /// Width, pixels.
    pub width: u32,
    /// Height, pixels.
    pub height: u32,
    /// `width * height * 3` bytes, R G B.
    pub data: Vec<u8>,
}

impl Image {
    /// A black image.
    pub fn new(width: u32, height: u32) -> Self {
        Self {
            width,
            height,
            data: vec![0; width as usize * height as usize * 3],
        }
    }

    /// True when `data` has exactly `width * height * 3` bytes and both sizes are non-zero.
    pub fn is_well_formed(&self) -> bool {
        self.width > 0
            && self.height > 0
            && self.data.len() == self.width as usize * self.height as usize * 3
    }

    /// The pixel at column `u`, row `v`, or `None` outside the image.
    pub fn pixel(&self, u: u32, v: u32) -> Option<[u8; 3]> {
        if u >= self.width || v >= self.height {
            return None;
        }
        let i = (v as usize * self.width as usize + u as usize) * 3;
        self.data.get(i..i + 3).map(|p| [p[0], p[1], p[2]])
    }
}

/// A synchronised stereo pair.
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct StereoFrame {
    /// Left image.
    pub left: Image,
    /// Right image.
    pub right: Image,
    /// Exposure time stamp on the camera's clock.
    pub timestamp: Duration,
}

/// Pinhole intrinsics, pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Intrinsics {
    /// Focal length along u, pixels.
    pub fx: f64,
    /// Focal length along v, pixels.
    pub fy: f64,
    /// Principal point u, pixels.
    pub cx: f64,
    /// Principal point v, pixels.
    pub cy: f64,
    /// Image width, pixels.
    pub width: u32,
    /// Image height, pixels.
    pub height: u32,
}

impl Intrinsics {
    /// The report's cameras: Prosilica GC1290C, 1280×960, 3.75 µm pixels, 6 mm lens
    /// ⇒ f = 6 mm / 3.75 µm = 1600 px, principal point at the centre.
    pub fn prosilica_gc1290c_6mm() -> Self {
        Self {
            fx: 1600.0,
            fy: 1600.0,
            cx: 639.5,
            cy: 479.5,
            width: 1280,
            height: 960,
        }
    }
}

/// OpenCV plumb-bob distortion coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Distortion {
    /// Radial r².
    pub k1: f64,
    /// Radial r⁴.
    pub k2: f64,
    /// Tangential.
    pub p1: f64,
    /// Tangential.
    pub p2: f64,
    /// Radial r⁶.
    pub k3: f64,
}

impl Distortion {
    /// OpenCV's order `[k1, k2, p1, p2, k3]`.
    pub fn as_opencv(&self) -> [f64; 5] {
        [self.k1, self.k2, self.p1, self.p2, self.k3]
    }

    /// Applies the distortion to normalised image coordinates `(x, y) = (X/Z, Y/Z)`.
    pub fn distort(&self, x: f64, y: f64) -> (f64, f64) {
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (self.k1 + r2 * (self.k2 + r2 * self.k3));
        let xd = x * radial + 2.0 * self.p1 * x * y + self.p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + self.p1 * (r2 + 2.0 * y * y) + 2.0 * self.p2 * x * y;
        (xd, yd)
    }
}

/// One calibrated camera.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CameraModel {
    /// Pinhole intrinsics.
    pub intrinsics: Intrinsics,
    /// Lens distortion.
    pub distortion: Distortion,
}

impl CameraModel {
    /// Projects a point in this camera's frame (m) to pixels, with distortion. `None` if the point
    /// is not in front of the camera (z ≤ 1 mm).
    pub fn project(&self, p: &Point3<f64>) -> Option<Point2<f64>> {
        if p.z.is_nan() || p.z <= 1e-3 {
            return None;
        }
        let (xd, yd) = self.distortion.distort(p.x / p.z, p.y / p.z);
        let k = &self.intrinsics;
        Some(Point2::new(k.fx * xd + k.cx, k.fy * yd + k.cy))
    }

    /// True if the pixel lies inside the image.
    pub fn in_image(&self, px: &Point2<f64>) -> bool {
        let k = &self.intrinsics;
        px.x >= 0.0 && px.y >= 0.0 && px.x < k.width as f64 && px.y < k.height as f64
    }
}

/// The registration of the stereo pair to one robot.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RobotRegistration {
    /// Robot name (e.g. `"PSM1"`).
    pub robot: String,
    /// Left camera frame in the robot's base frame.
    pub left_camera_in_base: Isometry3<f64>,
}

/// Full stereo calibration.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StereoCalibration {
    /// Left camera.
    pub left: CameraModel,
    /// Right camera.
    pub right: CameraModel,
    /// Maps left-camera points into the right camera frame (`p_r = left_in_right · p_l`).
    pub left_in_right: Isometry3<f64>,
    /// Camera-to-robot registrations.
    pub registrations: Vec<RobotRegistration>,
}

impl StereoCalibration {
    /// The registration to `robot`, if any.
    pub fn registration(&self, robot: &str) -> Option<&Isometry3<f64>> {
        self.registrations
            .iter()
            .find(|r| r.robot == robot)
            .map(|r| &r.left_camera_in_base)
    }

    /// Baseline (distance between the optical centres), m.
    pub fn baseline(&self) -> f64 {
        self.left_in_right.translation.vector.norm()
    }
}

/// A synchronised stereo camera.
pub trait StereoCamera: ErrorType {
    /// Captures the next frame pair into `frame`, reusing its buffers.
    fn capture_into(&mut self, frame: &mut StereoFrame) -> Result<(), Self::Error>;

    /// Captures the next frame pair into a new buffer.
    fn capture(&mut self) -> Result<StereoFrame, Self::Error> {
        let mut f = StereoFrame::default();
        self.capture_into(&mut f)?;
        Ok(f)
    }

    /// The calibration of the pair.
    fn calibration(&self) -> &StereoCalibration;
}

impl<T: StereoCamera + ?Sized> StereoCamera for &mut T {
    fn capture_into(&mut self, frame: &mut StereoFrame) -> Result<(), Self::Error> {
        (**self).capture_into(frame)
    }
    fn calibration(&self) -> &StereoCalibration {
        (**self).calibration()
    }
}

impl<T: StereoCamera + ?Sized> StereoCamera for Box<T> {
    fn capture_into(&mut self, frame: &mut StereoFrame) -> Result<(), Self::Error> {
        (**self).capture_into(frame)
    }
    fn calibration(&self) -> &StereoCalibration {
        (**self).calibration()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn projection_without_distortion_is_pinhole() {
        let cam = CameraModel {
            intrinsics: Intrinsics::prosilica_gc1290c_6mm(),
            distortion: Distortion::default(),
        };
        let px = cam.project(&Point3::new(0.01, -0.02, 0.2)).unwrap();
        assert!((px.x - (1600.0 * 0.05 + 639.5)).abs() < 1e-9);
        assert!((px.y - (1600.0 * -0.1 + 479.5)).abs() < 1e-9);
        assert!(cam.project(&Point3::new(0.0, 0.0, -1.0)).is_none());
        assert!(cam.in_image(&px));
    }

    #[test]
    fn distortion_matches_opencv_formula() {
        let d = Distortion {
            k1: -0.1,
            k2: 0.01,
            p1: 0.001,
            p2: -0.002,
            k3: 0.0,
        };
        let (x, y) = (0.2, -0.1);
        let r2: f64 = 0.05;
        let rad = 1.0 - 0.1 * r2 + 0.01 * r2 * r2;
        let (xd, yd) = d.distort(x, y);
        assert!((xd - (x * rad + 2.0 * 0.001 * x * y - 0.002 * (r2 + 2.0 * x * x))).abs() < 1e-15);
        assert!((yd - (y * rad + 0.001 * (r2 + 2.0 * y * y) + 2.0 * -0.002 * x * y)).abs() < 1e-15);
    }
}
