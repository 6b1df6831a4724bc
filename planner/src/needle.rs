//! Needle geometry and the needle catalogue.
//!
//! A suture needle is a circular arc of radius `r` subtending `2π·f` (f: arc fraction, 3/8 for a
//! 3/8-circle needle), so its length is `2π f r` and its curvature `κ = 1/r`. The planner either
//! optimises κ continuously or picks a needle from a [`NeedleCatalogue`] (lengths in 1 mm steps,
//! 1/4, 3/8 and 1/2 circle) and re-plans with its curvature fixed.
//!
//! Frame convention (shared with `mts-hal::needle`): in the tip frame, `x` is the forward
//! tangent, `y` points to the centre of curvature, `z` is the needle-plane normal.

use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};

use crate::error::{positive, PlanError};

/// A rigid circular needle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct NeedleSpec {
    /// Radius of the arc's centre line, m.
    pub radius: f64,
    /// Fraction of a full circle the needle subtends (3/8 circle → 0.375).
    pub arc_fraction: f64,
}

impl NeedleSpec {
    /// A needle from its arc length (m) and circle fraction.
    pub fn from_length(length: f64, arc_fraction: f64) -> Self {
        Self {
            radius: length / (std::f64::consts::TAU * arc_fraction),
            arc_fraction,
        }
    }

    /// Arc length of the needle, m.
    pub fn length(&self) -> f64 {
        std::f64::consts::TAU * self.arc_fraction * self.radius
    }

    /// Curvature 1/r, 1/m.
    pub fn curvature(&self) -> f64 {
        1.0 / self.radius
    }

    /// Angle the arc subtends, rad.
    pub fn arc_angle(&self) -> f64 {
        std::f64::consts::TAU * self.arc_fraction
    }

    /// Points of the needle body (tip first, suture end last) when its tip is at `tip_pose`
    /// (world frame, m). `n ≥ 2` points evenly spaced along the arc.
    pub fn body_points(&self, tip_pose: &Isometry3<f64>, n: usize) -> Vec<Point3<f64>> {
        let n = n.max(2);
        let r = self.radius;
        (0..n)
            .map(|i| {
                // arc parameter measured backwards from the tip, about the centre at +y·r
                let s = self.arc_angle() * i as f64 / (n - 1) as f64;
                let local = Point3::new(-r * s.sin(), r * (1.0 - s.cos()), 0.0);
                tip_pose * local
            })
            .collect()
    }

    /// Pose of the suture end (swage), in the same frame as `tip_pose`, with the tip-frame
    /// convention (x along the forward tangent, y to the centre, z the plane normal).
    pub fn suture_end_pose(&self, tip_pose: &Isometry3<f64>) -> Isometry3<f64> {
        let a = self.arc_angle();
        // going backwards by angle a along the arc: rotate about the centre by -a about z
        let centre = Vector3::new(0.0, self.radius, 0.0);
        let rot = nalgebra::UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -a);
        let to_end =
            nalgebra::Translation3::from(centre) * rot * nalgebra::Translation3::from(-centre);
        tip_pose * to_end
    }
}

/// The fractions of a circle needles are made in.
pub const CATALOGUE_FRACTIONS: [f64; 3] = [0.25, 0.375, 0.5];

/// Needles on the shelf: every length from `min_length` to `max_length` in `length_step`
/// steps, in each circle fraction of `fractions`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct NeedleCatalogue {
    /// Shortest needle, m.
    pub min_length: f64,
    /// Longest needle, m.
    pub max_length: f64,
    /// Length increment, m (1 mm in practice).
    pub length_step: f64,
    /// Circle fractions available.
    pub fractions: Vec<f64>,
}

impl Default for NeedleCatalogue {
    /// 10–80 mm in 1 mm steps; 1/4, 3/8 and 1/2 circle.
    fn default() -> Self {
        Self {
            min_length: 0.010,
            max_length: 0.080,
            length_step: 0.001,
            fractions: CATALOGUE_FRACTIONS.to_vec(),
        }
    }
}

impl NeedleCatalogue {
    /// Every needle of the catalogue (empty if the fields are not finite and positive).
    pub fn needles(&self) -> Vec<NeedleSpec> {
        let mut out = Vec::new();
        if !(self.min_length > 0.0 && self.max_length >= self.min_length && self.length_step > 0.0)
        {
            return out;
        }
        let n = ((self.max_length - self.min_length) / self.length_step + 1e-9).floor() as usize;
        for &f in &self.fractions {
            if !(f > 0.0 && f <= 1.0) {
                continue;
            }
            for i in 0..=n {
                out.push(NeedleSpec::from_length(
                    self.min_length + i as f64 * self.length_step,
                    f,
                ));
            }
        }
        out
    }

    /// Checks the catalogue's fields (finite, positive, `min_length <= max_length`, fractions
    /// in `(0, 1]`, at most 10 000 needles), naming the first bad one under `field`.
    ///
    /// # Errors
    /// [`PlanError::InvalidInput`].
    pub fn validate(&self, field: &str) -> Result<(), PlanError> {
        positive(&format!("{field}.min_length"), self.min_length)?;
        positive(&format!("{field}.max_length"), self.max_length)?;
        positive(&format!("{field}.length_step"), self.length_step)?;
        let bad = |f: String, reason: String| Err(PlanError::InvalidInput { field: f, reason });
        if self.max_length < self.min_length {
            return bad(
                format!("{field}.max_length"),
                format!(
                    "{} m is below min_length {} m",
                    self.max_length, self.min_length
                ),
            );
        }
        let per = (self.max_length - self.min_length) / self.length_step + 1.0;
        if self.fractions.is_empty() {
            return bad(format!("{field}.fractions"), "no circle fraction".into());
        }
        for (i, f) in self.fractions.iter().enumerate() {
            if !(f.is_finite() && *f > 0.0 && *f <= 1.0) {
                return bad(
                    format!("{field}.fractions[{i}]"),
                    format!("{f} is not in (0, 1]"),
                );
            }
        }
        if per * self.fractions.len() as f64 > 10_000.0 {
            return bad(
                format!("{field}.length_step"),
                format!(
                    "{} m makes {:.0} needles (at most 10000)",
                    self.length_step,
                    per * self.fractions.len() as f64
                ),
            );
        }
        Ok(())
    }

    /// Smallest and largest radius in the catalogue, m (`None` if it is empty).
    pub fn radius_range(&self) -> Option<(f64, f64)> {
        let needles = self.needles();
        let lo = needles
            .iter()
            .map(|n| n.radius)
            .fold(f64::INFINITY, f64::min);
        let hi = needles.iter().map(|n| n.radius).fold(0.0, f64::max);
        (lo.is_finite() && hi > 0.0).then_some((lo, hi))
    }
}

/// Deepest point below the chord (m) a constant-curvature arc of `needle` reaches when it
/// joins two points `chord` metres apart and at most `needle.length() - 2 grip` of it is
/// inserted. `None` if the needle cannot span the chord at all.
pub fn reachable_depth(needle: &NeedleSpec, chord: f64, grip: f64) -> Option<f64> {
    let r = needle.radius;
    let usable = needle.length() - 2.0 * grip;
    if chord > 2.0 * r || usable <= 0.0 {
        return None;
    }
    let half = (chord / (2.0 * r)).clamp(0.0, 1.0).asin();
    let minor_len = 2.0 * r * half;
    let h = (r * r - chord * chord / 4.0).max(0.0).sqrt();
    if minor_len > usable {
        return None;
    }
    // the major arc (deeper than a semicircle) if the needle is long enough
    let major_len = 2.0 * r * (std::f64::consts::PI - half);
    if major_len <= usable {
        Some(r + h)
    } else {
        // The arc through both points is fixed by r: either the minor or the major arc.
        Some(r - h)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_needle_radius() {
        let n = NeedleSpec::from_length(0.039, 0.375);
        assert!((n.radius - 0.016552).abs() < 1e-5);
        assert!((n.length() - 0.039).abs() < 1e-15);
    }

    #[test]
    fn body_points_lie_on_the_circle() {
        let n = NeedleSpec::from_length(0.039, 0.375);
        let pose = Isometry3::translation(0.01, 0.0, 0.0);
        let pts = n.body_points(&pose, 9);
        let centre = pose * Point3::new(0.0, n.radius, 0.0);
        for p in &pts {
            assert!(((p - centre).norm() - n.radius).abs() < 1e-12);
        }
        assert!((pts[0] - Point3::new(0.01, 0.0, 0.0)).norm() < 1e-15);
        let end = n.suture_end_pose(&pose);
        assert!((end.translation.vector - pts[8].coords).norm() < 1e-12);
    }

    #[test]
    fn catalogue_has_one_mm_steps() {
        let c = NeedleCatalogue::default();
        let needles = c.needles();
        assert_eq!(needles.len(), 3 * 71);
        assert!((needles[1].length() - needles[0].length() - 0.001).abs() < 1e-12);
    }

    #[test]
    fn reach_of_a_semicircle_needle() {
        let n = NeedleSpec {
            radius: 0.01,
            arc_fraction: 0.5,
        };
        // chord = diameter: the arc is the semicircle, depth r
        let d = reachable_depth(&n, 0.02, 0.0).unwrap();
        assert!((d - 0.01).abs() < 1e-9);
        assert!(reachable_depth(&n, 0.03, 0.0).is_none());
    }
}
