//! The state machine against the HAL doubles, in a small kinematic world (tests/common), with
//! failures injected at each step.

mod common;

use common::*;
use mts_fsm::{
    ArcPlanner, FailureCause, FailureMode, Manipulator, PlanError, Role, RunReport, SurgeonInput,
    SutureTask, TaskConfig, TaskOutcome, TaskStatus, ThrowOutcome, ThrowPlan, ThrowPlanner,
};
use mts_hal::mock::{Command, IdealStereoCamera, ManualClock};
use mts_hal::{ErrorKind, HalError, SutureNeedle};
use nalgebra::{Isometry3, UnitQuaternion, Vector3};
use std::sync::Arc;
use std::time::Duration;

type Task<P = ArcPlanner> = SutureTask<WorldArm, IdealStereoCamera, P, TruthPerception>;

struct Harness<P: ThrowPlanner = ArcPlanner> {
    task: Task<P>,
    world: Shared,
    clock: Arc<ManualClock>,
    period: Duration,
}

fn harness_with<P: ThrowPlanner>(
    cfg: TaskConfig,
    base_error: Isometry3<f64>,
    planner: P,
) -> Harness<P> {
    let r = rig(&cfg, base_error);
    let world = r.world.clone();
    let clock = r.clock.clone();
    let c: Arc<dyn mts_hal::Clock> = clock.clone();
    let period = cfg.period_duration();
    let task = SutureTask::new(cfg, r.right, r.left, r.camera, planner, r.perception, c).unwrap();
    Harness {
        task,
        world,
        clock,
        period,
    }
}

fn harness(cfg: TaskConfig) -> Harness {
    harness_with(cfg, Isometry3::identity(), ArcPlanner::default())
}

impl<P: ThrowPlanner> Harness<P> {
    fn start(&mut self) {
        self.task.start(input()).unwrap();
    }

    /// Steps (advancing the clock one period each) until `until` holds for the state label or
    /// the task ends; returns whether `until` was met.
    fn run_until(&mut self, until: impl Fn(&str, usize) -> bool) -> bool {
        for _ in 0..2_000_000 {
            if until(&self.task.state_label(), self.task.current_throw()) {
                return true;
            }
            if self.task.step() == TaskStatus::Finished {
                return false;
            }
            self.clock.advance(self.period);
        }
        panic!("task did not finish");
    }

    fn finish(&mut self) -> RunReport {
        assert!(!self.run_until(|_, _| false));
        self.task.report().clone()
    }

    /// `start`, then `finish`.
    fn run(&mut self) -> RunReport {
        self.start();
        self.finish()
    }

    /// [`Harness::run`], asserting the task succeeded (the failures are printed if not).
    fn run_to_success(&mut self) -> RunReport {
        let report = self.run();
        assert_success(&report);
        report
    }
}

fn assert_success(report: &RunReport) {
    assert_eq!(
        report.outcome,
        TaskOutcome::Success,
        "{:#?}",
        failures(report)
    );
}

fn failures(report: &RunReport) -> Vec<(FailureMode, FailureCause, bool)> {
    report
        .throws
        .iter()
        .flat_map(|t| t.failures.iter())
        .map(|f| (f.mode, f.cause.clone(), f.retried))
        .collect()
}

/// Runs `h` to success and asserts its one failure was the left jaw's missed grasp (read as
/// empty); the report for more checks.
fn run_with_one_left_miss(h: &mut Harness) -> RunReport {
    let report = h.run_to_success();
    let f = failures(&report);
    assert_eq!(f.len(), 1, "{f:#?}");
    assert!(matches!(
        f[0].1,
        FailureCause::JawEmpty {
            role: Role::Left,
            ..
        }
    ));
    report
}

#[test]
fn four_throws_succeed_with_every_step_logged() {
    let cfg = TaskConfig::default();
    let helix = mts_fsm::geometry::helix_turn_length(cfg.needle.radius, 0.003);
    let mut h = harness(cfg.clone());
    let report = h.run_to_success();
    assert_eq!(report.throws_planned, 4);
    assert_eq!(report.throws_completed, 4);
    assert_eq!(report.throws_attempted, 4);
    for t in &report.throws {
        assert_eq!(t.outcome, ThrowOutcome::Success);
        assert!(t.failures.is_empty());
        let s = t.step_times;
        for (name, v) in [
            ("orient", s.orient),
            ("insert", s.insert),
            ("grasp", s.grasp),
            ("pull", s.pull),
            ("handoff", s.handoff),
        ] {
            assert!(v > 0.0, "throw {} step {name} took no time", t.index);
        }
        assert!(
            (s.total() - t.duration).abs() < 0.05,
            "{} vs {}",
            s.total(),
            t.duration
        );
        assert!(
            t.exit_error.unwrap() < 1e-6,
            "ideal world: exit error {:?}",
            t.exit_error
        );
        assert!(!t.executed_tip_path.is_empty() && !t.perceived_tip_path.is_empty());
        assert!((t.thread.helix_estimate - helix).abs() < 1e-6);
        // the suture end was pulled to the commanded distance from the exit
        assert!(
            (t.thread.measured_pull - t.thread.pull_distance).abs() < 1e-6,
            "{:?}",
            t.thread
        );
    }
    // the budget shrinks by one helical loop per throw; the pull is capped by the workspace
    let budget = cfg.thread.length - cfg.thread.tail;
    assert!((report.thread_remaining - (budget - 4.0 * helix)).abs() < 1e-9);
    assert!((report.throws[3].thread.free_after - (budget - 4.0 * helix)).abs() < 1e-9);
    assert!(report.throws[0].thread.pull_distance <= cfg.thread.max_pull + 1e-12);
    // every step of every throw appears in the transition log, in order, with increasing time
    for j in 0..4 {
        let labels: Vec<&str> = report
            .transitions
            .iter()
            .filter(|t| t.throw == Some(j))
            .map(|t| t.to.as_str())
            .collect();
        let mut k = 0;
        for step in ["s1 ", "s2 ", "s3 ", "s4 ", "s5 "] {
            let found = labels[k..].iter().position(|l| l.starts_with(step));
            let Some(i) = found else {
                panic!("throw {j}: no {step} after index {k} in {labels:?}");
            };
            k += i;
        }
    }
    assert!(report
        .transitions
        .windows(2)
        .all(|w| w[0].time <= w[1].time));
    assert_eq!(report.transitions.last().unwrap().to, "done");
    // task time is the set-up before the first throw (the jaws' zero reference; planning takes
    // no clock time here) plus the sum of the throws
    let sum: f64 = report.throws.iter().map(|t| t.duration).sum();
    assert!(report.throws[0].start > 0.5 && report.throws[0].start < 2.0);
    assert!(
        (report.total_time - report.throws[0].start - sum).abs() < 0.1,
        "{} vs {sum}",
        report.total_time
    );
    // the report round-trips through JSON
    let json = serde_json::to_string(&report).unwrap();
    let back: RunReport = serde_json::from_str(&json).unwrap();
    assert_eq!(back.throws_completed, 4);
    assert!(json.contains("\"step_times\""));
}

#[test]
fn streamed_set_points_respect_the_speed_limit() {
    let mut cfg = TaskConfig::default();
    cfg.speeds.free = 0.02;
    cfg.speeds.tissue = 0.005;
    let mut h = harness(cfg.clone());
    let report = h.run();
    assert_eq!(report.outcome, TaskOutcome::Success);
    let step_max = cfg.speeds.free * cfg.period * (1.0 + 1e-9);
    for role in [Role::Right, Role::Left] {
        let log = &h.task.arm_mut(role).inner.log;
        let points: Vec<Vector3<f64>> = log
            .iter()
            .filter_map(|c| match c {
                Command::ServoCp(p) => Some(p.translation.vector),
                _ => None,
            })
            .collect();
        assert!(points.len() > 100);
        let fastest = points
            .windows(2)
            .map(|w| (w[1] - w[0]).norm())
            .fold(0.0, f64::max);
        assert!(
            fastest <= step_max,
            "{role:?}: {fastest} m per period > {step_max}"
        );
    }
    // the slower robot takes longer than at the report's 3 cm/s (not 1.5 times: turns, such
    // as the right wrist's unwinding after each insertion, go at the angular speed)
    let mut fast = harness(TaskConfig::default());
    fast.start();
    let fast = fast.finish();
    assert!(
        report.total_time > 1.15 * fast.total_time,
        "{} vs {}",
        report.total_time,
        fast.total_time
    );
}

#[test]
fn perception_corrects_a_registration_error() {
    // the right arm's true base is 2.5 mm and 2° off its registration: open loop, every jaw
    // goal would be off; the estimates pull the grasp belief onto the truth
    let err = Isometry3::from_parts(
        nalgebra::Translation3::new(0.0015, -0.002, 0.0005),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 2f64.to_radians()),
    );
    // the lab knows its registration is this poor and tells the error belief (the base is
    // ~15 cm from the wound, so 2° there is ~5 mm at the wound)
    let mut cfg = TaskConfig::default();
    cfg.belief.registration = mts_fsm::belief::PoseSigma::mm_deg(6.0, 2.0);
    let mut h = harness_with(cfg, err, ArcPlanner::default());
    let report = h.run_to_success();
    let worst = |t: &mts_fsm::ThrowReport| {
        t.replans
            .iter()
            .map(|r| r.deviation)
            .filter(|d| d.is_finite())
            .fold(0.0, f64::max)
    };
    for t in &report.throws {
        let e = t.exit_error.unwrap();
        assert!(
            e < TaskConfig::default().insertion.exit_tolerance,
            "throw {}: {e}",
            t.index
        );
    }
    // S1's estimates corrected the arm in full before the insertion: every throw's pre-entry
    // visual servo ends within its tolerance, and no insertion leaves the plan by more than
    // the re-plan threshold; the arm's world-frame correction serves the later throws
    let ic = TaskConfig::default().insertion;
    for t in &report.throws {
        let last = t
            .servo_residuals
            .last()
            .expect("the servo measured the tip");
        assert!(last[0] <= ic.servo_tolerance, "throw {}: {last:?}", t.index);
        assert!(
            worst(t) < ic.replan_threshold,
            "throw {}: {}",
            t.index,
            worst(t)
        );
    }
}

#[test]
fn arm_fault_during_insertion_is_reset_and_retried() {
    let mut h = harness(TaskConfig::default());
    h.start();
    assert!(h.run_until(|s, j| j == 1 && s == "s2 insert/advance"));
    // a few periods into the insertion of throw 1
    for _ in 0..30 {
        h.task.step();
        h.clock.advance(h.period);
    }
    h.task.arm_mut(Role::Right).inner.trip("watchdog");
    let report = h.finish();
    assert_success(&report);
    let f = failures(&report);
    assert_eq!(f.len(), 1, "{f:#?}");
    assert_eq!(f[0].0, FailureMode::NeedleInsertion);
    assert!(matches!(
        f[0].1,
        FailureCause::Arm {
            role: Role::Right,
            kind: ErrorKind::Fault,
            ..
        }
    ));
    assert!(f[0].2, "retried");
    assert_eq!(report.arm_resets, 1);
    assert_eq!(report.throws[1].failures[0].step, "S2");
    assert!(report.throws[1].step_times.recovery > 0.0);
    // the arm was disabled and enabled again
    let log = &h.task.arm_mut(Role::Right).inner.log;
    assert!(log.contains(&Command::State(mts_hal::StateCommand::Disable)));
    assert!(log.contains(&Command::State(mts_hal::StateCommand::Enable)));
}

#[test]
fn lost_communication_is_final() {
    let mut h = harness(TaskConfig::default());
    h.start();
    assert!(h.run_until(|s, j| j == 0 && s.starts_with("s3 grasp/close")));
    h.task
        .arm_mut(Role::Left)
        .inner
        .fail_next(ErrorKind::CommunicationLost);
    let report = h.finish();
    match &report.outcome {
        TaskOutcome::Failed { throw, mode, cause } => {
            assert_eq!(*throw, 0);
            assert_eq!(*mode, FailureMode::GraspPull);
            assert!(matches!(
                cause,
                FailureCause::Arm {
                    role: Role::Left,
                    kind: ErrorKind::CommunicationLost,
                    ..
                }
            ));
        }
        o => panic!("{o:?}"),
    }
    assert_eq!(report.throws_completed, 0);
    assert_eq!(report.throws_attempted, 1);
    assert!(!failures(&report)[0].2, "not retried");
    assert_eq!(report.throws[1].outcome, ThrowOutcome::NotAttempted);
}

#[test]
fn perception_loss_in_orientation_is_retried_then_bounded() {
    // a loss shorter than the capture retries is absorbed without a failure
    let cfg = TaskConfig::default();
    let mut h = harness(cfg.clone());
    h.task.perception_mut().lose_next = cfg.perception.retries;
    let report = h.run();
    assert_eq!(report.outcome, TaskOutcome::Success);
    assert!(failures(&report).is_empty());

    // one more miss is an N.I. failure, recovered by a new orientation
    let mut h = harness(cfg.clone());
    h.task.perception_mut().lose_next = cfg.perception.retries + 1;
    let report = h.run();
    assert_eq!(report.outcome, TaskOutcome::Success);
    let f = failures(&report);
    assert_eq!(f.len(), 1);
    assert_eq!(f[0].0, FailureMode::NeedleInsertion);
    assert!(matches!(f[0].1, FailureCause::PerceptionLost { .. }));

    // a blind tracker: 1 + recovery.insertion N.I. failures, then the task stops
    let mut h = harness(cfg.clone());
    h.task.perception_mut().blind = true;
    let report = h.run();
    let f = failures(&report);
    assert_eq!(f.len() as u32, 1 + cfg.recovery.insertion, "{f:#?}");
    assert!(f.iter().all(|x| x.0 == FailureMode::NeedleInsertion));
    assert!(!f.last().unwrap().2);
    assert!(matches!(
        report.outcome,
        TaskOutcome::Failed {
            mode: FailureMode::NeedleInsertion,
            ..
        }
    ));
    // each failure used the capture retries: 1 + retries captures
    let calls = h.task.perception_mut().calls as u32;
    assert_eq!(calls, f.len() as u32 * (1 + cfg.perception.retries));
}

#[test]
fn missed_grasp_is_detected_by_perception_and_regrasped() {
    // without a jaw sensor, only the camera tells (after the right let go)
    let cfg = no_jaw_sensing();
    let mut h = harness(cfg.clone());
    h.world.borrow_mut().grasp_misses[1] = 1;
    let report = h.run_to_success();
    let f = failures(&report);
    assert_eq!(f.len(), 1, "{f:#?}");
    assert_eq!(f[0].0, FailureMode::GraspPull);
    assert!(matches!(
        f[0].1,
        FailureCause::GraspNotHeld {
            role: Role::Left,
            ..
        }
    ));
    assert_eq!(report.throws[0].failures[0].step, "S3");

    // the left jaw never holds: bounded G.P. retries, then failure
    let mut h = harness(cfg.clone());
    h.world.borrow_mut().grasp_misses[1] = 100;
    let report = h.run();
    let f = failures(&report);
    assert_eq!(f.len() as u32, 1 + cfg.recovery.grasp);
    assert!(f.iter().all(|x| x.0 == FailureMode::GraspPull));
    assert!(matches!(
        report.outcome,
        TaskOutcome::Failed {
            throw: 0,
            mode: FailureMode::GraspPull,
            ..
        }
    ));
}

fn no_jaw_sensing() -> TaskConfig {
    let mut cfg = TaskConfig::default();
    cfg.handling.jaw_sensing = false;
    cfg
}

/// A harness with `cfg`, started and run until throw `throw` is in a state labelled `state…`.
fn harness_at(cfg: &TaskConfig, throw: usize, state: &str) -> Harness {
    let mut h = harness(cfg.clone());
    h.start();
    assert!(h.run_until(|s, j| j == throw && s.starts_with(state)));
    h
}

/// Runs the task with `cfg`; the right jaw misses the needle once in the second throw's S5.
fn right_misses_once_in_the_second_hand_off(cfg: &TaskConfig) -> RunReport {
    let mut h = harness_at(cfg, 1, "s5 hand-off/");
    h.world.borrow_mut().grasp_misses[0] = 1;
    h.finish()
}

/// A grasp the jaw check refused is not tried again where it closed: with the needle where it
/// was and the belief unchanged, the same approach closes on the same miss. The right jaw misses
/// twice in the second hand-off; its three closings there lie 0, +d/2 and −d/2 along the jaw
/// (`d` = `handling.grasp_search_step`), and the third holds.
#[test]
fn a_refused_hand_off_grasp_is_tried_again_a_little_further_along_the_jaw() {
    let cfg = TaskConfig::default();
    let mut h = harness_at(&cfg, 1, "s5 hand-off/");
    let before = h.world.borrow().closings.len();
    h.world.borrow_mut().grasp_misses[0] = 2;
    let report = h.finish();
    assert_success(&report);
    let closings: Vec<Isometry3<f64>> = h.world.borrow().closings[before..]
        .iter()
        .filter(|c| c.0 == 0)
        .map(|c| c.1)
        .take(3)
        .collect();
    assert_eq!(closings.len(), 3);
    let d = 0.5 * cfg.handling.grasp_search_step;
    for (k, want) in [(1, d), (2, -d)] {
        let along = closings[0].inverse() * closings[k];
        let off = along.translation.vector;
        assert!(
            (off.z - want).abs() < 1e-6 && off.xy().norm() < 1e-6,
            "closing {k}: {off:?} from the first, want {want} along z"
        );
    }
}

/// An N.I. failure before the throw's insertion has begun has nothing to retract: the last
/// throw's inserted path is not retraced (it had been, with the needle at `N_S`, through the
/// tissue and out of the phantom's side). The needle turns 1 rad in the right jaw at the start
/// of the second throw; S1 finds it far from the belief and fails N.I.
#[test]
fn a_failure_before_the_insertion_retracts_nothing() {
    let mut h = harness_at(&TaskConfig::default(), 1, "s1 orient/");
    {
        let mut w = h.world.borrow_mut();
        let turn = Isometry3::rotation(Vector3::z());
        let nj = w.holders[0].expect("the right jaw holds the needle");
        w.holders[0] = Some(nj * turn);
        w.needle_in_world *= turn;
    }
    let before = h.task.report().transitions.len();
    assert!(h.run_until(|s, _| s.starts_with("s2 insert/") || s.starts_with("failed")));
    let after = &h.task.report().transitions[before..];
    assert!(
        after.iter().any(|t| t.to.starts_with("recover n.i.")),
        "no N.I. recovery: {after:#?}"
    );
    assert!(
        !after.iter().any(|t| t.reason.contains("retracting")),
        "{after:#?}"
    );
}

/// The arc parameters of the left jaw's grasps so far, in order.
fn left_grasps<P: ThrowPlanner>(h: &Harness<P>) -> Vec<f64> {
    h.world
        .borrow()
        .grasps
        .iter()
        .filter(|g| g.0 == 1)
        .map(|g| g.1)
        .collect()
}

#[test]
fn jaw_sensor_refuses_a_missed_grasp_before_the_other_arm_lets_go() {
    let cfg = TaskConfig::default();
    let mut h = harness(cfg.clone());
    h.world.borrow_mut().grasp_misses[1] = 1;
    let report = run_with_one_left_miss(&mut h);
    // the right arm never let go: no needle lost, no G.P. recovery
    assert!(!report
        .transitions
        .iter()
        .any(|t| t.to.starts_with("recover")));
    assert!(report
        .transitions
        .iter()
        .any(|t| t.reason.contains("jaw check refused")));

    // in the hand-off: the right's miss is caught while the left still holds
    let report = right_misses_once_in_the_second_hand_off(&cfg);
    assert_success(&report);
    let f = &report.throws[1].failures;
    assert_eq!(f.len(), 1, "{f:#?}");
    assert_eq!(f[0].mode, FailureMode::HandOff);
    assert!(matches!(
        f[0].cause,
        FailureCause::JawEmpty {
            role: Role::Right,
            ..
        }
    ));

    // a jaw that never holds: bounded, then the task fails on the jaw's cause
    let mut h = harness(cfg.clone());
    h.world.borrow_mut().grasp_misses[1] = 100;
    let report = h.run();
    assert!(matches!(
        report.outcome,
        TaskOutcome::Failed {
            throw: 0,
            cause: FailureCause::JawEmpty { .. },
            ..
        }
    ));
    assert_eq!(failures(&report).len() as u32, cfg.recovery.grasp + 1);
}

#[test]
fn jaws_are_read_against_their_zero_reference() {
    // each tool's jaw zero is off (the right reads 3° low, the left 2.5° high): referenced at
    // set-up (left closed on nothing, right on the needle it holds), every grasp reads seated
    let cfg = TaskConfig::default();
    let offsets = [3f64.to_radians(), -2.5f64.to_radians()];
    let mut h = harness(cfg.clone());
    h.world.borrow_mut().jaw_zero_offset = offsets;
    let report = h.run_to_success();
    assert!(failures(&report).is_empty(), "{:#?}", failures(&report));
    let setup = report
        .transitions
        .iter()
        .find(|t| t.reason.starts_with("jaw zero references"))
        .expect("a set-up of the jaw references");
    assert!(setup.reason.contains("right -3.00°") && setup.reason.contains("left +2.50°"));
    // a miss still reads as one
    let mut h = harness(cfg.clone());
    h.world.borrow_mut().jaw_zero_offset = offsets;
    h.world.borrow_mut().grasp_misses[1] = 1;
    run_with_one_left_miss(&mut h);

    // unreferenced, the same tools misread: the left's seated grasps look pinched
    let mut raw = cfg.clone();
    raw.handling.jaw_zero_reference = false;
    let mut h = harness(raw);
    h.world.borrow_mut().jaw_zero_offset = offsets;
    let report = h.run();
    assert!(
        failures(&report).iter().any(|f| matches!(
            f.1,
            FailureCause::GraspUnseated {
                role: Role::Left,
                ..
            }
        )),
        "{:#?}",
        failures(&report)
    );

    // a reference too far off (the jaw closed on something) is refused and not used
    let mut h = harness(cfg.clone());
    h.world.borrow_mut().jaw_zero_offset = [0.0, -0.2];
    let report = h.run();
    assert!(report
        .transitions
        .iter()
        .any(|t| t.reason.contains("left refused")));
}

#[test]
fn a_calibration_the_left_jaw_cannot_grasp_is_given_up() {
    let mut cfg = TaskConfig::default();
    cfg.handling.calibration_rounds = 1;
    let mut h = harness(cfg.clone());
    h.world.borrow_mut().grasp_misses[1] = 1 + cfg.recovery.handoff;
    let report = h.run_to_success();
    assert!(report
        .transitions
        .iter()
        .any(|t| t.reason.contains("calibration given up")));
    let f = &report.throws[0].failures;
    assert_eq!(f.len() as u32, 1 + cfg.recovery.handoff, "{f:#?}");
    assert!(f.iter().all(|x| x.step == "S0"
        && matches!(
            x.cause,
            FailureCause::JawEmpty {
                role: Role::Left,
                ..
            }
        )));
    assert!(!f.last().unwrap().retried);
}

#[test]
fn unseated_grasp_is_regrasped_further_inside_the_needle() {
    let cfg = TaskConfig::default();
    let mut h = harness(cfg.clone());
    h.world.borrow_mut().pinches[1] = 1;
    let report = h.run_to_success();
    let f = failures(&report);
    assert_eq!(f.len(), 1, "{f:#?}");
    let FailureCause::GraspUnseated { role, s, .. } = f[0].1 else {
        panic!("{f:#?}");
    };
    assert_eq!(role, Role::Left);
    let tip_s = s;
    let needle = SutureNeedle::default();
    assert!(tip_s > 0.5 * needle.arc_angle);
    let later = left_grasps(&h);
    assert!(later.len() >= 2, "{later:?}");
    // it landed past the end of the graspable range: the left arm's believed error moves along
    // the needle by the distance to that end plus `unseated_shift`, so the re-grasp (here, in a
    // world without arm error, by the scripted pinch) lands that much further inside
    let (_, hi) = cfg.snap.unwrap().graspable_range(&needle).unwrap();
    let shift = (hi - tip_s) + cfg.handling.unseated_shift;
    let last = later[1];
    assert!(
        (tip_s - last - shift).abs() < 0.03,
        "aimed {tip_s}, re-grasp at {last}, expected a shift of {shift}: {later:?}"
    );

    // pinched again after the shift: the needle was tilted, not overshot; the shift is taken
    // back and the third grasp lands where the first was aimed
    let mut h = harness(cfg.clone());
    h.world.borrow_mut().pinches[1] = 2;
    let report = h.run_to_success();
    assert_eq!(failures(&report).len(), 2, "{:#?}", failures(&report));
    let left = left_grasps(&h);
    assert!((left[1] - (tip_s - shift)).abs() < 0.03, "{left:?}");
    assert!((left[2] - tip_s).abs() < 0.03, "{left:?}");
}

#[test]
fn needle_dropped_during_the_pull_is_regrasped() {
    let mut h = harness(TaskConfig::default());
    h.start();
    assert!(h.run_until(|s, j| j == 2 && s == "s4 pull/check"));
    // the needle slips out of the left jaw while it is pulled away
    h.world.borrow_mut().holders[1] = None;
    let report = h.finish();
    assert_success(&report);
    let f = &report.throws[2].failures;
    assert_eq!(f.len(), 1);
    assert_eq!(f[0].mode, FailureMode::GraspPull);
    assert_eq!(f[0].step, "S4");
    assert!(matches!(f[0].cause, FailureCause::GraspNotHeld { .. }));
}

#[test]
fn the_pull_keeps_the_needle_on_its_channel_despite_the_left_arms_error() {
    // the left arm's base is off its registration by 0.8 mm / 0.8°, which one estimate after
    // its grasp only partly shows: a pull that turns each piece about the newest belief's
    // centre keeps the drift of every earlier piece; aiming every piece at the pose the
    // insertion left turned about its centre brings the needle back onto its channel
    let mut h = harness(TaskConfig::default());
    {
        let mut w = h.world.borrow_mut();
        let err = Isometry3::new(
            Vector3::new(0.0008, -0.0008, 0.0),
            Vector3::new(0.0, 0.8f64.to_radians(), 0.8f64.to_radians()),
        );
        w.base_in_world[1] = err * w.base_in_world[1];
    }
    h.start();
    // the channel: where the insertion left the needle (its centre), before the left grasps
    assert!(h.run_until(|s, j| j == 0 && s.starts_with("s3 grasp/locate")));
    let channel = h.world.borrow().needle_in_world.translation.vector;
    // (the test world's needle jumps into the left jaw's seat when it closes, by the left
    // arm's error: ≈ 1 mm here; the sim's tissue holds it, but two grips still move it)
    assert!(h.run_until(|s, _| s.starts_with("s3 grasp/pulling")));
    let mut last = channel;
    while !h.task.state_label().starts_with("s4") {
        assert_eq!(h.task.current_throw(), 0, "the throw failed");
        assert_ne!(h.task.step(), TaskStatus::Finished);
        h.clock.advance(h.period);
        last = h.world.borrow().needle_in_world.translation.vector;
    }
    let off = (last - channel).norm();
    eprintln!(
        "needle centre {:.3} mm off the channel's at the end of the pull",
        off * 1e3
    );
    assert!(
        off < 0.2e-3,
        "needle centre {:.3} mm off the channel's",
        off * 1e3
    );
}

/// How far the needle moved as the left jaw closed on it at `N_T` in the first throw, once per
/// closing (m), and the task's report.
fn left_closings_moves(cfg: TaskConfig) -> (Vec<f64>, RunReport) {
    let mut h = harness(cfg);
    {
        // the left arm's base 1 mm off its registration: its first grasp at N_T (no
        // calibration round) is made with an error no estimate has shown yet
        let mut w = h.world.borrow_mut();
        let err = Isometry3::translation(0.0009, 0.0005, 0.0);
        w.base_in_world[1] = err * w.base_in_world[1];
    }
    h.start();
    let mut moves = Vec::new();
    loop {
        let closing = h.run_until(|s, j| {
            j > 0 || s.starts_with("s3 grasp/close") || s.starts_with("s3 grasp/verify")
        });
        if !closing || !h.task.state_label().starts_with("s3 grasp/close") {
            break;
        }
        let before = h.world.borrow().needle_in_world;
        assert!(h.run_until(|s, _| !s.starts_with("s3 grasp/close")));
        let released = h.run_until(|s, _| !s.starts_with("s3 grasp/release"));
        assert!(released, "{:#?}", failures(h.task.report()));
        let after = h.world.borrow().needle_in_world;
        moves.push((after.translation.vector - before.translation.vector).norm());
    }
    (moves, h.finish())
}

#[test]
fn a_needle_the_closing_left_jaw_moved_is_grasped_again_with_the_left_arm_corrected() {
    // in this world the needle jumps into the seat of the jaw that closed last: by the left
    // arm's error, here at its first grasp at N_T (no calibration round); seen before the right
    // jaw lets go, the left opens, its error is corrected by the move and it grasps again
    let (moves, report) = left_closings_moves(TaskConfig::default());
    assert_success(&report);
    let again = report
        .transitions
        .iter()
        .filter(|t| t.reason.contains("as the left jaw closed"))
        .count();
    assert!(again >= 1, "no second grasp: moves {moves:?}");
    assert!(moves.len() >= 2, "{moves:?}");
    let tol = TaskConfig::default().handling.second_grip_tolerance.0;
    assert!(
        moves[0] > tol,
        "the error did not move the needle: {moves:?}"
    );
    let last = moves[moves.len() - 1];
    assert!(
        last < 0.5 * moves[0] && last <= tol,
        "the corrected grasp moved the needle {:.2} mm (first {:.2} mm)",
        last * 1e3,
        moves[0] * 1e3
    );
    // without the check the right jaw lets go of a needle the left jaw has moved
    let mut cfg = TaskConfig::default();
    cfg.handling.second_grip_check = false;
    let (moves_off, report_off) = left_closings_moves(cfg);
    assert!(report_off
        .transitions
        .iter()
        .all(|t| !t.reason.contains("as the left jaw closed")));
    assert_eq!(moves_off.len(), 1, "{moves_off:?}");
    assert!((moves_off[0] - moves[0]).abs() < 1e-9);
}

#[test]
fn needle_unseen_after_the_hand_off_is_kept_when_the_right_jaw_holds_it() {
    let cfg = TaskConfig::default();
    let mut h = harness(cfg.clone());
    h.start();
    assert!(h.run_until(|s, j| j == 1 && s == "s5 hand-off/check"));
    h.task.perception_mut().lose_next = 1 + cfg.perception.retries;
    let report = h.finish();
    assert_success(&report);
    assert!(failures(&report).is_empty(), "{:#?}", failures(&report));
    assert!(report
        .transitions
        .iter()
        .any(|t| t.throw == Some(1) && t.reason.contains("the right jaw holds it")));

    // without the jaw's reading the camera's loss is an H.O. failure, as before
    let cfg = no_jaw_sensing();
    let mut h = harness(cfg.clone());
    h.start();
    assert!(h.run_until(|s, j| j == 1 && s == "s5 hand-off/check"));
    h.task.perception_mut().lose_next = 1 + cfg.perception.retries;
    let report = h.finish();
    let f = &report.throws[1].failures;
    assert_eq!(f.len(), 1, "{f:#?}");
    assert_eq!(f[0].mode, FailureMode::HandOff);
    assert!(matches!(f[0].cause, FailureCause::PerceptionLost { .. }));
}

#[test]
fn needle_hidden_mid_pull_is_pulled_out_on_the_belief() {
    // mid-pull most of the needle is in tissue and the left jaw hides much of the rest: letting
    // go to re-grasp a needle held by tissue tears it, so a lost estimate there is no failure
    let cfg = TaskConfig::default();
    let mut h = harness(cfg.clone());
    h.start();
    assert!(h.run_until(|s, j| j == 1 && s.starts_with("s3 grasp/pulling")));
    h.task.perception_mut().lose_next = 3 * (1 + cfg.perception.retries);
    assert!(h.run_until(|s, _| s.starts_with("s4 pull")));
    assert!(h.world.borrow().holders[1].is_some(), "the left let go");
    let report = h.finish();
    assert_success(&report);
    assert!(failures(&report).is_empty(), "{:#?}", failures(&report));
    let blind = report
        .transitions
        .iter()
        .filter(|t| t.throw == Some(1) && t.reason.contains("next piece from the belief"))
        .count();
    assert!(blind >= 1, "no piece was pulled on the belief");
}

#[test]
fn failed_hand_off_is_classified_and_recovered() {
    let cfg = no_jaw_sensing();
    let report = right_misses_once_in_the_second_hand_off(&cfg);
    assert_success(&report);
    let f = &report.throws[1].failures;
    assert_eq!(f.len(), 1, "{f:#?}");
    assert_eq!(f[0].mode, FailureMode::HandOff);
    assert_eq!(f[0].step, "S5");
    assert!(matches!(
        f[0].cause,
        FailureCause::GraspNotHeld {
            role: Role::Right,
            ..
        }
    ));
    // the recovery went through a re-grasp by the left arm
    assert!(report
        .transitions
        .iter()
        .any(|t| t.throw == Some(1) && t.to.starts_with("s3 grasp/locate (then handoff)")));

    let mut h = harness(cfg.clone());
    h.start();
    assert!(h.run_until(|s, j| j == 0 && s.starts_with("s5 hand-off/")));
    h.world.borrow_mut().grasp_misses[0] = 100;
    let report = h.finish();
    assert!(matches!(
        report.outcome,
        TaskOutcome::Failed {
            throw: 0,
            mode: FailureMode::HandOff,
            ..
        }
    ));
    let ho = failures(&report)
        .iter()
        .filter(|x| x.0 == FailureMode::HandOff)
        .count() as u32;
    assert_eq!(ho, 1 + cfg.recovery.handoff);
}

#[test]
fn slip_during_insertion_is_replanned_or_aborted() {
    // a 1.5 mm slip in the jaw half-way down: the rolling-horizon check sees it, corrects the
    // grasp belief and re-plans; the throw still exits on target
    let mut h = harness(TaskConfig::default());
    {
        let mut w = h.world.borrow_mut();
        w.slip_depth = 0.002;
        w.slip = Some(shift(0.0, 0.0015, 0.0));
    }
    let report = h.run_to_success();
    let t = &report.throws[0];
    assert!(
        t.replans.iter().any(|r| r.replanned && r.deviation > 1e-3),
        "{:#?}",
        t.replans
    );
    assert!(t.exit_error.unwrap() < TaskConfig::default().insertion.exit_tolerance);

    // a 12 mm slip in the jaw: tracking deviation (N.I.), retried; the estimates of the retry's
    // S1 are far outside the error belief, which takes them as a grasp that moved (not as an
    // arm error), so the later steps, which rely on the arm's belief, still work
    let cfg = TaskConfig::default();
    let mut h = harness(cfg.clone());
    {
        let mut w = h.world.borrow_mut();
        w.slip_depth = 0.002;
        w.slip = Some(shift(0.012, 0.0, 0.0));
    }
    let report = h.run();
    let f = failures(&report);
    assert!(
        matches!(f[0].1, FailureCause::TrackingDeviation { .. }),
        "{f:#?}"
    );
    assert_eq!(f[0].0, FailureMode::NeedleInsertion);
    assert!(f[0].2, "{f:#?}");
    let ni = f
        .iter()
        .filter(|x| x.0 == FailureMode::NeedleInsertion)
        .count();
    assert!(ni as u32 <= 1 + cfg.recovery.insertion, "{f:#?}");
    assert!(report.grasp_slips >= 1, "the slip was not recognised");
    assert_success(&report);
}

/// A planner whose re-plans always fail, and that can refuse to plan at all.
struct Stubborn {
    inner: ArcPlanner,
    refuse: bool,
    replans: usize,
}

impl ThrowPlanner for Stubborn {
    fn plan_throws(
        &mut self,
        input: &SurgeonInput,
        needle: &SutureNeedle,
    ) -> Result<Vec<ThrowPlan>, PlanError> {
        if self.refuse {
            return Err(PlanError::Infeasible {
                reason: "scripted".into(),
            });
        }
        self.inner.plan_throws(input, needle)
    }
    fn replan(
        &mut self,
        _: &ThrowPlan,
        _: &[Isometry3<f64>],
        _: usize,
        _: &Isometry3<f64>,
    ) -> Result<Vec<Isometry3<f64>>, PlanError> {
        self.replans += 1;
        Err(PlanError::NotConverged { iterations: 50 })
    }
}

#[test]
fn planner_refusals() {
    // no plan: the task stops before any motion
    let planner = Stubborn {
        inner: ArcPlanner::default(),
        refuse: true,
        replans: 0,
    };
    let mut h = harness_with(TaskConfig::default(), Isometry3::identity(), planner);
    let report = h.run();
    assert!(matches!(
        report.outcome,
        TaskOutcome::Failed {
            mode: FailureMode::Planning,
            cause: FailureCause::PlannerInfeasible { .. },
            ..
        }
    ));
    assert_eq!(report.throws_attempted, 0);
    let moved = |c: &Command| {
        matches!(
            c,
            Command::ServoCp(_) | Command::MoveCp(_) | Command::Jaw(_)
        )
    };
    assert!(!h.task.arm_mut(Role::Right).inner.log.iter().any(moved));

    // an infeasible depth for the real geometry is refused too
    let mut h = harness(TaskConfig::default());
    let mut bad = input();
    bad.depth = 0.015;
    h.task.start(bad).unwrap();
    let report = h.finish();
    assert!(matches!(
        report.outcome,
        TaskOutcome::Failed {
            mode: FailureMode::Planning,
            ..
        }
    ));

    // a refused re-plan is logged and the insertion goes on with the old plan
    let planner = Stubborn {
        inner: ArcPlanner::default(),
        refuse: false,
        replans: 0,
    };
    let mut h = harness_with(TaskConfig::default(), Isometry3::identity(), planner);
    {
        let mut w = h.world.borrow_mut();
        w.slip_depth = 0.002;
        w.slip = Some(shift(0.0, 0.0015, 0.0));
    }
    let report = h.run();
    assert!(h.task.planner_mut().replans > 0);
    let refused = report.throws[0]
        .replans
        .iter()
        .filter(|r| {
            !r.replanned
                && r.planner_error
                    .as_deref()
                    .is_some_and(|e| e.contains("converge"))
        })
        .count();
    assert!(refused > 0, "{:#?}", report.throws[0].replans);
}

#[test]
fn thread_budget_stops_the_task() {
    let mut cfg = TaskConfig::default();
    let helix = mts_fsm::geometry::helix_turn_length(cfg.needle.radius, 0.003);
    // room for two loops and a half
    cfg.thread.tail = 0.02;
    cfg.thread.length = 0.02 + 2.5 * helix;
    let mut h = harness(cfg.clone());
    let report = h.run();
    assert_eq!(report.throws_completed, 2);
    assert_eq!(report.throws_attempted, 2);
    match &report.outcome {
        TaskOutcome::Failed {
            throw: 2,
            mode: FailureMode::Thread,
            cause: FailureCause::ThreadExhausted { needed, available },
        } => {
            assert!((needed - helix).abs() < 1e-9);
            assert!((available - 0.5 * helix).abs() < 1e-9);
        }
        o => panic!("{o:?}"),
    }
    // the pull distance shrinks as the thread is used
    let d0 = report.throws[0].thread.free_after;
    let d1 = report.throws[1].thread.free_after;
    assert!((d0 - d1 - helix).abs() < 1e-9);
}

#[test]
fn runs_on_erased_arms_through_run_loop() {
    let cfg = TaskConfig::default();
    let r = rig(&cfg, Isometry3::identity());
    let c: Arc<dyn mts_hal::Clock> = r.clock.clone();
    let right: Box<dyn Manipulator<Error = HalError>> = mts_fsm::erase(r.right);
    let left: Box<dyn Manipulator<Error = HalError>> = mts_fsm::erase(r.left);
    let mut task = SutureTask::new(
        cfg.clone(),
        right,
        left,
        r.camera,
        Box::new(ArcPlanner::default()) as Box<dyn ThrowPlanner>,
        r.perception,
        c,
    )
    .unwrap();
    let report = task.run(input()).unwrap();
    assert_eq!(report.outcome, TaskOutcome::Success);
    // the clock the loop slept on moved by the task's time
    let now = mts_hal::Clock::now(&*r.clock).as_secs_f64();
    assert!((now - report.total_time).abs() < 2.0 * cfg.period);
}

#[test]
fn workspace_guard_refuses_and_classifies() {
    // the left arm's box excludes the tissue: its approach is refused (limit violated, G.P.)
    let mut cfg = TaskConfig::default();
    cfg.left_safety.workspace = mts_hal::limits::WorkspaceBox {
        min: [-0.3, -0.3, -0.3],
        max: [0.3, 0.3, 0.0],
    };
    let mut h = harness(cfg.clone());
    let report = h.run();
    let f = failures(&report);
    assert!(!f.is_empty());
    assert!(f.iter().all(|x| x.0 == FailureMode::GraspPull
        && matches!(
            x.1,
            FailureCause::Arm {
                role: Role::Left,
                kind: ErrorKind::LimitViolated,
                ..
            }
        )));
    assert_eq!(f.len() as u32, 1 + cfg.recovery.grasp);
    assert_eq!(report.throws_completed, 0);
}

#[test]
fn set_up_errors_are_typed() {
    let cfg = TaskConfig::default();
    let mut r = rig(&cfg, Isometry3::identity());
    r.camera = IdealStereoCamera::new(mts_hal::StereoCalibration {
        registrations: Vec::new(),
        ..calibration()
    });
    let c: Arc<dyn mts_hal::Clock> = r.clock.clone();
    let e = SutureTask::new(
        cfg.clone(),
        r.right,
        r.left,
        r.camera,
        ArcPlanner::default(),
        r.perception,
        c,
    )
    .unwrap_err();
    assert_eq!(e, mts_fsm::TaskError::NoRegistration { arm: "PSM1".into() });
    let mut bad = cfg.clone();
    bad.handling.tip_grasp_s = Some(10.0);
    let r = rig(&cfg, Isometry3::identity());
    let c: Arc<dyn mts_hal::Clock> = r.clock.clone();
    let e = SutureTask::new(
        bad,
        r.right,
        r.left,
        r.camera,
        ArcPlanner::default(),
        r.perception,
        c,
    )
    .unwrap_err();
    assert!(matches!(e, mts_fsm::TaskError::Config(ref c) if c.field == "handling.tip_grasp_s"));
}

#[test]
fn hints_carry_the_kinematic_prediction() {
    let mut h = harness(TaskConfig::default());
    let report = h.run();
    assert_eq!(report.outcome, TaskOutcome::Success);
    let hints = &h.task.perception_mut().hints;
    assert!(hints.len() > 20);
    // in an ideal world the prediction equals the truth the perception returned, while held
    assert!(hints.iter().all(|x| x.held));
    assert!(hints.iter().any(|x| x.regrasped));
    let truth = h.world.borrow().needle_in_world;
    let last = hints.last().unwrap();
    let (dt, _) = mts_fsm::geometry::pose_error(&last.predicted_needle_in_world, &truth);
    assert!(dt < 0.02);
}

#[test]
fn four_throws_with_the_scp_planner() {
    use mts_fsm::adapters::planner::ScpPlanner;
    let err = Isometry3::from_parts(
        nalgebra::Translation3::new(0.001, -0.001, 0.0005),
        UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 1f64.to_radians()),
    );
    let mut h = harness_with(TaskConfig::default(), err, ScpPlanner::default());
    let report = h.run_to_success();
    assert_eq!(report.throws_completed, 4);
    let scp = h.task.planner_mut().scp_plans();
    assert_eq!(scp.len(), 4);
    assert!(scp.iter().all(|p| p.stats.violations.max() <= 1e-4));
    // the registration error was removed before each insertion by S1 and the pre-entry servo
    let ic = TaskConfig::default().insertion;
    for t in &report.throws {
        assert!(t.exit_error.unwrap() < ic.exit_tolerance);
        let last = t
            .servo_residuals
            .last()
            .expect("the servo measured the tip");
        assert!(last[0] <= ic.servo_tolerance, "{last:?}");
    }
}

#[test]
fn flat_jaws_rely_on_perception_for_the_grasp() {
    let cfg = TaskConfig {
        snap: None,
        ..TaskConfig::default()
    };
    let mut h = harness(cfg.clone());
    {
        // without a SNAP the needle sits 12° and 1 mm off the nominal grasp
        let mut w = h.world.borrow_mut();
        let nj = w.holders[0].unwrap();
        let jaw = w.needle_in_world * nj.inverse();
        let pert = Isometry3::from_parts(
            nalgebra::Translation3::new(0.0, 0.0, 0.001),
            UnitQuaternion::from_axis_angle(&Vector3::y_axis(), 12f64.to_radians()),
        );
        w.holders[0] = Some(pert * nj);
        w.needle_in_world = jaw * pert * nj;
    }
    let report = h.run_to_success();
    assert!(!report.snap);
    for t in &report.throws {
        assert!(
            t.exit_error.unwrap() < cfg.insertion.exit_tolerance,
            "{:?}",
            t.exit_error
        );
    }
}
