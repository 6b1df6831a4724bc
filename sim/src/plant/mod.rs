//! PSM physics behind the simulated boards: a [`PsmPlant`] implementing
//! [`boards::Plant`](crate::boards::Plant) for the 7 actuators of a PSM (yaw, pitch, insertion,
//! 4 tool disks).
//!
//! Per actuator: a DC motor (torque constant × gear ratio, from the arm's IO config so the
//! driver's effort-to-current scale is the truth), a first-order current loop, rotor + link
//! inertia, viscous and Coulomb friction. On the joints (through the same coupling matrix the
//! driver uses): gravity on the first three joints and stiff hard stops just beyond the joint
//! limits. Sensors: encoder quantisation (the driver's encoder scale), pot with a fixed offset
//! error and Gaussian noise, current sensor noise. Faults: a stuck encoder per actuator.
//! Kinematic error: the true joint positions differ from what the encoders see by the error
//! sources of [`errors`] — constant joint offsets, the pots' bias of the encoders, cable
//! compliance under the motors' torque, backlash on the cable-driven joints and a coupling
//! matrix off the config's — so the tool pose the driver computes differs from the true one as
//! on a real rig, by an amount that changes with the pose, the load and the last motion.
//! The jaw stops on the needle's wire where the world says the wire is ([`jaw`]).
//! Seeded and deterministic (ChaCha8).
//!
//! The true state (joints and tool-tip pose, FK from `dvrk_driver::arm::kinematics`, the one
//! copy of the PSM geometry) is published after every step on a shared [`PlantHandle`] that the
//! simulated world reads to move the needle with the jaw.
//!
//! ```
//! use mts_sim::plant::{PsmPlant, PsmPlantConfig};
//! use mts_sim::boards::{ActuatorCommand, Plant};
//! use dvrk_driver::arm::ArmConfig;
//! let io = ArmConfig::psm_default("PSM1", 0, 1);
//! let mut plant = PsmPlant::new(&io, PsmPlantConfig::default());
//! let handle = plant.handle();
//! plant.step(&[ActuatorCommand::default(); 7], 0.01);
//! let truth = handle.truth();
//! assert_eq!(truth.joints.len(), 7);
//! println!("true tip {}", truth.tip_in_base.translation.vector);
//! ```

pub mod errors;
pub mod jaw;

pub use errors::{ArmErrorModel, ErrorProfile, ProfileLevels, RealisedErrors};
pub use jaw::{Backlash, JawContact, JawMechanics, ModelledJawArm};

use crate::boards::{ActuatorCommand, ActuatorSense, Plant};
use dvrk_driver::arm::config::ArmConfig;
use dvrk_driver::arm::io::ArmIo;
use dvrk_driver::arm::kinematics::{PsmKinematics, PSM_JOINTS};
use nalgebra::Isometry3;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use std::sync::{Arc, Mutex};

/// Actuators of a PSM.
pub const PSM_ACTUATORS: usize = 7;
/// Nominal QLA scaling the simulated board uses, bits per ampere.
const BOARD_BITS_PER_AMP: f64 = 65536.0 / 12.5;

/// Physics of one actuator (output side: N·m and rad, or N and m).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ActuatorPhysics {
    /// Motor torque constant, N·m/A (the gear ratio follows from the IO config).
    pub torque_constant: f64,
    /// Rotor inertia, kg·m² (reflected through the gear squared).
    pub rotor_inertia: f64,
    /// Link inertia seen by the actuator, kg·m² (or mass, kg).
    pub link_inertia: f64,
    /// Viscous friction, N·m·s/rad (N·s/m).
    pub viscous: f64,
    /// Coulomb friction, N·m (N).
    pub coulomb: f64,
    /// Current loop time constant, s.
    pub current_tau: f64,
}

/// Gravity model of the first three joints: the shaft/instrument (mass `shaft_mass`, centre of
/// mass `shaft_com` along the shaft from the RCM at zero insertion) and the residual imbalance
/// of the counterweighted arm (`arm_moment`, kg·m). Gravity points along −z of the base.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Gravity {
    /// m/s².
    pub g: f64,
    /// kg.
    pub shaft_mass: f64,
    /// m.
    pub shaft_com: f64,
    /// kg·m.
    pub arm_moment: f64,
}

/// Plant configuration (everything not in the arm's IO config).
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct PsmPlantConfig {
    /// Per actuator physics.
    pub actuators: [ActuatorPhysics; PSM_ACTUATORS],
    /// Gravity.
    pub gravity: Gravity,
    /// Hard stops sit this far beyond the joint limits (rad or m).
    pub stop_margin: [f64; PSM_ACTUATORS],
    /// Hard-stop stiffness per joint, N·m/rad (N/m).
    pub stop_stiffness: [f64; PSM_ACTUATORS],
    /// Kinematic error: true joint = sensed joint + offset (rad or m); the jaw's entry is its
    /// zero offset.
    pub joint_offsets: [f64; PSM_ACTUATORS],
    /// Cable compliance per joint: the joint deflects by `−c·τ` under the torque `τ` the
    /// motors apply to it, rad/(N·m) or m/N.
    #[serde(default)]
    pub compliance: [f64; PSM_ACTUATORS],
    /// Backlash band per joint (full width), rad or m.
    #[serde(default)]
    pub backlash: [f64; PSM_ACTUATORS],
    /// The true actuator-to-joint coupling minus the IO config's.
    #[serde(default)]
    pub coupling_delta: [[f64; PSM_ACTUATORS]; PSM_ACTUATORS],
    /// The jaw's contact with the wire (or the other jaw).
    #[serde(default)]
    pub jaw_contact: JawContact,
    /// Fixed pot error per actuator, rad or m (the pot's calibration is off by this).
    pub pot_offset: [f64; PSM_ACTUATORS],
    /// Pot noise, standard deviation, rad or m.
    pub pot_noise: [f64; PSM_ACTUATORS],
    /// Current sensor noise, standard deviation, A.
    pub current_noise: f64,
    /// Initial joint positions (sensed frame), rad or m.
    pub initial_joints: [f64; PSM_ACTUATORS],
    /// RNG seed.
    pub seed: u64,
    /// Largest integration step, s.
    pub max_substep: f64,
}

impl Default for PsmPlantConfig {
    fn default() -> Self {
        let arm = |link_inertia, viscous, coulomb| ActuatorPhysics {
            torque_constant: 0.0438,
            rotor_inertia: 1.2e-6,
            link_inertia,
            viscous,
            coulomb,
            current_tau: 1e-4,
        };
        let disk = ActuatorPhysics {
            torque_constant: 0.0134,
            rotor_inertia: 2.0e-7,
            link_inertia: 1.5e-4,
            viscous: 1.0e-3,
            coulomb: 2.0e-3,
            current_tau: 1e-4,
        };
        let deg = std::f64::consts::PI / 180.0;
        Self {
            actuators: [
                arm(0.045, 0.05, 0.02),
                arm(0.045, 0.05, 0.02),
                ActuatorPhysics {
                    torque_constant: 0.0438,
                    rotor_inertia: 1.2e-6,
                    link_inertia: 0.5,
                    viscous: 2.0,
                    coulomb: 0.2,
                    current_tau: 1e-4,
                },
                disk,
                disk,
                disk,
                disk,
            ],
            gravity: Gravity {
                g: 9.81,
                shaft_mass: 0.4,
                shaft_com: -0.15,
                arm_moment: 0.02,
            },
            stop_margin: [
                2.0 * deg,
                2.0 * deg,
                0.003,
                5.0 * deg,
                5.0 * deg,
                5.0 * deg,
                5.0 * deg,
            ],
            stop_stiffness: [500.0, 500.0, 5000.0, 5.0, 5.0, 5.0, 5.0],
            joint_offsets: [0.0; PSM_ACTUATORS],
            compliance: [0.0; PSM_ACTUATORS],
            backlash: [0.0; PSM_ACTUATORS],
            coupling_delta: [[0.0; PSM_ACTUATORS]; PSM_ACTUATORS],
            jaw_contact: JawContact::default(),
            pot_offset: [
                0.2 * deg,
                -0.3 * deg,
                0.0004,
                0.5 * deg,
                -0.4 * deg,
                0.3 * deg,
                0.6 * deg,
            ],
            pot_noise: [
                0.02 * deg,
                0.02 * deg,
                0.00002,
                0.1 * deg,
                0.1 * deg,
                0.1 * deg,
                0.1 * deg,
            ],
            current_noise: 0.002,
            initial_joints: [0.0, 0.0, 0.1, 0.0, 0.0, 0.0, 0.3],
            seed: 1,
            max_substep: 5e-5,
        }
    }
}

impl PsmPlantConfig {
    /// This config with an arm's drawn errors (pots, compliance, backlash, coupling, jaw zero);
    /// the arm joints' constant offsets stay as they are.
    pub fn with_errors(mut self, e: &RealisedErrors) -> Self {
        self.pot_offset = e.pot_offset;
        self.compliance = e.compliance;
        self.backlash = e.backlash;
        self.coupling_delta = e.coupling_delta;
        self.joint_offsets[PSM_JOINTS] = e.jaw_zero_offset;
        self
    }
}

/// The true state of the simulated arm, published after every step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrueState {
    /// True joint positions (what the encoders see, plus every error term), 6 arm joints then
    /// the jaw, rad / m.
    pub joints: [f64; PSM_ACTUATORS],
    /// Joint velocities.
    pub joint_velocities: [f64; PSM_ACTUATORS],
    /// True tool tip in the arm base frame.
    pub tip_in_base: Isometry3<f64>,
    /// Jaw opening, rad.
    pub jaw: f64,
    /// Actuator positions, rad / m.
    pub actuators: [f64; PSM_ACTUATORS],
    /// Currents flowing, A (driver convention).
    pub currents: [f64; PSM_ACTUATORS],
    /// Simulated time integrated so far, s.
    pub time: f64,
}

#[derive(Debug, Default)]
struct Shared {
    /// Published by every step without `tip_in_base`, which the reader computes from the
    /// joints with `kin` (the plant steps several times per control period; FK once per read).
    truth: Option<TrueState>,
    kin: Option<PsmKinematics>,
    stuck: [Option<i64>; PSM_ACTUATORS],
    stick_request: [bool; PSM_ACTUATORS],
    jaw_obstacle: Option<f64>,
}

/// A shared handle on a [`PsmPlant`]: read the true state, inject faults. Clone freely; it is
/// `Send + Sync`.
#[derive(Debug, Clone)]
pub struct PlantHandle(Arc<Mutex<Shared>>);

impl PlantHandle {
    /// The true state after the last step.
    pub fn truth(&self) -> TrueState {
        let g = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if let (Some(mut t), Some(kin)) = (g.truth, g.kin) {
            let mut q6 = [0.0; PSM_JOINTS];
            q6.copy_from_slice(&t.joints[..PSM_JOINTS]);
            t.tip_in_base = kin.forward(&q6);
            return t;
        }
        g.truth.unwrap_or(TrueState {
            joints: [0.0; PSM_ACTUATORS],
            joint_velocities: [0.0; PSM_ACTUATORS],
            tip_in_base: Isometry3::identity(),
            jaw: 0.0,
            actuators: [0.0; PSM_ACTUATORS],
            currents: [0.0; PSM_ACTUATORS],
            time: 0.0,
        })
    }
    /// Tells the plant where the needle's wire is between the jaws: the jaw angle at which the
    /// jaws touch it (`None`: nothing between them, the jaws meet at 0). From the world's
    /// geometry ([`World::jaw_obstacle`](crate::world::World::jaw_obstacle)).
    pub fn set_jaw_obstacle(&self, angle: Option<f64>) {
        let mut g = self.0.lock().unwrap_or_else(|e| e.into_inner());
        g.jaw_obstacle = angle.filter(|a| a.is_finite());
    }

    /// Freezes (true) or releases (false) the encoder of `actuator` at its current count.
    pub fn set_stuck_encoder(&self, actuator: usize, stuck: bool) {
        let mut g = self.0.lock().unwrap_or_else(|e| e.into_inner());
        if actuator < PSM_ACTUATORS {
            g.stick_request[actuator] = stuck;
            if !stuck {
                g.stuck[actuator] = None;
            }
        }
    }
}

/// One of `ArmIo`'s dense products (`ArmIo::actuator_to_joint`, ...).
type DenseMap = fn(&ArmIo, &[f64], &mut [f64]);

/// One of [`ArmIo`]'s 7×7 maps (`y = M·x`: coupling, its inverse, their transposes) with only
/// its non-zero entries kept — the PSM's coupling `C` has 10 of 49 — for the integration loop,
/// which applies three of them per substep.
///
/// The entries are read back from the map itself (the columns are `M·e_k`, exact) and summed
/// in `ArmIo`'s order from `+0.0`, so for finite `x` the result has the same bits as the
/// dense product (a skipped `0·x` adds `±0`, which changes no sum that starts at `+0.0`). A
/// non-finite `x` (or matrix entry) goes through `ArmIo` itself, where `0·∞` is NaN.
#[derive(Debug, Clone)]
struct SparseMap {
    /// `ArmIo`'s own product, for the non-finite cases.
    dense: DenseMap,
    /// rows `0..rows` are written (`ArmIo::len`); the others are left as they are
    rows: usize,
    /// per row, `(start, end)` in `entries`
    row_at: [(u8, u8); PSM_ACTUATORS],
    /// `(column, value)`, row by row, columns increasing
    entries: [(u8, f64); PSM_ACTUATORS * PSM_ACTUATORS],
    /// every entry is finite
    finite: bool,
}

impl SparseMap {
    fn new(io: &ArmIo, dense: DenseMap) -> Self {
        let rows = io.len().min(PSM_ACTUATORS);
        let mut m = [[0.0; PSM_ACTUATORS]; PSM_ACTUATORS];
        let mut finite = true;
        for k in 0..PSM_ACTUATORS {
            let mut e = [0.0; PSM_ACTUATORS];
            e[k] = 1.0;
            let mut col = [0.0; PSM_ACTUATORS];
            dense(io, &e, &mut col);
            for r in 0..rows {
                m[r][k] = col[r];
                finite &= col[r].is_finite();
            }
        }
        let mut row_at = [(0u8, 0u8); PSM_ACTUATORS];
        let mut entries = [(0u8, 0.0); PSM_ACTUATORS * PSM_ACTUATORS];
        let mut at = 0;
        for r in 0..rows {
            let start = at;
            for (k, &v) in m[r].iter().enumerate() {
                if v != 0.0 {
                    entries[at] = (k as u8, v);
                    at += 1;
                }
            }
            row_at[r] = (start as u8, at as u8);
        }
        Self {
            dense,
            rows,
            row_at,
            entries,
            finite,
        }
    }

    /// `y = M·x` with `io` the map this was built from.
    #[inline]
    fn apply(&self, io: &ArmIo, x: &[f64; PSM_ACTUATORS], y: &mut [f64; PSM_ACTUATORS]) {
        if !(self.finite && x.iter().all(|v| v.is_finite())) {
            (self.dense)(io, x, y);
            return;
        }
        for (out, &(a, b)) in y.iter_mut().zip(&self.row_at).take(self.rows) {
            let mut s = 0.0;
            for &(k, v) in &self.entries[a as usize..b as usize] {
                s += v * x[k as usize];
            }
            *out = s;
        }
    }
}

/// The three maps of the integration loop.
#[derive(Debug, Clone)]
struct PlantMaps {
    /// `q = C·a` ([`ArmIo::actuator_to_joint`])
    to_joint: SparseMap,
    /// `τ_a = Cᵀ·τ_q` ([`ArmIo::joint_effort_to_actuator`])
    effort_to_actuator: SparseMap,
    /// `τ_q = C⁻ᵀ·τ_a` ([`ArmIo::actuator_effort_to_joint`])
    effort_to_joint: SparseMap,
}

impl PlantMaps {
    fn new(io: &ArmIo) -> Self {
        Self {
            to_joint: SparseMap::new(io, ArmIo::actuator_to_joint),
            effort_to_actuator: SparseMap::new(io, ArmIo::joint_effort_to_actuator),
            effort_to_joint: SparseMap::new(io, ArmIo::actuator_effort_to_joint),
        }
    }
}

/// The PSM plant. See the [module docs](self).
#[derive(Debug)]
pub struct PsmPlant {
    cfg: PsmPlantConfig,
    io: ArmIo,
    maps: PlantMaps,
    limits: [(f64, f64); PSM_ACTUATORS],
    torque_per_amp: [f64; PSM_ACTUATORS],
    inertia: [f64; PSM_ACTUATORS],
    pos: [f64; PSM_ACTUATORS],
    vel: [f64; PSM_ACTUATORS],
    cur: [f64; PSM_ACTUATORS],
    pot_err: [f64; PSM_ACTUATORS],
    cur_err: [f64; PSM_ACTUATORS],
    /// True coupling (config's + error).
    c_true: [[f64; PSM_ACTUATORS]; PSM_ACTUATORS],
    /// Backlash state per joint.
    play: [Backlash; PSM_ACTUATORS],
    /// Joint torques the motors apply (from the currents), N·m or N.
    motor_torque: [f64; PSM_ACTUATORS],
    /// True joints after the last substep.
    q_true: [f64; PSM_ACTUATORS],
    jaw_obstacle: Option<f64>,
    rng: ChaCha8Rng,
    time: f64,
    shared: PlantHandle,
    sense: [ActuatorSense; PSM_ACTUATORS],
}

impl PsmPlant {
    /// A plant for the arm described by `io` (its IO config: scales, coupling, limits; must have
    /// 7 actuators) with physics `cfg`, at rest at `cfg.initial_joints`.
    pub fn new(io: &ArmConfig, cfg: PsmPlantConfig) -> Self {
        let arm_io = ArmIo::new(io);
        let mut torque_per_amp = [0.0; PSM_ACTUATORS];
        let mut inertia = [0.0; PSM_ACTUATORS];
        for i in 0..PSM_ACTUATORS.min(arm_io.len()) {
            let p = &cfg.actuators[i];
            let kt_out = 1.0 / arm_io.actuator(i).effort_to_current;
            let gear = kt_out / p.torque_constant;
            torque_per_amp[i] = kt_out;
            inertia[i] = p.rotor_inertia * gear * gear + p.link_inertia;
        }
        let mut limits = [(0.0, 0.0); PSM_ACTUATORS];
        for (j, l) in limits.iter_mut().enumerate() {
            if let Some(jc) = io.joints.get(j) {
                *l = (jc.lower - cfg.stop_margin[j], jc.upper + cfg.stop_margin[j]);
            }
        }
        let mut pos = [0.0; PSM_ACTUATORS];
        arm_io.joint_to_actuator(&cfg.initial_joints, &mut pos);
        let rng = ChaCha8Rng::seed_from_u64(cfg.seed);
        let mut c_true = [[0.0; PSM_ACTUATORS]; PSM_ACTUATORS];
        for (r, row) in c_true.iter_mut().enumerate() {
            for (c, v) in row.iter_mut().enumerate() {
                let nominal = io.coupling.get(r).and_then(|x| x.get(c)).copied();
                *v = nominal.unwrap_or(0.0) + cfg.coupling_delta[r][c];
            }
        }
        let mut p = Self {
            maps: PlantMaps::new(&arm_io),
            io: arm_io,
            limits,
            torque_per_amp,
            inertia,
            pos,
            vel: [0.0; PSM_ACTUATORS],
            cur: [0.0; PSM_ACTUATORS],
            pot_err: [0.0; PSM_ACTUATORS],
            cur_err: [0.0; PSM_ACTUATORS],
            c_true,
            play: [Backlash::default(); PSM_ACTUATORS],
            motor_torque: [0.0; PSM_ACTUATORS],
            q_true: [0.0; PSM_ACTUATORS],
            jaw_obstacle: None,
            rng,
            time: 0.0,
            shared: PlantHandle(Arc::new(Mutex::new(Shared {
                kin: Some(io.kinematics),
                ..Default::default()
            }))),
            sense: [ActuatorSense::default(); PSM_ACTUATORS],
            cfg,
        };
        let qc = p.drive_side_joints();
        for ((play, band), q) in p.play.iter_mut().zip(p.cfg.backlash).zip(qc) {
            *play = Backlash::new(band, q);
        }
        p.advance_true_joints();
        p.update_sense();
        p
    }

    /// The shared handle (true state, fault injection).
    pub fn handle(&self) -> PlantHandle {
        self.shared.clone()
    }

    /// Joint positions the sensors see (`C · a`), rad / m.
    pub fn sensed_joints(&self) -> [f64; PSM_ACTUATORS] {
        let mut q = [0.0; PSM_ACTUATORS];
        self.io.actuator_to_joint(&self.pos, &mut q);
        q
    }

    /// The joints as the drive side (disks and cables) puts them, before backlash: the true
    /// coupling of the actuators, plus the offsets, minus the cables' stretch.
    fn drive_side_joints(&self) -> [f64; PSM_ACTUATORS] {
        let mut q = [0.0; PSM_ACTUATORS];
        for (j, v) in q.iter_mut().enumerate() {
            let coupled: f64 = self.c_true[j]
                .iter()
                .zip(&self.pos)
                .map(|(c, a)| c * a)
                .sum();
            *v =
                coupled + self.cfg.joint_offsets[j] - self.cfg.compliance[j] * self.motor_torque[j];
        }
        q
    }

    /// Moves the backlash of every joint on and stores the true joints.
    fn advance_true_joints(&mut self) {
        let qc = self.drive_side_joints();
        let stop = JawContact::stop(self.jaw_obstacle);
        for (j, ((play, q), out)) in self
            .play
            .iter_mut()
            .zip(qc)
            .zip(self.q_true.iter_mut())
            .enumerate()
        {
            play.update(q);
            if j == PSM_JOINTS {
                // a slack jaw is pushed open onto the wire by the contact
                play.release_onto(q, stop);
            }
            *out = play.out;
        }
    }

    fn true_joints(&self) -> [f64; PSM_ACTUATORS] {
        self.q_true
    }

    fn gravity(&self, q: &[f64; PSM_ACTUATORS]) -> [f64; 3] {
        let g = &self.cfg.gravity;
        let (s1, c1) = q[0].sin_cos();
        let (s2, c2) = q[1].sin_cos();
        let m = g.shaft_mass * (q[2] + g.shaft_com) + g.arm_moment;
        [
            -g.g * m * s1 * c2,
            -g.g * m * c1 * s2,
            g.g * g.shaft_mass * c1 * c2,
        ]
    }

    fn substep(&mut self, target: &[f64; PSM_ACTUATORS], h: f64) {
        let mut ta_motor = [0.0; PSM_ACTUATORS];
        for (i, t) in ta_motor.iter_mut().enumerate() {
            *t = self.torque_per_amp[i] * self.cur[i];
        }
        self.maps
            .effort_to_joint
            .apply(&self.io, &ta_motor, &mut self.motor_torque);
        self.advance_true_joints();
        let q = self.true_joints();
        let mut qd = [0.0; PSM_ACTUATORS];
        self.maps.to_joint.apply(&self.io, &self.vel, &mut qd);
        let mut tq = [0.0; PSM_ACTUATORS];
        let grav = self.gravity(&q);
        tq[..3].copy_from_slice(&grav);
        // the jaw's contact with the wire (or the other jaw) pushes it open
        tq[PSM_JOINTS] += self.cfg.jaw_contact.torque(
            self.jaw_obstacle,
            q[PSM_JOINTS],
            qd[PSM_JOINTS],
            self.inertia[PSM_JOINTS],
        );
        for j in 0..PSM_ACTUATORS {
            let (lo, hi) = self.limits[j];
            let k = self.cfg.stop_stiffness[j];
            // critically damped against the joint's effective inertia scale
            let b = 2.0 * (k * 0.05f64.min(self.inertia[j].max(1e-5))).sqrt();
            if q[j] > hi {
                tq[j] += -k * (q[j] - hi) - b * qd[j].max(0.0);
            } else if q[j] < lo {
                tq[j] += -k * (q[j] - lo) - b * qd[j].min(0.0);
            }
        }
        let mut ta = [0.0; PSM_ACTUATORS];
        self.maps.effort_to_actuator.apply(&self.io, &tq, &mut ta);
        for i in 0..PSM_ACTUATORS {
            let p = self.cfg.actuators[i];
            let alpha = if p.current_tau > 0.0 {
                (h / p.current_tau).min(1.0)
            } else {
                1.0
            };
            self.cur[i] += alpha * (target[i] - self.cur[i]);
            let mut torque = self.torque_per_amp[i] * self.cur[i] + ta[i] - p.viscous * self.vel[i];
            if p.coulomb > 0.0 {
                if self.vel[i].abs() > 1e-6 {
                    torque -= p.coulomb * self.vel[i].signum();
                } else if torque.abs() <= p.coulomb {
                    torque = 0.0;
                    self.vel[i] = 0.0;
                } else {
                    torque -= p.coulomb * torque.signum();
                }
            }
            let v_old = self.vel[i];
            self.vel[i] += h * torque / self.inertia[i];
            // friction cannot reverse the motion within a step
            if p.coulomb > 0.0 && v_old != 0.0 && v_old.signum() != self.vel[i].signum() {
                let drive = self.torque_per_amp[i] * self.cur[i] + ta[i];
                if drive.abs() <= p.coulomb {
                    self.vel[i] = 0.0;
                }
            }
            self.pos[i] += h * self.vel[i];
        }
    }

    fn update_sense(&mut self) {
        let mut shared = self.shared.0.lock().unwrap_or_else(|e| e.into_inner());
        for i in 0..PSM_ACTUATORS.min(self.io.len()) {
            let a = self.io.actuator(i);
            let mut counts = a.encoder.invert(self.pos[i]).round() as i64;
            if shared.stick_request[i] && shared.stuck[i].is_none() {
                shared.stuck[i] = Some(counts);
            }
            if let Some(c) = shared.stuck[i] {
                counts = c;
            }
            let pot_pos = self.pos[i] + self.cfg.pot_offset[i] + self.pot_err[i];
            let volts = a.pot_volts_to_position.invert(pot_pos);
            // the board's pot ADC spans 0–4.5 V over 65535 bits; the driver maps bits back with
            // its own `pot_bits_to_volts`, so report the voltage those bits stand for
            let volts = a.pot_bits_to_volts.invert(volts) * 4.5 / 65535.0;
            let i_meas = self.cur[i] + self.cur_err[i];
            let adc_bits = a.adc.invert(i_meas);
            self.sense[i] = ActuatorSense {
                encoder_counts: counts,
                encoder_velocity_cps: self.vel[i] / a.encoder.scale,
                pot_v: volts,
                current_a: (adc_bits - 32768.0) / BOARD_BITS_PER_AMP,
                home: false,
                pos_limit: false,
                neg_limit: false,
            };
        }
        let q = self.true_joints();
        let mut sensed_vel = [0.0; PSM_ACTUATORS];
        self.io.actuator_to_joint(&self.vel, &mut sensed_vel);
        shared.truth = Some(TrueState {
            joints: q,
            joint_velocities: sensed_vel,
            // computed by `PlantHandle::truth`
            tip_in_base: Isometry3::identity(),
            jaw: q[PSM_JOINTS],
            actuators: self.pos,
            currents: self.cur,
            time: self.time,
        });
    }
}

impl Plant for PsmPlant {
    fn actuators(&self) -> usize {
        PSM_ACTUATORS
    }

    fn step(&mut self, commands: &[ActuatorCommand], dt_s: f64) {
        if !(dt_s > 0.0 && dt_s.is_finite()) {
            return;
        }
        self.jaw_obstacle = self
            .shared
            .0
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .jaw_obstacle;
        let mut target = [0.0; PSM_ACTUATORS];
        for (i, t) in target.iter_mut().enumerate() {
            let c = commands.get(i).copied().unwrap_or_default();
            if c.amp_on && c.current_a.is_finite() {
                // board amps → DAC bits → the driver's current convention
                let bits = c.current_a * BOARD_BITS_PER_AMP + 32768.0;
                let a = self.io.actuator(i);
                *t = a.dac.invert(bits);
            }
        }
        let n = (dt_s / self.cfg.max_substep.max(1e-6))
            .ceil()
            .clamp(1.0, 1e6) as usize;
        let h = dt_s / n as f64;
        for _ in 0..n {
            self.substep(&target, h);
        }
        self.time += dt_s;
        // one noise sample per step (the board samples once per read anyway)
        for i in 0..PSM_ACTUATORS {
            let pn = self.cfg.pot_noise[i];
            self.pot_err[i] = if pn > 0.0 {
                Normal::new(0.0, pn)
                    .map(|d| d.sample(&mut self.rng))
                    .unwrap_or(0.0)
            } else {
                0.0
            };
            let cn = self.cfg.current_noise;
            self.cur_err[i] = if cn > 0.0 {
                Normal::new(0.0, cn)
                    .map(|d| d.sample(&mut self.rng))
                    .unwrap_or(0.0)
            } else {
                0.0
            };
        }
        self.update_sense();
    }

    fn sense(&self, out: &mut [ActuatorSense]) {
        for (o, s) in out.iter_mut().zip(&self.sense) {
            *o = *s;
        }
    }
}

/// Builds a [`PsmPlant`] for the arm described by `io` (its boards must be in `rig`) and
/// attaches it to the rig's channels named by the config's actuators (`board`, `axis`).
/// Returns the plant's handle.
///
/// # Errors
/// [`RigError`](crate::boards::RigError) when a board or axis of the config is not in the rig.
pub fn attach_psm(
    rig: &mut crate::boards::Rig,
    io: &ArmConfig,
    cfg: PsmPlantConfig,
) -> Result<PlantHandle, crate::boards::RigError> {
    let plant = PsmPlant::new(io, cfg);
    let handle = plant.handle();
    let channels: Vec<(u8, usize)> = io
        .actuators
        .iter()
        .map(|a| (a.board, a.axis as usize))
        .collect();
    rig.attach_plant(Box::new(plant), &channels)?;
    Ok(handle)
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;

    fn cfg() -> ArmConfig {
        ArmConfig::psm_default("PSM1", 0, 1)
    }

    #[test]
    fn sparse_maps_give_the_dense_products_bits() {
        let io = ArmIo::new(&cfg());
        let maps = PlantMaps::new(&io);
        let pairs: [(&SparseMap, DenseMap); 3] = [
            (&maps.to_joint, ArmIo::actuator_to_joint),
            (&maps.effort_to_actuator, ArmIo::joint_effort_to_actuator),
            (&maps.effort_to_joint, ArmIo::actuator_effort_to_joint),
        ];
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        let special = [
            0.0,
            -0.0,
            1e-300,
            -1e300,
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for t in 0..20_000 {
            let mut x = [0.0; PSM_ACTUATORS];
            for v in &mut x {
                *v = match t % 4 {
                    0 => rand::Rng::random_range(&mut rng, -10.0..10.0),
                    1 => special[rand::Rng::random_range(&mut rng, 0..4)],
                    2 if rand::Rng::random_bool(&mut rng, 0.5) => 0.0,
                    3 if rand::Rng::random_bool(&mut rng, 0.1) => {
                        special[rand::Rng::random_range(&mut rng, 0..special.len())]
                    }
                    _ => rand::Rng::random_range(&mut rng, -1e3..1e3),
                };
            }
            for (sparse, dense) in pairs {
                let (mut a, mut b) = ([7.0; PSM_ACTUATORS], [7.0; PSM_ACTUATORS]);
                sparse.apply(&io, &x, &mut a);
                dense(&io, &x, &mut b);
                assert_eq!(a.map(f64::to_bits), b.map(f64::to_bits), "{x:?}");
            }
        }
        let nonzero = |m: &SparseMap| m.entries.iter().filter(|e| e.1 != 0.0).count();
        assert_eq!(nonzero(&maps.to_joint), 10);
        assert_eq!(nonzero(&maps.effort_to_actuator), 10);
        assert!(nonzero(&maps.effort_to_joint) < 49);
    }

    #[test]
    fn deterministic_for_a_seed() {
        let run = |seed| {
            let mut p = PsmPlant::new(
                &cfg(),
                PsmPlantConfig {
                    seed,
                    ..Default::default()
                },
            );
            let cmd = [ActuatorCommand {
                current_a: 0.1,
                amp_on: true,
            }; 7];
            for _ in 0..200 {
                p.step(&cmd, 1.0 / 1500.0);
            }
            let mut s = [ActuatorSense::default(); 7];
            p.sense(&mut s);
            s
        };
        assert_eq!(run(3), run(3));
        assert_ne!(run(3), run(4));
    }

    #[test]
    fn amps_off_means_no_current_and_gravity_acts() {
        let mut p = PsmPlant::new(
            &cfg(),
            PsmPlantConfig {
                initial_joints: [0.3, 0.2, 0.1, 0.0, 0.0, 0.0, 0.0],
                ..Default::default()
            },
        );
        let h = p.handle();
        let q0 = h.truth().joints;
        for _ in 0..300 {
            p.step(
                &[ActuatorCommand {
                    current_a: 1.0,
                    amp_on: false,
                }; 7],
                1e-3,
            );
        }
        let t = h.truth();
        assert!(t.currents.iter().all(|c| c.abs() < 1e-12));
        // gravity pulls the shaft down along its axis: insertion grows
        assert!(t.joints[2] > q0[2] + 1e-3, "{} vs {}", t.joints[2], q0[2]);
    }

    #[test]
    fn hard_stops_hold_and_offsets_shift_the_true_pose() {
        let io = cfg();
        let mut pc = PsmPlantConfig::default();
        pc.joint_offsets[0] = 0.01;
        let mut p = PsmPlant::new(&io, pc);
        let h = p.handle();
        let kin = PsmKinematics::large_needle_driver();
        let mut q6 = [0.0; 6];
        q6.copy_from_slice(&p.sensed_joints()[..6]);
        let t = h.truth();
        assert!((t.joints[0] - 0.01).abs() < 1e-12);
        let err = (kin.forward(&q6).translation.vector - t.tip_in_base.translation.vector).norm();
        assert!(err > 1e-4, "a 10 mrad yaw offset moves the tip ({err})");
        // full current into joint 1 for 3 s: it ends at the stop, not beyond
        let mut cmd = [ActuatorCommand::default(); 7];
        // the yaw DAC scale is negative: board amps of −1 are +1 A in the driver's convention
        cmd[0] = ActuatorCommand {
            current_a: -1.0,
            amp_on: true,
        };
        for _ in 0..3000 {
            p.step(&cmd, 1e-3);
        }
        let q = p.sensed_joints()[0];
        let hi = io.joints[0].upper + PsmPlantConfig::default().stop_margin[0];
        assert!(
            q > io.joints[0].upper && q < hi + 0.02,
            "yaw {q}, stop at {hi}"
        );
    }

    #[test]
    fn sensors_read_back_through_the_driver_conversions() {
        let io = cfg();
        let arm = ArmIo::new(&io);
        let mut p = PsmPlant::new(
            &io,
            PsmPlantConfig {
                initial_joints: [0.2, -0.1, 0.12, 0.5, 0.3, -0.2, 0.4],
                ..Default::default()
            },
        );
        p.step(&[ActuatorCommand::default(); 7], 1e-3);
        let mut s = [ActuatorSense::default(); 7];
        p.sense(&mut s);
        let truth = p.handle().truth();
        for i in 0..7 {
            let enc = arm.encoder_position(i, s[i].encoder_counts);
            assert!((enc - truth.actuators[i]).abs() <= io.actuators[i].encoder.scale.abs());
            let bits = (s[i].pot_v / 4.5 * 65535.0).round() as u16;
            let pot = arm.pot_position(i, bits);
            assert!(
                (pot - truth.actuators[i]).abs() < 0.02,
                "act {i}: pot {pot} vs {}",
                truth.actuators[i]
            );
        }
        // stuck encoder keeps its count while the actuator moves
        p.handle().set_stuck_encoder(0, true);
        p.step(&[ActuatorCommand::default(); 7], 1e-3);
        let mut s1 = [ActuatorSense::default(); 7];
        p.sense(&mut s1);
        let mut cmd = [ActuatorCommand::default(); 7];
        cmd[0] = ActuatorCommand {
            current_a: 0.5,
            amp_on: true,
        };
        for _ in 0..100 {
            p.step(&cmd, 1e-3);
        }
        let mut s2 = [ActuatorSense::default(); 7];
        p.sense(&mut s2);
        assert_eq!(s1[0].encoder_counts, s2[0].encoder_counts);
        assert!((p.handle().truth().actuators[0] - truth.actuators[0]).abs() > 1e-3);
    }
}
