//! Plans as JSON (serde) and as SVG side views.

use std::fmt::Write as _;

use nalgebra::{Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::needle::NeedleSpec;
use crate::problem::{PlanStatus, SolveStats, ThrowPlan};
use crate::wound::MultiThrowPlan;
use crate::zones::StayOutZone;

/// A pose in JSON: position (m) and unit quaternion `[w, x, y, z]`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PoseJson {
    /// Position, m.
    pub position: [f64; 3],
    /// Orientation as a unit quaternion `[w, x, y, z]`.
    pub quaternion: [f64; 4],
}

impl PoseJson {
    fn of(x: &nalgebra::Isometry3<f64>) -> Self {
        let q = x.rotation.quaternion();
        Self {
            position: x.translation.vector.into(),
            quaternion: [q.w, q.i, q.j, q.k],
        }
    }
}

/// One throw's plan in JSON.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ThrowPlanJson {
    /// Throw index along the wound.
    pub index: usize,
    /// Tip poses `X_0..X_T`.
    pub poses: Vec<PoseJson>,
    /// Step length Δ, m.
    pub step_length: f64,
    /// Needle curvature κ, 1/m.
    pub curvature: f64,
    /// Curvature deviations γ̄_t (about y, about z), 1/m.
    pub deviations: Vec<[f64; 2]>,
    /// Bounds γ_t, 1/m.
    pub gamma_bounds: Vec<f64>,
    /// Trajectory length TL, m.
    pub trajectory_length: f64,
    /// Swept needle volume measure SNV, rad·m.
    pub swept_volume: f64,
    /// Solver status.
    pub status: PlanStatus,
    /// Solver statistics.
    pub stats: SolveStats,
}

impl ThrowPlanJson {
    /// The JSON form of `plan`.
    pub fn of(index: usize, plan: &ThrowPlan) -> Self {
        Self {
            index,
            poses: plan.poses.iter().map(PoseJson::of).collect(),
            step_length: plan.step_length,
            curvature: plan.curvature,
            deviations: plan.deviations.clone(),
            gamma_bounds: plan.gamma_bounds.clone(),
            trajectory_length: plan.trajectory_length,
            swept_volume: plan.swept_volume,
            status: plan.status,
            stats: plan.stats.clone(),
        }
    }
}

/// A multi-throw plan in JSON (the CLI's output).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct MultiThrowPlanJson {
    /// The needle used.
    pub needle: NeedleSpec,
    /// Needle length, m.
    pub needle_length: f64,
    /// Why this needle.
    pub needle_reason: Option<String>,
    /// Wound length, m.
    pub wound_length: f64,
    /// Suture pitch, m.
    pub pitch: f64,
    /// Thread used per throw (helical-loop estimate), m.
    pub thread_per_throw: f64,
    /// The throws.
    pub throws: Vec<ThrowPlanJson>,
    /// What the planner changed from the wound's description to find the plan.
    #[serde(default)]
    pub notes: Vec<String>,
}

impl MultiThrowPlanJson {
    /// The JSON form of `plan`.
    pub fn of(plan: &MultiThrowPlan) -> Self {
        Self {
            needle: plan.needle,
            needle_length: plan.needle.length(),
            needle_reason: plan
                .throws
                .first()
                .and_then(|t| t.needle_choice.as_ref())
                .map(|c| c.reason.clone()),
            wound_length: plan.wound_length,
            pitch: plan.pitch,
            thread_per_throw: plan.thread_per_throw(),
            throws: plan
                .throws
                .iter()
                .enumerate()
                .map(|(i, t)| ThrowPlanJson::of(i, t))
                .collect(),
            notes: plan.notes.clone(),
        }
    }
}

/// A path to draw: label, SVG colour and points (world frame, m).
#[derive(Debug, Clone)]
pub struct SvgPath {
    /// Legend text.
    pub label: String,
    /// SVG colour.
    pub colour: String,
    /// Points, m.
    pub points: Vec<Point3<f64>>,
}

impl SvgPath {
    /// The densely sampled tip path of a plan.
    pub fn of_plan(label: &str, colour: &str, plan: &ThrowPlan) -> Self {
        let n = plan.steps() * 8;
        let points = (0..=n)
            .map(|i| {
                let s = plan.trajectory_length * i as f64 / n.max(1) as f64;
                Point3::from(plan.pose_at(s).translation.vector)
            })
            .collect();
        Self {
            label: label.into(),
            colour: colour.into(),
            points,
        }
    }
}

fn hull2(mut pts: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    pts.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut lower: Vec<(f64, f64)> = Vec::new();
    for &p in &pts {
        while lower.len() >= 2 && cross(lower[lower.len() - 2], lower[lower.len() - 1], p) <= 0.0 {
            lower.pop();
        }
        lower.push(p);
    }
    let mut upper: Vec<(f64, f64)> = Vec::new();
    for &p in pts.iter().rev() {
        while upper.len() >= 2 && cross(upper[upper.len() - 2], upper[upper.len() - 1], p) <= 0.0 {
            upper.pop();
        }
        upper.push(p);
    }
    lower.pop();
    upper.pop();
    lower.extend(upper);
    lower
}

/// An SVG side view: world points are projected onto the plane through `origin` spanned by
/// `horizontal` (drawn left to right) and `up` (drawn upwards); the tissue surface is the
/// horizontal line through `origin`. Zones are drawn as the hulls of their projected vertices.
pub fn side_view_svg(
    title: &str,
    origin: &Point3<f64>,
    horizontal: &Vector3<f64>,
    up: &Vector3<f64>,
    paths: &[SvgPath],
    zones: &[StayOutZone],
) -> String {
    let h = horizontal.normalize();
    let u = (up - h * h.dot(up)).normalize();
    let proj = |p: &Point3<f64>| ((p - origin).dot(&h), (p - origin).dot(&u));
    let mut xs: Vec<f64> = Vec::new();
    let mut ys: Vec<f64> = vec![0.0];
    for p in paths.iter().flat_map(|p| p.points.iter()) {
        let (x, y) = proj(p);
        xs.push(x);
        ys.push(y);
    }
    let (mut x0, mut x1) = xs
        .iter()
        .fold((0.0f64, 0.0f64), |a, &x| (a.0.min(x), a.1.max(x)));
    let (mut y0, mut y1) = ys
        .iter()
        .fold((0.0f64, 0.0f64), |a, &y| (a.0.min(y), a.1.max(y)));
    let pad = 0.15 * (x1 - x0).max(y1 - y0).max(1e-3);
    x0 -= pad;
    x1 += pad;
    y0 -= pad;
    y1 += pad;
    let (w_px, h_px) = (800.0, 800.0 * (y1 - y0) / (x1 - x0));
    let sx = |x: f64| (x - x0) / (x1 - x0) * w_px;
    let sy = |y: f64| (y1 - y) / (y1 - y0) * h_px;
    let mut s = String::new();
    let _ = writeln!(
        s,
        r#"<svg xmlns="http://www.w3.org/2000/svg" width="{w_px:.0}" height="{:.0}" viewBox="0 0 {w_px:.0} {:.0}">"#,
        h_px + 30.0,
        h_px + 30.0
    );
    let _ = writeln!(s, r#"<rect width="100%" height="100%" fill="white"/>"#);
    // tissue below the surface
    let _ = writeln!(
        s,
        r##"<rect x="0" y="{:.1}" width="{w_px:.0}" height="{:.1}" fill="#f6e3d8"/>"##,
        sy(0.0),
        (h_px - sy(0.0)).max(0.0)
    );
    for z in zones {
        let pts: Vec<(f64, f64)> = z.vertices().iter().map(proj).collect();
        let hull = hull2(pts);
        let d: Vec<String> = hull
            .iter()
            .map(|&(x, y)| format!("{:.1},{:.1}", sx(x), sy(y.clamp(y0, y1))))
            .collect();
        let _ = writeln!(
            s,
            r##"<polygon points="{}" fill="#9a9a9a" fill-opacity="0.5" stroke="#555"/>"##,
            d.join(" ")
        );
    }
    let _ = writeln!(
        s,
        r##"<line x1="0" y1="{0:.1}" x2="{w_px:.0}" y2="{0:.1}" stroke="#a0522d" stroke-width="2"/>"##,
        sy(0.0)
    );
    for (i, p) in paths.iter().enumerate() {
        let d: Vec<String> = p
            .points
            .iter()
            .map(|q| {
                let (x, y) = proj(q);
                format!("{:.1},{:.1}", sx(x), sy(y))
            })
            .collect();
        let _ = writeln!(
            s,
            r#"<polyline points="{}" fill="none" stroke="{}" stroke-width="2.5"/>"#,
            d.join(" "),
            p.colour
        );
        let _ = writeln!(
            s,
            r#"<text x="10" y="{:.0}" font-family="sans-serif" font-size="14" fill="{}">{}</text>"#,
            20.0 + 18.0 * i as f64,
            p.colour,
            p.label
        );
    }
    let _ = writeln!(
        s,
        r#"<text x="10" y="{:.0}" font-family="sans-serif" font-size="14">{} (scale: {:.1} mm across)</text>"#,
        h_px + 22.0,
        title,
        (x1 - x0) * 1e3
    );
    s.push_str("</svg>\n");
    s
}

/// Side views of every throw of a multi-throw plan, in its first throw's plane.
pub fn wound_svg(plan: &MultiThrowPlan) -> String {
    let colours = [
        "#1f77b4", "#d62728", "#2ca02c", "#9467bd", "#ff7f0e", "#8c564b",
    ];
    let Some(first) = plan.throws.first() else {
        return String::from("<svg xmlns=\"http://www.w3.org/2000/svg\"/>\n");
    };
    let e = &first.spec.entry;
    let x = &first.spec.exit;
    let origin = Point3::from(e.translation.vector);
    let chord = x.translation.vector - e.translation.vector;
    let normal = e.rotation * Vector3::z();
    let up = chord.cross(&normal);
    let up = if up.dot(&-(e.rotation * Vector3::x())) < 0.0 {
        -up
    } else {
        up
    };
    let paths: Vec<SvgPath> = plan
        .throws
        .iter()
        .enumerate()
        .map(|(i, t)| {
            let mut p = SvgPath::of_plan(
                &format!("throw {i}: TL {:.2} mm", t.trajectory_length * 1e3),
                colours[i % colours.len()],
                t,
            );
            // draw every throw in the first throw's plane: remove the along-wound offset
            let off = t.spec.entry.translation.vector - e.translation.vector;
            for q in &mut p.points {
                *q -= off;
            }
            p
        })
        .collect();
    side_view_svg(
        &format!(
            "{} throws, needle {:.0} mm {} circle",
            plan.throws.len(),
            plan.needle.length() * 1e3,
            crate::plan::fraction_name(plan.needle.arc_fraction)
        ),
        &origin,
        &chord,
        &up,
        &paths,
        &first.spec.zones,
    )
}
