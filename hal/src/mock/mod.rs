//! Test doubles (feature `mock`): an ideal kinematic arm with a jaw, an ideal stereo camera and a
//! manual clock, for unit tests of the crates built on the HAL.
//!
//! - [`IdealArm`]: six joints `[x, y, z, rx, ry, rz]` (tip position in m, tip rotation as a rotation
//!   vector in rad), so forward and inverse kinematics are exact; every command takes effect at
//!   once (`is_busy` is never true). Failures can be scripted with [`IdealArm::fail_next`], and
//!   every command is recorded in [`IdealArm::log`].
//! - [`IdealStereoCamera`]: hands out frames queued by the test, or black frames.
//! - [`ManualClock`]: time that moves only when told (or when slept on).

use crate::arm::{
    Arm, CartesianState, JointInfo, JointKind, JointState, OperatingState, OperatingStatus,
    StateCommand, TrajectoryLimits,
};
use crate::camera::{StereoCalibration, StereoCamera, StereoFrame};
use crate::error::{check_finite, check_pose, ErrorKind, ErrorType, HalError};
use crate::gripper::Gripper;
use crate::time::Clock;
use nalgebra::{Isometry3, Translation3, UnitQuaternion, Vector3};
use std::collections::VecDeque;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// A clock that moves only when [`ManualClock::advance`] is called or something sleeps on it
/// (sleeping jumps straight to the deadline). Clones share the same time.
#[derive(Debug, Clone, Default)]
pub struct ManualClock {
    now: Arc<Mutex<Duration>>,
}

impl ManualClock {
    /// A clock at t = 0.
    pub fn new() -> Self {
        Self::default()
    }

    /// Moves time forward by `dt`.
    pub fn advance(&self, dt: Duration) {
        let mut t = self.now.lock().unwrap_or_else(|e| e.into_inner());
        *t += dt;
    }
}

impl Clock for ManualClock {
    fn now(&self) -> Duration {
        *self.now.lock().unwrap_or_else(|e| e.into_inner())
    }
    fn sleep_until(&self, deadline: Duration) {
        let mut t = self.now.lock().unwrap_or_else(|e| e.into_inner());
        if deadline > *t {
            *t = deadline;
        }
    }
}

/// One command an [`IdealArm`] received.
#[derive(Debug, Clone, PartialEq)]
pub enum Command {
    /// `state_command`.
    State(StateCommand),
    /// `servo_jp`.
    ServoJp(Vec<f64>),
    /// `servo_cp`.
    ServoCp(Isometry3<f64>),
    /// `move_jp`.
    MoveJp(Vec<f64>),
    /// `move_cp`.
    MoveCp(Isometry3<f64>),
    /// `hold`.
    Hold,
    /// `jaw_servo_jp` / `jaw_move_jp`.
    Jaw(f64),
}

/// An ideal 6-joint arm with a jaw; see the module docs.
#[derive(Debug)]
pub struct IdealArm {
    name: String,
    joints: Vec<JointInfo>,
    clock: Arc<dyn Clock>,
    status: OperatingStatus,
    position: Vec<f64>,
    jaw: f64,
    limits: TrajectoryLimits,
    failures: VecDeque<ErrorKind>,
    /// Every command received, in order.
    pub log: Vec<Command>,
}

impl std::fmt::Debug for dyn Clock {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "Clock(now = {:?})", self.now())
    }
}

impl IdealArm {
    /// A disabled, unhomed arm at the origin with an open jaw, on `clock`.
    pub fn new(name: impl Into<String>, clock: Arc<dyn Clock>) -> Self {
        let lin = |n: &str| JointInfo {
            name: n.into(),
            kind: JointKind::Prismatic,
            lower: -0.5,
            upper: 0.5,
            max_velocity: 0.2,
        };
        let rot = |n: &str| JointInfo {
            name: n.into(),
            kind: JointKind::Revolute,
            lower: -std::f64::consts::PI,
            upper: std::f64::consts::PI,
            max_velocity: 3.0,
        };
        Self {
            name: name.into(),
            joints: vec![
                lin("x"),
                lin("y"),
                lin("z"),
                rot("rx"),
                rot("ry"),
                rot("rz"),
            ],
            clock,
            status: OperatingStatus {
                state: OperatingState::Disabled,
                is_homed: false,
                is_busy: false,
                fault_reason: None,
            },
            position: vec![0.0; 6],
            jaw: crate::gripper::JAW_OPEN_RAD,
            limits: TrajectoryLimits::default(),
            failures: VecDeque::new(),
            log: Vec::new(),
        }
    }

    /// An arm already enabled and homed, with its tip at `tip_in_base`.
    pub fn ready_at(
        name: impl Into<String>,
        clock: Arc<dyn Clock>,
        tip_in_base: &Isometry3<f64>,
    ) -> Self {
        let mut a = Self::new(name, clock);
        a.status.state = OperatingState::Enabled;
        a.status.is_homed = true;
        a.position = Self::ik(tip_in_base);
        a
    }

    /// The next command (any method except `name`/`configuration_js`/`trajectory_limits`) fails
    /// with `kind`; queue several for several failures.
    pub fn fail_next(&mut self, kind: ErrorKind) {
        self.failures.push_back(kind);
    }

    /// Puts the arm in FAULT with `reason` (as a safety trip would).
    pub fn trip(&mut self, reason: impl Into<String>) {
        self.status.state = OperatingState::Fault;
        self.status.fault_reason = Some(reason.into());
    }

    /// Current jaw angle, rad.
    pub fn jaw(&self) -> f64 {
        self.jaw
    }

    fn fk(q: &[f64]) -> Isometry3<f64> {
        Isometry3::from_parts(
            Translation3::new(q[0], q[1], q[2]),
            UnitQuaternion::from_scaled_axis(Vector3::new(q[3], q[4], q[5])),
        )
    }

    fn ik(p: &Isometry3<f64>) -> Vec<f64> {
        let t = p.translation.vector;
        let r = p.rotation.scaled_axis();
        vec![t.x, t.y, t.z, r.x, r.y, r.z]
    }

    fn pre(&mut self) -> Result<(), HalError> {
        match self.failures.pop_front() {
            Some(kind) => Err(HalError::new(kind, "scripted failure")),
            None => Ok(()),
        }
    }

    fn ready_for_motion(&self) -> Result<(), HalError> {
        match self.status.state {
            OperatingState::Enabled if self.status.is_homed => Ok(()),
            OperatingState::Fault => Err(HalError::new(
                ErrorKind::Fault,
                self.status.fault_reason.clone().unwrap_or_default(),
            )),
            s => Err(HalError::new(
                ErrorKind::NotReady,
                format!("{} is {s:?}, homed = {}", self.name, self.status.is_homed),
            )),
        }
    }

    fn set_joints(&mut self, q: &[f64]) -> Result<(), HalError> {
        self.ready_for_motion()?;
        if q.len() != 6 {
            return Err(HalError::new(
                ErrorKind::InvalidArgument,
                format!("{} joint values for 6 joints", q.len()),
            ));
        }
        check_finite("joint goal", q)?;
        self.position = q.to_vec();
        Ok(())
    }

    fn js(&self) -> JointState {
        JointState {
            position: self.position.clone(),
            velocity: vec![0.0; 6],
            effort: vec![0.0; 6],
            timestamp: self.clock.now(),
        }
    }
}

impl ErrorType for IdealArm {
    type Error = HalError;
}

impl Arm for IdealArm {
    fn name(&self) -> &str {
        &self.name
    }
    fn configuration_js(&self) -> &[JointInfo] {
        &self.joints
    }
    fn operating_state(&mut self) -> Result<OperatingStatus, HalError> {
        self.pre()?;
        Ok(self.status.clone())
    }
    fn state_command(&mut self, command: StateCommand) -> Result<(), HalError> {
        self.pre()?;
        self.log.push(Command::State(command));
        let s = &mut self.status;
        match command {
            StateCommand::Enable => {
                s.state = OperatingState::Enabled;
                s.fault_reason = None;
            }
            StateCommand::Disable => s.state = OperatingState::Disabled,
            StateCommand::Home => {
                if s.state != OperatingState::Enabled {
                    return Err(HalError::new(ErrorKind::NotReady, "home needs enable"));
                }
                s.is_homed = true;
            }
            StateCommand::Unhome => s.is_homed = false,
            StateCommand::Pause if s.state == OperatingState::Enabled => {
                s.state = OperatingState::Paused
            }
            StateCommand::Resume if s.state == OperatingState::Paused => {
                s.state = OperatingState::Enabled
            }
            StateCommand::Pause | StateCommand::Resume => {}
        }
        Ok(())
    }
    fn measured_js(&mut self) -> Result<JointState, HalError> {
        self.pre()?;
        Ok(self.js())
    }
    fn setpoint_js(&mut self) -> Result<JointState, HalError> {
        self.pre()?;
        Ok(self.js())
    }
    fn measured_cp(&mut self) -> Result<CartesianState, HalError> {
        self.pre()?;
        Ok(CartesianState {
            tip_in_base: Self::fk(&self.position),
            timestamp: self.clock.now(),
        })
    }
    fn setpoint_cp(&mut self) -> Result<CartesianState, HalError> {
        self.measured_cp()
    }
    fn servo_jp(&mut self, position: &[f64]) -> Result<(), HalError> {
        self.pre()?;
        self.log.push(Command::ServoJp(position.to_vec()));
        self.set_joints(position)
    }
    fn servo_cp(&mut self, tip_in_base: &Isometry3<f64>) -> Result<(), HalError> {
        self.pre()?;
        self.log.push(Command::ServoCp(*tip_in_base));
        check_pose("servo_cp goal", tip_in_base)?;
        self.set_joints(&Self::ik(tip_in_base))
    }
    fn move_jp(&mut self, goal: &[f64]) -> Result<(), HalError> {
        self.pre()?;
        self.log.push(Command::MoveJp(goal.to_vec()));
        self.set_joints(goal)
    }
    fn move_cp(&mut self, goal: &Isometry3<f64>) -> Result<(), HalError> {
        self.pre()?;
        self.log.push(Command::MoveCp(*goal));
        check_pose("move_cp goal", goal)?;
        self.set_joints(&Self::ik(goal))
    }
    fn hold(&mut self) -> Result<(), HalError> {
        self.pre()?;
        self.log.push(Command::Hold);
        Ok(())
    }
    fn trajectory_limits(&self) -> TrajectoryLimits {
        self.limits
    }
    fn set_trajectory_limits(&mut self, limits: TrajectoryLimits) -> Result<(), HalError> {
        self.pre()?;
        let ok = |v: f64| v.is_finite() && v > 0.0;
        if !(ok(limits.linear_speed)
            && ok(limits.angular_speed)
            && ok(limits.joint_speed_ratio)
            && limits.joint_speed_ratio <= 1.0)
        {
            return Err(HalError::new(
                ErrorKind::InvalidArgument,
                format!("bad trajectory limits {limits:?}"),
            ));
        }
        self.limits = limits;
        Ok(())
    }
}

impl Gripper for IdealArm {
    fn jaw_measured_js(&mut self) -> Result<JointState, HalError> {
        self.pre()?;
        Ok(JointState::from_position(vec![self.jaw], self.clock.now()))
    }
    fn jaw_setpoint_js(&mut self) -> Result<JointState, HalError> {
        self.jaw_measured_js()
    }
    fn jaw_servo_jp(&mut self, angle: f64) -> Result<(), HalError> {
        self.pre()?;
        self.log.push(Command::Jaw(angle));
        self.ready_for_motion()?;
        check_finite("jaw angle", &[angle])?;
        self.jaw = angle;
        Ok(())
    }
    fn jaw_move_jp(&mut self, angle: f64) -> Result<(), HalError> {
        self.jaw_servo_jp(angle)
    }
}

/// A stereo camera that hands out queued frames (then repeats the last one, or black frames of
/// the calibrated size if none was queued).
#[derive(Debug)]
pub struct IdealStereoCamera {
    calibration: StereoCalibration,
    queue: VecDeque<StereoFrame>,
    last: Option<StereoFrame>,
    failures: VecDeque<ErrorKind>,
}

impl IdealStereoCamera {
    /// A camera with `calibration` and no queued frames.
    pub fn new(calibration: StereoCalibration) -> Self {
        Self {
            calibration,
            queue: VecDeque::new(),
            last: None,
            failures: VecDeque::new(),
        }
    }

    /// Queues a frame to hand out.
    pub fn push(&mut self, frame: StereoFrame) {
        self.queue.push_back(frame);
    }

    /// The next capture fails with `kind`.
    pub fn fail_next(&mut self, kind: ErrorKind) {
        self.failures.push_back(kind);
    }
}

impl ErrorType for IdealStereoCamera {
    type Error = HalError;
}

impl StereoCamera for IdealStereoCamera {
    fn capture_into(&mut self, frame: &mut StereoFrame) -> Result<(), HalError> {
        if let Some(kind) = self.failures.pop_front() {
            return Err(HalError::new(kind, "scripted camera failure"));
        }
        if let Some(f) = self.queue.pop_front() {
            self.last = Some(f);
        }
        match &self.last {
            Some(f) => frame.clone_from(f),
            None => {
                let l = self.calibration.left.intrinsics;
                let r = self.calibration.right.intrinsics;
                frame.left = crate::camera::Image::new(l.width, l.height);
                frame.right = crate::camera::Image::new(r.width, r.height);
                frame.timestamp = Duration::ZERO;
            }
        }
        Ok(())
    }
    fn calibration(&self) -> &StereoCalibration {
        &self.calibration
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ideal_arm_fk_ik_and_failures() {
        let clock = Arc::new(ManualClock::new());
        let goal = Isometry3::from_parts(
            Translation3::new(0.01, 0.02, -0.1),
            UnitQuaternion::from_euler_angles(0.1, -0.2, 0.3),
        );
        let mut a = IdealArm::new("PSM1", clock.clone());
        assert_eq!(a.move_cp(&goal).unwrap_err().kind, ErrorKind::NotReady);
        a.state_command(StateCommand::Enable).unwrap();
        a.state_command(StateCommand::Home).unwrap();
        a.move_cp(&goal).unwrap();
        clock.advance(Duration::from_millis(5));
        let m = a.measured_cp().unwrap();
        assert!((m.tip_in_base.translation.vector - goal.translation.vector).norm() < 1e-12);
        assert!(m.tip_in_base.rotation.angle_to(&goal.rotation) < 1e-12);
        assert_eq!(m.timestamp, Duration::from_millis(5));
        a.fail_next(ErrorKind::Timeout);
        assert_eq!(a.hold().unwrap_err().kind, ErrorKind::Timeout);
        a.hold().unwrap();
        a.trip("over-current on joint 3");
        assert_eq!(a.servo_jp(&[0.0; 6]).unwrap_err().kind, ErrorKind::Fault);
        assert!(a.log.contains(&Command::Hold));
    }

    #[test]
    fn manual_clock_sleep_jumps() {
        let c = ManualClock::new();
        c.sleep_until(Duration::from_secs(2));
        assert_eq!(c.now(), Duration::from_secs(2));
        c.sleep_until(Duration::from_secs(1));
        assert_eq!(c.now(), Duration::from_secs(2));
    }
}
