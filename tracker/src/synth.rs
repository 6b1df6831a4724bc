//! Synthetic stereo scenes for the tracker's own tests and benchmarks (drawn with OpenCV).
//!
//! This is **not** the project's renderer (that is `mts-sim`'s, which the tracker must not depend
//! on); it draws a projected, shaded yellow wire onto a cluttered tissue-coloured background with
//! sensor noise, so that tests have ground truth the tracker did not produce. Deterministic for a
//! seed.

use mts_hal::{
    CameraModel, Distortion, Image, Intrinsics, StereoCalibration, StereoFrame, SutureNeedle,
};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use opencv::core::{self, Mat, Point, Scalar};
use opencv::imgproc;
use opencv::prelude::*;

use crate::error::TrackError;

/// What hides part of the needle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Occlusion {
    /// Nothing.
    None,
    /// The tip end is in tissue: the last `fraction` of the arc is not drawn.
    TipInTissue {
        /// Hidden fraction of the arc length.
        fraction: f64,
    },
    /// The suture end is hidden (e.g. in the jaw or behind the gripper).
    SutureEndHidden {
        /// Hidden fraction of the arc length.
        fraction: f64,
    },
    /// A grey instrument shaft crosses the middle of the needle.
    Shaft {
        /// Hidden fraction of the arc length.
        fraction: f64,
    },
}

/// A scene to draw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Scene {
    /// The needle.
    pub needle: SutureNeedle,
    /// Ground truth needle frame in the left camera frame.
    pub needle_in_left: Isometry3<f64>,
    /// Occlusion.
    pub occlusion: Occlusion,
    /// Brightness factor (1 = nominal exposure).
    pub exposure: f64,
    /// Number of clutter shapes.
    pub clutter: usize,
    /// Sensor noise, 1-σ grey levels.
    pub noise: f64,
    /// Seed of the clutter and noise.
    pub seed: u64,
}

impl Scene {
    /// The report's needle at `needle_in_left`, lightly cluttered, nominal exposure.
    pub fn new(needle_in_left: Isometry3<f64>, seed: u64) -> Self {
        Self {
            needle: SutureNeedle::default(),
            needle_in_left,
            occlusion: Occlusion::None,
            exposure: 1.0,
            clutter: 40,
            noise: 3.0,
            seed,
        }
    }
}

/// A stereo rig like the report's: two 1280 × 960, f = 1600 px cameras, 120 mm baseline, verged
/// on a point 250 mm in front of the left camera, mild barrel distortion.
pub fn report_rig() -> StereoCalibration {
    let cam = CameraModel {
        intrinsics: Intrinsics::prosilica_gc1290c_6mm(),
        distortion: Distortion {
            k1: -0.08,
            k2: 0.02,
            p1: 0.0002,
            p2: -0.0001,
            k3: 0.0,
        },
    };
    let b: f64 = 0.12;
    let d: f64 = 0.25;
    let gamma = (b / d).atan();
    let right_in_left = Isometry3::from_parts(
        Translation3::new(b, 0.0, 0.0),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), -gamma),
    );
    StereoCalibration {
        left: cam,
        right: cam,
        left_in_right: right_in_left.inverse(),
        registrations: vec![],
    }
}

/// SplitMix64: a tiny deterministic generator (no dependency for the library).
#[derive(Debug, Clone)]
pub(crate) struct SplitMix(u64);

impl SplitMix {
    pub(crate) fn new(seed: u64) -> Self {
        Self(seed ^ 0x9E37_79B9_7F4A_7C15)
    }
    pub(crate) fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }
    /// Uniform in [0, 1).
    pub(crate) fn f(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }
    pub(crate) fn range(&mut self, lo: f64, hi: f64) -> f64 {
        lo + (hi - lo) * self.f()
    }
}

fn hsv_to_rgb(h_deg: f64, s: f64, v: f64) -> [f64; 3] {
    let c = v * s;
    let hp = (h_deg.rem_euclid(360.0)) / 60.0;
    let x = c * (1.0 - (hp % 2.0 - 1.0).abs());
    let (r, g, b) = match hp as u32 {
        0 => (c, x, 0.0),
        1 => (x, c, 0.0),
        2 => (0.0, c, x),
        3 => (0.0, x, c),
        4 => (x, 0.0, c),
        _ => (c, 0.0, x),
    };
    let m = v - c;
    [(r + m) * 255.0, (g + m) * 255.0, (b + m) * 255.0]
}

fn px(p: nalgebra::Point2<f64>) -> Point {
    // 4 fractional bits (shift = 4)
    Point::new((p.x * 16.0).round() as i32, (p.y * 16.0).round() as i32)
}

fn rgb(c: [f64; 3], exposure: f64) -> Scalar {
    Scalar::new(
        (c[0] * exposure).min(255.0),
        (c[1] * exposure).min(255.0),
        (c[2] * exposure).min(255.0),
        0.0,
    )
}

/// Draws one camera's image of `scene`; `to_cam` maps left-camera points into this camera.
fn draw(
    cam: &CameraModel,
    to_cam: &Isometry3<f64>,
    scene: &Scene,
    seed: u64,
) -> Result<Image, TrackError> {
    let k = &cam.intrinsics;
    let (w, h) = (k.width as i32, k.height as i32);
    let mut rng = SplitMix::new(seed);
    let e = scene.exposure;
    let mut img = Mat::new_rows_cols_with_default(h, w, core::CV_8UC3, Scalar::all(0.0))?;
    // tissue-coloured gradient background
    {
        let gx = rng.range(-0.3, 0.3);
        let gy = rng.range(-0.3, 0.3);
        let data = img.data_bytes_mut()?;
        for y in 0..h {
            for x in 0..w {
                let t = 0.75 + gx * (x as f64 / w as f64 - 0.5) + gy * (y as f64 / h as f64 - 0.5);
                let i = ((y * w + x) * 3) as usize;
                let base = [205.0 * t, 125.0 * t, 120.0 * t];
                for (c, b) in base.iter().enumerate() {
                    if let Some(p) = data.get_mut(i + c) {
                        *p = (b * e).clamp(0.0, 255.0) as u8;
                    }
                }
            }
        }
    }
    // clutter: shapes of non-yellow hues, and a few tiny yellow specks
    for _ in 0..scene.clutter {
        let hue = if rng.f() < 0.5 {
            rng.range(-20.0, 18.0)
        } else {
            rng.range(110.0, 340.0)
        };
        let col = rgb(hsv_to_rgb(hue, rng.range(0.2, 0.9), rng.range(0.2, 0.9)), e);
        let c = Point::new(
            rng.range(0.0, w as f64) as i32,
            rng.range(0.0, h as f64) as i32,
        );
        match rng.next_u64() % 3 {
            0 => imgproc::circle(
                &mut img,
                c,
                rng.range(5.0, 60.0) as i32,
                col,
                -1,
                imgproc::LINE_8,
                0,
            )?,
            1 => imgproc::rectangle_points(
                &mut img,
                c,
                Point::new(
                    c.x + rng.range(5.0, 120.0) as i32,
                    c.y + rng.range(5.0, 120.0) as i32,
                ),
                col,
                -1,
                imgproc::LINE_8,
                0,
            )?,
            _ => imgproc::line(
                &mut img,
                c,
                Point::new(
                    c.x + rng.range(-200.0, 200.0) as i32,
                    c.y + rng.range(-200.0, 200.0) as i32,
                ),
                col,
                rng.range(1.0, 8.0) as i32,
                imgproc::LINE_AA,
                0,
            )?,
        }
    }
    for _ in 0..6 {
        let c = Point::new(
            rng.range(0.0, w as f64) as i32,
            rng.range(0.0, h as f64) as i32,
        );
        imgproc::circle(
            &mut img,
            c,
            1,
            rgb(hsv_to_rgb(55.0, 0.9, 0.9), e),
            -1,
            imgproc::LINE_8,
            0,
        )?;
    }
    // the needle, tip-to-suture as a shaded polyline
    let needle = &scene.needle;
    let n_seg = 160;
    let alpha = needle.arc_angle;
    let (hide_lo, hide_hi, shaft) = match scene.occlusion {
        Occlusion::None => (2.0 * alpha, 2.0 * alpha, false),
        Occlusion::TipInTissue { fraction } => (alpha * (1.0 - fraction), alpha + 1.0, false),
        Occlusion::SutureEndHidden { fraction } => (-1.0, alpha * fraction, false),
        Occlusion::Shaft { fraction } => (
            alpha * (0.5 - fraction / 2.0),
            alpha * (0.5 + fraction / 2.0),
            true,
        ),
    };
    let light = Vector3::new(0.3, -0.6, -0.75).normalize();
    for i in 0..n_seg {
        let s0 = alpha * i as f64 / n_seg as f64;
        let s1 = alpha * (i + 1) as f64 / n_seg as f64;
        let sm = 0.5 * (s0 + s1);
        if sm >= hide_lo && sm <= hide_hi {
            continue;
        }
        let p0 = to_cam * (scene.needle_in_left * needle.point_at(s0));
        let p1 = to_cam * (scene.needle_in_left * needle.point_at(s1));
        let (Some(q0), Some(q1)) = (cam.project(&p0), cam.project(&p1)) else {
            continue;
        };
        let z = 0.5 * (p0.z + p1.z);
        let thick = (k.fx * needle.wire_diameter / z).round().max(1.0) as i32;
        // Lambert shading from the wire's outward normal, plus a sheen
        let centre = to_cam * (scene.needle_in_left * Point3::origin());
        let out = ((p0.coords + p1.coords) / 2.0 - centre.coords).normalize();
        let lam = 0.55 + 0.45 * out.dot(&light).abs();
        let col = hsv_to_rgb(52.0, 0.85, 0.95 * lam);
        imgproc::line(
            &mut img,
            px(q0),
            px(q1),
            rgb(col, e),
            thick,
            imgproc::LINE_AA,
            4,
        )?;
        if thick >= 4 && (i / 12) % 3 == 0 {
            // specular streak (white, rejected by the saturation floor)
            imgproc::line(
                &mut img,
                px(q0),
                px(q1),
                rgb([250.0, 250.0, 235.0], e),
                1,
                imgproc::LINE_AA,
                4,
            )?;
        }
    }
    if shaft {
        let sm = alpha * 0.5;
        let p = to_cam * (scene.needle_in_left * needle.point_at(sm));
        let t = to_cam.rotation
            * (scene.needle_in_left.rotation * Vector3::new(-sm.sin(), sm.cos(), 0.0));
        let half = needle.radius
            * alpha
            * match scene.occlusion {
                Occlusion::Shaft { fraction } => fraction / 2.0,
                _ => 0.0,
            };
        if let Some(q) = cam.project(&p) {
            // a bar across the needle, as wide as the hidden part
            let a = cam.project(&(p + t * half));
            let dir = a.map(|a| (a - q).normalize());
            if let Some(dir) = dir {
                let nrm = nalgebra::Vector2::new(-dir.y, dir.x);
                let wpx = a.map(|a| (a - q).norm() * 2.0).unwrap_or(10.0);
                let p0 = q - nrm * 300.0;
                let p1 = q + nrm * 300.0;
                imgproc::line(
                    &mut img,
                    px(p0),
                    px(p1),
                    rgb([110.0, 112.0, 118.0], e),
                    wpx.ceil() as i32 + 2,
                    imgproc::LINE_AA,
                    4,
                )?;
            }
        }
    }
    // sensor noise (approximately Gaussian: sum of uniforms)
    let mut data = img.data_bytes()?.to_vec();
    if scene.noise > 0.0 {
        for p in data.iter_mut() {
            let n = (rng.f() + rng.f() + rng.f() - 1.5) * 2.0 * scene.noise;
            *p = (*p as f64 + n).clamp(0.0, 255.0) as u8;
        }
    }
    Ok(Image {
        width: k.width,
        height: k.height,
        data,
    })
}

/// Draws the stereo pair of `scene` with `calibration`.
///
/// # Errors
/// [`TrackError::OpenCv`] if drawing fails.
pub fn render(calibration: &StereoCalibration, scene: &Scene) -> Result<StereoFrame, TrackError> {
    Ok(StereoFrame {
        left: draw(&calibration.left, &Isometry3::identity(), scene, scene.seed)?,
        right: draw(
            &calibration.right,
            &calibration.left_in_right,
            scene,
            scene.seed.wrapping_add(0x5151),
        )?,
        timestamp: std::time::Duration::ZERO,
    })
}

/// A random needle pose in front of the rig (centre 200–300 mm away, within ±40 mm laterally,
/// plane normal within 60° of facing the left camera) for seed `seed`.
pub fn random_pose(seed: u64) -> Isometry3<f64> {
    let mut r = SplitMix::new(seed.wrapping_mul(31).wrapping_add(7));
    let t = Vector3::new(
        r.range(-0.03, 0.04),
        r.range(-0.03, 0.03),
        r.range(0.21, 0.29),
    );
    // normal roughly toward the camera (−z), tilted up to 60°
    let tilt = r.range(0.0, 60f64.to_radians());
    let az = r.range(0.0, std::f64::consts::TAU);
    let n = -Vector3::new(tilt.sin() * az.cos(), tilt.sin() * az.sin(), tilt.cos());
    let spin = r.range(0.0, std::f64::consts::TAU);
    let align = UnitQuaternion::rotation_between(&Vector3::z(), &n)
        .unwrap_or_else(UnitQuaternion::identity);
    let rot = align * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), spin);
    Isometry3::from_parts(Translation3::from(t), rot)
}
