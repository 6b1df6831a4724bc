//! PSM kinematics: modified Denavit–Hartenberg forward kinematics of the arm and its tool (from
//! the dVRK's kinematic and tool files, or the built-in Large Needle Driver 400006), the
//! tool-tip offset, the geometric Jacobian and inverse kinematics
//! (damped least squares from a geometric seed, joint limits enforced).
//!
//! Convention (Craig's modified DH, as cisst's `robModifiedDH`): link *i* is
//! `RotX(α) · TransX(a) · RotZ(θ) · TransZ(d)`; the joint value plus the link's `offset` is added
//! to θ (revolute) or d (prismatic). The tool tip is `T₀₆ · tool_tip_offset`. Joint vectors have
//! six entries (outer yaw, outer pitch, insertion, roll, wrist pitch, wrist yaw) in rad / m; the
//! jaw is not a kinematic joint. Poses are the tool tip in the arm base frame (the RCM), metres.
//!
//! This is the one copy of the PSM geometry in the workspace: the simulated plant
//! (`mts-sim`'s `plant`) uses it for the true tool pose.
//!
//! ```
//! use dvrk_driver::arm::kinematics::PsmKinematics;
//! let k = PsmKinematics::large_needle_driver();
//! let q = [0.1, -0.2, 0.12, 0.3, 0.2, -0.1];
//! let tip = k.forward(&q);
//! let sol = k.inverse(&tip, &[0.0, 0.0, 0.1, 0.0, 0.0, 0.0]).unwrap();
//! let back = k.forward(&sol.q);
//! assert!((back.translation.vector - tip.translation.vector).norm() < 1e-6);
//! ```

use nalgebra::{
    Isometry3, Matrix3, Matrix6, Rotation3, Translation3, UnitQuaternion, Vector3, Vector6,
};
use serde::{Deserialize, Serialize};

/// Number of kinematic joints of a PSM (the jaw is separate).
pub const PSM_JOINTS: usize = 6;

/// Joint type of a DH link.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum LinkKind {
    /// Rotation about the link's z axis, rad.
    Revolute,
    /// Translation along the link's z axis, m.
    Prismatic,
}

/// One modified-DH link.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct DhLink {
    /// Revolute or prismatic.
    pub kind: LinkKind,
    /// Twist α about the previous x axis, rad.
    pub alpha: f64,
    /// Length a along the previous x axis, m.
    pub a: f64,
    /// Constant angle θ, rad (the joint value is added for revolute joints).
    pub theta: f64,
    /// Constant offset d, m (the joint value is added for prismatic joints).
    pub d: f64,
    /// Offset added to the joint value (rad or m).
    pub offset: f64,
    /// Lower joint limit, rad or m.
    pub lower: f64,
    /// Upper joint limit, rad or m.
    pub upper: f64,
}

impl DhLink {
    /// The link transform for joint value `q`.
    pub fn transform(&self, q: f64) -> Isometry3<f64> {
        let (theta, d) = match self.kind {
            LinkKind::Revolute => (self.theta + q + self.offset, self.d),
            LinkKind::Prismatic => (self.theta, self.d + q + self.offset),
        };
        let rx = UnitQuaternion::from_axis_angle(&Vector3::x_axis(), self.alpha);
        let rz = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), theta);
        Isometry3::from_parts(Translation3::from(rx * Vector3::new(self.a, 0.0, 0.0)), rx)
            * Isometry3::from_parts(Translation3::new(0.0, 0.0, d), rz)
    }
}

/// Why inverse kinematics failed.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum IkError {
    /// The goal or the seed has a NaN/infinite component or a wrong length.
    #[error("invalid IK input: {0}")]
    Invalid(&'static str),
    /// No joint vector within the limits reaches the goal to the tolerance.
    #[error("IK did not converge: position error {position_error} m, rotation error {rotation_error} rad after {iterations} iterations")]
    NotConverged {
        /// Remaining position error, m.
        position_error: f64,
        /// Remaining rotation error, rad.
        rotation_error: f64,
        /// Iterations spent.
        iterations: usize,
    },
}

/// An inverse-kinematics solution (converged, or the nearest reachable pose within the reach
/// tolerance: see [`PsmKinematics::inverse`]).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IkSolution {
    /// Joint values within the limits, rad / m.
    pub q: [f64; PSM_JOINTS],
    /// Position error at the solution, m.
    pub position_error: f64,
    /// Rotation error at the solution, rad.
    pub rotation_error: f64,
    /// Iterations spent.
    pub iterations: usize,
}

/// PSM geometry: six modified-DH links plus the tool-tip offset.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PsmKinematics {
    /// The links, base to wrist yaw.
    pub links: [DhLink; PSM_JOINTS],
    /// Tool tip in the frame of the last link.
    pub tool_tip_offset: Isometry3<f64>,
    /// Jaw opening limits, rad (lower, upper).
    pub jaw_limits: (f64, f64),
}

/// Length of the Large Needle Driver's jaw past the dVRK 2.x tool tip (the wrist-yaw frame),
/// along the tool-tip z axis, m: the tool-tip translation of dVRK 1.x tool definitions. The
/// simulated world puts the jaw there (`mts-sim`).
pub const LND_JAW_LENGTH: f64 = 0.0102;

impl PsmKinematics {
    /// The dVRK PSM with the Large Needle Driver 400006, hard-coded: the values of
    /// sawIntuitiveResearchKit 2.4.0's `share/kinematic/PSM.json` and
    /// `share/tool/LARGE_NEEDLE_DRIVER_400006.json` (DH to 4 decimals as in the files, the
    /// tool-tip offset a pure rotation as in every 2.x tool file). A configuration built from the
    /// files ([`crate::arm::ArmConfig::from_dvrk`]) reads them instead; this is the documented
    /// fallback of [`Default`], equal to what the built-in files give (tested).
    pub fn large_needle_driver() -> Self {
        // the files write 90° as 1.5708, not π/2: the same value as the files
        #[allow(clippy::approx_constant)]
        const Q: f64 = 1.5708;
        let r = |alpha, a, d, offset, lower, upper| DhLink {
            kind: LinkKind::Revolute,
            alpha,
            a,
            theta: 0.0,
            d,
            offset,
            lower,
            upper,
        };
        let insertion = DhLink {
            kind: LinkKind::Prismatic,
            alpha: Q,
            a: 0.0,
            theta: 0.0,
            d: 0.0,
            offset: -0.4318,
            lower: 0.0,
            upper: 0.24,
        };
        let rot = Matrix3::new(0.0, -1.0, 0.0, 0.0, 0.0, 1.0, -1.0, 0.0, 0.0);
        let tool = Isometry3::from_parts(
            Translation3::identity(),
            UnitQuaternion::from_rotation_matrix(&Rotation3::from_matrix_unchecked(rot)),
        );
        Self {
            links: [
                r(Q, 0.0, 0.0, Q, -1.588, 1.588),
                r(-Q, 0.0, 0.0, -Q, -0.925025, 0.925025),
                insertion,
                r(0.0, 0.0, 0.4162, 0.0, -4.53786, 4.53786),
                r(-Q, 0.0, 0.0, -Q, -1.39626, 1.39626),
                r(-Q, 0.0091, 0.0, -Q, -1.39626, 1.39626),
            ],
            tool_tip_offset: tool,
            jaw_limits: (-0.698132, 1.39626),
        }
    }

    /// Frames of every link in the base frame (`frames[i]` = T₀,ᵢ₊₁) and the tool tip.
    pub fn frames(&self, q: &[f64; PSM_JOINTS]) -> ([Isometry3<f64>; PSM_JOINTS], Isometry3<f64>) {
        let mut out = [Isometry3::identity(); PSM_JOINTS];
        let mut t = Isometry3::identity();
        for (i, link) in self.links.iter().enumerate() {
            t *= link.transform(q[i]);
            out[i] = t;
        }
        (out, t * self.tool_tip_offset)
    }

    /// Tool tip in the base frame for joint values `q` (rad / m).
    pub fn forward(&self, q: &[f64; PSM_JOINTS]) -> Isometry3<f64> {
        self.frames(q).1
    }

    /// Geometric Jacobian at `q`: rows 0–2 map joint rates to the tip's linear velocity (m/s),
    /// rows 3–5 to its angular velocity (rad/s), both in the base frame.
    pub fn jacobian(&self, q: &[f64; PSM_JOINTS]) -> Matrix6<f64> {
        let (frames, tip) = self.frames(q);
        let p = tip.translation.vector;
        let mut j = Matrix6::zeros();
        for (i, (link, f)) in self.links.iter().zip(frames.iter()).enumerate() {
            let z = f.rotation * Vector3::z();
            let o = f.translation.vector;
            let (v, w) = match link.kind {
                LinkKind::Revolute => (z.cross(&(p - o)), z),
                LinkKind::Prismatic => (z, Vector3::zeros()),
            };
            j.fixed_view_mut::<3, 1>(0, i).copy_from(&v);
            j.fixed_view_mut::<3, 1>(3, i).copy_from(&w);
        }
        j
    }

    /// Clamps `q` into the joint limits.
    pub fn clamp(&self, q: &mut [f64; PSM_JOINTS]) {
        for (v, l) in q.iter_mut().zip(&self.links) {
            *v = v.clamp(l.lower, l.upper);
        }
    }

    /// Whether every joint value is within its limits (with `margin`, rad or m).
    pub fn within_limits(&self, q: &[f64], margin: f64) -> bool {
        q.len() == PSM_JOINTS
            && q.iter()
                .zip(&self.links)
                .all(|(v, l)| *v >= l.lower - margin && *v <= l.upper + margin)
    }

    /// Pose error `[p_goal − p; rotation vector of R_goal·Rᵀ]` in the base frame.
    fn error(goal: &Isometry3<f64>, tip: &Isometry3<f64>) -> Vector6<f64> {
        let dp = goal.translation.vector - tip.translation.vector;
        let dr = (goal.rotation * tip.rotation.inverse()).scaled_axis();
        Vector6::new(dp.x, dp.y, dp.z, dr.x, dr.y, dr.z)
    }

    /// A seed for the first three joints from the goal: the wrist-yaw axis point (the tip less
    /// the tool-tip offset) lies within 9.1 mm of the shaft, so yaw/pitch/insertion of the shaft
    /// through that point are within a few degrees of the answer.
    fn geometric_seed(&self, goal: &Isometry3<f64>, seed: &[f64; PSM_JOINTS]) -> [f64; PSM_JOINTS] {
        let r6 = goal.rotation * self.tool_tip_offset.rotation.inverse();
        let w = goal.translation.vector - r6 * self.tool_tip_offset.translation.vector;
        // Shaft direction of the first three joints: (sin q1 cos q2, −sin q2, −cos q1 cos q2).
        let n = w.norm();
        let mut q = *seed;
        if n > 1e-6 {
            let u = w / n;
            q[0] = u.x.atan2(-u.z);
            q[1] = (-u.y).clamp(-1.0, 1.0).asin();
            // shaft point at frame 4: d = q3 + offset3 + d4 along the shaft
            q[2] = n - self.links[2].offset - self.links[3].d;
        }
        self.clamp(&mut q);
        q
    }

    /// Inverse kinematics: joint values within the limits whose tool tip is `goal`, starting
    /// from `seed` (the current joints, usually). Damped least squares, joint-limit clamping per
    /// step; if it fails from `seed` it retries from a geometric seed of the first three joints.
    ///
    /// A goal just outside the reachable set (a joint limit a hair away) is served with the
    /// nearest pose within the limits when that is within [`IK_REACH_M`] / [`IK_REACH_RAD`] of
    /// it, as the dVRK's own IK clamps to its limits; the returned errors say how far it is.
    ///
    /// # Errors
    /// [`IkError::Invalid`] for NaN input, [`IkError::NotConverged`] when no solution within the
    /// limits reaches 1 µm / 1 µrad and the nearest one is farther than the reach tolerance.
    pub fn inverse(
        &self,
        goal: &Isometry3<f64>,
        seed: &[f64; PSM_JOINTS],
    ) -> Result<IkSolution, IkError> {
        let finite = goal
            .translation
            .vector
            .iter()
            .chain(goal.rotation.coords.iter())
            .all(|v| v.is_finite());
        if !finite {
            return Err(IkError::Invalid("goal pose is not finite"));
        }
        if !seed.iter().all(|v| v.is_finite()) {
            return Err(IkError::Invalid("seed is not finite"));
        }
        let mut s0 = *seed;
        self.clamp(&mut s0);
        let first = self.solve_from(goal, s0);
        if let Ok(s) = first {
            return Ok(s);
        }
        let g = self.geometric_seed(goal, &s0);
        let mut nearest = first.err();
        for wrist in [[0.0, 0.0, 0.0], [s0[3], s0[4], s0[5]]] {
            let mut q = g;
            q[3..].copy_from_slice(&wrist);
            match self.solve_from(goal, q) {
                Ok(s) => return Ok(s),
                Err(e) => {
                    let score = |n: &IkSolution| n.position_error + 0.05 * n.rotation_error;
                    if nearest.as_ref().is_none_or(|n| score(&e) < score(n)) {
                        nearest = Some(e);
                    }
                }
            }
        }
        match nearest {
            Some(n) if n.position_error <= IK_REACH_M && n.rotation_error <= IK_REACH_RAD => Ok(n),
            Some(n) => Err(IkError::NotConverged {
                position_error: n.position_error,
                rotation_error: n.rotation_error,
                iterations: n.iterations,
            }),
            None => Err(IkError::Invalid("no IK attempt ran")),
        }
    }

    /// Damped least squares from `q`: `Ok` at 1 µm / 1 µrad, else `Err` with the nearest
    /// joints it reached (within the limits) and their errors.
    fn solve_from(
        &self,
        goal: &Isometry3<f64>,
        mut q: [f64; PSM_JOINTS],
    ) -> Result<IkSolution, IkSolution> {
        const MAX_IT: usize = 200;
        const TOL_P: f64 = 1e-6;
        const TOL_R: f64 = 1e-6;
        let mut lambda = 1e-3;
        let mut e = Self::error(goal, &self.forward(&q));
        // scale rotation errors to metres (~ tool lengths) so both parts weigh alike
        const W_ROT: f64 = 0.05;
        let cost = |e: &Vector6<f64>| {
            e.fixed_rows::<3>(0).norm_squared()
                + W_ROT * W_ROT * e.fixed_rows::<3>(3).norm_squared()
        };
        let mut c = cost(&e);
        let mut it = 0;
        while it < MAX_IT {
            let (pe, re) = (e.fixed_rows::<3>(0).norm(), e.fixed_rows::<3>(3).norm());
            if pe < TOL_P && re < TOL_R {
                return Ok(IkSolution {
                    q,
                    position_error: pe,
                    rotation_error: re,
                    iterations: it,
                });
            }
            it += 1;
            let mut j = self.jacobian(&q);
            let mut ew = e;
            for r in 3..6 {
                for col in 0..PSM_JOINTS {
                    j[(r, col)] *= W_ROT;
                }
                ew[r] *= W_ROT;
            }
            let jt = j.transpose();
            let a = jt * j + Matrix6::identity() * lambda;
            let Some(dq) = a.cholesky().map(|ch| ch.solve(&(jt * ew))) else {
                lambda *= 10.0;
                continue;
            };
            let mut qn = q;
            for (k, v) in qn.iter_mut().enumerate() {
                *v += dq[k];
            }
            self.clamp(&mut qn);
            let en = Self::error(goal, &self.forward(&qn));
            let cn = cost(&en);
            if cn < c {
                q = qn;
                e = en;
                c = cn;
                lambda = (lambda * 0.3).max(1e-12);
            } else {
                lambda *= 10.0;
                if lambda > 1e6 {
                    break;
                }
            }
        }
        Err(IkSolution {
            q,
            position_error: e.fixed_rows::<3>(0).norm(),
            rotation_error: e.fixed_rows::<3>(3).norm(),
            iterations: it,
        })
    }
}

/// Largest position error of a goal the IK serves with the nearest reachable pose, m (0.1 mm).
pub const IK_REACH_M: f64 = 1e-4;
/// Largest rotation error of a goal the IK serves with the nearest reachable pose, rad (0.2°).
pub const IK_REACH_RAD: f64 = 0.2 * std::f64::consts::PI / 180.0;

impl Default for PsmKinematics {
    fn default() -> Self {
        Self::large_needle_driver()
    }
}

/// Converts a joint slice to the fixed array the kinematics takes; `None` for a wrong length.
pub fn joints6(q: &[f64]) -> Option<[f64; PSM_JOINTS]> {
    q.try_into().ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn goals_a_hair_past_a_limit_get_the_nearest_pose_far_ones_are_refused() {
        let k = PsmKinematics::large_needle_driver();
        let upper = k.links[4].upper;
        let seed = [0.2, -0.1, 0.12, 0.3, upper - 0.1, 0.2];
        // 0.5 mrad past the wrist-pitch limit: within the reach tolerance
        let mut q = seed;
        q[4] = upper + 5e-4;
        let s = k
            .inverse(&k.forward(&q), &seed)
            .expect("nearest pose served");
        assert!(k.within_limits(&s.q, 1e-12));
        assert!(s.rotation_error <= IK_REACH_RAD && s.position_error <= IK_REACH_M);
        assert!(s.rotation_error > 1e-6, "it says how far the goal was");
        // 0.1 rad past it: refused
        q[4] = upper + 0.1;
        assert!(matches!(
            k.inverse(&k.forward(&q), &seed),
            Err(IkError::NotConverged { .. })
        ));
    }

    fn grid() -> Vec<[f64; PSM_JOINTS]> {
        let mut v = Vec::new();
        for &q1 in &[-1.0, -0.3, 0.4, 1.2] {
            for &q2 in &[-0.7, 0.0, 0.6] {
                for &q3 in &[0.05, 0.12, 0.2] {
                    for &(q4, q5, q6) in &[(0.0, 0.3, -0.4), (1.5, -0.8, 0.7), (-2.5, 1.0, 1.1)] {
                        v.push([q1, q2, q3, q4, q5, q6]);
                    }
                }
            }
        }
        v
    }

    #[test]
    fn shaft_points_down_at_zero_and_insertion_moves_along_it() {
        let k = PsmKinematics::large_needle_driver();
        let a = k.forward(&[0.0, 0.0, 0.1, 0.0, 0.0, 0.0]);
        let b = k.forward(&[0.0, 0.0, 0.15, 0.0, 0.0, 0.0]);
        let d = b.translation.vector - a.translation.vector;
        // the files' 90° is 1.5708 (3.7 µrad past π/2)
        assert!((d - Vector3::new(0.0, 0.0, -0.05)).norm() < 1e-6, "{d}");
        // the geometric seed's shaft formula
        let (frames, _) = k.frames(&[0.3, 0.2, 0.1, 0.0, 0.0, 0.0]);
        let z = frames[2].rotation * Vector3::z();
        let pred = Vector3::new(
            0.3f64.sin() * 0.2f64.cos(),
            -0.2f64.sin(),
            -0.3f64.cos() * 0.2f64.cos(),
        );
        assert!((z - pred).norm() < 1e-5, "{z} vs {pred}");
    }

    #[test]
    fn jacobian_matches_finite_differences() {
        let k = PsmKinematics::large_needle_driver();
        for q in grid() {
            let j = k.jacobian(&q);
            let t0 = k.forward(&q);
            let h = 1e-7;
            for c in 0..PSM_JOINTS {
                let mut qp = q;
                qp[c] += h;
                let t1 = k.forward(&qp);
                let v = (t1.translation.vector - t0.translation.vector) / h;
                let w = (t1.rotation * t0.rotation.inverse()).scaled_axis() / h;
                for r in 0..3 {
                    assert!((j[(r, c)] - v[r]).abs() < 1e-5, "v {q:?} col {c}");
                    assert!((j[(r + 3, c)] - w[r]).abs() < 1e-5, "w {q:?} col {c}");
                }
            }
        }
    }

    #[test]
    fn fk_of_ik_round_trips_over_a_grid() {
        let k = PsmKinematics::large_needle_driver();
        let mut from_far = 0;
        for q in grid() {
            let x = k.forward(&q);
            // seeds: nearby (servo case) and the neutral pose (move case)
            for seed in [
                [
                    q[0] + 0.05,
                    q[1] - 0.05,
                    q[2] + 0.01,
                    q[3] + 0.1,
                    q[4] - 0.1,
                    q[5] + 0.1,
                ],
                [0.0, 0.0, 0.1, 0.0, 0.0, 0.0],
            ] {
                let Ok(s) = k.inverse(&x, &seed) else {
                    continue;
                };
                from_far += 1;
                assert!(k.within_limits(&s.q, 1e-12));
                let y = k.forward(&s.q);
                assert!((y.translation.vector - x.translation.vector).norm() < 1e-6);
                assert!(y.rotation.angle_to(&x.rotation) < 1e-5);
            }
            // the nearby seed must always succeed
            let near = [q[0] + 0.02, q[1], q[2], q[3] + 0.02, q[4], q[5]];
            assert!(k.inverse(&x, &near).is_ok(), "near seed failed at {q:?}");
        }
        assert!(
            from_far >= grid().len() * 3 / 2,
            "only {from_far} solutions"
        );
    }

    #[test]
    fn unreachable_goal_is_an_error_not_a_panic() {
        let k = PsmKinematics::large_needle_driver();
        let goal = Isometry3::translation(0.0, 0.0, 0.5); // above the RCM, insertion < 0
        assert!(matches!(
            k.inverse(&goal, &[0.0; 6]),
            Err(IkError::NotConverged { .. })
        ));
        let nan = Isometry3::translation(f64::NAN, 0.0, 0.0);
        assert!(matches!(
            k.inverse(&nan, &[0.0; 6]),
            Err(IkError::Invalid(_))
        ));
    }
}
