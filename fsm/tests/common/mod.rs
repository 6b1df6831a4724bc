//! A small kinematic world around the HAL doubles for the state machine's tests: two
//! `IdealArm`s whose jaws grasp a rigid needle through the HAL's SNAP geometry
//! (`SnapJaw::settle` / `settle_flat`), a perception double that reports the true needle pose
//! (plus an optional bias) and can lose the needle on demand, and failure injection hooks.
#![allow(unreachable_pub, dead_code)]

use mts_fsm::{
    NeedleEstimate, NeedleHint, NeedlePerception, PerceptionError, SurgeonInput, TaskConfig,
};
use mts_hal::mock::{IdealArm, IdealStereoCamera, ManualClock};
use mts_hal::{
    Arm, CameraModel, CartesianState, Clock, Distortion, ErrorType, Gripper, HalError, Intrinsics,
    JointInfo, JointState, OperatingStatus, RobotRegistration, SnapJaw, StateCommand,
    StereoCalibration, StereoFrame, SutureNeedle, TrajectoryLimits,
};
use nalgebra::{Isometry3, Point3, Translation3, Vector3};
use std::cell::RefCell;
use std::rc::Rc;
use std::sync::Arc;

/// The truth.
#[derive(Debug)]
pub struct World {
    pub needle: SutureNeedle,
    pub snap: Option<SnapJaw>,
    pub needle_in_world: Isometry3<f64>,
    /// needle_in_jaw per arm while that jaw holds it.
    pub holders: [Option<Isometry3<f64>>; 2],
    /// True base poses (may differ from the calibrated registration).
    pub base_in_world: [Isometry3<f64>; 2],
    pub jaw_closed: [bool; 2],
    /// The next n closings of each jaw miss the needle.
    pub grasp_misses: [u32; 2],
    /// The next n closings of each jaw pinch the needle outside the SNAP's groove (held, but its
    /// jaw reads the wire on the faces).
    pub pinches: [u32; 2],
    /// Whether each jaw's current grasp is pinched.
    pub pinched: [bool; 2],
    /// Every grasp: (arm, arc parameter of the needle point nearest the jaw's origin, rad).
    pub grasps: Vec<(usize, f64)>,
    /// Every closing of a jaw on the needle (held or missed): (arm, jaw pose in the world).
    pub closings: Vec<(usize, Isometry3<f64>)>,
    /// Tissue surface height along the camera axis (z grows into the tissue), m.
    pub surface_z: f64,
    /// Once the held tip is this deep below the surface, the needle slips in the right jaw by
    /// `slip` (once).
    pub slip_depth: f64,
    pub slip: Option<Isometry3<f64>>,
    /// Number of servo/move commands seen per arm.
    pub motions: [usize; 2],
    /// Each tool's jaw zero offset: a closed jaw reads its stop less this, rad.
    pub jaw_zero_offset: [f64; 2],
}

pub type Shared = Rc<RefCell<World>>;

impl World {
    fn update_after_motion(&mut self, i: usize, jaw_in_world: Isometry3<f64>) {
        self.motions[i] += 1;
        if let Some(nj) = self.holders[i] {
            self.needle_in_world = jaw_in_world * nj;
        }
        if i == 0 {
            if let (Some(slip), Some(nj)) = (self.slip, self.holders[0]) {
                let tip = self.needle_in_world * self.needle.tip_in_needle();
                if tip.translation.vector.z > self.surface_z + self.slip_depth {
                    let slipped = slip * nj;
                    self.holders[0] = Some(slipped);
                    self.needle_in_world = jaw_in_world * slipped;
                    self.slip = None;
                }
            }
        }
    }

    fn close(&mut self, i: usize, jaw_in_world: Isometry3<f64>) {
        let nj = jaw_in_world.inverse() * self.needle_in_world;
        let settled = match &self.snap {
            Some(snap) => snap.settle(&self.needle, &nj),
            None => SnapJaw::default().settle_flat(&self.needle, &nj),
        };
        // a scripted miss is a closing that would have caught the needle (not one on nothing,
        // such as the set-up's jaw zero reference)
        if settled.is_some() {
            self.closings.push((i, jaw_in_world));
        }
        if settled.is_some() && self.grasp_misses[i] > 0 {
            self.grasp_misses[i] -= 1;
            return;
        }
        if let Some(rest) = settled {
            self.pinched[i] = self.pinches[i] > 0;
            self.pinches[i] = self.pinches[i].saturating_sub(1);
            let origin = rest.inverse() * nalgebra::Point3::origin();
            let arc = self.needle.arc_angle;
            let s = (0..=2000)
                .map(|k| arc * k as f64 / 2000.0)
                .min_by(|a, b| {
                    let da = (self.needle.point_at(*a) - origin).norm();
                    let db = (self.needle.point_at(*b) - origin).norm();
                    da.total_cmp(&db)
                })
                .unwrap_or(0.0);
            self.grasps.push((i, s));
            self.holders[i] = Some(rest);
            self.needle_in_world = jaw_in_world * rest;
        }
    }
}

/// An `IdealArm` placed in the world.
#[derive(Debug)]
pub struct WorldArm {
    pub inner: IdealArm,
    pub world: Shared,
    pub index: usize,
}

impl WorldArm {
    fn jaw_in_world(&mut self) -> Isometry3<f64> {
        let tip = self.inner.measured_cp().map(|c| c.tip_in_base);
        let base = self.world.borrow().base_in_world[self.index];
        base * tip.unwrap_or_else(|_| Isometry3::identity())
    }

    fn moved(&mut self) {
        let j = self.jaw_in_world();
        self.world.borrow_mut().update_after_motion(self.index, j);
    }
}

impl ErrorType for WorldArm {
    type Error = HalError;
}

impl Arm for WorldArm {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn configuration_js(&self) -> &[JointInfo] {
        self.inner.configuration_js()
    }
    fn operating_state(&mut self) -> Result<OperatingStatus, HalError> {
        self.inner.operating_state()
    }
    fn state_command(&mut self, command: StateCommand) -> Result<(), HalError> {
        self.inner.state_command(command)
    }
    fn measured_js(&mut self) -> Result<JointState, HalError> {
        self.inner.measured_js()
    }
    fn setpoint_js(&mut self) -> Result<JointState, HalError> {
        self.inner.setpoint_js()
    }
    fn measured_cp(&mut self) -> Result<CartesianState, HalError> {
        self.inner.measured_cp()
    }
    fn setpoint_cp(&mut self) -> Result<CartesianState, HalError> {
        self.inner.setpoint_cp()
    }
    fn servo_jp(&mut self, position: &[f64]) -> Result<(), HalError> {
        self.inner.servo_jp(position)?;
        self.moved();
        Ok(())
    }
    fn servo_cp(&mut self, tip_in_base: &Isometry3<f64>) -> Result<(), HalError> {
        self.inner.servo_cp(tip_in_base)?;
        self.moved();
        Ok(())
    }
    fn move_jp(&mut self, goal: &[f64]) -> Result<(), HalError> {
        self.inner.move_jp(goal)?;
        self.moved();
        Ok(())
    }
    fn move_cp(&mut self, goal: &Isometry3<f64>) -> Result<(), HalError> {
        self.inner.move_cp(goal)?;
        self.moved();
        Ok(())
    }
    fn hold(&mut self) -> Result<(), HalError> {
        self.inner.hold()
    }
    fn trajectory_limits(&self) -> TrajectoryLimits {
        self.inner.trajectory_limits()
    }
    fn set_trajectory_limits(&mut self, limits: TrajectoryLimits) -> Result<(), HalError> {
        self.inner.set_trajectory_limits(limits)
    }
}

impl Gripper for WorldArm {
    fn jaw_measured_js(&mut self) -> Result<JointState, HalError> {
        // a jaw holding the needle stops on the wire (seated in the groove with SNAP), one
        // closed on nothing where the jaws meet
        let mut js = self.inner.jaw_measured_js()?;
        let w = self.world.borrow();
        let stop = if w.holders[self.index].is_some() {
            let geometry = w.snap.unwrap_or_default();
            let in_groove = w.snap.is_some() && !w.pinched[self.index];
            geometry.contact_angle(w.needle.wire_diameter, in_groove)
        } else {
            0.0
        };
        if let Some(q) = js.position.first_mut() {
            *q = q.max(stop) - w.jaw_zero_offset[self.index];
        }
        Ok(js)
    }
    fn jaw_setpoint_js(&mut self) -> Result<JointState, HalError> {
        self.inner.jaw_setpoint_js()
    }
    fn jaw_servo_jp(&mut self, angle: f64) -> Result<(), HalError> {
        self.jaw_move_jp(angle)
    }
    fn jaw_move_jp(&mut self, angle: f64) -> Result<(), HalError> {
        self.inner.jaw_move_jp(angle)?;
        let closing = angle <= 0.0;
        let j = self.jaw_in_world();
        let mut w = self.world.borrow_mut();
        let i = self.index;
        if closing && !w.jaw_closed[i] {
            w.close(i, j);
        } else if !closing {
            w.holders[i] = None;
        }
        w.jaw_closed[i] = closing;
        Ok(())
    }
}

/// Reports the true needle pose (times `bias`), or loses it on demand.
#[derive(Debug)]
pub struct TruthPerception {
    pub world: Shared,
    pub bias: Isometry3<f64>,
    /// The next n estimates fail.
    pub lose_next: u32,
    /// Every estimate fails.
    pub blind: bool,
    pub calls: usize,
    pub hints: Vec<NeedleHint>,
}

impl NeedlePerception for TruthPerception {
    fn estimate(
        &mut self,
        frame: &StereoFrame,
        _calibration: &StereoCalibration,
        hint: Option<&NeedleHint>,
    ) -> Result<NeedleEstimate, PerceptionError> {
        self.calls += 1;
        if let Some(h) = hint {
            self.hints.push(h.clone());
        }
        if self.blind || self.lose_next > 0 {
            self.lose_next = self.lose_next.saturating_sub(1);
            return Err(PerceptionError::NotFound {
                reason: "scripted loss".into(),
            });
        }
        let w = self.world.borrow();
        Ok(NeedleEstimate::from_needle_pose(
            &w.needle,
            self.bias * w.needle_in_world,
            0.9,
            frame.timestamp,
        ))
    }
}

pub fn right_base() -> Isometry3<f64> {
    Isometry3::translation(0.1, 0.0, 0.15)
}

pub fn left_base() -> Isometry3<f64> {
    Isometry3::translation(-0.1, 0.0, 0.15)
}

pub fn calibration() -> StereoCalibration {
    let cam = CameraModel {
        intrinsics: Intrinsics::prosilica_gc1290c_6mm(),
        distortion: Distortion::default(),
    };
    StereoCalibration {
        left: cam,
        right: cam,
        left_in_right: Isometry3::translation(-0.1, 0.0, 0.0),
        registrations: vec![
            RobotRegistration {
                robot: "PSM1".into(),
                left_camera_in_base: right_base().inverse(),
            },
            RobotRegistration {
                robot: "PSM2".into(),
                left_camera_in_base: left_base().inverse(),
            },
        ],
    }
}

pub fn input() -> SurgeonInput {
    SurgeonInput {
        wound_path: vec![Point3::new(-0.006, 0.0, 0.2), Point3::new(0.006, 0.0, 0.2)],
        width: 0.0237,
        depth: 0.005,
        pitch: 0.003,
        surface_normal: Vector3::new(0.0, 0.0, -1.0),
        throws: Some(4),
    }
}

/// Everything a test needs.
pub struct Rig {
    pub world: Shared,
    pub clock: Arc<ManualClock>,
    pub right: WorldArm,
    pub left: WorldArm,
    pub camera: IdealStereoCamera,
    pub perception: TruthPerception,
}

/// A rig with the needle held by the right arm in its SNAP rest pose at `config`'s suture
/// grasp parameter; `base_error` shifts the true right base from its registration.
pub fn rig(config: &TaskConfig, base_error: Isometry3<f64>) -> Rig {
    let clock = Arc::new(ManualClock::new());
    let c: Arc<dyn Clock> = clock.clone();
    let snap = config.snap.unwrap_or_default();
    let (lo, _) = snap.graspable_range(&config.needle).unwrap();
    let s = config
        .handling
        .suture_grasp_s
        .unwrap_or(lo + mts_fsm::GRASP_MARGIN_RAD);
    let rest = snap.needle_in_jaw(&config.needle, s).unwrap();
    let bases = [base_error * right_base(), left_base()];
    let jaw_r = Isometry3::new(Vector3::new(0.01, 0.0, 0.17), Vector3::new(0.3, 0.2, 0.1));
    let jaw_l = Isometry3::new(
        Vector3::new(-0.03, 0.01, 0.17),
        Vector3::new(-0.2, 0.1, 0.0),
    );
    let world = Rc::new(RefCell::new(World {
        needle: config.needle,
        snap: config.snap,
        needle_in_world: jaw_r * rest,
        holders: [Some(rest), None],
        base_in_world: bases,
        jaw_closed: [true, false],
        grasp_misses: [0, 0],
        pinches: [0, 0],
        pinched: [false, false],
        grasps: Vec::new(),
        closings: Vec::new(),
        surface_z: 0.2,
        slip_depth: f64::INFINITY,
        slip: None,
        motions: [0, 0],
        jaw_zero_offset: [0.0, 0.0],
    }));
    let right = WorldArm {
        inner: IdealArm::ready_at("PSM1", c.clone(), &(bases[0].inverse() * jaw_r)),
        world: world.clone(),
        index: 0,
    };
    let mut left = WorldArm {
        inner: IdealArm::ready_at("PSM2", c.clone(), &(bases[1].inverse() * jaw_l)),
        world: world.clone(),
        index: 1,
    };
    left.inner
        .jaw_move_jp(mts_hal::gripper::JAW_OPEN_RAD)
        .unwrap();
    // the right jaw is closed on the needle it holds
    let mut right = right;
    right
        .inner
        .jaw_move_jp(mts_hal::gripper::JAW_CLOSED_RAD)
        .unwrap();
    right.inner.log.clear();
    let perception = TruthPerception {
        world: world.clone(),
        bias: Isometry3::identity(),
        lose_next: 0,
        blind: false,
        calls: 0,
        hints: Vec::new(),
    };
    Rig {
        world,
        clock,
        right,
        left,
        camera: IdealStereoCamera::new(calibration()),
        perception,
    }
}

/// A small translation.
pub fn shift(x: f64, y: f64, z: f64) -> Isometry3<f64> {
    Isometry3::from_parts(
        Translation3::new(x, y, z),
        nalgebra::UnitQuaternion::identity(),
    )
}
