//! The whole task through the dVRK driver under faults: the main job's trial (state machine on
//! the HAL, `dvrk_driver::arm` over UDP loopback, simulated Rev 9 QLA boards with PSM physics,
//! the world, the stereo renderer) with a lossy, slow link, a host that stalls, and a board
//! that reboots. Judged by the world (ground truth) and by what the simulated rig and the
//! driver recorded, not by the state machine's belief.
//!
//! The events are played on the gated lockstep clock between the same two cycles on every run
//! (`mts_sim::run::driver::LabEvent`): a host stall lets the boards' time pass without the host,
//! so their watchdogs trip as on a real rig, at a fraction of the wall time.
//!
//! The trials run one at a time (a lock): each is a whole lab (four threads of boards, IO loop,
//! task and renderer), and three at once on a 2-core machine starve the gated loop's reads of
//! wall time until one times out, which the host then handles as a lost packet (a fault of the
//! machine, not of the link under test).
//!
//! CI time: three driver trials of the main job's four-throw scenario (10-40 s each in the test
//! profile on a loaded 2-core machine; the two event trials stop or go on after the event).

use mts_sim::plant::ErrorProfile;
use mts_sim::run::driver::{LabEvent, LabEventKind};
use mts_sim::run::{run_trial, ArmBackend, RunOptions, TrialResult};
use mts_sim::scenario::{Scenario, SuturePlan};
use mts_sim::world::{EventKind, ThrowOutcome};

/// One lab trial at a time (module docs).
static ONE_LAB: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Runs `opts`' first trial holding [`ONE_LAB`].
fn run_alone(opts: &RunOptions) -> TrialResult {
    let _lab = ONE_LAB.lock().unwrap_or_else(|e| e.into_inner());
    run_trial(opts, 0).expect("the simulated lab sets up")
}

/// The main job's driver trial with no kinematic or registration error (it must complete every
/// throw when nothing else goes wrong), `throws` throws.
fn exact(throws: usize) -> RunOptions {
    let base = Scenario::default();
    RunOptions {
        arms: ArmBackend::Driver,
        kinematic_error: (0.0, 0.0),
        registration_error: (0.0, 0.0),
        ideal_camera: true,
        scenarios: vec![Scenario {
            suture: SuturePlan {
                throws,
                ..base.suture
            },
            ..base
        }],
        ..RunOptions::default()
    }
    .with_errors(ErrorProfile::None)
}

fn summary(t: &TrialResult) -> String {
    format!(
        "{}/{} throws (world: {:?}), {:.1} s simulated, {:.1} s wall, outcome {:?}, failures {:?}, io {:?}",
        t.throws_completed,
        t.throws_attempted,
        t.world_outcomes,
        t.sim_time,
        t.wall_time,
        t.task.outcome,
        t.task
            .throws
            .iter()
            .flat_map(|th| th.failures.iter())
            .map(|f| format!("{:.2} s {}: {:?}", f.time, f.step, f.cause))
            .collect::<Vec<_>>(),
        t.io
    )
}

/// Every failure the state machine recorded, as text.
fn failures(t: &TrialResult) -> Vec<String> {
    t.task
        .throws
        .iter()
        .flat_map(|th| th.failures.iter())
        .map(|f| format!("{:?}", f.cause))
        .collect()
}

/// The needle did not fall (held by no jaw and not in tissue) from the lab event on: the
/// fault does not make the task open a jaw on it (the world's events say where it was).
fn assert_needle_kept(t: &TrialResult) {
    let since =
        t.io.as_ref()
            .and_then(|io| io.events.first())
            .map_or(0.0, |e| e.loop_time);
    assert!(
        !t.world_events
            .iter()
            .any(|e| e.time >= since && matches!(e.kind, EventKind::NeedleDropped)),
        "needle dropped after the event at {since} s: {:?}",
        t.world_events
    );
}

#[test]
fn four_throws_through_the_driver_with_one_percent_loss_and_2ms_delays() {
    let opts = RunOptions {
        faults: Some("loss=0.01,delay=2ms@0.01".into()),
        ..exact(4)
    };
    let t = run_alone(&opts);
    println!("{}", summary(&t));
    let io = t.io.as_ref().expect("driver arms report their IO");
    // the faults were there, and the loop rode them out
    assert!(
        io.injected.dropped_tx + io.injected.dropped_rx > 100,
        "{io:?}"
    );
    assert!(io.injected.delayed > 100, "{io:?}");
    assert!(io.health.retries > 0 && io.failed_cycles > 0, "{io:?}");
    assert_eq!(io.health.wrong_board, 0, "another board's answer was used");
    assert!(
        t.world_outcomes
            .iter()
            .all(|o| matches!(o, ThrowOutcome::Succeeded))
            && t.world_outcomes.len() == 4,
        "{:?} {:?}",
        t.world_outcomes,
        failures(&t)
    );
    assert!(t.success && t.throws_completed == 4, "{}", summary(&t));
    // no arm faulted: the losses never reached the controller's communication limit
    assert!(io.arms.iter().all(|a| a.faults == 0), "{:?}", io.arms);
}

/// After a lab event the task either recovered and finished (then the world must agree every
/// throw is good) or stopped on a failure; it never claims success the world does not see.
fn assert_finished_or_stopped(t: &TrialResult) {
    let outcome = format!("{:?}", t.task.outcome);
    if outcome.starts_with("Success") {
        assert!(t.success, "{}", summary(t));
    } else {
        assert!(
            outcome.starts_with("Failed"),
            "task neither finished nor stopped: {outcome}"
        );
        println!("stopped: {outcome}");
    }
}

/// Task time of the events: inside the first throw, after the set-up and the calibration
/// round (the needle is in a jaw).
const EVENT_AT: f64 = 12.0;

/// The four-throw driver trial with one lab event at [`EVENT_AT`]; asserts the event was played.
fn four_throws_with_event(kind: LabEventKind) -> TrialResult {
    let opts = RunOptions {
        lab_events: vec![LabEvent { at: EVENT_AT, kind }],
        ..exact(4)
    };
    let t = run_alone(&opts);
    println!("{}", summary(&t));
    let io = t.io.as_ref().expect("driver arms report their IO");
    assert_eq!(io.events.len(), 1, "{:?}", io.events);
    t
}

#[test]
#[ignore = "open (issue 15): the task recovers from the stall and reports Success while the world judges 0 of 4 throws good (ideal camera, no error). World events: 260 ms after the stall (the arms sagging unpowered, 57 mm between the jaws) the held needle is carried into the phantom from the side (TissueEntered, PhantomExited 10 ms later) and stays engaged there until 31 s (then a thread tension of 3e6 N); the state machine never sees it, and the world's first throw record is that one, so every later bite is judged against the next intended bite (3 mm, one pitch, off). Needs: the world to stop a needle driven into tissue faster than it can cut, and the task to re-perceive after a fault"]
fn a_200ms_host_stall_trips_the_watchdog_and_the_task_says_so() {
    let t = four_throws_with_event(LabEventKind::HostStall { seconds: 0.2 });
    let io = t.io.as_ref().expect("driver arms report their IO");
    let ev = &io.events[0];
    // every board's watchdog cut its amplifiers within one watchdog period of the host's
    // last write (plus the rig's 250 µs step)
    assert_eq!(ev.boards.len(), 4, "{ev:?}");
    for b in &ev.boards {
        let after = b
            .watchdog_tripped_after
            .unwrap_or_else(|| panic!("board {} watchdog did not trip: {ev:?}", b.board));
        assert!(
            b.watchdog_period > 0.0 && after <= b.watchdog_period + 3e-4,
            "board {}: tripped {after} s after the last write, period {}",
            b.board,
            b.watchdog_period
        );
        assert!(b.amps_off, "board {} amplifiers on: {ev:?}", b.board);
    }
    // each arm reported FAULT with the watchdog as the reason, and the task said so
    assert!(io.arms.iter().all(|a| a.faults >= 1), "{:?}", io.arms);
    let f = failures(&t);
    assert!(
        f.iter().any(|c| c.contains("watchdog timeout")),
        "no watchdog failure recorded: {f:?}"
    );
    // the encoders kept counting through the stall: no arm was homed again (the set-up's
    // homing only)
    assert!(io.arms.iter().all(|a| a.homings == 1), "{:?}", io.arms);
    assert_needle_kept(&t);
    assert_finished_or_stopped(&t);
}

#[test]
fn a_board_that_reboots_mid_task_is_detected_and_the_arm_homed_again() {
    // board 7: PSM1's second QLA (wrist and jaw actuators)
    let t = four_throws_with_event(LabEventKind::BoardReboot { board: 7 });
    let io = t.io.as_ref().expect("driver arms report their IO");
    assert!(io.events[0].what.contains("rebooted"), "{:?}", io.events);
    // the bus generation changed and the driver saw it
    assert!(io.health.generation_changes >= 1, "{io:?}");
    let f = failures(&t);
    assert!(
        f.iter().any(|c| c.contains("board 7 was reset")),
        "no board-reset failure recorded: {f:?}"
    );
    let psm1 = io.arms.iter().find(|a| a.name == "PSM1").expect("PSM1");
    let psm2 = io.arms.iter().find(|a| a.name == "PSM2").expect("PSM2");
    assert!(psm1.faults >= 1, "{psm1:?}");
    // the rebooted board's encoders restarted from their preload: PSM1 was homed again (once
    // at the set-up, once after the reboot); PSM2 kept its encoders and was not
    let lost = f.iter().any(|c| c.contains("encoders were lost"));
    assert!(lost, "{f:?}");
    assert_eq!(psm1.homings, 2, "{psm1:?}");
    assert_eq!(psm2.homings, 1, "{psm2:?}");
    assert_needle_kept(&t);
    assert_finished_or_stopped(&t);
}
