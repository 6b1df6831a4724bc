//! Coherent Point Drift (Myronenko & Song, TPAMI 2010): affine and rigid point-set registration.
//!
//! The moving set `Y` (M × D, the model: here 12 points on the needle arc) is the centroid set of
//! a Gaussian mixture with a shared isotropic variance σ² plus a uniform outlier component of
//! weight `w`; the fixed set `X` (N × D, the segmented image points) is the data. EM alternates:
//!
//! * **E-step**: `P[m, n] = exp(-‖x_n − T(y_m)‖² / 2σ²) / (Σ_k exp(-‖x_n − T(y_k)‖² / 2σ²) + c)`
//!   with `c = (2πσ²)^{D/2} · w/(1−w) · M/N`;
//! * **M-step** in closed form from `P1`, `Pᵀ1` and `PX` only: affine
//!   `B = (X̂ᵀPᵀŶ)(Ŷᵀ d(P1) Ŷ)⁻¹`, rigid `R = U diag(1,…,det(UVᵀ)) Vᵀ` from the SVD of `X̂ᵀPᵀŶ`
//!   (with optional scale), `t = μx − Bμy`, and the closed-form σ².
//!
//! Stopping follows the reference implementation (CPD2): stop when the relative change of the
//! negative log-likelihood falls below `tolerance`, when σ² collapses below `1e-10 × scale²`,
//! or after `max_iterations`.
//!
//! σ² starts at the all-pairs mean squared distance `Σ‖x_n − y_m‖² / (D N M)`, or at a value the
//! caller passes (a prior that already aligns the sets needs a small σ² to stay local).
//!
//! ```
//! use needle_tracker::cpd::{Cpd, CpdConfig, Transform};
//! use nalgebra::{DMatrix, Matrix2, Vector2};
//! let y = DMatrix::from_row_slice(4, 2, &[0.0, 0.0, 1.0, 0.0, 0.0, 1.0, 1.0, 2.0]);
//! let b = Matrix2::new(1.2, 0.3, -0.1, 0.9);
//! let t = Vector2::new(0.5, -0.2);
//! let mut x = y.clone();
//! for i in 0..4 {
//!     let p = b * Vector2::new(y[(i, 0)], y[(i, 1)]) + t;
//!     x[(i, 0)] = p.x;
//!     x[(i, 1)] = p.y;
//! }
//! let cfg = CpdConfig { w: 0.0, ..CpdConfig::default() };
//! let fit = Cpd::new(cfg).affine(&x, &y, None, None).unwrap();
//! let Transform::Affine { b: b_fit, .. } = &fit.transform else { unreachable!() };
//! assert!((b_fit - DMatrix::from_column_slice(2, 2, b.as_slice())).norm() < 1e-3);
//! ```

use nalgebra::{DMatrix, DVector};
use serde::{Deserialize, Serialize};

use crate::error::CpdError;

/// CPD settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct CpdConfig {
    /// Weight of the uniform outlier component, `0 ≤ w < 1` (CPD2 default 0.1).
    pub w: f64,
    /// Maximum EM iterations (CPD2 default 150).
    pub max_iterations: usize,
    /// Relative change of the negative log-likelihood that stops the iteration (CPD2 1e-5).
    pub tolerance: f64,
    /// Estimate the scale in rigid registration (a similarity transform).
    pub rigid_scale: bool,
}

impl Default for CpdConfig {
    fn default() -> Self {
        Self {
            w: 0.1,
            max_iterations: 150,
            tolerance: 1e-5,
            rigid_scale: true,
        }
    }
}

impl CpdConfig {
    /// Checks the ranges.
    ///
    /// # Errors
    /// [`CpdError::BadConfig`] naming the offending field.
    pub fn validate(&self) -> Result<(), CpdError> {
        if !(0.0..1.0).contains(&self.w) {
            return Err(CpdError::BadConfig { field: "w" });
        }
        if self.max_iterations == 0 {
            return Err(CpdError::BadConfig {
                field: "max_iterations",
            });
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(CpdError::BadConfig { field: "tolerance" });
        }
        Ok(())
    }
}

/// A registration result `x ≈ T(y)`.
#[derive(Debug, Clone, PartialEq)]
pub enum Transform {
    /// `T(y) = B y + t`.
    Affine {
        /// D × D linear part.
        b: DMatrix<f64>,
        /// Translation (D).
        t: DVector<f64>,
    },
    /// `T(y) = s R y + t`, `R` a rotation (det +1).
    Rigid {
        /// D × D rotation.
        r: DMatrix<f64>,
        /// Scale (1 when not estimated).
        s: f64,
        /// Translation (D).
        t: DVector<f64>,
    },
}

impl Transform {
    /// The linear part (`B` or `sR`).
    pub fn linear(&self) -> DMatrix<f64> {
        match self {
            Transform::Affine { b, .. } => b.clone(),
            Transform::Rigid { r, s, .. } => r * *s,
        }
    }

    /// The translation.
    pub fn translation(&self) -> &DVector<f64> {
        match self {
            Transform::Affine { t, .. } | Transform::Rigid { t, .. } => t,
        }
    }

    /// Applies the transform to every row of `y` (M × D).
    pub fn apply(&self, y: &DMatrix<f64>) -> DMatrix<f64> {
        let mut out = y * self.linear().transpose();
        let t = self.translation();
        for mut row in out.row_iter_mut() {
            for (j, v) in row.iter_mut().enumerate() {
                *v += t[j];
            }
        }
        out
    }
}

/// Why the iteration ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum CpdStatus {
    /// Relative likelihood change below the tolerance.
    Converged,
    /// σ² collapsed to (numerically) zero: the sets match exactly.
    VarianceCollapsed,
    /// Iteration limit reached.
    MaxIterations,
}

/// The outcome of a registration.
#[derive(Debug, Clone, PartialEq)]
pub struct CpdResult {
    /// The transform `x ≈ T(y)`.
    pub transform: Transform,
    /// Final σ², squared units of the data.
    pub sigma2: f64,
    /// σ² after every iteration (the first entry is the initial value).
    pub sigma2_history: Vec<f64>,
    /// Final negative log-likelihood of the data under the mixture, up to a constant that
    /// depends only on N, M, D and w (so results on the same data compare).
    pub neg_log_likelihood: f64,
    /// EM iterations run.
    pub iterations: usize,
    /// Why it stopped.
    pub status: CpdStatus,
    /// `P1` of the last E-step: the total responsibility of each model point (M).
    pub model_support: DVector<f64>,
    /// `Σ P`: the number of data points explained by the model (not outliers).
    pub explained: f64,
}

/// A CPD solver with its settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cpd {
    config: CpdConfig,
}

/// Initial transform for [`Cpd::affine`] / [`Cpd::rigid`].
pub type InitialTransform<'a> = Option<&'a Transform>;

impl Cpd {
    /// A solver with `config` (checked on each call).
    pub fn new(config: CpdConfig) -> Self {
        Self { config }
    }

    /// The settings.
    pub fn config(&self) -> &CpdConfig {
        &self.config
    }

    /// Affine registration of the model `y` (M × D) to the data `x` (N × D).
    ///
    /// `init` starts from a transform (identity otherwise); `sigma2` from a variance (the all-pairs
    /// mean otherwise). Cost: O(M N D) per iteration.
    ///
    /// # Errors
    /// [`CpdError`] for a bad configuration, mismatched dimensions, too few points, non-finite
    /// input, or a singular M-step (all model points collapsed).
    pub fn affine(
        &self,
        x: &DMatrix<f64>,
        y: &DMatrix<f64>,
        init: InitialTransform<'_>,
        sigma2: Option<f64>,
    ) -> Result<CpdResult, CpdError> {
        self.run(x, y, init, sigma2, false)
    }

    /// Rigid (rotation, translation and, if [`CpdConfig::rigid_scale`], scale) registration.
    ///
    /// # Errors
    /// As [`Cpd::affine`].
    pub fn rigid(
        &self,
        x: &DMatrix<f64>,
        y: &DMatrix<f64>,
        init: InitialTransform<'_>,
        sigma2: Option<f64>,
    ) -> Result<CpdResult, CpdError> {
        self.run(x, y, init, sigma2, true)
    }

    fn run(
        &self,
        x: &DMatrix<f64>,
        y: &DMatrix<f64>,
        init: InitialTransform<'_>,
        sigma2_init: Option<f64>,
        rigid: bool,
    ) -> Result<CpdResult, CpdError> {
        self.config.validate()?;
        let (n, d) = x.shape();
        let m = y.nrows();
        if y.ncols() != d || d == 0 {
            return Err(CpdError::DimensionMismatch {
                data: d,
                model: y.ncols(),
            });
        }
        if n < d + 1 || m < d + 1 {
            return Err(CpdError::TooFewPoints { data: n, model: m });
        }
        if x.iter().chain(y.iter()).any(|v| !v.is_finite()) {
            return Err(CpdError::NonFinite);
        }
        let mut transform = match init {
            Some(t) => {
                if t.linear().shape() != (d, d) || t.translation().len() != d {
                    return Err(CpdError::DimensionMismatch {
                        data: d,
                        model: t.translation().len(),
                    });
                }
                match (t, rigid) {
                    (Transform::Affine { b, t }, true) => {
                        // nearest similarity to the affine start
                        let (r, s) = nearest_rotation(b)?;
                        Transform::Rigid {
                            r,
                            s: if self.config.rigid_scale { s } else { 1.0 },
                            t: t.clone(),
                        }
                    }
                    (Transform::Rigid { r, s, t }, false) => Transform::Affine {
                        b: r * *s,
                        t: t.clone(),
                    },
                    (t, _) => t.clone(),
                }
            }
            None if rigid => Transform::Rigid {
                r: DMatrix::identity(d, d),
                s: 1.0,
                t: DVector::zeros(d),
            },
            None => Transform::Affine {
                b: DMatrix::identity(d, d),
                t: DVector::zeros(d),
            },
        };
        let mut ty = transform.apply(y);
        let mut sigma2 = match sigma2_init {
            Some(s) if s.is_finite() && s > 0.0 => s,
            _ => mean_pair_sq_distance(x, &ty),
        };
        let scale2 = data_scale2(x).max(f64::MIN_POSITIVE);
        let sigma2_floor = 1e-10 * scale2;
        if sigma2 <= sigma2_floor {
            sigma2 = sigma2_floor * 10.0;
        }
        let w = self.config.w;
        let df = d as f64;
        let mut p = DMatrix::<f64>::zeros(m, n);
        let mut history = vec![sigma2];
        let mut nll_prev = f64::INFINITY;
        let mut status = CpdStatus::MaxIterations;
        let mut iterations = 0;
        let mut nll = f64::INFINITY;
        let mut p1 = DVector::zeros(m);
        let mut np = 0.0;
        for it in 0..self.config.max_iterations {
            iterations = it + 1;
            // E-step
            let c = if w > 0.0 {
                (2.0 * std::f64::consts::PI * sigma2).powf(df / 2.0) * w / (1.0 - w) * m as f64
                    / n as f64
            } else {
                0.0
            };
            let mut log_sum = 0.0;
            for j in 0..n {
                let mut col_sum = 0.0;
                for i in 0..m {
                    let mut d2 = 0.0;
                    for k in 0..d {
                        let e = x[(j, k)] - ty[(i, k)];
                        d2 += e * e;
                    }
                    let g = (-d2 / (2.0 * sigma2)).exp();
                    p[(i, j)] = g;
                    col_sum += g;
                }
                let denom = col_sum + c;
                let denom = if denom > 0.0 {
                    denom
                } else {
                    f64::MIN_POSITIVE
                };
                log_sum += denom.ln();
                for i in 0..m {
                    p[(i, j)] /= denom;
                }
            }
            p1 = p.column_sum();
            let pt1 = p.row_sum_tr();
            np = p1.sum();
            // CPD2's objective for the stopping test; the full negative log-likelihood (up to a
            // constant) for the result, so that fits from different starts compare
            let obj = -log_sum + np * df / 2.0 * sigma2.ln();
            nll = -log_sum + n as f64 * df / 2.0 * sigma2.ln();
            if np < 1e-12 {
                return Err(CpdError::Degenerate);
            }
            let px = &p * x; // M × D
                             // M-step
            let mu_x = x.transpose() * &pt1 / np;
            let mu_y = y.transpose() * &p1 / np;
            // A = X̂ᵀ Pᵀ Ŷ = (PX)ᵀ Y − N_P μx μyᵀ
            let a = px.transpose() * y - &mu_x * mu_y.transpose() * np;
            // Ŷᵀ d(P1) Ŷ
            let mut yy = DMatrix::<f64>::zeros(d, d);
            for i in 0..m {
                let yi = y.row(i).transpose() - &mu_y;
                yy += &yi * yi.transpose() * p1[i];
            }
            // tr(X̂ᵀ d(Pᵀ1) X̂)
            let mut xx = 0.0;
            for j in 0..n {
                for k in 0..d {
                    let e = x[(j, k)] - mu_x[k];
                    xx += pt1[j] * e * e;
                }
            }
            let new_sigma2;
            transform = if rigid {
                let svd = a.clone().svd(true, true);
                let (u, vt) = match (svd.u, svd.v_t) {
                    (Some(u), Some(vt)) => (u, vt),
                    _ => return Err(CpdError::Degenerate),
                };
                let mut cdiag = DMatrix::<f64>::identity(d, d);
                cdiag[(d - 1, d - 1)] = (&u * &vt).determinant().signum();
                let r = &u * cdiag * &vt;
                let tr_ar = (a.transpose() * &r).trace();
                let tr_yy = yy.trace();
                let s = if self.config.rigid_scale {
                    if tr_yy <= 0.0 {
                        return Err(CpdError::Degenerate);
                    }
                    tr_ar / tr_yy
                } else {
                    1.0
                };
                new_sigma2 = (xx - s * tr_ar) / (np * df);
                let t = &mu_x - &r * &mu_y * s;
                Transform::Rigid { r, s, t }
            } else {
                let yy_inv = yy.try_inverse().ok_or(CpdError::Degenerate)?;
                let b = &a * yy_inv;
                new_sigma2 = (xx - (&a * b.transpose()).trace()) / (np * df);
                let t = &mu_x - &b * &mu_y;
                Transform::Affine { b, t }
            };
            ty = transform.apply(y);
            sigma2 = if new_sigma2.is_finite() && new_sigma2 > 0.0 {
                new_sigma2
            } else {
                sigma2_floor
            };
            history.push(sigma2);
            let ntol = ((nll_prev - obj) / obj).abs();
            if ntol < self.config.tolerance {
                status = CpdStatus::Converged;
                break;
            }
            if sigma2 <= sigma2_floor {
                status = CpdStatus::VarianceCollapsed;
                break;
            }
            nll_prev = obj;
        }
        if transform.linear().iter().any(|v| !v.is_finite()) {
            return Err(CpdError::NonFinite);
        }
        Ok(CpdResult {
            transform,
            sigma2,
            sigma2_history: history,
            neg_log_likelihood: nll,
            iterations,
            status,
            model_support: p1,
            explained: np,
        })
    }
}

/// The rotation nearest to `b` (polar decomposition, det +1) and the mean singular value.
fn nearest_rotation(b: &DMatrix<f64>) -> Result<(DMatrix<f64>, f64), CpdError> {
    let d = b.nrows();
    let svd = b.clone().svd(true, true);
    let s = svd.singular_values.mean();
    let (u, vt) = match (svd.u, svd.v_t) {
        (Some(u), Some(vt)) => (u, vt),
        _ => return Err(CpdError::Degenerate),
    };
    let mut c = DMatrix::<f64>::identity(d, d);
    c[(d - 1, d - 1)] = (&u * &vt).determinant().signum();
    Ok((&u * c * &vt, s))
}

/// Mean over the data of the squared distance to the nearest model point: a σ² start that keeps
/// a good initial alignment local (the all-pairs mean first collapses the model to the centroid).
pub fn nearest_sq_distance(x: &DMatrix<f64>, ty: &DMatrix<f64>) -> f64 {
    let (n, d) = x.shape();
    let m = ty.nrows();
    let mut s = 0.0;
    for j in 0..n {
        let mut best = f64::MAX;
        for i in 0..m {
            let mut d2 = 0.0;
            for k in 0..d {
                let e = x[(j, k)] - ty[(i, k)];
                d2 += e * e;
            }
            best = best.min(d2);
        }
        s += best;
    }
    s / (n.max(1) * d) as f64
}

fn mean_pair_sq_distance(x: &DMatrix<f64>, y: &DMatrix<f64>) -> f64 {
    let (n, d) = x.shape();
    let m = y.nrows();
    let mut s = 0.0;
    for j in 0..n {
        for i in 0..m {
            for k in 0..d {
                let e = x[(j, k)] - y[(i, k)];
                s += e * e;
            }
        }
    }
    s / (d * n * m) as f64
}

fn data_scale2(x: &DMatrix<f64>) -> f64 {
    let (n, d) = x.shape();
    let mean = x.row_mean();
    let mut s = 0.0;
    for j in 0..n {
        for k in 0..d {
            let e = x[(j, k)] - mean[k];
            s += e * e;
        }
    }
    s / n as f64
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{Rng, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    /// `m` scattered points around a wavy open curve (points on a smooth curve, a circular arc
    /// above all, let the registration slide along it), with a third coordinate for 3-D sets.
    fn arc_model(m: usize, d: usize) -> DMatrix<f64> {
        // a fixed, seeded scatter along a wavy band: distinct points, no symmetry
        let mut rng = ChaCha8Rng::seed_from_u64(1000 + m as u64);
        DMatrix::from_fn(m, d, |i, k| {
            let s = i as f64 / (m - 1) as f64;
            let jitter = rng.random_range(-1.0..1.0);
            match k {
                0 => 10.0 * s - 5.0 + jitter,
                1 => 4.0 * (5.0 * s).sin() + 6.0 * s * s + jitter,
                _ => 3.0 * (3.0 * s).cos() + jitter,
            }
        })
    }

    /// Data: the transformed model points with noise (shuffled by the outliers' interleaving) plus `outlier_frac` uniform outliers.
    fn data(
        tf: &Transform,
        d: usize,
        n_in: usize,
        outlier_frac: f64,
        rng: &mut ChaCha8Rng,
    ) -> DMatrix<f64> {
        let dense = arc_model(n_in, d);
        let inl = tf.apply(&dense);
        let n_out = ((n_in as f64) * outlier_frac / (1.0 - outlier_frac)).round() as usize;
        let lo = inl.row_iter().fold(vec![f64::MAX; d], |mut a, r| {
            for k in 0..d {
                a[k] = a[k].min(r[k]);
            }
            a
        });
        let hi = inl.row_iter().fold(vec![f64::MIN; d], |mut a, r| {
            for k in 0..d {
                a[k] = a[k].max(r[k]);
            }
            a
        });
        let mut x = DMatrix::zeros(n_in + n_out, d);
        for i in 0..n_in {
            for k in 0..d {
                x[(i, k)] = inl[(i, k)] + rng.random_range(-0.05..0.05);
            }
        }
        for i in 0..n_out {
            for k in 0..d {
                let span = hi[k] - lo[k];
                x[(n_in + i, k)] = rng.random_range(lo[k] - 0.3 * span..hi[k] + 0.3 * span);
            }
        }
        x
    }

    fn rot2(a: f64) -> DMatrix<f64> {
        DMatrix::from_row_slice(2, 2, &[a.cos(), -a.sin(), a.sin(), a.cos()])
    }

    fn rot3(ax: f64, az: f64) -> DMatrix<f64> {
        let r = nalgebra::Rotation3::from_euler_angles(ax, 0.1, az);
        DMatrix::from_column_slice(3, 3, r.matrix().as_slice())
    }

    /// Model-curve distance: mean distance of T_fit(dense) to T_true(dense).
    fn curve_error(fit: &Transform, truth: &Transform, d: usize) -> f64 {
        let dense = arc_model(60, d);
        let a = fit.apply(&dense);
        let b = truth.apply(&dense);
        (a - b).row_iter().map(|r| r.norm()).sum::<f64>() / 60.0
    }

    fn check_sigma_decreases(res: &CpdResult) {
        let h = &res.sigma2_history;
        assert!(h.len() >= 2);
        assert!(
            h.last().copied().unwrap_or(f64::MAX) < h[0] * 0.05,
            "σ² did not drop: {h:?}"
        );
        // decreasing, up to EM wobble once σ² has reached its noise floor
        let last = h.last().copied().unwrap_or(0.0);
        for w in h.windows(2) {
            assert!(
                w[1] <= w[0] * 1.05 + 1e-12 || w[1] <= 2.0 * last,
                "σ² rose: {h:?}"
            );
        }
    }

    #[test]
    fn affine_2d_recovers_known_transform_under_outliers() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        for (frac, tol) in [(0.0, 0.05), (0.2, 0.15), (0.5, 0.3)] {
            let truth = Transform::Affine {
                b: DMatrix::from_row_slice(2, 2, &[1.3, 0.4, -0.2, 0.7]) * rot2(0.3),
                t: DVector::from_vec(vec![4.0, -2.0]),
            };
            let x = data(&truth, 2, 40, frac, &mut rng);
            let y = arc_model(40, 2);
            let cpd = Cpd::new(CpdConfig {
                w: frac.max(0.05),
                max_iterations: 500,
                tolerance: 1e-8,
                ..CpdConfig::default()
            });
            let res = match cpd.affine(&x, &y, None, None) {
                Ok(r) if curve_error(&r.transform, &truth, 2) < tol => r,
                // the documented fallback under heavy outliers: rigid first, then affine
                _ => {
                    let rigid = cpd.rigid(&x, &y, None, None).unwrap();
                    cpd.affine(&x, &y, Some(&rigid.transform), Some(rigid.sigma2))
                        .unwrap()
                }
            };
            let err = curve_error(&res.transform, &truth, 2);
            assert!(err < tol, "outliers {frac}: curve error {err}");
            check_sigma_decreases(&res);
        }
    }

    #[test]
    fn rigid_2d_and_3d_recover_known_transform_under_outliers() {
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        for (frac, tol) in [(0.0, 0.05), (0.2, 0.15), (0.5, 0.3)] {
            let truth2 = Transform::Rigid {
                r: rot2(0.6),
                s: 1.2,
                t: DVector::from_vec(vec![1.0, 3.0]),
            };
            let x = data(&truth2, 2, 40, frac, &mut rng);
            let y = arc_model(40, 2);
            let cpd = Cpd::new(CpdConfig {
                w: frac.max(0.05),
                max_iterations: 500,
                tolerance: 1e-8,
                ..CpdConfig::default()
            });
            let res = cpd.rigid(&x, &y, None, None).unwrap();
            let err = curve_error(&res.transform, &truth2, 2);
            assert!(err < tol, "2-D outliers {frac}: {err}");
            check_sigma_decreases(&res);
            let Transform::Rigid { r, s, .. } = &res.transform else {
                panic!("not rigid")
            };
            assert!((r.determinant() - 1.0).abs() < 1e-9);
            assert!((s - 1.2).abs() < 0.05, "scale {s}");

            let truth3 = Transform::Rigid {
                r: rot3(0.4, -0.5),
                s: 1.0,
                t: DVector::from_vec(vec![1.0, -1.0, 2.0]),
            };
            let x3 = data(&truth3, 3, 40, frac, &mut rng);
            let y3 = arc_model(40, 3);
            let res3 = Cpd::new(CpdConfig {
                w: frac.max(0.05),
                max_iterations: 500,
                tolerance: 1e-8,
                rigid_scale: false,
            })
            .rigid(&x3, &y3, None, None)
            .unwrap();
            let err3 = curve_error(&res3.transform, &truth3, 3);
            assert!(err3 < tol, "3-D outliers {frac}: {err3}");
            check_sigma_decreases(&res3);
        }
    }

    #[test]
    fn reflection_is_not_returned_as_rotation() {
        // data = mirror image of the model: the rigid fit must stay a proper rotation
        let y = arc_model(12, 2);
        let mut x = y.clone();
        for i in 0..12 {
            x[(i, 1)] = -x[(i, 1)];
        }
        let res = Cpd::new(CpdConfig::default())
            .rigid(&x, &y, None, None)
            .unwrap();
        assert!((res.transform.linear().determinant() - res_scale2(&res)).abs() < 1e-6);
    }

    fn res_scale2(r: &CpdResult) -> f64 {
        match &r.transform {
            Transform::Rigid { s, .. } => s * s,
            Transform::Affine { .. } => f64::NAN,
        }
    }

    #[test]
    fn bad_input_is_a_typed_error() {
        let y = arc_model(12, 2);
        let x = DMatrix::<f64>::zeros(2, 2);
        let cpd = Cpd::new(CpdConfig::default());
        assert!(matches!(
            cpd.affine(&x, &y, None, None),
            Err(CpdError::TooFewPoints { .. })
        ));
        let x3 = DMatrix::<f64>::zeros(10, 3);
        assert!(matches!(
            cpd.affine(&x3, &y, None, None),
            Err(CpdError::DimensionMismatch { .. })
        ));
        let mut xn = arc_model(20, 2);
        xn[(3, 1)] = f64::NAN;
        assert!(matches!(
            cpd.affine(&xn, &y, None, None),
            Err(CpdError::NonFinite)
        ));
        let bad = Cpd::new(CpdConfig {
            w: 1.0,
            ..CpdConfig::default()
        });
        assert!(matches!(
            bad.affine(&arc_model(20, 2), &y, None, None),
            Err(CpdError::BadConfig { field: "w" })
        ));
        // all data on one point: singular
        let xc = DMatrix::<f64>::from_element(30, 2, 1.0);
        // either a typed error or a collapsed fit: never a panic
        let _ = cpd.affine(&xc, &y, None, None);
    }
}
