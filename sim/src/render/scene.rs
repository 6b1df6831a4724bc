//! The scene the simulated world fills each frame (world frame: `z` up from the table, metres).

use super::{check_finite, check_pose, check_positive, RenderError};
use mts_hal::SutureNeedle;
use nalgebra::{Isometry3, Point2, Point3, Translation3, UnitQuaternion, Vector3};

/// An sRGB colour, each channel in `[0, 1]`.
pub type Rgb = [f32; 3];

/// Surface reflectance: Lambert albedo plus a white Blinn–Phong lobe.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Material {
    /// Diffuse colour (sRGB).
    pub colour: Rgb,
    /// Specular strength (0 = matte).
    pub specular: f32,
    /// Blinn–Phong exponent (larger = sharper highlight; used rounded down to an integer).
    pub shininess: f32,
}

impl Material {
    /// A material of `colour` with a `specular` lobe of exponent `shininess`.
    pub fn new(colour: Rgb, specular: f32, shininess: f32) -> Self {
        Self {
            colour,
            specular,
            shininess,
        }
    }

    /// Yellow needle paint: hue ≈ 50°, semi-gloss (highlights stay mostly yellow).
    pub fn needle_paint() -> Self {
        Self::new([0.95, 0.80, 0.08], 0.22, 40.0)
    }

    /// Instrument shafts: dark, satin.
    pub fn shaft() -> Self {
        Self::new([0.10, 0.10, 0.11], 0.35, 30.0)
    }

    /// Stainless jaws and wrists: grey, shiny.
    pub fn steel() -> Self {
        Self::new([0.62, 0.63, 0.66], 0.7, 45.0)
    }

    pub(crate) fn validate(&self, what: &'static str) -> Result<(), RenderError> {
        let c = self.colour;
        let ok = c.iter().all(|v| v.is_finite() && (0.0..=1.0).contains(v))
            && self.specular.is_finite()
            && self.specular >= 0.0
            && self.shininess.is_finite()
            && self.shininess >= 1.0;
        if ok {
            Ok(())
        } else {
            Err(RenderError::InvalidInput {
                what,
                reason: "colour outside [0,1], negative specular or shininess < 1",
            })
        }
    }
}

/// The needle and where it is.
#[derive(Debug, Clone, PartialEq)]
pub struct NeedleInstance {
    /// The needle's shape (hal's needle frame convention: arc from `N_S` on `+x` about `+z`).
    pub needle: SutureNeedle,
    /// Needle frame in the world.
    pub needle_in_world: Isometry3<f64>,
    /// Paint.
    pub material: Material,
    /// Length over which the wire tapers to the tip, m (0 = blunt).
    pub tip_taper: f64,
}

impl NeedleInstance {
    /// A yellow needle with a 1.5 mm tip taper.
    pub fn new(needle: SutureNeedle, needle_in_world: Isometry3<f64>) -> Self {
        Self {
            needle,
            needle_in_world,
            material: Material::needle_paint(),
            tip_taper: 1.5e-3,
        }
    }

    /// Point at arc parameter `s` (rad) in the world.
    pub fn point_in_world(&self, s: f64) -> Point3<f64> {
        self.needle_in_world * self.needle.point_at(s)
    }

    /// Wire radius at arc parameter `s`, m (tapered near the tip).
    pub fn wire_radius_at(&self, s: f64) -> f64 {
        let r = 0.5 * self.needle.wire_diameter;
        if self.tip_taper <= 0.0 {
            return r;
        }
        let from_tip = (self.needle.arc_angle - s) * self.needle.radius;
        r * (from_tip / self.tip_taper).clamp(0.15, 1.0)
    }

    pub(crate) fn validate(&self) -> Result<(), RenderError> {
        check_positive("needle.radius", self.needle.radius)?;
        check_positive("needle.wire_diameter", self.needle.wire_diameter)?;
        check_positive("needle.arc_angle", self.needle.arc_angle)?;
        if self.needle.arc_angle > std::f64::consts::TAU + 1e-9 {
            return Err(RenderError::InvalidInput {
                what: "needle.arc_angle",
                reason: "more than a full circle",
            });
        }
        check_finite("needle.tip_taper", &[self.tip_taper])?;
        check_pose("needle_in_world", &self.needle_in_world)?;
        self.material.validate("needle.material")
    }
}

/// The suture thread as a polyline in the world (usually ending at the needle's `N_S`).
#[derive(Debug, Clone, PartialEq)]
pub struct Thread {
    /// Centre line, world frame, m. Fewer than two points draws nothing.
    pub points_in_world: Vec<Point3<f64>>,
    /// Thread diameter, m.
    pub diameter: f64,
    /// Dye.
    pub material: Material,
}

impl Default for Thread {
    /// No thread; 0.3 mm (2-0) violet braided suture when points are added.
    fn default() -> Self {
        Self {
            points_in_world: Vec::new(),
            diameter: 0.3e-3,
            material: Material::new([0.36, 0.16, 0.52], 0.15, 12.0),
        }
    }
}

/// A skin-coloured tissue phantom slab with a wound line drawn on its top surface.
#[derive(Debug, Clone, PartialEq)]
pub struct TissuePhantom {
    /// Frame at the centre of the top surface, `z` out of the tissue, `x` along the length.
    pub surface_in_world: Isometry3<f64>,
    /// Extent along `x`, m.
    pub length: f64,
    /// Extent along `y`, m.
    pub width: f64,
    /// Thickness (below the top surface), m.
    pub thickness: f64,
    /// Skin.
    pub material: Material,
    /// The wound as a polyline on the top surface, `(x, y)` in the surface frame, m.
    pub wound: Vec<Point2<f64>>,
    /// Visible width of the wound, m.
    pub wound_width: f64,
    /// Colour of the wound.
    pub wound_colour: Rgb,
    /// Seed of the mottled skin texture.
    pub texture_seed: u64,
}

impl Default for TissuePhantom {
    /// A 100 × 60 × 10 mm phantom on the table at the world origin with a straight 70 mm wound
    /// along `x`.
    fn default() -> Self {
        Self {
            surface_in_world: Isometry3::translation(0.0, 0.0, 0.01),
            length: 0.10,
            width: 0.06,
            thickness: 0.01,
            material: Material::new([0.86, 0.64, 0.56], 0.18, 22.0),
            wound: vec![Point2::new(-0.035, 0.0), Point2::new(0.035, 0.0)],
            wound_width: 1.6e-3,
            wound_colour: [0.50, 0.13, 0.13],
            texture_seed: 11,
        }
    }
}

impl TissuePhantom {
    pub(crate) fn validate(&self) -> Result<(), RenderError> {
        check_pose("tissue.surface_in_world", &self.surface_in_world)?;
        check_positive("tissue.length", self.length)?;
        check_positive("tissue.width", self.width)?;
        check_positive("tissue.thickness", self.thickness)?;
        check_finite("tissue.wound_width", &[self.wound_width])?;
        for p in &self.wound {
            check_finite("tissue.wound", &[p.x, p.y])?;
        }
        self.material.validate("tissue.material")?;
        Material::new(self.wound_colour, 0.0, 1.0).validate("tissue.wound_colour")
    }
}

/// An occluding tool part.
#[derive(Debug, Clone, PartialEq)]
pub enum ToolShape {
    /// A capped cylinder (tool shaft, wrist) from `a` to `b`, world frame.
    Cylinder {
        /// One end's centre, m.
        a: Point3<f64>,
        /// The other end's centre, m.
        b: Point3<f64>,
        /// Radius, m.
        radius: f64,
        /// Surface.
        material: Material,
    },
    /// A box (jaw) centred at `pose` with `half_extents` along its axes.
    Cuboid {
        /// Box centre and axes in the world.
        pose: Isometry3<f64>,
        /// Half sizes along the box axes, m.
        half_extents: Vector3<f64>,
        /// Surface.
        material: Material,
    },
}

impl ToolShape {
    /// A dark instrument shaft.
    pub fn shaft(a: Point3<f64>, b: Point3<f64>, radius: f64) -> Self {
        ToolShape::Cylinder {
            a,
            b,
            radius,
            material: Material::shaft(),
        }
    }

    /// A steel box.
    pub fn jaw(pose: Isometry3<f64>, half_extents: Vector3<f64>) -> Self {
        ToolShape::Cuboid {
            pose,
            half_extents,
            material: Material::steel(),
        }
    }

    /// A large needle driver (8 mm shaft, wrist, two 10 mm jaws) in the hal jaw frame
    /// convention: `jaw_in_world` has `z` along the jaws towards their tips and `y` the closing
    /// direction; `opening` is the jaw angle, rad (0 = closed). The shaft runs back along `−z`
    /// for `shaft_length` m.
    pub fn needle_driver(
        jaw_in_world: &Isometry3<f64>,
        opening: f64,
        shaft_length: f64,
    ) -> Vec<Self> {
        let w = |x: f64, y: f64, z: f64| jaw_in_world * Point3::new(x, y, z);
        let pivot_z = -0.004;
        let wrist_end = -0.011;
        let mut parts = vec![
            ToolShape::Cylinder {
                a: w(0.0, 0.0, wrist_end),
                b: w(0.0, 0.0, wrist_end - shaft_length.max(0.0)),
                radius: 0.004,
                material: Material::shaft(),
            },
            ToolShape::Cylinder {
                a: w(0.0, 0.0, pivot_z),
                b: w(0.0, 0.0, wrist_end),
                radius: 0.0028,
                material: Material::steel(),
            },
        ];
        // two jaws rotating about x at the pivot, by ∓opening/2
        let half = 0.5 * opening.max(0.0);
        for (sign, y_off) in [(-1.0, -0.0011), (1.0, 0.0011 + 0.0009)] {
            let rot = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), -sign * half);
            let pivot = Isometry3::from_parts(Translation3::new(0.0, 0.0, pivot_z), rot);
            let centre_in_pivot = Translation3::new(0.0, y_off, 0.005 - pivot_z * 0.0);
            let pose = jaw_in_world
                * pivot
                * Isometry3::from_parts(centre_in_pivot, UnitQuaternion::identity());
            parts.push(ToolShape::jaw(pose, Vector3::new(0.0013, 0.0011, 0.0055)));
        }
        parts
    }

    pub(crate) fn validate(&self) -> Result<(), RenderError> {
        match self {
            ToolShape::Cylinder {
                a,
                b,
                radius,
                material,
            } => {
                check_finite("tool.cylinder", &[a.x, a.y, a.z, b.x, b.y, b.z])?;
                check_positive("tool.cylinder.radius", *radius)?;
                material.validate("tool.material")
            }
            ToolShape::Cuboid {
                pose,
                half_extents,
                material,
            } => {
                check_pose("tool.cuboid.pose", pose)?;
                for &h in half_extents.iter() {
                    check_positive("tool.cuboid.half_extents", h)?;
                }
                material.validate("tool.material")
            }
        }
    }
}

/// A light at infinity.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DirectionalLight {
    /// Direction from the scene towards the light, world frame (need not be unit).
    pub towards_light_in_world: Vector3<f64>,
    /// Linear intensity per channel (1 = a white surface facing the light is fully lit).
    pub intensity: [f32; 3],
    /// Whether the static background gets shadows from this light.
    pub casts_shadows: bool,
}

/// The lights.
#[derive(Debug, Clone, PartialEq)]
pub struct Lighting {
    /// Ambient light, linear, per channel.
    pub ambient: [f32; 3],
    /// Directional lights.
    pub lights: Vec<DirectionalLight>,
}

impl Default for Lighting {
    /// A warm key light from above behind the cameras (with shadows), a cool fill from the side.
    fn default() -> Self {
        Self {
            ambient: [0.16, 0.16, 0.17],
            lights: vec![
                DirectionalLight {
                    towards_light_in_world: Vector3::new(0.25, -0.55, 1.0),
                    intensity: [0.80, 0.78, 0.74],
                    casts_shadows: true,
                },
                DirectionalLight {
                    towards_light_in_world: Vector3::new(-0.8, 0.3, 0.6),
                    intensity: [0.22, 0.24, 0.27],
                    casts_shadows: false,
                },
            ],
        }
    }
}

impl Lighting {
    pub(crate) fn validate(&self) -> Result<(), RenderError> {
        let ok_rgb = |c: &[f32; 3]| c.iter().all(|v| v.is_finite() && *v >= 0.0);
        if !ok_rgb(&self.ambient) {
            return Err(RenderError::InvalidInput {
                what: "lighting.ambient",
                reason: "negative or not finite",
            });
        }
        for l in &self.lights {
            let d = l.towards_light_in_world;
            check_finite("lighting.direction", &[d.x, d.y, d.z])?;
            if d.norm() < 1e-12 || !ok_rgb(&l.intensity) {
                return Err(RenderError::InvalidInput {
                    what: "lighting.lights",
                    reason: "zero direction or bad intensity",
                });
            }
        }
        Ok(())
    }
}

/// Random coloured blobs on the table around the workspace.
#[derive(Debug, Clone, PartialEq)]
pub struct Clutter {
    /// Seed of their placement and colours.
    pub seed: u64,
    /// Number of blobs of any hue except the needle's yellow.
    pub blobs: usize,
    /// Number of saturated orange / yellow-orange distractors (hue 12°–34°).
    pub distractors: usize,
    /// Blobs are placed within this half-size square around the table origin, m.
    pub spread: f64,
    /// ... and outside this rectangle (the workspace), `[x_min, x_max, y_min, y_max]`, m.
    pub keep_out: [f64; 4],
}

impl Default for Clutter {
    fn default() -> Self {
        Self {
            seed: 3,
            blobs: 18,
            distractors: 5,
            spread: 0.15,
            keep_out: [-0.07, 0.07, -0.05, 0.045],
        }
    }
}

/// The static surroundings: a table with a drape and clutter on it.
#[derive(Debug, Clone, PartialEq)]
pub struct Backdrop {
    /// Table top frame in the world (`z` up); the table is the plane `z = 0` of this frame.
    pub table_in_world: Isometry3<f64>,
    /// Drape colour.
    pub table: Material,
    /// Objects on the table.
    pub clutter: Clutter,
}

impl Default for Backdrop {
    fn default() -> Self {
        Self {
            table_in_world: Isometry3::identity(),
            table: Material::new([0.20, 0.40, 0.46], 0.05, 8.0),
            clutter: Clutter::default(),
        }
    }
}

impl Backdrop {
    pub(crate) fn validate(&self) -> Result<(), RenderError> {
        check_pose("backdrop.table_in_world", &self.table_in_world)?;
        self.table.validate("backdrop.table")?;
        check_finite("clutter.spread", &[self.clutter.spread])?;
        check_finite("clutter.keep_out", &self.clutter.keep_out)?;
        if self.clutter.blobs + self.clutter.distractors > 10_000 {
            return Err(RenderError::InvalidInput {
                what: "clutter",
                reason: "more than 10000 blobs",
            });
        }
        Ok(())
    }
}

/// The camera sensor: exposure, its frame-to-frame jitter, vignetting and noise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SensorModel {
    /// Exposure × gain, linear (1 = nominal).
    pub exposure: f32,
    /// Relative standard deviation of the per-frame, per-camera gain (log-normal).
    pub gain_jitter: f32,
    /// Read noise standard deviation, digital numbers (of 255).
    pub read_noise: f32,
    /// Shot noise: variance added per digital number of signal.
    pub shot_noise: f32,
    /// Relative brightness loss in the image corners (0 = none, 0.3 = corners 30 % darker).
    pub vignetting: f32,
}

impl Default for SensorModel {
    fn default() -> Self {
        Self {
            exposure: 1.0,
            gain_jitter: 0.04,
            read_noise: 1.8,
            shot_noise: 0.04,
            vignetting: 0.3,
        }
    }
}

impl SensorModel {
    /// No noise, no jitter, no vignetting (for exact tests).
    pub fn ideal() -> Self {
        Self {
            exposure: 1.0,
            gain_jitter: 0.0,
            read_noise: 0.0,
            shot_noise: 0.0,
            vignetting: 0.0,
        }
    }

    pub(crate) fn validate(&self) -> Result<(), RenderError> {
        let vals = [
            self.exposure,
            self.gain_jitter,
            self.read_noise,
            self.shot_noise,
            self.vignetting,
        ];
        if vals.iter().all(|v| v.is_finite() && *v >= 0.0) && self.vignetting < 1.0 {
            Ok(())
        } else {
            Err(RenderError::InvalidInput {
                what: "sensor",
                reason: "negative, not finite, or vignetting >= 1",
            })
        }
    }
}

/// Everything in view for one frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Scene {
    /// The needle, if any.
    pub needle: Option<NeedleInstance>,
    /// The suture thread.
    pub thread: Thread,
    /// The tissue phantom, if any.
    pub tissue: Option<TissuePhantom>,
    /// Tools that occlude (shafts, wrists, jaws).
    pub tools: Vec<ToolShape>,
    /// Lights.
    pub lighting: Lighting,
    /// Table and clutter.
    pub backdrop: Backdrop,
    /// Sensor effects.
    pub sensor: SensorModel,
}

impl Default for Scene {
    /// The default lab: table, clutter, a default tissue phantom, default lights and sensor; no
    /// needle, thread or tools.
    fn default() -> Self {
        Self {
            needle: None,
            thread: Thread::default(),
            tissue: Some(TissuePhantom::default()),
            tools: Vec::new(),
            lighting: Lighting::default(),
            backdrop: Backdrop::default(),
            sensor: SensorModel::default(),
        }
    }
}

impl Scene {
    /// The timing scene of the render benchmark and `render_timing` example: the default lab
    /// with the report's needle held by one needle driver at its suture end, its thread lying
    /// on the table, and a second driver in view.
    pub fn benchmark() -> Self {
        let mut scene = Scene::default();
        let pose = Isometry3::new(Vector3::new(0.0, 0.0, 0.03), Vector3::new(0.9, 0.2, 0.3));
        let needle = NeedleInstance::new(SutureNeedle::default(), pose);
        let ns = needle.point_in_world(0.0);
        scene.thread.points_in_world = vec![
            ns,
            Point3::new(-0.02, 0.0, 0.0102),
            Point3::new(-0.04, -0.01, 0.0102),
        ];
        let jaw = Isometry3::new(ns.coords, Vector3::new(2.3, 0.4, 0.0));
        scene
            .tools
            .extend(ToolShape::needle_driver(&jaw, 0.0, 0.25));
        let jaw2 = Isometry3::new(
            Vector3::new(-0.03, 0.01, 0.03),
            Vector3::new(-2.2, 0.3, 0.0),
        );
        scene
            .tools
            .extend(ToolShape::needle_driver(&jaw2, 0.5, 0.25));
        scene.needle = Some(needle);
        scene
    }

    /// Checks every value.
    ///
    /// # Errors
    /// [`RenderError::InvalidInput`] naming the first unusable field.
    pub fn validate(&self) -> Result<(), RenderError> {
        if let Some(n) = &self.needle {
            n.validate()?;
        }
        for p in &self.thread.points_in_world {
            check_finite("thread.points_in_world", &[p.x, p.y, p.z])?;
        }
        if !self.thread.points_in_world.is_empty() {
            check_positive("thread.diameter", self.thread.diameter)?;
        }
        self.thread.material.validate("thread.material")?;
        if let Some(t) = &self.tissue {
            t.validate()?;
        }
        for t in &self.tools {
            t.validate()?;
        }
        self.lighting.validate()?;
        self.backdrop.validate()?;
        self.sensor.validate()
    }
}
