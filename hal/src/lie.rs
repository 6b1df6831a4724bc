//! Lie group tools for SO(3) and SE(3): hat/vee, exp/log, adjoint and Jacobians.
//!
//! The planner linearises its constraints in local coordinates of SE(3) (the Lie algebra
//! se(3)); this module provides the closed forms it needs, with series expansions near zero
//! angle and care near π.
//!
//! # Conventions
//! * A twist is a [`Vector6`] `ξ = [v; ω]`: **translation part first**, rotation part last (the
//!   report's `x = [p_x p_y p_z r_x r_y r_z]`). Units: metres for `v`, radians for `ω`.
//! * Poses are [`Isometry3<f64>`]; `exp` returns an isometry, `log` takes one.
//! * Perturbations are **right** (body-frame) perturbations unless named otherwise:
//!   `exp(ξ + dξ) ≈ exp(ξ) · exp(J_r(ξ) dξ)` and `exp(ξ + dξ) ≈ exp(J_l(ξ) dξ) · exp(ξ)`.
//! * The adjoint of `X` maps a twist in the body frame of `X` to the base frame:
//!   `X · exp(ξ) · X⁻¹ = exp(Ad_X ξ)`.
//!
//! ```
//! use mts_hal::lie::{se3_exp, se3_log};
//! use nalgebra::Vector6;
//! let xi = Vector6::new(0.01, 0.0, 0.0, 0.0, 0.0, 0.3);
//! let x = se3_exp(&xi);
//! assert!((se3_log(&x) - xi).norm() < 1e-12);
//! ```

use nalgebra::{
    Isometry3, Matrix3, Matrix4, Matrix6, Quaternion, Translation3, UnitQuaternion, Vector3,
    Vector6,
};

/// Below this angle (rad) the closed forms are replaced by Taylor series.
const SMALL_ANGLE: f64 = 1e-4;

/// Skew-symmetric matrix `ω^` with `ω^ a = ω × a`.
pub fn hat3(w: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -w.z, w.y, w.z, 0.0, -w.x, -w.y, w.x, 0.0)
}

/// Inverse of [`hat3`]: the vector of a skew-symmetric matrix (the antisymmetric part is used).
pub fn vee3(m: &Matrix3<f64>) -> Vector3<f64> {
    Vector3::new(
        0.5 * (m[(2, 1)] - m[(1, 2)]),
        0.5 * (m[(0, 2)] - m[(2, 0)]),
        0.5 * (m[(1, 0)] - m[(0, 1)]),
    )
}

/// The se(3) matrix `ξ^ = [[ω^, v], [0, 0]]` of a twist `ξ = [v; ω]`.
pub fn se3_hat(xi: &Vector6<f64>) -> Matrix4<f64> {
    let w = hat3(&Vector3::new(xi[3], xi[4], xi[5]));
    let mut m = Matrix4::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(&w);
    m[(0, 3)] = xi[0];
    m[(1, 3)] = xi[1];
    m[(2, 3)] = xi[2];
    m
}

/// Inverse of [`se3_hat`]: the twist `[v; ω]` of an se(3) matrix.
pub fn se3_vee(m: &Matrix4<f64>) -> Vector6<f64> {
    let w = vee3(&m.fixed_view::<3, 3>(0, 0).into_owned());
    Vector6::new(m[(0, 3)], m[(1, 3)], m[(2, 3)], w.x, w.y, w.z)
}

/// SO(3) exponential of a rotation vector (rad), as a unit quaternion.
pub fn so3_exp(w: &Vector3<f64>) -> UnitQuaternion<f64> {
    let theta2 = w.norm_squared();
    let theta = theta2.sqrt();
    let (c, s) = if theta < SMALL_ANGLE {
        // cos(θ/2), sin(θ/2)/θ
        (
            1.0 - theta2 / 8.0 + theta2 * theta2 / 384.0,
            0.5 - theta2 / 48.0 + theta2 * theta2 / 3840.0,
        )
    } else {
        ((0.5 * theta).cos(), (0.5 * theta).sin() / theta)
    };
    UnitQuaternion::new_unchecked(Quaternion::new(c, s * w.x, s * w.y, s * w.z))
}

/// SO(3) logarithm: the rotation vector (rad, angle in `[0, π]`) of a unit quaternion.
///
/// Exact near zero (series) and at π (where the axis sign is the quaternion's).
pub fn so3_log(q: &UnitQuaternion<f64>) -> Vector3<f64> {
    let q = q.quaternion();
    let (w, v) = if q.w < 0.0 {
        (-q.w, -q.imag())
    } else {
        (q.w, q.imag())
    };
    let n = v.norm();
    if n < SMALL_ANGLE {
        // θ = 2 atan2(n, w) ≈ 2 n / w (1 - n²/(3 w²)); factor θ / n
        let f = 2.0 / w * (1.0 - n * n / (3.0 * w * w));
        v * f
    } else {
        let theta = 2.0 * n.atan2(w);
        v * (theta / n)
    }
}

/// Coefficients `a = (1 - cos θ)/θ²`, `b = (θ - sin θ)/θ³` of the SO(3) left Jacobian.
fn jac_coeffs(theta: f64) -> (f64, f64) {
    if theta < SMALL_ANGLE {
        let t2 = theta * theta;
        (0.5 - t2 / 24.0, 1.0 / 6.0 - t2 / 120.0)
    } else {
        let t2 = theta * theta;
        (
            (1.0 - theta.cos()) / t2,
            (theta - theta.sin()) / (t2 * theta),
        )
    }
}

/// SO(3) left Jacobian `J_l(ω)`: `exp(ω + dω) ≈ exp(J_l(ω) dω) exp(ω)`.
pub fn so3_left_jacobian(w: &Vector3<f64>) -> Matrix3<f64> {
    let (a, b) = jac_coeffs(w.norm());
    let h = hat3(w);
    Matrix3::identity() + h * a + h * h * b
}

/// SO(3) right Jacobian `J_r(ω) = J_l(-ω)`: `exp(ω + dω) ≈ exp(ω) exp(J_r(ω) dω)`.
pub fn so3_right_jacobian(w: &Vector3<f64>) -> Matrix3<f64> {
    so3_left_jacobian(&(-w))
}

/// Inverse of the SO(3) left Jacobian (closed form; singular only at θ = 2π).
pub fn so3_left_jacobian_inv(w: &Vector3<f64>) -> Matrix3<f64> {
    let theta = w.norm();
    let c = if theta < SMALL_ANGLE {
        1.0 / 12.0 + theta * theta / 720.0
    } else {
        // 1/θ² - (1 + cos θ) / (2 θ sin θ) = 1/θ² - cot(θ/2) / (2θ)
        1.0 / (theta * theta) - 1.0 / (2.0 * theta * (0.5 * theta).tan())
    };
    let h = hat3(w);
    Matrix3::identity() - h * 0.5 + h * h * c
}

/// Inverse of the SO(3) right Jacobian.
pub fn so3_right_jacobian_inv(w: &Vector3<f64>) -> Matrix3<f64> {
    so3_left_jacobian_inv(&(-w))
}

/// SE(3) exponential of a twist `[v; ω]` (m, rad).
pub fn se3_exp(xi: &Vector6<f64>) -> Isometry3<f64> {
    let (v, w) = split(xi);
    let q = so3_exp(&w);
    let t = so3_left_jacobian(&w) * v;
    Isometry3::from_parts(Translation3::from(t), q)
}

/// SE(3) logarithm: the twist `[v; ω]` (m, rad) with rotation angle in `[0, π]`.
pub fn se3_log(x: &Isometry3<f64>) -> Vector6<f64> {
    let w = so3_log(&x.rotation);
    let v = so3_left_jacobian_inv(&w) * x.translation.vector;
    Vector6::new(v.x, v.y, v.z, w.x, w.y, w.z)
}

/// The 6×6 matrix `[[d, c], [0, d]]`: the shape of the adjoint and of the SE(3) Jacobians
/// for twists ordered `[v; ω]`.
fn block_upper(d: &Matrix3<f64>, c: &Matrix3<f64>) -> Matrix6<f64> {
    let mut m = Matrix6::zeros();
    m.fixed_view_mut::<3, 3>(0, 0).copy_from(d);
    m.fixed_view_mut::<3, 3>(3, 3).copy_from(d);
    m.fixed_view_mut::<3, 3>(0, 3).copy_from(c);
    m
}

/// The translation and rotation parts `(v, ω)` of a twist `[v; ω]`.
fn split(xi: &Vector6<f64>) -> (Vector3<f64>, Vector3<f64>) {
    (
        Vector3::new(xi[0], xi[1], xi[2]),
        Vector3::new(xi[3], xi[4], xi[5]),
    )
}

/// Adjoint `Ad_X = [[R, p^ R], [0, R]]` for twists ordered `[v; ω]`.
pub fn adjoint(x: &Isometry3<f64>) -> Matrix6<f64> {
    let r = x.rotation.to_rotation_matrix().into_inner();
    block_upper(&r, &(hat3(&x.translation.vector) * r))
}

/// The coupling block `Q(v, ω)` of the SE(3) left Jacobian (Barfoot, eq. 7.86).
fn se3_q(v: &Vector3<f64>, w: &Vector3<f64>) -> Matrix3<f64> {
    let theta = w.norm();
    let t2 = theta * theta;
    let (c1, c2, c3) = if theta < SMALL_ANGLE {
        (
            1.0 / 6.0 - t2 / 120.0,
            1.0 / 24.0 - t2 / 720.0,
            1.0 / 120.0 - t2 / 2520.0,
        )
    } else {
        let (s, c) = theta.sin_cos();
        (
            (theta - s) / (t2 * theta),
            (t2 + 2.0 * c - 2.0) / (2.0 * t2 * t2),
            (2.0 * theta - 3.0 * s + theta * c) / (2.0 * t2 * t2 * theta),
        )
    };
    let vh = hat3(v);
    let wh = hat3(w);
    let wv = wh * vh;
    let vw = vh * wh;
    let wvw = wv * wh;
    vh * 0.5
        + (wv + vw + wvw) * c1
        + (wh * wv + vw * wh - wvw * 3.0) * c2
        + (wvw * wh + wh * wvw) * c3
}

/// SE(3) left Jacobian `J_l(ξ)`: `exp(ξ + dξ) ≈ exp(J_l(ξ) dξ) exp(ξ)`.
pub fn se3_left_jacobian(xi: &Vector6<f64>) -> Matrix6<f64> {
    let (v, w) = split(xi);
    block_upper(&so3_left_jacobian(&w), &se3_q(&v, &w))
}

/// SE(3) right Jacobian `J_r(ξ) = J_l(-ξ)`: `exp(ξ + dξ) ≈ exp(ξ) exp(J_r(ξ) dξ)`.
pub fn se3_right_jacobian(xi: &Vector6<f64>) -> Matrix6<f64> {
    se3_left_jacobian(&(-xi))
}

/// Inverse of the SE(3) left Jacobian (closed form from the SO(3) inverse and `Q`).
pub fn se3_left_jacobian_inv(xi: &Vector6<f64>) -> Matrix6<f64> {
    let (v, w) = split(xi);
    let ji = so3_left_jacobian_inv(&w);
    block_upper(&ji, &(-ji * se3_q(&v, &w) * ji))
}

/// Inverse of the SE(3) right Jacobian: `log(X exp(dξ)) ≈ log(X) + J_r⁻¹(log X) dξ`.
pub fn se3_right_jacobian_inv(xi: &Vector6<f64>) -> Matrix6<f64> {
    se3_left_jacobian_inv(&(-xi))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tw(a: [f64; 6]) -> Vector6<f64> {
        Vector6::from_row_slice(&a)
    }

    /// Twists with rotation angles 0, tiny, small, moderate and close to π.
    fn samples() -> Vec<Vector6<f64>> {
        let axis = Vector3::new(0.3, -0.5, 0.81).normalize();
        let v = Vector3::new(0.02, -0.01, 0.015);
        [
            0.0,
            1e-9,
            1e-5,
            2e-4,
            0.3,
            1.0,
            2.5,
            std::f64::consts::PI - 1e-5,
        ]
        .iter()
        .map(|&a| {
            let w = axis * a;
            tw([v.x, v.y, v.z, w.x, w.y, w.z])
        })
        .collect()
    }

    #[test]
    fn hat_vee_round_trip() {
        let xi = tw([1.0, 2.0, 3.0, -0.4, 0.5, 0.6]);
        assert_eq!(se3_vee(&se3_hat(&xi)), xi);
        let w = Vector3::new(0.1, -0.2, 0.3);
        let a = Vector3::new(-1.0, 0.5, 2.0);
        assert!((hat3(&w) * a - w.cross(&a)).norm() < 1e-15);
    }

    #[test]
    fn exp_matches_matrix_exponential() {
        for xi in samples() {
            let m = se3_hat(&xi).exp();
            let x = se3_exp(&xi).to_homogeneous();
            assert!((m - x).norm() < 1e-9, "xi={xi:?}");
        }
    }

    #[test]
    fn exp_log_round_trips() {
        for xi in samples() {
            let back = se3_log(&se3_exp(&xi));
            assert!((back - xi).norm() < 1e-9, "xi={xi:?} back={back:?}");
        }
    }

    #[test]
    fn log_exp_round_trip_at_exactly_pi() {
        for axis in [
            Vector3::x(),
            Vector3::y(),
            Vector3::new(1.0, 1.0, -1.0).normalize(),
        ] {
            let q = UnitQuaternion::from_axis_angle(
                &nalgebra::Unit::new_normalize(axis),
                std::f64::consts::PI,
            );
            let x = Isometry3::from_parts(Translation3::new(0.1, 0.2, -0.3), q);
            let xi = se3_log(&x);
            let w = Vector3::new(xi[3], xi[4], xi[5]);
            assert!((w.norm() - std::f64::consts::PI).abs() < 1e-12);
            let back = se3_exp(&xi);
            assert!((back.to_homogeneous() - x.to_homogeneous()).norm() < 1e-9);
        }
    }

    /// Centred differences of `ξ ↦ log(f(exp(ξ), X_0⁻¹))` at `ξ = xi`, where `f` composes
    /// the perturbed pose with `X_0⁻¹` on one side.
    fn numeric_jacobian(
        xi: &Vector6<f64>,
        f: impl Fn(Isometry3<f64>, Isometry3<f64>) -> Isometry3<f64>,
    ) -> Matrix6<f64> {
        let h = 1e-6;
        let mut j = Matrix6::zeros();
        let x0_inv = se3_exp(xi).inverse();
        for i in 0..6 {
            let mut e = Vector6::zeros();
            e[i] = h;
            let plus = se3_log(&f(se3_exp(&(xi + e)), x0_inv));
            let minus = se3_log(&f(se3_exp(&(xi - e)), x0_inv));
            j.set_column(i, &((plus - minus) / (2.0 * h)));
        }
        j
    }

    fn numeric_right_jacobian(xi: &Vector6<f64>) -> Matrix6<f64> {
        numeric_jacobian(xi, |x, x0_inv| x0_inv * x)
    }

    fn numeric_left_jacobian(xi: &Vector6<f64>) -> Matrix6<f64> {
        numeric_jacobian(xi, |x, x0_inv| x * x0_inv)
    }

    #[test]
    fn jacobians_match_numerical_differentiation() {
        for xi in samples().into_iter().take(7) {
            let jr = se3_right_jacobian(&xi);
            let jl = se3_left_jacobian(&xi);
            assert!(
                (jr - numeric_right_jacobian(&xi)).norm() < 1e-7,
                "Jr xi={xi:?}"
            );
            assert!(
                (jl - numeric_left_jacobian(&xi)).norm() < 1e-7,
                "Jl xi={xi:?}"
            );
        }
    }

    #[test]
    fn jacobian_inverses() {
        for xi in samples() {
            let e = se3_left_jacobian(&xi) * se3_left_jacobian_inv(&xi) - Matrix6::identity();
            assert!(e.norm() < 1e-9, "xi={xi:?} err={}", e.norm());
            let e = se3_right_jacobian(&xi) * se3_right_jacobian_inv(&xi) - Matrix6::identity();
            assert!(e.norm() < 1e-9);
            let w = Vector3::new(xi[3], xi[4], xi[5]);
            let e = so3_right_jacobian(&w) * so3_right_jacobian_inv(&w) - Matrix3::identity();
            assert!(e.norm() < 1e-9);
        }
    }

    #[test]
    fn log_derivative_uses_inverse_right_jacobian() {
        // log(X exp(dξ)) ≈ log(X) + J_r⁻¹(log X) dξ
        let xi = tw([0.03, -0.02, 0.01, 0.4, -0.9, 0.2]);
        let x = se3_exp(&xi);
        let h = 1e-6;
        let ji = se3_right_jacobian_inv(&xi);
        for i in 0..6 {
            let mut e = Vector6::zeros();
            e[i] = h;
            let d = (se3_log(&(x * se3_exp(&e))) - se3_log(&(x * se3_exp(&(-e))))) / (2.0 * h);
            assert!((d - ji.column(i)).norm() < 1e-7);
        }
    }

    #[test]
    fn adjoint_conjugates_twists() {
        let x = se3_exp(&tw([0.1, -0.2, 0.3, 0.5, 1.0, -0.7]));
        let xi = tw([0.01, 0.02, -0.03, -0.2, 0.1, 0.3]);
        let lhs = x * se3_exp(&xi) * x.inverse();
        let rhs = se3_exp(&(adjoint(&x) * xi));
        assert!((lhs.to_homogeneous() - rhs.to_homogeneous()).norm() < 1e-12);
    }

    #[test]
    fn so3_log_small_angles_are_accurate() {
        for a in [1e-12, 1e-8, 5e-5, 1.5e-4] {
            let w = Vector3::new(a, -2.0 * a, 0.5 * a);
            let back = so3_log(&so3_exp(&w));
            assert!(
                (back - w).norm() <= 1e-14 * w.norm().max(1e-300) + 1e-20,
                "a={a}"
            );
        }
    }
}
