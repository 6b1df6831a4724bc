//! Multi-throw planning along a wound spline (report §3.2–3.3, §6.1).
//!
//! Input ([`WoundSpec`], also the JSON format of the `needle-plan` CLI): the wound's centre
//! line on the tissue surface as spline points `M_1..M_D`, its depth and width, the suture
//! pitch `w`, and the entry/exit tip poses of the first throw. The number of throws follows
//! from the wound length and the pitch; throw `j`'s entry and exit are the first throw's,
//! translated along the spline by `j·w` of arc length with the orientation kept constant. The
//! wound volume is a stay-out zone, decomposed into convex pieces (one per spline piece); the
//! previous throw's path is an obstacle for the next; each throw is warm-started from the
//! previous one, with the needle chosen for the first throw.

use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{finite, positive, PlanError};
use crate::needle::{NeedleCatalogue, NeedleSpec};

use crate::plan::{catalogue_candidates, choice_reason, plan_throw, plan_throw_warm};
use crate::problem::{
    GammaSchedule, NeedleChoice, NeedleModel, PlanStatus, PoseConstraint, Settings, ThrowPlan,
    ThrowSpec,
};
use crate::tip_pose;
use crate::zones::{wound_zones, StayOutZone};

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

/// A wound to close with a row of throws (world frame, SI). Also the CLI's JSON input.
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
    /// Outward tissue-surface normal (default +z).
    #[serde(default = "default_normal")]
    pub surface_normal: [f64; 3],
    /// Grip length `l_g` at each needle end, m (default 3 mm).
    #[serde(default = "default_grip")]
    pub grip_length: f64,
    /// Safety margin `d_s` to the wound, m (default 0.5 mm).
    #[serde(default = "default_margin")]
    pub safety_margin: f64,
    /// `γ_0` of a linearly decreasing schedule, 1/m (default `4 / bite`).
    #[serde(default)]
    pub gamma0: Option<f64>,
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
}

impl WoundSpec {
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
        let parsed: Result<Self, _> = serde_path_to_error::deserialize(&mut de);
        let wound = parsed.map_err(|e| {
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
            PlanError::InvalidInput { field, reason: msg }
        })?;
        de.end().map_err(|e| PlanError::InvalidInput {
            field: "wound".into(),
            reason: format!("trailing characters after the JSON object: {e}"),
        })?;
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
}

impl MultiThrowPlan {
    /// Conservative suture thread used per throw (report §6.1): one helical loop of radius
    /// equal to the needle radius and pitch equal to the suture pitch, m.
    pub fn thread_per_throw(&self) -> f64 {
        (std::f64::consts::TAU * self.needle.radius).hypot(self.pitch)
    }
}

/// The throws of a wound: their entry/exit poses (constant orientation) and the convex pieces
/// of the wound volume near each. Exposed so callers can inspect what [`plan_wound`] plans.
///
/// # Errors
/// [`PlanError::InvalidInput`] naming the bad field (NaN, fewer than two spline points,
/// `pitch <= 0`, ...); [`PlanError::DepthUnreachable`] when the depth is beyond what any
/// catalogue needle reaches.
pub fn throw_specs(wound: &WoundSpec) -> Result<Vec<ThrowSpec>, PlanError> {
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
    let up = Vector3::from(wound.surface_normal);
    if up.norm() < 1e-12 {
        return Err(PlanError::InvalidInput {
            field: "surface_normal".into(),
            reason: "zero vector".into(),
        });
    }
    let up = up.normalize();
    if let Some(g) = wound.gamma0 {
        crate::error::non_negative("gamma0", g)?;
    }
    let entry = wound.entry.to_isometry();
    let exit = wound.exit.to_isometry();
    let chord = (exit.translation.vector - entry.translation.vector).norm();
    if chord < 1e-6 {
        return Err(PlanError::InvalidInput {
            field: "exit.position".into(),
            reason: "entry and exit coincide".into(),
        });
    }
    // the needle's centre of curvature (tip `y` = normal × tangent) must lie on the exit's
    // side of the entry, or the needle would have to be steered against its own curvature
    let towards = exit.translation.vector - entry.translation.vector;
    if (entry.rotation * Vector3::y()).dot(&towards) <= 0.0 {
        return Err(PlanError::InvalidInput {
            field: "entry.plane_normal".into(),
            reason: "the needle curves away from the exit: its centre of curvature \
                     (plane_normal x tangent) points away from the exit; flip plane_normal"
                .into(),
        });
    }
    if wound.previous_throw_obstacle && wound.pitch <= 1.25 * wound.safety_margin {
        return Err(PlanError::InvalidInput {
            field: "pitch".into(),
            reason: format!(
                "{} m leaves no room between throws: each throw keeps the safety margin \
                 {} m from the previous one (pitch must exceed 1.25 x safety_margin)",
                wound.pitch, wound.safety_margin
            ),
        });
    }
    if let Some(c) = &wound.catalogue {
        c.validate("catalogue")?;
    }
    let catalogue = wound.catalogue.clone().unwrap_or_default();
    let longest = catalogue
        .needles()
        .iter()
        .map(|n| n.length())
        .fold(0.0, f64::max);
    if longest <= 0.0 {
        return Err(PlanError::InvalidInput {
            field: "catalogue".into(),
            reason: "the catalogue holds no needle".into(),
        });
    }
    // Geometric upper bound: a path of length L between two points `chord` apart reaches at
    // most sqrt((L/2)² - (chord/2)²) away from the chord.
    let usable = longest - 2.0 * wound.grip_length;
    if usable <= chord {
        return Err(PlanError::InvalidInput {
            field: "grip_length".into(),
            reason: format!(
                "the longest catalogue needle ({longest} m) minus two grips of {} m is shorter \
                 than the {chord:.4} m bite",
                wound.grip_length
            ),
        });
    }
    let deepest = if usable > chord {
        ((0.5 * usable).powi(2) - (0.5 * chord).powi(2)).sqrt()
    } else {
        0.0
    };
    let needed = wound.depth + wound.safety_margin;
    if needed >= deepest {
        return Err(PlanError::DepthUnreachable {
            field: "depth",
            depth: needed,
            deepest,
            chord,
        });
    }
    // throws along the spline
    let mid = Point3::from(0.5 * (entry.translation.vector + exit.translation.vector));
    let s0 = spline.project(&mid);
    let n_throws = ((spline.length() - s0) / wound.pitch + 1e-9).floor() as usize + 1;
    if n_throws > MAX_THROWS {
        return Err(PlanError::InvalidInput {
            field: "pitch".into(),
            reason: format!(
                "{} m gives {n_throws} throws on the {:.4} m wound (at most {MAX_THROWS})",
                wound.pitch,
                spline.length()
            ),
        });
    }
    let base = spline.point_at(s0);
    let above = wound.depth.max(wound.width) + chord;
    let mut pieces = spline.resample((0.5 * wound.pitch).min(0.5 * chord).max(1e-4));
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
    let all_zones = wound_zones(&pieces, &up, wound.width, wound.depth, above)?;
    let gamma0 = wound.gamma0.unwrap_or(4.0 / chord);
    let mut specs = Vec::with_capacity(n_throws);
    for j in 0..n_throws {
        let off = spline.point_at(s0 + j as f64 * wound.pitch) - base;
        let m = Translation3::from(off);
        let e = m * entry;
        let x = m * exit;
        let mut spec = ThrowSpec::new(e, x);
        spec.gamma = if gamma0 > 0.0 {
            GammaSchedule::Linear { initial: gamma0 }
        } else {
            GammaSchedule::Zero
        };
        if wound.free_entry_angle {
            spec.entry_constraint = PoseConstraint::Position { tolerance: 1e-4 };
        }
        if wound.orthogonal_exit {
            spec.exit_constraint = PoseConstraint::Pose {
                position_tolerance: 1e-4,
                orientation_tolerance: 1e-2,
            };
        }
        spec.needle = NeedleModel::Catalogue(catalogue.clone());
        spec.grip_length = wound.grip_length;
        spec.safety_margin = wound.safety_margin;
        // the wound pieces near this throw
        let a = Point3::from(e.translation.vector);
        let b = Point3::from(x.translation.vector);
        // pieces farther from the bite than a pitch cannot meet this throw's (planar) path
        let reach = 0.5 * wound.pitch + wound.safety_margin;
        spec.zones = all_zones
            .iter()
            .filter(|z| z.segment_distance(&a, &b).distance < reach)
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
                return Err(PlanError::InvalidInput {
                    field: "width".into(),
                    reason: format!(
                        "the {name} point of throw {j} is {clear:.2e} m from the wound volume \
                         ({} m wide), less than the safety margin {} m: narrow the width or \
                         move entry and exit apart",
                        wound.width, wound.safety_margin
                    ),
                });
            }
        }
        specs.push(spec);
    }
    Ok(specs)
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
/// # Errors
/// As [`throw_specs`]; [`PlanError::ThrowFailed`] naming the throw that has no plan.
pub fn plan_wound(wound: &WoundSpec, settings: &Settings) -> Result<MultiThrowPlan, PlanError> {
    settings.validate()?;
    let specs = throw_specs(wound)?;
    let spline = WoundSpline::new(&wound.spline)?;
    let catalogue = wound.catalogue.clone().unwrap_or_default();
    let obstacle = |prev: Option<&ThrowPlan>, spec: &mut ThrowSpec| {
        if let (true, Some(p)) = (wound.previous_throw_obstacle, prev) {
            if let Some(z) = path_obstacle(p, 0.25 * wound.safety_margin.max(1e-5)) {
                spec.zones.push(z);
            }
        }
    };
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
            Some(prev) => plan_throw_warm(&s, settings, prev).map_err(wrap)?,
            None => plan_throw(&s, settings).map_err(wrap)?,
        };
        cont.push(p);
    }
    let Some(first) = cont.first() else {
        return Err(PlanError::InvalidInput {
            field: "spline".into(),
            reason: "no throw fits on the wound".into(),
        });
    };
    let r_opt = first.needle.radius;
    let tl = cont.iter().map(|p| p.trajectory_length).fold(0.0, f64::max);
    let required = tl + 2.0 * wound.grip_length;
    // 2. one catalogue needle for all throws
    let mut tried = Vec::new();
    let mut last_err = None;
    for n in catalogue_candidates(&catalogue, r_opt, required)
        .into_iter()
        .take(4)
    {
        let mut throws: Vec<ThrowPlan> = Vec::with_capacity(specs.len());
        let mut failed = None;
        for (j, spec) in specs.iter().enumerate() {
            let mut s = spec.clone();
            s.needle = NeedleModel::Fixed(n);
            obstacle(throws.last(), &mut s);
            match plan_throw_warm(&s, settings, &cont[j]) {
                Ok(p) => throws.push(p),
                Err(e) => {
                    failed = Some(PlanError::ThrowFailed {
                        throw: j,
                        source: Box::new(e),
                    });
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
        if let Some(e) = failed {
            last_err = Some(e);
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
            wound_length: spline.length(),
            pitch: wound.pitch,
        });
    }
    Err(last_err.unwrap_or(PlanError::NoPlan {
        status: PlanStatus::Infeasible,
        violations: crate::problem::Violations {
            needle_length: required,
            ..Default::default()
        },
    }))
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
