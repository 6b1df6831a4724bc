//! Decorators refuse with the joint named; plain types survive serde round trips.

use mts_hal::limits::{
    GuardError, JointLimitGuard, VelocityLimitGuard, WorkspaceBox, WorkspaceLimitGuard,
};
use mts_hal::mock::{IdealArm, ManualClock};
use mts_hal::*;
use nalgebra::{Isometry3, Translation3, UnitQuaternion};
use std::sync::Arc;
use std::time::Duration;

fn arm(clock: &Arc<ManualClock>) -> IdealArm {
    IdealArm::ready_at("PSM1", clock.clone(), &Isometry3::identity())
}

/// Joint max velocity 0.2 m/s × ratio 0.5 = 0.1 m/s; tip 0.05 m/s; min period 1 ms.
fn velocity_guard(clock: &Arc<ManualClock>) -> VelocityLimitGuard<IdealArm, Arc<ManualClock>> {
    VelocityLimitGuard::new(
        arm(clock),
        clock.clone(),
        0.5,
        0.05,
        Duration::from_millis(1),
    )
}

#[test]
fn joint_limit_is_refused_with_the_joint_named_and_nothing_sent() {
    let clock = Arc::new(ManualClock::new());
    let mut g = JointLimitGuard::new(arm(&clock), 0.01);
    // joint "z" (index 2) limit is ±0.5 m, shrunk by the 1 cm margin to ±0.49
    let err = g.move_jp(&[0.0, 0.0, 0.495, 0.0, 0.0, 0.0]).unwrap_err();
    match &err {
        GuardError::JointLimit {
            joint,
            value,
            upper,
            ..
        } => {
            assert_eq!(joint, "z");
            assert_eq!(*value, 0.495);
            assert!((upper - 0.49).abs() < 1e-12);
        }
        other => panic!("wrong error {other:?}"),
    }
    assert_eq!(err.kind(), ErrorKind::LimitViolated);
    assert!(err.to_string().contains("joint z"));
    assert!(
        g.inner().log.is_empty(),
        "a refused command reached the arm"
    );
    g.move_jp(&[0.0, 0.0, 0.48, 0.0, 0.0, 0.0]).unwrap();
    assert_eq!(g.inner().log.len(), 1);
    // wrong length and NaN are invalid arguments
    assert_eq!(
        g.servo_jp(&[0.0; 5]).unwrap_err().kind(),
        ErrorKind::InvalidArgument
    );
    let e = g
        .servo_jp(&[0.0, f64::NAN, 0.0, 0.0, 0.0, 0.0])
        .unwrap_err();
    assert!(e.to_string().contains("joint y"), "{e}");
}

#[test]
fn velocity_limit_uses_the_clock() {
    let clock = Arc::new(ManualClock::new());
    let mut g = velocity_guard(&clock);
    clock.advance(Duration::from_millis(10));
    // 0.5 mm in the first 1 ms window... the first command is compared with the set point
    g.servo_jp(&[0.0, 0.0, 5e-5, 0.0, 0.0, 0.0]).unwrap();
    clock.advance(Duration::from_millis(10));
    // 2 mm in 10 ms = 0.2 m/s > 0.1 m/s: refused, joint named
    match g.servo_jp(&[0.0, 0.0, 2.05e-3, 0.0, 0.0, 0.0]).unwrap_err() {
        GuardError::Velocity { what, speed, max } => {
            assert_eq!(what, "z");
            assert!((speed - 0.2).abs() < 1e-9, "{speed}");
            assert!((max - 0.1).abs() < 1e-12);
        }
        other => panic!("{other:?}"),
    }
    // 0.5 mm in 10 ms = 0.05 m/s: accepted
    g.servo_jp(&[0.0, 0.0, 5.5e-4, 0.0, 0.0, 0.0]).unwrap();
    // tip speed: 1 mm in 10 ms = 0.1 m/s > 0.05 m/s
    clock.advance(Duration::from_millis(10));
    let p = Isometry3::translation(0.0, 0.0, 5.5e-4 + 1e-3);
    assert!(matches!(g.servo_cp(&p), Err(GuardError::Velocity { .. })));
}

/// After an arm fault the arm sags, is enabled again and holds where it is: the guard measures
/// the next streamed step from that set point, not from the last one streamed before the fault
/// (which would read as a jump at tool-tip speed).
#[test]
fn velocity_limit_restarts_from_the_arm_after_a_state_command_or_hold() {
    let clock = Arc::new(ManualClock::new());
    let mut g = velocity_guard(&clock);
    let before = Isometry3::translation(0.0, 0.0, 0.0);
    g.servo_cp(&before).unwrap();
    // the arm moves 100 mm without the guard (unpowered sag, a move by another client) in 1 s
    clock.advance(Duration::from_secs(1));
    let sagged = Isometry3::translation(0.0, 0.0, 0.1);
    g.inner().move_cp(&sagged).unwrap();
    let step = Isometry3::translation(0.0, 0.0, 0.1 + 1e-5);
    // measured from the set point streamed before: 100 mm in 1 s = 0.1 m/s > 0.05 m/s
    assert!(matches!(
        g.servo_cp(&step),
        Err(GuardError::Velocity { .. })
    ));
    // after the arm is enabled again, the step is measured from its own set point: 10 µm
    g.state_command(StateCommand::Enable).unwrap();
    g.servo_cp(&step).unwrap();
    // and the same after a hold
    clock.advance(Duration::from_secs(1));
    g.inner().move_cp(&before).unwrap();
    g.hold().unwrap();
    g.servo_cp(&Isometry3::translation(0.0, 0.0, 1e-5)).unwrap();
}

#[test]
fn workspace_limit_names_the_axis_and_rejects_nan() {
    let clock = Arc::new(ManualClock::new());
    let bounds = WorkspaceBox {
        min: [-0.05, -0.05, -0.2],
        max: [0.05, 0.05, 0.0],
    };
    let mut g = WorkspaceLimitGuard::new(arm(&clock), bounds);
    match g
        .move_cp(&Isometry3::translation(0.0, 0.06, -0.1))
        .unwrap_err()
    {
        GuardError::Workspace {
            axis, value, max, ..
        } => {
            assert_eq!(axis, 'y');
            assert_eq!(value, 0.06);
            assert_eq!(max, 0.05);
        }
        other => panic!("{other:?}"),
    }
    let nan = Isometry3::translation(f64::NAN, 0.0, -0.1);
    assert_eq!(
        g.servo_cp(&nan).unwrap_err().kind(),
        ErrorKind::InvalidArgument
    );
    g.move_cp(&Isometry3::translation(0.0, 0.01, -0.1)).unwrap();
    // decorators stack and keep the gripper
    let mut both = JointLimitGuard::new(g, 0.0);
    both.close().unwrap();
    assert!(both.inner().inner().jaw() < 0.0);
}

#[test]
fn device_errors_keep_their_kind_through_decorators() {
    let clock = Arc::new(ManualClock::new());
    let mut a = arm(&clock);
    a.fail_next(ErrorKind::CommunicationLost);
    let mut g = JointLimitGuard::new(a, 0.0);
    assert_eq!(
        g.measured_js().unwrap_err().kind(),
        ErrorKind::CommunicationLost
    );
    // and through erasure into a trait object
    let mut boxed: Box<dyn Arm<Error = HalError>> = Box::new(ErasedArm(g));
    assert_eq!(boxed.name(), "PSM1");
    assert!(boxed.measured_cp().is_ok());
}

#[test]
fn serde_round_trips() {
    fn rt<T: serde::Serialize + serde::de::DeserializeOwned + PartialEq + std::fmt::Debug>(v: &T) {
        let s = serde_json::to_string(v).unwrap();
        let back: T = serde_json::from_str(&s).unwrap();
        assert_eq!(&back, v, "{s}");
    }
    rt(&JointState {
        position: vec![0.1, -0.2, 0.13],
        velocity: vec![0.0, 1.0, 2.0],
        effort: vec![],
        timestamp: Duration::from_micros(1234567),
    });
    rt(&CartesianState {
        tip_in_base: Isometry3::from_parts(
            Translation3::new(0.01, 0.02, 0.03),
            UnitQuaternion::from_euler_angles(0.3, 0.2, 0.1),
        ),
        timestamp: Duration::from_millis(3),
    });
    rt(&OperatingStatus {
        state: OperatingState::Fault,
        is_homed: true,
        is_busy: false,
        fault_reason: Some("watchdog".into()),
    });
    rt(&StateCommand::Resume);
    rt(&SnapJaw::default());
    rt(&SnapJaw::default().capture_region());
    rt(&SutureNeedle::default());
    rt(&HalError::new(ErrorKind::Timeout, "x"));
    rt(&StereoCalibration {
        left: CameraModel {
            intrinsics: Intrinsics::prosilica_gc1290c_6mm(),
            distortion: Distortion::default(),
        },
        right: CameraModel {
            intrinsics: Intrinsics::prosilica_gc1290c_6mm(),
            distortion: Distortion {
                k1: -0.1,
                ..Default::default()
            },
        },
        left_in_right: Isometry3::translation(-0.2, 0.0, 0.0),
        registrations: vec![RobotRegistration {
            robot: "PSM1".into(),
            left_camera_in_base: Isometry3::identity(),
        }],
    });
    let img = Image {
        width: 2,
        height: 1,
        data: vec![1, 2, 3, 4, 5, 6],
    };
    rt(&StereoFrame {
        left: img.clone(),
        right: img,
        timestamp: Duration::from_millis(33),
    });
    assert_eq!("home".parse::<StateCommand>().unwrap(), StateCommand::Home);
    assert!("fly".parse::<StateCommand>().is_err());
}
