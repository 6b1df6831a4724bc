//! Four throws with ideal arms (mts-hal mocks), the constant-curvature planner and open-loop
//! perception on a manual clock: prints the time per step and per throw, and the run report as
//! JSON with `--json`. `cargo run -p mts-fsm --example ideal_run [-- --json]`.

use mts_fsm::{ArcPlanner, OpenLoopPerception, SurgeonInput, SutureTask, TaskConfig};
use mts_hal::mock::{IdealArm, IdealStereoCamera, ManualClock};
use mts_hal::{CameraModel, Clock, Distortion, Intrinsics, RobotRegistration, StereoCalibration};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use std::sync::Arc;

fn main() -> anyhow::Result<()> {
    let base_r = Isometry3::translation(0.1, 0.0, 0.15);
    let base_l = Isometry3::translation(-0.1, 0.0, 0.15);
    let cam = CameraModel {
        intrinsics: Intrinsics::prosilica_gc1290c_6mm(),
        distortion: Distortion::default(),
    };
    let calibration = StereoCalibration {
        left: cam,
        right: cam,
        left_in_right: Isometry3::translation(-0.1, 0.0, 0.0),
        registrations: vec![
            RobotRegistration {
                robot: "PSM1".into(),
                left_camera_in_base: base_r.inverse(),
            },
            RobotRegistration {
                robot: "PSM2".into(),
                left_camera_in_base: base_l.inverse(),
            },
        ],
    };
    let clock = Arc::new(ManualClock::new());
    let c: Arc<dyn Clock> = clock.clone();
    let start = Isometry3::from_parts(
        Translation3::new(-0.02, 0.0, 0.02),
        UnitQuaternion::identity(),
    );
    let right = IdealArm::ready_at("PSM1", c.clone(), &start);
    let left = IdealArm::ready_at("PSM2", c.clone(), &start.inverse());
    let config = TaskConfig::default();
    let perception = OpenLoopPerception::new(config.needle);
    let mut task = SutureTask::new(
        config,
        right,
        left,
        IdealStereoCamera::new(calibration),
        ArcPlanner::default(),
        perception,
        c,
    )?;
    let input = SurgeonInput {
        wound_path: vec![Point3::new(-0.006, 0.0, 0.2), Point3::new(0.006, 0.0, 0.2)],
        width: 0.0237,
        depth: 0.005,
        pitch: 0.003,
        surface_normal: Vector3::new(0.0, 0.0, -1.0),
        throws: Some(4),
    };
    let wall = std::time::Instant::now();
    let report = task.run(input)?.clone();
    let wall = wall.elapsed().as_secs_f64();
    if std::env::args().any(|a| a == "--json") {
        println!("{}", serde_json::to_string_pretty(&report)?);
        return Ok(());
    }
    println!("throw  S1     S2     S3     S4     S5     total (s)");
    for t in &report.throws {
        let s = t.step_times;
        println!(
            "{:>5}  {:5.1}  {:5.1}  {:5.1}  {:5.1}  {:5.1}  {:6.1}",
            t.index, s.orient, s.insert, s.grasp, s.pull, s.handoff, t.duration
        );
    }
    println!(
        "outcome {:?}; {} of {} throws; task {:.1} s simulated at {} m/s, {:.3} s wall; {} transitions",
        report.outcome,
        report.throws_completed,
        report.throws_planned,
        report.total_time,
        report.top_speed,
        wall,
        report.transitions.len()
    );
    Ok(())
}
