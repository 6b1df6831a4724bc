//! The [`Renderer`]: a rig, its cached backgrounds, and the per-frame pipeline.

use super::background::{self, Background, StaticScene};
use super::colour::{mix64, Codec};
use super::post;
use super::raster::{
    raster_triangle, raster_tube, DepthBuf, Layer, Lights, LinMaterial, Targets, Tri, Vert, View,
};
use super::rig::{Side, StereoRig};
use super::scene::{
    Backdrop, Lighting, Material, NeedleInstance, Scene, Thread, TissuePhantom, ToolShape,
};
use super::RenderError;
use mts_hal::{Image, StereoFrame};
use nalgebra::{Isometry3, Point3, Vector3};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;

#[derive(Debug, Clone, PartialEq)]
struct BackgroundKey {
    backdrop: Backdrop,
    tissue: Option<TissuePhantom>,
    lighting: Lighting,
}

/// Per-camera state.
struct CameraState {
    view: View,
    cam_in_world: Isometry3<f64>,
    background: Option<Background>,
    vignette: Vec<u16>,
    vignette_strength: f32,
    depth: Vec<f32>,
    depth_rows: Vec<bool>,
    layer: Layer,
}

/// Renders scenes seen by one [`StereoRig`], caching what does not move.
///
/// The static background (table, clutter, tissue) is ray cast on the first frame and whenever
/// the scene's backdrop, tissue or lighting change; tools, needle and thread are rasterised every
/// frame. One renderer is meant to live as long as its rig.
pub struct Renderer {
    rig: StereoRig,
    cams: [CameraState; 2],
    key: Option<BackgroundKey>,
    tris: Vec<Tri>,
    pts: Vec<Point3<f64>>,
    radii: Vec<f64>,
}

impl std::fmt::Debug for Renderer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Renderer")
            .field("rig", &self.rig)
            .field("background_cached", &self.key.is_some())
            .finish()
    }
}

/// Renders one frame of `scene` seen by `rig`, without caching (builds a [`Renderer`] each
/// call: use a `Renderer` for sequences).
///
/// # Errors
/// [`RenderError`] if the rig or scene is invalid.
pub fn render(scene: &Scene, rig: &StereoRig, seed: u64) -> Result<StereoFrame, RenderError> {
    Renderer::new(rig.clone())?.render(scene, seed)
}

impl Renderer {
    /// A renderer for `rig` (allocates the per-camera buffers; the background is built on the
    /// first frame).
    ///
    /// # Errors
    /// [`RenderError`] if the rig is invalid (see [`StereoRig::validate`]).
    pub fn new(rig: StereoRig) -> Result<Self, RenderError> {
        rig.validate()?;
        let mk = |side: Side| {
            let cam_in_world = rig.camera_in_world(side);
            let view = View::new(*rig.camera(side), &cam_in_world);
            let (w, h) = (view.w, view.h);
            CameraState {
                view,
                cam_in_world,
                background: None,
                vignette: Vec::new(),
                vignette_strength: f32::NAN,
                depth: vec![f32::INFINITY; w * h],
                depth_rows: vec![false; h],
                layer: Layer::new(w, h),
            }
        };
        let cams = [mk(Side::Left), mk(Side::Right)];
        Ok(Self {
            rig,
            cams,
            key: None,
            tris: Vec::new(),
            pts: Vec::new(),
            radii: Vec::new(),
        })
    }

    /// The rig this renderer draws.
    pub fn rig(&self) -> &StereoRig {
        &self.rig
    }

    /// Renders `scene` into a new frame (timestamp zero).
    ///
    /// # Errors
    /// [`RenderError::InvalidInput`] for an invalid scene.
    pub fn render(&mut self, scene: &Scene, seed: u64) -> Result<StereoFrame, RenderError> {
        let mut f = StereoFrame::default();
        self.render_into(scene, seed, &mut f)?;
        Ok(f)
    }

    /// Renders `scene` into `frame`, reusing its buffers; `seed` fixes the sensor noise and gain
    /// jitter (same scene and seed → the same bytes). The timestamp is left as it is.
    ///
    /// # Errors
    /// [`RenderError::InvalidInput`] for an invalid scene.
    pub fn render_into(
        &mut self,
        scene: &Scene,
        seed: u64,
        frame: &mut StereoFrame,
    ) -> Result<(), RenderError> {
        scene.validate()?;
        self.ensure_background(scene);
        let codec = Codec::get();
        let mut rng = ChaCha8Rng::seed_from_u64(seed);
        for (k, side) in Side::BOTH.into_iter().enumerate() {
            let gain_noise: f32 = rand_distr_normal(&mut rng);
            let noise_seed = rand::Rng::random::<u64>(&mut rng);
            let j = scene.sensor.gain_jitter;
            let gain_lin = scene.sensor.exposure * (j * gain_noise - 0.5 * j * j).exp();
            let gain = gain_lin.powf(1.0 / 2.2);
            let image = match side {
                Side::Left => &mut frame.left,
                Side::Right => &mut frame.right,
            };
            self.draw_camera(k, scene, image, &codec);
            let cam = &mut self.cams[k];
            if cam.vignette_strength != scene.sensor.vignetting {
                cam.vignette =
                    post::vignette_q15(&post::vignette(&cam.view, scene.sensor.vignetting));
                cam.vignette_strength = scene.sensor.vignetting;
            }
            post::apply(
                &mut image.data,
                &cam.vignette,
                gain,
                &scene.sensor,
                mix64(noise_seed),
            );
        }
        Ok(())
    }

    fn ensure_background(&mut self, scene: &Scene) {
        let key = BackgroundKey {
            backdrop: scene.backdrop.clone(),
            tissue: scene.tissue.clone(),
            lighting: scene.lighting.clone(),
        };
        if self.key.as_ref() == Some(&key) && self.cams.iter().all(|c| c.background.is_some()) {
            return;
        }
        let st = StaticScene::new(&key.backdrop, key.tissue.as_ref(), &key.lighting);
        for cam in &mut self.cams {
            cam.background = Some(background::build(&cam.view, &cam.cam_in_world, &st));
        }
        self.key = Some(key);
    }

    /// Copies the background of camera `k` into `image` and its depth buffer, rasterises tools
    /// (colour only when `image` is given), then thread and needle.
    fn draw_camera(&mut self, k: usize, scene: &Scene, image: &mut Image, codec: &Codec) {
        let cam = &mut self.cams[k];
        let (w, h) = (cam.view.w, cam.view.h);
        image.width = w as u32;
        image.height = h as u32;
        image.data.clear();
        match &cam.background {
            Some(bg) => image.data.extend_from_slice(&bg.rgb),
            None => image.data.resize(w * h * 3, 0),
        }
        let mut depth = DepthBuf::new(
            &mut cam.depth,
            cam.background.as_ref().map(|b| &b.depth[..]),
            &mut cam.depth_rows,
            w,
        );
        let lights = Lights::in_frame(&scene.lighting, &cam.cam_in_world);
        tessellate_tools(
            &scene.tools,
            &cam.view.world_to_cam,
            &lights,
            &mut self.tris,
        );
        for t in &self.tris {
            raster_triangle(&cam.view, Some(&mut image.data), &mut depth, t, codec);
        }
        let mut targets = Targets {
            rgb: &mut image.data,
            depth: &mut depth,
        };
        let (view, layer) = (&cam.view, &mut cam.layer);
        let mut tube = |pts: &[Point3<f64>], radii: &[f64], material: &Material| {
            raster_tube(
                view,
                layer,
                pts,
                radii,
                &LinMaterial::from(material),
                &lights,
            );
            layer.composite(&mut targets, codec);
        };
        // thread first, the needle over it
        if thread_polyline(&scene.thread, view, &mut self.pts, &mut self.radii) {
            tube(&self.pts, &self.radii, &scene.thread.material);
        }
        if let Some(n) = &scene.needle {
            needle_polyline(n, view, &mut self.pts, &mut self.radii);
            tube(&self.pts, &self.radii, &n.material);
        }
    }

    /// Runs `f` on the view and the depth buffer (background and tools, no colour) of the
    /// camera of `side`.
    pub(crate) fn with_occluder_depth<R>(
        &mut self,
        scene: &Scene,
        side: Side,
        f: impl FnOnce(&View, &mut DepthBuf<'_>) -> R,
    ) -> R {
        self.ensure_background(scene);
        let k = match side {
            Side::Left => 0,
            Side::Right => 1,
        };
        let codec = Codec::get();
        let cam = &mut self.cams[k];
        let mut depth = DepthBuf::new(
            &mut cam.depth,
            cam.background.as_ref().map(|b| &b.depth[..]),
            &mut cam.depth_rows,
            cam.view.w,
        );
        let lights = Lights::in_frame(&scene.lighting, &cam.cam_in_world);
        tessellate_tools(
            &scene.tools,
            &cam.view.world_to_cam,
            &lights,
            &mut self.tris,
        );
        for t in &self.tris {
            raster_triangle(&cam.view, None, &mut depth, t, &codec);
        }
        f(&cam.view, &mut depth)
    }
}

/// A standard normal sample from `rng` (Box–Muller; avoids a rand_distr dependency).
fn rand_distr_normal(rng: &mut ChaCha8Rng) -> f32 {
    use rand::Rng;
    let u1: f64 = 1.0 - rng.random::<f64>();
    let u2: f64 = rng.random();
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// Samples the needle's centre line densely enough (≤ ~2 px per segment) in the camera frame.
fn needle_polyline(
    n: &NeedleInstance,
    view: &View,
    pts: &mut Vec<Point3<f64>>,
    radii: &mut Vec<f64>,
) {
    let to_cam = view.world_to_cam * n.needle_in_world;
    let arc = n.needle.arc_angle;
    // projected length estimate from 9 samples
    let mut len_px = 0.0;
    let mut prev: Option<[f64; 2]> = None;
    for i in 0..=8 {
        let q = view.project(&(to_cam * n.needle.point_at(arc * i as f64 / 8.0)));
        if let (Some(a), Some(b)) = (prev, q) {
            len_px += ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2)).sqrt();
        }
        prev = q;
    }
    let segs = ((len_px / 2.0).ceil() as usize).clamp(16, 4096);
    pts.clear();
    radii.clear();
    // the taper near the tip gets extra samples so the point stays sharp
    for i in 0..=segs {
        let s = arc * i as f64 / segs as f64;
        pts.push(to_cam * n.needle.point_at(s));
        radii.push(n.wire_radius_at(s));
    }
}

/// The thread's polyline in the camera frame, long segments split into ≤ 2 mm pieces (so lens
/// distortion bends them). False if there is nothing to draw.
fn thread_polyline(
    t: &Thread,
    view: &View,
    pts: &mut Vec<Point3<f64>>,
    radii: &mut Vec<f64>,
) -> bool {
    pts.clear();
    radii.clear();
    if t.points_in_world.len() < 2 {
        return false;
    }
    let r = 0.5 * t.diameter;
    for w in t.points_in_world.windows(2) {
        let (a, b) = (view.world_to_cam * w[0], view.world_to_cam * w[1]);
        let pieces = (((b - a).norm() / 2e-3).ceil() as usize).clamp(1, 1000);
        if pts.is_empty() {
            pts.push(a);
            radii.push(r);
        }
        for j in 1..=pieces {
            pts.push(a + (b - a) * (j as f64 / pieces as f64));
            radii.push(r);
        }
    }
    true
}

/// Tessellates the tools into camera-frame triangles, dropping back faces.
fn tessellate_tools(
    tools: &[ToolShape],
    world_to_cam: &Isometry3<f64>,
    lights: &Lights,
    out: &mut Vec<Tri>,
) {
    out.clear();
    let mut push = |v: [Vert; 3], face_n: Vector3<f64>, m: &LinMaterial| {
        let c = (v[0].p.coords + v[1].p.coords + v[2].p.coords) / 3.0;
        if face_n.dot(&c) < 0.0 {
            out.push(Tri::shaded(v, m, lights));
        }
    };
    for tool in tools {
        match tool {
            ToolShape::Cylinder {
                a,
                b,
                radius,
                material,
            } => {
                let m = LinMaterial::from(material);
                let (a, b) = (world_to_cam * a, world_to_cam * b);
                let axis = b - a;
                let len = axis.norm();
                if len < 1e-9 {
                    continue;
                }
                let ax = axis / len;
                let helper = if ax.x.abs() < 0.9 {
                    Vector3::x()
                } else {
                    Vector3::y()
                };
                let e1 = ax.cross(&helper).normalize();
                let e2 = ax.cross(&e1);
                const SIDES: usize = 24;
                let rings = ((len / 0.01).ceil() as usize).clamp(1, 200);
                let dir = |j: usize| {
                    let ang = std::f64::consts::TAU * j as f64 / SIDES as f64;
                    e1 * ang.cos() + e2 * ang.sin()
                };
                for r in 0..rings {
                    let c0 = a + axis * (r as f64 / rings as f64);
                    let c1 = a + axis * ((r + 1) as f64 / rings as f64);
                    for j in 0..SIDES {
                        let (n0, n1) = (dir(j), dir(j + 1));
                        let v00 = Vert {
                            p: c0 + n0 * *radius,
                            n: n0,
                        };
                        let v01 = Vert {
                            p: c0 + n1 * *radius,
                            n: n1,
                        };
                        let v10 = Vert {
                            p: c1 + n0 * *radius,
                            n: n0,
                        };
                        let v11 = Vert {
                            p: c1 + n1 * *radius,
                            n: n1,
                        };
                        let fnrm = (n0 + n1).normalize();
                        push([v00, v10, v11], fnrm, &m);
                        push([v00, v11, v01], fnrm, &m);
                    }
                }
                for (c, n) in [(a, -ax), (b, ax)] {
                    let centre = Vert { p: c, n };
                    for j in 0..SIDES {
                        let v0 = Vert {
                            p: c + dir(j) * *radius,
                            n,
                        };
                        let v1 = Vert {
                            p: c + dir(j + 1) * *radius,
                            n,
                        };
                        push([centre, v0, v1], n, &m);
                    }
                }
            }
            ToolShape::Cuboid {
                pose,
                half_extents,
                material,
            } => {
                let m = LinMaterial::from(material);
                let to_cam = world_to_cam * pose;
                let h = half_extents;
                for axis in 0..3 {
                    for sign in [-1.0, 1.0] {
                        let mut nl = Vector3::zeros();
                        nl[axis] = sign;
                        let (u, v) = ((axis + 1) % 3, (axis + 2) % 3);
                        let corner = |su: f64, sv: f64| {
                            let mut p = Vector3::zeros();
                            p[axis] = sign * h[axis];
                            p[u] = su * h[u];
                            p[v] = sv * h[v];
                            to_cam * Point3::from(p)
                        };
                        let n = to_cam.rotation * nl;
                        let c = [
                            corner(-1.0, -1.0),
                            corner(1.0, -1.0),
                            corner(1.0, 1.0),
                            corner(-1.0, 1.0),
                        ];
                        let vt = |p: Point3<f64>| Vert { p, n };
                        push([vt(c[0]), vt(c[1]), vt(c[2])], n, &m);
                        push([vt(c[0]), vt(c[2]), vt(c[3])], n, &m);
                    }
                }
            }
        }
    }
}
