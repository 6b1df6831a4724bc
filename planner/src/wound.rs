//! Multi-throw planning along a wound spline (report §3.2–3.3, §6.1).
//!
//! Input ([`WoundSpec`], also the JSON format of the `needle-plan` CLI): the wound's centre
//! line on the tissue surface as spline points `M_1..M_D`, its depth and width, the suture
//! pitch `w`, and the entry/exit tip poses of the first throw; optionally obstacles, the
//! tissue surface, the γ schedule, entry/exit tolerances and how throws turn along the wound.
//! The number of throws follows from the wound length and the pitch; throw `j`'s entry and
//! exit are the first throw's moved along the spline by `j·w` of arc length and turned with
//! the wound's frame (tangent, surface normal; or translated only, as the report did). The
//! wound volume is a stay-out zone, decomposed into convex pieces (one per spline piece); the
//! previous throw's path is an obstacle for the next; each throw is warm-started from the
//! previous one, with one needle chosen for all throws.
//!
//! # Wound JSON (the `needle-plan` CLI's input; SI units, world frame)
//! ```json
//! {
//!   "spline": [[0, 0, 0], [0, 0.009, 0]], "depth": 0.003, "width": 0.002, "pitch": 0.003,
//!   "entry": {"position": [-0.006, 0, 0], "tangent": [0, 0, -1], "plane_normal": [0, -1, 0]},
//!   "exit":  {"position": [0.006, 0, 0],  "tangent": [0, 0, 1],  "plane_normal": [0, -1, 0]},
//!   "gamma": {"start": 333, "end": 50, "ramp_length": 0.01},
//!   "entry_tolerance": {"position": 1e-4, "orientation": 0.01},
//!   "exit_tolerance": {"position": 2e-4},
//!   "surface": {"plane": {"point": [0, 0, 0], "normal": [0, 0, 1]}},
//!   "obstacles": [{"sphere": {"centre": [0, 0.02, -0.004], "radius": 0.002}}],
//!   "throw_orientation": "follow_tangent", "throws": 3
//! }
//! ```
//! Optional keys and defaults: [`WoundSpec`]; obstacle and surface shapes:
//! [`crate::scene`]. Unknown keys are refused by name; every bad value is a
//! [`PlanError::InvalidInput`] naming the field path.

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{finite, positive, PlanError};
use crate::needle::{NeedleCatalogue, NeedleSpec};

use crate::certificate::{natural_arc_depth, natural_arc_span, obstacle_covers_bite, reach_radius};
use crate::plan::{catalogue_candidates, choice_reason, fraction_name, plan_inner, plan_warm};
use crate::problem::{
    GammaSchedule, NeedleChoice, NeedleModel, PlanStatus, PoseConstraint, Settings, ThrowPlan,
    ThrowSpec,
};
use crate::scene::{ObstacleSpec, SurfaceSpec};
use crate::strategy::Effort;
use crate::tip_pose;
use crate::zones::{wound_zones_along, StayOutZone};

/// A needle tip pose as people write it: position, forward tangent (`x`) and needle-plane
/// normal (`z`), world frame, m.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PoseSpec {
    /// Tip position, m.
    pub position: [f64; 3],
    /// Direction the tip moves (into the tissue at entry, out of it at exit).
    pub tangent: [f64; 3],
    /// Normal of the needle's plane.
    pub plane_normal: [f64; 3],
}

impl PoseSpec {
    /// The pose (see [`tip_pose`]).
    pub fn to_isometry(&self) -> Isometry3<f64> {
        tip_pose(
            Point3::from(self.position),
            Vector3::from(self.tangent),
            Vector3::from(self.plane_normal),
        )
    }

    /// The pose spec of an isometry (x axis as tangent, z as plane normal).
    pub fn from_isometry(x: &Isometry3<f64>) -> Self {
        let t = x.rotation * Vector3::x();
        let n = x.rotation * Vector3::z();
        Self {
            position: x.translation.vector.into(),
            tangent: t.into(),
            plane_normal: n.into(),
        }
    }

    fn validate(&self, field: &str) -> Result<(), PlanError> {
        for (name, v) in [
            ("position", self.position),
            ("tangent", self.tangent),
            ("plane_normal", self.plane_normal),
        ] {
            for (i, c) in v.iter().enumerate() {
                finite(&format!("{field}.{name}[{i}]"), *c)?;
            }
        }
        let t = Vector3::from(self.tangent);
        let n = Vector3::from(self.plane_normal);
        if t.norm() < 1e-12 {
            return Err(PlanError::InvalidInput {
                field: format!("{field}.tangent"),
                reason: "zero vector".into(),
            });
        }
        if t.cross(&n).norm() < 1e-9 * t.norm() * n.norm().max(1e-300) {
            return Err(PlanError::InvalidInput {
                field: format!("{field}.plane_normal"),
                reason: "zero or parallel to the tangent".into(),
            });
        }
        Ok(())
    }
}

fn default_normal() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}
fn default_grip() -> f64 {
    0.003
}
fn default_margin() -> f64 {
    0.0005
}
fn default_true() -> bool {
    true
}

/// How each throw's frame is placed along the wound.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum ThrowOrientation {
    /// Each throw is the first throw moved along the wound and turned with the wound's frame
    /// (spline tangent, surface normal): on a curved or tilted wound every bite stays across
    /// the wound, orthogonal to the surface. The default.
    #[default]
    FollowTangent,
    /// Translated copies of the first throw (the report's placement; right only on a straight
    /// wound on a flat surface).
    Constant,
}

/// The γ schedule of the wound JSON (the report's monotone `γ_t`, 1/m): `start` at the entry,
/// falling linearly to `end` over `ramp_length` metres of path (default: the whole path),
/// then `end`. See [`GammaSchedule::Ramp`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GammaSpec {
    /// `γ` at the entry, 1/m.
    pub start: f64,
    /// `γ` after the ramp, 1/m (default 0; at most `start`).
    #[serde(default)]
    pub end: f64,
    /// Path length of the ramp, m (default: the whole path).
    #[serde(default)]
    pub ramp_length: Option<f64>,
}

impl GammaSpec {
    /// The schedule.
    pub fn schedule(&self) -> GammaSchedule {
        if self.start == 0.0 {
            GammaSchedule::Zero
        } else {
            GammaSchedule::Ramp {
                start: self.start,
                end: self.end,
                ramp_length: self.ramp_length,
            }
        }
    }
}

/// How closely a plan's first (last) pose must meet the entry (exit) pose: the ε-box of
/// eq. 4.6, per axis of the position error (m) and per component of the rotation-vector error
/// (rad; used when the orientation is constrained: the entry unless `free_entry_angle`, the
/// exit with `orthogonal_exit`).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ToleranceSpec {
    /// Position tolerance per axis, m (> 0; default 0.1 mm).
    pub position: f64,
    /// Orientation tolerance per component, rad (> 0; default 0.01).
    #[serde(default)]
    pub orientation: Option<f64>,
}

/// Default position tolerance of the entry and exit, m.
pub const DEFAULT_POSITION_TOLERANCE: f64 = 1e-4;
/// Default orientation tolerance of a constrained entry or exit, rad.
pub const DEFAULT_ORIENTATION_TOLERANCE: f64 = 1e-2;

/// A wound to close with a row of throws (world frame, SI). Also the CLI's JSON input; every
/// field after `exit` is optional (old wound files load unchanged), unknown keys are refused.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WoundSpec {
    /// Wound centre line on the tissue surface, m (at least two points).
    pub spline: Vec<[f64; 3]>,
    /// Suture depth `d`: how deep the wound is, m; every path passes below it (plus margin).
    pub depth: f64,
    /// Width of the wound opening across the centre line, m.
    pub width: f64,
    /// Suture pitch `w`: distance between consecutive throws along the wound, m.
    pub pitch: f64,
    /// Tip pose at the first throw's entry.
    pub entry: PoseSpec,
    /// Tip pose at the first throw's exit.
    pub exit: PoseSpec,
    /// Outward tissue-surface normal (default +z; ignored when `surface` is given).
    #[serde(default = "default_normal")]
    pub surface_normal: [f64; 3],
    /// Grip length `l_g` at each needle end, m (default 3 mm).
    #[serde(default = "default_grip")]
    pub grip_length: f64,
    /// Safety margin `d_s` to the wound and the obstacles, m (default 0.5 mm).
    #[serde(default = "default_margin")]
    pub safety_margin: f64,
    /// `γ_0` of a linearly decreasing schedule, 1/m (default `4 / bite`; or give `gamma`).
    #[serde(default)]
    pub gamma0: Option<f64>,
    /// The γ schedule: start, end, ramp length (default: linear from `gamma0` to 0). When
    /// neither `gamma` nor `gamma0` is given and the default schedule has no plan, the planner
    /// also tries schedules that steer more (and says so); a given schedule is kept.
    #[serde(default)]
    pub gamma: Option<GammaSpec>,
    /// Needle catalogue (default 10–80 mm in 1 mm steps; 1/4, 3/8, 1/2 circle).
    #[serde(default)]
    pub catalogue: Option<NeedleCatalogue>,
    /// Require an orthogonal exit too (default false: exit position only).
    #[serde(default)]
    pub orthogonal_exit: bool,
    /// Leave the entry's orientation free (position only; default false: orthogonal entry).
    /// With `gamma0 = 0` the path is then the needle's natural arc through the entry and exit
    /// points, the one motion that does not cut the tissue sideways.
    #[serde(default)]
    pub free_entry_angle: bool,
    /// Treat the previous throw's path as an obstacle (default true).
    #[serde(default = "default_true")]
    pub previous_throw_obstacle: bool,
    /// Entry tolerance (default 0.1 mm, 0.01 rad).
    #[serde(default)]
    pub entry_tolerance: Option<ToleranceSpec>,
    /// Exit tolerance (default 0.1 mm, 0.01 rad).
    #[serde(default)]
    pub exit_tolerance: Option<ToleranceSpec>,
    /// Obstacles every path keeps `safety_margin` from (default none).
    #[serde(default)]
    pub obstacles: Vec<ObstacleSpec>,
    /// The tissue surface; every path stays below it between entry and exit (within the
    /// entry/exit position tolerance). Default none: only the wound volume, which reaches
    /// above the surface, is kept out of.
    #[serde(default)]
    pub surface: Option<SurfaceSpec>,
    /// How the throws are turned along a curved wound (default: following its tangent).
    #[serde(default)]
    pub throw_orientation: ThrowOrientation,
    /// Number of throws (default: as many as fit from the first throw to the spline's end at
    /// the pitch). Given, exactly this many are planned, or the wound is refused (field
    /// `throws`) when they do not fit.
    #[serde(default)]
    pub throws: Option<usize>,
}

impl WoundSpec {
    /// A wound with its required fields and every optional one at its default.
    pub fn new(
        spline: Vec<[f64; 3]>,
        depth: f64,
        width: f64,
        pitch: f64,
        entry: PoseSpec,
        exit: PoseSpec,
    ) -> Self {
        Self {
            spline,
            depth,
            width,
            pitch,
            entry,
            exit,
            surface_normal: default_normal(),
            grip_length: default_grip(),
            safety_margin: default_margin(),
            gamma0: None,
            gamma: None,
            catalogue: None,
            orthogonal_exit: false,
            free_entry_angle: false,
            previous_throw_obstacle: true,
            entry_tolerance: None,
            exit_tolerance: None,
            obstacles: Vec::new(),
            surface: None,
            throw_orientation: ThrowOrientation::default(),
            throws: None,
        }
    }

    /// Parses the JSON wound description (the `needle-plan` CLI's input). Unknown keys are
    /// rejected (a misspelt optional key would otherwise fall back to its default silently).
    /// The values are checked when planning ([`throw_specs`]).
    ///
    /// # Errors
    /// [`PlanError::InvalidInput`] naming the field at fault as a path (`spline[1][2]`,
    /// `entry.tangent`, `depth`, or `wound` for text that is not a JSON object), with
    /// serde's message (JSON has no NaN or infinity: such values are syntax errors here).
    pub fn from_json(text: &str) -> Result<Self, PlanError> {
        let mut de = serde_json::Deserializer::from_str(text);
        let wound = Self::deserialize_named(&mut de)?;
        de.end().map_err(|e| PlanError::InvalidInput {
            field: "wound".into(),
            reason: format!("trailing characters after the JSON object: {e}"),
        })?;
        Ok(wound)
    }

    /// Reads a wound from any serde data format (JSON text, a Python dict through `pythonize`,
    /// ...), naming the field at fault as [`WoundSpec::from_json`] does. Unknown keys are
    /// rejected; the values are checked when planning ([`throw_specs`]).
    ///
    /// # Errors
    /// [`PlanError::InvalidInput`] naming the field at fault as a path (`spline[1][2]`,
    /// `entry.tangent`, `depth`, or `wound` for input that is not a map).
    pub fn deserialize_named<'de, D: serde::Deserializer<'de>>(de: D) -> Result<Self, PlanError> {
        let parsed: Result<Self, _> = serde_path_to_error::deserialize(de);
        parsed.map_err(|e| {
            let path = e.path().to_string();
            let inner = e.into_inner();
            let msg = inner.to_string();
            // a missing key is reported at its parent: name the key itself
            let key = msg
                .strip_prefix("missing field `")
                .and_then(|rest| rest.split('`').next());
            let field = match (path.as_str(), key) {
                (".", Some(k)) => k.to_string(),
                (".", None) => "wound".to_string(),
                (p, Some(k)) => format!("{p}.{k}"),
                (p, None) => p.to_string(),
            };
            // an empty key (`"": 1`) is named as `""`
            let field = if field.is_empty() || field.ends_with('.') {
                format!("{field}\"\"")
            } else {
                field
            };
            PlanError::InvalidInput { field, reason: msg }
        })
    }
}

/// A row of throws as a surgeon describes it (the state machine's input, report Figure 6.1):
/// the wound's centre line on the tissue surface, the bite width across it, the suture depth,
/// the wound's opening, the pitch and the number of throws. [`SutureRow::wound`] places the
/// row centred on the centre line and gives the [`WoundSpec`] whose first throw crosses the
/// wound at right angles, orthogonal to the surface; [`throw_specs`] places the others. This
/// is the project's one throw placement: the state machine's planners take their throws from
/// it.
#[derive(Debug, Clone, PartialEq)]
pub struct SutureRow {
    /// The wound's centre line on the surface, m (at least two points).
    pub centre_line: Vec<[f64; 3]>,
    /// Outward surface normal (need not be unit length).
    pub surface_normal: [f64; 3],
    /// Distance between each throw's entry and exit points, across the wound, m.
    pub bite_width: f64,
    /// Suture depth below the surface, m.
    pub depth: f64,
    /// Width of the wound's opening across the centre line (its stay-out volume), m.
    pub opening: f64,
    /// Distance between consecutive throws along the centre line, m.
    pub pitch: f64,
    /// Number of throws (`None`: the wound length over the pitch, at least one).
    pub throws: Option<usize>,
}

impl SutureRow {
    /// The row's wound: `throws` throws `pitch` apart, their span centred on the centre line;
    /// the first throw's entry `bite_width / 2` to the right of the wound (facing along it,
    /// surface normal up), its exit as far to the left, the tip entering along the inward
    /// normal and turning in the plane across the wound. Every optional key at its default.
    ///
    /// # Errors
    /// [`PlanError::InvalidInput`] naming the bad field (`spline`, `surface_normal`,
    /// `bite_width`, `pitch`, `throws` when the throws do not fit on the wound).
    pub fn wound(&self) -> Result<WoundSpec, PlanError> {
        let spline = WoundSpline::new(&self.centre_line)?;
        positive("pitch", self.pitch)?;
        positive("bite_width", self.bite_width)?;
        for (i, c) in self.surface_normal.iter().enumerate() {
            finite(&format!("surface_normal[{i}]"), *c)?;
        }
        let n0 = Vector3::from(self.surface_normal)
            .try_normalize(1e-12)
            .ok_or_else(|| invalid("surface_normal", "zero vector"))?;
        let length = spline.length();
        let k = match self.throws {
            Some(0) => return Err(invalid("throws", "must be at least 1")),
            Some(k) => k,
            None => ((length / self.pitch).floor() as usize).clamp(1, MAX_THROWS),
        };
        let span = (k - 1) as f64 * self.pitch;
        if span > length + 1e-9 {
            return Err(invalid(
                "throws",
                format!(
                    "{k} throws at {:.1} mm pitch need {:.1} mm of wound, it is {:.1} mm",
                    self.pitch * 1e3,
                    span * 1e3,
                    length * 1e3
                ),
            ));
        }
        let s0 = 0.5 * (length - span);
        let c = spline.point_at(s0);
        let t = spline.tangent_at(s0);
        let n = (n0 - t * t.dot(&n0))
            .try_normalize(1e-9)
            .ok_or_else(|| invalid("surface_normal", "parallel to the wound"))?;
        let across = t.cross(&n);
        let half = 0.5 * self.bite_width;
        let plane_normal: [f64; 3] = (-t).into();
        let entry = PoseSpec {
            position: (c - across * half).coords.into(),
            tangent: (-n).into(),
            plane_normal,
        };
        let exit = PoseSpec {
            position: (c + across * half).coords.into(),
            tangent: n.into(),
            plane_normal,
        };
        let mut wound = WoundSpec::new(
            self.centre_line.clone(),
            self.depth,
            self.opening,
            self.pitch,
            entry,
            exit,
        );
        wound.surface_normal = n0.into();
        wound.throws = Some(k);
        Ok(wound)
    }
}

/// Most throws [`throw_specs`] plans along one wound (a guard against a pitch far too small
/// for the wound's length).
pub const MAX_THROWS: usize = 500;

/// A centripetal-free uniform Catmull–Rom spline with an arc-length table.
#[derive(Debug, Clone)]
pub struct WoundSpline {
    samples: Vec<Point3<f64>>,
    arc: Vec<f64>,
}

impl WoundSpline {
    /// Builds the spline through `points` (≥ 2).
    ///
    /// # Errors
    /// [`PlanError::InvalidInput`] on `spline` with fewer than two points, non-finite
    /// coordinates or zero length.
    pub fn new(points: &[[f64; 3]]) -> Result<Self, PlanError> {
        if points.len() < 2 {
            return Err(PlanError::InvalidInput {
                field: "spline".into(),
                reason: format!("{} point(s); at least 2 are needed", points.len()),
            });
        }
        for (i, p) in points.iter().enumerate() {
            for (k, c) in p.iter().enumerate() {
                finite(&format!("spline[{i}][{k}]"), *c)?;
            }
        }
        let pts: Vec<Point3<f64>> = points.iter().map(|p| Point3::from(*p)).collect();
        let n = pts.len();
        let get = |i: isize| -> Point3<f64> {
            if i < 0 {
                pts[0] + (pts[0] - pts[1])
            } else if i as usize >= n {
                pts[n - 1] + (pts[n - 1] - pts[n - 2])
            } else {
                pts[i as usize]
            }
        };
        let per = 64;
        let mut samples = vec![pts[0]];
        for i in 0..n - 1 {
            let (p0, p1, p2, p3) = (
                get(i as isize - 1),
                get(i as isize),
                get(i as isize + 1),
                get(i as isize + 2),
            );
            for k in 1..=per {
                let t = k as f64 / per as f64;
                let (t2, t3) = (t * t, t * t * t);
                let c = (p1.coords * 2.0
                    + (p2 - p0) * t
                    + (p0.coords * 2.0 - p1.coords * 5.0 + p2.coords * 4.0 - p3.coords) * t2
                    + (-p0.coords + p1.coords * 3.0 - p2.coords * 3.0 + p3.coords) * t3)
                    * 0.5;
                samples.push(Point3::from(c));
            }
        }
        let mut arc = vec![0.0];
        for w in samples.windows(2) {
            let last = arc[arc.len() - 1];
            arc.push(last + (w[1] - w[0]).norm());
        }
        if !arc[arc.len() - 1].is_finite() {
            return Err(PlanError::InvalidInput {
                field: "spline".into(),
                reason: "the spline's length is not a finite number".into(),
            });
        }
        if arc[arc.len() - 1] <= 1e-9 {
            return Err(PlanError::InvalidInput {
                field: "spline".into(),
                reason: "the spline has zero length".into(),
            });
        }
        Ok(Self { samples, arc })
    }

    /// Total arc length, m.
    pub fn length(&self) -> f64 {
        self.arc[self.arc.len() - 1]
    }

    /// Point at arc length `s` (clamped), m.
    pub fn point_at(&self, s: f64) -> Point3<f64> {
        let s = s.clamp(0.0, self.length());
        let i = self
            .arc
            .partition_point(|a| *a < s)
            .clamp(1, self.arc.len() - 1);
        let (a0, a1) = (self.arc[i - 1], self.arc[i]);
        let f = if a1 > a0 { (s - a0) / (a1 - a0) } else { 0.0 };
        self.samples[i - 1] + (self.samples[i] - self.samples[i - 1]) * f
    }

    /// Unit tangent at arc length `s` (clamped), the direction of increasing `s`.
    pub fn tangent_at(&self, s: f64) -> Vector3<f64> {
        let h = (1e-3 * self.length()).max(1e-9);
        let (a, b) = (
            (s - h).clamp(0.0, self.length()),
            (s + h).clamp(0.0, self.length()),
        );
        (self.point_at(b) - self.point_at(a))
            .try_normalize(1e-300)
            .unwrap_or_else(Vector3::x)
    }

    /// Arc length of the spline point closest to `p`, m.
    pub fn project(&self, p: &Point3<f64>) -> f64 {
        let mut best = (f64::INFINITY, 0.0);
        for (i, w) in self.samples.windows(2).enumerate() {
            let d = w[1] - w[0];
            let l2 = d.norm_squared();
            let f = if l2 > 0.0 {
                ((p - w[0]).dot(&d) / l2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            let q = w[0] + d * f;
            let dist = (p - q).norm();
            if dist < best.0 {
                best = (dist, self.arc[i] + f * (self.arc[i + 1] - self.arc[i]));
            }
        }
        best.1
    }

    /// Points every `step` metres of arc length (ends included).
    pub fn resample(&self, step: f64) -> Vec<Point3<f64>> {
        let n = (self.length() / step).ceil().max(1.0) as usize;
        (0..=n)
            .map(|i| self.point_at(self.length() * i as f64 / n as f64))
            .collect()
    }
}

/// The plans of every throw of a wound.
#[derive(Debug, Clone)]
pub struct MultiThrowPlan {
    /// One plan per throw, in order along the wound.
    pub throws: Vec<ThrowPlan>,
    /// The needle used for every throw.
    pub needle: NeedleSpec,
    /// Wound length along the spline, m.
    pub wound_length: f64,
    /// Suture pitch, m.
    pub pitch: f64,
    /// The γ schedule the throws were planned with (the wound's, or a steered one the planner
    /// chose because the wound's had no plan: see `notes`).
    pub gamma: GammaSchedule,
    /// What the planner had to change from the wound's description to find the plan (empty
    /// when it planned as described).
    pub notes: Vec<String>,
}

impl MultiThrowPlan {
    /// Conservative suture thread used per throw (report §6.1): one helical loop of radius
    /// equal to the needle radius and pitch equal to the suture pitch, m.
    pub fn thread_per_throw(&self) -> f64 {
        (std::f64::consts::TAU * self.needle.radius).hypot(self.pitch)
    }
}

/// A wound checked and laid out into throws (what [`plan_wound`] plans).
struct Layout {
    specs: Vec<ThrowSpec>,
    spline: WoundSpline,
    catalogue: NeedleCatalogue,
}

fn invalid(field: impl Into<String>, reason: impl Into<String>) -> PlanError {
    PlanError::InvalidInput {
        field: field.into(),
        reason: reason.into(),
    }
}

/// The frame of the wound at a point: `x` the spline tangent (in the surface), `z` the
/// outward surface normal, `y = z × x`.
fn wound_frame(tangent: &Vector3<f64>, normal: &Vector3<f64>) -> Option<Rotation3<f64>> {
    let t = (tangent - normal * normal.dot(tangent)).try_normalize(1e-9)?;
    let y = normal.cross(&t);
    Some(Rotation3::from_basis_unchecked(&[t, y, *normal]))
}

fn pose_constraint(
    tol: Option<&ToleranceSpec>,
    orientation: bool,
    field: &str,
) -> Result<PoseConstraint, PlanError> {
    let position = match tol {
        Some(t) => positive(&format!("{field}.position"), t.position)?,
        None => DEFAULT_POSITION_TOLERANCE,
    };
    let angle = match tol.and_then(|t| t.orientation) {
        Some(o) => Some(positive(&format!("{field}.orientation"), o)?),
        None => None,
    };
    Ok(if orientation {
        PoseConstraint::Pose {
            position_tolerance: position,
            orientation_tolerance: angle.unwrap_or(DEFAULT_ORIENTATION_TOLERANCE),
        }
    } else {
        PoseConstraint::Position {
            tolerance: position,
        }
    })
}

fn tolerance_of(c: &PoseConstraint) -> f64 {
    match *c {
        PoseConstraint::Position { tolerance } => tolerance,
        PoseConstraint::Pose {
            position_tolerance, ..
        } => position_tolerance,
        PoseConstraint::Fixed => 0.0,
    }
}

/// The throws of a wound: their entry/exit poses, constraints and the stay-out zones near each
/// (convex pieces of the wound volume, the obstacles within reach, the tissue surface).
/// Exposed so callers can inspect what [`plan_wound`] plans.
///
/// With [`ThrowOrientation::FollowTangent`] throw `j`'s entry and exit are the first throw's
/// moved along the spline by `j·pitch` of arc length and turned with the wound's frame
/// (tangent, surface normal) there; on a height field they are put back on the surface.
///
/// # Errors
/// [`PlanError::InvalidInput`] naming the bad field (NaN, fewer than two spline points,
/// `pitch <= 0`, an entry above the surface, ...); the proven refusals
/// [`PlanError::BiteTooWide`], [`PlanError::DepthUnreachable`] and
/// [`PlanError::ObstacleCoversBite`] (see [`crate::certificate`]).
pub fn throw_specs(wound: &WoundSpec) -> Result<Vec<ThrowSpec>, PlanError> {
    Ok(layout(wound)?.specs)
}

fn layout(wound: &WoundSpec) -> Result<Layout, PlanError> {
    let spline = WoundSpline::new(&wound.spline)?;
    positive("pitch", wound.pitch)?;
    positive("depth", wound.depth)?;
    positive("width", wound.width)?;
    positive("grip_length", wound.grip_length)?;
    crate::error::non_negative("safety_margin", wound.safety_margin)?;
    wound.entry.validate("entry")?;
    wound.exit.validate("exit")?;
    for (i, c) in wound.surface_normal.iter().enumerate() {
        finite(&format!("surface_normal[{i}]"), *c)?;
    }
    let up0 = Vector3::from(wound.surface_normal);
    if up0.norm() < 1e-12 {
        return Err(invalid("surface_normal", "zero vector"));
    }
    let up0 = up0.normalize();
    if let Some(g) = wound.gamma0 {
        crate::error::non_negative("gamma0", g)?;
    }
    if let (Some(_), Some(_)) = (wound.gamma0, wound.gamma) {
        return Err(invalid(
            "gamma",
            "both gamma and gamma0 are given; give one (gamma0 is gamma with end 0)",
        ));
    }
    if let Some(g) = &wound.gamma {
        GammaSchedule::Ramp {
            start: g.start,
            end: g.end,
            ramp_length: g.ramp_length,
        }
        .validate_as("gamma")?;
    }
    if wound.free_entry_angle
        && wound
            .entry_tolerance
            .is_some_and(|t| t.orientation.is_some())
    {
        return Err(invalid(
            "entry_tolerance.orientation",
            "free_entry_angle leaves the entry orientation free: no orientation tolerance",
        ));
    }
    if !wound.orthogonal_exit
        && wound
            .exit_tolerance
            .is_some_and(|t| t.orientation.is_some())
    {
        return Err(invalid(
            "exit_tolerance.orientation",
            "the exit orientation is free unless orthogonal_exit is set",
        ));
    }
    let entry_c = pose_constraint(
        wound.entry_tolerance.as_ref(),
        !wound.free_entry_angle,
        "entry_tolerance",
    )?;
    let exit_c = pose_constraint(
        wound.exit_tolerance.as_ref(),
        wound.orthogonal_exit,
        "exit_tolerance",
    )?;
    let tol = tolerance_of(&entry_c).max(tolerance_of(&exit_c));
    if wound.obstacles.len() > 1000 {
        return Err(invalid("obstacles", "more than 1000 obstacles"));
    }
    let obstacles = wound
        .obstacles
        .iter()
        .enumerate()
        .map(|(i, o)| o.zone(&format!("obstacles[{i}]")))
        .collect::<Result<Vec<_>, _>>()?;
    let surface = wound
        .surface
        .as_ref()
        .map(|s| s.surface("surface"))
        .transpose()?;
    let entry = wound.entry.to_isometry();
    let exit = wound.exit.to_isometry();
    let chord = (exit.translation.vector - entry.translation.vector).norm();
    if chord < 1e-6 {
        return Err(invalid("exit.position", "entry and exit coincide"));
    }
    // the needle's centre of curvature (tip `y` = normal × tangent) must lie on the exit's
    // side of the entry, or the needle would have to be steered against its own curvature
    let towards = exit.translation.vector - entry.translation.vector;
    if (entry.rotation * Vector3::y()).dot(&towards) <= 0.0 {
        return Err(invalid(
            "entry.plane_normal",
            "the needle curves away from the exit: its centre of curvature \
             (plane_normal x tangent) points away from the exit; flip plane_normal",
        ));
    }
    if wound.previous_throw_obstacle && wound.pitch <= 1.25 * wound.safety_margin {
        return Err(invalid(
            "pitch",
            format!(
                "{} m leaves no room between throws: each throw keeps the safety margin \
                 {} m from the previous one (pitch must exceed 1.25 x safety_margin)",
                wound.pitch, wound.safety_margin
            ),
        ));
    }
    if let Some(c) = &wound.catalogue {
        c.validate("catalogue")?;
    }
    let catalogue = wound.catalogue.clone().unwrap_or_default();
    let needles = catalogue.needles();
    let longest = needles.iter().map(|n| n.length()).fold(0.0, f64::max);
    if longest <= 0.0 {
        return Err(invalid("catalogue", "the catalogue holds no needle"));
    }
    let schedule_zero = match (&wound.gamma, wound.gamma0) {
        (Some(g), _) => g.start == 0.0,
        (None, Some(g0)) => g0 == 0.0,
        (None, None) => false,
    };
    // --- proven refusals (see `certificate`); the entry and exit may each move by up to
    // `box_r` within their tolerance boxes
    let box_r = 3f64.sqrt() * tol;
    let usable = longest - 2.0 * wound.grip_length;
    if usable + 2.0 * box_r <= chord {
        return Err(PlanError::BiteTooWide {
            field: if longest + 2.0 * box_r > chord {
                "grip_length"
            } else {
                "exit.position"
            },
            chord,
            span: (usable + 2.0 * box_r).max(0.0),
            why: format!(
                "the longest catalogue needle is {longest} m long, minus two grips of {} m, \
                 plus the entry and exit tolerances; a path is never shorter than the \
                 straight line",
                wound.grip_length
            ),
        });
    }
    if schedule_zero {
        let span = needles
            .iter()
            .map(|n| natural_arc_span(n, wound.grip_length))
            .fold(0.0, f64::max)
            + 2.0 * box_r;
        if span <= chord {
            return Err(PlanError::BiteTooWide {
                field: "exit.position",
                chord,
                span,
                why: "gamma = 0: the path is an arc of the needle's own circle, and no \
                      catalogue needle's arc (minus the grips) has a longer chord"
                    .into(),
            });
        }
    }
    let mid = Point3::from(0.5 * (entry.translation.vector + exit.translation.vector));
    let s0 = spline.project(&mid);
    let base = spline.point_at(s0);
    let normal_at = |p: &Point3<f64>| surface.as_ref().map_or(up0, |s| s.normal_at(p));
    let up = normal_at(&base);
    // the chord may pass above the surface at the wound: the path must reach that much deeper
    let chord_above = up.dot(&(mid - base)).max(0.0);
    let needed = wound.depth + wound.safety_margin + chord_above;
    let deepest = if schedule_zero {
        needles
            .iter()
            .map(|n| {
                natural_arc_depth(
                    n,
                    (chord - 2.0 * box_r).max(0.0),
                    chord + 2.0 * box_r,
                    wound.grip_length,
                )
            })
            .fold(0.0, f64::max)
            + box_r
    } else {
        reach_radius(chord, usable + 2.0 * box_r).unwrap_or(0.0)
    };
    if needed >= deepest {
        return Err(PlanError::DepthUnreachable {
            field: "depth",
            depth: needed,
            deepest,
            chord,
        });
    }
    // --- throws along the spline
    let fit = ((spline.length() - s0) / wound.pitch + 1e-9).floor() as usize + 1;
    let n_throws = match wound.throws {
        None => fit,
        Some(0) => return Err(invalid("throws", "must be at least 1")),
        Some(k) if k > fit.min(MAX_THROWS) => {
            return Err(invalid(
                "throws",
                format!(
                    "{k} throws at {} m pitch need {:.4} m of wound from the first throw, \
                     the spline has {:.4} m ({} fit)",
                    wound.pitch,
                    (k - 1) as f64 * wound.pitch,
                    spline.length() - s0,
                    fit.min(MAX_THROWS)
                ),
            ))
        }
        Some(k) => k,
    };
    if n_throws > MAX_THROWS {
        return Err(invalid(
            "pitch",
            format!(
                "{} m gives {n_throws} throws on the {:.4} m wound (at most {MAX_THROWS})",
                wound.pitch,
                spline.length()
            ),
        ));
    }
    if let Some(s) = &surface {
        for (name, p) in [("entry", &entry), ("exit", &exit)] {
            let h = s.height_above(&Point3::from(p.translation.vector));
            if h > tol {
                return Err(invalid(
                    format!("{name}.position"),
                    format!("{h:.3e} m above the tissue surface (more than the {tol} m tolerance)"),
                ));
            }
        }
    }
    let above = wound.depth.max(wound.width) + chord;
    // pieces every half pitch or half bite (at least 0.1 mm, at most 10 000 of them)
    let step = (0.5 * wound.pitch)
        .min(0.5 * chord)
        .max(1e-4)
        .max(spline.length() / 10_000.0);
    let mut pieces = spline.resample(step);
    // continue the wound volume one bite past each end of the spline, so that a throw at an
    // end of the wound passes below it instead of around its end (a suture must cross under
    // the wound to close it)
    if let (Some(&a0), Some(&a1)) = (pieces.first(), pieces.get(1)) {
        let dir = (a0 - a1)
            .try_normalize(1e-12)
            .unwrap_or_else(Vector3::zeros);
        pieces.insert(0, a0 + dir * chord);
    }
    let n = pieces.len();
    if n >= 2 {
        let (b0, b1) = (pieces[n - 2], pieces[n - 1]);
        let dir = (b1 - b0)
            .try_normalize(1e-12)
            .unwrap_or_else(Vector3::zeros);
        pieces.push(b1 + dir * chord);
    }
    let normals: Vec<Vector3<f64>> = pieces
        .windows(2)
        .map(|w| normal_at(&Point3::from(0.5 * (w[0].coords + w[1].coords))))
        .collect();
    let all_zones =
        wound_zones_along(&pieces, &normals, wound.width, wound.depth, above).map_err(|e| {
            invalid(
                "width",
                format!("the wound volume is degenerate ({e}): check width, depth and spline"),
            )
        })?;
    let gamma0 = wound.gamma0.unwrap_or(4.0 / chord);
    let schedule = match &wound.gamma {
        Some(g) => g.schedule(),
        None if gamma0 > 0.0 => GammaSchedule::Linear { initial: gamma0 },
        None => GammaSchedule::Zero,
    };
    // steered schedules the planner may fall back to when the wound gives none
    let fallbacks: Vec<GammaSchedule> = if wound.gamma.is_none() && wound.gamma0.is_none() {
        [(1.0, 0.25), (1.0, 0.5), (2.0, 0.5)]
            .iter()
            .map(|(a, b)| GammaSchedule::Ramp {
                start: a * gamma0,
                end: b * gamma0,
                ramp_length: None,
            })
            .collect()
    } else {
        Vec::new()
    };
    let frame0 = wound_frame(&spline.tangent_at(s0), &up);
    let h_entry = surface
        .as_ref()
        .map(|s| s.height_above(&Point3::from(entry.translation.vector)));
    let h_exit = surface
        .as_ref()
        .map(|s| s.height_above(&Point3::from(exit.translation.vector)));
    let reach = reach_radius(chord, usable + 4.0 * tol).unwrap_or(0.0);
    let mut specs = Vec::with_capacity(n_throws);
    for j in 0..n_throws {
        let sj = s0 + j as f64 * wound.pitch;
        let pj = spline.point_at(sj);
        let (mut e, mut x) = match (wound.throw_orientation, frame0) {
            (ThrowOrientation::FollowTangent, Some(f0)) => {
                let fj = wound_frame(&spline.tangent_at(sj), &normal_at(&pj)).unwrap_or(f0);
                let r = UnitQuaternion::from_rotation_matrix(&(fj * f0.inverse()));
                let m = Translation3::from(pj.coords) * r * Translation3::from(-base.coords);
                (m * entry, m * exit)
            }
            _ => {
                let m = Translation3::from(pj - base);
                (m * entry, m * exit)
            }
        };
        // on a curved surface the moved points go back to the first throw's height above it
        if let (Some(s), Some(he), Some(hx)) = (&surface, h_entry, h_exit) {
            for (pose, h) in [(&mut e, he), (&mut x, hx)] {
                let p = Point3::from(pose.translation.vector);
                let q = s.project(&p) + s.normal_at(&p) * h;
                pose.translation.vector = q.coords;
            }
        }
        let mut spec = ThrowSpec::new(e, x);
        spec.gamma = schedule.clone();
        spec.gamma_fallbacks = fallbacks.clone();
        spec.entry_constraint = entry_c;
        spec.exit_constraint = exit_c;
        spec.needle = NeedleModel::Catalogue(catalogue.clone());
        spec.grip_length = wound.grip_length;
        spec.safety_margin = wound.safety_margin;
        let a = Point3::from(e.translation.vector);
        let b = Point3::from(x.translation.vector);
        // wound pieces farther from the bite than a pitch cannot meet this throw's path
        let near = 0.5 * wound.pitch + wound.safety_margin;
        spec.zones = all_zones
            .iter()
            .filter(|z| z.segment_distance(&a, &b).distance < near)
            .cloned()
            .collect::<Vec<StayOutZone>>();
        // entry and exit must be outside the wound volume by the margin
        for (name, p) in [("entry", &a), ("exit", &b)] {
            let clear = spec
                .zones
                .iter()
                .map(|z| z.point_distance(p).distance)
                .fold(f64::INFINITY, f64::min);
            if clear < wound.safety_margin {
                return Err(invalid(
                    "width",
                    format!(
                        "the {name} point of throw {j} is {clear:.2e} m from the wound volume \
                         ({} m wide), less than the safety margin {} m: narrow the width or \
                         move entry and exit apart",
                        wound.width, wound.safety_margin
                    ),
                ));
            }
        }
        // obstacles: those within reach of a path short enough for the longest needle
        let below = surface
            .as_ref()
            .and_then(|s| s.plane())
            .map(|(p, n)| (p, n, tol));
        for (i, z) in obstacles.iter().enumerate() {
            let d = z.segment_distance(&a, &b).distance;
            if d > reach + wound.safety_margin {
                continue;
            }
            if let Some(reason) =
                obstacle_covers_bite(z, wound.safety_margin, &a, &b, tol, usable, below)
            {
                return Err(PlanError::ObstacleCoversBite {
                    field: format!("obstacles[{i}]"),
                    throw: j,
                    reason,
                });
            }
            spec.zones.push(z.clone());
        }
        // the tissue surface: the path stays below it (within the position tolerance)
        if let Some(s) = &surface {
            spec.zones.push(s.zone().clone().with_margin(-tol));
        }
        specs.push(spec);
    }
    Ok(Layout {
        specs,
        spline,
        catalogue,
    })
}

/// An obstacle from a planned throw's path: the convex hull of its poses, thickened by
/// `thickness` along the needle-plane normal.
fn path_obstacle(plan: &ThrowPlan, thickness: f64) -> Option<StayOutZone> {
    let mut pts = Vec::new();
    for p in &plan.poses {
        let n = p.rotation * Vector3::z();
        let c = Point3::from(p.translation.vector);
        pts.push(c + n * thickness);
        pts.push(c - n * thickness);
    }
    StayOutZone::convex_hull(&pts).ok()
}

/// Plans every throw of a wound with one needle.
///
/// First every throw is planned with the curvature free over the catalogue's radius range
/// (each warm-started from the previous throw); this gives the optimal radius (of the first
/// throw) and the longest path. Then the catalogue needles long enough for the longest path
/// plus grips are tried, closest curvature first: every throw is re-planned with that needle's
/// curvature fixed (warm-started from its continuous plan, with the previous throw's path as
/// an obstacle if [`WoundSpec::previous_throw_obstacle`] is set); the first needle for which
/// every throw converges is chosen, with the reason in each throw's `needle_choice`.
///
/// Each solve tries what an expert would before giving up (finer steps, other initial
/// guesses, relaxed trust regions: [`crate::strategy`]); up to 8 catalogue needles are tried.
/// When the wound gives no γ schedule and the default one (linear from `4 / bite` to 0) has no
/// plan, steered schedules are tried in turn (`γ` ending at 1/4 and 1/2 of `γ_0` instead of 0,
/// then twice `γ_0` falling to `γ_0 / 2`: [`ThrowSpec::gamma_fallbacks`]); the one used is in
/// each throw's `spec.gamma` and [`MultiThrowPlan::gamma`], the change in
/// [`MultiThrowPlan::notes`].
///
/// # Errors
/// As [`throw_specs`]; [`PlanError::ThrowFailed`] naming the throw that has no plan, its
/// source [`PlanError::NotConverged`] listing every attempt.
pub fn plan_wound(wound: &WoundSpec, settings: &Settings) -> Result<MultiThrowPlan, PlanError> {
    settings.validate()?;
    let lay = layout(wound)?;
    if lay.specs.is_empty() {
        return Err(invalid("spline", "no throw fits on the wound"));
    }
    let mut plan = plan_with(wound, &lay, &lay.specs, settings)?;
    plan.gamma = plan.throws[0].spec.gamma.clone();
    plan.notes = plan
        .throws
        .iter()
        .enumerate()
        .flat_map(|(j, t)| t.notes.iter().map(move |n| format!("throw {j}: {n}")))
        .collect();
    Ok(plan)
}

/// Plans the laid-out throws `specs` (continuous pass, then one catalogue needle).
fn plan_with(
    wound: &WoundSpec,
    lay: &Layout,
    specs: &[ThrowSpec],
    settings: &Settings,
) -> Result<MultiThrowPlan, PlanError> {
    let obstacle = |prev: Option<&ThrowPlan>, spec: &mut ThrowSpec| {
        if let (true, Some(p)) = (wound.previous_throw_obstacle, prev) {
            if let Some(z) = path_obstacle(p, 0.25 * wound.safety_margin.max(1e-5)) {
                spec.zones.push(z);
            }
        }
    };
    let catalogue = &lay.catalogue;
    // 1. continuous curvature for every throw
    let (lo, hi) = catalogue.radius_range().unwrap_or((1e-3, 1.0));
    let fmax = catalogue.fractions.iter().copied().fold(0.0, f64::max);
    let mut cont: Vec<ThrowPlan> = Vec::with_capacity(specs.len());
    for (j, spec) in specs.iter().enumerate() {
        let mut s = spec.clone();
        s.needle = NeedleModel::Continuous {
            arc_fraction: fmax,
            min_radius: lo,
            max_radius: hi,
        };
        obstacle(cont.last(), &mut s);
        let wrap = |e: PlanError| PlanError::ThrowFailed {
            throw: j,
            source: Box::new(e),
        };
        let p = match cont.last() {
            Some(prev) => plan_warm(&s, settings, prev, Effort::Full).map_err(wrap)?,
            None => plan_inner(&s, settings, None, Effort::Full).map_err(wrap)?,
        };
        cont.push(p);
    }
    let Some(first) = cont.first() else {
        return Err(invalid("spline", "no throw fits on the wound"));
    };
    let r_opt = first.needle.radius;
    let tl = cont.iter().map(|p| p.trajectory_length).fold(0.0, f64::max);
    let required = tl + 2.0 * wound.grip_length;
    // 2. one catalogue needle for all throws
    let mut tried = Vec::new();
    let mut log = Vec::new();
    let mut last: Option<(usize, PlanError)> = None;
    for (c, n) in catalogue_candidates(catalogue, r_opt, required)
        .into_iter()
        .take(8)
        .enumerate()
    {
        let effort = if c < 2 { Effort::Full } else { Effort::Single };
        let mut throws: Vec<ThrowPlan> = Vec::with_capacity(specs.len());
        let mut failed = None;
        for (j, spec) in specs.iter().enumerate() {
            let mut s = spec.clone();
            s.needle = NeedleModel::Fixed(n);
            // the schedule the continuous plan needed
            s.gamma = cont[j].spec.gamma.clone();
            obstacle(throws.last(), &mut s);
            match plan_warm(&s, settings, &cont[j], effort) {
                Ok(mut p) => {
                    if p.notes.is_empty() {
                        p.notes = cont[j].notes.clone();
                    }
                    throws.push(p)
                }
                Err(e) => {
                    failed = Some((j, e));
                    break;
                }
            }
        }
        let status = if failed.is_none() {
            PlanStatus::Converged
        } else {
            PlanStatus::Infeasible
        };
        tried.push((n, status));
        if let Some((j, e)) = failed {
            let what = format!(
                "catalogue needle {:.0} mm {} circle",
                n.length() * 1e3,
                fraction_name(n.arc_fraction)
            );
            match &e {
                PlanError::NotConverged { tried, .. } => {
                    log.extend(tried.iter().map(|t| format!("{what}, throw {j}: {t}")));
                }
                other => log.push(format!("{what}, throw {j}: {other}")),
            }
            last = Some((j, e));
            continue;
        }
        let choice = NeedleChoice {
            needle: n,
            optimal_radius: r_opt,
            required_length: required,
            tried: tried.clone(),
            reason: choice_reason(
                r_opt,
                tl,
                required,
                wound.grip_length,
                &n,
                tried.len(),
                throws.len(),
            ),
        };
        for t in &mut throws {
            t.needle_choice = Some(choice.clone());
        }
        return Ok(MultiThrowPlan {
            throws,
            needle: n,
            wound_length: lay.spline.length(),
            pitch: wound.pitch,
            gamma: specs[0].gamma.clone(),
            notes: Vec::new(),
        });
    }
    let (throw, violations) = match last {
        Some((j, PlanError::NotConverged { violations, .. })) => (j, violations),
        Some((j, e)) => {
            return Err(PlanError::ThrowFailed {
                throw: j,
                source: Box::new(e),
            })
        }
        None => {
            log.push(format!(
                "no catalogue needle is {:.1} mm long (longest path + 2 grips)",
                required * 1e3
            ));
            (
                0,
                crate::problem::Violations {
                    needle_length: required,
                    ..Default::default()
                },
            )
        }
    };
    Err(PlanError::ThrowFailed {
        throw,
        source: Box::new(PlanError::NotConverged {
            tried: log,
            violations,
        }),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spline_interpolates_and_measures() {
        let s = WoundSpline::new(&[[0.0, 0.0, 0.0], [0.0, 0.01, 0.0]]).unwrap();
        assert!((s.length() - 0.01).abs() < 1e-9);
        assert!((s.point_at(0.004) - Point3::new(0.0, 0.004, 0.0)).norm() < 1e-9);
        assert!((s.project(&Point3::new(0.003, 0.006, 0.0)) - 0.006).abs() < 1e-9);
        let e = WoundSpline::new(&[[0.0, 0.0, 0.0]]).unwrap_err();
        assert!(matches!(e, PlanError::InvalidInput { ref field, .. } if field == "spline"));
    }
}
