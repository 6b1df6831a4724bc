//! Safety decorators that wrap any [`Arm`] and **refuse** (with a typed error naming the joint or
//! axis) commands that leave a limit, rather than clamping silently. Nothing is sent to the arm
//! when a command is refused.
//!
//! - [`JointLimitGuard`]: joint position limits (from `configuration_js`, shrunk by a margin) on
//!   `servo_jp` / `move_jp` goals.
//! - [`VelocityLimitGuard`]: per-joint speed of consecutive `servo_jp` set points and tool-tip
//!   speed of consecutive `servo_cp` set points, timed by a [`Clock`].
//! - [`WorkspaceLimitGuard`]: an axis-aligned box for the tool tip in the base frame on
//!   `servo_cp` / `move_cp` goals.
//!
//! They stack: `WorkspaceLimitGuard::new(JointLimitGuard::new(arm, 0.0), bounds)`. The state
//! machine only ever sees the wrapped arm.

use crate::arm::{
    Arm, CartesianState, JointInfo, JointState, OperatingStatus, StateCommand, TrajectoryLimits,
};
use crate::error::{Error, ErrorKind, ErrorType};
use crate::gripper::Gripper;
use crate::time::Clock;
use nalgebra::{Isometry3, Vector3};
use std::time::Duration;

/// Error of a guarded arm: the wrapped arm's own error, or a refused command.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum GuardError<E> {
    /// The wrapped device failed.
    #[error(transparent)]
    Device(E),
    /// A joint goal is outside its limits.
    #[error("joint {joint} goal {value} outside [{lower}, {upper}]")]
    JointLimit {
        /// Joint name.
        joint: String,
        /// Requested position, rad or m.
        value: f64,
        /// Allowed lower bound, rad or m.
        lower: f64,
        /// Allowed upper bound, rad or m.
        upper: f64,
    },
    /// A streamed set point moves a joint (or the tip) too fast.
    #[error("{what} speed {speed} above the limit {max}")]
    Velocity {
        /// Joint name, or `"tool tip"`.
        what: String,
        /// Implied speed, rad/s or m/s.
        speed: f64,
        /// Limit, rad/s or m/s.
        max: f64,
    },
    /// A Cartesian goal leaves the workspace box.
    #[error("tool tip {axis} = {value} m outside [{min}, {max}] m")]
    Workspace {
        /// `'x'`, `'y'` or `'z'`.
        axis: char,
        /// Requested coordinate, m.
        value: f64,
        /// Box lower bound, m.
        min: f64,
        /// Box upper bound, m.
        max: f64,
    },
    /// The command was malformed (wrong length, NaN).
    #[error("invalid command: {0}")]
    Invalid(String),
}

impl<E: Error> Error for GuardError<E> {
    fn kind(&self) -> ErrorKind {
        match self {
            GuardError::Device(e) => e.kind(),
            GuardError::JointLimit { .. }
            | GuardError::Velocity { .. }
            | GuardError::Workspace { .. } => ErrorKind::LimitViolated,
            GuardError::Invalid(_) => ErrorKind::InvalidArgument,
        }
    }
}

fn check_len_finite<E>(info: &[JointInfo], q: &[f64]) -> Result<(), GuardError<E>> {
    if q.len() != info.len() {
        return Err(GuardError::Invalid(format!(
            "{} joint values for {} joints",
            q.len(),
            info.len()
        )));
    }
    if let Some(i) = q.iter().position(|v| !v.is_finite()) {
        return Err(GuardError::Invalid(format!(
            "joint {} value is not finite",
            info[i].name
        )));
    }
    Ok(())
}

/// Implements the pass-through part of `Arm` for a decorator with field `inner`. With
/// `forget = method`, `self.method()` runs after every state command and `hold` (the arm's set
/// point restarts from where it is, so a decorator's history of set points no longer applies).
macro_rules! pass_through {
    ($(forget = $forget:ident)?) => {
        fn name(&self) -> &str {
            self.inner.name()
        }
        fn configuration_js(&self) -> &[JointInfo] {
            self.inner.configuration_js()
        }
        fn operating_state(&mut self) -> Result<OperatingStatus, Self::Error> {
            self.inner.operating_state().map_err(GuardError::Device)
        }
        fn state_command(&mut self, command: StateCommand) -> Result<(), Self::Error> {
            $(self.$forget();)?
            self.inner
                .state_command(command)
                .map_err(GuardError::Device)
        }
        fn measured_js(&mut self) -> Result<JointState, Self::Error> {
            self.inner.measured_js().map_err(GuardError::Device)
        }
        fn setpoint_js(&mut self) -> Result<JointState, Self::Error> {
            self.inner.setpoint_js().map_err(GuardError::Device)
        }
        fn measured_cp(&mut self) -> Result<CartesianState, Self::Error> {
            self.inner.measured_cp().map_err(GuardError::Device)
        }
        fn setpoint_cp(&mut self) -> Result<CartesianState, Self::Error> {
            self.inner.setpoint_cp().map_err(GuardError::Device)
        }
        fn hold(&mut self) -> Result<(), Self::Error> {
            $(self.$forget();)?
            self.inner.hold().map_err(GuardError::Device)
        }
        fn trajectory_limits(&self) -> TrajectoryLimits {
            self.inner.trajectory_limits()
        }
        fn set_trajectory_limits(&mut self, limits: TrajectoryLimits) -> Result<(), Self::Error> {
            self.inner
                .set_trajectory_limits(limits)
                .map_err(GuardError::Device)
        }
    };
}

/// Implements `Gripper` for a decorator by forwarding to `inner`.
macro_rules! gripper_pass_through {
    ($ty:ident $(, $gen:ident : $bound:ident)*) => {
        impl<A: Arm + Gripper $(, $gen: $bound)*> Gripper for $ty<A $(, $gen)*> {
            fn jaw_measured_js(&mut self) -> Result<JointState, Self::Error> {
                self.inner.jaw_measured_js().map_err(GuardError::Device)
            }
            fn jaw_setpoint_js(&mut self) -> Result<JointState, Self::Error> {
                self.inner.jaw_setpoint_js().map_err(GuardError::Device)
            }
            fn jaw_servo_jp(&mut self, angle: f64) -> Result<(), Self::Error> {
                self.inner.jaw_servo_jp(angle).map_err(GuardError::Device)
            }
            fn jaw_move_jp(&mut self, angle: f64) -> Result<(), Self::Error> {
                self.inner.jaw_move_jp(angle).map_err(GuardError::Device)
            }
        }
    };
}

/// Refuses joint goals outside `[lower + margin, upper − margin]` of each joint.
#[derive(Debug)]
pub struct JointLimitGuard<A> {
    inner: A,
    margin: f64,
}

impl<A: Arm> JointLimitGuard<A> {
    /// Wraps `inner`; `margin` (rad or m, ≥ 0) shrinks every joint's range.
    pub fn new(inner: A, margin: f64) -> Self {
        Self {
            inner,
            margin: margin.max(0.0),
        }
    }

    /// The wrapped arm.
    pub fn inner(&mut self) -> &mut A {
        &mut self.inner
    }

    /// Checks a joint goal against the limits.
    ///
    /// # Errors
    /// [`GuardError::JointLimit`] naming the first joint out of range, or
    /// [`GuardError::Invalid`] for a wrong length or NaN.
    pub fn check(&self, q: &[f64]) -> Result<(), GuardError<A::Error>> {
        let info = self.inner.configuration_js();
        check_len_finite(info, q)?;
        for (j, &v) in info.iter().zip(q) {
            let (lo, hi) = (j.lower + self.margin, j.upper - self.margin);
            if v < lo || v > hi {
                return Err(GuardError::JointLimit {
                    joint: j.name.clone(),
                    value: v,
                    lower: lo,
                    upper: hi,
                });
            }
        }
        Ok(())
    }
}

impl<A: Arm> ErrorType for JointLimitGuard<A> {
    type Error = GuardError<A::Error>;
}

impl<A: Arm> Arm for JointLimitGuard<A> {
    pass_through!();
    fn servo_jp(&mut self, position: &[f64]) -> Result<(), Self::Error> {
        self.check(position)?;
        self.inner.servo_jp(position).map_err(GuardError::Device)
    }
    fn servo_cp(&mut self, tip_in_base: &Isometry3<f64>) -> Result<(), Self::Error> {
        self.inner.servo_cp(tip_in_base).map_err(GuardError::Device)
    }
    fn move_jp(&mut self, goal: &[f64]) -> Result<(), Self::Error> {
        self.check(goal)?;
        self.inner.move_jp(goal).map_err(GuardError::Device)
    }
    fn move_cp(&mut self, goal: &Isometry3<f64>) -> Result<(), Self::Error> {
        self.inner.move_cp(goal).map_err(GuardError::Device)
    }
}
gripper_pass_through!(JointLimitGuard);

/// Refuses streamed set points that imply a joint speed above `ratio × max_velocity` or a tool-tip
/// speed above `max_tip_speed`. The speed is the step from the previous set point over the time
/// since it, but at least over `min_period` (so a burst of commands cannot sneak a big step in).
#[derive(Debug)]
pub struct VelocityLimitGuard<A, C> {
    inner: A,
    clock: C,
    ratio: f64,
    max_tip_speed: f64,
    min_period: Duration,
    last_jp: Option<(Vec<f64>, Duration)>,
    last_cp: Option<(Vector3<f64>, Duration)>,
}

impl<A: Arm, C: Clock> VelocityLimitGuard<A, C> {
    /// Wraps `inner`. `ratio` of each joint's `max_velocity`, `max_tip_speed` in m/s, `min_period`
    /// the shortest interval credited between two set points (e.g. the servo period).
    pub fn new(inner: A, clock: C, ratio: f64, max_tip_speed: f64, min_period: Duration) -> Self {
        Self {
            inner,
            clock,
            ratio,
            max_tip_speed,
            min_period,
            last_jp: None,
            last_cp: None,
        }
    }

    /// The wrapped arm.
    pub fn inner(&mut self) -> &mut A {
        &mut self.inner
    }

    /// Drops the history of streamed set points: after a state command (enable after a fault,
    /// say) or a hold the arm's set point restarts from where the arm is, and the next streamed
    /// step is measured from the arm's own set point, not from one before the fault.
    fn forget_setpoints(&mut self) {
        self.last_jp = None;
        self.last_cp = None;
    }

    fn dt(&self, since: Duration) -> f64 {
        let now = self.clock.now();
        now.saturating_sub(since)
            .max(self.min_period)
            .as_secs_f64()
            .max(1e-9)
    }
}

impl<A: Arm, C: Clock> ErrorType for VelocityLimitGuard<A, C> {
    type Error = GuardError<A::Error>;
}

impl<A: Arm, C: Clock> Arm for VelocityLimitGuard<A, C> {
    pass_through!(forget = forget_setpoints);
    fn servo_jp(&mut self, position: &[f64]) -> Result<(), Self::Error> {
        let info = self.inner.configuration_js();
        check_len_finite(info, position)?;
        let previous = match &self.last_jp {
            Some((q, t)) => Some((q.clone(), *t)),
            None => self
                .inner
                .setpoint_js()
                .ok()
                .filter(|s| s.position.len() == position.len())
                .map(|s| (s.position, self.clock.now())),
        };
        if let Some((q0, t0)) = previous {
            let dt = self.dt(t0);
            let info = self.inner.configuration_js();
            for ((j, a), b) in info.iter().zip(&q0).zip(position) {
                let speed = (b - a).abs() / dt;
                let max = self.ratio * j.max_velocity;
                if speed > max {
                    return Err(GuardError::Velocity {
                        what: j.name.clone(),
                        speed,
                        max,
                    });
                }
            }
        }
        self.inner.servo_jp(position).map_err(GuardError::Device)?;
        self.last_jp = Some((position.to_vec(), self.clock.now()));
        self.last_cp = None;
        Ok(())
    }
    fn servo_cp(&mut self, tip_in_base: &Isometry3<f64>) -> Result<(), Self::Error> {
        crate::error::check_pose("servo_cp goal", tip_in_base)
            .map_err(|e| GuardError::Invalid(e.message))?;
        let p = tip_in_base.translation.vector;
        let previous = match self.last_cp {
            Some(prev) => Some(prev),
            None => self
                .inner
                .setpoint_cp()
                .ok()
                .map(|s| (s.tip_in_base.translation.vector, self.clock.now())),
        };
        if let Some((p0, t0)) = previous {
            let speed = (p - p0).norm() / self.dt(t0);
            if speed > self.max_tip_speed {
                return Err(GuardError::Velocity {
                    what: "tool tip".into(),
                    speed,
                    max: self.max_tip_speed,
                });
            }
        }
        self.inner
            .servo_cp(tip_in_base)
            .map_err(GuardError::Device)?;
        self.last_cp = Some((p, self.clock.now()));
        self.last_jp = None;
        Ok(())
    }
    fn move_jp(&mut self, goal: &[f64]) -> Result<(), Self::Error> {
        self.last_jp = None;
        self.last_cp = None;
        self.inner.move_jp(goal).map_err(GuardError::Device)
    }
    fn move_cp(&mut self, goal: &Isometry3<f64>) -> Result<(), Self::Error> {
        self.last_jp = None;
        self.last_cp = None;
        self.inner.move_cp(goal).map_err(GuardError::Device)
    }
}

gripper_pass_through!(VelocityLimitGuard, C: Clock);

/// An axis-aligned box in the arm's base frame, m.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct WorkspaceBox {
    /// Lower corner.
    pub min: [f64; 3],
    /// Upper corner.
    pub max: [f64; 3],
}

/// Refuses Cartesian goals whose tip position leaves a [`WorkspaceBox`].
#[derive(Debug)]
pub struct WorkspaceLimitGuard<A> {
    inner: A,
    bounds: WorkspaceBox,
}

impl<A: Arm> WorkspaceLimitGuard<A> {
    /// Wraps `inner` with `bounds`.
    pub fn new(inner: A, bounds: WorkspaceBox) -> Self {
        Self { inner, bounds }
    }

    /// The wrapped arm.
    pub fn inner(&mut self) -> &mut A {
        &mut self.inner
    }

    /// Checks a tip goal.
    ///
    /// # Errors
    /// [`GuardError::Workspace`] naming the axis, or [`GuardError::Invalid`] for a NaN pose.
    pub fn check(&self, tip_in_base: &Isometry3<f64>) -> Result<(), GuardError<A::Error>> {
        crate::error::check_pose("Cartesian goal", tip_in_base)
            .map_err(|e| GuardError::Invalid(e.message))?;
        let p = tip_in_base.translation.vector;
        for (i, axis) in ['x', 'y', 'z'].into_iter().enumerate() {
            if p[i] < self.bounds.min[i] || p[i] > self.bounds.max[i] {
                return Err(GuardError::Workspace {
                    axis,
                    value: p[i],
                    min: self.bounds.min[i],
                    max: self.bounds.max[i],
                });
            }
        }
        Ok(())
    }
}

impl<A: Arm> ErrorType for WorkspaceLimitGuard<A> {
    type Error = GuardError<A::Error>;
}

impl<A: Arm> Arm for WorkspaceLimitGuard<A> {
    pass_through!();
    fn servo_jp(&mut self, position: &[f64]) -> Result<(), Self::Error> {
        self.inner.servo_jp(position).map_err(GuardError::Device)
    }
    fn servo_cp(&mut self, tip_in_base: &Isometry3<f64>) -> Result<(), Self::Error> {
        self.check(tip_in_base)?;
        self.inner.servo_cp(tip_in_base).map_err(GuardError::Device)
    }
    fn move_jp(&mut self, goal: &[f64]) -> Result<(), Self::Error> {
        self.inner.move_jp(goal).map_err(GuardError::Device)
    }
    fn move_cp(&mut self, goal: &Isometry3<f64>) -> Result<(), Self::Error> {
        self.check(goal)?;
        self.inner.move_cp(goal).map_err(GuardError::Device)
    }
}
gripper_pass_through!(WorkspaceLimitGuard);
