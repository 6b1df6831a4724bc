//! The jaw's angle sensor meeting the needle: a decorator that reports a closed jaw stopped on
//! the wire.
//!
//! Neither arm backend has the needle in its physics (the world moves the needle with the jaw,
//! the PSM plant's jaw closes on air), so on its own a jaw closed on the needle would read the
//! commanded squeeze, as one that missed it. [`JawContactSensor`] wraps an arm and reports, while
//! the world says the jaw holds the needle, the angle at which the jaws stop on the wire
//! ([`mts_hal::SnapJaw::contact_angle`]: sunk in the SNAP's groove when seated, on the faces
//! when pinched outside it) — what the dVRK's jaw encoder reads on a real grasp. The trial sets
//! the contact after every world step through the shared [`JawContactHandle`]. Everything else
//! passes through unchanged.

use mts_hal::arm::{CartesianState, JointInfo, JointState, OperatingStatus, TrajectoryLimits};
use mts_hal::{Arm, ErrorType, Gripper, StateCommand};
use nalgebra::Isometry3;
use std::sync::{Arc, Mutex};

/// The shared contact angle of one jaw, rad (`None`: the jaw holds nothing).
#[derive(Debug, Clone, Default)]
pub struct JawContactHandle(Arc<Mutex<Option<f64>>>);

impl JawContactHandle {
    /// Sets the angle at which the jaw is stopped by the needle (`None`: nothing between the jaws).
    pub fn set(&self, angle: Option<f64>) {
        *self.0.lock().unwrap_or_else(|e| e.into_inner()) = angle.filter(|a| a.is_finite());
    }

    /// The current contact angle.
    pub fn get(&self) -> Option<f64> {
        *self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// An arm whose measured jaw angle stops at the needle's contact angle; see the module docs.
#[derive(Debug)]
pub struct JawContactSensor<A> {
    inner: A,
    contact: JawContactHandle,
}

impl<A> JawContactSensor<A> {
    /// Wraps `inner`; the contact is read from `contact` at every `jaw_measured_js`.
    pub fn new(inner: A, contact: JawContactHandle) -> Self {
        Self { inner, contact }
    }
}

impl<A: Arm> ErrorType for JawContactSensor<A> {
    type Error = A::Error;
}

impl<A: Arm> Arm for JawContactSensor<A> {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn configuration_js(&self) -> &[JointInfo] {
        self.inner.configuration_js()
    }
    fn operating_state(&mut self) -> Result<OperatingStatus, Self::Error> {
        self.inner.operating_state()
    }
    fn state_command(&mut self, command: StateCommand) -> Result<(), Self::Error> {
        self.inner.state_command(command)
    }
    fn measured_js(&mut self) -> Result<JointState, Self::Error> {
        self.inner.measured_js()
    }
    fn setpoint_js(&mut self) -> Result<JointState, Self::Error> {
        self.inner.setpoint_js()
    }
    fn measured_cp(&mut self) -> Result<CartesianState, Self::Error> {
        self.inner.measured_cp()
    }
    fn setpoint_cp(&mut self) -> Result<CartesianState, Self::Error> {
        self.inner.setpoint_cp()
    }
    fn servo_jp(&mut self, position: &[f64]) -> Result<(), Self::Error> {
        self.inner.servo_jp(position)
    }
    fn servo_cp(&mut self, tip_in_base: &Isometry3<f64>) -> Result<(), Self::Error> {
        self.inner.servo_cp(tip_in_base)
    }
    fn move_jp(&mut self, goal: &[f64]) -> Result<(), Self::Error> {
        self.inner.move_jp(goal)
    }
    fn move_cp(&mut self, goal_tip_in_base: &Isometry3<f64>) -> Result<(), Self::Error> {
        self.inner.move_cp(goal_tip_in_base)
    }
    fn hold(&mut self) -> Result<(), Self::Error> {
        self.inner.hold()
    }
    fn trajectory_limits(&self) -> TrajectoryLimits {
        self.inner.trajectory_limits()
    }
    fn set_trajectory_limits(&mut self, limits: TrajectoryLimits) -> Result<(), Self::Error> {
        self.inner.set_trajectory_limits(limits)
    }
}

impl<A: Arm + Gripper> Gripper for JawContactSensor<A> {
    fn jaw_measured_js(&mut self) -> Result<JointState, Self::Error> {
        let mut js = self.inner.jaw_measured_js()?;
        if let (Some(stop), Some(q)) = (self.contact.get(), js.position.first_mut()) {
            *q = q.max(stop);
        }
        Ok(js)
    }
    fn jaw_setpoint_js(&mut self) -> Result<JointState, Self::Error> {
        self.inner.jaw_setpoint_js()
    }
    fn jaw_servo_jp(&mut self, angle: f64) -> Result<(), Self::Error> {
        self.inner.jaw_servo_jp(angle)
    }
    fn jaw_move_jp(&mut self, angle: f64) -> Result<(), Self::Error> {
        self.inner.jaw_move_jp(angle)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mts_hal::mock::{IdealArm, ManualClock};

    #[test]
    fn a_held_needle_stops_the_measured_jaw_and_nothing_else_changes() {
        let clock: Arc<dyn mts_hal::Clock> = Arc::new(ManualClock::new());
        let contact = JawContactHandle::default();
        let mut arm = JawContactSensor::new(
            IdealArm::ready_at("PSM1", clock, &Isometry3::identity()),
            contact.clone(),
        );
        arm.jaw_servo_jp(mts_hal::gripper::JAW_CLOSED_RAD).unwrap();
        let q = |a: &mut JawContactSensor<IdealArm>| a.jaw_measured_js().unwrap().position[0];
        assert_eq!(q(&mut arm), mts_hal::gripper::JAW_CLOSED_RAD);
        contact.set(Some(0.09));
        assert_eq!(q(&mut arm), 0.09);
        // the set point is what was commanded; an open jaw reads its own angle
        let sp = arm.jaw_setpoint_js().unwrap().position[0];
        assert_eq!(sp, mts_hal::gripper::JAW_CLOSED_RAD);
        arm.jaw_servo_jp(0.5).unwrap();
        assert_eq!(q(&mut arm), 0.5);
        contact.set(Some(f64::NAN));
        assert_eq!(contact.get(), None);
    }
}
