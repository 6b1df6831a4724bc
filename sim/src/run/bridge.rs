//! The bridge from the world's scene ([`crate::world::Scene`], world frame `W` with the phantom's
//! top at `z = 0`) to the renderer's scene ([`crate::render::Scene`], a frame `R` whose table is at
//! `z = 0`): `R = W` lifted by the phantom's thickness, so the phantom stands on the table.
//! During the camera-to-robot registration ([`super::hand_eye`]) it draws each jaw's bead and
//! leaves the needle and thread out (the needle is loaded after the registration).

use crate::render::{self, NeedleInstance, ToolShape};
use crate::world::{self, World};
use nalgebra::{Isometry3, Point2, Point3};

/// Maps world points and poses to renderer points and poses (a pure translation along `z`).
#[derive(Debug, Clone, Copy)]
pub struct SceneBridge {
    /// `W` in `R`.
    pub world_in_render: Isometry3<f64>,
    /// The camera-to-robot registration is under way ([`super::hand_eye`]): draw each jaw's
    /// bead ([`super::hand_eye::marker_shape`]), and neither needle nor thread — a lab registers
    /// its cameras to the arms before the needle is loaded (a needle in the right jaw hides part
    /// of its bead: 0.6–0.7 mm fit residuals and 2–3° registration error, against 0.2–0.35 mm
    /// and 0.6–1.5° without, BENCHMARKS.md).
    pub markers: bool,
}

impl SceneBridge {
    /// The bridge for a phantom of total thickness `thickness` (m): `W` is `thickness` above the
    /// renderer's table.
    pub fn new(thickness: f64) -> Self {
        Self {
            world_in_render: Isometry3::translation(0.0, 0.0, thickness),
            markers: false,
        }
    }

    /// The render-frame tissue phantom of the world's phantom (its surface frame placed as the
    /// world places it, tilted or moved; the centre-line polyline sampled in that frame).
    pub fn tissue(&self, world: &World) -> render::TissuePhantom {
        let cfg = world.config();
        let t = &cfg.tissue;
        let line = world.wound_centre_line_on_surface();
        render::TissuePhantom {
            surface_in_world: self.world_in_render * t.surface_in_world,
            length: t.size_x,
            width: t.size_y,
            thickness: t.skin_thickness + t.foam_thickness,
            wound: line.iter().map(|p| Point2::new(p.x, p.y)).collect(),
            wound_width: t.wound.gap.max(0.8e-3),
            ..render::TissuePhantom::default()
        }
    }

    /// Writes the world's current needle, thread and tools into `out` (tissue, lights, backdrop
    /// and sensor are left as they are). Reuses `out`'s buffers.
    pub fn update(&self, scene: &world::Scene<'_>, out: &mut render::Scene) {
        let m = self.world_in_render;
        out.thread.points_in_world.clear();
        if self.markers {
            // the registration runs before the needle is loaded: no needle, no thread
            out.needle = None;
        } else {
            out.needle = Some(NeedleInstance::new(
                *scene.needle,
                m * scene.needle_in_world,
            ));
            out.thread
                .points_in_world
                .extend(scene.thread.iter().map(|p: &Point3<f64>| m * p));
        }
        out.tools.clear();
        for (i, tool) in scene.tools.iter().enumerate() {
            if self.markers {
                out.tools
                    .push(super::hand_eye::marker_shape(i, &(m * tool.jaw_in_world)));
            }
            let opening = if tool.closed {
                0.0
            } else {
                tool.jaw_angle.max(0.0)
            };
            out.tools.extend(ToolShape::needle_driver(
                &(m * tool.jaw_in_world),
                opening,
                0.12,
            ));
        }
    }
}
