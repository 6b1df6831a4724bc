//! The tissue phantom: a slab of 1 mm skin over foam, with a wound cut into its top.
//!
//! **Surface frame `P`** ([`TissuePhantom::surface_in_world`], in the world frame `W` of
//! [`crate::world`]): origin at the centre of the phantom's top (skin) surface, `z` out of the
//! tissue (the surface normal), `x` along the phantom's length; the phantom occupies
//! `|x| ≤ size_x/2, |y| ≤ size_y/2, −(skin + foam) ≤ z ≤ 0` in `P`. By default `P = W` (a level
//! phantom at the world origin); a tilted or moved phantom is a different `surface_in_world`, and
//! every query here (regions, depths, wound coordinates) is answered in `P`.
//!
//! **Wound frame `D`** ([`Wound::wound_in_phantom`], in `P`): origin at the wound's first
//! centre-line point on the skin surface, `z` = the surface normal (`P`'s `z`), `x` along the
//! wound at its start, `y = z × x`. The wound's centre line is a Catmull-Rom spline through
//! [`Wound::points`] (wound frame, `z = 0`). The two tissue boundaries lie `gap/2` either side of
//! the centre line; the **left** side is `+y` of the centre line (positive lateral offset), the
//! **right** side `−y`. The cleft between them is open from the surface down to [`Wound::depth`].

use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};

/// Which tissue boundary of the wound a point belongs to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub enum Side {
    /// `+y` of the wound centre line (positive lateral offset).
    Left,
    /// `−y` of the wound centre line.
    Right,
}

impl Side {
    /// The side of a lateral offset (m; zero counts as right).
    pub fn of(lateral: f64) -> Self {
        if lateral > 0.0 {
            Side::Left
        } else {
            Side::Right
        }
    }

    pub(crate) fn index(self) -> usize {
        match self {
            Side::Left => 0,
            Side::Right => 1,
        }
    }
}

/// Where a (material) point is relative to the phantom.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum Region {
    /// In air (above the skin, beyond the slab's sides, or below its bottom).
    Outside,
    /// In the 1 mm skin layer, on one side of the wound.
    Skin(Side),
    /// In the foam, on one side of the wound.
    Foam(Side),
    /// In the wound's cleft (between the two tissue boundaries, above the wound's floor).
    Cleft,
}

impl Region {
    /// Whether the point is inside tissue (skin or foam).
    pub fn is_tissue(&self) -> bool {
        matches!(self, Region::Skin(_) | Region::Foam(_))
    }

    /// The side, for tissue regions.
    pub fn side(&self) -> Option<Side> {
        match self {
            Region::Skin(s) | Region::Foam(s) => Some(*s),
            _ => None,
        }
    }
}

/// The wound: a cut along a spline on the phantom's top surface.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Wound {
    /// The wound frame `D` in the phantom's surface frame `P` (see the module docs). Its origin
    /// must lie on the skin surface and its `z` must be `P`'s `z` (the surface is flat).
    pub wound_in_phantom: Isometry3<f64>,
    /// Control points of the centre line in the wound frame, m (at least 2; `z` is ignored).
    pub points: Vec<Point3<f64>>,
    /// Distance between the two tissue boundaries (the cleft's width), m.
    pub gap: f64,
    /// Depth of the cleft below the surface, m.
    pub depth: f64,
}

impl Default for Wound {
    /// A straight 30 mm wound along the world `x` axis, centred on the phantom, 1 mm wide and
    /// 5 mm deep.
    fn default() -> Self {
        Self {
            wound_in_phantom: Isometry3::translation(-0.015, 0.0, 0.0),
            points: vec![Point3::new(0.0, 0.0, 0.0), Point3::new(0.030, 0.0, 0.0)],
            gap: 1.0e-3,
            depth: 5.0e-3,
        }
    }
}

/// The tissue phantom of the report (section 7.4): DragonSkin over foam, with a wound.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TissuePhantom {
    /// The surface frame `P` (centre of the top surface, `z` its outward normal) in the world,
    /// m: identity for the level phantom at the world origin.
    pub surface_in_world: Isometry3<f64>,
    /// Extent of the top surface along `P`'s `x`, m.
    pub size_x: f64,
    /// Extent of the top surface along `P`'s `y`, m.
    pub size_y: f64,
    /// Skin thickness, m (report: 1 mm).
    pub skin_thickness: f64,
    /// Foam thickness under the skin, m.
    pub foam_thickness: f64,
    /// The wound.
    pub wound: Wound,
}

impl Default for TissuePhantom {
    /// 80 × 60 mm, 1 mm skin over 19 mm foam, level at the world origin, the default [`Wound`].
    fn default() -> Self {
        Self {
            surface_in_world: Isometry3::identity(),
            size_x: 0.080,
            size_y: 0.060,
            skin_thickness: 1.0e-3,
            foam_thickness: 19.0e-3,
            wound: Wound::default(),
        }
    }
}

/// A point's position relative to the wound centre line.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct WoundCoords {
    /// Arc length along the centre line of the nearest centre-line point, m (clamped to
    /// `[0, length]`).
    pub along: f64,
    /// Signed lateral distance from the centre line in the surface plane, m (positive = left).
    pub lateral: f64,
    /// Whether the nearest point is interior to the centre line (not one of its ends).
    pub interior: bool,
}

/// The phantom with its centre line sampled, ready for queries.
#[derive(Debug, Clone)]
pub(crate) struct TissueModel {
    pub(crate) phantom: TissuePhantom,
    /// Centre line samples in the surface frame `P` (`z = 0`), with cumulative arc length.
    line: Vec<(Point3<f64>, f64)>,
    /// Whether `P` differs from `W` (else points are used as they are: no rounding).
    moved: bool,
}

/// Samples per spline span.
const SAMPLES_PER_SPAN: usize = 32;

fn catmull_rom(
    p0: Point3<f64>,
    p1: Point3<f64>,
    p2: Point3<f64>,
    p3: Point3<f64>,
    t: f64,
) -> Point3<f64> {
    let t2 = t * t;
    let t3 = t2 * t;
    let v = (p1.coords * 2.0)
        + (p2.coords - p0.coords) * t
        + (p0.coords * 2.0 - p1.coords * 5.0 + p2.coords * 4.0 - p3.coords) * t2
        + (p1.coords * 3.0 - p0.coords - p2.coords * 3.0 + p3.coords) * t3;
    Point3::from(v * 0.5)
}

impl TissueModel {
    /// Validates and samples the phantom. Errors name the bad field.
    pub(crate) fn new(phantom: TissuePhantom) -> Result<Self, &'static str> {
        let pos = |v: f64| v.is_finite() && v > 0.0;
        if !pos(phantom.size_x) || !pos(phantom.size_y) {
            return Err("tissue size");
        }
        let pose = &phantom.surface_in_world;
        if !(pose.translation.vector.iter().all(|v| v.is_finite())
            && pose.rotation.coords.iter().all(|v| v.is_finite()))
        {
            return Err("tissue surface_in_world");
        }
        let moved = *pose != Isometry3::identity();
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        if !(pos(phantom.skin_thickness) && nonneg(phantom.foam_thickness)) {
            return Err("tissue thickness");
        }
        let w = &phantom.wound;
        if !(nonneg(w.gap) && nonneg(w.depth)) {
            return Err("wound gap or depth");
        }
        if w.points.len() < 2
            || w.points
                .iter()
                .any(|p| !p.coords.iter().all(|c| c.is_finite()))
        {
            return Err("wound points (need at least 2 finite points)");
        }
        let flat: Vec<Point3<f64>> = w
            .points
            .iter()
            .map(|p| Point3::new(p.x, p.y, 0.0))
            .collect();
        let n = flat.len();
        let mut line: Vec<(Point3<f64>, f64)> = Vec::with_capacity((n - 1) * SAMPLES_PER_SPAN + 1);
        for i in 0..n - 1 {
            let p0 = if i == 0 { flat[0] } else { flat[i - 1] };
            let p3 = if i + 2 < n { flat[i + 2] } else { flat[n - 1] };
            for k in 0..SAMPLES_PER_SPAN {
                let t = k as f64 / SAMPLES_PER_SPAN as f64;
                let p = w.wound_in_phantom * catmull_rom(p0, flat[i], flat[i + 1], p3, t);
                push_sample(&mut line, p);
            }
        }
        push_sample(&mut line, w.wound_in_phantom * flat[n - 1]);
        if line.len() < 2 {
            return Err("wound points (centre line has zero length)");
        }
        Ok(Self {
            phantom,
            line,
            moved,
        })
    }

    /// A world point in the surface frame `P`.
    fn to_surface(&self, p: &Point3<f64>) -> Point3<f64> {
        if self.moved {
            self.phantom.surface_in_world.inverse_transform_point(p)
        } else {
            *p
        }
    }

    /// A surface-frame point in the world.
    fn to_world(&self, p: &Point3<f64>) -> Point3<f64> {
        if self.moved {
            self.phantom.surface_in_world * p
        } else {
            *p
        }
    }

    /// Depth of a world point below the skin surface's plane, m (negative above it).
    pub(crate) fn depth(&self, p: &Point3<f64>) -> f64 {
        -self.to_surface(p).z
    }

    /// The point of the skin surface's plane nearest to a world point (world frame).
    pub(crate) fn surface_point(&self, p: &Point3<f64>) -> Point3<f64> {
        let q = self.to_surface(p);
        self.to_world(&Point3::new(q.x, q.y, 0.0))
    }

    /// The skin surface's outward normal, world frame.
    pub(crate) fn normal(&self) -> Vector3<f64> {
        self.phantom.surface_in_world.rotation * Vector3::z()
    }

    /// Centre line samples in the surface frame `P` (`z = 0`).
    pub(crate) fn centre_line_on_surface(&self) -> impl Iterator<Item = Point3<f64>> + '_ {
        self.line.iter().map(|l| l.0)
    }

    /// Total length of the centre line, m.
    pub(crate) fn wound_length(&self) -> f64 {
        self.line.last().map(|l| l.1).unwrap_or(0.0)
    }

    /// Centre line samples (world frame).
    pub(crate) fn centre_line(&self) -> impl Iterator<Item = Point3<f64>> + '_ {
        self.line.iter().map(|l| self.to_world(&l.0))
    }

    /// Position of a world point relative to the wound centre line (in the surface plane).
    pub(crate) fn wound_coords(&self, p: &Point3<f64>) -> WoundCoords {
        self.wound_coords_on_surface(&self.to_surface(p))
    }

    /// [`Self::wound_coords`] of a surface-frame point.
    fn wound_coords_on_surface(&self, p: &Point3<f64>) -> WoundCoords {
        let mut best = (f64::INFINITY, 0.0, 0.0, false);
        let last = self.line.len() - 1;
        for i in 0..last {
            let (a, sa) = self.line[i];
            let (b, _) = self.line[i + 1];
            let ab = Vector3::new(b.x - a.x, b.y - a.y, 0.0);
            let ap = Vector3::new(p.x - a.x, p.y - a.y, 0.0);
            let l2 = ab.norm_squared();
            let t = if l2 > 0.0 {
                (ap.dot(&ab) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let d = ap - ab * t;
            let dist = d.norm();
            if dist < best.0 {
                let cross = ab.x * ap.y - ab.y * ap.x;
                let lateral = if cross >= 0.0 { dist } else { -dist };
                let interior = !((i == 0 && t <= 0.0) || (i + 1 == last && t >= 1.0));
                best = (dist, sa + t * l2.sqrt(), lateral, interior);
            }
        }
        WoundCoords {
            along: best.1,
            lateral: best.2,
            interior: best.3,
        }
    }

    /// The region of a material point (world frame).
    pub(crate) fn region(&self, p: &Point3<f64>) -> Region {
        let p = &self.to_surface(p);
        let ph = &self.phantom;
        let bottom = -(ph.skin_thickness + ph.foam_thickness);
        if p.z > 0.0 || p.z < bottom || p.x.abs() > 0.5 * ph.size_x || p.y.abs() > 0.5 * ph.size_y {
            return Region::Outside;
        }
        let wc = self.wound_coords_on_surface(p);
        if wc.interior && wc.lateral.abs() < 0.5 * ph.wound.gap && p.z > -ph.wound.depth {
            return Region::Cleft;
        }
        let side = Side::of(wc.lateral);
        if p.z > -ph.skin_thickness {
            Region::Skin(side)
        } else {
            Region::Foam(side)
        }
    }

    /// The two tissue boundaries on the surface (world frame): `[left, right]`, one point per
    /// centre-line sample.
    pub(crate) fn boundaries(&self) -> [Vec<Point3<f64>>; 2] {
        let half = 0.5 * self.phantom.wound.gap;
        let n = self.line.len();
        let mut left = Vec::with_capacity(n);
        let mut right = Vec::with_capacity(n);
        for i in 0..n {
            let a = self.line[i.saturating_sub(1)].0;
            let b = self.line[(i + 1).min(n - 1)].0;
            let t = Vector3::new(b.x - a.x, b.y - a.y, 0.0);
            let t = if t.norm() > 0.0 {
                t.normalize()
            } else {
                Vector3::x()
            };
            let nrm = Vector3::new(-t.y, t.x, 0.0);
            let p = self.line[i].0;
            left.push(self.to_world(&(p + nrm * half)));
            right.push(self.to_world(&(p - nrm * half)));
        }
        [left, right]
    }
}

fn push_sample(line: &mut Vec<(Point3<f64>, f64)>, p: Point3<f64>) {
    match line.last() {
        Some(&(q, s)) => {
            let d = (p - q).norm();
            if d > 1e-9 {
                line.push((p, s + d));
            }
        }
        None => line.push((p, 0.0)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_phantom_regions() {
        let m = TissueModel::new(TissuePhantom::default()).unwrap();
        assert!((m.wound_length() - 0.030).abs() < 1e-9);
        assert_eq!(m.region(&Point3::new(0.0, 0.0, 0.001)), Region::Outside);
        assert_eq!(m.region(&Point3::new(0.0, 0.0, -0.001)), Region::Cleft);
        assert_eq!(
            m.region(&Point3::new(0.0, 0.003, -0.0005)),
            Region::Skin(Side::Left)
        );
        assert_eq!(
            m.region(&Point3::new(0.0, -0.003, -0.004)),
            Region::Foam(Side::Right)
        );
        // below the wound's floor the tissue is continuous
        assert_eq!(
            m.region(&Point3::new(0.0, 0.0001, -0.006)),
            Region::Foam(Side::Left)
        );
        // beyond the wound's ends there is no cleft
        assert_eq!(
            m.region(&Point3::new(0.02, -0.002, -0.0005)),
            Region::Skin(Side::Right)
        );
        assert_eq!(m.region(&Point3::new(0.0, 0.0, -0.021)), Region::Outside);
    }

    #[test]
    fn curved_wound_lateral_offsets() {
        // a quarter-ish arc: lateral offset measured to the spline, sign by side
        let ph = TissuePhantom {
            wound: Wound {
                wound_in_phantom: Isometry3::translation(-0.01, -0.01, 0.0),
                points: vec![
                    Point3::new(0.0, 0.0, 0.0),
                    Point3::new(0.01, 0.004, 0.0),
                    Point3::new(0.02, 0.0, 0.0),
                ],
                gap: 0.5e-3,
                depth: 3e-3,
            },
            ..TissuePhantom::default()
        };
        let m = TissueModel::new(ph).unwrap();
        let top = Point3::new(0.0, -0.006 + 0.002, 0.0); // 2 mm left of the apex (0, -0.006)
        let wc = m.wound_coords(&top);
        assert!((wc.lateral - 0.002).abs() < 1e-4, "{wc:?}");
        assert!((wc.along - 0.5 * m.wound_length()).abs() < 1e-3);
        let [l, r] = m.boundaries();
        assert_eq!(l.len(), r.len());
        assert!(m.wound_coords(&l[10]).lateral > 0.0);
    }

    #[test]
    fn bad_wounds_are_rejected() {
        let mut ph = TissuePhantom::default();
        ph.wound.points.truncate(1);
        assert!(TissueModel::new(ph).is_err());
        let ph = TissuePhantom {
            skin_thickness: f64::NAN,
            ..TissuePhantom::default()
        };
        assert!(TissueModel::new(ph).is_err());
    }
}
