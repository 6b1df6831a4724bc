//! The thread's tension through the world's public API: a needle pulled through its channel
//! reads the channel's friction, not a number made up by the segment bookkeeping, and a thread
//! that has run out still stretches smoothly up to its break tension and breaks there; a throw
//! withdrawn and tried again leaves its loop to the entry it finally made.

use mts_hal::SutureNeedle;
use mts_sim::world::{ArmInput, EventKind, World, WorldConfig};
use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// A needle frame in the plane `x = x0` (normal −x), centre at height `zc`, rotated by `theta`
/// about its normal (as in `world_scenarios.rs`).
fn needle_pose(x0: f64, yc: f64, zc: f64, theta: f64) -> Isometry3<f64> {
    let u = -Vector3::z();
    let v = -Vector3::y();
    let z = -Vector3::x();
    let x_n = u * theta.cos() + v * theta.sin();
    let y_n = -u * theta.sin() + v * theta.cos();
    let rot = Rotation3::from_basis_unchecked(&[x_n, y_n, z]);
    Isometry3::from_parts(
        Translation3::new(x0, yc, zc),
        UnitQuaternion::from_rotation_matrix(&rot),
    )
}

const CLOSED: f64 = -0.17;
const OPEN: f64 = 1.0;

/// Both arms' tips and jaws driven directly, 2 ms a step; the tension at the needle after each.
struct Rig {
    world: World,
    t: f64,
    nj: [Isometry3<f64>; 2],
    jaw_in_tip: [Isometry3<f64>; 2],
    jaw: [f64; 2],
    tip: [Isometry3<f64>; 2],
    tensions: Vec<f64>,
    events: Vec<EventKind>,
}

impl Rig {
    fn new(mut cfg: WorldConfig) -> Self {
        let n = cfg.needle;
        let nj0 = cfg.arms[0].jaw.needle_in_jaw(&n, 0.35).unwrap();
        let nj1 = cfg.arms[1]
            .jaw
            .needle_in_jaw(&n, n.arc_angle - 0.35)
            .unwrap();
        let jaw_in_tip = [cfg.arms[0].jaw_in_tip, cfg.arms[1].jaw_in_tip];
        cfg.initial_needle = mts_sim::world::InitialNeedle::InJaw {
            arm: 0,
            grasp_s: 0.35,
        };
        Self {
            world: World::new(cfg).unwrap(),
            t: 0.0,
            nj: [nj0, nj1],
            jaw_in_tip,
            jaw: [CLOSED, OPEN],
            tip: [
                Isometry3::identity(),
                Isometry3::translation(-0.1, 0.0, 0.1),
            ],
            tensions: Vec::new(),
            events: Vec::new(),
        }
    }

    fn hold_at(&mut self, arm: usize, needle: &Isometry3<f64>) {
        self.tip[arm] = needle * self.nj[arm].inverse() * self.jaw_in_tip[arm].inverse();
    }

    fn step(&mut self) {
        self.t += 0.002;
        let inputs = [0, 1].map(|i| ArmInput {
            tip_in_world: self.tip[i],
            jaw_angle: self.jaw[i],
        });
        let ev = self.world.step(self.t, &inputs).unwrap();
        self.events.extend(ev.iter().map(|e| e.kind));
        self.tensions.push(self.world.thread_tension());
    }

    /// Drives the needle held by `arm` about its centre from `from` to `to` (rad).
    fn drive(&mut self, arm: usize, x0: f64, zc: f64, from: f64, to: f64) {
        self.drive_drifting(arm, x0, zc, (from, to), (0.0, 0.0));
    }

    /// [`Rig::drive`] with the centre moving sideways (y) from `drift.0` to `drift.1` (m).
    fn drive_drifting(&mut self, arm: usize, x0: f64, zc: f64, th: (f64, f64), drift: (f64, f64)) {
        let n = ((th.1 - th.0).abs() / 0.002).ceil().max(1.0) as usize;
        for k in 0..=n {
            let f = k as f64 / n as f64;
            let p = needle_pose(
                x0,
                drift.0 + (drift.1 - drift.0) * f,
                zc,
                th.0 + (th.1 - th.0) * f,
            );
            self.hold_at(arm, &p);
            self.step();
        }
    }

    /// Throw 0 at `x0` with arm 0, handed to arm 1 and pulled about the centre until through.
    fn throw_through(&mut self, x0: f64) {
        let r = SutureNeedle::default().radius;
        let zc = 0.0125;
        let alpha = (zc / r).acos();
        let tip = |phi: f64| phi - SutureNeedle::default().arc_angle;
        let th = tip(alpha + 0.5);
        self.jaw = [CLOSED, OPEN];
        self.drive(0, x0, zc, tip(-alpha - 0.1), th);
        let p = needle_pose(x0, 0.0, zc, th);
        self.hold_at(1, &p);
        self.jaw = [OPEN, CLOSED];
        self.step();
        self.drive(1, x0, zc, th, alpha + 0.3);
    }

    /// Hands the needle back from arm 1 to arm 0 where it is.
    fn hand_back(&mut self) {
        let needle = self.world.needle_in_world();
        self.hold_at(0, &needle);
        self.jaw = [CLOSED, CLOSED];
        self.step();
        self.jaw = [CLOSED, OPEN];
        self.step();
    }

    /// Pushes the needle (arm 0) 0.3 rad into the tissue at `x0` and draws it back out along its
    /// channel: an insertion withdrawn to be tried again.
    fn poke(&mut self, x0: f64, drift: f64) {
        let r = SutureNeedle::default().radius;
        let zc = 0.0125;
        let alpha = (zc / r).acos();
        let tip = |phi: f64| phi - SutureNeedle::default().arc_angle;
        let (outside, inside) = (tip(-alpha - 0.1), tip(-alpha + 0.3));
        self.jaw = [CLOSED, OPEN];
        self.drive_drifting(0, x0, zc, (outside, inside), (0.0, drift));
        self.drive_drifting(0, x0, zc, (inside, outside), (drift, 0.0));
    }

    /// Pulls arm 1 straight up by `height` (m) in 0.04 mm steps, stopping once the thread broke.
    fn pull_up(&mut self, height: f64) {
        let start = self.tip[1];
        let n = ((height / 4e-5).ceil() as usize).max(1);
        for k in 0..=n {
            self.tip[1] = Translation3::new(0.0, 0.0, height * k as f64 / n as f64) * start;
            self.step();
            if self.world.thread_broken() {
                return;
            }
        }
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
