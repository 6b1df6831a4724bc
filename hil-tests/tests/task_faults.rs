//! The whole four-throw task through the driver with faults on the arms' port: the main job
//! (state machine, `dvrk_driver::arm` on the board layer's `Port`, simulated Rev 9 QLA boards,
//! PSM physics, world, renderer, tracker) with the seeded fault injector between the driver and
//! the boards: 1 % loss either way and 1 % of the answers held 2 ms (3 cycles of loop time).
//! The task must still complete every throw, the IO loop must have seen the faults (retries,
//! lost and stale answers), and nothing another board sent may have been taken for an arm's.

use mts_sim::run::{run_trial, ArmBackend, RunOptions};
use mts_sim::world::ThrowOutcome;

#[test]
fn four_throw_task_completes_with_one_percent_loss_and_2ms_delays() {
    let opts = RunOptions {
        arms: ArmBackend::Driver,
        kinematic_error: (0.0, 0.0),
        registration_error: (0.0, 0.0),
        faults: Some("loss=0.01,delay=2ms@0.01".into()),
        ..RunOptions::default()
    };
    let t = run_trial(&opts, 0).expect("the simulated lab sets up");
    let io = t.io.clone().expect("driver arms report their IO loop");
    println!(
        "{}/{} throws, {:.1} s simulated, {:.1} s wall; io {io:?}",
        t.throws_completed, t.throws_attempted, t.sim_time, t.wall_time
    );
    // the faults happened, and the IO loop saw them
    let f = io.injected;
    assert!(f.dropped_tx + f.dropped_rx > 1000, "{f:?}");
    assert!(f.delayed > 500, "{f:?}");
    assert!(io.health.lost > 1000, "{:?}", io.health);
    assert!(io.health.retries > 1000, "{:?}", io.health);
    assert!(
        io.health.stale > 100,
        "late answers rejected: {:?}",
        io.health
    );
    assert_eq!(io.health.wrong_board, 0);
    assert_eq!(io.health.watchdog_events, 0, "{:?}", io.health);
    assert!(io.transport.starts_with("fault("), "{}", io.transport);
    // and the task did not notice
    assert_eq!(t.world_outcomes.len(), 4, "{:?}", t.world_events);
    assert!(
        t.world_outcomes
            .iter()
            .all(|o| matches!(o, ThrowOutcome::Succeeded)),
        "{:?}",
        t.world_outcomes
    );
    assert!(t.success && t.throws_completed == 4);
}
