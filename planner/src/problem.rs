//! Problem, settings and result types of one throw (the report's SPP, eqs. 4.1–4.7).
//!
//! All quantities are SI (m, rad, 1/m) in the world (wound) frame; poses are needle **tip**
//! poses (see the crate docs for the frame convention).

use std::time::Duration;

use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};

use crate::error::{finite, non_negative, positive, PlanError};
use crate::needle::{NeedleCatalogue, NeedleSpec};
use crate::zones::StayOutZone;

/// How tightly the first (or last) pose of the trajectory must match its target pose:
/// the ε-ball of eq. 4.6, as a box on the components of the pose error.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum PoseConstraint {
    /// Only the tip position: `|p - p_target|_∞ ≤ tolerance` (m).
    Position {
        /// Box half-width per axis, m.
        tolerance: f64,
    },
    /// Position and orientation: `|p - p_target|_∞ ≤ position_tolerance` (m) and every
    /// component of `log(R_targetᵀ R)` within `orientation_tolerance` (rad). With the target's
    /// `x` axis orthogonal to the tissue this is the orthogonal-entry (exit) constraint.
    Pose {
        /// Box half-width per axis, m.
        position_tolerance: f64,
        /// Box half-width per rotation-vector component, rad.
        orientation_tolerance: f64,
    },
    /// The pose is given (a measured pose when re-planning): the trajectory starts exactly there.
    Fixed,
}

impl PoseConstraint {
    fn validate(&self, field: &str) -> Result<(), PlanError> {
        match *self {
            PoseConstraint::Position { tolerance } => {
                positive(&format!("{field}.tolerance"), tolerance)?;
            }
            PoseConstraint::Pose {
                position_tolerance,
                orientation_tolerance,
            } => {
                positive(&format!("{field}.position_tolerance"), position_tolerance)?;
                positive(
                    &format!("{field}.orientation_tolerance"),
                    orientation_tolerance,
                )?;
            }
            PoseConstraint::Fixed => {}
        }
        Ok(())
    }
}

/// The bound `γ_t` (1/m) on the curvature deviation `|γ̄_t|` at each step (eq. 4.3);
/// monotonically non-increasing in `t`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum GammaSchedule {
    /// `γ_t = 0`: the path follows the needle's natural curvature exactly.
    Zero,
    /// `γ_t = initial · (1 - t/T)`, decreasing linearly to 0 at the exit.
    Linear {
        /// `γ_0`, 1/m.
        initial: f64,
    },
    /// The report's monotone `γ_t` with an end value: `start` at the entry, falling linearly
    /// to `end` over the first `ramp_length` metres of path (`None`: over the whole path, so
    /// `end` is reached at the exit), then `end`. With `end = 0` and no ramp length this is
    /// [`GammaSchedule::Linear`].
    Ramp {
        /// `γ` at the entry, 1/m.
        start: f64,
        /// `γ` after the ramp, 1/m (`<= start`).
        end: f64,
        /// Path length of the ramp, m (`None`: the whole path).
        ramp_length: Option<f64>,
    },
    /// Explicit values for `t = 0..T-1` (1/m), non-increasing; the last value repeats if the
    /// plan has more steps.
    Custom(Vec<f64>),
}

impl GammaSchedule {
    /// The bounds `γ_t` for `t = 0..steps` (1/m) of a plan with step length `step_length`
    /// (m; only [`GammaSchedule::Ramp`] with a ramp length depends on it): `γ_t` is the
    /// schedule's value at the start of step `t`.
    pub fn bounds_for(&self, steps: usize, step_length: f64) -> Vec<f64> {
        match self {
            GammaSchedule::Zero => vec![0.0; steps],
            GammaSchedule::Linear { initial } => (0..steps)
                .map(|t| initial * (1.0 - t as f64 / steps as f64))
                .collect(),
            GammaSchedule::Ramp {
                start,
                end,
                ramp_length,
            } => (0..steps)
                .map(|t| {
                    let f = match ramp_length {
                        Some(r) if *r > 0.0 => (t as f64 * step_length / r).min(1.0),
                        Some(_) => 1.0,
                        None => t as f64 / steps as f64,
                    };
                    start + (end - start) * f
                })
                .collect(),
            GammaSchedule::Custom(v) => (0..steps)
                .map(|t| v.get(t).or(v.last()).copied().unwrap_or(0.0))
                .collect(),
        }
    }

    /// The bounds `γ_t` for `t = 0..steps` (1/m); a ramp given in metres is taken at a step
    /// length of `1 / steps` of a 1 m path (use [`GammaSchedule::bounds_for`] with the plan's
    /// step length instead).
    pub fn bounds(&self, steps: usize) -> Vec<f64> {
        self.bounds_for(steps, 1.0 / steps.max(1) as f64)
    }

    /// Whether the bounds depend on the step length.
    pub fn depends_on_step_length(&self) -> bool {
        matches!(
            self,
            GammaSchedule::Ramp {
                ramp_length: Some(_),
                ..
            }
        )
    }

    /// Whether every bound is zero (the natural arc only).
    pub fn is_zero(&self) -> bool {
        match self {
            GammaSchedule::Zero => true,
            GammaSchedule::Linear { initial } => *initial == 0.0,
            GammaSchedule::Ramp { start, .. } => *start == 0.0,
            GammaSchedule::Custom(v) => v.iter().all(|g| *g == 0.0),
        }
    }

    /// The schedule shifted by `offset` steps (for re-planning from step `offset` of a plan
    /// with `steps` steps of `step_length`).
    pub fn shifted(&self, offset: usize, steps: usize, step_length: f64) -> GammaSchedule {
        let all = self.bounds_for(steps, step_length);
        GammaSchedule::Custom(all.into_iter().skip(offset).collect())
    }

    /// Checks the values (finite, `>= 0`, non-increasing), naming the field under `field`.
    ///
    /// # Errors
    /// [`PlanError::InvalidInput`].
    pub fn validate_as(&self, field: &str) -> Result<(), PlanError> {
        match self {
            GammaSchedule::Zero => Ok(()),
            GammaSchedule::Linear { initial } => {
                non_negative(&format!("{field}.initial"), *initial)?;
                Ok(())
            }
            GammaSchedule::Ramp {
                start,
                end,
                ramp_length,
            } => {
                non_negative(&format!("{field}.start"), *start)?;
                non_negative(&format!("{field}.end"), *end)?;
                if let Some(r) = ramp_length {
                    non_negative(&format!("{field}.ramp_length"), *r)?;
                }
                if end > start {
                    return Err(PlanError::InvalidInput {
                        field: format!("{field}.end"),
                        reason: format!(
                            "{end} 1/m is above start {start} 1/m: gamma_t must be \
                             monotonically non-increasing"
                        ),
                    });
                }
                Ok(())
            }
            GammaSchedule::Custom(v) => {
                for (i, g) in v.iter().enumerate() {
                    non_negative(&format!("{field}[{i}]"), *g)?;
                    if i > 0 && *g > v[i - 1] {
                        return Err(PlanError::InvalidInput {
                            field: format!("{field}[{i}]"),
                            reason: "gamma_t must be monotonically non-increasing".into(),
                        });
                    }
                }
                Ok(())
            }
        }
    }

    fn validate(&self) -> Result<(), PlanError> {
        self.validate_as("gamma")
    }
}

/// Which needle the plan uses.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub enum NeedleModel {
    /// Optimise the curvature continuously within `[1/max_radius, 1/min_radius]`, with the
    /// length constraint (4.4) for a needle of `arc_fraction` of a circle.
    Continuous {
        /// Fraction of a circle (3/8 → 0.375).
        arc_fraction: f64,
        /// Smallest radius allowed, m.
        min_radius: f64,
        /// Largest radius allowed, m.
        max_radius: f64,
    },
    /// A given needle: its curvature is fixed.
    Fixed(NeedleSpec),
    /// Optimise continuously over the catalogue's radius range, then pick the catalogue needle
    /// closest to the optimum that is long enough, and re-plan with it (see
    /// [`NeedleChoice`]).
    Catalogue(NeedleCatalogue),
}

impl NeedleModel {
    fn validate(&self) -> Result<(), PlanError> {
        match self {
            NeedleModel::Continuous {
                arc_fraction,
                min_radius,
                max_radius,
            } => {
                positive("needle.arc_fraction", *arc_fraction)?;
                positive("needle.min_radius", *min_radius)?;
                positive("needle.max_radius", *max_radius)?;
                if min_radius > max_radius || *arc_fraction > 1.0 {
                    return Err(PlanError::InvalidInput {
                        field: "needle".into(),
                        reason: "need min_radius <= max_radius and arc_fraction <= 1".into(),
                    });
                }
            }
            NeedleModel::Fixed(n) => {
                positive("needle.radius", n.radius)?;
                positive("needle.arc_fraction", n.arc_fraction)?;
            }
            NeedleModel::Catalogue(c) => {
                c.validate("needle.catalogue")?;
                if c.needles().is_empty() {
                    return Err(PlanError::InvalidInput {
                        field: "needle.catalogue".into(),
                        reason: "the catalogue holds no needle".into(),
                    });
                }
            }
        }
        Ok(())
    }
}

/// One throw: the inputs of the SPP problem.
#[derive(Debug, Clone)]
pub struct ThrowSpec {
    /// Target tip pose at the entry point (world frame, m). Its `x` axis is the desired
    /// insertion direction (orthogonal to the tissue), `z` the desired needle-plane normal.
    pub entry: Isometry3<f64>,
    /// Target tip pose at the exit point; `x` the desired exit direction.
    pub exit: Isometry3<f64>,
    /// Constraint on the first pose (ε-ball, eq. 4.6).
    pub entry_constraint: PoseConstraint,
    /// Constraint on the last pose.
    pub exit_constraint: PoseConstraint,
    /// Curvature deviation bounds γ_t.
    pub gamma: GammaSchedule,
    /// Schedules the planner may use instead, in order, when `gamma` has no plan (steered
    /// paths where the asked-for one does not fit; default none). The plan's `spec.gamma` is
    /// the schedule used, and its `notes` say so.
    pub gamma_fallbacks: Vec<GammaSchedule>,
    /// Needle model.
    pub needle: NeedleModel,
    /// Length `l_g` the grippers need to hold the needle at each end, m (eq. 4.4).
    pub grip_length: f64,
    /// Safety margin `d_s` to the stay-out zones, m (eq. 4.5).
    pub safety_margin: f64,
    /// Convex stay-out zones.
    pub zones: Vec<StayOutZone>,
    /// Needle length already inside the tissue before the first pose, m (non-zero when
    /// re-planning mid-insertion; counts against the needle length constraint).
    pub inserted_length: f64,
}

impl ThrowSpec {
    /// A throw between `entry` and `exit` with the report's trajectory-2 constraints:
    /// orthogonal entry (full pose within 0.1 mm and 0.01 rad), exit position within 0.1 mm,
    /// `γ_t` decreasing linearly from `4 / chord` (chord = entry–exit distance) to 0, the
    /// default catalogue, 3 mm grip, 0.5 mm margin, no zones.
    ///
    /// (With γ = 0 and orthogonal entry *and* exit the path is a semicircle of the chord,
    /// which no needle of at most half a circle can cover with grip length left over.)
    pub fn new(entry: Isometry3<f64>, exit: Isometry3<f64>) -> Self {
        let chord = (exit.translation.vector - entry.translation.vector).norm();
        let gamma0 = if chord > 0.0 && chord.is_finite() {
            4.0 / chord
        } else {
            0.0
        };
        Self {
            entry,
            exit,
            entry_constraint: PoseConstraint::Pose {
                position_tolerance: 1e-4,
                orientation_tolerance: 1e-2,
            },
            exit_constraint: PoseConstraint::Position { tolerance: 1e-4 },
            gamma: GammaSchedule::Linear { initial: gamma0 },
            gamma_fallbacks: Vec::new(),
            needle: NeedleModel::Catalogue(NeedleCatalogue::default()),
            grip_length: 0.003,
            safety_margin: 0.0005,
            zones: Vec::new(),
            inserted_length: 0.0,
        }
    }

    /// Checks every field.
    ///
    /// # Errors
    /// [`PlanError::InvalidInput`] naming the first bad field.
    pub fn validate(&self) -> Result<(), PlanError> {
        for (name, pose) in [("entry", &self.entry), ("exit", &self.exit)] {
            let t = pose.translation.vector;
            let q = pose.rotation.quaternion().coords;
            for (i, c) in t.iter().chain(q.iter()).enumerate() {
                finite(&format!("{name}[{i}]"), *c)?;
            }
        }
        let chord = (self.exit.translation.vector - self.entry.translation.vector).norm();
        if chord < 1e-6 {
            return Err(PlanError::InvalidInput {
                field: "exit".into(),
                reason: format!("entry and exit are {chord} m apart (need >= 1 um)"),
            });
        }
        self.entry_constraint.validate("entry_constraint")?;
        self.exit_constraint.validate("exit_constraint")?;
        self.gamma.validate()?;
        for (i, g) in self.gamma_fallbacks.iter().enumerate() {
            g.validate_as(&format!("gamma_fallbacks[{i}]"))?;
        }
        self.needle.validate()?;
        non_negative("grip_length", self.grip_length)?;
        non_negative("safety_margin", self.safety_margin)?;
        non_negative("inserted_length", self.inserted_length)?;
        Ok(())
    }
}

/// How gradients of the kinematic constraints are computed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum JacobianMode {
    /// Closed-form Lie-group Jacobians (default).
    Analytic,
    /// Centred finite differences, as the report does (slower; a cross-check).
    CentralDifference,
}

/// Solver settings; build with [`Settings::builder`] (validated) or use [`Settings::default`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Settings {
    /// Number of steps `T` (the trajectory has `T + 1` poses).
    pub steps: usize,
    /// `α_Δ`: weight of the path length `TΔ` (per unit of entry–exit distance).
    pub weight_length: f64,
    /// `α_I`: weight of the entry-orthogonality cost `C_I = |t_0 - t_entry|²`.
    pub weight_entry: f64,
    /// Weight of `Σ|γ̄_t|²` (keeps the curvature deviation small when it is free).
    pub weight_deviation: f64,
    /// SCP iterations (convexifications) at most, over all penalty levels.
    pub max_iterations: usize,
    /// Convex subproblems solved at most.
    pub max_qp_solves: usize,
    /// Initial trust-region size (in units of the entry–exit distance for translations,
    /// rad for rotations).
    pub trust_initial: f64,
    /// Smallest trust region before the SCP stops at a penalty level.
    pub trust_min: f64,
    /// Largest trust region.
    pub trust_max: f64,
    /// Trust-region shrink factor on a rejected step (0 < · < 1).
    pub trust_shrink: f64,
    /// Trust-region expansion factor on an accepted step (≥ 1).
    pub trust_expand: f64,
    /// Accept a step when actual / predicted merit improvement exceeds this.
    pub accept_ratio: f64,
    /// Initial ℓ1 penalty weight `μ`.
    pub penalty_initial: f64,
    /// Penalty growth factor when constraints are still violated.
    pub penalty_growth: f64,
    /// How many times the penalty may grow.
    pub max_penalty_increases: usize,
    /// Constraint tolerance (m for lengths, rad for angles, 1/m for curvature).
    pub constraint_tolerance: f64,
    /// Stop a penalty level when the predicted improvement falls below this (relative).
    pub min_improvement: f64,
    /// Kinematic Jacobians.
    pub jacobians: JacobianMode,
    /// Step of the centred differences (relative units).
    pub fd_step: f64,
    /// Points per step used to verify the swept path against the zones.
    pub sweep_samples: usize,
}

impl Default for Settings {
    fn default() -> Self {
        Self {
            steps: 20,
            weight_length: 1.0,
            weight_entry: 0.1,
            weight_deviation: 1e-4,
            max_iterations: 60,
            max_qp_solves: 150,
            trust_initial: 0.3,
            trust_min: 1e-5,
            trust_max: 1.0,
            trust_shrink: 0.1,
            trust_expand: 1.5,
            accept_ratio: 0.25,
            penalty_initial: 2.0,
            penalty_growth: 10.0,
            max_penalty_increases: 4,
            constraint_tolerance: 1e-6,
            min_improvement: 1e-3,
            jacobians: JacobianMode::Analytic,
            fd_step: 1e-6,
            sweep_samples: 16,
        }
    }
}

impl Settings {
    /// A builder starting from the defaults.
    pub fn builder() -> SettingsBuilder {
        SettingsBuilder(Settings::default())
    }

    /// Checks every setting.
    ///
    /// # Errors
    /// [`PlanError::InvalidSettings`] naming the first bad setting.
    pub fn validate(&self) -> Result<(), PlanError> {
        let bad = |field: &'static str, reason: &str| {
            Err(PlanError::InvalidSettings {
                field,
                reason: reason.to_string(),
            })
        };
        let pos = |v: f64| v.is_finite() && v > 0.0;
        let nonneg = |v: f64| v.is_finite() && v >= 0.0;
        if !(2..=500).contains(&self.steps) {
            return bad("steps", "must be in 2..=500");
        }
        if !pos(self.weight_length) {
            return bad("weight_length", "must be finite and > 0");
        }
        if !nonneg(self.weight_entry) {
            return bad("weight_entry", "must be finite and >= 0");
        }
        if !nonneg(self.weight_deviation) {
            return bad("weight_deviation", "must be finite and >= 0");
        }
        if self.max_iterations == 0 {
            return bad("max_iterations", "must be >= 1");
        }
        if self.max_qp_solves == 0 {
            return bad("max_qp_solves", "must be >= 1");
        }
        if !(pos(self.trust_min) && self.trust_min <= self.trust_initial) {
            return bad("trust_min", "must be > 0 and <= trust_initial");
        }
        if !(pos(self.trust_max) && self.trust_initial <= self.trust_max) {
            return bad("trust_max", "must be >= trust_initial");
        }
        if !(self.trust_shrink > 0.0 && self.trust_shrink < 1.0) {
            return bad("trust_shrink", "must be in (0, 1)");
        }
        if !(self.trust_expand.is_finite() && self.trust_expand >= 1.0) {
            return bad("trust_expand", "must be >= 1");
        }
        if !(self.accept_ratio > 0.0 && self.accept_ratio < 1.0) {
            return bad("accept_ratio", "must be in (0, 1)");
        }
        if !pos(self.penalty_initial) {
            return bad("penalty_initial", "must be finite and > 0");
        }
        if !(self.penalty_growth.is_finite() && self.penalty_growth > 1.0) {
            return bad("penalty_growth", "must be > 1");
        }
        if !pos(self.constraint_tolerance) {
            return bad("constraint_tolerance", "must be finite and > 0");
        }
        if !pos(self.min_improvement) {
            return bad("min_improvement", "must be finite and > 0");
        }
        if !(pos(self.fd_step) && self.fd_step < 1e-2) {
            return bad("fd_step", "must be in (0, 1e-2)");
        }
        if self.sweep_samples == 0 {
            return bad("sweep_samples", "must be >= 1");
        }
        Ok(())
    }
}

/// Builder of [`Settings`]; `build()` validates.
#[derive(Debug, Clone)]
pub struct SettingsBuilder(Settings);

/// One builder method per setting: `name: type => "doc"`.
macro_rules! setters {
    ($($name:ident: $t:ty => $doc:literal),* $(,)?) => {
        $(
            #[doc = $doc]
            pub fn $name(mut self, v: $t) -> Self {
                self.0.$name = v;
                self
            }
        )*
    };
}

impl SettingsBuilder {
    setters! {
        steps: usize => "Number of steps `T`.",
        weight_length: f64 => "`α_Δ`, weight of the path length.",
        weight_entry: f64 => "`α_I`, weight of the entry-orthogonality cost.",
        weight_deviation: f64 => "Weight of `Σ|γ̄_t|²`.",
        max_iterations: usize => "SCP iterations at most.",
        max_qp_solves: usize => "Convex subproblems at most.",
        trust_initial: f64 => "Initial trust region.",
        trust_min: f64 => "Smallest trust region.",
        trust_max: f64 => "Largest trust region.",
        trust_shrink: f64 => "Shrink factor.",
        trust_expand: f64 => "Expansion factor.",
        accept_ratio: f64 => "Acceptance ratio.",
        penalty_initial: f64 => "Initial penalty `μ`.",
        penalty_growth: f64 => "Penalty growth factor.",
        max_penalty_increases: usize => "Penalty increases at most.",
        constraint_tolerance: f64 => "Constraint tolerance (m, rad).",
        min_improvement: f64 => "Relative improvement that stops a penalty level.",
        jacobians: JacobianMode => "Kinematic Jacobian mode.",
        fd_step: f64 => "Finite-difference step.",
        sweep_samples: usize => "Samples per step for swept checking.",
    }

    /// Validates and returns the settings.
    ///
    /// # Errors
    /// [`PlanError::InvalidSettings`] naming the first bad setting.
    pub fn build(self) -> Result<Settings, PlanError> {
        self.0.validate()?;
        Ok(self.0)
    }
}

/// How the optimisation ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub enum PlanStatus {
    /// Every constraint holds within tolerance.
    Converged,
    /// Iteration or QP-solve limit reached with constraints still violated.
    MaxIterations,
    /// The penalty reached its limit with constraints still violated: no plan found.
    Infeasible,
    /// The convex solver failed numerically.
    NumericalError,
}

/// Worst violation of each constraint group (0 when satisfied).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
pub struct Violations {
    /// Largest component of the kinematic residual `log(...)^∨` (m or rad).
    pub kinematic: f64,
    /// Largest excess of the entry pose error over its ε-box (m or rad).
    pub entry: f64,
    /// Largest excess of the exit pose error over its ε-box (m or rad).
    pub exit: f64,
    /// Excess of `TΔ + 2 l_g + inserted - L_needle` (m).
    pub needle_length: f64,
    /// Largest `d_s - sd` over densely resampled arcs between poses (m).
    pub collision: f64,
    /// Largest excess of `|γ̄_t|` over `γ_t` (1/m).
    pub gamma: f64,
}

impl Violations {
    /// The worst of all groups.
    pub fn max(&self) -> f64 {
        [
            self.kinematic,
            self.entry,
            self.exit,
            self.needle_length,
            self.collision,
            self.gamma,
        ]
        .into_iter()
        .fold(0.0, f64::max)
    }
}

/// Statistics of a solve.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct SolveStats {
    /// SCP iterations (convexifications).
    pub iterations: usize,
    /// Convex subproblems solved.
    pub qp_solves: usize,
    /// Clarabel solvers set up: one per new sparsity pattern of the subproblem (the set of
    /// collision rows the trust region can reach); the other solves update the previous
    /// solver in place.
    #[serde(default)]
    pub solver_setups: usize,
    /// Time inside clarabel's `solve`, s (statistics only).
    #[serde(default)]
    pub qp_time: f64,
    /// Times the penalty grew.
    pub penalty_increases: usize,
    /// Final penalty weight.
    pub penalty: f64,
    /// Wall time spent, s (statistics only; no logic depends on it).
    pub solve_time: f64,
    /// Largest kinematic residual of the SCP iterate before the final roll-out (m or rad).
    pub kinematic_residual_scp: f64,
    /// Worst violations of the returned plan.
    pub violations: Violations,
}

impl SolveStats {
    /// The solve time as a [`Duration`].
    pub fn duration(&self) -> Duration {
        Duration::from_secs_f64(self.solve_time.max(0.0))
    }
}

/// Why a catalogue needle was chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct NeedleChoice {
    /// The needle chosen.
    pub needle: NeedleSpec,
    /// Radius of the continuous optimum, m.
    pub optimal_radius: f64,
    /// Needle length the continuous plan needs (`TΔ + 2 l_g`), m.
    pub required_length: f64,
    /// Needles tried, in order, with the status of their fixed-curvature re-plan.
    pub tried: Vec<(NeedleSpec, PlanStatus)>,
    /// A sentence for people.
    pub reason: String,
}

/// The plan of one throw.
#[derive(Debug, Clone)]
pub struct ThrowPlan {
    /// Tip poses `X_0..X_T` (world frame, m); kinematically consistent:
    /// `X_{t+1} = X_t · exp([Δ,0,0, 0, Δγ̄ʸ_t, Δ(κ+γ̄ᶻ_t)])`.
    pub poses: Vec<Isometry3<f64>>,
    /// Step length `Δ`, m.
    pub step_length: f64,
    /// Needle curvature `κ`, 1/m.
    pub curvature: f64,
    /// Curvature deviations `γ̄_t = (about y, about z)` per step, 1/m.
    pub deviations: Vec<[f64; 2]>,
    /// The bounds `γ_t` used, 1/m.
    pub gamma_bounds: Vec<f64>,
    /// The needle (the fixed or chosen one; for a continuous plan radius `1/κ`).
    pub needle: NeedleSpec,
    /// Why this catalogue needle, when one was chosen.
    pub needle_choice: Option<NeedleChoice>,
    /// Trajectory length `TL = TΔ`, m.
    pub trajectory_length: f64,
    /// Swept needle volume measure `SNV = Σ_t Δ|γ̄_t| · tΔ` (rad·m).
    pub swept_volume: f64,
    /// How the solve ended.
    pub status: PlanStatus,
    /// Statistics.
    pub stats: SolveStats,
    /// Index of `poses[0]` in the original plan (non-zero for a re-plan).
    pub start_step: usize,
    /// The problem this plan solves (used by re-planning); its `gamma` is the schedule used.
    pub spec: ThrowSpec,
    /// What the planner changed from the problem it was given to find this plan (a steered
    /// γ schedule from `gamma_fallbacks`); empty when it planned as asked.
    pub notes: Vec<String>,
}

impl ThrowPlan {
    /// Number of steps `T`.
    pub fn steps(&self) -> usize {
        self.poses.len().saturating_sub(1)
    }

    /// The twist of step `t` (tip frame, `[v; ω]`, m and rad).
    pub fn step_twist(&self, t: usize) -> nalgebra::Vector6<f64> {
        let g = self.deviations.get(t).copied().unwrap_or([0.0, 0.0]);
        crate::scp::step_twist(self.step_length, self.curvature, g)
    }

    /// Tip pose at path length `s` (m) from `poses[0]`, following the planned arcs (clamped to
    /// the plan).
    pub fn pose_at(&self, s: f64) -> Isometry3<f64> {
        let t_max = self.steps();
        if t_max == 0 || self.step_length <= 0.0 {
            return self
                .poses
                .first()
                .copied()
                .unwrap_or_else(Isometry3::identity);
        }
        let x = (s / self.step_length).clamp(0.0, t_max as f64);
        let t = (x.floor() as usize).min(t_max - 1);
        let frac = x - t as f64;
        self.poses[t] * crate::lie::se3_exp(&(self.step_twist(t) * frac))
    }
}
