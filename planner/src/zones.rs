//! Stay-out zones: convex polyhedra the needle tip path must keep a margin `d_s` from.
//!
//! Each zone is a convex hull ([`parry3d_f64::shape::ConvexPolyhedron`]) in the world (wound)
//! frame, metres. The planner needs the **signed distance with its normal** (negative inside)
//! of points and of segments (the chord between two consecutive tip poses, for continuous
//! collision checking) to linearise `sd(X_t, O_i) ≥ d_s`.
//!
//! A wound is a non-convex volume; [`wound_zones`] builds it from the wound spline, width and
//! depth directly as a union of convex pieces (one per spline segment), and [`decompose_mesh`]
//! decomposes any triangle mesh (e.g. from a scan) into convex pieces with parry's VHACD.
//!
//! This module is the one boundary between nalgebra (the crate's API) and parry's glam types.

use nalgebra::{Point3, Vector3};
use parry3d_f64::math::{Pose, Vector as PVec};
use parry3d_f64::query::{self, PointQuery};
use parry3d_f64::shape::{ConvexPolyhedron, Segment, SharedShape};

use crate::error::PlanError;

fn to_p(p: &Point3<f64>) -> PVec {
    PVec::new(p.x, p.y, p.z)
}

fn from_p(v: PVec) -> Vector3<f64> {
    Vector3::new(v.x, v.y, v.z)
}

/// A convex stay-out zone (world frame, m).
#[derive(Clone)]
pub struct StayOutZone {
    vertices: Vec<Point3<f64>>,
    shape: ConvexPolyhedron,
}

impl std::fmt::Debug for StayOutZone {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("StayOutZone")
            .field("vertices", &self.vertices.len())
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
        if points
            .iter()
            .any(|p| !p.coords.iter().all(|c| c.is_finite()))
        {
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
        Ok(Self { vertices, shape })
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

    /// Vertices of the hull (world frame, m).
    pub fn vertices(&self) -> &[Point3<f64>] {
        &self.vertices
    }

    /// Signed distance (m) of a point to the zone, with the outward normal.
    pub fn point_distance(&self, p: &Point3<f64>) -> SignedDistance {
        let q = to_p(p);
        let proj = self.shape.project_point(&Pose::identity(), q, false);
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

    /// Signed distance (m) of the segment `a→b` to the zone (continuous check between two
    /// tip positions), with the normal and the location of the closest point on the segment.
    pub fn segment_distance(&self, a: &Point3<f64>, b: &Point3<f64>) -> SignedDistance {
        let seg = Segment::new(to_p(a), to_p(b));
        let id = Pose::identity();
        let ab = b - a;
        let len2 = ab.norm_squared();
        if len2 > 1e-24 {
            if let Ok(Some(c)) = query::contact(&id, &seg, &id, &self.shape, 1e3) {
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
        // degenerate segment or query failure: the worse of the two end points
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
    let up = up.normalize();
    let mut zones = Vec::new();
    for w in spline.windows(2) {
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
