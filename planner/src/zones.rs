//! Stay-out zones: regions the needle tip path must keep a margin `d_s` from.
//!
//! A zone is a convex parry3d-f64 shape in the world (wound) frame, metres — a convex hull
//! ([`ConvexPolyhedron`]), a sphere (in closed form) or a box ([`Cuboid`] at a pose) — or the
//! region above a tissue surface (a plane, or a height field `z = h(x, y)` sampled on a grid).
//! The planner needs the **signed distance with its normal** (negative inside) of points and
//! of segments (the chord between two consecutive tip poses, for continuous collision
//! checking) to linearise `sd(X_t, O_i) ≥ d_s`. Distances to convex shapes are exact; to a
//! height field they are first-order (vertical gap divided by `sqrt(1 + |∇h|²)`), and a
//! segment is checked at 9 points along it.
//!
//! A zone may carry its own margin ([`StayOutZone::with_margin`]): the tissue surface uses a
//! negative one (the path may touch the surface within the entry/exit tolerance).
//!
//! A wound is a non-convex volume; [`wound_zones`] builds it from the wound spline, width and
//! depth directly as a union of convex pieces (one per spline segment), and [`decompose_mesh`]
//! decomposes any triangle mesh (e.g. from a scan) into convex pieces with parry's VHACD.
//!
//! This module is the one boundary between nalgebra (the crate's API) and parry's glam types.

use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Vector3};
use parry3d_f64::math::{Pose, Rot3, Vector as PVec};
use parry3d_f64::query;
use parry3d_f64::shape::{ConvexPolyhedron, Cuboid, Segment, SharedShape};

use crate::error::PlanError;

fn to_p(p: &Point3<f64>) -> PVec {
    PVec::new(p.x, p.y, p.z)
}

fn from_p(v: PVec) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// A height field `z = h(x, y)` (world frame, m) sampled on a regular grid: `heights[i][j]` at
/// `(origin[0] + j·spacing[0], origin[1] + i·spacing[1])`, bilinear in between, constant
/// beyond the edges.
#[derive(Debug, Clone, PartialEq)]
pub struct HeightField {
    origin: [f64; 2],
    spacing: [f64; 2],
    heights: Vec<Vec<f64>>,
}

impl HeightField {
    /// A height field from its grid (at least 2 × 2 finite heights, rows of equal length,
    /// spacings > 0).
    ///
    /// # Errors
    /// [`PlanError::InvalidInput`] naming the bad part under `field`.
    pub fn new(
        field: &str,
        origin: [f64; 2],
        spacing: [f64; 2],
        heights: Vec<Vec<f64>>,
    ) -> Result<Self, PlanError> {
        for (i, c) in origin.iter().enumerate() {
            crate::error::finite(&format!("{field}.origin[{i}]"), *c)?;
        }
        for (i, c) in spacing.iter().enumerate() {
            crate::error::positive(&format!("{field}.spacing[{i}]"), *c)?;
        }
        let bad = |f: String, reason: String| PlanError::InvalidInput { field: f, reason };
        if heights.len() < 2 {
            return Err(bad(
                format!("{field}.heights"),
                format!("{} row(s); at least 2 are needed", heights.len()),
            ));
        }
        let nx = heights[0].len();
        if nx < 2 {
            return Err(bad(
                format!("{field}.heights[0]"),
                format!("{nx} value(s); at least 2 per row are needed"),
            ));
        }
        if heights.len() * nx > 1_000_000 {
            return Err(bad(
                format!("{field}.heights"),
                "more than 10^6 samples".into(),
            ));
        }
        for (i, row) in heights.iter().enumerate() {
            if row.len() != nx {
                return Err(bad(
                    format!("{field}.heights[{i}]"),
                    format!("{} values, row 0 has {nx}", row.len()),
                ));
            }
            for (j, h) in row.iter().enumerate() {
                crate::error::finite(&format!("{field}.heights[{i}][{j}]"), *h)?;
            }
        }
        Ok(Self {
            origin,
            spacing,
            heights,
        })
    }

    /// Height `h(x, y)` and its gradient `(∂h/∂x, ∂h/∂y)` (m, dimensionless).
    pub fn height(&self, x: f64, y: f64) -> (f64, [f64; 2]) {
        let ny = self.heights.len();
        let nx = self.heights[0].len();
        let cell = |v: f64, o: f64, s: f64, n: usize| -> (usize, f64, bool) {
            let u = (v - o) / s;
            if u.is_nan() || u <= 0.0 {
                return (0, 0.0, false);
            }
            if u >= (n - 1) as f64 {
                return (n - 2, 1.0, false);
            }
            let i = (u.floor() as usize).min(n - 2);
            (i, u - i as f64, true)
        };
        let (j, fx, inx) = cell(x, self.origin[0], self.spacing[0], nx);
        let (i, fy, iny) = cell(y, self.origin[1], self.spacing[1], ny);
        let h = |a: usize, b: usize| self.heights[a][b];
        let (h00, h01, h10, h11) = (h(i, j), h(i, j + 1), h(i + 1, j), h(i + 1, j + 1));
        let z = h00 * (1.0 - fx) * (1.0 - fy)
            + h01 * fx * (1.0 - fy)
            + h10 * (1.0 - fx) * fy
            + h11 * fx * fy;
        let gx = if inx {
            ((h01 - h00) * (1.0 - fy) + (h11 - h10) * fy) / self.spacing[0]
        } else {
            0.0
        };
        let gy = if iny {
            ((h10 - h00) * (1.0 - fx) + (h11 - h01) * fx) / self.spacing[1]
        } else {
            0.0
        };
        (z, [gx, gy])
    }

    /// Outward (upward) unit normal at `(x, y)`.
    pub fn normal(&self, x: f64, y: f64) -> Vector3<f64> {
        let (_, g) = self.height(x, y);
        Vector3::new(-g[0], -g[1], 1.0).normalize()
    }
}

#[derive(Clone)]
enum Kind {
    /// A sphere (distances in closed form: exact also at its centre).
    Ball { centre: Point3<f64>, radius: f64 },
    /// A convex parry shape at a pose.
    Convex { shape: SharedShape, pose: Pose },
    /// The half-space above a plane through `point` with the unit outward normal `normal`.
    AbovePlane {
        point: Point3<f64>,
        normal: Vector3<f64>,
    },
    /// The region above a height field.
    AboveHeightField(Arc<HeightField>),
}

/// A stay-out zone (world frame, m): a convex shape, or the region above the tissue surface.
#[derive(Clone)]
pub struct StayOutZone {
    vertices: Vec<Point3<f64>>,
    kind: Kind,
    margin: Option<f64>,
}

impl std::fmt::Debug for StayOutZone {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let kind = match &self.kind {
            Kind::Ball { .. } => "sphere",
            Kind::Convex { .. } => "convex",
            Kind::AbovePlane { .. } => "above plane",
            Kind::AboveHeightField(_) => "above height field",
        };
        f.debug_struct("StayOutZone")
            .field("kind", &kind)
            .field("vertices", &self.vertices.len())
            .field("margin", &self.margin)
            .finish()
    }
}

/// Signed distance of a point or segment to a zone.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SignedDistance {
    /// Signed distance, m (negative when inside the zone).
    pub distance: f64,
    /// Unit direction in which moving the query increases the distance (world frame).
    pub normal: Vector3<f64>,
    /// For a segment `a→b`: where along it the closest point lies (0 at `a`, 1 at `b`).
    pub along: f64,
}

fn all_finite(points: &[Point3<f64>]) -> bool {
    points
        .iter()
        .all(|p| p.coords.iter().all(|c| c.is_finite()))
}

impl StayOutZone {
    /// The convex hull of `points` (world frame, m).
    ///
    /// # Errors
    /// [`PlanError::InvalidZone`] if a coordinate is not finite or the hull is degenerate
    /// (fewer than 4 points, or all coplanar).
    pub fn convex_hull(points: &[Point3<f64>]) -> Result<Self, PlanError> {
        if points.len() < 4 {
            return Err(PlanError::InvalidZone {
                reason: "fewer than 4 vertices",
            });
        }
        if !all_finite(points) {
            return Err(PlanError::InvalidZone {
                reason: "vertex is not finite",
            });
        }
        // reject (near-)flat point sets: the smallest principal extent must be non-zero
        let n = points.len() as f64;
        let mean = points.iter().fold(Vector3::zeros(), |a, p| a + p.coords) / n;
        let mut cov = nalgebra::Matrix3::zeros();
        for p in points {
            let d = p.coords - mean;
            cov += d * d.transpose();
        }
        let ev = cov.symmetric_eigenvalues();
        let (lo, hi) = (ev.min(), ev.max());
        if !(hi > 0.0 && lo > 1e-14 * hi) {
            return Err(PlanError::InvalidZone {
                reason: "points are coplanar or collinear",
            });
        }
        let pts: Vec<PVec> = points.iter().map(to_p).collect();
        let shape = ConvexPolyhedron::from_convex_hull(&pts).ok_or(PlanError::InvalidZone {
            reason: "degenerate convex hull",
        })?;
        let vertices = shape
            .points()
            .iter()
            .map(|v| Point3::new(v.x, v.y, v.z))
            .collect();
        Ok(Self {
            vertices,
            kind: Kind::Convex {
                shape: SharedShape::new(shape),
                pose: Pose::IDENTITY,
            },
            margin: None,
        })
    }

    /// An axis-aligned box with the given minimum and maximum corners (m).
    ///
    /// # Errors
    /// As [`StayOutZone::convex_hull`] (e.g. a box of zero thickness).
    pub fn aabb(min: Point3<f64>, max: Point3<f64>) -> Result<Self, PlanError> {
        let mut pts = Vec::with_capacity(8);
        for i in 0..8 {
            pts.push(Point3::new(
                if i & 1 == 0 { min.x } else { max.x },
                if i & 2 == 0 { min.y } else { max.y },
                if i & 4 == 0 { min.z } else { max.z },
            ));
        }
        Self::convex_hull(&pts)
    }

    /// A sphere of `radius` (m, > 0) about `centre` (distances in closed form).
    ///
    /// # Errors
    /// [`PlanError::InvalidZone`] for a non-finite centre or a radius not > 0.
    pub fn sphere(centre: Point3<f64>, radius: f64) -> Result<Self, PlanError> {
        if !(all_finite(&[centre]) && radius.is_finite() && radius > 0.0) {
            return Err(PlanError::InvalidZone {
                reason: "sphere centre not finite or radius not > 0",
            });
        }
        // an outline for drawings: points on three great circles
        let mut vertices = Vec::new();
        for k in 0..24 {
            let a = std::f64::consts::TAU * k as f64 / 24.0;
            let (s, c) = a.sin_cos();
            vertices.push(centre + Vector3::new(c, s, 0.0) * radius);
            vertices.push(centre + Vector3::new(c, 0.0, s) * radius);
            vertices.push(centre + Vector3::new(0.0, c, s) * radius);
        }
        Ok(Self {
            vertices,
            kind: Kind::Ball { centre, radius },
            margin: None,
        })
    }

    /// A box (parry [`Cuboid`]) of `half_extents` (m, each > 0) at `pose` (box frame in world).
    ///
    /// # Errors
    /// [`PlanError::InvalidZone`] for non-finite input or a half extent not > 0.
    pub fn cuboid(pose: &Isometry3<f64>, half_extents: Vector3<f64>) -> Result<Self, PlanError> {
        let q = pose.rotation.quaternion();
        let ok = half_extents.iter().all(|h| h.is_finite() && *h > 0.0)
            && pose.translation.vector.iter().all(|c| c.is_finite())
            && q.coords.iter().all(|c| c.is_finite());
        if !ok {
            return Err(PlanError::InvalidZone {
                reason: "box pose not finite or half extent not > 0",
            });
        }
        let h = half_extents;
        let vertices = (0..8)
            .map(|i| {
                let local = Point3::new(
                    if i & 1 == 0 { -h.x } else { h.x },
                    if i & 2 == 0 { -h.y } else { h.y },
                    if i & 4 == 0 { -h.z } else { h.z },
                );
                pose * local
            })
            .collect();
        let t = pose.translation.vector;
        Ok(Self {
            vertices,
            kind: Kind::Convex {
                shape: SharedShape::new(Cuboid::new(PVec::new(h.x, h.y, h.z))),
                pose: Pose::from_parts(
                    PVec::new(t.x, t.y, t.z),
                    Rot3::from_xyzw(q.i, q.j, q.k, q.w),
                ),
            },
            margin: None,
        })
    }

    /// The half-space above the plane through `point` with outward normal `normal` (the
    /// region over a flat tissue surface).
    ///
    /// # Errors
    /// [`PlanError::InvalidZone`] for non-finite input or a zero normal.
    pub fn above_plane(point: Point3<f64>, normal: Vector3<f64>) -> Result<Self, PlanError> {
        let n = normal
            .try_normalize(1e-300)
            .filter(|n| n.iter().all(|c| c.is_finite()));
        match (all_finite(&[point]), n) {
            (true, Some(normal)) => Ok(Self {
                vertices: Vec::new(),
                kind: Kind::AbovePlane { point, normal },
                margin: None,
            }),
            _ => Err(PlanError::InvalidZone {
                reason: "plane point not finite or normal zero",
            }),
        }
    }

    /// The region above a height field (over a curved tissue surface).
    pub fn above_height_field(field: Arc<HeightField>) -> Self {
        Self {
            vertices: Vec::new(),
            kind: Kind::AboveHeightField(field),
            margin: None,
        }
    }

    /// The same zone with its own margin `d_s` (m; negative allows touching within `-margin`)
    /// instead of the throw's safety margin.
    pub fn with_margin(mut self, margin: f64) -> Self {
        self.margin = Some(margin);
        self
    }

    /// The zone's own margin, if it has one (else the throw's safety margin applies).
    pub fn margin(&self) -> Option<f64> {
        self.margin
    }

    /// Whether the zone is a convex shape (not a surface).
    pub fn is_convex(&self) -> bool {
        matches!(self.kind, Kind::Convex { .. } | Kind::Ball { .. })
    }

    /// Vertices of the hull (world frame, m): the box's corners, points on a sphere's great
    /// circles; empty for a surface.
    pub fn vertices(&self) -> &[Point3<f64>] {
        &self.vertices
    }

    /// Signed distance (m) of a point to the zone, with the outward normal.
    pub fn point_distance(&self, p: &Point3<f64>) -> SignedDistance {
        match &self.kind {
            Kind::Ball { centre, radius } => {
                let d = p - centre;
                let n = d.norm();
                SignedDistance {
                    distance: n - radius,
                    normal: if n > 1e-300 { d / n } else { Vector3::z() },
                    along: 0.0,
                }
            }
            Kind::Convex { shape, pose } => {
                let q = to_p(p);
                let proj = shape.project_point(pose, q, false);
                let d = from_p(q - proj.point);
                let n = d.norm();
                let (distance, normal) = if n < 1e-300 {
                    (0.0, Vector3::z())
                } else if proj.is_inside {
                    (-n, -d / n)
                } else {
                    (n, d / n)
                };
                SignedDistance {
                    distance,
                    normal,
                    along: 0.0,
                }
            }
            Kind::AbovePlane { point, normal } => SignedDistance {
                distance: normal.dot(&(point - p)),
                normal: -normal,
                along: 0.0,
            },
            Kind::AboveHeightField(h) => {
                let (z, g) = h.height(p.x, p.y);
                let v = Vector3::new(g[0], g[1], -1.0);
                let n = v.norm();
                SignedDistance {
                    distance: (z - p.z) / n,
                    normal: v / n,
                    along: 0.0,
                }
            }
        }
    }

    /// Signed distance (m) of the segment `a→b` to the zone (continuous check between two
    /// tip positions), with the normal and the location of the closest point on the segment.
    pub fn segment_distance(&self, a: &Point3<f64>, b: &Point3<f64>) -> SignedDistance {
        let ab = b - a;
        let len2 = ab.norm_squared();
        match &self.kind {
            Kind::Convex { shape, pose } if len2 > 1e-24 => {
                let seg = Segment::new(to_p(a), to_p(b));
                if let Ok(Some(c)) = query::contact(&Pose::IDENTITY, &seg, pose, &**shape, 1e3) {
                    let p1 = Point3::new(c.point1.x, c.point1.y, c.point1.z);
                    let along = ((p1 - a).dot(&ab) / len2).clamp(0.0, 1.0);
                    let n = -from_p(c.normal1);
                    if n.norm() > 0.5 {
                        return SignedDistance {
                            distance: c.dist,
                            normal: n.normalize(),
                            along,
                        };
                    }
                }
            }
            Kind::Ball { centre, .. } => {
                // the segment point closest to the centre
                let f = if len2 > 1e-24 {
                    ((centre - a).dot(&ab) / len2).clamp(0.0, 1.0)
                } else {
                    0.0
                };
                return SignedDistance {
                    along: f,
                    ..self.point_distance(&(a + ab * f))
                };
            }
            Kind::AboveHeightField(_) => {
                // first-order distances at 9 points: the smallest
                let mut best = self.point_distance(a);
                for k in 1..=8 {
                    let f = k as f64 / 8.0;
                    let d = self.point_distance(&(a + ab * f));
                    if d.distance < best.distance {
                        best = SignedDistance { along: f, ..d };
                    }
                }
                return best;
            }
            _ => {}
        }
        // a plane (linear: the worse end), a degenerate segment or a query failure
        let da = self.point_distance(a);
        let db = self.point_distance(b);
        if da.distance <= db.distance {
            da
        } else {
            SignedDistance { along: 1.0, ..db }
        }
    }
}

/// Convex pieces of the wound volume: the wound is the spline `spline` (points on the tissue
/// surface, m), `width` wide (m, across the wound) and `depth` deep (m, along `-up`), extended
/// `above` metres over the surface so that no path can pass over it. One convex piece per
/// spline segment, each lengthened by `min(width/2, length/4)` at both ends so neighbours
/// overlap at bends.
///
/// # Errors
/// [`PlanError::InvalidZone`] for a degenerate piece (zero width/depth, repeated points).
pub fn wound_zones(
    spline: &[Point3<f64>],
    up: &Vector3<f64>,
    width: f64,
    depth: f64,
    above: f64,
) -> Result<Vec<StayOutZone>, PlanError> {
    let normals = vec![*up; spline.len().saturating_sub(1)];
    wound_zones_along(spline, &normals, width, depth, above)
}

/// [`wound_zones`] with its own surface normal for each spline segment (`normals[i]` for the
/// segment from `spline[i]` to `spline[i + 1]`; a curved or tilted surface).
///
/// # Errors
/// [`PlanError::InvalidZone`] for a degenerate piece or a missing normal.
pub fn wound_zones_along(
    spline: &[Point3<f64>],
    normals: &[Vector3<f64>],
    width: f64,
    depth: f64,
    above: f64,
) -> Result<Vec<StayOutZone>, PlanError> {
    let mut zones = Vec::new();
    for (i, w) in spline.windows(2).enumerate() {
        let up =
            normals
                .get(i)
                .and_then(|n| n.try_normalize(1e-300))
                .ok_or(PlanError::InvalidZone {
                    reason: "no surface normal for a wound segment",
                })?;
        let t = w[1] - w[0];
        let t = t - up * up.dot(&t);
        let len = t.norm();
        if len < 1e-12 {
            continue;
        }
        let t = t / len;
        let side = up.cross(&t);
        let ext = t * (0.5 * width).min(0.25 * len);
        let mut pts = Vec::with_capacity(8);
        for (p, e) in [(w[0], -ext), (w[1], ext)] {
            for s in [-0.5 * width, 0.5 * width] {
                for h in [above, -depth] {
                    pts.push(p + e + side * s + up * h);
                }
            }
        }
        zones.push(StayOutZone::convex_hull(&pts)?);
    }
    Ok(zones)
}

/// Decomposes a (possibly non-convex) closed triangle mesh (world frame, m) into convex
/// stay-out zones with parry's VHACD (default parameters).
///
/// # Errors
/// [`PlanError::InvalidZone`] if the mesh is empty, an index is out of range, or no convex
/// piece results.
pub fn decompose_mesh(
    vertices: &[Point3<f64>],
    triangles: &[[u32; 3]],
) -> Result<Vec<StayOutZone>, PlanError> {
    if vertices.is_empty() || triangles.is_empty() {
        return Err(PlanError::InvalidZone {
            reason: "empty mesh",
        });
    }
    if triangles
        .iter()
        .flatten()
        .any(|&i| i as usize >= vertices.len())
    {
        return Err(PlanError::InvalidZone {
            reason: "triangle index out of range",
        });
    }
    let pts: Vec<PVec> = vertices.iter().map(to_p).collect();
    let compound = SharedShape::convex_decomposition(&pts, triangles);
    let mut zones = Vec::new();
    if let Some(c) = compound.as_compound() {
        for (pose, part) in c.shapes() {
            if let Some(poly) = part.as_convex_polyhedron() {
                let world: Vec<Point3<f64>> = poly
                    .points()
                    .iter()
                    .map(|v| {
                        let w = pose.transform_point(*v);
                        Point3::new(w.x, w.y, w.z)
                    })
                    .collect();
                if let Ok(z) = StayOutZone::convex_hull(&world) {
                    zones.push(z);
                }
            }
        }
    }
    if zones.is_empty() {
        return Err(PlanError::InvalidZone {
            reason: "convex decomposition produced no piece",
        });
    }
    Ok(zones)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn unit_box() -> StayOutZone {
        StayOutZone::aabb(Point3::new(-1.0, -1.0, -1.0), Point3::new(1.0, 1.0, 1.0)).unwrap()
    }

    #[test]
    fn point_distance_is_signed() {
        let z = unit_box();
        let out = z.point_distance(&Point3::new(3.0, 0.0, 0.0));
        assert!((out.distance - 2.0).abs() < 1e-9);
        assert!((out.normal - Vector3::x()).norm() < 1e-9);
        let inside = z.point_distance(&Point3::new(0.0, 0.0, 0.7));
        assert!((inside.distance + 0.3).abs() < 1e-9);
        assert!((inside.normal - Vector3::z()).norm() < 1e-9);
    }

    #[test]
    fn segment_distance_finds_the_interior_minimum() {
        let z = unit_box();
        // passes 0.5 above the top face; both ends are much farther away
        let s = z.segment_distance(&Point3::new(-5.0, 0.0, 1.5), &Point3::new(5.0, 0.0, 1.5));
        assert!((s.distance - 0.5).abs() < 1e-6, "{s:?}");
        assert!((s.normal - Vector3::z()).norm() < 1e-6);
        assert!(s.along > 0.35 && s.along < 0.65);
        // penetrating segment
        let s = z.segment_distance(&Point3::new(-5.0, 0.0, 0.8), &Point3::new(5.0, 0.0, 0.8));
        assert!((s.distance + 0.2).abs() < 1e-6, "{s:?}");
    }

    #[test]
    fn degenerate_zone_is_an_error() {
        let flat = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(1.0, 0.0, 0.0),
            Point3::new(0.0, 1.0, 0.0),
            Point3::new(1.0, 1.0, 0.0),
        ];
        assert!(StayOutZone::convex_hull(&flat).is_err());
    }

    #[test]
    fn wound_pieces_cover_the_wound() {
        let spline = [Point3::new(0.0, 0.0, 0.0), Point3::new(0.0, 0.01, 0.0)];
        let zones = wound_zones(&spline, &Vector3::z(), 0.004, 0.003, 0.01).unwrap();
        assert_eq!(zones.len(), 1);
        let d = zones[0].point_distance(&Point3::new(0.0, 0.005, -0.001));
        assert!(d.distance < 0.0);
        let below = zones[0].point_distance(&Point3::new(0.0, 0.005, -0.005));
        assert!((below.distance - 0.002).abs() < 1e-9);
    }
}
