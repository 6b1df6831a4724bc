//! Scenario files: what the main job sutures, as a JSON file people write (`mts-sim run
//! --scenario FILE`, `mts-sim scenario --check FILE`).
//!
//! A [`Scenario`] says where the tissue phantom is (size, position, tilt), what wound is cut into
//! it (a straight line, an arc or an S along its top surface, its gap and depth), which needle
//! of the catalogue the arms hold, how the suture is to be placed (pitch, bite width, depth,
//! number of throws), where the stereo camera looks from, and the error levels of the lab. Every
//! length is in metres and every angle in radians. Every section and every field has a default
//! (the main job's own set-up, [`Scenario::default`]), so `{}` is today's scenario; an unknown
//! key is refused by name, and every refusal names the field (`phantom.tilt`, `wound.radius`).
//!
//! # Frames
//! - **Lab frame `W`** (the world's frame, [`crate::world`]): `z` up, origin at the centre of the
//!   default phantom's top. The arms' bases are fixed in it (PSM1 at `(0.10, −0.05, 0.12)`, PSM2
//!   at `(−0.10, −0.05, 0.12)`).
//! - **Phantom surface frame `P`**: the centre of the phantom's top, `z` its outward normal.
//!   `P = Translation(position) · Rotation(tilt about the horizontal axis at azimuth
//!   tilt_axis) · Rotation(yaw about z)`.
//! - The wound is drawn on the top in `P`: its midpoint (by arc length) at `wound.centre`, its
//!   direction there `wound.heading` from `P`'s `x` axis.
//!
//! [`random`] generates scenarios from a seed (the documented generator of the random-scenario
//! runs); [`cli`] is `mts-sim scenario`.

pub mod cli;
pub mod random;

use crate::world::{InitialNeedle, TissuePhantom, WorldConfig, Wound};
use mts_hal::SutureNeedle;
use nalgebra::{Isometry3, Point3, Translation3, Unit, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// Largest tilt of the phantom a scenario may ask for, rad (30°).
pub const MAX_TILT: f64 = std::f64::consts::PI / 6.0;
/// Most throws a scenario may ask for.
pub const MAX_THROWS: usize = 8;
/// Smallest radius of curvature of an arc or S wound, m.
pub const MIN_WOUND_RADIUS: f64 = 0.010;
/// Spacing of the control points of a curved wound's centre line, m.
const CONTROL_SPACING: f64 = 2.0e-3;

/// A refused scenario: which field and why.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ScenarioError {
    /// The text is not a scenario: bad JSON, an unknown key, a wrong type.
    #[error("scenario {field}: {reason}")]
    Parse {
        /// Path of the field where reading stopped (`.` for the top level).
        field: String,
        /// What serde said.
        reason: String,
    },
    /// A field's value is out of range.
    #[error("scenario {field}: {reason}")]
    Invalid {
        /// The field, e.g. `phantom.tilt`.
        field: String,
        /// Why.
        reason: String,
    },
}

impl ScenarioError {
    /// The field the error names.
    pub fn field(&self) -> &str {
        match self {
            ScenarioError::Parse { field, .. } | ScenarioError::Invalid { field, .. } => field,
        }
    }
}

fn invalid(field: &str, reason: impl Into<String>) -> ScenarioError {
    ScenarioError::Invalid {
        field: field.to_string(),
        reason: reason.into(),
    }
}

fn check_range(field: &str, v: f64, lo: f64, hi: f64) -> Result<(), ScenarioError> {
    if v.is_finite() && v >= lo && v <= hi {
        Ok(())
    } else {
        Err(invalid(field, format!("{v} is not in [{lo}, {hi}]")))
    }
}

fn check_finite(field: &str, v: &[f64]) -> Result<(), ScenarioError> {
    match v.iter().position(|x| !x.is_finite()) {
        Some(i) => Err(invalid(&format!("{field}[{i}]"), "not a finite number")),
        None => Ok(()),
    }
}

/// The tissue phantom: a slab of skin over foam, placed and tilted in the lab.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PhantomPlacement {
    /// Extent of the top along `P`'s `x` and `y`, m.
    pub size: [f64; 2],
    /// Skin thickness, m.
    pub skin_thickness: f64,
    /// Foam thickness under the skin, m.
    pub foam_thickness: f64,
    /// Centre of the top surface in the lab frame, m.
    pub position: [f64; 3],
    /// Turn of the phantom about the vertical, rad (applied first).
    pub yaw: f64,
    /// Tilt of the top surface from level, rad (at most 30°).
    pub tilt: f64,
    /// Direction of the horizontal axis the top is tilted about, rad from the lab's `x` axis
    /// towards its `y` (0: tilted about `x`, the far side rises).
    pub tilt_axis: f64,
}

impl Default for PhantomPlacement {
    /// The main job's phantom: 80 × 60 mm, 1 mm skin over 19 mm foam, level at the origin.
    fn default() -> Self {
        let t = TissuePhantom::default();
        Self {
            size: [t.size_x, t.size_y],
            skin_thickness: t.skin_thickness,
            foam_thickness: t.foam_thickness,
            position: [0.0; 3],
            yaw: 0.0,
            tilt: 0.0,
            tilt_axis: 0.0,
        }
    }
}

impl PhantomPlacement {
    /// The surface frame `P` in the lab frame (see the module docs).
    pub fn surface_in_world(&self) -> Isometry3<f64> {
        if self.position == [0.0; 3] && self.yaw == 0.0 && self.tilt == 0.0 {
            return Isometry3::identity();
        }
        let axis = Unit::new_normalize(Vector3::new(
            self.tilt_axis.cos(),
            self.tilt_axis.sin(),
            0.0,
        ));
        let rot = UnitQuaternion::from_axis_angle(&axis, self.tilt)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.yaw);
        Isometry3::from_parts(Translation3::from(Vector3::from(self.position)), rot)
    }

    fn validate(&self) -> Result<(), ScenarioError> {
        check_range("phantom.size[0]", self.size[0], 0.02, 0.3)?;
        check_range("phantom.size[1]", self.size[1], 0.02, 0.3)?;
        check_range("phantom.skin_thickness", self.skin_thickness, 0.2e-3, 5e-3)?;
        check_range("phantom.foam_thickness", self.foam_thickness, 0.0, 0.1)?;
        check_finite("phantom.position", &self.position)?;
        for (k, v) in self.position.iter().enumerate() {
            check_range(&format!("phantom.position[{k}]"), *v, -0.1, 0.1)?;
        }
        check_range(
            "phantom.yaw",
            self.yaw,
            -std::f64::consts::PI,
            std::f64::consts::PI,
        )?;
        check_range("phantom.tilt", self.tilt, 0.0, MAX_TILT)?;
        check_range(
            "phantom.tilt_axis",
            self.tilt_axis,
            -std::f64::consts::TAU,
            std::f64::consts::TAU,
        )
    }
}

/// The shape of the wound's centre line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum WoundShape {
    /// A straight line of `length`.
    Straight,
    /// A circular arc of `length` and `radius`, turning left (`radius > 0`) or right (`< 0`).
    Arc,
    /// Two arcs of `radius`, each half the `length`, turning opposite ways (inflection at the
    /// midpoint).
    S,
    /// A Catmull-Rom spline through `points` (`centre` and `heading` place them).
    Points,
}

/// The wound cut into the phantom's top.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WoundLayout {
    /// Shape of the centre line.
    pub shape: WoundShape,
    /// Length of the centre line, m (straight, arc, S).
    pub length: f64,
    /// Radius of curvature, m (arc and S only; signed: positive turns left, i.e. towards the
    /// surface frame's `+y` when heading along `+x`).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub radius: Option<f64>,
    /// Control points (shape `points` only), m, in a frame whose origin is `centre` and whose
    /// `x` axis is `heading`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub points: Option<Vec<[f64; 2]>>,
    /// Midpoint of the centre line (by arc length) on the phantom's top, `P`'s `x, y`, m (for
    /// `points`: where the points' origin is).
    pub centre: [f64; 2],
    /// Direction of the wound at its midpoint, rad from `P`'s `x` about its `z` (for `points`:
    /// the direction of the points' `x` axis).
    pub heading: f64,
    /// Width of the cleft between the two sides, m.
    pub gap: f64,
    /// Depth of the cleft below the surface, m.
    pub depth: f64,
}

impl Default for WoundLayout {
    /// The main job's wound: straight, 30 mm along `x`, centred, 1 mm gap, 5 mm deep.
    fn default() -> Self {
        let w = Wound::default();
        Self {
            shape: WoundShape::Straight,
            length: 0.030,
            radius: None,
            points: None,
            centre: [0.0, 0.0],
            heading: 0.0,
            gap: w.gap,
            depth: w.depth,
        }
    }
}

/// A point and heading on a planar curve.
#[derive(Debug, Clone, Copy)]
struct CurvePoint {
    x: f64,
    y: f64,
    heading: f64,
}

/// Walks `s` along a curve of piecewise-constant curvature `pieces` (length, curvature) from
/// the origin heading along `+x`.
fn walk(pieces: &[(f64, f64)], s: f64) -> CurvePoint {
    let mut p = CurvePoint {
        x: 0.0,
        y: 0.0,
        heading: 0.0,
    };
    let mut left = s;
    for &(len, k) in pieces {
        let d = left.min(len);
        if d <= 0.0 {
            break;
        }
        if k.abs() < 1e-12 {
            p.x += d * p.heading.cos();
            p.y += d * p.heading.sin();
        } else {
            let h1 = p.heading + k * d;
            p.x += (h1.sin() - p.heading.sin()) / k;
            p.y -= (h1.cos() - p.heading.cos()) / k;
            p.heading = h1;
        }
        left -= d;
    }
    p
}

impl WoundLayout {
    /// Curvature pieces (length, curvature) of a straight, arc or S wound.
    fn pieces(&self) -> Vec<(f64, f64)> {
        let k = self.radius.map(|r| 1.0 / r).unwrap_or(0.0);
        match self.shape {
            WoundShape::Straight | WoundShape::Points => vec![(self.length, 0.0)],
            WoundShape::Arc => vec![(self.length, k)],
            WoundShape::S => vec![(0.5 * self.length, k), (0.5 * self.length, -k)],
        }
    }

    /// Centre-line control points on the phantom's top (`P`'s `x, y`), m.
    pub fn control_points(&self) -> Vec<[f64; 2]> {
        let (c, h) = (self.centre, self.heading);
        let place = |x: f64, y: f64| {
            [
                c[0] + x * h.cos() - y * h.sin(),
                c[1] + x * h.sin() + y * h.cos(),
            ]
        };
        match self.shape {
            WoundShape::Points => self
                .points
                .iter()
                .flatten()
                .map(|p| place(p[0], p[1]))
                .collect(),
            WoundShape::Straight => {
                let half = 0.5 * self.length;
                vec![place(-half, 0.0), place(half, 0.0)]
            }
            WoundShape::Arc | WoundShape::S => {
                let pieces = self.pieces();
                let mid = walk(&pieces, 0.5 * self.length);
                // an even count: the midpoint is a control point
                let n = 2 * (0.5 * self.length / CONTROL_SPACING).ceil().max(1.0) as usize;
                (0..=n)
                    .map(|i| {
                        let p = walk(&pieces, self.length * i as f64 / n as f64);
                        // the midpoint to the origin, its heading to +x
                        let (dx, dy) = (p.x - mid.x, p.y - mid.y);
                        let (s, co) = (-mid.heading).sin_cos();
                        place(dx * co - dy * s, dx * s + dy * co)
                    })
                    .collect()
            }
        }
    }

    /// The world's wound (its frame in `P` at the first control point, along the first span).
    pub fn wound(&self) -> Wound {
        let pts = self.control_points();
        let (a, b) = (pts[0], pts[1]);
        let dir = (b[1] - a[1]).atan2(b[0] - a[0]);
        let rot = if dir == 0.0 {
            UnitQuaternion::identity()
        } else {
            UnitQuaternion::from_axis_angle(&Vector3::z_axis(), dir)
        };
        let frame = Isometry3::from_parts(Translation3::new(a[0], a[1], 0.0), rot);
        let points = pts
            .iter()
            .map(|p| {
                if dir == 0.0 {
                    Point3::new(p[0] - a[0], p[1] - a[1], 0.0)
                } else {
                    frame.inverse_transform_point(&Point3::new(p[0], p[1], 0.0))
                }
            })
            .collect();
        Wound {
            wound_in_phantom: frame,
            points,
            gap: self.gap,
            depth: self.depth,
        }
    }

    fn validate(&self) -> Result<(), ScenarioError> {
        check_finite("wound.centre", &self.centre)?;
        check_range(
            "wound.heading",
            self.heading,
            -std::f64::consts::TAU,
            std::f64::consts::TAU,
        )?;
        check_range("wound.gap", self.gap, 0.0, 5e-3)?;
        check_range("wound.depth", self.depth, 1e-3, 15e-3)?;
        match self.shape {
            WoundShape::Points => {
                let Some(p) = &self.points else {
                    return Err(invalid("wound.points", "shape \"points\" needs points"));
                };
                if p.len() < 2 || p.len() > 64 {
                    return Err(invalid("wound.points", "needs 2 to 64 points"));
                }
                for (i, q) in p.iter().enumerate() {
                    check_finite(&format!("wound.points[{i}]"), q)?;
                    for (k, v) in q.iter().enumerate() {
                        check_range(&format!("wound.points[{i}][{k}]"), *v, -0.3, 0.3)?;
                    }
                }
                if p.windows(2)
                    .any(|w| (w[0][0] - w[1][0]).hypot(w[0][1] - w[1][1]) < 0.5e-3)
                {
                    return Err(invalid(
                        "wound.points",
                        "consecutive points closer than 0.5 mm",
                    ));
                }
                if self.radius.is_some() {
                    return Err(invalid("wound.radius", "shape \"points\" takes no radius"));
                }
            }
            WoundShape::Straight | WoundShape::Arc | WoundShape::S => {
                check_range("wound.length", self.length, 2e-3, 0.25)?;
                if self.points.is_some() {
                    return Err(invalid(
                        "wound.points",
                        "only shape \"points\" takes points",
                    ));
                }
                match (self.shape, self.radius) {
                    (WoundShape::Straight, Some(_)) => {
                        return Err(invalid("wound.radius", "a straight wound has no radius"))
                    }
                    (WoundShape::Straight, None) => {}
                    (_, None) => {
                        return Err(invalid("wound.radius", "an arc or S wound needs a radius"))
                    }
                    (_, Some(r)) => {
                        if !(r.is_finite() && r.abs() >= MIN_WOUND_RADIUS && r.abs() <= 10.0) {
                            return Err(invalid(
                                "wound.radius",
                                format!("|{r}| is not in [{MIN_WOUND_RADIUS}, 10] m"),
                            ));
                        }
                        if self.length / r.abs() > std::f64::consts::PI {
                            return Err(invalid(
                                "wound.length",
                                "the wound turns by more than 180°: shorten it or widen its radius",
                            ));
                        }
                    }
                }
            }
        }
        Ok(())
    }
}

/// The needle the arms hold: one of the catalogue's (`needle_planner::NeedleCatalogue`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct NeedleChoice {
    /// Arc length of the needle, m (whole millimetres, 10–80 mm).
    pub length: f64,
    /// Fraction of a circle (1/4, 3/8 or 1/2).
    pub arc_fraction: f64,
}

impl Default for NeedleChoice {
    /// The report's needle: 39 mm, 3/8 circle.
    fn default() -> Self {
        Self {
            length: 0.039,
            arc_fraction: 0.375,
        }
    }
}

impl NeedleChoice {
    /// The needle (the default wire diameter).
    pub fn needle(&self) -> SutureNeedle {
        let d = SutureNeedle::default();
        if *self == Self::default() {
            return d;
        }
        SutureNeedle::from_length(self.length, self.arc_fraction, d.wire_diameter)
    }

    fn validate(&self) -> Result<(), ScenarioError> {
        let cat = needle_planner::NeedleCatalogue::default();
        check_range("needle.length", self.length, cat.min_length, cat.max_length)?;
        let steps = (self.length - cat.min_length) / cat.length_step;
        if (steps - steps.round()).abs() > 1e-6 {
            return Err(invalid(
                "needle.length",
                format!(
                    "{} m is not a catalogue length (whole {} mm steps)",
                    self.length,
                    cat.length_step * 1e3
                ),
            ));
        }
        if !cat
            .fractions
            .iter()
            .any(|f| (f - self.arc_fraction).abs() < 1e-9)
        {
            return Err(invalid(
                "needle.arc_fraction",
                format!("{} is not one of {:?}", self.arc_fraction, cat.fractions),
            ));
        }
        Ok(())
    }
}

/// How the suture is placed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SuturePlan {
    /// Distance between consecutive throws along the wound, m.
    pub pitch: f64,
    /// Distance between a throw's entry and exit across the wound, m.
    pub bite_width: f64,
    /// Suture depth below the surface, m.
    pub depth: f64,
    /// Number of throws (1–8).
    pub throws: usize,
}

impl Default for SuturePlan {
    /// The main job's: 3 mm pitch, 20 mm bite, 3 mm deep, four throws.
    fn default() -> Self {
        Self {
            pitch: 3e-3,
            bite_width: 20e-3,
            depth: 3e-3,
            throws: 4,
        }
    }
}

/// Thread loaded per throw, m: 125 mm (the main job's 500 mm for four throws; the report gives no
/// length). The state machine is told the same length (the suture's packet says it): its
/// helical-loop estimate of each throw's use, ≈ 104 mm with the report's needle, fits four
/// throws and the tail in it.
pub const THREAD_PER_THROW: f64 = 0.125;

impl SuturePlan {
    /// Length of the thread the lab loads for these throws, m (at least four throws' worth):
    /// the world's thread and what the state machine is told.
    pub fn thread_length(&self) -> f64 {
        THREAD_PER_THROW * self.throws.max(4) as f64
    }

    fn validate(&self) -> Result<(), ScenarioError> {
        check_range("suture.pitch", self.pitch, 1e-3, 20e-3)?;
        check_range("suture.bite_width", self.bite_width, 2e-3, 60e-3)?;
        check_range("suture.depth", self.depth, 0.5e-3, 20e-3)?;
        if !(1..=MAX_THROWS).contains(&self.throws) {
            return Err(invalid(
                "suture.throws",
                format!("{} is not in 1..={MAX_THROWS}", self.throws),
            ));
        }
        Ok(())
    }
}

/// The stereo camera: a toed-in pair converging on `target`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CameraPlacement {
    /// The point both cameras look at, lab frame, m.
    pub target: [f64; 3],
    /// Distance from the target to the midpoint of the optical centres, m.
    pub distance: f64,
    /// Elevation of the cameras above the horizontal, rad.
    pub elevation: f64,
    /// Direction the cameras look from, rad about the vertical (0: from the lab's `−y` side,
    /// positive turns it towards `+x`).
    pub azimuth: f64,
    /// Distance between the two optical centres, m.
    pub baseline: f64,
}

impl Default for CameraPlacement {
    /// The main job's rig: 0.30 m from a point 10 mm below the phantom's top centre, 55° up,
    /// from the front, 0.20 m baseline.
    fn default() -> Self {
        Self {
            target: [0.0, 0.0, -0.01],
            distance: 0.30,
            elevation: 55f64.to_radians(),
            azimuth: 0.0,
            baseline: 0.20,
        }
    }
}

impl CameraPlacement {
    /// The rig in a renderer frame where the lab frame is at `world_in_render`.
    ///
    /// # Errors
    /// The renderer's refusal of the rig (see `StereoRig::converging`).
    pub fn rig(
        &self,
        world_in_render: &Isometry3<f64>,
    ) -> Result<crate::render::StereoRig, crate::render::RenderError> {
        let target = world_in_render * Point3::from(self.target);
        let mut rig = crate::render::StereoRig::converging(
            target,
            self.distance,
            self.baseline,
            self.elevation,
        )?;
        if self.azimuth != 0.0 {
            let turn = Translation3::from(target.coords)
                * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), self.azimuth)
                * Translation3::from(-target.coords);
            rig.left_camera_in_world = turn * rig.left_camera_in_world;
        }
        Ok(rig)
    }

    fn validate(&self) -> Result<(), ScenarioError> {
        for (k, v) in self.target.iter().enumerate() {
            check_range(&format!("camera.target[{k}]"), *v, -0.2, 0.2)?;
        }
        check_range("camera.distance", self.distance, 0.1, 1.0)?;
        check_range(
            "camera.elevation",
            self.elevation,
            20f64.to_radians(),
            89f64.to_radians(),
        )?;
        check_range(
            "camera.azimuth",
            self.azimuth,
            -std::f64::consts::FRAC_PI_2,
            std::f64::consts::FRAC_PI_2,
        )?;
        check_range("camera.baseline", self.baseline, 0.01, 0.4)
    }
}

/// 1σ per axis of a pose error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSigma {
    /// Translation, m.
    pub translation: f64,
    /// Rotation, rad.
    pub rotation: f64,
}

/// The lab's error levels (what `mts-sim run --kinematic-error/--registration-error` set).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ErrorLevels {
    /// Kinematic error of each arm at the tool tip, in the tool frame.
    pub kinematic: PoseSigma,
    /// Camera-to-robot registration error.
    pub registration: PoseSigma,
}

impl Default for ErrorLevels {
    /// Today's: 1 mm / 1° per axis, both.
    fn default() -> Self {
        let s = PoseSigma {
            translation: 1.0e-3,
            rotation: 1f64.to_radians(),
        };
        Self {
            kinematic: s,
            registration: s,
        }
    }
}

impl ErrorLevels {
    fn validate(&self) -> Result<(), ScenarioError> {
        for (name, s) in [
            ("kinematic", self.kinematic),
            ("registration", self.registration),
        ] {
            check_range(
                &format!("errors.{name}.translation"),
                s.translation,
                0.0,
                0.02,
            )?;
            check_range(&format!("errors.{name}.rotation"), s.rotation, 0.0, 0.35)?;
        }
        Ok(())
    }
}

/// A scenario of the main job (see the module docs).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Scenario {
    /// Name (the report names the scenario it ran).
    pub name: String,
    /// What it is for, for people.
    pub description: String,
    /// The phantom.
    pub phantom: PhantomPlacement,
    /// The wound.
    pub wound: WoundLayout,
    /// The needle.
    pub needle: NeedleChoice,
    /// The suture.
    pub suture: SuturePlan,
    /// The camera.
    pub camera: CameraPlacement,
    /// The error levels.
    pub errors: ErrorLevels,
}

impl Default for Scenario {
    /// The main job's scenario (the report's set-up).
    fn default() -> Self {
        Self {
            name: "default".into(),
            description: "the main job: a straight 30 mm wound on a level 80 x 60 mm phantom, \
                          four throws at 3 mm pitch with the 39 mm 3/8-circle needle"
                .into(),
            phantom: PhantomPlacement::default(),
            wound: WoundLayout::default(),
            needle: NeedleChoice::default(),
            suture: SuturePlan::default(),
            camera: CameraPlacement::default(),
            errors: ErrorLevels::default(),
        }
    }
}

impl Scenario {
    /// Reads a scenario from JSON text and validates it.
    ///
    /// # Errors
    /// [`ScenarioError`] naming the field.
    pub fn from_json(text: &str) -> Result<Self, ScenarioError> {
        let de = &mut serde_json::Deserializer::from_str(text);
        let s: Scenario = serde_path_to_error::deserialize(de).map_err(|e| {
            let path = e.path().to_string();
            // the top level, and an empty key there, is `.`
            let field = if path.is_empty() { ".".into() } else { path };
            ScenarioError::Parse {
                field,
                reason: e.into_inner().to_string(),
            }
        })?;
        s.validate()?;
        Ok(s)
    }

    /// Reads and validates a scenario file.
    ///
    /// # Errors
    /// [`ScenarioError`] naming the field (or `file` when it cannot be read).
    pub fn from_file(path: &std::path::Path) -> Result<Self, ScenarioError> {
        let text = std::fs::read_to_string(path)
            .map_err(|e| invalid("file", format!("{}: {e}", path.display())))?;
        Self::from_json(&text)
    }

    /// The scenario as pretty JSON.
    pub fn to_json(&self) -> String {
        // a struct of numbers, strings and options: serialisation cannot fail
        serde_json::to_string_pretty(self).unwrap_or_default()
    }

    /// Checks every field and that the parts fit together (the wound and every bite on the
    /// phantom's top, the throws on the wound, the bite within the needle's reach).
    ///
    /// # Errors
    /// [`ScenarioError::Invalid`] naming the first bad field.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        if self.name.len() > 200 {
            return Err(invalid("name", "longer than 200 bytes"));
        }
        self.phantom.validate()?;
        self.wound.validate()?;
        self.needle.validate()?;
        self.suture.validate()?;
        self.camera.validate()?;
        self.errors.validate()?;
        let needle = self.needle.needle();
        mts_hal::SnapJaw::default()
            .graspable_range(&needle)
            .map_err(|e| invalid("needle", format!("the jaws' SNAP does not fit it: {e}")))?;
        if self.suture.bite_width >= 2.0 * needle.radius {
            return Err(invalid(
                "suture.bite_width",
                format!(
                    "{:.1} mm is not less than the needle's diameter {:.1} mm",
                    self.suture.bite_width * 1e3,
                    2e3 * needle.radius
                ),
            ));
        }
        if self.suture.depth >= needle.radius {
            return Err(invalid("suture.depth", "deeper than the needle's radius"));
        }
        let thickness = self.phantom.skin_thickness + self.phantom.foam_thickness;
        if self.wound.depth >= thickness || self.suture.depth >= thickness {
            return Err(invalid(
                "wound.depth",
                "the wound or suture is deeper than the phantom",
            ));
        }
        // the centre line (sampled as the world samples it) and both bite ends on the top
        let wound = self.wound.wound();
        let phantom = TissuePhantom {
            size_x: self.phantom.size[0],
            size_y: self.phantom.size[1],
            skin_thickness: self.phantom.skin_thickness,
            foam_thickness: self.phantom.foam_thickness,
            wound,
            ..TissuePhantom::default()
        };
        let model =
            crate::world::tissue::TissueModel::new(phantom).map_err(|e| invalid("wound", e))?;
        let (hx, hy) = (0.5 * self.phantom.size[0], 0.5 * self.phantom.size[1]);
        let reach = 0.5 * self.suture.bite_width + 2e-3;
        for p in model.centre_line_on_surface() {
            if p.x.abs() + reach > hx || p.y.abs() + reach > hy {
                return Err(invalid(
                    "wound",
                    format!(
                        "the wound with its bites (±{:.1} mm) leaves the phantom's top at \
                         ({:.1}, {:.1}) mm",
                        reach * 1e3,
                        p.x * 1e3,
                        p.y * 1e3
                    ),
                ));
            }
        }
        let span = (self.suture.throws - 1) as f64 * self.suture.pitch;
        let length = model.wound_length();
        if span > length {
            return Err(invalid(
                "suture.throws",
                format!(
                    "{} throws at {:.1} mm pitch need {:.1} mm of wound, it is {:.1} mm",
                    self.suture.throws,
                    self.suture.pitch * 1e3,
                    span * 1e3,
                    length * 1e3
                ),
            ));
        }
        Ok(())
    }

    /// Sets the phantom and the needle of a world configuration to this scenario's (the arms,
    /// the camera and the error levels are the caller's): the needle starts in the same jaw, at
    /// the start of its graspable range plus the state machine's margin (as
    /// [`WorldConfig::default`] places the report's needle).
    pub fn configure_world(&self, cfg: &mut WorldConfig) {
        cfg.tissue = self.tissue();
        cfg.thread.length = self.suture.thread_length();
        let needle = self.needle.needle();
        if needle != cfg.needle {
            cfg.needle = needle;
            if let InitialNeedle::InJaw { arm, grasp_s } = cfg.initial_needle {
                let a = arm.min(1);
                let grasp_s = cfg.arms[a]
                    .jaw
                    .graspable_range(&needle)
                    .map(|r| r.0 + mts_fsm::GRASP_MARGIN_RAD)
                    .unwrap_or(grasp_s);
                cfg.initial_needle = InitialNeedle::InJaw { arm, grasp_s };
            }
        }
    }

    /// The world's phantom for this scenario with the wound moved `along` m along its axis
    /// (the report's wound translations, `mts-sim run --translation-mm`).
    pub fn tissue_translated(&self, along: f64) -> TissuePhantom {
        let mut t = self.tissue();
        let axis = t.wound.wound_in_phantom.rotation * Vector3::x();
        t.wound.wound_in_phantom.translation.vector += along * axis;
        t
    }

    /// The world's phantom for this scenario.
    pub fn tissue(&self) -> TissuePhantom {
        TissuePhantom {
            surface_in_world: self.phantom.surface_in_world(),
            size_x: self.phantom.size[0],
            size_y: self.phantom.size[1],
            skin_thickness: self.phantom.skin_thickness,
            foam_thickness: self.phantom.foam_thickness,
            wound: self.wound.wound(),
        }
    }
}

/// Plans the scenario's throws as the main job would (the SCP planner behind the state
/// machine, in the lab frame) and returns how many it planned.
///
/// # Errors
/// The planner's refusal, for people.
pub fn plan_check(s: &Scenario) -> Result<usize, String> {
    use mts_fsm::ThrowPlanner as _;
    let model = crate::world::tissue::TissueModel::new(s.tissue()).map_err(str::to_string)?;
    let input = mts_fsm::SurgeonInput {
        wound_path: model.centre_line().collect(),
        width: s.suture.bite_width,
        depth: s.suture.depth,
        pitch: s.suture.pitch,
        surface_normal: model.normal(),
        throws: Some(s.suture.throws),
    };
    mts_fsm::adapters::planner::ScpPlanner::default()
        .plan_throws(&input, &s.needle.needle())
        .map(|p| p.len())
        .map_err(|e| e.to_string())
}

#[cfg(test)]
mod tests;
