//! Scenarios of the simulated world through its public API: insertion along the needle's arc,
//! the failure cases of Figure 3.1, tissue deflection, hand-off, thread (a loop left loose, a
//! thread run out and pulled on), and the qualitative result of Table 7.2.

use mts_hal::SutureNeedle;
use mts_sim::world::pickup::{run_pickups, PickupConfig};
use mts_sim::world::{
    EventKind, LossCause, NeedleSupport, Side, ThreadFault, ThrowFailure, ThrowOutcome, WorldConfig,
};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};

mod common;
use common::{needle_pose, theta_for_tip, Rig, CLOSED, OPEN};

/// Asserts that `ev` has throw `throw` entering the tissue on the left and crossing the wound.
fn assert_entered_left_and_crossed(ev: &[EventKind], throw: usize) {
    assert!(
        ev.iter().any(|e| matches!(
            e,
            EventKind::TissueEntered { throw: k, side: Side::Left } if *k == throw
        )),
        "throw {throw} did not enter on the left: {ev:?}"
    );
    assert!(
        ev.iter()
            .any(|e| matches!(e, EventKind::WoundCrossed { throw: k } if *k == throw)),
        "throw {throw} did not cross the wound: {ev:?}"
    );
}

#[test]
fn tangent_insertion_succeeds_and_records_the_throw() {
    let mut rig = Rig::new(WorldConfig::default());
    let r = SutureNeedle::default().radius;
    let zc = 0.0125;
    let alpha = (zc / r).acos();
    let ev = rig.drive(
        0,
        0.0,
        zc,
        theta_for_tip(-alpha - 0.1),
        theta_for_tip(alpha + 0.5),
        0.0,
    );
    assert_entered_left_and_crossed(&ev, 0);
    assert!(ev.iter().any(|e| matches!(
        e,
        EventKind::TissueExited {
            throw: 0,
            side: Side::Right
        }
    )));
    let rec = &rig.world.throws()[0];
    let half = r * alpha.sin();
    let entry = rec.entry.unwrap().point;
    let exit = rec.exit.unwrap().point;
    assert!(
        (entry - Point3::new(0.0, half, 0.0)).norm() < 0.3e-3,
        "entry {entry}"
    );
    assert!(
        (exit - Point3::new(0.0, -half, 0.0)).norm() < 0.3e-3,
        "exit {exit}"
    );
    assert!((rec.bite_width.unwrap() - 2.0 * half).abs() < 0.5e-3);
    assert!(
        (rec.max_depth - (r - zc)).abs() < 0.3e-3,
        "depth {}",
        rec.max_depth
    );
    assert!(
        rec.max_deflection < 0.05e-3,
        "tangent motion barely deflects: {}",
        rec.max_deflection
    );
    assert!(rec.max_protrusion > 6e-3);
    assert_eq!(rig.world.needle_support(), NeedleSupport::Held);

    // hand-off: arm 1 engages at N_T while arm 0 disengages, in the same step
    let theta = theta_for_tip(alpha + 0.5);
    let p = needle_pose(0.0, 0.0, zc, theta);
    rig.hold_at(1, &p);
    rig.jaw = [OPEN, CLOSED];
    let ev = rig.step();
    assert!(
        ev.iter().any(|e| matches!(
            e,
            EventKind::Grasped {
                arm: 1,
                seated: true,
                ..
            }
        )),
        "{ev:?}"
    );
    assert!(ev
        .iter()
        .any(|e| matches!(e, EventKind::Released { arm: 0 })));
    assert_eq!(rig.world.holders(), [false, true]);
    assert!(!ev.iter().any(|e| matches!(e, EventKind::NeedleDropped)));
    // pull through about the centre with arm 1
    let ev = rig.drive(1, 0.0, zc, theta, alpha + 0.3, 0.0);
    assert!(
        ev.iter()
            .any(|e| matches!(e, EventKind::NeedleThrough { throw: 0 })),
        "{ev:?}"
    );
    let rec = &rig.world.throws()[0];
    assert_eq!(
        rec.outcome(&rig.world.config().criteria),
        ThrowOutcome::Succeeded
    );
    let th = rec.thread.expect("thread record once through");
    assert!(th.consumed > 2.0 * half, "channel longer than the chord");
    let mut line = Vec::new();
    rig.world.thread_polyline(&mut line);
    assert!(line.len() > 10);
}

/// A needle pushed in a little and drawn back out along its channel (as the state machine's
/// insertion recovery retracts it) is not a bite: the next insertion is the same throw, judged
/// against the same intended bite, not the next.
#[test]
fn a_withdrawn_insertion_is_the_same_throw_tried_again() {
    let mut rig = Rig::new(WorldConfig::default());
    let r = SutureNeedle::default().radius;
    let zc = 0.0125;
    let alpha = (zc / r).acos();
    let (outside, inside) = (theta_for_tip(-alpha - 0.1), theta_for_tip(-alpha + 0.3));
    let mut ev = rig.drive(0, 0.0, zc, outside, inside, 0.0);
    ev.extend(rig.drive(0, 0.0, zc, inside, outside, 0.0));
    assert!(
        ev.iter()
            .any(|e| matches!(e, EventKind::NeedleWithdrawn { throw: 0 })),
        "{ev:?}"
    );
    assert!(!ev
        .iter()
        .any(|e| matches!(e, EventKind::NeedleThrough { .. })));
    assert_eq!(rig.world.throws().len(), 1);
    assert!(rig.world.throws()[0].entry.is_none());
    // the insertion again, all the way: still throw 0, entered and exited as a bite
    let ev = rig.drive(0, 0.0, zc, outside, theta_for_tip(alpha + 0.5), 0.0);
    assert_entered_left_and_crossed(&ev, 0);
    assert_eq!(rig.world.throws().len(), 1);
    let rec = &rig.world.throws()[0];
    assert_eq!(rec.withdrawals, 1);
    assert!(rec.crossed_wound && rec.exit_side == Some(Side::Right));
}

#[test]
fn entry_orientation_error_is_magnified_at_the_exit() {
    let r = SutureNeedle::default().radius;
    let zc = 0.0125;
    let alpha = (zc / r).acos();
    let run = |tilt: f64| {
        let mut rig = Rig::new(WorldConfig::default());
        // rotate the whole circle by `tilt` about the entry point: same entry, wrong orientation
        let entry = Point3::new(0.0, r * alpha.sin(), 0.0);
        let n = ((2.0 * alpha + 0.6) / 0.002) as usize;
        for k in 0..=n {
            let th = theta_for_tip(-alpha - 0.1) + (2.0 * alpha + 0.6) * k as f64 / n as f64;
            let p = needle_pose(0.0, 0.0, zc, th);
            let q = mts_sim::world::rotate_about(&p, &entry, &Vector3::x_axis(), tilt);
            rig.hold_at(0, &q);
            rig.step();
        }
        let rec = rig.world.throws()[0].clone();
        (rec.entry.unwrap().point, rec.exit.unwrap().point)
    };
    let (e0, x0) = run(0.0);
    let (e1, x1) = run(5f64.to_radians());
    let entry_err = (e1 - e0).norm();
    let exit_err = (x1 - x0).norm();
    assert!(entry_err < 0.3e-3, "entry {entry_err}");
    assert!(
        exit_err > 1.0e-3 && exit_err > 4.0 * entry_err,
        "exit {exit_err} vs entry {entry_err}"
    );
}

#[test]
fn steering_against_the_curvature_deflects_tissue() {
    let r = SutureNeedle::default().radius;
    let zc = 0.0125;
    let alpha = (zc / r).acos();
    let mut a = Rig::new(WorldConfig::default());
    a.drive(
        0,
        0.0,
        zc,
        theta_for_tip(-alpha - 0.1),
        theta_for_tip(alpha + 0.5),
        0.0,
    );
    let mut b = Rig::new(WorldConfig::default());
    let drift = 1.5e-3;
    b.drive(
        0,
        0.0,
        zc,
        theta_for_tip(-alpha - 0.1),
        theta_for_tip(alpha + 0.5),
        drift,
    );
    let ra = &a.world.throws()[0];
    let rb = &b.world.throws()[0];
    assert!(
        rb.max_deflection > 0.2e-3,
        "deflection {}",
        rb.max_deflection
    );
    assert!(rb.max_deflection > 10.0 * ra.max_deflection);
    // the exit moved with the drift, but by less than the drift: the tissue gave way
    let shift = rb.exit.unwrap().point.y - ra.exit.unwrap().point.y;
    assert!(shift > 0.1e-3 && shift < drift, "shift {shift}");
}

#[test]
fn figure_3_1_failures() {
    let r = SutureNeedle::default().radius;
    let crit = WorldConfig::default().criteria;
    // (2) too shallow: centre high above the surface
    let zc = 0.0155;
    let alpha = (zc / r).acos();
    let mut rig = Rig::new(WorldConfig::default());
    rig.drive(
        0,
        0.0,
        zc,
        theta_for_tip(-alpha - 0.1),
        theta_for_tip(alpha + 0.6),
        0.0,
    );
    rig.world.end_throw();
    assert!(matches!(
        rig.world.throws()[0].outcome(&crit),
        ThrowOutcome::Failed(ThrowFailure::TooShallow { .. })
    ));
    // (5) too deep: the exit lies beyond the needle's reach, it passes under the wound
    let zc = 0.005;
    let alpha = (zc / r).acos();
    let mut rig = Rig::new(WorldConfig::default());
    // stop with the suture end N_S (at φ = θ) just short of the entry (φ = −α)
    rig.drive(0, 0.0, zc, theta_for_tip(-alpha - 0.1), -alpha - 0.05, 0.0);
    rig.world.end_throw();
    let rec = &rig.world.throws()[0];
    assert!(rec.exit.is_none());
    assert!(
        rec.max_depth > 0.005,
        "passes below the cleft: {}",
        rec.max_depth
    );
    assert_eq!(
        rec.outcome(&crit),
        ThrowOutcome::Failed(ThrowFailure::NoExit)
    );
    // (1) not connecting: needle plane parallel to the wound, all on the left side
    let mut rig = Rig::new(WorldConfig::default());
    let zc = 0.0125;
    let alpha = (zc / r).acos();
    let turn = UnitQuaternion::from_axis_angle(&Vector3::z_axis(), std::f64::consts::FRAC_PI_2);
    let steps = ((2.0 * alpha + 0.6) / 0.002) as usize;
    for k in 0..=steps {
        let th = theta_for_tip(-alpha - 0.1) + (2.0 * alpha + 0.6) * k as f64 / steps as f64;
        let p = needle_pose(0.0, 0.0, zc, th);
        let q = Translation3::new(0.0, 0.006, 0.0)
            * Isometry3::from_parts(Translation3::identity(), turn)
            * p;
        rig.hold_at(0, &q);
        rig.step();
    }
    let rec = &rig.world.throws()[0];
    assert_eq!(rec.entry_side, Some(Side::Left));
    assert_eq!(rec.exit_side, Some(Side::Left));
    assert_eq!(
        rec.outcome(&crit),
        ThrowOutcome::Failed(ThrowFailure::NotConnecting)
    );
}

#[test]
fn dragging_the_needle_sideways_tears_the_skin_or_loses_the_grasp() {
    let r = SutureNeedle::default().radius;
    let zc = 0.0125;
    let alpha = (zc / r).acos();
    let mut rig = Rig::new(WorldConfig::default());
    let th = theta_for_tip(0.0);
    rig.drive(0, 0.0, zc, theta_for_tip(-alpha - 0.1), th, 0.0);
    // now drag 8 mm along the wound (x) without advancing
    let mut ev = Vec::new();
    for k in 0..=400 {
        let p = needle_pose(8e-3 * k as f64 / 400.0, 0.0, zc, th);
        rig.hold_at(0, &p);
        ev.extend(rig.step());
    }
    let torn = ev.iter().any(|e| matches!(e, EventKind::TissueTorn { .. }));
    let lost = ev.iter().any(|e| {
        matches!(
            e,
            EventKind::GraspLost {
                cause: LossCause::TissueForce,
                ..
            } | EventKind::Slipped { .. }
        )
    });
    assert!(torn || lost, "{ev:?}");
    assert!(rig.world.throws()[0].lateral_cut_area > 0.0);
}

#[test]
fn inconsistent_hand_off_stresses_the_needle() {
    let r = SutureNeedle::default().radius;
    let zc = 0.0125;
    let alpha = (zc / r).acos();
    // within the groove's play and the wire's elastic bend (`grasp::handoff_strain`) a small
    // disagreement strains nothing past the grips' hold; a large one
    // at 24° (7 mm / 25° apart at the grasps) bends the wire past the weaker grip's hold: it
    // slips to the stronger's pose (of two equal grips the older, arm 0: the closing jaw
    // squeezes the wire into its own groove)
    for (err_deg, expect_stress, expect_loss) in [
        (3.0f64, Some(false), false),
        (12.0, None, false),
        (24.0, Some(true), false),
    ] {
        let mut rig = Rig::new(WorldConfig::default());
        let th = theta_for_tip(alpha + 0.5);
        rig.drive(0, 0.0, zc, theta_for_tip(-alpha - 0.1), th, 0.0);
        let p = needle_pose(0.0, 0.0, zc, th);
        rig.hold_at(1, &p);
        // arm 1 closes with a yaw error (inside the SNAP capture region): the groove re-seats
        // the needle relative to arm 1, which arm 0 (still closed) resists
        rig.tip[1] *= UnitQuaternion::from_axis_angle(&Vector3::y_axis(), err_deg.to_radians());
        rig.jaw = [CLOSED, CLOSED];
        let ev = rig.step();
        assert!(
            ev.iter()
                .any(|e| matches!(e, EventKind::Grasped { arm: 1, .. })),
            "{ev:?}"
        );
        if let Some(stress) = expect_stress {
            assert_eq!(
                ev.iter()
                    .any(|e| matches!(e, EventKind::HandOffStress { .. })),
                stress,
                "{err_deg}: {ev:?}"
            );
        }
        let lost = ev.iter().any(|e| {
            matches!(
                e,
                EventKind::GraspLost {
                    cause: LossCause::HandOffStress,
                    ..
                }
            )
        });
        assert_eq!(lost, expect_loss, "{err_deg}: {ev:?}");
        if expect_stress == Some(true) {
            assert!(
                ev.iter()
                    .any(|e| matches!(e, EventKind::Slipped { arm: 0 })),
                "{ev:?}"
            );
        }
    }
}

#[test]
fn thread_tightens_after_the_throw() {
    let mut cfg = WorldConfig::default();
    cfg.thread.length = 0.08;
    let r = cfg.needle.radius;
    let mut rig = Rig::new(cfg);
    let zc = 0.0125;
    let alpha = (zc / r).acos();
    let th = theta_for_tip(alpha + 0.5);
    rig.drive(0, 0.0, zc, theta_for_tip(-alpha - 0.1), th, 0.0);
    let p = needle_pose(0.0, 0.0, zc, th);
    rig.hold_at(1, &p);
    rig.jaw = [OPEN, CLOSED];
    rig.step();
    rig.drive(1, 0.0, zc, th, alpha + 0.3, 0.0);
    assert!(rig.world.throws()[0].needle_through);
    // pull straight up and away until taut
    let start = rig.tip[1];
    let mut ev = Vec::new();
    for k in 0..2000 {
        rig.tip[1] = Translation3::new(0.0, -2e-5 * k as f64, 4e-5 * k as f64) * start;
        ev.extend(rig.step());
        if rig.world.thread_tension() > 0.5 {
            break;
        }
    }
    assert!(
        ev.iter()
            .any(|e| matches!(e, EventKind::ThreadTaut { throw: 0, .. })),
        "{ev:?}"
    );
    let th = rig.world.throws()[0].thread.unwrap();
    assert!(th.slack < 1e-3, "{th:?}");
    assert!(th.pulled_through > 0.02, "{th:?}");
    assert!(rig.world.thread_remaining() < 1e-3);
}

#[test]
fn dropped_needle_lies_on_the_table() {
    let mut rig = Rig::new(WorldConfig::default());
    rig.hold_at(0, &Isometry3::translation(0.0, 0.0, 0.05));
    rig.step();
    rig.jaw[0] = OPEN;
    let ev = rig.step();
    assert!(ev.iter().any(|e| matches!(e, EventKind::NeedleDropped)));
    assert_eq!(rig.world.needle_support(), NeedleSupport::Resting);
    assert!(rig.world.needle_in_world().translation.z < 1e-3);
}

#[test]
fn table_7_2_snap_removes_orientation_spread() {
    // stationary: SNAP reduces the orientation spread by a large factor
    let (_, flat) = run_pickups(&PickupConfig::stationary(false, 11)).unwrap();
    let (_, snap) = run_pickups(&PickupConfig::stationary(true, 11)).unwrap();
    assert_eq!(flat.success_rate, 1.0);
    assert_eq!(snap.success_rate, 1.0);
    let worst = |s: &[f64; 6]| s[3].max(s[4]).max(s[5]);
    assert!(
        worst(&flat.std) > 3.0 * worst(&snap.std),
        "flat {:?} snap {:?}",
        flat.std,
        snap.std
    );
    // perturbed: the flat jaw keeps the perturbations (±30° in 10° steps: std ≈ 12° on the
    // perturbed axes), the SNAP takes them out on the axes its groove constrains
    let (_, flat) = run_pickups(&PickupConfig::perturbed(false, 11)).unwrap();
    let (_, snap) = run_pickups(&PickupConfig::perturbed(true, 11)).unwrap();
    assert!(
        flat.std[4] > 7.0 && flat.std[5] > 7.0,
        "flat {:?}",
        flat.std
    );
    assert!(
        snap.std[4] < 0.3 * flat.std[4] && snap.std[5] < 0.3 * flat.std[5],
        "snap {:?} flat {:?}",
        snap.std,
        flat.std
    );
    assert!(snap.success_rate >= 0.75 && snap.success_rate <= 1.0);
}

#[test]
fn a_second_throw_left_loose_fails_and_one_pulled_taut_holds() {
    let outcome_of_second = |pull: f64| {
        let mut rig = Rig::new(WorldConfig::default());
        rig.throw_through(0.0);
        // 60 mm of thread out of the first exit: the loop over the wound to the next entry
        rig.pull_up(0.06);
        rig.hand_back();
        rig.throw_through(0.003);
        assert_eq!(rig.world.throws().len(), 2);
        assert!(rig.world.throws()[1].needle_through);
        rig.pull_up(pull);
        rig.world.end_throw();
        let rec = &rig.world.throws()[1];
        (
            rec.outcome(&rig.world.config().criteria),
            rec.thread.unwrap(),
        )
    };
    // not pulled away: the loop keeps most of its slack
    let (loose, th) = outcome_of_second(0.0);
    assert!(th.slack > 0.005, "{th:?}");
    assert!(
        matches!(
            loose,
            ThrowOutcome::Failed(ThrowFailure::Thread(ThreadFault::Loose { .. }))
        ),
        "{loose:?}"
    );
    // pulled 60 mm away: taut, below the pucker tension
    let (taut, th) = outcome_of_second(0.06);
    assert_eq!(taut, ThrowOutcome::Succeeded, "{th:?}");
    assert!(th.slack < 1e-3, "{th:?}");
}

#[test]
fn pulling_on_a_thread_that_ran_out_puckers_the_wound() {
    let mut cfg = WorldConfig::default();
    cfg.thread.length = 0.08;
    let mut rig = Rig::new(cfg);
    rig.throw_through(0.0);
    // the tail runs out (the stopper reaches the entry) and the pull goes on
    let ev = rig.pull_up(0.08);
    assert!(rig.world.thread_remaining() < 1e-3);
    assert!(
        ev.iter()
            .any(|e| matches!(e, EventKind::WoundPuckered { throw: 0, .. })),
        "{ev:?}"
    );
    let rec = &rig.world.throws()[0];
    assert!(
        matches!(
            rec.outcome(&rig.world.config().criteria),
            ThrowOutcome::Failed(ThrowFailure::Thread(
                ThreadFault::Puckered { .. }
                    | ThreadFault::CutThrough { .. }
                    | ThreadFault::Broke { .. }
            ))
        ),
        "{:?}",
        rec.thread_fault
    );
    // the same pull on the main job's thread leaves the tail long and the throw sound
    let mut rig = Rig::new(WorldConfig::default());
    rig.throw_through(0.0);
    rig.pull_up(0.08);
    assert!(rig.world.thread_remaining() > 0.3);
    assert_eq!(
        rig.world.throws()[0].outcome(&rig.world.config().criteria),
        ThrowOutcome::Succeeded
    );
}
