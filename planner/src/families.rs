//! The random wound families of the `random_throws` benchmark and the tests: seeded random
//! single-throw wounds of a given shape. The caller draws the uniform numbers (the library has
//! no random number generator), so a family member is a pure function of them.
//!
//! Common to every family: bite (entry–exit distance) 8–16 mm, wound width 10–25 % of the bite,
//! depth 12–30 % of the bite (the `Deep` family: 30–80 %), safety margin 0.3 mm, grip 2 mm,
//! the entry tangent tilted up to 0.15 rad off the surface normal and the entry shifted up to
//! ±0.3 mm across the wound; the tissue surface is given as a plane (the path stays below it).
//! The throw sits across the wound at a point of the spline, its needle plane across the wound.

use nalgebra::{Point3, UnitQuaternion, Vector3};

use crate::scene::SurfaceSpec;
use crate::wound::{PoseSpec, WoundSpec};

/// A family of random wounds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Family {
    /// The session-2 family: a 12 mm, 3-point spline bent sideways by up to ±30 % of its length,
    /// the throw at its middle.
    Baseline,
    /// A straight 30 mm wound, the throw anywhere along its middle 20 mm.
    Straight,
    /// A circular-arc wound of radius 25–80 mm (30 mm of arc), the throw along its middle.
    Curved,
    /// An S-shaped wound: two arcs of radius 25–60 mm (15 mm each) bending opposite ways, the
    /// throw within 7 mm of the inflection.
    SShaped,
    /// A straight wound on a surface tilted 0–30° about a random horizontal axis.
    Tilted,
    /// A straight wound 30–80 % of the bite deep.
    Deep,
}

impl Family {
    /// Every family, in report order.
    pub const ALL: [Family; 6] = [
        Family::Baseline,
        Family::Straight,
        Family::Curved,
        Family::SShaped,
        Family::Tilted,
        Family::Deep,
    ];

    /// The family's name (as in BENCHMARKS.md and the example's `--family`).
    pub fn name(&self) -> &'static str {
        match self {
            Family::Baseline => "baseline",
            Family::Straight => "straight",
            Family::Curved => "curved",
            Family::SShaped => "s-shaped",
            Family::Tilted => "tilted",
            Family::Deep => "deep",
        }
    }

    /// The family of `name`.
    pub fn from_name(name: &str) -> Option<Family> {
        Family::ALL.into_iter().find(|f| f.name() == name)
    }

    /// How many uniform numbers in `[0, 1)` [`Family::wound`] reads.
    pub const DRAWS: usize = 10;

    /// The wound of this family for the uniform numbers `u` (each in `[0, 1)`).
    pub fn wound(&self, u: &[f64; Family::DRAWS]) -> WoundSpec {
        let lerp = |i: usize, a: f64, b: f64| a + (b - a) * u[i];
        let bite = lerp(0, 0.008, 0.016);
        let width = bite * lerp(1, 0.1, 0.25);
        let depth = match self {
            Family::Deep => bite * lerp(2, 0.3, 0.8),
            _ => bite * lerp(2, 0.12, 0.3),
        };
        // the wound spline in a level frame (x across, y along, z up), and the throw's point
        let (spline, s_throw): (Vec<Point3<f64>>, f64) = match self {
            Family::Baseline => {
                let len = 0.012;
                let bend = len * lerp(5, -0.3, 0.3);
                (
                    vec![
                        Point3::new(0.0, -0.5 * len, 0.0),
                        Point3::new(bend, 0.0, 0.0),
                        Point3::new(0.0, 0.5 * len, 0.0),
                    ],
                    f64::NAN,
                )
            }
            Family::Straight | Family::Tilted | Family::Deep => (
                vec![Point3::new(0.0, -0.015, 0.0), Point3::new(0.0, 0.015, 0.0)],
                lerp(5, 0.005, 0.025),
            ),
            Family::Curved => {
                let r = lerp(5, 0.025, 0.08);
                let sign = if u[6] < 0.5 { -1.0 } else { 1.0 };
                let pts = (0..=8)
                    .map(|k| arc_point(r * sign, -0.015 + 0.030 * k as f64 / 8.0))
                    .collect();
                (pts, lerp(7, 0.008, 0.022))
            }
            Family::SShaped => {
                let r = lerp(5, 0.025, 0.06);
                let sign = if u[6] < 0.5 { -1.0 } else { 1.0 };
                // the first arc ends at the origin along +y; the second starts there and
                // bends the other way (the inflection)
                let first = (0..=4).map(|k| arc_point(r * sign, -0.015 + 0.015 * k as f64 / 4.0));
                let second = (1..=4).map(|k| arc_point(-r * sign, 0.015 * k as f64 / 4.0));
                let pts: Vec<Point3<f64>> = first.chain(second).collect();
                (pts, lerp(7, 0.008, 0.022))
            }
        };
        let level = crate::wound::WoundSpline::new(
            &spline.iter().map(|p| [p.x, p.y, p.z]).collect::<Vec<_>>(),
        );
        let (p, t) = match (&level, s_throw.is_nan()) {
            (Ok(s), false) => (s.point_at(s_throw), s.tangent_at(s_throw)),
            (Ok(s), true) => {
                // the baseline's throw at y = 0, across the bent middle
                let m = s.project(&Point3::origin());
                (s.point_at(m), Vector3::y())
            }
            (Err(_), _) => (Point3::origin(), Vector3::y()),
        };
        // the tilted family's surface: the level frame turned about a horizontal axis
        let tilt = match self {
            Family::Tilted => {
                let psi = lerp(8, 0.0, std::f64::consts::TAU);
                let alpha = lerp(9, 0.0, 30f64.to_radians());
                UnitQuaternion::from_axis_angle(
                    &nalgebra::Unit::new_normalize(Vector3::new(psi.cos(), psi.sin(), 0.0)),
                    alpha,
                )
            }
            _ => UnitQuaternion::identity(),
        };
        let n = tilt * Vector3::z();
        let t = tilt * t;
        let p = tilt * p;
        let across = t.cross(&n);
        // entry pose perturbation: tangent tilted up to 0.15 rad, position ±0.3 mm across
        let wobble = UnitQuaternion::from_scaled_axis(
            tilt * Vector3::new(lerp(3, -0.15, 0.15), lerp(4, -0.15, 0.15), 0.0),
        );
        let shift = 3e-4 * (2.0 * u[1] - 1.0) * (2.0 * u[4] - 1.0);
        let entry = PoseSpec {
            position: (p - across * (0.5 * bite - shift)).coords.into(),
            tangent: (wobble * -n).into(),
            plane_normal: (wobble * -t).into(),
        };
        let exit = PoseSpec {
            position: (p + across * 0.5 * bite).coords.into(),
            tangent: n.into(),
            plane_normal: (-t).into(),
        };
        let spline = spline
            .iter()
            .map(|q| (tilt * q.coords).into())
            .collect::<Vec<[f64; 3]>>();
        let mut w = WoundSpec::new(spline, depth, width, 0.012, entry, exit);
        w.surface_normal = n.into();
        w.surface = Some(SurfaceSpec::Plane {
            point: [0.0; 3],
            normal: n.into(),
        });
        w.grip_length = 0.002;
        w.safety_margin = 0.0003;
        w.previous_throw_obstacle = false;
        w
    }
}

/// The point at arc length `s` of a circle of signed radius `r` through the origin, tangent
/// to `+y` there (centre at `(r, 0)`; `r > 0` bends towards `+x`).
fn arc_point(r: f64, s: f64) -> Point3<f64> {
    let a = s / r;
    Point3::new(r * (1.0 - a.cos()), r * a.sin(), 0.0)
}
