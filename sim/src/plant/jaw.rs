//! The jaw meeting the needle's wire: contact, backlash, cable stretch, zero offset and encoder
//! quantisation, shared by both arm backends.
//!
//! The world knows where the wire is; the jaw's mechanics decide where the jaw stops. Every
//! control period the runner asks the world for the angle at which the two jaws would touch the
//! wire ([`World::jaw_obstacle`](crate::world::World::jaw_obstacle): the wire sunk in the SNAP's
//! groove, on the faces, or `None` when nothing is between the jaws) and hands it to the jaw:
//!
//! - **driver arms**: the [`PsmPlant`](super::PsmPlant) (through
//!   [`PlantHandle::set_jaw_obstacle`](super::PlantHandle::set_jaw_obstacle)) applies a stiff
//!   contact torque ([`JawContact`]) on the jaw joint when the jaw's output closes past the
//!   obstacle (or past 0, where the jaws meet), on top of its dynamics, backlash and cable
//!   compliance; the driver reads the disks' encoders and reports the jaw angle it computes;
//! - **ideal arms**: [`ModelledJawArm`] wraps the ideal arm and puts the same mechanics
//!   ([`JawMechanics`]) between its set point and its reading, solved quasi-statically: a
//!   servo as stiff as the driver's jaw PID squeezes the jaw against the wire.
//!
//! Either way the state machine reads only the jaw's measured angle (and effort). A jaw
//! squeezing a wire reads `contact − τ·(1/k + c) − b/2 − zero offset` (τ the squeeze torque, k
//! the contact stiffness, c the cable compliance, b the backlash band), quantised by the
//! encoder; a jaw closed on nothing reads the same shifts below 0.

use mts_hal::arm::{CartesianState, JointInfo, JointState, OperatingStatus, TrajectoryLimits};
use mts_hal::{Arm, ErrorType, Gripper, StateCommand};
use nalgebra::Isometry3;
use serde::{Deserialize, Serialize};
use std::sync::{Arc, Mutex};

/// The contact between the jaws and the wire (or each other), in jaw-angle space.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JawContact {
    /// Contact stiffness, N·m/rad: 20 (a 0.15 N·m squeeze sinks the jaw 0.43° into the wire:
    /// 0.05 mm of elastic jaw, wire and cable at the groove's 6.5 mm lever).
    pub stiffness: f64,
    /// Damping ratio of the contact against the jaw's inertia.
    pub damping_ratio: f64,
}

impl Default for JawContact {
    fn default() -> Self {
        Self {
            stiffness: 20.0,
            damping_ratio: 0.7,
        }
    }
}

impl JawContact {
    /// The angle the jaw's output stops at: the wire's contact angle, or 0 (jaws meet) when
    /// nothing is between the jaws.
    pub fn stop(obstacle: Option<f64>) -> f64 {
        obstacle.filter(|a| a.is_finite()).unwrap_or(0.0).max(0.0)
    }

    /// Opening torque of the contact at output angle `out` and velocity `vel`, with the jaw's
    /// `inertia` for the damping, N·m (0 when not in contact).
    pub fn torque(&self, obstacle: Option<f64>, out: f64, vel: f64, inertia: f64) -> f64 {
        let stop = Self::stop(obstacle);
        if out >= stop {
            return 0.0;
        }
        let b = 2.0 * self.damping_ratio * (self.stiffness * inertia.max(0.0)).sqrt();
        (self.stiffness * (stop - out) - b * vel).max(0.0)
    }
}

/// A dead band between a cable-driven joint and its drive (a play operator): the output
/// follows the input only once the input has crossed half the band.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Backlash {
    /// Band width, rad.
    pub band: f64,
    /// Current output, rad.
    pub out: f64,
}

impl Backlash {
    /// A band of `band` starting centred at `at`.
    pub fn new(band: f64, at: f64) -> Self {
        Self {
            band: band.max(0.0),
            out: at,
        }
    }

    /// Moves the input to `input` and returns the output.
    pub fn update(&mut self, input: f64) -> f64 {
        let half = 0.5 * self.band;
        if input - self.out > half {
            self.out = input - half;
        } else if input - self.out < -half {
            self.out = input + half;
        }
        self.out
    }

    /// Whether the input drives the output in the closing (negative) direction.
    pub fn engaged_closing(&self, input: f64) -> bool {
        input - self.out <= -0.5 * self.band + 1e-12
    }

    /// A contact at `stop` pushes a slack output open up to the stop (the output is free inside
    /// the band); returns the output.
    pub fn release_onto(&mut self, input: f64, stop: f64) -> f64 {
        if self.out < stop && !self.engaged_closing(input) {
            self.out = stop.min(input + 0.5 * self.band);
        }
        self.out
    }
}

/// The jaw's mechanics for the quasi-static (ideal-arm) model.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct JawMechanics {
    /// The contact.
    pub contact: JawContact,
    /// Servo stiffness of the jaw's position loop, N·m/rad (the driver lab's jaw PID: kp 0.5
    /// plus the integral's 0.02 N·m at a 0.25 rad squeeze ≈ 0.6).
    pub servo_stiffness: f64,
    /// Cable compliance, rad/(N·m).
    pub compliance: f64,
    /// Backlash band, rad.
    pub backlash: f64,
    /// Zero offset: true jaw = sensed + offset, rad.
    pub zero_offset: f64,
    /// Encoder resolution in jaw angle, rad (0: none).
    pub resolution: f64,
}

impl Default for JawMechanics {
    /// A jaw with no error terms (contact and servo only), encoder resolution of the PSM's
    /// jaw (the disks' 7.7 µrad per count through the 1.2177 coupling, both disks).
    fn default() -> Self {
        Self {
            contact: JawContact::default(),
            servo_stiffness: 0.6,
            compliance: 0.0,
            backlash: 0.0,
            zero_offset: 0.0,
            resolution: 2.0 * 1.2177 * 7.722_695_805e-6,
        }
    }
}

/// The quasi-static jaw of an ideal arm: where it stands for a set point and an obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ModelledJaw {
    mech: JawMechanics,
    play: Backlash,
    /// Motor-side (sensed) angle, rad.
    sensed: f64,
    /// Squeeze torque (closing, ≥ 0), N·m.
    squeeze: f64,
}

impl ModelledJaw {
    /// A jaw at rest at `angle` (set point and reading).
    pub fn new(mech: JawMechanics, angle: f64) -> Self {
        Self {
            mech,
            play: Backlash::new(mech.backlash, angle + mech.zero_offset),
            sensed: angle,
            squeeze: 0.0,
        }
    }

    /// Settles the jaw at set point `setpoint` against `obstacle` (the wire's contact angle,
    /// `None`: nothing between the jaws).
    pub fn settle(&mut self, setpoint: f64, obstacle: Option<f64>) {
        let m = self.mech;
        let stop = JawContact::stop(obstacle);
        // free: the servo reaches its set point
        let free_in = setpoint + m.zero_offset;
        let mut play = self.play;
        let out = play.update(free_in);
        if out >= stop {
            self.play = play;
            self.sensed = setpoint;
            self.squeeze = 0.0;
            return;
        }
        // in contact, closing engaged: out = stop − τ/k, input = out − b/2, sensed = input −
        // offset − c·τ and τ = kp·(sensed − setpoint)
        let s = 1.0 / m.contact.stiffness.max(1e-9) + m.compliance;
        let a = stop - 0.5 * m.backlash - m.zero_offset;
        let sensed = (a + s * m.servo_stiffness * setpoint) / (1.0 + s * m.servo_stiffness);
        let tau = (m.servo_stiffness * (sensed - setpoint)).max(0.0);
        self.squeeze = tau;
        self.sensed = sensed;
        self.play.out = stop - tau / m.contact.stiffness.max(1e-9);
    }

    /// The true jaw angle (the output), rad.
    pub fn true_angle(&self) -> f64 {
        self.play.out
    }

    /// What the jaw's encoder reads, rad.
    pub fn reading(&self) -> f64 {
        let r = self.mech.resolution;
        if r > 0.0 {
            (self.sensed / r).round() * r
        } else {
            self.sensed
        }
    }

    /// The jaw's effort (negative: closing), N·m.
    pub fn effort(&self) -> f64 {
        -self.squeeze
    }
}

/// The shared jaw of a [`ModelledJawArm`]: the runner sets the obstacle and reads the true
/// angle; the arm sets the set point and reads the encoder.
#[derive(Debug, Clone)]
pub struct JawHandle(Arc<Mutex<JawShared>>);

#[derive(Debug)]
struct JawShared {
    jaw: ModelledJaw,
    obstacle: Option<f64>,
    setpoint: f64,
}

impl JawShared {
    fn settle(&mut self) {
        self.jaw.settle(self.setpoint, self.obstacle);
    }
}

impl JawHandle {
    fn lock(&self) -> std::sync::MutexGuard<'_, JawShared> {
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }

    /// Where the wire is between the jaws (its contact angle), as the world says; the jaw
    /// settles on it.
    pub fn set_obstacle(&self, obstacle: Option<f64>) {
        let mut g = self.lock();
        g.obstacle = obstacle.filter(|a| a.is_finite());
        g.settle();
    }

    /// The true jaw angle, rad (an input of the world).
    pub fn true_angle(&self) -> f64 {
        self.lock().jaw.true_angle()
    }

    fn set_setpoint(&self, setpoint: f64) {
        let mut g = self.lock();
        g.setpoint = setpoint;
        g.settle();
    }
}

/// An arm whose jaw has the mechanics of [`ModelledJaw`] between its set point and its
/// reading (the ideal-arm backend's jaw). Everything else passes through.
#[derive(Debug)]
pub struct ModelledJawArm<A> {
    inner: A,
    jaw: JawHandle,
}

impl<A: Gripper> ModelledJawArm<A> {
    /// Wraps `inner` (its jaw set point is the model's set point).
    ///
    /// # Errors
    /// The inner arm's error reading its jaw set point.
    pub fn new(mut inner: A, mech: JawMechanics) -> Result<Self, A::Error> {
        let sp = inner
            .jaw_setpoint_js()?
            .position
            .first()
            .copied()
            .unwrap_or(0.0);
        let jaw = JawShared {
            jaw: ModelledJaw::new(mech, sp),
            obstacle: None,
            setpoint: sp,
        };
        Ok(Self {
            inner,
            jaw: JawHandle(Arc::new(Mutex::new(jaw))),
        })
    }

    /// The shared jaw.
    pub fn handle(&self) -> JawHandle {
        self.jaw.clone()
    }

    fn follow_setpoint(&mut self) -> Result<(), A::Error> {
        if let Some(sp) = self.inner.jaw_setpoint_js()?.position.first().copied() {
            self.jaw.set_setpoint(sp);
        }
        Ok(())
    }
}

impl<A: Arm> ErrorType for ModelledJawArm<A> {
    type Error = A::Error;
}

impl<A: Arm + Gripper> Arm for ModelledJawArm<A> {
    fn name(&self) -> &str {
        self.inner.name()
    }
    fn configuration_js(&self) -> &[JointInfo] {
        self.inner.configuration_js()
    }
    fn operating_state(&mut self) -> Result<OperatingStatus, Self::Error> {
        self.inner.operating_state()
    }
    fn state_command(&mut self, command: StateCommand) -> Result<(), Self::Error> {
        self.inner.state_command(command)
    }
    fn measured_js(&mut self) -> Result<JointState, Self::Error> {
        self.inner.measured_js()
    }
    fn setpoint_js(&mut self) -> Result<JointState, Self::Error> {
        self.inner.setpoint_js()
    }
    fn measured_cp(&mut self) -> Result<CartesianState, Self::Error> {
        self.inner.measured_cp()
    }
    fn setpoint_cp(&mut self) -> Result<CartesianState, Self::Error> {
        self.inner.setpoint_cp()
    }
    fn servo_jp(&mut self, position: &[f64]) -> Result<(), Self::Error> {
        self.inner.servo_jp(position)
    }
    fn servo_cp(&mut self, tip_in_base: &Isometry3<f64>) -> Result<(), Self::Error> {
        self.inner.servo_cp(tip_in_base)
    }
    fn move_jp(&mut self, goal: &[f64]) -> Result<(), Self::Error> {
        self.inner.move_jp(goal)
    }
    fn move_cp(&mut self, goal_tip_in_base: &Isometry3<f64>) -> Result<(), Self::Error> {
        self.inner.move_cp(goal_tip_in_base)
    }
    fn hold(&mut self) -> Result<(), Self::Error> {
        self.inner.hold()
    }
    fn trajectory_limits(&self) -> TrajectoryLimits {
        self.inner.trajectory_limits()
    }
    fn set_trajectory_limits(&mut self, limits: TrajectoryLimits) -> Result<(), Self::Error> {
        self.inner.set_trajectory_limits(limits)
    }
}

impl<A: Arm + Gripper> Gripper for ModelledJawArm<A> {
    fn jaw_measured_js(&mut self) -> Result<JointState, Self::Error> {
        let mut js = self.inner.jaw_measured_js()?;
        let g = self.jaw.lock();
        js.position = vec![g.jaw.reading()];
        js.effort = vec![g.jaw.effort()];
        Ok(js)
    }
    fn jaw_setpoint_js(&mut self) -> Result<JointState, Self::Error> {
        self.inner.jaw_setpoint_js()
    }
    fn jaw_servo_jp(&mut self, angle: f64) -> Result<(), Self::Error> {
        self.inner.jaw_servo_jp(angle)?;
        self.follow_setpoint()
    }
    fn jaw_move_jp(&mut self, angle: f64) -> Result<(), Self::Error> {
        self.inner.jaw_move_jp(angle)?;
        self.follow_setpoint()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mts_hal::gripper::{JAW_CLOSED_RAD, JAW_OPEN_RAD};
    use mts_hal::mock::{IdealArm, ManualClock};

    #[test]
    fn backlash_lags_by_half_the_band_and_a_contact_releases_slack() {
        let mut b = Backlash::new(0.02, 0.0);
        assert_eq!(b.update(0.005), 0.0);
        assert!((b.update(0.05) - 0.04).abs() < 1e-12);
        assert!((b.update(0.045) - 0.04).abs() < 1e-12);
        assert!((b.update(0.0) - 0.01).abs() < 1e-12);
        assert!(b.engaged_closing(0.0));
        // reversing inside the band: a contact at 0.012 pushes the slack output up to it
        assert!((b.release_onto(0.005, 0.012) - 0.012).abs() < 1e-12);
    }

    #[test]
    fn the_jaw_stops_on_the_wire_and_reads_its_shifts() {
        let snap = mts_hal::SnapJaw::default();
        let wire = mts_hal::SutureNeedle::default().wire_diameter;
        let seated = snap.contact_angle(wire, true);
        let faces = snap.contact_angle(wire, false);
        let ideal = JawMechanics {
            resolution: 0.0,
            ..JawMechanics::default()
        };
        let mut j = ModelledJaw::new(ideal, JAW_OPEN_RAD);
        j.settle(JAW_CLOSED_RAD, Some(seated));
        // the output sinks τ/k into the wire; no error terms: sensed = output
        let tau = -j.effort();
        assert!(tau > 0.1 && tau < 0.2, "squeeze {tau}");
        assert!((j.true_angle() - (seated - tau / 20.0)).abs() < 1e-9);
        assert!((j.reading() - j.true_angle()).abs() < 1e-9);
        // a miss closes to where the jaws meet, the same shift below 0
        j.settle(JAW_CLOSED_RAD, None);
        assert!(j.true_angle() < 0.0 && j.true_angle() > -0.03);
        // zero offset, backlash and compliance shift the reading, not the true stop
        let worn = JawMechanics {
            zero_offset: 1.5f64.to_radians(),
            backlash: 1f64.to_radians(),
            compliance: 0.03,
            ..ideal
        };
        let mut w = ModelledJaw::new(worn, JAW_OPEN_RAD);
        w.settle(JAW_CLOSED_RAD, Some(faces));
        let tau = -w.effort();
        let expect = faces - tau * (1.0 / 20.0 + 0.03) - 0.5f64.to_radians() - 1.5f64.to_radians();
        assert!(
            (w.reading() - expect).abs() < 1e-9,
            "{} vs {expect}",
            w.reading()
        );
        assert!((w.true_angle() - (faces - tau / 20.0)).abs() < 1e-9);
        // opened, it reads its set point again
        w.settle(JAW_OPEN_RAD, Some(faces));
        assert!((w.reading() - JAW_OPEN_RAD).abs() < 1e-12);
    }

    #[test]
    fn the_wrapped_ideal_arm_reads_the_model() {
        let clock: Arc<dyn mts_hal::Clock> = Arc::new(ManualClock::new());
        let mut arm = ModelledJawArm::new(
            IdealArm::ready_at("PSM1", clock, &Isometry3::identity()),
            JawMechanics::default(),
        )
        .unwrap();
        let h = arm.handle();
        h.set_obstacle(Some(0.1));
        arm.jaw_servo_jp(JAW_CLOSED_RAD).unwrap();
        let q = arm.jaw_measured_js().unwrap().position[0];
        assert!(q > 0.07 && q < 0.1, "{q}");
        // no error terms: the reading is the true angle to the encoder's resolution
        let res = JawMechanics::default().resolution;
        assert!(h.true_angle() < 0.1 && (h.true_angle() - q).abs() <= res);
        h.set_obstacle(None);
        let q = arm.jaw_measured_js().unwrap().position[0];
        assert!(q < 0.0, "{q}");
        // the set point is what was commanded
        assert_eq!(arm.jaw_setpoint_js().unwrap().position[0], JAW_CLOSED_RAD);
    }
}
