//! The thread's tension through the world's public API: a needle pulled through its channel
//! reads the channel's friction, not a number made up by the segment bookkeeping, and a thread
//! that has run out still stretches smoothly up to its break tension and breaks there; a throw
//! withdrawn and tried again leaves its loop to the entry it finally made.

use mts_hal::SutureNeedle;
use mts_sim::world::{EventKind, WorldConfig};

mod common;
use common::{theta_for_tip, Rig, CLOSED, OPEN};

impl Rig {
    /// Pushes the needle (arm 0) 0.3 rad into the tissue at `x0` and draws it back out along its
    /// channel: an insertion withdrawn to be tried again.
    fn poke(&mut self, x0: f64, drift: f64) {
        let r = SutureNeedle::default().radius;
        let zc = 0.0125;
        let alpha = (zc / r).acos();
        let (outside, inside) = (theta_for_tip(-alpha - 0.1), theta_for_tip(-alpha + 0.3));
        self.jaw = [CLOSED, OPEN];
        self.drive_drifting(0, x0, zc, (outside, inside), (0.0, drift));
        self.drive_drifting(0, x0, zc, (inside, outside), (drift, 0.0));
    }
}

/// The whole throw, from the first entry until the needle is through and its suture end past the
/// exit, on the main job's thread (500 mm, a long tail): the needle never reads more than the
/// friction of the channel it draws its thread through, and the thread does not break.
#[test]
fn a_needle_drawn_through_its_channel_reads_only_the_friction() {
    let cfg = WorldConfig::default();
    let friction = cfg.thread.channel_friction;
    let mut rig = Rig::new(cfg);
    rig.throw_through(0.0);
    assert!(rig.world.throws()[0].needle_through, "{:?}", rig.events);
    // a few millimetres of pull past the exit: the free segment takes its thread out of the exit
    rig.pull_up(0.005);
    let worst = rig.tensions.iter().copied().fold(0.0, f64::max);
    assert!(worst <= friction + 1e-9, "tension {worst} N at the needle");
    assert!(!rig.world.thread_broken());
    assert!(
        rig.world.thread_remaining() > 0.4,
        "{}",
        rig.world.thread_remaining()
    );
}

/// A real overload: an 80 mm thread, its tail run out after the first throw, pulled on by a grip
/// that does not slip. The tension grows step by step (0.04 mm a step over ≈ 50 mm of thread:
/// ≈ 0.1 N) and the thread breaks as it passes its break tension, not at a jump beyond it.
#[test]
fn a_thread_run_out_and_pulled_on_breaks_at_its_break_tension() {
    let mut cfg = WorldConfig::default();
    cfg.thread.length = 0.08;
    for arm in cfg.arms.iter_mut() {
        arm.grasp.hold_force = 1.0e3;
    }
    let brk = cfg.thread.break_tension;
    let mut rig = Rig::new(cfg);
    rig.throw_through(0.0);
    rig.pull_up(0.2);
    assert!(rig.world.thread_broken(), "not broken: {:?}", rig.events);
    assert!(rig.world.thread_remaining() < 1e-3);
    let broke = rig
        .events
        .iter()
        .find_map(|e| match e {
            EventKind::ThreadBroke { tension } => Some(*tension),
            _ => None,
        })
        .expect("a ThreadBroke event");
    assert!(broke > brk && broke < brk + 0.5, "broke at {broke} N");
    // the step before the break read just under the break tension: the tension rose smoothly
    let n = rig.tensions.len();
    let before = rig.tensions[n - 2];
    assert!(
        before > brk - 0.5 && before <= brk,
        "{before} N the step before"
    );
}

/// A second throw tried at one place, withdrawn, and thrown 3 mm further on: its loop over the
/// wound runs from the first exit to the entry the throw finally made, as if it had been thrown
/// there at once; the withdrawn attempt's channel gave its thread back (the same slack, the same
/// thread used).
#[test]
fn a_withdrawn_attempt_leaves_the_loop_to_the_entry_finally_made() {
    let second = |poke_at: Option<f64>| {
        let mut rig = Rig::new(WorldConfig::default());
        rig.throw_through(0.0);
        // 60 mm of thread out of the first exit: the loop over the wound to the next entry
        rig.pull_up(0.06);
        rig.hand_back();
        if let Some(x0) = poke_at {
            rig.poke(x0, 0.004);
            assert!(
                rig.events
                    .iter()
                    .any(|e| matches!(e, EventKind::NeedleWithdrawn { throw: 1 })),
                "{:?}",
                rig.events
            );
        }
        rig.throw_through(0.006);
        let rec = &rig.world.throws()[1];
        assert!(rec.needle_through, "{:?}", rig.events);
        assert_eq!(rec.withdrawals, u32::from(poke_at.is_some()));
        (rec.thread.unwrap(), rig.world.thread_loose_length())
    };
    let (direct, loose_direct) = second(None);
    let (retried, loose_retried) = second(Some(0.003));
    assert!(
        (direct.slack - retried.slack).abs() < 1e-4,
        "slack {} thrown at once, {} after the withdrawn attempt",
        direct.slack,
        retried.slack
    );
    assert!(
        (direct.consumed - retried.consumed).abs() < 1e-4,
        "{direct:?} {retried:?}"
    );
    assert!((loose_direct - loose_retried).abs() < 1e-4);
}
