//! Typed errors of the planner.

use crate::problem::{PlanStatus, Violations};

/// Everything that can go wrong when planning.
///
/// Bad input names the offending field; a problem without a plan says why, with the solver's
/// status and the worst constraint violations of the best trajectory it found.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum PlanError {
    /// An input field is out of its domain (NaN, negative length, too few points, ...).
    #[error("invalid input `{field}`: {reason}")]
    InvalidInput {
        /// Path of the field, e.g. `spline[2].z` or `pitch`.
        field: String,
        /// What is wrong with it.
        reason: String,
    },
    /// A solver setting is out of its domain.
    #[error("invalid setting `{field}`: {reason}")]
    InvalidSettings {
        /// Name of the setting.
        field: &'static str,
        /// What is wrong with it.
        reason: String,
    },
    /// A stay-out zone could not be built.
    #[error("invalid stay-out zone: {reason}")]
    InvalidZone {
        /// What is wrong with it.
        reason: &'static str,
    },
    /// No needle of the catalogue reaches the requested suture depth.
    #[error(
        "field `{field}`: depth {depth} m is beyond what any catalogue needle reaches \
         (deepest {deepest} m for chord {chord} m)"
    )]
    DepthUnreachable {
        /// The input field holding the depth.
        field: &'static str,
        /// Requested depth below the tissue surface, m (including the safety margin).
        depth: f64,
        /// Deepest depth any catalogue needle reaches with this chord, m.
        deepest: f64,
        /// Entry–exit distance, m.
        chord: f64,
    },
    /// Proven: the entry and exit are farther apart than any catalogue needle's usable length
    /// (its length minus the two grips; with `γ = 0` the chord of that arc) can span.
    #[error(
        "field `{field}`: entry and exit are {chord} m apart; no catalogue needle spans that \
         (at most {span} m: {why})"
    )]
    BiteTooWide {
        /// The input field at fault.
        field: &'static str,
        /// Entry–exit distance, m.
        chord: f64,
        /// Largest entry–exit distance any catalogue needle can join, m.
        span: f64,
        /// How `span` follows.
        why: String,
    },
    /// Proven: a convex obstacle covers every path from the entry to the exit that a catalogue
    /// needle is long enough for (a certificate: see [`crate::certificate`]).
    #[error("field `{field}`: throw {throw}: {reason}")]
    ObstacleCoversBite {
        /// The obstacle, e.g. `obstacles[1]`.
        field: String,
        /// Throw index along the wound.
        throw: usize,
        /// What covers what.
        reason: String,
    },
    /// The planner found no plan and has no proof that none exists: what it tried, and the
    /// worst constraint violations of the best trajectory.
    #[error(
        "not converged: no plan satisfies every constraint after {} attempt(s) ({}); best \
         trajectory's worst violations {violations:?}",
        tried.len(),
        tried.join("; ")
    )]
    NotConverged {
        /// The attempts, in order (what was changed, how it ended).
        tried: Vec<String>,
        /// Worst violation of each constraint group of the best trajectory found.
        violations: Violations,
    },
    /// The optimisation ended without a plan that satisfies every constraint.
    #[error("no plan: solver ended with {status:?}; worst violations {violations:?}")]
    NoPlan {
        /// How the solver ended.
        status: PlanStatus,
        /// Worst violation of each constraint group of the best trajectory found.
        violations: Violations,
    },
    /// The convex solver (clarabel) refused the subproblem.
    #[error("convex solver set-up failed: {message}")]
    Solver {
        /// The solver's message.
        message: String,
    },
    /// One throw of a multi-throw plan has no plan.
    #[error("throw {throw}: {source}")]
    ThrowFailed {
        /// Index of the throw along the wound (0 = first).
        throw: usize,
        /// Why.
        source: Box<PlanError>,
    },
    /// A re-plan was asked for at a step outside the plan.
    #[error("re-plan step {step} is outside the plan's {steps} steps")]
    StepOutOfRange {
        /// Requested step.
        step: usize,
        /// Steps in the plan.
        steps: usize,
    },
}

/// Largest magnitude any input value may have (SI: a million metres, or 1/m): beyond it the
/// geometry's floating-point arithmetic overflows, and no wound is that size.
pub const MAX_MAGNITUDE: f64 = 1e6;

/// Checks that `v` is finite and at most [`MAX_MAGNITUDE`] in magnitude, naming `field`
/// otherwise.
pub(crate) fn finite(field: &str, v: f64) -> Result<f64, PlanError> {
    if !v.is_finite() {
        Err(PlanError::InvalidInput {
            field: field.to_string(),
            reason: format!("{v} is not a finite number"),
        })
    } else if v.abs() > MAX_MAGNITUDE {
        Err(PlanError::InvalidInput {
            field: field.to_string(),
            reason: format!("{v} is beyond +-{MAX_MAGNITUDE:e} (SI units)"),
        })
    } else {
        Ok(v)
    }
}

/// Checks that `v` is finite and strictly positive.
pub(crate) fn positive(field: &str, v: f64) -> Result<f64, PlanError> {
    finite(field, v)?;
    if v > 0.0 {
        Ok(v)
    } else {
        Err(PlanError::InvalidInput {
            field: field.to_string(),
            reason: format!("{v} must be > 0"),
        })
    }
}

/// Checks that `v` is finite and not negative.
pub(crate) fn non_negative(field: &str, v: f64) -> Result<f64, PlanError> {
    finite(field, v)?;
    if v >= 0.0 {
        Ok(v)
    } else {
        Err(PlanError::InvalidInput {
            field: field.to_string(),
            reason: format!("{v} must be >= 0"),
        })
    }
}
