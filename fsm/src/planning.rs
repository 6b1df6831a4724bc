//! What the state machine needs from a needle path planner: the [`ThrowPlanner`] trait, the
//! surgeon's input ([`SurgeonInput`]) and the plan of one throw ([`ThrowPlan`]).
//!
//! Every pose here is in the **world frame `W`**, which is the left camera frame of the stereo pair
//! (OpenCV convention, metres): the tissue phantom is registered in it, the tracker reports in it,
//! and the state machine maps it to each arm's base frame through the camera-to-robot
//! registration. Tip poses follow the needle point-frame convention of [`mts_hal::needle`]
//! (`x` forward tangent, `y` towards the centre of curvature, `z` the needle plane's normal).
//!
//! The real planner (`needle-planner`, sequential convex programming over SE(3)) is wrapped by
//! the adapter in `adapters::planner`; [`crate::ArcPlanner`] is a small geometric planner
//! (the needle's natural arc through each throw's entry and exit) for tests and as a fallback.
//! Both take the throws' entry and exit points from `needle-planner`'s one throw placement
//! ([`SurgeonInput::suture_row`]).

use mts_hal::SutureNeedle;
use nalgebra::{Isometry3, Point3, Vector3};
use serde::{Deserialize, Serialize};

/// The surgeon's specification of the suture (Figure 6.1, first box).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SurgeonInput {
    /// Points along the wound (its centre line on the tissue surface), world frame, m, in the
    /// order the throws are placed. At least two.
    pub wound_path: Vec<Point3<f64>>,
    /// Suture width: distance between entry and exit points across the wound, m.
    pub width: f64,
    /// Suture depth below the tissue surface, m.
    pub depth: f64,
    /// Suture pitch: distance between consecutive throws along the wound, m.
    pub pitch: f64,
    /// Outward normal of the tissue surface (towards the cameras), world frame. Need not be
    /// unit length.
    pub surface_normal: Vector3<f64>,
    /// Number of throws; `None` lets the planner derive it from the wound length and the pitch.
    pub throws: Option<usize>,
}

impl SurgeonInput {
    /// Checks the input for obviously unusable values.
    ///
    /// # Errors
    /// [`PlanError::InvalidInput`] naming the first bad field.
    pub fn validate(&self) -> Result<(), PlanError> {
        let bad = |field: &'static str, reason: &str| PlanError::InvalidInput {
            field,
            reason: reason.to_string(),
        };
        if self.wound_path.len() < 2 {
            return Err(bad("wound_path", "needs at least two points"));
        }
        if self
            .wound_path
            .iter()
            .any(|p| !p.coords.iter().all(|v| v.is_finite()))
        {
            return Err(bad("wound_path", "has a non-finite point"));
        }
        for (field, v) in [
            ("width", self.width),
            ("depth", self.depth),
            ("pitch", self.pitch),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return Err(bad(field, "must be finite and positive"));
            }
        }
        let n = self.surface_normal.norm();
        if !(n.is_finite() && n > 1e-9) {
            return Err(bad("surface_normal", "must be a finite non-zero vector"));
        }
        if self.throws == Some(0) {
            return Err(bad("throws", "must be at least one"));
        }
        Ok(())
    }

    /// Length of the wound polyline, m.
    pub fn wound_length(&self) -> f64 {
        self.wound_path
            .windows(2)
            .map(|w| (w[1] - w[0]).norm())
            .sum()
    }

    /// The row of throws this input asks for, with a wound opening of `opening` m (its
    /// stay-out volume). Its [`needle_planner::SutureRow::wound`] and
    /// [`needle_planner::throw_specs`] place the throws: every planner of the state machine
    /// takes its entry and exit points from there.
    ///
    /// # Errors
    /// [`PlanError::InvalidInput`] naming the first bad field.
    pub fn suture_row(&self, opening: f64) -> Result<needle_planner::SutureRow, PlanError> {
        self.validate()?;
        Ok(needle_planner::SutureRow {
            centre_line: self.wound_path.iter().map(|p| [p.x, p.y, p.z]).collect(),
            surface_normal: self.surface_normal.into(),
            bite_width: self.width,
            depth: self.depth,
            opening,
            pitch: self.pitch,
            throws: self.throws,
        })
    }
}

/// The plan of one throw: entry and exit poses and the needle-tip trajectory between them.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ThrowPlan {
    /// Index of the throw along the wound, from 0.
    pub index: usize,
    /// Planned tip pose at the entry point `P_i`, world frame.
    pub entry: Isometry3<f64>,
    /// Planned tip pose at the exit point `P_f`, world frame.
    pub exit: Isometry3<f64>,
    /// Tip poses `X_0 … X_T`, world frame, `X_0` at the entry; the last poses lie beyond the exit
    /// so that enough needle protrudes to re-grasp.
    pub tip_path: Vec<Isometry3<f64>>,
    /// The needle the plan was made for (the planner may choose its size).
    pub needle: SutureNeedle,
}

impl ThrowPlan {
    /// Index of the first trajectory pose at or past the exit point (the tip has emerged), or the
    /// last index if none is.
    pub fn exit_index(&self) -> usize {
        let exit = self.exit.translation.vector;
        let dir = self.exit.rotation * Vector3::x();
        self.tip_path
            .iter()
            .position(|x| (x.translation.vector - exit).dot(&dir) >= -1e-9)
            .unwrap_or(self.tip_path.len().saturating_sub(1))
    }
}

/// Why a planner gave no plan.
#[derive(Debug, Clone, PartialEq, thiserror::Error, Serialize, Deserialize)]
pub enum PlanError {
    /// No trajectory satisfies the constraints (depth, width, curvature, collisions).
    #[error("no feasible needle path: {reason}")]
    Infeasible {
        /// What the planner found, for people.
        reason: String,
    },
    /// The solver stopped without converging.
    #[error("planner did not converge after {iterations} iterations")]
    NotConverged {
        /// Iterations run.
        iterations: usize,
    },
    /// The input is unusable.
    #[error("invalid planner input {field}: {reason}")]
    InvalidInput {
        /// Which field.
        field: &'static str,
        /// Why.
        reason: String,
    },
    /// Anything else the planner reports.
    #[error("planner error: {0}")]
    Other(String),
}

/// A needle path planner, as the state machine uses it.
///
/// Implementations: the adapter for `needle-planner` and [`crate::ArcPlanner`].
pub trait ThrowPlanner {
    /// Plans every throw of the suture: entry and exit poses along the wound and a tip
    /// trajectory for each, for `needle` (the needle held by the arms).
    ///
    /// # Errors
    /// [`PlanError`] if the input is invalid or any throw has no feasible path.
    fn plan_throws(
        &mut self,
        input: &SurgeonInput,
        needle: &SutureNeedle,
    ) -> Result<Vec<ThrowPlan>, PlanError>;

    /// Rolling-horizon re-plan: the rest of the throw from the measured tip pose
    /// `tip_in_world` (world frame), reached after executing `path[..=progress]`, where `path`
    /// is the trajectory being executed (`plan.tip_path`, or it spliced with earlier re-plans).
    /// Returns the new remaining tip poses (the first one at or near `tip_in_world`), ending
    /// beyond the same exit point.
    ///
    /// # Errors
    /// [`PlanError::Infeasible`] if the exit cannot be reached from there.
    fn replan(
        &mut self,
        plan: &ThrowPlan,
        path: &[Isometry3<f64>],
        progress: usize,
        tip_in_world: &Isometry3<f64>,
    ) -> Result<Vec<Isometry3<f64>>, PlanError>;
}

/// Forwards [`ThrowPlanner`] through pointer types (`&mut T`, `Box<T>`).
macro_rules! forward_planner {
    ($($ty:ty),*) => {$(
        impl<T: ThrowPlanner + ?Sized> ThrowPlanner for $ty {
            fn plan_throws(
                &mut self,
                input: &SurgeonInput,
                needle: &SutureNeedle,
            ) -> Result<Vec<ThrowPlan>, PlanError> {
                (**self).plan_throws(input, needle)
            }
            fn replan(
                &mut self,
                plan: &ThrowPlan,
                path: &[Isometry3<f64>],
                progress: usize,
                tip_in_world: &Isometry3<f64>,
            ) -> Result<Vec<Isometry3<f64>>, PlanError> {
                (**self).replan(plan, path, progress, tip_in_world)
            }
        }
    )*};
}

forward_planner!(&mut T, Box<T>);
