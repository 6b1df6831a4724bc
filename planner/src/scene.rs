//! What surrounds a wound, as the wound JSON describes it: obstacles the needle path must keep
//! the safety margin from (spheres, boxes, convex meshes: parry3d-f64 shapes) and the tissue
//! surface (a plane or a height field) the path stays below between entry and exit.
//!
//! ```json
//! "obstacles": [
//!   {"sphere": {"centre": [0.0, 0.004, -0.006], "radius": 0.001}},
//!   {"box": {"centre": [0.0, -0.01, -0.004], "half_extents": [0.002, 0.001, 0.001],
//!            "rotation": [0.0, 0.0, 0.3]}},
//!   {"convex_mesh": {"vertices": [[0, 0, -0.01], [0.001, 0, -0.01], [0, 0.001, -0.01], [0, 0, -0.011]]}}
//! ],
//! "surface": {"plane": {"point": [0, 0, 0], "normal": [0.0, -0.342, 0.940]}}
//! ```
//! or `"surface": {"height_field": {"origin": [x0, y0], "spacing": [dx, dy], "heights": [[...], ...]}}`
//! (`heights[i][j]` is the surface height `z` at `(x0 + j·dx, y0 + i·dy)`, world frame, m).

use std::sync::Arc;

use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{finite, positive, PlanError};
use crate::zones::{HeightField, StayOutZone};

/// An obstacle (world frame, m).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum ObstacleSpec {
    /// A sphere.
    Sphere {
        /// Centre, m.
        centre: [f64; 3],
        /// Radius, m (> 0).
        radius: f64,
    },
    /// A box.
    Box {
        /// Centre, m.
        centre: [f64; 3],
        /// Half the edge lengths along the box's own axes, m (each > 0).
        half_extents: [f64; 3],
        /// Orientation of the box axes as a rotation vector (axis × angle, rad; default none).
        #[serde(default)]
        rotation: [f64; 3],
    },
    /// The convex hull of a point set (at least 4 points, not coplanar).
    ConvexMesh {
        /// Vertices, m.
        vertices: Vec<[f64; 3]>,
    },
}

fn finite3(field: &str, v: &[f64; 3]) -> Result<(), PlanError> {
    for (i, c) in v.iter().enumerate() {
        finite(&format!("{field}[{i}]"), *c)?;
    }
    Ok(())
}

impl ObstacleSpec {
    /// The stay-out zone; `field` names the obstacle in errors (`obstacles[2]`).
    ///
    /// # Errors
    /// [`PlanError::InvalidInput`] naming the bad field (`obstacles[2].sphere.radius`).
    pub fn zone(&self, field: &str) -> Result<StayOutZone, PlanError> {
        let invalid = |f: String, reason: &str| PlanError::InvalidInput {
            field: f,
            reason: reason.to_string(),
        };
        match self {
            ObstacleSpec::Sphere { centre, radius } => {
                finite3(&format!("{field}.sphere.centre"), centre)?;
                positive(&format!("{field}.sphere.radius"), *radius)?;
                StayOutZone::sphere(Point3::from(*centre), *radius)
                    .map_err(|_| invalid(format!("{field}.sphere"), "not a valid sphere"))
            }
            ObstacleSpec::Box {
                centre,
                half_extents,
                rotation,
            } => {
                finite3(&format!("{field}.box.centre"), centre)?;
                for (i, h) in half_extents.iter().enumerate() {
                    positive(&format!("{field}.box.half_extents[{i}]"), *h)?;
                }
                finite3(&format!("{field}.box.rotation"), rotation)?;
                let pose = Isometry3::from_parts(
                    Translation3::from(Vector3::from(*centre)),
                    UnitQuaternion::from_scaled_axis(Vector3::from(*rotation)),
                );
                StayOutZone::cuboid(&pose, Vector3::from(*half_extents))
                    .map_err(|_| invalid(format!("{field}.box"), "not a valid box"))
            }
            ObstacleSpec::ConvexMesh { vertices } => {
                if vertices.len() > 10_000 {
                    return Err(invalid(
                        format!("{field}.convex_mesh.vertices"),
                        "more than 10000 vertices",
                    ));
                }
                for (i, v) in vertices.iter().enumerate() {
                    finite3(&format!("{field}.convex_mesh.vertices[{i}]"), v)?;
                }
                let pts: Vec<Point3<f64>> = vertices.iter().map(|v| Point3::from(*v)).collect();
                StayOutZone::convex_hull(&pts).map_err(|e| {
                    let reason = match e {
                        PlanError::InvalidZone { reason } => reason,
                        _ => "not a valid convex hull",
                    };
                    invalid(format!("{field}.convex_mesh.vertices"), reason)
                })
            }
        }
    }
}

/// The tissue surface (world frame, m); the path stays below it between entry and exit.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", deny_unknown_fields)]
pub enum SurfaceSpec {
    /// A plane through `point` with the outward (out of the tissue) normal `normal`.
    Plane {
        /// A point of the plane, m.
        point: [f64; 3],
        /// Outward normal (any length > 0).
        normal: [f64; 3],
    },
    /// A height field `z = h(x, y)` (tissue below, outward normal upwards): `heights[i][j]` at
    /// `(origin[0] + j·spacing[0], origin[1] + i·spacing[1])`, bilinear in between, constant
    /// beyond the grid.
    HeightField {
        /// `(x, y)` of `heights[0][0]`, m.
        origin: [f64; 2],
        /// Grid spacing along `x` and `y`, m (> 0).
        spacing: [f64; 2],
        /// Heights, m: at least 2 rows of at least 2 values, rows of equal length.
        heights: Vec<Vec<f64>>,
    },
}

/// A validated tissue surface with its stay-out zone (the region above it).
#[derive(Debug, Clone)]
pub struct Surface {
    kind: SurfaceKind,
    zone: StayOutZone,
}

#[derive(Debug, Clone)]
enum SurfaceKind {
    Plane {
        point: Point3<f64>,
        normal: Vector3<f64>,
    },
    HeightField(Arc<HeightField>),
}

impl SurfaceSpec {
    /// The validated surface; `field` names it in errors (`surface`).
    ///
    /// # Errors
    /// [`PlanError::InvalidInput`] naming the bad field.
    pub fn surface(&self, field: &str) -> Result<Surface, PlanError> {
        match self {
            SurfaceSpec::Plane { point, normal } => {
                finite3(&format!("{field}.plane.point"), point)?;
                finite3(&format!("{field}.plane.normal"), normal)?;
                let n = Vector3::from(*normal);
                let n = n
                    .try_normalize(1e-12)
                    .ok_or_else(|| PlanError::InvalidInput {
                        field: format!("{field}.plane.normal"),
                        reason: "zero vector".into(),
                    })?;
                let point = Point3::from(*point);
                let zone =
                    StayOutZone::above_plane(point, n).map_err(|_| PlanError::InvalidInput {
                        field: format!("{field}.plane"),
                        reason: "not a valid plane".into(),
                    })?;
                Ok(Surface {
                    kind: SurfaceKind::Plane { point, normal: n },
                    zone,
                })
            }
            SurfaceSpec::HeightField {
                origin,
                spacing,
                heights,
            } => {
                let h = Arc::new(HeightField::new(
                    &format!("{field}.height_field"),
                    *origin,
                    *spacing,
                    heights.clone(),
                )?);
                Ok(Surface {
                    zone: StayOutZone::above_height_field(h.clone()),
                    kind: SurfaceKind::HeightField(h),
                })
            }
        }
    }
}

impl Surface {
    /// Signed height of `p` above the surface (m; negative below, in the tissue), to first
    /// order for a height field.
    pub fn height_above(&self, p: &Point3<f64>) -> f64 {
        -self.zone.point_distance(p).distance
    }

    /// Outward unit normal of the surface nearest `p` (for a height field: at `p`'s `x, y`).
    pub fn normal_at(&self, p: &Point3<f64>) -> Vector3<f64> {
        match &self.kind {
            SurfaceKind::Plane { normal, .. } => *normal,
            SurfaceKind::HeightField(h) => h.normal(p.x, p.y),
        }
    }

    /// `p` moved onto the surface along the normal (a plane) or vertically (a height field).
    pub fn project(&self, p: &Point3<f64>) -> Point3<f64> {
        match &self.kind {
            SurfaceKind::Plane { point, normal } => p - normal * normal.dot(&(p - point)),
            SurfaceKind::HeightField(h) => Point3::new(p.x, p.y, h.height(p.x, p.y).0),
        }
    }

    /// The plane (point, unit outward normal), if the surface is one.
    pub fn plane(&self) -> Option<(Point3<f64>, Vector3<f64>)> {
        match &self.kind {
            SurfaceKind::Plane { point, normal } => Some((*point, *normal)),
            SurfaceKind::HeightField(_) => None,
        }
    }

    /// The stay-out zone above the surface (with no margin of its own).
    pub fn zone(&self) -> &StayOutZone {
        &self.zone
    }
}
