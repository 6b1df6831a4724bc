//! Arms with jaws of different drivers behind one type: [`Manipulator`] (`Arm + Gripper`, object
//! safe) and [`ErasedManipulator`], which turns any arm's errors into [`HalError`] so that
//! `Box<dyn Manipulator<Error = HalError>>` can hold arms of any driver (the HAL's
//! [`mts_hal::ErasedArm`] does the same for `Arm` alone).

use mts_hal::{
    Arm, CartesianState, ErrorType, Gripper, HalError, JointInfo, JointState, OperatingStatus,
    StateCommand, TrajectoryLimits,
};
use nalgebra::Isometry3;

/// An arm with a jaw. Implemented for every `Arm + Gripper`; object safe.
pub trait Manipulator: Arm + Gripper {}

impl<T: Arm + Gripper + ?Sized> Manipulator for T {}

/// Wraps an arm with a jaw so that its errors become [`HalError`] (kind and text kept).
#[derive(Debug)]
pub struct ErasedManipulator<A>(pub A);

impl<A: Arm + Gripper> ErasedManipulator<A> {
    /// Boxes `arm` as `Box<dyn Manipulator<Error = HalError>>`.
    pub fn boxed(arm: A) -> Box<dyn Manipulator<Error = HalError>>
    where
        A: 'static,
    {
        Box::new(Self(arm))
    }
}

impl<A: Arm + Gripper> ErrorType for ErasedManipulator<A> {
    type Error = HalError;
}

macro_rules! erase {
    ($e:expr) => {
        $e.map_err(|e| HalError::from_error(&e))
    };
}

impl<A: Arm + Gripper> Arm for ErasedManipulator<A> {
    fn name(&self) -> &str {
        self.0.name()
    }
    fn configuration_js(&self) -> &[JointInfo] {
        self.0.configuration_js()
    }
    fn operating_state(&mut self) -> Result<OperatingStatus, HalError> {
        erase!(self.0.operating_state())
    }
    fn state_command(&mut self, command: StateCommand) -> Result<(), HalError> {
        erase!(self.0.state_command(command))
    }
    fn measured_js(&mut self) -> Result<JointState, HalError> {
        erase!(self.0.measured_js())
    }
    fn setpoint_js(&mut self) -> Result<JointState, HalError> {
        erase!(self.0.setpoint_js())
    }
    fn measured_cp(&mut self) -> Result<CartesianState, HalError> {
        erase!(self.0.measured_cp())
    }
    fn setpoint_cp(&mut self) -> Result<CartesianState, HalError> {
        erase!(self.0.setpoint_cp())
    }
    fn servo_jp(&mut self, position: &[f64]) -> Result<(), HalError> {
        erase!(self.0.servo_jp(position))
    }
    fn servo_cp(&mut self, tip_in_base: &Isometry3<f64>) -> Result<(), HalError> {
        erase!(self.0.servo_cp(tip_in_base))
    }
    fn move_jp(&mut self, goal: &[f64]) -> Result<(), HalError> {
        erase!(self.0.move_jp(goal))
    }
    fn move_cp(&mut self, goal: &Isometry3<f64>) -> Result<(), HalError> {
        erase!(self.0.move_cp(goal))
    }
    fn hold(&mut self) -> Result<(), HalError> {
        erase!(self.0.hold())
    }
    fn trajectory_limits(&self) -> TrajectoryLimits {
        self.0.trajectory_limits()
    }
    fn set_trajectory_limits(&mut self, limits: TrajectoryLimits) -> Result<(), HalError> {
        erase!(self.0.set_trajectory_limits(limits))
    }
}

impl<A: Arm + Gripper> Gripper for ErasedManipulator<A> {
    fn jaw_measured_js(&mut self) -> Result<JointState, HalError> {
        erase!(self.0.jaw_measured_js())
    }
    fn jaw_setpoint_js(&mut self) -> Result<JointState, HalError> {
        erase!(self.0.jaw_setpoint_js())
    }
    fn jaw_servo_jp(&mut self, angle: f64) -> Result<(), HalError> {
        erase!(self.0.jaw_servo_jp(angle))
    }
    fn jaw_move_jp(&mut self, angle: f64) -> Result<(), HalError> {
        erase!(self.0.jaw_move_jp(angle))
    }
}
