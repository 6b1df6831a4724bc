//! Rasterisation: z-buffered triangles (tools) and anti-aliased tubes (needle, thread).

use super::colour::{rgb_to_linear, Codec};
use super::scene::{Lighting, Material};
use mts_hal::CameraModel;
use nalgebra::{Isometry3, Point3, Vector3};

/// One camera as the rasteriser sees it.
#[derive(Debug, Clone)]
pub(crate) struct View {
    pub(crate) model: CameraModel,
    pub(crate) world_to_cam: Isometry3<f64>,
    pub(crate) w: usize,
    pub(crate) h: usize,
}

/// Nearest depth at which something is drawn, m.
pub(crate) const NEAR: f64 = 0.01;

impl View {
    pub(crate) fn new(model: CameraModel, cam_in_world: &Isometry3<f64>) -> Self {
        Self {
            model,
            world_to_cam: cam_in_world.inverse(),
            w: model.intrinsics.width as usize,
            h: model.intrinsics.height as usize,
        }
    }

    /// Projects a camera-frame point to pixels, `None` closer than [`NEAR`].
    #[inline]
    pub(crate) fn project(&self, p: &Point3<f64>) -> Option<[f64; 2]> {
        if p.z.is_nan() || p.z < NEAR {
            return None;
        }
        self.model.project(p).map(|q| [q.x, q.y])
    }

    pub(crate) fn len(&self) -> usize {
        self.w * self.h
    }
}

/// A material in linear light.
#[derive(Debug, Clone, Copy)]
pub(crate) struct LinMaterial {
    pub(crate) albedo: [f32; 3],
    pub(crate) specular: f32,
    pub(crate) shininess: f32,
}

impl From<&Material> for LinMaterial {
    fn from(m: &Material) -> Self {
        Self {
            albedo: rgb_to_linear(m.colour),
            specular: m.specular,
            shininess: m.shininess,
        }
    }
}

/// Lights expressed in one frame (camera or table).
#[derive(Debug, Clone)]
pub(crate) struct Lights {
    pub(crate) ambient: [f32; 3],
    /// (unit direction towards the light, intensity, casts shadows)
    pub(crate) dirs: Vec<(Vector3<f64>, [f32; 3], bool)>,
}

impl Lights {
    /// `lighting` with its world directions rotated into a frame whose pose in the world is
    /// `frame_in_world`.
    pub(crate) fn in_frame(lighting: &Lighting, frame_in_world: &Isometry3<f64>) -> Self {
        let inv = frame_in_world.rotation.inverse();
        Self {
            ambient: lighting.ambient,
            dirs: lighting
                .lights
                .iter()
                .map(|l| {
                    (
                        inv * l.towards_light_in_world.normalize(),
                        l.intensity,
                        l.casts_shadows,
                    )
                })
                .collect(),
        }
    }

    /// Blinn–Phong: `n` unit normal, `v` unit vector towards the viewer; `lit[i]` false when
    /// light `i` is shadowed. Returns linear RGB.
    #[inline]
    pub(crate) fn shade_masked(
        &self,
        m: &LinMaterial,
        n: &Vector3<f64>,
        v: &Vector3<f64>,
        lit: impl Fn(usize) -> bool,
    ) -> [f32; 3] {
        let mut diff = self.ambient;
        let mut spec = [0.0f32; 3];
        for (i, (l, intensity, _)) in self.dirs.iter().enumerate() {
            let ndl = n.dot(l);
            if ndl <= 0.0 || !lit(i) {
                continue;
            }
            let ndl = ndl as f32;
            let hv = l + v;
            let hn = hv.norm();
            let s = if hn > 1e-12 && m.specular > 0.0 {
                let ndh = (n.dot(&hv) / hn).max(0.0) as f32;
                m.specular * ndh.powi(m.shininess as i32)
            } else {
                0.0
            };
            for c in 0..3 {
                diff[c] += intensity[c] * ndl;
                spec[c] += intensity[c] * s;
            }
        }
        [
            m.albedo[0] * diff[0] + spec[0],
            m.albedo[1] * diff[1] + spec[1],
            m.albedo[2] * diff[2] + spec[2],
        ]
    }

    #[inline]
    pub(crate) fn shade(&self, m: &LinMaterial, n: &Vector3<f64>, v: &Vector3<f64>) -> [f32; 3] {
        self.shade_masked(m, n, v, |_| true)
    }
}

/// A vertex in the camera frame with its unit normal.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Vert {
    pub(crate) p: Point3<f64>,
    pub(crate) n: Vector3<f64>,
}

/// A triangle in the camera frame with its vertices' shaded linear colours (Gouraud).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Tri {
    pub(crate) p: [Point3<f64>; 3],
    pub(crate) c: [[f32; 3]; 3],
}

impl Tri {
    /// Shades the vertices of `v` with `m` under `lights` (camera frame).
    pub(crate) fn shaded(v: [Vert; 3], m: &LinMaterial, lights: &Lights) -> Self {
        let c = v.map(|v| lights.shade(m, &v.n, &(-v.p.coords.normalize())));
        Self {
            p: v.map(|v| v.p),
            c,
        }
    }
}

/// A depth buffer filled lazily, row by row, from the cached background depth: only rows that
/// something dynamic touches are copied each frame.
pub(crate) struct DepthBuf<'a> {
    depth: &'a mut [f32],
    background: Option<&'a [f32]>,
    valid: &'a mut [bool],
    w: usize,
}

impl<'a> DepthBuf<'a> {
    /// `valid` has one flag per row; all are reset (the buffer starts as the background).
    pub(crate) fn new(
        depth: &'a mut [f32],
        background: Option<&'a [f32]>,
        valid: &'a mut [bool],
        w: usize,
    ) -> Self {
        valid.fill(false);
        Self {
            depth,
            background,
            valid,
            w,
        }
    }

    /// Row `y`, made valid first.
    #[inline]
    pub(crate) fn row(&mut self, y: usize) -> &mut [f32] {
        let r = y * self.w..(y + 1) * self.w;
        if !self.valid[y] {
            match self.background {
                Some(bg) => self.depth[r.clone()].copy_from_slice(&bg[r.clone()]),
                None => self.depth[r.clone()].fill(f32::INFINITY),
            }
            self.valid[y] = true;
        }
        &mut self.depth[r]
    }

    /// Depth at pixel `(x, y)`.
    #[inline]
    pub(crate) fn get(&mut self, x: usize, y: usize) -> f32 {
        self.row(y)[x]
    }
}

/// Colour and depth targets of one camera.
pub(crate) struct Targets<'a, 'b> {
    pub(crate) rgb: &'a mut [u8],
    pub(crate) depth: &'a mut DepthBuf<'b>,
}

/// Rasterises a triangle with a z-buffer; `rgb = None` writes depth only.
#[allow(clippy::needless_range_loop)] // x indexes the depth row and the colour buffer
pub(crate) fn raster_triangle(
    view: &View,
    rgb: Option<&mut [u8]>,
    depth: &mut DepthBuf<'_>,
    tri: &Tri,
    codec: &Codec,
) {
    let mut s = [[0.0f64; 2]; 3];
    for (k, p) in tri.p.iter().enumerate() {
        match view.project(p) {
            Some(q) => s[k] = q,
            None => return,
        }
    }
    let area =
        (s[1][0] - s[0][0]) * (s[2][1] - s[0][1]) - (s[1][1] - s[0][1]) * (s[2][0] - s[0][0]);
    if !area.is_finite() || area.abs() < 1e-9 {
        return;
    }
    let xmin = s
        .iter()
        .map(|q| q[0])
        .fold(f64::INFINITY, f64::min)
        .ceil()
        .max(0.0);
    let xmax = s
        .iter()
        .map(|q| q[0])
        .fold(f64::NEG_INFINITY, f64::max)
        .floor()
        .min(view.w as f64 - 1.0);
    let ymin = s
        .iter()
        .map(|q| q[1])
        .fold(f64::INFINITY, f64::min)
        .ceil()
        .max(0.0);
    let ymax = s
        .iter()
        .map(|q| q[1])
        .fold(f64::NEG_INFINITY, f64::max)
        .floor()
        .min(view.h as f64 - 1.0);
    if xmin > xmax || ymin > ymax {
        return;
    }
    let (y0, y1) = (ymin as usize, ymax as usize);
    let inv_area = 1.0 / area;
    let iz = [1.0 / tri.p[0].z, 1.0 / tri.p[1].z, 1.0 / tri.p[2].z];
    // barycentric b_k(x, y) = (A_k x + B_k y + C_k) / area for the edge opposite vertex k
    let coef = |a: [f64; 2], b: [f64; 2]| {
        let ka = -(b[1] - a[1]);
        let kb = b[0] - a[0];
        let kc = -(ka * a[0] + kb * a[1]);
        [ka * inv_area, kb * inv_area, kc * inv_area]
    };
    let e = [coef(s[1], s[2]), coef(s[2], s[0]), coef(s[0], s[1])];
    let mut rgb = rgb;
    let wmax = view.w as f64 - 1.0;
    for y in y0..=y1 {
        let yf = y as f64;
        // the span of x where all three barycentrics are >= 0
        let (mut lo, mut hi) = (xmin, xmax);
        let mut empty = false;
        for k in &e {
            let c = k[1] * yf + k[2];
            if k[0].abs() < 1e-15 {
                if c < -1e-9 {
                    empty = true;
                }
                continue;
            }
            let x = -c / k[0];
            if k[0] > 0.0 {
                lo = lo.max(x);
            } else {
                hi = hi.min(x);
            }
        }
        if empty {
            continue;
        }
        let lo = (lo - 1e-7).ceil().max(0.0);
        let hi = (hi + 1e-7).floor().min(wmax);
        if lo > hi {
            continue;
        }
        let row = y * view.w;
        let drow = depth.row(y);
        for x in lo as usize..=hi as usize {
            let xf = x as f64;
            let b0 = (e[0][0] * xf + e[0][1] * yf + e[0][2]).max(0.0);
            let b1 = (e[1][0] * xf + e[1][1] * yf + e[1][2]).max(0.0);
            let b2 = (1.0 - b0 - b1).max(0.0);
            let w0 = b0 * iz[0];
            let w1 = b1 * iz[1];
            let w2 = b2 * iz[2];
            let z = 1.0 / (w0 + w1 + w2);
            let i = row + x;
            if z as f32 >= drow[x] {
                continue;
            }
            drow[x] = z as f32;
            if let Some(rgb) = rgb.as_deref_mut() {
                let (w0, w1, w2) = ((w0 * z) as f32, (w1 * z) as f32, (w2 * z) as f32);
                let o = i * 3;
                for k in 0..3 {
                    rgb[o + k] =
                        codec.encode(tri.c[0][k] * w0 + tri.c[1][k] * w1 + tri.c[2][k] * w2);
                }
            }
        }
    }
}

/// A per-pixel layer of anti-aliased thin geometry, merged then composited over the targets.
pub(crate) struct Layer {
    cov: Vec<f32>,
    col: Vec<[f32; 3]>,
    depth: Vec<f32>,
    w: usize,
    /// Dirty rectangle `[x0, y0, x1, y1]` (inclusive), if anything was drawn.
    dirty: Option<[usize; 4]>,
}

impl Layer {
    pub(crate) fn new(w: usize, h: usize) -> Self {
        Self {
            cov: vec![0.0; w * h],
            col: vec![[0.0; 3]; w * h],
            depth: vec![f32::INFINITY; w * h],
            w,
            dirty: None,
        }
    }

    fn mark(&mut self, r: [usize; 4]) {
        self.dirty = Some(match self.dirty {
            None => r,
            Some(d) => [
                d[0].min(r[0]),
                d[1].min(r[1]),
                d[2].max(r[2]),
                d[3].max(r[3]),
            ],
        });
    }

    #[inline]
    fn merge(&mut self, i: usize, cov: f32, col: [f32; 3], depth: f32) {
        let oc = self.cov[i];
        if oc <= 0.0 {
            self.cov[i] = cov;
            self.col[i] = col;
            self.depth[i] = depth;
            return;
        }
        let take = cov > oc + 0.25 || (depth < self.depth[i] && cov >= oc - 0.25);
        if take {
            self.col[i] = col;
            self.depth[i] = depth;
        }
        self.cov[i] = oc.max(cov);
    }

    /// Blends the layer over the targets where it is nearer than the depth buffer, writes depth
    /// where coverage exceeds one half, and clears the layer.
    #[allow(clippy::needless_range_loop)] // x indexes the layer, the depth row and the colours
    pub(crate) fn composite(&mut self, t: &mut Targets<'_, '_>, codec: &Codec) {
        let Some([x0, y0, x1, y1]) = self.dirty.take() else {
            return;
        };
        for y in y0..=y1 {
            let drow = t.depth.row(y);
            for x in x0..=x1 {
                let i = y * self.w + x;
                let c = self.cov[i];
                if c <= 0.0 {
                    continue;
                }
                self.cov[i] = 0.0;
                let d = self.depth[i];
                if d >= drow[x] {
                    continue;
                }
                let col = self.col[i];
                let o = i * 3;
                for k in 0..3 {
                    let bg = codec.decode(t.rgb[o + k]);
                    t.rgb[o + k] = codec.encode(c * col[k] + (1.0 - c) * bg);
                }
                if c > 0.5 {
                    drow[x] = d;
                }
            }
        }
    }
}

/// Overlap of the band `[d − w, d + w]` with the pixel `[−½, ½]` (1-px box filter coverage).
#[inline]
fn band_coverage(d: f64, w: f64) -> f64 {
    ((d + w).min(0.5) - (d - w).max(-0.5)).clamp(0.0, 1.0)
}

/// Rasterises a tube along the camera-frame polyline `pts` with radii `radii` (m) into `layer`,
/// with flat, anti-aliased ends. Segments closer than [`NEAR`] are skipped.
pub(crate) fn raster_tube(
    view: &View,
    layer: &mut Layer,
    pts: &[Point3<f64>],
    radii: &[f64],
    material: &LinMaterial,
    lights: &Lights,
) {
    let n = pts.len();
    if n < 2 || radii.len() != n {
        return;
    }
    // per vertex: pixel position and pixel half-width
    let mut q: Vec<Option<[f64; 2]>> = Vec::with_capacity(n);
    let mut wpx: Vec<f64> = Vec::with_capacity(n);
    for i in 0..n {
        let t = pts[(i + 1).min(n - 1)] - pts[i.saturating_sub(1)];
        let qi = view.project(&pts[i]);
        let mut w = 0.0;
        if let Some(qi) = qi {
            let side = t.cross(&pts[i].coords);
            let sn = side.norm();
            if sn > 1e-15 {
                if let Some(qs) = view.project(&(pts[i] + side * (radii[i] / sn))) {
                    w = ((qs[0] - qi[0]).powi(2) + (qs[1] - qi[1]).powi(2)).sqrt();
                }
            }
        }
        q.push(qi);
        wpx.push(w);
    }
    for i in 0..n - 1 {
        let (Some(q0), Some(q1)) = (q[i], q[i + 1]) else {
            continue;
        };
        let (p0, p1) = (pts[i], pts[i + 1]);
        let (w0, w1) = (wpx[i], wpx[i + 1]);
        let (r0, r1) = (radii[i], radii[i + 1]);
        let d = [q1[0] - q0[0], q1[1] - q0[1]];
        let len2 = d[0] * d[0] + d[1] * d[1];
        let len = len2.sqrt();
        if len < 1e-9 {
            continue;
        }
        let dh = [d[0] / len, d[1] / len];
        let perp = [-dh[1], dh[0]];
        // 3D frame of the segment: tangent, side (matching +perp in the image), front
        let mid = Point3::from((p0.coords + p1.coords) * 0.5);
        let tan = (p1 - p0).normalize();
        let to_cam = -mid.coords.normalize();
        let mut side = tan.cross(&to_cam);
        if side.norm() < 1e-12 {
            continue;
        }
        side.normalize_mut();
        let front = (to_cam - tan * to_cam.dot(&tan)).normalize();
        if let (Some(qm), Some(qs)) = (view.project(&mid), view.project(&(mid + side * 1e-4))) {
            if (qs[0] - qm[0]) * perp[0] + (qs[1] - qm[1]) * perp[1] < 0.0 {
                side = -side;
            }
        }
        let first = i == 0;
        let last = i == n - 2;
        let wmax = w0.max(w1) + 1.0;
        let x0 = (q0[0].min(q1[0]) - wmax).floor().max(0.0);
        let x1 = (q0[0].max(q1[0]) + wmax).ceil().min(view.w as f64 - 1.0);
        let y0 = (q0[1].min(q1[1]) - wmax).floor().max(0.0);
        let y1 = (q0[1].max(q1[1]) + wmax).ceil().min(view.h as f64 - 1.0);
        if x0 > x1 || y0 > y1 {
            continue;
        }
        let rect = [x0 as usize, y0 as usize, x1 as usize, y1 as usize];
        layer.mark(rect);
        for y in rect[1]..=rect[3] {
            for x in rect[0]..=rect[2] {
                let e = [x as f64 - q0[0], y as f64 - q0[1]];
                let t = (e[0] * d[0] + e[1] * d[1]) / len2;
                let tc = t.clamp(0.0, 1.0);
                let w = w0 + (w1 - w0) * tc;
                let lat = e[0] * perp[0] + e[1] * perp[1];
                let mut end_cov = 1.0;
                let sd = if (t < 0.0 && first) || (t > 1.0 && last) {
                    let beyond = if t < 0.0 { -t * len } else { (t - 1.0) * len };
                    end_cov = (0.5 - beyond).clamp(0.0, 1.0);
                    lat
                } else if !(0.0..=1.0).contains(&t) {
                    let c = [q0[0] + tc * d[0], q0[1] + tc * d[1]];
                    let ex = [x as f64 - c[0], y as f64 - c[1]];
                    (ex[0] * ex[0] + ex[1] * ex[1]).sqrt().copysign(lat)
                } else {
                    lat
                };
                let cov = band_coverage(sd.abs(), w) * end_cov;
                if cov <= 1e-4 {
                    continue;
                }
                let s = (sd / w.max(1e-9)).clamp(-1.0, 1.0);
                let c = (1.0 - s * s).max(0.0).sqrt();
                let nrm = front * c + side * s;
                let r = r0 + (r1 - r0) * tc;
                let centre = p0.coords + (p1 - p0) * tc;
                let surf = centre + nrm * r;
                let v = -surf.normalize();
                let col = lights.shade(material, &nrm, &v);
                layer.merge(y * layer.w + x, cov as f32, col, surf.z as f32);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn band_coverage_is_exact_for_axis_aligned_bands() {
        assert!((band_coverage(0.0, 0.5) - 1.0).abs() < 1e-12);
        assert!((band_coverage(0.0, 0.1) - 0.2).abs() < 1e-12);
        assert!((band_coverage(1.0, 0.5) - 0.0).abs() < 1e-12);
        assert!((band_coverage(0.5, 0.5) - 0.5).abs() < 1e-12);
        assert!((band_coverage(3.0, 5.0) - 1.0).abs() < 1e-12);
    }
}
