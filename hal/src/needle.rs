//! The suture needle as plain data, and the needle frame convention every crate shares.
//!
//! A surgical needle is a circular arc of wire. **Needle frame `N`**: origin at the centre of
//! curvature; `z` is the normal of the needle's plane; the arc starts at the suture end `N_S` on
//! the `+x` axis (`s = 0`) and runs counter-clockwise about `z` to the tip `N_T` at
//! `s = arc_angle`. A point at arc parameter `s` (rad) is `r (cos s, sin s, 0)`.
//!
//! **Point frames** ([`SutureNeedle::frame_at`]), used for the tip pose `tip_in_*` and the suture
//! end pose: origin on the arc, `x` the forward tangent (direction of travel from suture end to
//! tip, i.e. the direction the needle moves when driven tip-first), `y` towards the centre of
//! curvature, `z` the plane normal. Driving the needle forward is then a twist
//! `(v, 0, 0 | 0, 0, v/r)` in the tip frame (move along `x`, turn about `z`).

use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};
use serde::{Deserialize, Serialize};

/// A rigid circular suture needle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SutureNeedle {
    /// Radius of the arc's centre line, m.
    pub radius: f64,
    /// Wire diameter, m.
    pub wire_diameter: f64,
    /// Angle the arc subtends, rad (3/8 circle = 3π/4).
    pub arc_angle: f64,
}

impl Default for SutureNeedle {
    /// The report's needle: 39 mm long, 3/8 circle (r = 39 mm / (3π/4) = 16.55 mm), 0.9 mm wire.
    fn default() -> Self {
        Self::from_length(0.039, 3.0 / 8.0, 0.9e-3)
    }
}

impl SutureNeedle {
    /// A needle from its arc length (m), circle fraction (3/8 → 0.375) and wire diameter (m).
    pub fn from_length(length: f64, circle_fraction: f64, wire_diameter: f64) -> Self {
        let arc_angle = circle_fraction * std::f64::consts::TAU;
        Self {
            radius: length / arc_angle,
            wire_diameter,
            arc_angle,
        }
    }

    /// Arc length of the centre line, m.
    pub fn length(&self) -> f64 {
        self.radius * self.arc_angle
    }

    /// Curvature 1/r, 1/m.
    pub fn curvature(&self) -> f64 {
        1.0 / self.radius
    }

    /// Point on the centre line at arc parameter `s` (rad), in the needle frame.
    pub fn point_at(&self, s: f64) -> Point3<f64> {
        Point3::new(self.radius * s.cos(), self.radius * s.sin(), 0.0)
    }

    /// The point frame at arc parameter `s` in the needle frame (see the module docs).
    pub fn frame_at(&self, s: f64) -> Isometry3<f64> {
        let x = Vector3::new(-s.sin(), s.cos(), 0.0);
        let y = Vector3::new(-s.cos(), -s.sin(), 0.0);
        let z = Vector3::z();
        let rot = Rotation3::from_basis_unchecked(&[x, y, z]);
        Isometry3::from_parts(
            Translation3::from(self.point_at(s).coords),
            UnitQuaternion::from_rotation_matrix(&rot),
        )
    }

    /// The tip frame `N_T` in the needle frame.
    pub fn tip_in_needle(&self) -> Isometry3<f64> {
        self.frame_at(self.arc_angle)
    }

    /// The suture-end frame `N_S` in the needle frame.
    pub fn suture_end_in_needle(&self) -> Isometry3<f64> {
        self.frame_at(0.0)
    }

    /// `n` points evenly spaced along the arc (both ends included), in the needle frame.
    pub fn sample(&self, n: usize) -> Vec<Point3<f64>> {
        let d = if n > 1 {
            self.arc_angle / (n - 1) as f64
        } else {
            0.0
        };
        (0..n).map(|i| self.point_at(i as f64 * d)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn report_needle_radius() {
        let n = SutureNeedle::default();
        assert!((n.radius - 0.039 / (0.75 * std::f64::consts::PI)).abs() < 1e-12);
        assert!((n.radius - 0.016552).abs() < 1e-5);
        assert!((n.length() - 0.039).abs() < 1e-12);
    }

    #[test]
    fn frames_follow_the_convention() {
        let n = SutureNeedle::default();
        for &s in &[0.0, 0.7, n.arc_angle] {
            let f = n.frame_at(s);
            // y points to the centre: origin + r*y = centre (0,0,0)
            let centre = f * Point3::new(0.0, n.radius, 0.0);
            assert!(centre.coords.norm() < 1e-12);
            // x is the derivative of point_at
            let h = 1e-6;
            let d = (n.point_at(s + h) - n.point_at(s - h)) / (2.0 * h * n.radius);
            assert!((f.rotation * Vector3::x() - d).norm() < 1e-6);
        }
    }
}
