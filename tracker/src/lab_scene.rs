//! A second scene generator, written apart from [`crate::synth`] so that the tracker can be
//! measured on images it was not built with (issue 18).
//!
//! Where `synth` draws OpenCV polylines on a gradient, this one **ray-casts** each pixel of a
//! randomised rig: a textured tissue plane behind the needle (fractal value noise, vessels, wet
//! highlights, the endoscope light's fall-off), the needle as a shaded tube (co-located light,
//! specular streak, a **tapered tip** and a slightly thicker swaged tail), the **thread** leaving
//! the tail `N_S` as a thin coloured tube, an **instrument shaft** (a metallic cylinder in front
//! of the needle sized to hide a given fraction of the arc in the left view), lens distortion
//! (forward model; the pixel rays are found by Newton iterations of its own), a near-parallel
//! stereo pair rotated by 2°, white balance, blur and sensor noise. The needle's size and arc
//! fraction vary per seed. Deterministic for a seed.
//!
//! Nothing here is used by the tracker; the tracker's settings were not chosen on it (see
//! BENCHMARKS.md for which seeds were looked at while developing).

use mts_hal::{
    CameraModel, Distortion, Image, Intrinsics, StereoCalibration, StereoFrame, SutureNeedle,
};
use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector2, Vector3};
use opencv::core::{self, Mat, Size};
use opencv::imgproc;
use opencv::prelude::*;

use crate::error::TrackError;
use crate::synth::SplitMix;

/// A randomised stereo rig: two 1024 × 768 cameras with slightly different intrinsics, the
/// right one 40–70 mm to the right of the left one and rotated by 2° about a random axis
/// (mostly converging). With `distorted`, barrel distortion `k1 ∈ [−0.28, −0.08]` plus tangential
/// and higher terms; otherwise none.
pub fn lab_rig(seed: u64, distorted: bool) -> StereoCalibration {
    let mut r = SplitMix::new(seed.wrapping_mul(0x2545_F491).wrapping_add(11));
    let cam = |r: &mut SplitMix| {
        let f = r.range(1100.0, 1500.0);
        CameraModel {
            intrinsics: Intrinsics {
                fx: f,
                fy: f * r.range(0.995, 1.005),
                cx: 511.5 + r.range(-15.0, 15.0),
                cy: 383.5 + r.range(-12.0, 12.0),
                width: 1024,
                height: 768,
            },
            distortion: if distorted {
                Distortion {
                    k1: r.range(-0.28, -0.08),
                    k2: r.range(0.02, 0.12),
                    p1: r.range(-1e-3, 1e-3),
                    p2: r.range(-1e-3, 1e-3),
                    k3: r.range(-0.02, 0.02),
                }
            } else {
                Distortion::default()
            },
        }
    };
    let left = cam(&mut r);
    let right = cam(&mut r);
    let b = r.range(0.04, 0.07);
    // 2° about an axis within 30° of −y (converging), tilted randomly
    let tilt = r.range(0.0, 30f64.to_radians());
    let az = r.range(0.0, std::f64::consts::TAU);
    let axis = Vector3::new(tilt.sin() * az.cos(), -tilt.cos(), tilt.sin() * az.sin());
    let rot =
        UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(axis), 2f64.to_radians());
    let right_in_left = Isometry3::from_parts(
        Translation3::new(b, r.range(-1e-3, 1e-3), r.range(-1e-3, 1e-3)),
        rot,
    );
    StereoCalibration {
        left,
        right,
        left_in_right: right_in_left.inverse(),
        registrations: vec![],
    }
}

/// The thread's colour.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum ThreadColour {
    /// Violet (braided polyglactin).
    Violet,
    /// Blue (polypropylene).
    Blue,
    /// Black (silk, nylon).
    Black,
    /// Green.
    Green,
    /// Undyed, a pale beige.
    Undyed,
}

impl ThreadColour {
    fn rgb(self) -> [f64; 3] {
        match self {
            ThreadColour::Violet => [0.38, 0.18, 0.52],
            ThreadColour::Blue => [0.12, 0.25, 0.62],
            ThreadColour::Black => [0.07, 0.07, 0.08],
            ThreadColour::Green => [0.12, 0.42, 0.22],
            ThreadColour::Undyed => [0.80, 0.76, 0.68],
        }
    }
}

/// One scene of [`render_lab`].
#[derive(Debug, Clone, PartialEq)]
pub struct LabScene {
    /// The needle drawn.
    pub needle: SutureNeedle,
    /// Ground truth needle frame `N` in the left camera frame.
    pub needle_in_left: Isometry3<f64>,
    /// Arc length of the tip's taper, m.
    pub taper_length: f64,
    /// Fraction of the arc the shaft hides in the left view (0: no shaft).
    pub occluded_fraction: f64,
    /// Centre of the hidden part, as a fraction of the arc from `N_S` (0) to `N_T` (1).
    pub occlusion_centre: f64,
    /// Thread colour, or none drawn.
    pub thread: Option<ThreadColour>,
    /// Seed of everything else (texture, shaft, thread path, noise).
    pub seed: u64,
}

/// Needles of the generator: radius 8–20 mm, 1/4, 3/8, 1/2 or 5/8 circle, wire 0.5–1.0 mm.
fn random_needle(r: &mut SplitMix) -> SutureNeedle {
    let fractions = [0.25, 0.375, 0.375, 0.5, 0.5, 0.625];
    let frac = fractions[(r.next_u64() % fractions.len() as u64) as usize];
    let radius = r.range(0.008, 0.020);
    let wire = r.range(0.5e-3, 1.0e-3);
    SutureNeedle {
        radius,
        wire_diameter: wire,
        arc_angle: frac * std::f64::consts::TAU,
    }
}

/// A random scene for the rig `cal`: a random needle, its whole arc and the thread's first
/// 3 mm inside both images (20 px margin), centre 150–260 mm away, the plane within 70° of
/// facing the left camera (the normal `z` toward or away from it, at random); a shaft hiding `occluded_fraction` of the arc (centre anywhere that keeps
/// the hidden part on the needle), a random thread colour (one scene in ten without thread).
pub fn random_lab_scene(cal: &StereoCalibration, seed: u64, occluded_fraction: f64) -> LabScene {
    let mut r = SplitMix::new(seed.wrapping_mul(0x9E37).wrapping_add(0xABCD));
    let needle = random_needle(&mut r);
    let mut pose = Isometry3::identity();
    for _ in 0..400 {
        let z = r.range(0.15, 0.26);
        let t = Vector3::new(
            r.range(-0.06, 0.09) * z / 0.2,
            r.range(-0.05, 0.05) * z / 0.2,
            z,
        );
        let tilt = r.range(0.0, 70f64.to_radians());
        let az = r.range(0.0, std::f64::consts::TAU);
        // the needle's plane within 70° of facing the camera, its normal either way
        let facing = if r.f() < 0.5 { -1.0 } else { 1.0 };
        let n = Vector3::new(tilt.sin() * az.cos(), tilt.sin() * az.sin(), tilt.cos()) * facing;
        let align = UnitQuaternion::rotation_between(&Vector3::z(), &n)
            .unwrap_or_else(UnitQuaternion::identity);
        let spin = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), r.range(0.0, 6.3));
        pose = Isometry3::from_parts(Translation3::from(t), align * spin);
        let mut pts = needle.sample(40);
        let tail = needle.suture_end_in_needle();
        pts.push(tail * Point3::new(-0.003, 0.0, 0.0));
        let inside = |cam: &CameraModel, to: &Isometry3<f64>| {
            pts.iter().all(|p| {
                cam.project(&(to * (pose * p))).is_some_and(|q| {
                    let k = &cam.intrinsics;
                    q.x > 20.0
                        && q.y > 20.0
                        && q.x < k.width as f64 - 20.0
                        && q.y < k.height as f64 - 20.0
                })
            })
        };
        if inside(&cal.left, &Isometry3::identity()) && inside(&cal.right, &cal.left_in_right) {
            break;
        }
    }
    let half = occluded_fraction / 2.0;
    let occlusion_centre = r.range(half, 1.0 - half);
    let colours = [
        ThreadColour::Violet,
        ThreadColour::Violet,
        ThreadColour::Blue,
        ThreadColour::Black,
        ThreadColour::Green,
        ThreadColour::Undyed,
    ];
    let thread = if r.f() < 0.1 {
        None
    } else {
        Some(colours[(r.next_u64() % colours.len() as u64) as usize])
    };
    LabScene {
        needle,
        needle_in_left: pose,
        taper_length: r.range(0.8e-3, 2.0e-3),
        occluded_fraction,
        occlusion_centre,
        thread,
        seed: r.next_u64(),
    }
}

// ---------------------------------------------------------------------------------------------
// texture

fn hash2(ix: i64, iy: i64, salt: u64) -> f64 {
    let mut h = (ix as u64).wrapping_mul(0x9E37_79B1_85EB_CA87)
        ^ (iy as u64).wrapping_mul(0xC2B2_AE3D_27D4_EB4F)
        ^ salt.wrapping_mul(0x1656_67B1_9E37_79F9);
    h ^= h >> 29;
    h = h.wrapping_mul(0xBF58_476D_1CE4_E5B9);
    h ^= h >> 32;
    (h >> 11) as f64 / (1u64 << 53) as f64
}

/// Smooth value noise in [0, 1].
fn value_noise(x: f64, y: f64, salt: u64) -> f64 {
    let (fx, fy) = (x.floor(), y.floor());
    let (ix, iy) = (fx as i64, fy as i64);
    let (tx, ty) = (x - fx, y - fy);
    let s = |t: f64| t * t * (3.0 - 2.0 * t);
    let (sx, sy) = (s(tx), s(ty));
    let a = hash2(ix, iy, salt);
    let b = hash2(ix + 1, iy, salt);
    let c = hash2(ix, iy + 1, salt);
    let d = hash2(ix + 1, iy + 1, salt);
    (a + (b - a) * sx) + ((c + (d - c) * sx) - (a + (b - a) * sx)) * sy
}

fn fbm(x: f64, y: f64, salt: u64, octaves: usize) -> f64 {
    let (mut sum, mut amp, mut f, mut norm) = (0.0, 1.0, 1.0, 0.0);
    for o in 0..octaves {
        sum += amp * value_noise(x * f, y * f, salt.wrapping_add(o as u64));
        norm += amp;
        amp *= 0.5;
        f *= 2.03;
    }
    sum / norm
}

/// A tissue palette: base, dark (vessels, folds) and pale colours, linear RGB in [0, 1].
fn palette(r: &mut SplitMix) -> [[f64; 3]; 3] {
    match r.next_u64() % 3 {
        // pink mucosa
        0 => [[0.78, 0.42, 0.42], [0.45, 0.10, 0.14], [0.92, 0.70, 0.68]],
        // red muscle
        1 => [[0.62, 0.20, 0.18], [0.32, 0.06, 0.07], [0.80, 0.45, 0.40]],
        // pale silicone phantom
        _ => [[0.86, 0.62, 0.55], [0.60, 0.35, 0.33], [0.95, 0.82, 0.76]],
    }
}

// ---------------------------------------------------------------------------------------------
// geometry of one view

/// Distorted pixel → ray direction (z = 1) of this camera, by Newton's method on the forward
/// model (numerical Jacobian).
fn pixel_ray(cam: &CameraModel, u: f64, v: f64) -> Vector3<f64> {
    let k = &cam.intrinsics;
    let target = Vector2::new((u - k.cx) / k.fx, (v - k.cy) / k.fy);
    let mut x = target;
    let f = |p: &Vector2<f64>| {
        let (a, b) = cam.distortion.distort(p.x, p.y);
        Vector2::new(a, b)
    };
    for _ in 0..6 {
        let e = f(&x) - target;
        if e.norm() < 1e-12 {
            break;
        }
        let h = 1e-6;
        let jx = (f(&(x + Vector2::new(h, 0.0))) - f(&x)) / h;
        let jy = (f(&(x + Vector2::new(0.0, h))) - f(&x)) / h;
        let j = nalgebra::Matrix2::from_columns(&[jx, jy]);
        match j.try_inverse() {
            Some(ji) => x -= ji * e,
            None => break,
        }
    }
    Vector3::new(x.x, x.y, 1.0)
}

/// A tube along a polyline (centre points in this camera's frame, radius per point, colour).
struct Tube {
    pts: Vec<Point3<f64>>,
    radius: Vec<f64>,
    albedo: [f64; 3],
    specular: f64,
    shininess: f64,
}

/// Per-pixel nearest tube hit: (depth, colour, coverage).
type Hit = Option<(f64, [f64; 3], f64)>;

/// Splats a tube into the per-pixel buffer `hits` (`w × h`), keeping the nearest surface; within
/// the tube each pixel takes its segment of largest coverage.
fn splat_tube(cam: &CameraModel, tube: &Tube, hits: &mut [Hit], light: &Vector3<f64>) {
    let k = &cam.intrinsics;
    let (w, h) = (k.width as i64, k.height as i64);
    let mut own: Vec<Hit> = vec![None; hits.len()];
    let proj: Vec<Option<Point2<f64>>> = tube.pts.iter().map(|p| cam.project(p)).collect();
    for i in 0..tube.pts.len().saturating_sub(1) {
        let (Some(a), Some(b)) = (proj[i], proj[i + 1]) else {
            continue;
        };
        let (pa, pb) = (tube.pts[i], tube.pts[i + 1]);
        let fa = k.fx * tube.radius[i] / pa.z;
        let fb = k.fx * tube.radius[i + 1] / pb.z;
        let reach = fa.max(fb) + 1.5;
        let x0 = (a.x.min(b.x) - reach).floor().max(0.0) as i64;
        let x1 = (a.x.max(b.x) + reach).ceil().min((w - 1) as f64) as i64;
        let y0 = (a.y.min(b.y) - reach).floor().max(0.0) as i64;
        let y1 = (a.y.max(b.y) + reach).ceil().min((h - 1) as f64) as i64;
        let ab = b - a;
        let l2 = ab.norm_squared().max(1e-12);
        let tangent3 = (pb - pa).normalize();
        for y in y0..=y1 {
            for x in x0..=x1 {
                let p = Vector2::new(x as f64, y as f64);
                let t = ((p - a.coords).dot(&ab) / l2).clamp(0.0, 1.0);
                let foot = a.coords + ab * t;
                let d = (p - foot).norm();
                let half = fa + (fb - fa) * t;
                let cover = (half + 0.5 - d).clamp(0.0, 1.0);
                if cover <= 0.0 {
                    continue;
                }
                let c3 = pa.coords + (pb.coords - pa.coords) * t;
                let depth = c3.z;
                let idx = (y * w + x) as usize;
                if let Some(Some((_, _, c))) = own.get(idx) {
                    if *c >= cover {
                        continue;
                    }
                }
                // the tube's normal from the offset across it
                let view = c3.normalize();
                let lateral = {
                    let l = tangent3.cross(&view);
                    let n = l.norm();
                    if n < 1e-9 {
                        Vector3::x()
                    } else {
                        l / n
                    }
                };
                let side = (p - foot).dot(&Vector2::new(lateral.x, lateral.y)).signum();
                let o = if half > 1e-6 {
                    (d / half).min(1.0) * side
                } else {
                    0.0
                };
                let nrm = lateral * o - view * (1.0 - o * o).max(0.0).sqrt();
                let diffuse = 0.22 + 0.78 * nrm.dot(light).max(0.0);
                let hv = (light - view).normalize();
                let spec = tube.specular * nrm.dot(&hv).max(0.0).powf(tube.shininess);
                let col = [
                    tube.albedo[0] * diffuse + spec,
                    tube.albedo[1] * diffuse + spec,
                    tube.albedo[2] * diffuse + spec * 0.95,
                ];
                if let Some(slot) = own.get_mut(idx) {
                    *slot = Some((depth, col, cover));
                }
            }
        }
    }
    for (slot, mine) in hits.iter_mut().zip(own) {
        if let Some(m) = mine {
            if slot.is_none_or(|s| s.0 > m.0) {
                *slot = Some(m);
            }
        }
    }
}

/// A point on a cubic Bézier curve.
fn bezier(p: &[Point3<f64>; 4], t: f64) -> Point3<f64> {
    let u = 1.0 - t;
    Point3::from(
        p[0].coords * (u * u * u)
            + p[1].coords * (3.0 * u * u * t)
            + p[2].coords * (3.0 * u * t * t)
            + p[3].coords * (t * t * t),
    )
}

/// The scene's shaft in the left camera frame: a point on its axis, the unit axis, its radius,
/// and the axis parameter range (one end capped near the needle, the other far off).
struct Shaft {
    origin: Vector3<f64>,
    axis: Vector3<f64>,
    radius: f64,
    t_min: f64,
    t_max: f64,
    grey: f64,
}

impl Shaft {
    /// Ray (from `o`, direction `d`) ∩ cylinder: the nearest hit's distance along `d` and the
    /// surface normal.
    fn hit(&self, o: &Vector3<f64>, d: &Vector3<f64>) -> Option<(f64, Vector3<f64>)> {
        let w = o - self.origin;
        let dp = d - self.axis * d.dot(&self.axis);
        let wp = w - self.axis * w.dot(&self.axis);
        let a = dp.norm_squared();
        let b = 2.0 * dp.dot(&wp);
        let c = wp.norm_squared() - self.radius * self.radius;
        let disc = b * b - 4.0 * a * c;
        if a < 1e-15 || disc < 0.0 {
            return None;
        }
        let s = (-b - disc.sqrt()) / (2.0 * a);
        if s <= 0.0 {
            return None;
        }
        let p = o + d * s;
        let along = (p - self.origin).dot(&self.axis);
        if along < self.t_min || along > self.t_max {
            return None;
        }
        let n = (p - self.origin - self.axis * along).normalize();
        Some((s, n))
    }
}

/// Places the shaft so that it hides `fraction` of the arc around `centre` in the left view:
/// a cylinder crossing the camera ray through the hidden part's middle, at the depth where its
/// silhouette covers that much (bisection on the depth).
fn place_shaft(scene: &LabScene, r: &mut SplitMix) -> Option<Shaft> {
    if scene.occluded_fraction <= 0.0 {
        return None;
    }
    let nd = &scene.needle;
    let alpha = nd.arc_angle;
    let sc = scene.occlusion_centre * alpha;
    let mid = scene.needle_in_left * nd.point_at(sc);
    let tan = scene.needle_in_left.rotation * Vector3::new(-sc.sin(), sc.cos(), 0.0);
    let ray = mid.coords.normalize();
    // the axis: across the needle in the image (perpendicular to the ray and the tangent), tilted
    let across = tan.cross(&ray).normalize();
    let along = ray.cross(&across).normalize();
    let tilt = r.range(-0.3, 0.3);
    let axis = (across * tilt.cos() + along * tilt.sin()).normalize();
    let radius = r.range(2.5e-3, 4.2e-3);
    let grey = r.range(0.12, 0.5);
    let side = if r.f() < 0.5 { 1.0 } else { -1.0 };
    let samples = 400;
    let hidden = |depth: f64| -> f64 {
        let shaft = Shaft {
            origin: ray * depth,
            axis,
            radius,
            t_min: -1.0,
            t_max: 1.0,
            grey,
        };
        let mut n = 0;
        for i in 0..samples {
            let s = alpha * (i as f64 + 0.5) / samples as f64;
            let p = (scene.needle_in_left * nd.point_at(s)).coords;
            // the ray direction has z = 1, so the hit's parameter is its depth
            if shaft
                .hit(&Vector3::zeros(), &(p / p.z))
                .is_some_and(|(t, _)| t < p.z)
            {
                n += 1;
            }
        }
        n as f64 / samples as f64
    };
    // nearer → larger silhouette: bisect the depth between 20 mm and just in front of the needle
    let (mut lo, mut hi) = (0.02, mid.coords.norm() - radius - 1e-3);
    if hi <= lo {
        return None;
    }
    for _ in 0..40 {
        let m = 0.5 * (lo + hi);
        if hidden(m) > scene.occluded_fraction {
            lo = m;
        } else {
            hi = m;
        }
    }
    let depth = 0.5 * (lo + hi);
    // one end of the instrument a little past the needle, the other far away
    let reach = nd.radius * 1.5 / (mid.coords.norm() / depth);
    let (t_min, t_max) = if side > 0.0 {
        (-reach, 1.0)
    } else {
        (-1.0, reach)
    };
    Some(Shaft {
        origin: ray * depth,
        axis,
        radius,
        t_min,
        t_max,
        grey,
    })
}

/// Draws one camera's image; `to_cam` maps left-camera points into this camera.
fn draw(
    cam: &CameraModel,
    to_cam: &Isometry3<f64>,
    scene: &LabScene,
    shaft: Option<&Shaft>,
    look: &Look,
    noise_seed: u64,
) -> Result<Image, TrackError> {
    let k = &cam.intrinsics;
    let (w, h) = (k.width as usize, k.height as usize);
    // unit vector toward the light, which sits beside the lens
    let toward_light = Vector3::new(0.15, -0.25, -1.0).normalize();
    // tubes in this camera
    let nd = &scene.needle;
    let alpha = nd.arc_angle;
    let n_s = 700;
    let mut npts = Vec::with_capacity(n_s + 1);
    let mut nrad = Vec::with_capacity(n_s + 1);
    for i in 0..=n_s {
        let s = alpha * i as f64 / n_s as f64;
        npts.push(to_cam * (scene.needle_in_left * nd.point_at(s)));
        let from_tip = nd.radius * (alpha - s);
        let taper = (from_tip / scene.taper_length).min(1.0);
        let swage = if nd.radius * s < 1.5e-3 { 1.08 } else { 1.0 };
        nrad.push(0.5 * nd.wire_diameter * taper.max(0.04) * swage);
    }
    let needle_tube = Tube {
        pts: npts,
        radius: nrad,
        albedo: look.needle_albedo,
        specular: look.needle_specular,
        shininess: look.needle_shininess,
    };
    let mut hits: Vec<Hit> = vec![None; w * h];
    splat_tube(cam, &needle_tube, &mut hits, &toward_light);
    if let Some(colour) = scene.thread {
        let tail = scene.needle_in_left * nd.suture_end_in_needle();
        let back = tail.rotation * -Vector3::x();
        let p0 = tail * Point3::origin();
        let ctrl = [
            p0,
            p0 + back * look.thread_lengths[0],
            p0 + back * look.thread_lengths[1] + look.thread_bend[0],
            p0 + back * look.thread_lengths[2] + look.thread_bend[1],
        ];
        let m = 500;
        let pts: Vec<Point3<f64>> = (0..=m)
            .map(|i| to_cam * bezier(&ctrl, i as f64 / m as f64))
            .collect();
        let thread = Tube {
            radius: vec![0.5 * look.thread_diameter; pts.len()],
            pts,
            albedo: colour.rgb(),
            specular: 0.08,
            shininess: 12.0,
        };
        splat_tube(cam, &thread, &mut hits, &toward_light);
    }
    // the tissue plane and the shaft, in this camera
    let cam_from_left = to_cam;
    let plane_p = cam_from_left * look.plane_point;
    let plane_n = cam_from_left.rotation * look.plane_normal;
    // texture axes in the left frame (the same texture in both views)
    let (pe1, pe2) = {
        let n = look.plane_normal;
        let a = if n.x.abs() < 0.9 {
            Vector3::x()
        } else {
            Vector3::y()
        };
        let e1 = (a - n * n.dot(&a)).normalize();
        (e1, n.cross(&e1))
    };
    // texture coordinates must be the plane's own (same in both views): express in left frame
    let left_from_cam = cam_from_left.inverse();
    let shaft_cam = shaft.map(|s| Shaft {
        origin: cam_from_left * Point3::from(s.origin) - Point3::origin(),
        axis: cam_from_left.rotation * s.axis,
        radius: s.radius,
        t_min: s.t_min,
        t_max: s.t_max,
        grey: s.grey,
    });
    let pal = &look.palette;
    let mut buf = vec![0f32; w * h * 3];
    for y in 0..h {
        for x in 0..w {
            let d = pixel_ray(cam, x as f64, y as f64);
            let dn = d.normalize();
            // tissue
            let denom = plane_n.dot(&d);
            let mut col = [0.0f64; 3];
            let mut tissue_depth = f64::MAX;
            if denom.abs() > 1e-9 {
                let s = plane_n.dot(&plane_p.coords) / denom;
                if s > 0.0 {
                    let p = d * s;
                    tissue_depth = p.z;
                    let pl = left_from_cam * Point3::from(p);
                    let q = pl.coords - look.plane_point.coords;
                    let (tu, tv) = (q.dot(&pe1) * 1e3, q.dot(&pe2) * 1e3); // mm
                    let base = fbm(tu / 9.0, tv / 9.0, look.salt, 5);
                    let fine = fbm(tu / 1.3, tv / 1.3, look.salt ^ 0x55, 3);
                    let vessel = {
                        let v = fbm(tu / 14.0, tv / 14.0, look.salt ^ 0xAA, 4);
                        (1.0 - ((v - 0.5).abs() * 40.0).min(1.0)).powi(2) * look.vessels
                    };
                    let mixv = (base * 1.3 - 0.15).clamp(0.0, 1.0);
                    for c in 0..3 {
                        let b = pal[0][c] * (1.0 - mixv) + pal[2][c] * mixv;
                        let v = b * (0.85 + 0.3 * fine);
                        col[c] = v * (1.0 - 0.7 * vessel) + pal[1][c] * 0.7 * vessel;
                    }
                    let lam = plane_n.dot(&-dn).abs().max(0.2);
                    let wet = if value_noise(tu * 1.7, tv * 1.7, look.salt ^ 0x77) > 0.96 {
                        0.6
                    } else {
                        0.0
                    };
                    for c in col.iter_mut() {
                        *c = *c * (0.35 + 0.65 * lam) + wet;
                    }
                }
            }
            // shaft
            let mut shaft_depth = f64::MAX;
            if let Some(sh) = &shaft_cam {
                if let Some((s, n)) = sh.hit(&Vector3::zeros(), &dn) {
                    let p = dn * s;
                    if p.z < tissue_depth {
                        shaft_depth = p.z;
                        let diff = 0.25 + 0.75 * n.dot(&toward_light).max(0.0);
                        let hv = (toward_light - dn).normalize();
                        let spec = 0.5 * n.dot(&hv).max(0.0).powf(30.0);
                        for c in col.iter_mut() {
                            *c = sh.grey * diff + spec;
                        }
                    }
                }
            }
            // tubes (needle, thread) over what lies behind them
            if let Some(Some((dz, tc, cover))) = hits.get(y * w + x) {
                if *dz < shaft_depth && *dz < tissue_depth {
                    for c in 0..3 {
                        col[c] = col[c] * (1.0 - cover) + tc[c] * cover;
                    }
                }
            }
            // endoscope light fall-off, exposure, white balance
            let rr =
                ((x as f64 - k.cx).powi(2) + (y as f64 - k.cy).powi(2)) / (k.width as f64).powi(2);
            let fall = 1.0 - look.vignette * rr * 2.0;
            for c in 0..3 {
                let v = col[c] * fall * look.exposure * look.white[c];
                buf[(y * w + x) * 3 + c] = (v.clamp(0.0, 1.0) * 255.0) as f32;
            }
        }
    }
    // lens blur, then sensor noise
    let mut m = Mat::new_rows_cols_with_default(
        h as i32,
        w as i32,
        core::CV_32FC3,
        core::Scalar::all(0.0),
    )?;
    m.data_typed_mut::<core::Vec3f>()?
        .iter_mut()
        .zip(buf.chunks_exact(3))
        .for_each(|(d, s)| *d = core::Vec3f::from([s[0], s[1], s[2]]));
    let mut blurred = Mat::default();
    imgproc::gaussian_blur(
        &m,
        &mut blurred,
        Size::new(0, 0),
        look.blur_px,
        look.blur_px,
        core::BORDER_REFLECT,
    )?;
    let mut rng = SplitMix::new(noise_seed);
    let mut data = Vec::with_capacity(w * h * 3);
    for p in blurred.data_typed::<core::Vec3f>()? {
        for c in 0..3 {
            // Gaussian by Box–Muller
            let u1 = rng.f().max(1e-12);
            let u2 = rng.f();
            let g = (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos();
            data.push((p[c] as f64 + g * look.noise).round().clamp(0.0, 255.0) as u8);
        }
    }
    Ok(Image {
        width: k.width,
        height: k.height,
        data,
    })
}

/// The scene's look (everything but geometry), drawn from its seed.
struct Look {
    palette: [[f64; 3]; 3],
    salt: u64,
    plane_point: Point3<f64>,
    plane_normal: Vector3<f64>,
    needle_albedo: [f64; 3],
    needle_specular: f64,
    needle_shininess: f64,
    thread_diameter: f64,
    thread_lengths: [f64; 3],
    thread_bend: [Vector3<f64>; 2],
    exposure: f64,
    white: [f64; 3],
    vignette: f64,
    vessels: f64,
    blur_px: f64,
    noise: f64,
}

fn look(scene: &LabScene, r: &mut SplitMix) -> Look {
    let c = scene.needle_in_left.translation.vector;
    let behind = 1.2 * scene.needle.radius + r.range(0.003, 0.02);
    let tilt = r.range(0.0, 30f64.to_radians());
    let az = r.range(0.0, std::f64::consts::TAU);
    let plane_normal = Vector3::new(tilt.sin() * az.cos(), tilt.sin() * az.sin(), -tilt.cos());
    // yellow paint: hue 44–60°, saturation 0.55–0.9
    let hue = r.range(44.0, 60.0);
    let sat = r.range(0.55, 0.9);
    let val = r.range(0.75, 0.95);
    let hp = hue / 60.0;
    let cc = val * sat;
    let xx = cc * (1.0 - (hp % 2.0 - 1.0).abs());
    let m = val - cc;
    let needle_albedo = [cc + m, xx + m, m];
    let l0 = r.range(0.004, 0.01);
    let bend = |r: &mut SplitMix| {
        Vector3::new(
            r.range(-0.02, 0.02),
            r.range(-0.02, 0.02),
            r.range(0.0, 0.015),
        )
    };
    Look {
        palette: palette(r),
        salt: r.next_u64(),
        plane_point: Point3::from(c + c.normalize() * behind),
        plane_normal,
        needle_albedo,
        needle_specular: r.range(0.2, 0.55),
        needle_shininess: r.range(15.0, 60.0),
        thread_diameter: r.range(0.25e-3, 0.5e-3),
        thread_lengths: [l0, l0 + r.range(0.01, 0.02), l0 + r.range(0.02, 0.05)],
        thread_bend: [bend(r), bend(r)],
        exposure: r.range(0.75, 1.25),
        white: [r.range(0.92, 1.08), 1.0, r.range(0.92, 1.08)],
        vignette: r.range(0.1, 0.45),
        vessels: r.range(0.0, 0.6),
        blur_px: r.range(0.5, 1.0),
        noise: r.range(1.5, 4.5),
    }
}

/// Renders the stereo pair of `scene` with `calibration`.
///
/// # Errors
/// [`TrackError::OpenCv`] if OpenCV's blur fails.
pub fn render_lab(
    calibration: &StereoCalibration,
    scene: &LabScene,
) -> Result<StereoFrame, TrackError> {
    let mut r = SplitMix::new(scene.seed);
    let shaft = place_shaft(scene, &mut r);
    let lk = look(scene, &mut r);
    Ok(StereoFrame {
        left: draw(
            &calibration.left,
            &Isometry3::identity(),
            scene,
            shaft.as_ref(),
            &lk,
            scene.seed ^ 0x1111,
        )?,
        right: draw(
            &calibration.right,
            &calibration.left_in_right,
            scene,
            shaft.as_ref(),
            &lk,
            scene.seed ^ 0x2222,
        )?,
        timestamp: std::time::Duration::ZERO,
    })
}
