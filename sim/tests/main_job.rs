//! The main job end to end: one four-throw trial through each arm backend, judged by the world
//! (ground truth), not by the state machine's belief; and bad options refused by name.
//!
//! The driver trial is the whole stack: the state machine on the HAL, `dvrk_driver::arm` over UDP
//! loopback, simulated Rev 9 QLA boards, PSM physics, the world (SNAP grasp, tissue, thread) and
//! the stereo renderer, with the main job's defaults: the SCP planner, the stereo tracker in the
//! loop and one calibration round. With no kinematic or registration error the task must complete
//! every throw; the errors' effect is measured by `mts-sim run --trials N`, not asserted here.

use mts_sim::plant::ErrorProfile;
use mts_sim::run::{run_trial, ArmBackend, RunError, RunOptions};
use mts_sim::scenario::{Scenario, SuturePlan};
use mts_sim::world::ThrowOutcome;

fn exact(arms: ArmBackend) -> RunOptions {
    RunOptions {
        arms,
        kinematic_error: (0.0, 0.0),
        registration_error: (0.0, 0.0),
        // no registration error exists only in the old lab: the lab's own registration and
        // calibration are estimated (what they cost is measured, BENCHMARKS.md)
        ideal_camera: true,
        ..RunOptions::default()
    }
    .with_errors(ErrorProfile::None)
}

fn assert_four_throws(arms: ArmBackend) {
    let t = run_trial(&exact(arms), 0).expect("the simulated lab sets up");
    println!(
        "{arms:?}: {}/{} throws, {:.1} s simulated, {:.1} s wall, outcomes {:?}",
        t.throws_completed, t.throws_attempted, t.sim_time, t.wall_time, t.world_outcomes
    );
    assert_eq!(t.world_outcomes.len(), 4, "{:?}", t.world_events);
    assert!(
        t.world_outcomes
            .iter()
            .all(|o| matches!(o, ThrowOutcome::Succeeded)),
        "{:?}",
        t.world_outcomes
    );
    assert!(t.success && t.throws_completed == 4);
    // the driver's IO loop ran the dVRK 2.4's default real-time protocol on the simulated boards
    if arms == ArmBackend::Driver {
        let protocol = t.io.as_ref().map(|io| io.protocol.as_str());
        assert_eq!(protocol, Some("broadcast-query-read-write"), "{:?}", t.io);
    }
    // every grasp is recorded against its aim: at least the left's at N_T and the right's at
    // N_S of each throw; with no arm or registration error the jaws land where aimed, up to
    // the estimate the aim came from
    for side in ["left", "right"] {
        let n = t.grasp_aims.iter().filter(|a| a.arm == side).count();
        assert!(n >= 4, "{n} {side} grasps recorded: {:?}", t.grasp_aims);
    }
    let worst = t
        .grasp_aims
        .iter()
        .map(|a| a.aim_error)
        .fold((0.0f64, 0.0f64), |(p, r), (ap, ar)| (p.max(ap), r.max(ar)));
    println!(
        "{arms:?}: worst grasp aim {:.2} mm / {:.2}°",
        worst.0 * 1e3,
        worst.1.to_degrees()
    );
    assert!(
        worst.0 < 1.5e-3 && worst.1 < 3f64.to_radians(),
        "{:?}",
        t.grasp_aims
    );
    // the thread went through every throw and the report's time budget is met
    assert!(t.sim_time > 0.0 && t.sim_time < 383.0, "{}", t.sim_time);
    // the table gives every rate with its Wilson 95 % interval (1 of 1 trial: [20.7, 100.0])
    let table = mts_sim::run::report::table(&exact(arms), std::slice::from_ref(&t), &[]);
    let line = table
        .lines()
        .find(|l| l.starts_with("four-throw success"))
        .unwrap_or_default();
    assert!(line.contains("100.0 % [20.7, 100.0]"), "{line}");
    assert!(line.contains("50.0 % [26.8, 73.2]"), "{line}");
}

#[test]
fn four_throws_on_kinematic_arms() {
    assert_four_throws(ArmBackend::Kinematic);
}

#[test]
fn four_throws_through_the_dvrk_driver_over_udp() {
    assert_four_throws(ArmBackend::Driver);
}

#[test]
fn bad_options_are_refused_by_name() {
    let scenario = |suture: SuturePlan| RunOptions {
        scenarios: vec![Scenario {
            suture,
            ..Scenario::default()
        }],
        ..RunOptions::default()
    };
    let cases: [(&str, &str, RunOptions); 6] = [
        (
            "scenarios",
            "suture.pitch",
            scenario(SuturePlan {
                pitch: 0.0,
                ..SuturePlan::default()
            }),
        ),
        (
            "scenarios",
            "suture.depth",
            scenario(SuturePlan {
                depth: f64::NAN,
                ..SuturePlan::default()
            }),
        ),
        (
            "scenarios",
            "at least one",
            RunOptions {
                scenarios: Vec::new(),
                ..RunOptions::default()
            },
        ),
        (
            "kinematic_error.0",
            "",
            RunOptions {
                kinematic_error: (-1.0, 0.0),
                ..RunOptions::default()
            },
        ),
        (
            "belief_drift.1",
            "",
            RunOptions {
                belief_drift: Some((0.0, f64::INFINITY)),
                ..RunOptions::default()
            },
        ),
        (
            "real_time",
            "",
            RunOptions {
                real_time: true,
                arms: ArmBackend::Kinematic,
                ..RunOptions::default()
            },
        ),
    ];
    for (field, says, opts) in cases {
        match run_trial(&opts, 0) {
            Err(RunError::Option { field: f, reason }) => {
                assert_eq!(f, field);
                assert!(reason.contains(says), "{field}: {reason}");
            }
            other => panic!("{field}: expected an option error, got {other:?}"),
        }
    }
}
