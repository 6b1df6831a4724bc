//! The world rig both world test files drive: both arms' tips and jaws set directly (each
//! arm holds the needle at its nominal SNAP grasp), 2 ms a step, every step's events and the
//! thread's tension at the needle recorded.

#![allow(dead_code)] // each test file uses part of it

use mts_hal::SutureNeedle;
use mts_sim::world::{ArmInput, EventKind, World, WorldConfig};
use nalgebra::{Isometry3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// A needle frame in the plane `x = x0` (normal −x), centre at height `zc`, rotated by `theta`
/// about its normal: arc point `s` sits at angle `φ = s + θ` from straight below the centre,
/// travelling from the left (+y) side towards the right (−y) as `φ` grows.
pub(crate) fn needle_pose(x0: f64, yc: f64, zc: f64, theta: f64) -> Isometry3<f64> {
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

/// θ such that the tip is at φ.
pub(crate) fn theta_for_tip(phi: f64) -> f64 {
    phi - SutureNeedle::default().arc_angle
}

pub(crate) const CLOSED: f64 = -0.17;
pub(crate) const OPEN: f64 = 1.0;

pub(crate) struct Rig {
    pub(crate) world: World,
    pub(crate) t: f64,
    /// needle_in_jaw of the grasps we command.
    pub(crate) nj: [Isometry3<f64>; 2],
    pub(crate) jaw_in_tip: [Isometry3<f64>; 2],
    pub(crate) jaw: [f64; 2],
    pub(crate) tip: [Isometry3<f64>; 2],
    /// The thread's tension at the needle after each step, N.
    pub(crate) tensions: Vec<f64>,
    /// Every step's events.
    pub(crate) events: Vec<EventKind>,
}

impl Rig {
    /// The world of `cfg` with the needle in arm 0's jaw at `s = 0.35`, arm 1 open and away.
    pub(crate) fn new(mut cfg: WorldConfig) -> Self {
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

    /// Puts arm `arm`'s tip where it would hold the needle at `needle` (its nominal grasp).
    pub(crate) fn hold_at(&mut self, arm: usize, needle: &Isometry3<f64>) {
        self.tip[arm] = needle * self.nj[arm].inverse() * self.jaw_in_tip[arm].inverse();
    }

    /// One 2 ms step; its events (also kept in `events`, the tension in `tensions`).
    pub(crate) fn step(&mut self) -> Vec<EventKind> {
        self.t += 0.002;
        let inputs = [0, 1].map(|i| ArmInput {
            tip_in_world: self.tip[i],
            jaw_angle: self.jaw[i],
        });
        let ev: Vec<EventKind> = self
            .world
            .step(self.t, &inputs)
            .unwrap()
            .iter()
            .map(|e| e.kind)
            .collect();
        self.events.extend(ev.iter().copied());
        self.tensions.push(self.world.thread_tension());
        ev
    }

    /// Drives the needle (held by `arm`) through `theta` from `from` to `to` in steps of about
    /// 0.002 rad, with the centre drifting sideways (+y) by `drift` in total.
    pub(crate) fn drive(
        &mut self,
        arm: usize,
        x0: f64,
        zc: f64,
        from: f64,
        to: f64,
        drift: f64,
    ) -> Vec<EventKind> {
        self.drive_drifting(arm, x0, zc, (from, to), (0.0, drift))
    }

    /// [`Rig::drive`] with the centre moving sideways (y) from `drift.0` to `drift.1` (m).
    pub(crate) fn drive_drifting(
        &mut self,
        arm: usize,
        x0: f64,
        zc: f64,
        th: (f64, f64),
        drift: (f64, f64),
    ) -> Vec<EventKind> {
        let n = ((th.1 - th.0).abs() / 0.002).ceil().max(1.0) as usize;
        let mut ev = Vec::new();
        for k in 0..=n {
            let f = k as f64 / n as f64;
            let p = needle_pose(
                x0,
                drift.0 + (drift.1 - drift.0) * f,
                zc,
                th.0 + (th.1 - th.0) * f,
            );
            self.hold_at(arm, &p);
            ev.extend(self.step());
        }
        ev
    }

    /// Throw 0 through the wound at `x0` with arm 0, handed to arm 1 and pulled about the centre
    /// until the needle is through (as in `tangent_insertion_succeeds_and_records_the_throw`).
    pub(crate) fn throw_through(&mut self, x0: f64) {
        let r = SutureNeedle::default().radius;
        let zc = 0.0125;
        let alpha = (zc / r).acos();
        let th = theta_for_tip(alpha + 0.5);
        self.jaw = [CLOSED, OPEN];
        self.drive(0, x0, zc, theta_for_tip(-alpha - 0.1), th, 0.0);
        let p = needle_pose(x0, 0.0, zc, th);
        self.hold_at(1, &p);
        self.jaw = [OPEN, CLOSED];
        self.step();
        self.drive(1, x0, zc, th, alpha + 0.3, 0.0);
    }

    /// Pulls arm 1 straight up by `height` (m) in 0.04 mm steps, stopping once the thread broke;
    /// the events of the pull.
    pub(crate) fn pull_up(&mut self, height: f64) -> Vec<EventKind> {
        let start = self.tip[1];
        let n = ((height / 4e-5).ceil() as usize).max(1);
        let mut ev = Vec::new();
        for k in 0..=n {
            self.tip[1] = Translation3::new(0.0, 0.0, height * k as f64 / n as f64) * start;
            ev.extend(self.step());
            if self.world.thread_broken() {
                break;
            }
        }
        ev
    }

    /// Hands the needle back from arm 1 to arm 0 where it is.
    pub(crate) fn hand_back(&mut self) {
        let needle = self.world.needle_in_world();
        self.hold_at(0, &needle);
        self.jaw = [CLOSED, CLOSED];
        self.step();
        self.jaw = [CLOSED, OPEN];
        self.step();
    }
}
