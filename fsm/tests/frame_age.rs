//! Frames exposed while an arm still moved are not used: with a camera whose frames arrive
//! 50 ms after their exposure (stamped with it, as a lab camera's are), every estimate the
//! machine accepts comes from a frame exposed after both arms' last motion before it, and the
//! task still succeeds.

mod common;

use common::*;
use mts_fsm::{ArcPlanner, Role, SutureTask, TaskConfig, TaskOutcome, TaskStatus};
use mts_hal::mock::{IdealStereoCamera, ManualClock};
use mts_hal::{
    Arm, Clock, ErrorType, Gripper, HalError, StereoCalibration, StereoCamera, StereoFrame,
};
use nalgebra::Isometry3;
use std::sync::Arc;
use std::time::Duration;

/// A camera whose frames were exposed `late` before they are captured.
struct LateCamera {
    inner: IdealStereoCamera,
    clock: Arc<ManualClock>,
    late: Duration,
}

impl ErrorType for LateCamera {
    type Error = HalError;
}

impl StereoCamera for LateCamera {
    fn capture_into(&mut self, frame: &mut StereoFrame) -> Result<(), HalError> {
        self.inner.capture_into(frame)?;
        frame.timestamp = self.clock.now().saturating_sub(self.late);
        Ok(())
    }
    fn calibration(&self) -> &StereoCalibration {
        self.inner.calibration()
    }
}

#[test]
fn no_estimate_comes_from_a_frame_exposed_during_a_motion() {
    let cfg = TaskConfig::default();
    let r = rig(&cfg, Isometry3::identity());
    let clock = r.clock.clone();
    let c: Arc<dyn Clock> = clock.clone();
    let camera = LateCamera {
        inner: r.camera,
        clock: clock.clone(),
        late: Duration::from_millis(50),
    };
    let period = cfg.period_duration();
    let mut task = SutureTask::new(
        cfg,
        r.right,
        r.left,
        camera,
        ArcPlanner::default(),
        r.perception,
        c,
    )
    .unwrap();
    task.start(input()).unwrap();
    let roles = [Role::Right, Role::Left];
    let pose = |task: &mut SutureTask<_, _, _, _>, role: Role| {
        let arm: &mut WorldArm = task.arm_mut(role);
        let tip = arm.measured_cp().unwrap().tip_in_base;
        let jaw = arm.jaw_measured_js().unwrap().position[0];
        (tip, jaw)
    };
    let mut last = roles.map(|role| pose(&mut task, role));
    let mut last_motion = Duration::ZERO;
    let mut seen: Option<Duration> = None;
    let mut checked = 0;
    for _ in 0..2_000_000 {
        let status = task.step();
        if let Some(e) = task.last_estimate() {
            if seen != Some(e.timestamp) {
                seen = Some(e.timestamp);
                checked += 1;
                assert!(
                    e.timestamp >= last_motion,
                    "an estimate at {:?} from a frame exposed at {:?}, before the arms' last \
                     motion at {:?}",
                    clock.now(),
                    e.timestamp,
                    last_motion
                );
            }
        }
        for (i, role) in roles.into_iter().enumerate() {
            let now = pose(&mut task, role);
            if now != last[i] {
                last_motion = clock.now();
                last[i] = now;
            }
        }
        if status == TaskStatus::Finished {
            break;
        }
        clock.advance(period);
    }
    assert_eq!(task.report().outcome, TaskOutcome::Success);
    assert!(checked > 20, "only {checked} estimates");
}
