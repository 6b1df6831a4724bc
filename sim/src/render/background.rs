//! The static background (table, clutter, tissue phantom), ray cast once per pixel and cached.

use super::colour::{fbm, hsv_to_rgb, rgb_to_linear, value_noise, Codec};
use super::raster::{Lights, LinMaterial, View};
use super::scene::{Backdrop, Lighting, Material, TissuePhantom};
use mts_hal::Distortion;
use nalgebra::{Isometry3, Point3, Vector2, Vector3};
use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;

/// The cached background of one camera: sRGB pixels and camera-frame depth (m, ∞ = nothing).
#[derive(Debug, Clone)]
pub(crate) struct Background {
    pub(crate) rgb: Vec<u8>,
    pub(crate) depth: Vec<f32>,
}

/// An ellipsoid resting on the table (table frame).
#[derive(Debug, Clone)]
pub(crate) struct Blob {
    centre: Point3<f64>,
    axes: Vector3<f64>,
    /// (sin, cos) of the yaw about the table's z.
    yaw: (f64, f64),
    /// Radius of the bounding sphere, m.
    bound: f64,
    material: LinMaterial,
}

/// Makes the clutter blobs of `backdrop` (deterministic in its seed).
pub(crate) fn clutter_blobs(backdrop: &Backdrop) -> Vec<Blob> {
    let c = &backdrop.clutter;
    let mut rng = ChaCha8Rng::seed_from_u64(c.seed);
    let mut out = Vec::with_capacity(c.blobs + c.distractors);
    let total = c.blobs + c.distractors;
    let spread = c.spread.abs();
    for k in 0..total {
        let distractor = k >= c.blobs;
        let a: f64 = rng.random_range(0.006..0.024);
        let b: f64 = rng.random_range(0.006..0.024);
        let h: f64 = rng.random_range(0.003..0.012);
        let yaw = rng.random_range(0.0..std::f64::consts::PI);
        let mut pos = None;
        let r = a.max(b);
        for _ in 0..200 {
            let x = rng.random_range(-spread..=spread);
            let y = rng.random_range(-spread..=spread);
            let [kx0, kx1, ky0, ky1] = c.keep_out;
            let inside = x + r > kx0 && x - r < kx1 && y + r > ky0 && y - r < ky1;
            if !inside {
                pos = Some((x, y));
                break;
            }
        }
        let Some((x, y)) = pos else { continue };
        let colour = if distractor {
            hsv_to_rgb(
                rng.random_range(12.0..34.0),
                rng.random_range(0.75..1.0),
                rng.random_range(0.65..0.95),
            )
        } else if rng.random_bool(0.2) {
            // gauze, paper: near white or grey
            hsv_to_rgb(
                rng.random_range(0.0..360.0),
                rng.random_range(0.0..0.1),
                rng.random_range(0.55..0.95),
            )
        } else {
            // any hue but the needle's yellow band (36°..80°)
            let hue = (80.0 + rng.random_range(0.0..316.0f32)) % 360.0;
            hsv_to_rgb(
                hue,
                rng.random_range(0.25..0.85),
                rng.random_range(0.3..0.9),
            )
        };
        let spec = rng.random_range(0.05..0.4);
        out.push(Blob {
            centre: Point3::new(x, y, 0.7 * h),
            axes: Vector3::new(a, b, h),
            yaw: yaw.sin_cos(),
            bound: a.max(b).max(h),
            material: LinMaterial::from(&Material::new(colour, spec, 20.0)),
        });
    }
    out
}

/// Inverts the plumb-bob distortion (OpenCV's fixed-point iteration).
pub(crate) fn undistort(d: &Distortion, xd: f64, yd: f64) -> (f64, f64) {
    let (mut x, mut y) = (xd, yd);
    for _ in 0..12 {
        let r2 = x * x + y * y;
        let icdist = 1.0 / (1.0 + r2 * (d.k1 + r2 * (d.k2 + r2 * d.k3)));
        let dx = 2.0 * d.p1 * x * y + d.p2 * (r2 + 2.0 * x * x);
        let dy = d.p1 * (r2 + 2.0 * y * y) + 2.0 * d.p2 * x * y;
        x = (xd - dx) * icdist;
        y = (yd - dy) * icdist;
    }
    (x, y)
}

/// The static geometry in the table frame.
pub(crate) struct StaticScene {
    blobs: Vec<Blob>,
    tissue: Option<(Isometry3<f64>, TissuePhantom, LinMaterial, [f32; 3])>,
    table: LinMaterial,
    lights: Lights,
    table_in_world: Isometry3<f64>,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Kind {
    Nothing,
    Table,
    TissueTop,
    TissueSide,
    Blob(usize),
}

struct Hit {
    t: f64,
    kind: Kind,
    n: Vector3<f64>,
}

impl StaticScene {
    pub(crate) fn new(
        backdrop: &Backdrop,
        tissue: Option<&TissuePhantom>,
        lighting: &Lighting,
    ) -> Self {
        let table_in_world = backdrop.table_in_world;
        let tissue = tissue.map(|t| {
            (
                table_in_world.inverse() * t.surface_in_world,
                t.clone(),
                LinMaterial::from(&t.material),
                rgb_to_linear(t.wound_colour),
            )
        });
        Self {
            blobs: clutter_blobs(backdrop),
            tissue,
            table: LinMaterial::from(&backdrop.table),
            lights: Lights::in_frame(lighting, &table_in_world),
            table_in_world,
        }
    }

    /// Nearest hit of the ray `o + t d` (table frame) with `t > t_min`.
    fn intersect(&self, o: &Point3<f64>, d: &Vector3<f64>, t_min: f64, any: bool) -> Option<Hit> {
        let mut best: Option<Hit> = None;
        let mut consider = |h: Hit| {
            if h.t > t_min && best.as_ref().is_none_or(|b| h.t < b.t) {
                best = Some(h);
            }
        };
        // table plane z = 0, seen from above
        if !any && d.z < 0.0 && o.z > 0.0 {
            consider(Hit {
                t: -o.z / d.z,
                kind: Kind::Table,
                n: Vector3::z(),
            });
        }
        if let Some((pose, tp, _, _)) = &self.tissue {
            let lo = pose.inverse_transform_point(o);
            let ld = pose.inverse_transform_vector(d);
            let min = [-0.5 * tp.length, -0.5 * tp.width, -tp.thickness];
            let max = [0.5 * tp.length, 0.5 * tp.width, 0.0];
            let mut t0 = f64::NEG_INFINITY;
            let mut t1 = f64::INFINITY;
            let mut axis = 0;
            let mut sign = 0.0;
            let mut hit = true;
            for k in 0..3 {
                if ld[k].abs() < 1e-15 {
                    if lo[k] < min[k] || lo[k] > max[k] {
                        hit = false;
                        break;
                    }
                    continue;
                }
                let ta = (min[k] - lo[k]) / ld[k];
                let tb = (max[k] - lo[k]) / ld[k];
                let (tn, tf, s) = if ta < tb {
                    (ta, tb, -1.0)
                } else {
                    (tb, ta, 1.0)
                };
                if tn > t0 {
                    t0 = tn;
                    axis = k;
                    sign = s;
                }
                t1 = t1.min(tf);
            }
            if hit && t0 <= t1 && t0 > t_min {
                let mut nl = Vector3::zeros();
                nl[axis] = sign;
                let kind = if axis == 2 && sign > 0.0 {
                    Kind::TissueTop
                } else {
                    Kind::TissueSide
                };
                consider(Hit {
                    t: t0,
                    kind,
                    n: pose.transform_vector(&nl),
                });
            }
        }
        for (i, b) in self.blobs.iter().enumerate() {
            let rel = o - b.centre;
            // bounding sphere first
            let tb = rel.dot(d);
            let dd = d.norm_squared();
            if rel.norm_squared() - tb * tb / dd > b.bound * b.bound {
                continue;
            }
            let (sy, cy) = b.yaw;
            // rotate by −yaw, then scale to the unit sphere
            let lo = Vector3::new(cy * rel.x + sy * rel.y, -sy * rel.x + cy * rel.y, rel.z)
                .component_div(&b.axes);
            let ld =
                Vector3::new(cy * d.x + sy * d.y, -sy * d.x + cy * d.y, d.z).component_div(&b.axes);
            let a = ld.norm_squared();
            let bb = lo.dot(&ld);
            let c = lo.norm_squared() - 1.0;
            let disc = bb * bb - a * c;
            if disc < 0.0 {
                continue;
            }
            let t = (-bb - disc.sqrt()) / a;
            if t <= t_min {
                continue;
            }
            let pl = lo + ld * t; // on the unit sphere
            let nl = pl.component_div(&b.axes); // gradient of the scaled sphere
            let n = Vector3::new(cy * nl.x - sy * nl.y, sy * nl.x + cy * nl.y, nl.z).normalize();
            consider(Hit {
                t,
                kind: Kind::Blob(i),
                n,
            });
            if any {
                break;
            }
        }
        best
    }

    /// Shades the ray `o + t d` (table frame); returns linear colour, hit parameter and kind.
    fn trace(&self, o: &Point3<f64>, d: &Vector3<f64>) -> ([f32; 3], f64, Kind) {
        let Some(hit) = self.intersect(o, d, 0.0, false) else {
            return ([0.02, 0.02, 0.025], f64::INFINITY, Kind::Nothing);
        };
        let p = o + d * hit.t;
        let v = -d.normalize();
        let (mut m, seed) = match hit.kind {
            Kind::Table => (self.table, 77),
            Kind::Blob(i) => (self.blobs[i].material, 100 + i as u64),
            Kind::TissueTop | Kind::TissueSide | Kind::Nothing => match &self.tissue {
                Some((_, tp, m, _)) => (*m, tp.texture_seed),
                None => (self.table, 77),
            },
        };
        match hit.kind {
            Kind::Table => {
                let n = 0.85 + 0.3 * fbm(seed, p.x, p.y, 0.03, 3);
                let weave = 1.0
                    + 0.05
                        * ((p.x * std::f64::consts::TAU / 1.1e-3).sin()
                            * (p.y * std::f64::consts::TAU / 1.1e-3).sin())
                            as f32;
                m.albedo = m.albedo.map(|c| c * n * weave);
            }
            Kind::Blob(_) => {
                let n = 0.92 + 0.16 * value_noise(seed, p.x / 0.004, p.y / 0.004);
                m.albedo = m.albedo.map(|c| c * n);
            }
            Kind::TissueTop | Kind::TissueSide => {
                if let Some((pose, tp, _, wound)) = &self.tissue {
                    let lp = pose.inverse_transform_point(&p);
                    let mottle = fbm(seed, lp.x, lp.y + lp.z, 0.008, 4);
                    let fine = value_noise(seed ^ 0xabc, lp.x / 6e-4, lp.y / 6e-4);
                    let k = 0.86 + 0.22 * mottle + 0.06 * fine;
                    let red = 0.5 * (fbm(seed ^ 0x55, lp.x, lp.y, 0.012, 2) - 0.5);
                    m.albedo = [
                        m.albedo[0] * k * (1.0 + 0.15 * red),
                        m.albedo[1] * k * (1.0 - 0.25 * red),
                        m.albedo[2] * k * (1.0 - 0.25 * red),
                    ];
                    if hit.kind == Kind::TissueSide {
                        m.albedo = m.albedo.map(|c| c * 0.8);
                    } else if tp.wound.len() >= 2 {
                        let dist = polyline_distance(&tp.wound, Vector2::new(lp.x, lp.y));
                        let hw = 0.5 * tp.wound_width;
                        // the wound, with a soft reddened rim
                        let core = smoothstep(hw + 2e-4, hw - 2e-4, dist) as f32;
                        let rim = smoothstep(3.0 * hw + 1e-3, hw, dist) as f32 * 0.35;
                        for (a, &w) in m.albedo.iter_mut().zip(wound.iter()) {
                            let rimmed = *a * (1.0 - rim) + w * 1.4 * rim;
                            *a = rimmed * (1.0 - core) + w * core;
                        }
                        m.specular *= 1.0 + 1.5 * core;
                    }
                }
            }
            Kind::Nothing => {}
        }
        let origin = p + hit.n * 2e-5;
        let col = self.lights.shade_masked(&m, &hit.n, &v, |i| {
            let (l, _, shadows) = &self.lights.dirs[i];
            !*shadows || self.intersect(&origin, l, 0.0, true).is_none()
        });
        (col, hit.t, hit.kind)
    }
}

fn smoothstep(e0: f64, e1: f64, x: f64) -> f64 {
    let t = ((x - e0) / (e1 - e0)).clamp(0.0, 1.0);
    t * t * (3.0 - 2.0 * t)
}

fn polyline_distance(pts: &[nalgebra::Point2<f64>], q: Vector2<f64>) -> f64 {
    let mut best = f64::INFINITY;
    for w in pts.windows(2) {
        let a = w[0].coords;
        let b = w[1].coords;
        let ab = b - a;
        let l2 = ab.norm_squared();
        let t = if l2 > 0.0 {
            ((q - a).dot(&ab) / l2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        best = best.min((q - (a + ab * t)).norm());
    }
    best
}

/// Ray casts the whole background of `view` (camera pose `cam_in_world`).
pub(crate) fn build(view: &View, cam_in_world: &Isometry3<f64>, scene: &StaticScene) -> Background {
    let codec = Codec::get();
    let n = view.len();
    let mut lin = vec![[0.0f32; 3]; n];
    let mut depth = vec![f32::INFINITY; n];
    let mut kind = vec![Kind::Nothing; n];
    let cam_in_table = scene.table_in_world.inverse() * cam_in_world;
    let o = Point3::from(cam_in_table.translation.vector);
    let k = &view.model.intrinsics;
    let dist = &view.model.distortion;
    // ray with camera-frame z = 1, so the hit parameter is the camera depth
    let ray = |u: f64, v: f64| {
        let (x, y) = undistort(dist, (u - k.cx) / k.fx, (v - k.cy) / k.fy);
        cam_in_table.rotation * Vector3::new(x, y, 1.0)
    };
    for v in 0..view.h {
        for u in 0..view.w {
            let i = v * view.w + u;
            let (c, t, kd) = scene.trace(&o, &ray(u as f64, v as f64));
            lin[i] = c;
            depth[i] = t as f32;
            kind[i] = kd;
        }
    }
    let mut rgb = vec![0u8; n * 3];
    for v in 0..view.h {
        for u in 0..view.w {
            let i = v * view.w + u;
            let edge = (u + 1 < view.w && kind[i + 1] != kind[i])
                || (u > 0 && kind[i - 1] != kind[i])
                || (v + 1 < view.h && kind[i + view.w] != kind[i])
                || (v > 0 && kind[i - view.w] != kind[i]);
            let c = if edge {
                let mut acc = [0.0f32; 3];
                for (du, dv) in [(-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25)] {
                    let (c, _, _) = scene.trace(&o, &ray(u as f64 + du, v as f64 + dv));
                    for k in 0..3 {
                        acc[k] += 0.25 * c[k];
                    }
                }
                acc
            } else {
                lin[i]
            };
            for k in 0..3 {
                rgb[i * 3 + k] = codec.encode(c[k]);
            }
        }
    }
    Background { rgb, depth }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn undistort_inverts_distort() {
        let d = Distortion {
            k1: -0.12,
            k2: 0.09,
            p1: 4e-4,
            p2: -3e-4,
            k3: 0.0,
        };
        for &(x, y) in &[(0.0, 0.0), (0.3, -0.2), (-0.4, 0.3), (0.1, 0.05)] {
            let (xd, yd) = d.distort(x, y);
            let (xu, yu) = undistort(&d, xd, yd);
            assert!(
                (xu - x).abs() < 1e-9 && (yu - y).abs() < 1e-9,
                "{x} {y} -> {xu} {yu}"
            );
        }
    }

    #[test]
    fn clutter_respects_keep_out_and_is_seeded() {
        let b = Backdrop::default();
        let blobs = clutter_blobs(&b);
        assert_eq!(blobs.len(), b.clutter.blobs + b.clutter.distractors);
        let [x0, x1, y0, y1] = b.clutter.keep_out;
        for bl in &blobs {
            let r = bl.axes.x.max(bl.axes.y);
            let (x, y) = (bl.centre.x, bl.centre.y);
            assert!(!(x + r > x0 && x - r < x1 && y + r > y0 && y - r < y1));
        }
        let again = clutter_blobs(&b);
        assert_eq!(blobs[3].centre, again[3].centre);
        let mut other = b.clone();
        other.clutter.seed += 1;
        assert_ne!(clutter_blobs(&other)[3].centre, blobs[3].centre);
    }
}
