//! The sequential convex programming (SCP) solver of one throw.
//!
//! State (in units scaled by the entry–exit distance `L`, origin at the entry): the poses
//! `X_0..X_T`, the step length `Δ`, the curvature `κ` and the curvature deviations
//! `γ̄_t ∈ R²` (about the tip's `y` and `z` axes). The iterate is always *rolled out*
//! (`X_{t+1} = X_t exp(u_t^)`), so the kinematic constraints (4.2) hold exactly.
//!
//! Each iteration linearises at the current trajectory and solves one convex subproblem with
//! clarabel over `z = (δ_0, dΔ, dκ, dγ̄)` only: the pose increments `X_t ← X_t exp(δ_t^)` are
//! eliminated through the chain of linearised steps `δ_{t+1} = Ad(exp(-u_t)) δ_t + J_r(u_t) du_t`
//! (single shooting), so there are no equality constraints for the kinematics and the KKT
//! system has `8 + 2T` core variables plus the slacks. Non-convex constraints get ℓ1
//! penalties with slack variables (needle length 4.4, collision 4.5, ε-balls 4.6); the convex
//! ones are hard (`|γ̄_t| ≤ γ_t` as second-order cones, curvature and step bounds, the
//! trust-region box). A collision row is left out when the trust region cannot make it active
//! (its linearisation holds on the whole box), which leaves the subproblem's solution
//! unchanged; one clarabel solver is reused through `update_*` while the sparsity pattern
//! stays the same, and set up anew when it changes. Steps are accepted by the ratio of actual
//! to predicted merit improvement (TrajOpt's rules: accept 0.25, shrink ×0.1, expand ×1.5);
//! the penalty grows while constraints stay violated. The merit function and the final check
//! use every (step, zone) pair; collisions are verified on `sweep_samples` points per arc.

use std::cell::OnceCell;
use std::f64::consts::TAU;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};
use nalgebra::{
    DMatrix, Isometry3, Matrix3, Matrix6, Matrix6x4, Point3, Translation3, UnitQuaternion, Vector3,
    Vector6,
};

use crate::error::PlanError;
use crate::lie::{
    adjoint, hat3, se3_exp, se3_log, se3_right_jacobian, so3_log, so3_right_jacobian_inv,
};
use crate::problem::{
    JacobianMode, PlanStatus, PoseConstraint, Settings, SolveStats, ThrowSpec, Violations,
};

/// Twist of one step: `[Δ, 0, 0, 0, Δ γ̄ʸ, Δ (κ + γ̄ᶻ)]` (tip frame).
pub(crate) fn step_twist(delta: f64, kappa: f64, g: [f64; 2]) -> Vector6<f64> {
    Vector6::new(delta, 0.0, 0.0, 0.0, delta * g[0], delta * (kappa + g[1]))
}

/// A trajectory with its controls (world frame, SI).
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Trajectory {
    pub(crate) poses: Vec<Isometry3<f64>>,
    pub(crate) delta: f64,
    pub(crate) kappa: f64,
    pub(crate) dev: Vec<[f64; 2]>,
}

impl Trajectory {
    /// The same trajectory moved rigidly by `m` (world ← world).
    pub(crate) fn moved(&self, m: &Isometry3<f64>) -> Trajectory {
        Trajectory {
            poses: self.poses.iter().map(|p| m * p).collect(),
            ..self.clone()
        }
    }
}

/// Curvature range and length constraint of the needle for one solve.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct NeedleBounds {
    pub(crate) kappa_min: f64,
    pub(crate) kappa_max: f64,
    /// Arc fraction for the length constraint (4.4).
    pub(crate) arc_fraction: f64,
}

/// Result of one solve (world frame, SI).
#[derive(Debug, Clone)]
pub(crate) struct SolveOutcome {
    pub(crate) traj: Trajectory,
    pub(crate) gamma: Vec<f64>,
    pub(crate) status: PlanStatus,
    pub(crate) stats: SolveStats,
}

/// Scaled state.
#[derive(Clone)]
struct St {
    x: Vec<Isometry3<f64>>,
    d: f64,
    k: f64,
    g: Vec<[f64; 2]>,
    /// Segment–zone signed distances of this state, computed once (the merit function and the
    /// subproblem both need them); reset by every change of the state.
    sd: OnceCell<Vec<SegDist>>,
}

/// Signed distance (scaled), normal and position along the segment of one (step, zone) pair.
type SegDist = (f64, Vector3<f64>, f64);

struct Problem<'a> {
    spec: &'a ThrowSpec,
    set: &'a Settings,
    /// The exit constraint (a fixed exit becomes a tight pose box: the exit is reached by the
    /// controls, not set).
    exit_c: PoseConstraint,
    o: Vector3<f64>,
    l: f64,
    t: usize,
    entry: Isometry3<f64>,
    exit: Isometry3<f64>,
    gam: Vec<f64>,
    kmin: f64,
    kmax: f64,
    frac: f64,
    grip: f64,
    inserted: f64,
    /// Margin `d_s` per zone (scaled): the zone's own or the throw's safety margin.
    ds: Vec<f64>,
    t_des: Vector3<f64>,
    dmin: f64,
    dmax: f64,
    // layout
    i_d: usize,
    i_k: usize,
    i_g: usize,
    /// Number of "core" variables (δ_0, dΔ, dκ, dγ̄): everything but the slacks.
    nc: usize,
    s_in: usize,
    s_out: usize,
    s_len: usize,
    s_col: usize,
}

/// Number of box components and whether rotations are included.
fn ball_dims(c: &PoseConstraint) -> (usize, bool) {
    match c {
        PoseConstraint::Position { .. } => (3, false),
        PoseConstraint::Pose { .. } => (6, true),
        PoseConstraint::Fixed => (0, false),
    }
}

/// The ε box of a constraint, shrunk a little so the roll-out cannot push a pose out of it.
fn ball_eps(c: &PoseConstraint, l: f64, tol: f64) -> (f64, f64) {
    let shrink = |e: f64, t: f64| e - (0.1 * e).min(100.0 * t);
    match *c {
        PoseConstraint::Position { tolerance } => (shrink(tolerance, tol) / l, 0.0),
        PoseConstraint::Pose {
            position_tolerance,
            orientation_tolerance,
        } => (
            shrink(position_tolerance, tol) / l,
            shrink(orientation_tolerance, tol),
        ),
        PoseConstraint::Fixed => (0.0, 0.0),
    }
}

/// Residual of a pose against a target: position (scaled) then rotation vector.
fn pose_residual(x: &Isometry3<f64>, target: &Isometry3<f64>) -> Vector6<f64> {
    let p = x.translation.vector - target.translation.vector;
    let w = so3_log(&(target.rotation.inverse() * x.rotation));
    Vector6::new(p.x, p.y, p.z, w.x, w.y, w.z)
}

impl<'a> Problem<'a> {
    /// `delta` (m) is the step length the γ schedule is evaluated at (see
    /// [`crate::GammaSchedule::bounds_for`]).
    fn new(spec: &'a ThrowSpec, set: &'a Settings, nb: &NeedleBounds, delta: f64) -> Self {
        let o = spec.entry.translation.vector;
        let l = (spec.exit.translation.vector - o).norm().max(1e-6);
        let scale = |x: &Isometry3<f64>| {
            Isometry3::from_parts(
                Translation3::from((x.translation.vector - o) / l),
                x.rotation,
            )
        };
        let t = set.steps;
        let gam: Vec<f64> = spec
            .gamma
            .bounds_for(t, delta)
            .iter()
            .map(|g| g * l)
            .collect();
        let i_d = 6;
        let i_k = 7;
        let i_g = 8;
        let nc = i_g + 2 * t;
        let (n_in, _) = ball_dims(&spec.entry_constraint);
        let exit_c = match spec.exit_constraint {
            PoseConstraint::Fixed => PoseConstraint::Pose {
                position_tolerance: 1e-3 * set.constraint_tolerance,
                orientation_tolerance: 1e-3 * set.constraint_tolerance,
            },
            c => c,
        };
        let (n_out, _) = ball_dims(&exit_c);
        let s_in = nc;
        let s_out = s_in + n_in;
        let s_len = s_out + n_out;
        let s_col = s_len + 1;
        Problem {
            spec,
            set,
            exit_c,
            o,
            l,
            t,
            entry: scale(&spec.entry),
            exit: scale(&spec.exit),
            gam,
            kmin: nb.kappa_min * l,
            kmax: nb.kappa_max * l,
            frac: nb.arc_fraction,
            grip: spec.grip_length / l,
            inserted: spec.inserted_length / l,
            ds: spec
                .zones
                .iter()
                .map(|z| z.margin().unwrap_or(spec.safety_margin) / l)
                .collect(),
            t_des: spec.entry.rotation * Vector3::x(),
            dmin: 1e-4 / t as f64,
            dmax: 10.0 / t as f64,
            i_d,
            i_k,
            i_g,
            nc,
            s_in,
            s_out,
            s_len,
            s_col,
        }
    }

    fn kappa_fixed(&self) -> bool {
        self.kmax - self.kmin <= 1e-12 * self.kmax.max(1.0)
    }

    fn world(&self, p: &Vector3<f64>) -> Point3<f64> {
        Point3::from(self.o + p * self.l)
    }

    fn kin_residual(&self, st: &St, t: usize) -> Vector6<f64> {
        let u = step_twist(st.d, st.k, st.g[t]);
        se3_log(&(se3_exp(&(-u)) * st.x[t].inverse() * st.x[t + 1]))
    }

    /// Needle length constraint value (scaled, ≤ 0 when satisfied).
    fn length_value(&self, st: &St) -> f64 {
        self.t as f64 * st.d + 2.0 * self.grip + self.inserted - TAU * self.frac / st.k.max(1e-9)
    }

    fn sagitta(&self, st: &St, t: usize) -> f64 {
        let g = st.g[t];
        let kt = (st.k + g[1]).hypot(g[0]);
        st.d * st.d * kt / 8.0
    }

    /// Scaled signed distance of segment t to zone z (with normal and position).
    /// Whether the first pose is given (re-planning): the needle is already there, so the
    /// margin is required from the next pose on.
    fn start_fixed(&self) -> bool {
        matches!(self.spec.entry_constraint, PoseConstraint::Fixed)
    }

    fn seg_sd(&self, st: &St, t: usize, z: usize) -> (f64, Vector3<f64>, f64) {
        let b = self.world(&st.x[t + 1].translation.vector);
        if t == 0 && self.start_fixed() {
            let s = self.spec.zones[z].point_distance(&b);
            return (s.distance / self.l, s.normal, 1.0);
        }
        let a = self.world(&st.x[t].translation.vector);
        let s = self.spec.zones[z].segment_distance(&a, &b);
        (s.distance / self.l, s.normal, s.along)
    }

    /// Every (step, zone) signed distance of `st`, index `t * zones + z` (cached in `st`).
    fn seg_sds<'s>(&self, st: &'s St) -> &'s [SegDist] {
        st.sd.get_or_init(|| {
            let nz = self.spec.zones.len();
            (0..self.t * nz)
                .map(|i| self.seg_sd(st, i / nz, i % nz))
                .collect()
        })
    }

    fn cost(&self, st: &St) -> f64 {
        let t0 = st.x[0].rotation * Vector3::x();
        let dev: f64 = st.g.iter().map(|g| g[0] * g[0] + g[1] * g[1]).sum();
        self.set.weight_length * self.t as f64 * st.d
            + self.set.weight_entry * (t0 - self.t_des).norm_squared()
            + self.set.weight_deviation * dev / self.t as f64
    }

    /// Sum of (scaled) constraint violations, as penalised in the merit function.
    fn violation_sum(&self, st: &St) -> f64 {
        let mut v = 0.0;
        for t in 0..self.t {
            v += self.kin_residual(st, t).abs().sum();
        }
        for (c, x, target) in [
            (&self.spec.entry_constraint, &st.x[0], &self.entry),
            (&self.exit_c, &st.x[self.t], &self.exit),
        ] {
            let (ep, er) = ball_eps(c, self.l, self.set.constraint_tolerance);
            let (dims, _) = ball_dims(c);
            let r = pose_residual(x, target);
            for i in 0..dims {
                let e = if i < 3 { ep } else { er };
                v += (r[i].abs() - e).max(0.0);
            }
        }
        v += self.length_value(st).max(0.0);
        let sds = self.seg_sds(st);
        let nz = self.spec.zones.len();
        for t in 0..self.t {
            let sag = self.sagitta(st, t);
            for (z, &(sd, _, _)) in sds[t * nz..(t + 1) * nz].iter().enumerate() {
                v += (self.ds[z] + sag - sd).max(0.0);
            }
        }
        v
    }

    fn merit(&self, st: &St, mu: f64) -> f64 {
        self.cost(st) + mu * self.violation_sum(st)
    }

    /// Linearisation of one step of the kinematic model at a rolled-out iterate: with right
    /// increments `X_t ← X_t exp(δ_t^)` and control increments `du = (dΔ, dκ, dγ̄ʸ_t, dγ̄ᶻ_t)`,
    /// `δ_{t+1} ≈ A δ_t + B du` where `A = Ad(exp(-u_t))` and `B = J_r(u_t) ∂u/∂(Δ, κ, γ̄)`
    /// (analytic), or both by centred differences of
    /// `δ_{t+1} = log(X_{t+1}⁻¹ X_t exp(δ_t^) exp(u(Δ+dΔ, κ+dκ, γ̄+dγ̄)^))`.
    fn step_jacobian(&self, st: &St, t: usize) -> (Matrix6<f64>, Matrix6x4<f64>) {
        let g = st.g[t];
        match self.set.jacobians {
            JacobianMode::Analytic => {
                let u = step_twist(st.d, st.k, g);
                let a = adjoint(&se3_exp(&(-u)));
                let jr = se3_right_jacobian(&u);
                let du = Matrix6x4::from_columns(&[
                    Vector6::new(1.0, 0.0, 0.0, 0.0, g[0], st.k + g[1]),
                    Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, st.d),
                    Vector6::new(0.0, 0.0, 0.0, 0.0, st.d, 0.0),
                    Vector6::new(0.0, 0.0, 0.0, 0.0, 0.0, st.d),
                ]);
                (a, jr * du)
            }
            JacobianMode::CentralDifference => {
                let h = self.set.fd_step;
                let next_inv = (st.x[t] * se3_exp(&step_twist(st.d, st.k, g))).inverse();
                let f = |dx: &Vector6<f64>, dc: [f64; 4]| {
                    let u = step_twist(st.d + dc[0], st.k + dc[1], [g[0] + dc[2], g[1] + dc[3]]);
                    se3_log(&(next_inv * st.x[t] * se3_exp(dx) * se3_exp(&u)))
                };
                let mut a = Matrix6::zeros();
                for i in 0..6 {
                    let mut e = Vector6::zeros();
                    e[i] = h;
                    let col = (f(&e, [0.0; 4]) - f(&(-e), [0.0; 4])) / (2.0 * h);
                    a.set_column(i, &col);
                }
                let mut b = Matrix6x4::zeros();
                for i in 0..4 {
                    let mut c = [0.0; 4];
                    c[i] = h;
                    let plus = f(&Vector6::zeros(), c);
                    c[i] = -h;
                    let col = (plus - f(&Vector6::zeros(), c)) / (2.0 * h);
                    b.set_column(i, &col);
                }
                (a, b)
            }
        }
    }

    /// The linearised poses as affine functions of the core variables: `δ_t ≈ Φ_t z` with
    /// `z = (δ_0, dΔ, dκ, dγ̄)` (the iterate is rolled out, so the constant term is zero).
    /// `Φ_t` is 6 × `nc`; its columns of `dγ̄_s`, `s ≥ t`, are zero.
    fn propagate(&self, st: &St) -> Vec<DMatrix<f64>> {
        let nc = self.nc;
        let mut phi = Vec::with_capacity(self.t + 1);
        let mut cur = DMatrix::zeros(6, nc);
        for i in 0..6 {
            cur[(i, i)] = 1.0;
        }
        phi.push(cur.clone());
        for t in 0..self.t {
            let (a, b) = self.step_jacobian(st, t);
            // only the columns reachable so far are non-zero: δ_0, dΔ, dκ, dγ̄_0..t-1
            let used = self.i_g + 2 * t;
            let mut next = DMatrix::zeros(6, nc);
            {
                let src = cur.columns(0, used);
                let mut dst = next.columns_mut(0, used);
                dst.gemm(1.0, &a, &src, 0.0);
            }
            for r in 0..6 {
                next[(r, self.i_d)] += b[(r, 0)];
                next[(r, self.i_k)] += b[(r, 1)];
                next[(r, self.i_g + 2 * t)] = b[(r, 2)];
                next[(r, self.i_g + 2 * t + 1)] = b[(r, 3)];
            }
            phi.push(next.clone());
            cur = next;
        }
        phi
    }
}

/// Trust-region box of the subproblem per block of variables, as multiples of the trust
/// region `τ` (scaled units: lengths in entry–exit distances, angles in rad, curvature and
/// deviations in 1/distance): the first pose's increment (m-equivalent and rad)...
const TRUST_POSE: f64 = 1.0;
/// ... the step length `dΔ` (× `τ / T`: the whole path may grow by `TRUST_STEP · τ`) ...
const TRUST_STEP: f64 = 2.0;
/// ... the curvature `dκ` ...
const TRUST_CURVATURE: f64 = 2.0;
/// ... and each deviation `dγ̄_t` (further bounded by the cone `|γ̄_t| ≤ γ_t`). A wide box here
/// lets a step re-shape the whole path at once: on the random-throw benchmark it halved the
/// subproblems per plan against `2τ` and gave shorter paths (mean TL/chord 1.168 vs 1.187);
/// with no box (`∞`) 20 % of the throws no longer converge.
const TRUST_DEVIATION: f64 = 8.0;

/// Rows of one cone group: triplets (local row, column, value) and right-hand sides.
#[derive(Default)]
struct Rows {
    trip: Vec<(usize, usize, f64)>,
    b: Vec<f64>,
}

impl Rows {
    fn row(&mut self, entries: &[(usize, f64)], b: f64) {
        let r = self.b.len();
        for &(c, v) in entries {
            self.trip.push((r, c, v));
        }
        self.b.push(b);
    }
}

#[derive(Clone)]
struct Qp {
    p: CscMatrix<f64>,
    q: Vec<f64>,
    a: CscMatrix<f64>,
    b: Vec<f64>,
    cones: Vec<SupportedConeT<f64>>,
    /// Sizes of the cone groups (zero, non-negative, then each SOC): with the CSC patterns of
    /// `P` and `A` it decides whether the previous solver can be updated in place.
    cone_key: Vec<usize>,
    // the linear and quadratic model of the entry cost: t0 ≈ a + B ω_0
    ent_a: Vector3<f64>,
    ent_b: Matrix3<f64>,
}

/// Clarabel settings for the SCP's inner loop: each subproblem only proposes a step that the
/// exact merit function then accepts or rejects, so moderate interior-point tolerances suffice
/// (1e-4 gap, 1e-5 feasibility, in the scaled units); iterative refinement of the KKT solves
/// is off (the termination test still checks the true residuals). Presolve and zero dropping
/// are off so the solver can be updated in place while the sparsity pattern is unchanged.
fn clarabel_settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        .input_sparse_dropzeros(false)
        .max_iter(100)
        .tol_gap_abs(1e-4)
        .tol_gap_rel(1e-4)
        .tol_feas(1e-5)
        .iterative_refinement_enable(false)
        .build()
        .unwrap_or_default()
}

/// A CSC matrix from triplets listed in non-decreasing row order (as the subproblem emits
/// them): a stable counting sort by column, O(nnz), instead of clarabel's comparison sort.
/// Repeated (row, column) entries are summed, as `CscMatrix::new_from_triplets` does.
fn csc_from_row_ordered(
    m: usize,
    n: usize,
    rows: &[usize],
    cols: &[usize],
    vals: &[f64],
) -> CscMatrix<f64> {
    debug_assert!(rows.windows(2).all(|w| w[0] <= w[1]));
    let mut colptr = vec![0usize; n + 1];
    for &c in cols {
        colptr[c + 1] += 1;
    }
    for j in 0..n {
        colptr[j + 1] += colptr[j];
    }
    let mut next = colptr.clone();
    let nnz = rows.len();
    let mut rowval = vec![0usize; nnz];
    let mut nzval = vec![0.0; nnz];
    for k in 0..nnz {
        let slot = &mut next[cols[k]];
        rowval[*slot] = rows[k];
        nzval[*slot] = vals[k];
        *slot += 1;
    }
    // sum repeated entries (rows are sorted within each column)
    let (mut out_ptr, mut w) = (vec![0usize; n + 1], 0usize);
    for j in 0..n {
        let start = w;
        for k in colptr[j]..colptr[j + 1] {
            if w > start && rowval[w - 1] == rowval[k] {
                nzval[w - 1] += nzval[k];
            } else {
                rowval[w] = rowval[k];
                nzval[w] = nzval[k];
                w += 1;
            }
        }
        out_ptr[j + 1] = w;
    }
    rowval.truncate(w);
    nzval.truncate(w);
    CscMatrix::new(m, n, out_ptr, rowval, nzval)
}

impl Qp {
    /// Whether `other` has the same dimensions, cones and sparsity patterns (so a solver set
    /// up for one can take the other's data through `update_*`).
    fn same_pattern(&self, other: &Qp) -> bool {
        self.cone_key == other.cone_key
            && self.q.len() == other.q.len()
            && self.a.colptr == other.a.colptr
            && self.a.rowval == other.a.rowval
            && self.p.colptr == other.p.colptr
            && self.p.rowval == other.p.rowval
    }
}

impl Problem<'_> {
    /// Builds the convex subproblem at `st` with penalty `mu` and trust region `tau`.
    ///
    /// The poses are eliminated (single shooting): `δ_t = Φ_t z` through the chain of
    /// linearised steps ([`Problem::propagate`]), so the kinematic constraints (4.2) hold by
    /// construction and the subproblem is over `z = (δ_0, dΔ, dκ, dγ̄)` and the ℓ1 slacks only.
    /// Its sparsity pattern depends only on `T`, the constraint kinds and the zone count, so
    /// one clarabel solver serves a whole solve through `update_*`.
    fn build_qp(&self, st: &St, mu: f64, tau: f64) -> Qp {
        let t_n = self.t;
        let phi = self.propagate(st);
        let mut zero = Rows::default();
        let mut nn = Rows::default();
        let mut soc = Rows::default();
        let mut soc_sizes = Vec::new();
        // structural columns of Φ_t: δ_0, dΔ, dκ, dγ̄_0..t-1
        let cols_of = |t: usize| 0..self.i_g + 2 * t;

        // --- equalities
        if self.start_fixed() {
            for i in 0..6 {
                zero.row(&[(i, 1.0)], 0.0);
            }
        }
        for t in 0..t_n {
            if self.gam[t] <= 1e-12 {
                zero.row(&[(self.i_g + 2 * t, 1.0)], 0.0);
                zero.row(&[(self.i_g + 2 * t + 1, 1.0)], 0.0);
            }
        }
        let kfix = self.kappa_fixed();
        if kfix {
            zero.row(&[(self.i_k, 1.0)], 0.0);
        }

        // --- entry / exit boxes: |r + J δ| <= e + s, s >= 0
        let mut ent: Vec<(usize, f64)> = Vec::with_capacity(self.nc + 1);
        for (c, idx, target, s0) in [
            (&self.spec.entry_constraint, 0usize, &self.entry, self.s_in),
            (&self.exit_c, t_n, &self.exit, self.s_out),
        ] {
            let (dims, _) = ball_dims(c);
            if dims == 0 {
                continue;
            }
            let (ep, er) = ball_eps(c, self.l, self.set.constraint_tolerance);
            let x = &st.x[idx];
            let r = pose_residual(x, target);
            let rm = x.rotation.to_rotation_matrix().into_inner();
            let w = Vector3::new(r[3], r[4], r[5]);
            let jr = so3_right_jacobian_inv(&w);
            let ph = &phi[idx];
            for i in 0..dims {
                // d r_i = row · δ[part] = (row · Φ[part]) z
                let (row, off, e) = if i < 3 {
                    (rm.row(i).into_owned(), 0, ep)
                } else {
                    (jr.row(i - 3).into_owned(), 3, er)
                };
                let s = s0 + i;
                ent.clear();
                for col in cols_of(idx) {
                    let v = row[0] * ph[(off, col)]
                        + row[1] * ph[(off + 1, col)]
                        + row[2] * ph[(off + 2, col)];
                    ent.push((col, v));
                }
                ent.push((s, -1.0));
                nn.row(&ent, e - r[i]);
                let k = ent.len() - 1;
                for en in ent.iter_mut().take(k) {
                    en.1 = -en.1;
                }
                nn.row(&ent, e + r[i]);
                nn.row(&[(s, -1.0)], 0.0);
            }
        }

        // --- needle length: g + T dΔ + (2π f / κ²) dκ <= s
        {
            let g = self.length_value(st);
            let dk = TAU * self.frac / (st.k * st.k).max(1e-18);
            nn.row(
                &[(self.i_d, t_n as f64), (self.i_k, dk), (self.s_len, -1.0)],
                -g,
            );
            nn.row(&[(self.s_len, -1.0)], 0.0);
        }

        // --- collisions: sd + n·(dp) >= ds + sag - s, one row per (step, zone) pair that the
        // trust region lets become active. A pair whose linearisation holds for every step
        // inside the trust-region box (sd - ds - sag > Σ_j |∂row/∂z_j| τ_j) would keep a zero
        // slack, so leaving it out does not change the subproblem's solution; the merit
        // function and the final check use every pair.
        let tau_p = tau * TRUST_POSE;
        let tau_d = tau * (TRUST_STEP / t_n as f64);
        let tau_k = tau * TRUST_CURVATURE;
        let tau_g = tau * TRUST_DEVIATION;
        let radius = |col: usize| -> f64 {
            if col < 6 {
                if self.start_fixed() {
                    0.0
                } else {
                    tau_p
                }
            } else if col == self.i_d {
                tau_d
            } else if col == self.i_k {
                if kfix {
                    0.0
                } else {
                    tau_k
                }
            } else {
                let t = (col - self.i_g) / 2;
                if self.gam[t] <= 1e-12 {
                    0.0
                } else {
                    tau_g.min(2.0 * self.gam[t])
                }
            }
        };
        let mut n = self.s_col;
        let mut coef = vec![0.0; self.nc];
        for t in 0..t_n {
            let sag = self.sagitta(st, t);
            let ra = st.x[t].rotation.to_rotation_matrix().into_inner();
            let rb = st.x[t + 1].rotation.to_rotation_matrix().into_inner();
            let (pa, pb) = (&phi[t], &phi[t + 1]);
            let nz = self.spec.zones.len();
            for (z, &(sd, nrm, along)) in self.seg_sds(st)[t * nz..(t + 1) * nz].iter().enumerate()
            {
                let ga = ra.transpose() * nrm * (1.0 - along);
                let gb = rb.transpose() * nrm * along;
                let mut reach = 0.0;
                for col in cols_of(t + 1) {
                    let mut v = 0.0;
                    for j in 0..3 {
                        v += gb[j] * pb[(j, col)];
                        if col < self.i_g + 2 * t {
                            v += ga[j] * pa[(j, col)];
                        }
                    }
                    coef[col] = v;
                    reach += v.abs() * radius(col);
                }
                let margin = sd - self.ds[z] - sag;
                if margin > reach {
                    continue;
                }
                let s = n;
                n += 1;
                ent.clear();
                for col in cols_of(t + 1) {
                    ent.push((col, -coef[col]));
                }
                ent.push((s, -1.0));
                nn.row(&ent, margin);
                nn.row(&[(s, -1.0)], 0.0);
            }
        }

        // --- bounds on κ and Δ
        if !kfix {
            nn.row(&[(self.i_k, 1.0)], self.kmax - st.k);
            nn.row(&[(self.i_k, -1.0)], st.k - self.kmin);
        }
        nn.row(&[(self.i_d, 1.0)], self.dmax - st.d);
        nn.row(&[(self.i_d, -1.0)], st.d - self.dmin);

        // --- trust region: on the free first pose and on the controls (the other poses follow
        // from them through the linearised kinematics)
        if !self.start_fixed() {
            for i in 0..6 {
                nn.row(&[(i, 1.0)], tau_p);
                nn.row(&[(i, -1.0)], tau_p);
            }
        }
        nn.row(&[(self.i_d, 1.0)], tau_d);
        nn.row(&[(self.i_d, -1.0)], tau_d);
        if !kfix {
            nn.row(&[(self.i_k, 1.0)], tau_k);
            nn.row(&[(self.i_k, -1.0)], tau_k);
        }
        for t in 0..t_n {
            if self.gam[t] > 1e-12 {
                for j in 0..2 {
                    let c = self.i_g + 2 * t + j;
                    nn.row(&[(c, 1.0)], tau_g);
                    nn.row(&[(c, -1.0)], tau_g);
                }
            }
        }

        // --- |γ̄_t + dγ̄_t| <= γ_t as second-order cones
        for t in 0..t_n {
            if self.gam[t] > 1e-12 {
                soc.row(&[], self.gam[t]);
                soc.row(&[(self.i_g + 2 * t, -1.0)], st.g[t][0]);
                soc.row(&[(self.i_g + 2 * t + 1, -1.0)], st.g[t][1]);
                soc_sizes.push(3);
            }
        }

        // --- assemble A, b, cones
        let mz = zero.b.len();
        let mn = nn.b.len();
        let ms = soc.b.len();
        let m = mz + mn + ms;
        let cap = zero.trip.len() + nn.trip.len() + soc.trip.len();
        let (mut ii, mut jj, mut vv) = (
            Vec::with_capacity(cap),
            Vec::with_capacity(cap),
            Vec::with_capacity(cap),
        );
        for (rows, off) in [(&zero, 0), (&nn, mz), (&soc, mz + mn)] {
            for &(r, c, v) in &rows.trip {
                ii.push(r + off);
                jj.push(c);
                vv.push(v);
            }
        }
        let a = csc_from_row_ordered(m, n, &ii, &jj, &vv);
        let mut b = zero.b;
        b.extend(nn.b);
        b.extend(soc.b);
        let mut cones = Vec::new();
        if mz > 0 {
            cones.push(SupportedConeT::ZeroConeT(mz));
        }
        cones.push(SupportedConeT::NonnegativeConeT(mn));
        let mut cone_key = vec![mz, mn];
        for s in soc_sizes {
            cones.push(SupportedConeT::SecondOrderConeT(s));
            cone_key.push(s);
        }

        // --- cost
        let mut q = vec![0.0; n];
        q[self.i_d] = self.set.weight_length * t_n as f64;
        for qi in q.iter_mut().skip(self.s_in) {
            *qi = mu;
        }
        let r0 = st.x[0].rotation.to_rotation_matrix().into_inner();
        let ent_a = r0 * Vector3::x() - self.t_des;
        let ent_b = -(r0 * hat3(&Vector3::x()));
        let wi = self.set.weight_entry;
        let lin = ent_b.transpose() * ent_a * (2.0 * wi);
        let quad = ent_b.transpose() * ent_b * (2.0 * wi);
        for j in 0..3 {
            q[3 + j] += lin[j];
        }
        let (mut pi, mut pj, mut pv) = (Vec::new(), Vec::new(), Vec::new());
        for r in 0..3 {
            for c in r..3 {
                pi.push(3 + r);
                pj.push(3 + c);
                pv.push(quad[(r, c)]);
            }
        }
        let wd = 2.0 * self.set.weight_deviation / t_n as f64;
        for t in 0..t_n {
            for j in 0..2 {
                let i = self.i_g + 2 * t + j;
                pi.push(i);
                pj.push(i);
                pv.push(wd);
                q[i] += wd * st.g[t][j];
            }
        }
        let p = csc_from_row_ordered(n, n, &pi, &pj, &pv);
        Qp {
            p,
            q,
            a,
            b,
            cones,
            cone_key,
            ent_a,
            ent_b,
        }
    }

    /// Model merit of the QP solution `x` (the convexified merit).
    fn model_merit(&self, st: &St, qp: &Qp, x: &[f64], mu: f64) -> f64 {
        let w = Vector3::new(x[3], x[4], x[5]);
        let t0 = qp.ent_a + qp.ent_b * w;
        let dev: f64 = (0..self.t)
            .map(|t| {
                (st.g[t][0] + x[self.i_g + 2 * t]).powi(2)
                    + (st.g[t][1] + x[self.i_g + 2 * t + 1]).powi(2)
            })
            .sum();
        let slack: f64 = x[self.s_in..].iter().map(|s| s.max(0.0)).sum();
        self.set.weight_length * self.t as f64 * (st.d + x[self.i_d])
            + self.set.weight_entry * t0.norm_squared()
            + self.set.weight_deviation * dev / self.t as f64
            + mu * slack
    }

    /// The iterate moved by the QP step `x` (first pose and controls; the other poses follow
    /// by [`Problem::rollout`]).
    fn apply(&self, st: &St, x: &[f64]) -> St {
        let mut out = st.clone();
        out.sd = OnceCell::new();
        if !self.start_fixed() {
            out.x[0] = st.x[0] * se3_exp(&Vector6::from_column_slice(&x[0..6]));
        }
        out.d = (st.d + x[self.i_d]).max(self.dmin);
        out.k = if self.kappa_fixed() {
            st.k
        } else {
            (st.k + x[self.i_k]).clamp(self.kmin, self.kmax)
        };
        for t in 0..self.t {
            let b = self.gam[t];
            let g = [
                st.g[t][0] + x[self.i_g + 2 * t],
                st.g[t][1] + x[self.i_g + 2 * t + 1],
            ];
            let n = g[0].hypot(g[1]);
            // project onto |γ̄| ≤ γ_t (the interior-point solution may sit a hair outside)
            out.g[t] = if b <= 1e-12 {
                [0.0, 0.0]
            } else if n > b {
                [g[0] * b / n, g[1] * b / n]
            } else {
                g
            };
        }
        out
    }

    /// Integrates the controls from `X_0`.
    fn rollout(&self, st: &St) -> St {
        let mut out = st.clone();
        out.sd = OnceCell::new();
        for t in 0..self.t {
            out.x[t + 1] = out.x[t] * se3_exp(&step_twist(st.d, st.k, st.g[t]));
        }
        out
    }

    /// Violations in SI units; collisions checked on `sweep_samples` points per arc.
    fn violations(&self, st: &St) -> Violations {
        let l = self.l;
        let mut v = Violations::default();
        for t in 0..self.t {
            let e = self.kin_residual(st, t);
            for i in 0..6 {
                let s = if i < 3 { l } else { 1.0 };
                v.kinematic = v.kinematic.max(e[i].abs() * s);
            }
        }
        for (c, x, target, out) in [
            (
                &self.spec.entry_constraint,
                &st.x[0],
                &self.entry,
                &mut v.entry,
            ),
            (&self.exit_c, &st.x[self.t], &self.exit, &mut v.exit),
        ] {
            let r = pose_residual(x, target);
            let (ep, er, dims) = match *c {
                PoseConstraint::Position { tolerance } => (tolerance, 0.0, 3),
                PoseConstraint::Pose {
                    position_tolerance,
                    orientation_tolerance,
                } => (position_tolerance, orientation_tolerance, 6),
                PoseConstraint::Fixed => (0.0, 0.0, 6),
            };
            for i in 0..dims {
                let (val, e) = if i < 3 {
                    (r[i].abs() * l, ep)
                } else {
                    (r[i].abs(), er)
                };
                *out = out.max(val - e);
            }
        }
        v.needle_length = (self.length_value(st) * l).max(0.0);
        let ns = self.set.sweep_samples;
        for t in 0..self.t {
            let u = step_twist(st.d, st.k, st.g[t]);
            for j in 0..=ns {
                if (j == ns && t + 1 < self.t) || (t == 0 && j < ns && self.start_fixed()) {
                    continue;
                }
                let x = st.x[t] * se3_exp(&(u * (j as f64 / ns as f64)));
                let p = self.world(&x.translation.vector);
                for (z, zone) in self.spec.zones.iter().enumerate() {
                    let sd = zone.point_distance(&p).distance;
                    v.collision = v.collision.max(self.ds[z] * l - sd);
                }
            }
        }
        for t in 0..self.t {
            let g = st.g[t];
            v.gamma = v.gamma.max((g[0].hypot(g[1]) - self.gam[t]) / l);
        }
        v.entry = v.entry.max(0.0);
        v.exit = v.exit.max(0.0);
        v.gamma = v.gamma.max(0.0);
        v.collision = v.collision.max(0.0);
        v
    }

    /// Initial trajectory: the circular arc leaving the entry along its tangent and reaching
    /// the exit position (straight if the tangent points at the exit).
    fn init_arc(&self) -> St {
        let t_n = self.t;
        let p0 = self.entry.translation.vector;
        let c = self.exit.translation.vector - p0;
        let tan = self.entry.rotation * Vector3::x();
        let mut z = tan.cross(&c);
        if z.norm() < 1e-9 * c.norm() {
            z = self.entry.rotation * Vector3::z();
        }
        let z = z.normalize();
        let tan = (tan - z * z.dot(&tan)).normalize();
        let phi = tan
            .cross(&c)
            .dot(&z)
            .atan2(tan.dot(&c))
            .clamp(0.0, std::f64::consts::PI - 0.05);
        let (k, len) = if phi < 1e-6 {
            (0.0, c.norm())
        } else {
            let r = c.norm() / (2.0 * phi.sin());
            (1.0 / r, 2.0 * phi * r)
        };
        let y = z.cross(&tan);
        let rot =
            UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_basis_unchecked(&[
                tan, y, z,
            ]));
        let x0 = if matches!(self.spec.entry_constraint, PoseConstraint::Fixed) {
            self.entry
        } else {
            Isometry3::from_parts(Translation3::from(p0), rot)
        };
        let d = (len / t_n as f64).clamp(self.dmin, self.dmax);
        let u = step_twist(d, k, [0.0, 0.0]);
        let mut x = Vec::with_capacity(t_n + 1);
        x.push(x0);
        for t in 0..t_n {
            let next = x[t] * se3_exp(&u);
            x.push(next);
        }
        let kc = k.clamp(self.kmin, self.kmax);
        let g = (0..t_n)
            .map(|t| [0.0, (k - kc).clamp(-self.gam[t], self.gam[t])])
            .collect();
        St {
            x,
            d,
            k: kc,
            g,
            sd: OnceCell::new(),
        }
    }

    /// Constant-curvature arcs from the entry position to the exit position with sagitta
    /// `h = k/10` of the chord (k = 1..5), in the plane of the chord and the entry tangent.
    fn init_sagitta_arcs(&self) -> Vec<St> {
        let t_n = self.t;
        let p0 = self.entry.translation.vector;
        let c = self.exit.translation.vector - p0;
        let cl = c.norm();
        let chat = c / cl;
        let tan = self.entry.rotation * Vector3::x();
        let d = tan - chat * chat.dot(&tan);
        let Some(dhat) = d.try_normalize(1e-9) else {
            return Vec::new();
        };
        let mut out = Vec::new();
        for k in 1..=5 {
            let h = cl * k as f64 / 10.0;
            let r = (h * h + cl * cl / 4.0) / (2.0 * h);
            let phi = (cl / (2.0 * r)).clamp(-1.0, 1.0).asin();
            let phi = if h > cl / 2.0 {
                std::f64::consts::PI - phi
            } else {
                phi
            };
            let t0 = chat * phi.cos() + dhat * phi.sin();
            // curving from t0 towards the chord: the centre is on the -dhat side... turning
            // about z' = t0 × (centre direction)
            let y0 = (chat * phi.sin() - dhat * phi.cos()).normalize();
            let z0 = t0.cross(&y0);
            let rot = UnitQuaternion::from_rotation_matrix(
                &nalgebra::Rotation3::from_basis_unchecked(&[t0, y0, z0]),
            );
            let mut x = vec![Isometry3::from_parts(Translation3::from(p0), rot)];
            if matches!(self.spec.entry_constraint, PoseConstraint::Fixed) {
                x[0] = self.entry;
            }
            let len = 2.0 * phi * r;
            let dd = (len / t_n as f64).clamp(self.dmin, self.dmax);
            let kc = (1.0 / r).clamp(self.kmin, self.kmax);
            let g: Vec<[f64; 2]> = (0..t_n)
                .map(|t| [0.0, (1.0 / r - kc).clamp(-self.gam[t], self.gam[t])])
                .collect();
            for t in 0..t_n {
                let next = x[t] * se3_exp(&step_twist(dd, kc, g[t]));
                x.push(next);
            }
            out.push(St {
                x,
                d: dd,
                k: kc,
                g,
                sd: OnceCell::new(),
            });
        }
        out
    }

    fn scale_traj(&self, tr: &Trajectory) -> Option<St> {
        if tr.poses.len() != self.t + 1 || tr.dev.len() != self.t {
            return None;
        }
        let l = self.l;
        let x = tr
            .poses
            .iter()
            .map(|p| {
                Isometry3::from_parts(
                    Translation3::from((p.translation.vector - self.o) / l),
                    p.rotation,
                )
            })
            .collect();
        let g = tr
            .dev
            .iter()
            .zip(&self.gam)
            .map(|(g, &b)| {
                let (gy, gz) = (g[0] * l, g[1] * l);
                let n = gy.hypot(gz);
                if n > b && n > 0.0 {
                    [gy * b / n, gz * b / n]
                } else {
                    [gy, gz]
                }
            })
            .collect();
        let mut st = St {
            sd: OnceCell::new(),
            x,
            d: (tr.delta / l).clamp(self.dmin, self.dmax),
            k: (tr.kappa * l).clamp(self.kmin, self.kmax),
            g,
        };
        if matches!(self.spec.entry_constraint, PoseConstraint::Fixed) {
            st.x[0] = self.entry;
        }
        Some(st)
    }

    fn unscale(&self, st: &St) -> Trajectory {
        Trajectory {
            poses: st
                .x
                .iter()
                .map(|p| {
                    Isometry3::from_parts(
                        Translation3::from(self.o + p.translation.vector * self.l),
                        p.rotation,
                    )
                })
                .collect(),
            delta: st.d * self.l,
            kappa: st.k / self.l,
            dev: st
                .g
                .iter()
                .map(|g| [g[0] / self.l, g[1] / self.l])
                .collect(),
        }
    }
}

/// Solves one throw with the needle's curvature bounds `nb`, from `init` if given.
///
/// # Errors
/// [`PlanError::Solver`] if clarabel refuses the subproblem set-up.
pub(crate) fn solve(
    spec: &ThrowSpec,
    set: &Settings,
    nb: &NeedleBounds,
    init: Option<&Trajectory>,
) -> Result<SolveOutcome, PlanError> {
    let start = std::time::Instant::now();
    let delta = init.map_or_else(|| tangent_arc_length(spec) / set.steps as f64, |i| i.delta);
    let pb = Problem::new(spec, set, nb, delta);
    let mut st = match init.and_then(|i| pb.scale_traj(i)) {
        Some(s) => pb.rollout(&s),
        None => {
            // the tangent arc, or a shallower arc through both points if its merit is lower
            let mut best = pb.rollout(&pb.init_arc());
            let mut best_m = pb.merit(&best, set.penalty_initial);
            for cand in pb.init_sagitta_arcs() {
                let c = pb.rollout(&cand);
                let m = pb.merit(&c, set.penalty_initial);
                if m < best_m {
                    best = c;
                    best_m = m;
                }
            }
            best
        }
    };
    let mut mu = set.penalty_initial;
    let mut tau = set.trust_initial;
    let mut stats = SolveStats::default();
    let mut solver: Option<DefaultSolver<f64>> = None;
    let mut last_qp: Option<Qp> = None;
    let mut checked: Option<(St, Violations)> = None;
    let mut status = PlanStatus::MaxIterations;
    let tol = set.constraint_tolerance;
    let mut numerical = false;

    'penalty: loop {
        let mut level_done = false;
        let mut merit_x = pb.merit(&st, mu);
        while !level_done {
            if stats.iterations >= set.max_iterations || stats.qp_solves >= set.max_qp_solves {
                break 'penalty;
            }
            stats.iterations += 1;
            loop {
                if stats.qp_solves >= set.max_qp_solves {
                    break 'penalty;
                }
                let qp = pb.build_qp(&st, mu, tau);
                let reuse = last_qp.as_ref().is_some_and(|l| l.same_pattern(&qp));
                let ok = match solver.as_mut() {
                    Some(s) if reuse => {
                        s.update_P(&qp.p.nzval).is_ok()
                            && s.update_q(&qp.q).is_ok()
                            && s.update_A(&qp.a.nzval).is_ok()
                            && s.update_b(&qp.b).is_ok()
                    }
                    _ => false,
                };
                if !ok {
                    stats.solver_setups += 1;
                    solver = Some(
                        DefaultSolver::new(
                            &qp.p,
                            &qp.q,
                            &qp.a,
                            &qp.b,
                            &qp.cones,
                            clarabel_settings(),
                        )
                        .map_err(|e| PlanError::Solver {
                            message: e.to_string(),
                        })?,
                    );
                }
                let Some(s) = solver.as_mut() else {
                    return Err(PlanError::Solver {
                        message: "no solver".into(),
                    });
                };
                s.solve();
                stats.qp_solves += 1;
                stats.qp_time += s.solution.solve_time;
                last_qp = Some(qp.clone());
                let qs = s.solution.status;
                if !matches!(qs, SolverStatus::Solved | SolverStatus::AlmostSolved) {
                    // shrink and retry; give up when the region is tiny
                    tau *= set.trust_shrink;
                    if tau < set.trust_min {
                        numerical = true;
                        break 'penalty;
                    }
                    continue;
                }
                let x = s.solution.x.clone();
                let model = pb.model_merit(&st, &qp, &x, mu);
                let approx = merit_x - model;
                if trace() {
                    let trial = pb.rollout(&pb.apply(&st, &x));
                    eprintln!(
                        "it {} qp {} mu {mu:.1e} tau {tau:.2e} merit {merit_x:.6e} approx {approx:.3e} exact {:.3e} viol {:.3e} qp_iters {} qp_time {:.2}ms nnzA {} nnzL {} m {} n {} setups {}",
                        stats.iterations, stats.qp_solves, merit_x - pb.merit(&trial, mu), pb.violation_sum(&st), s.solution.iterations, s.solution.solve_time * 1e3, s.info.linsolver.nnzA, s.info.linsolver.nnzL, qp.b.len(), qp.q.len(), stats.solver_setups
                    );
                }
                if approx < set.min_improvement * merit_x.abs().max(1.0) {
                    level_done = true;
                    break;
                }
                let trial = pb.rollout(&pb.apply(&st, &x));
                let merit_trial = pb.merit(&trial, mu);
                let exact = merit_x - merit_trial;
                if exact / approx > set.accept_ratio {
                    st = trial;
                    merit_x = merit_trial;
                    tau = (tau * set.trust_expand).min(set.trust_max);
                    break;
                }
                tau *= set.trust_shrink;
                if tau < set.trust_min {
                    level_done = true;
                    break;
                }
            }
        }
        let v = pb.violations(&st);
        checked = Some((st.clone(), v));
        if v.max() <= tol {
            status = PlanStatus::Converged;
            break;
        }
        if stats.penalty_increases >= set.max_penalty_increases {
            status = PlanStatus::Infeasible;
            break;
        }
        mu *= set.penalty_growth;
        stats.penalty_increases += 1;
        tau = tau.max(set.trust_initial * 0.1);
    }
    stats.kinematic_residual_scp = (0..pb.t)
        .map(|t| {
            let e = pb.kin_residual(&st, t);
            (e.fixed_rows::<3>(0).amax() * pb.l).max(e.fixed_rows::<3>(3).amax())
        })
        .fold(0.0, f64::max);
    let rolled = pb.rollout(&st);
    // the iterate is kept rolled out, so the last level's check usually applies as it is
    let v = match checked {
        Some((c, v))
            if c.x == rolled.x && c.g == rolled.g && c.d == rolled.d && c.k == rolled.k =>
        {
            v
        }
        _ => pb.violations(&rolled),
    };
    if numerical && v.max() > tol {
        status = PlanStatus::NumericalError;
    } else if v.max() <= tol {
        status = PlanStatus::Converged;
    } else if status == PlanStatus::Converged {
        status = PlanStatus::Infeasible;
    }
    stats.violations = v;
    stats.penalty = mu;
    stats.solve_time = start.elapsed().as_secs_f64();
    Ok(SolveOutcome {
        traj: pb.unscale(&rolled),
        gamma: pb.gam.iter().map(|g| g / pb.l).collect(),
        status,
        stats,
    })
}

/// Length of the circular arc leaving the entry along its tangent and reaching the exit
/// position (m): the initial guess's length, used to evaluate a γ ramp given in metres.
pub(crate) fn tangent_arc_length(spec: &ThrowSpec) -> f64 {
    let c = spec.exit.translation.vector - spec.entry.translation.vector;
    let tan = spec.entry.rotation * Vector3::x();
    let phi = tan
        .cross(&c)
        .norm()
        .atan2(tan.dot(&c))
        .clamp(0.0, std::f64::consts::PI - 0.05);
    if phi < 1e-6 {
        c.norm()
    } else {
        c.norm() * phi / phi.sin()
    }
}

fn trace() -> bool {
    std::env::var_os("NEEDLE_PLANNER_TRACE").is_some()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::GammaSchedule;
    use nalgebra::Matrix6;

    fn spec() -> ThrowSpec {
        // entry at the origin going down (-z), exit 10 mm along +x going up
        let down =
            UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_basis_unchecked(&[
                -Vector3::z(),
                Vector3::x(),
                -Vector3::y(),
            ]));
        let up =
            UnitQuaternion::from_rotation_matrix(&nalgebra::Rotation3::from_basis_unchecked(&[
                Vector3::z(),
                -Vector3::x(),
                -Vector3::y(),
            ]));
        let mut s = ThrowSpec::new(
            Isometry3::from_parts(Translation3::new(0.0, 0.0, 0.0), down),
            Isometry3::from_parts(Translation3::new(0.01, 0.0, 0.0), up),
        );
        s.gamma = GammaSchedule::Linear { initial: 50.0 };
        s
    }

    #[test]
    fn analytic_and_numeric_jacobians_agree() {
        let s = spec();
        let set = Settings::default();
        let nb = NeedleBounds {
            kappa_min: 10.0,
            kappa_max: 500.0,
            arc_fraction: 0.5,
        };
        let pb = Problem::new(&s, &set, &nb, 1e-3);
        let mut st = pb.init_arc();
        // perturb so the residuals are not zero
        for (t, x) in st.x.iter_mut().enumerate() {
            let f = t as f64;
            *x *= se3_exp(&Vector6::new(
                0.01 * f.sin(),
                0.02,
                -0.01 * f,
                0.05,
                -0.1 * f.cos(),
                0.07,
            ));
        }
        for (t, g) in st.g.iter_mut().enumerate() {
            *g = [0.1 * t as f64, -0.2];
        }
        let set_fd = Settings {
            jacobians: JacobianMode::CentralDifference,
            ..Settings::default()
        };
        let pb_fd = Problem::new(&s, &set_fd, &nb, 1e-3);
        for t in [0, 5, 19] {
            let (a, b) = pb.step_jacobian(&st, t);
            let (fa, fb) = pb_fd.step_jacobian(&st, t);
            assert!((a - fa).amax() < 1e-6, "t={t}: A {a} vs {fa}");
            assert!((b - fb).amax() < 1e-6, "t={t}: B {b} vs {fb}");
        }
        // the propagated linearisation predicts the rolled-out poses of a small step
        for (t, g) in st.g.iter_mut().enumerate() {
            *g = [0.3 * pb.gam[t], -0.3 * pb.gam[t]];
        }
        let st = pb.rollout(&st);
        let phi = pb.propagate(&st);
        let mut z = vec![0.0; pb.nc];
        for (i, zi) in z.iter_mut().enumerate() {
            *zi = 1e-5 * ((i as f64) * 0.7).sin();
        }
        let moved = pb.rollout(&pb.apply(&st, &z));
        let zv = nalgebra::DVector::from_column_slice(&z);
        for t in [1, 7, 20] {
            let pred = &phi[t] * &zv;
            let act = se3_log(&(st.x[t].inverse() * moved.x[t]));
            let err = (Vector6::from_column_slice(pred.as_slice()) - act).amax();
            assert!(err < 1e-8, "t={t}: predicted {pred} actual {act}");
        }
    }

    #[test]
    fn csc_builder_matches_clarabel() {
        let rows = vec![0, 0, 1, 1, 1, 3, 3];
        let cols = vec![2, 0, 1, 2, 1, 0, 3];
        let vals = vec![1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0];
        let a = csc_from_row_ordered(4, 4, &rows, &cols, &vals);
        let b = CscMatrix::new_from_triplets(4, 4, rows, cols, vals);
        assert_eq!(a.colptr, b.colptr);
        assert_eq!(a.rowval, b.rowval);
        assert_eq!(a.nzval, b.nzval);
    }

    #[test]
    fn adjoint_inverse_is_consistent() {
        let x = se3_exp(&Vector6::new(0.1, 0.2, 0.3, 0.4, 0.5, 0.6));
        let m: Matrix6<f64> = adjoint(&x) * adjoint(&x.inverse());
        assert!((m - Matrix6::identity()).norm() < 1e-12);
    }
}
