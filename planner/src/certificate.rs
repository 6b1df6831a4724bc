//! Proven refusals: geometric facts that rule out every plan, checked before any solve.
//!
//! The planner refuses a throw without solving only when one of these holds; otherwise a
//! throw it cannot plan is reported as "not converged" with what was tried
//! ([`crate::PlanError::NotConverged`]). Each certificate rests on one bound: the tip path of
//! a plan is a continuous curve from the entry to the exit of length at most
//! `U = L − 2 l_g` (needle length minus the two grips, eq. 4.4), so every point `p` of it
//! lies in the ellipsoid `|p − A| + |p − B| ≤ U` with foci at the entry `A` and exit `B`
//! (widened by the entry/exit tolerance boxes).
//!
//! * **Bite too wide**: `|B − A| > U` for the longest catalogue needle (with `γ = 0` the path
//!   is an arc of the needle's circle, so `|B − A| ≤ 2r·sin(min(U/2r, π/2))`).
//! * **Too deep**: the wound bottom (depth + margin below the surface, which the chord lies in)
//!   is farther from the chord than the ellipsoid's semi-minor axis
//!   `b = sqrt((U/2)² − (|B − A|/2)²)` reaches (with `γ = 0`: the needle arc's depth).
//! * **Obstacle covers the bite**: the path crosses the plane bisecting the chord inside the
//!   ellipsoid's cross-section there (a disc of radius `b`, cut by the tissue surface when
//!   the path must stay below it). If a polygon circumscribing that region lies inside a
//!   convex obstacle grown by the safety margin (a convex set), every crossing point is too
//!   close to the obstacle. The same holds if the obstacle covers the whole entry or exit box.

use nalgebra::{Point3, Vector3};

use crate::needle::NeedleSpec;
use crate::zones::StayOutZone;

/// Semi-minor axis of the ellipsoid `|p − A| + |p − B| ≤ usable` with `|B − A| = chord`, m
/// (`None` if no path that short joins the two points).
pub fn reach_radius(chord: f64, usable: f64) -> Option<f64> {
    (usable > chord).then(|| ((0.5 * usable).powi(2) - (0.5 * chord).powi(2)).sqrt())
}

/// Largest entry–exit distance a natural arc (`γ = 0`) of `needle` can join with `grip` held
/// at each end, m.
pub fn natural_arc_span(needle: &NeedleSpec, grip: f64) -> f64 {
    let usable = needle.length() - 2.0 * grip;
    if usable <= 0.0 {
        return 0.0;
    }
    let r = needle.radius;
    2.0 * r * (usable / (2.0 * r)).min(std::f64::consts::FRAC_PI_2).sin()
}

/// Deepest a natural arc (`γ = 0`) of `needle`, with `grip` held at each end, reaches below
/// the line through its end points when they are between `chord_lo` and `chord_hi` apart, m
/// (0 if no such arc exists). The arc subtends `θ = 2 asin(c / 2r)` (minor) or `2π − θ`
/// (major) and reaches `r (1 − cos(θ / 2))` from its chord; its length `rθ` is at most the
/// needle's length minus the grips.
pub fn natural_arc_depth(needle: &NeedleSpec, chord_lo: f64, chord_hi: f64, grip: f64) -> f64 {
    let r = needle.radius;
    let usable = needle.length() - 2.0 * grip;
    if usable <= 0.0 || chord_lo > 2.0 * r {
        return 0.0;
    }
    let theta = |c: f64| 2.0 * (c.max(0.0) / (2.0 * r)).min(1.0).asin();
    let (t_lo, t_hi) = (theta(chord_lo), theta(chord_hi));
    let t_max = usable / r;
    let depth = |t: f64| r * (1.0 - (0.5 * t).cos());
    let mut best: f64 = 0.0;
    // minor arcs: θ in [t_lo, t_hi], deeper with θ
    if t_lo <= t_max {
        best = best.max(depth(t_hi.min(t_max)));
    }
    // major arcs: θ in [2π − t_hi, 2π − t_lo]
    let (m_lo, m_hi) = (std::f64::consts::TAU - t_hi, std::f64::consts::TAU - t_lo);
    if m_lo <= t_max {
        best = best.max(depth(m_hi.min(t_max)));
    }
    best
}

/// Where the path must cross: the bisector plane's polygon that circumscribes the reachable
/// disc (cut by the surface constraint `normal · (p − point) ≤ slack` if given), as world
/// points. Empty if no crossing point satisfies the cut.
fn crossing_polygon(
    a: &Point3<f64>,
    b: &Point3<f64>,
    radius: f64,
    below: Option<(Point3<f64>, Vector3<f64>, f64)>,
) -> Vec<Point3<f64>> {
    let c = b - a;
    let Some(chat) = c.try_normalize(1e-15) else {
        return Vec::new();
    };
    let mid = a + c * 0.5;
    // in-plane axes: e2 along the surface normal's in-plane part (if any)
    let seed = below.map_or_else(Vector3::z, |(_, n, _)| n);
    let e2 = (seed - chat * chat.dot(&seed))
        .try_normalize(1e-9)
        .or_else(|| {
            let s = if chat.x.abs() < 0.9 {
                Vector3::x()
            } else {
                Vector3::y()
            };
            (s - chat * chat.dot(&s)).try_normalize(1e-9)
        })
        .unwrap_or_else(Vector3::z);
    let e1 = e2.cross(&chat);
    // circumscribed 16-gon of the disc
    let n = 16;
    let rr = radius / (std::f64::consts::PI / n as f64).cos();
    let mut poly: Vec<(f64, f64)> = (0..n)
        .map(|k| {
            let t = std::f64::consts::TAU * (k as f64 + 0.5) / n as f64;
            (rr * t.cos(), rr * t.sin())
        })
        .collect();
    if let Some((p0, nrm, slack)) = below {
        // n·(mid + u e1 + v e2 − p0) ≤ slack  ⇔  v (n·e2) ≤ slack − n·(mid − p0)  (n·e1 = 0)
        let ne2 = nrm.dot(&e2);
        let rhs = slack - nrm.dot(&(mid - p0));
        if ne2.abs() > 1e-9 {
            let vmax = rhs / ne2;
            // keep v <= vmax if ne2 > 0, v >= vmax otherwise: clip against the half-plane
            let keep = |p: &(f64, f64)| {
                if ne2 > 0.0 {
                    p.1 <= vmax
                } else {
                    p.1 >= vmax
                }
            };
            let mut out = Vec::new();
            for i in 0..poly.len() {
                let (p, q) = (poly[i], poly[(i + 1) % poly.len()]);
                let (kp, kq) = (keep(&p), keep(&q));
                if kp {
                    out.push(p);
                }
                if kp != kq {
                    let f = (vmax - p.1) / (q.1 - p.1);
                    out.push((p.0 + f * (q.0 - p.0), vmax));
                }
            }
            poly = out;
        } else if rhs < 0.0 {
            poly.clear();
        }
    }
    poly.into_iter()
        .map(|(u, v)| mid + e1 * u + e2 * v)
        .collect()
}

/// Whether the convex zone `zone`, grown by `margin`, covers every way from `a` to `b` of
/// length at most `usable` (entry/exit known to `tol` per axis; `below` the tissue surface as
/// `(point, outward normal, slack)` when the path must stay below it). `None` if not proven;
/// otherwise what it covers.
pub fn obstacle_covers_bite(
    zone: &StayOutZone,
    margin: f64,
    a: &Point3<f64>,
    b: &Point3<f64>,
    tol: f64,
    usable: f64,
    below: Option<(Point3<f64>, Vector3<f64>, f64)>,
) -> Option<String> {
    if !zone.is_convex() {
        return None;
    }
    let box_r = 3f64.sqrt() * tol;
    for (name, p) in [("entry", a), ("exit", b)] {
        let sd = zone.point_distance(p).distance;
        if sd + box_r < margin {
            return Some(format!(
                "the obstacle is {sd:.3e} m from the {name} point, inside the safety margin \
                 {margin} m for every point of the entry/exit tolerance box"
            ));
        }
    }
    let chord = (b - a).norm();
    let radius = reach_radius(chord, usable + 2.0 * box_r)?;
    let poly = crossing_polygon(a, b, radius, below);
    if poly.len() < 3 {
        return None;
    }
    let covered = poly
        .iter()
        .all(|p| zone.point_distance(p).distance < margin - 1e-12);
    covered.then(|| {
        format!(
            "every path from entry to exit short enough for the longest catalogue needle \
             ({usable:.4} m after the grips) crosses the plane bisecting the bite within \
             {radius:.4} m of its midpoint, and the obstacle grown by the safety margin \
             covers all of that crossing region"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_wall_across_the_bite_is_a_proof_a_short_one_is_not() {
        let a = Point3::new(-0.005, 0.0, 0.0);
        let b = Point3::new(0.005, 0.0, 0.0);
        let below = Some((Point3::origin(), Vector3::z(), 1e-4));
        // a wall 2 mm thick across the bite, from 1 mm above the surface to 20 mm deep; the
        // reachable half-disc (usable 25 mm) has radius ~11.6 mm
        let wall = |half_width: f64| {
            StayOutZone::aabb(
                Point3::new(-0.001, -half_width, -0.02),
                Point3::new(0.001, half_width, 0.001),
            )
            .unwrap()
        };
        assert!(obstacle_covers_bite(&wall(0.02), 5e-4, &a, &b, 1e-4, 0.025, below).is_some());
        // without the surface the path could pass over the wall: not proven
        assert!(obstacle_covers_bite(&wall(0.02), 5e-4, &a, &b, 1e-4, 0.025, None).is_none());
        // a narrower wall can be passed round
        assert!(obstacle_covers_bite(&wall(0.008), 5e-4, &a, &b, 1e-4, 0.025, below).is_none());
        // a sphere around the entry point
        let on_entry = StayOutZone::sphere(a, 0.001).unwrap();
        let why = obstacle_covers_bite(&on_entry, 5e-4, &a, &b, 1e-4, 0.025, None).unwrap();
        assert!(why.contains("entry"), "{why}");
    }

    #[test]
    fn natural_arc_span_is_the_arc_chord() {
        let n = NeedleSpec {
            radius: 0.01,
            arc_fraction: 0.5,
        };
        // a semicircle with no grip spans its diameter
        assert!((natural_arc_span(&n, 0.0) - 0.02).abs() < 1e-12);
        assert!(natural_arc_span(&n, 0.002) < 0.02);
        assert_eq!(reach_radius(0.01, 0.009), None);
        // the report needle (39 mm, 3/8) across 20 mm: the minor arc, r - sqrt(r² - 100 mm²)
        let n = NeedleSpec::from_length(0.039, 0.375);
        let d = natural_arc_depth(&n, 0.02, 0.02, 0.003);
        let r = n.radius;
        assert!((d - (r - (r * r - 1e-4).sqrt())).abs() < 1e-12, "{d}");
        // a longer chord (tolerances) reaches deeper; too short a needle reaches nothing
        assert!(natural_arc_depth(&n, 0.0198, 0.0202, 0.003) > d);
        assert_eq!(natural_arc_depth(&n, 0.04, 0.04, 0.003), 0.0);
        assert!((reach_radius(0.006, 0.010).unwrap() - 0.004).abs() < 1e-12);
    }
}
