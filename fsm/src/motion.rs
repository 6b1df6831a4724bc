//! Streaming Cartesian motion: one [`Lane`] per arm holds a queue of segments (way-point moves,
//! jaw moves, waits) and, once per control period, sends the next `servo_cp` set point, moving
//! the tool tip at most `speed · period` and `angular · period` towards the next way-point
//! (linear in position; in rotation the jaw's direction along a great circle and its turn about
//! itself in proportion, as a wrist turns it: [`crate::geometry::interpolate_jaw`]). A move ends when the measured pose is within the
//! settle tolerance of its last way-point. The queue is pre-allocated; a tick allocates nothing.

use crate::geometry::{interpolate_jaw, jaw_turn_length};
use mts_hal::{Arm, Error, ErrorKind, Gripper, HalError, OperatingState};
use nalgebra::Isometry3;
use std::collections::VecDeque;
use std::time::Duration;

/// One queued action of an arm.
#[derive(Debug, Clone)]
pub(crate) enum Segment {
    /// Through way-points (tool tip in the arm's base frame) at `speed` m/s.
    Move {
        waypoints: Vec<Isometry3<f64>>,
        speed: f64,
    },
    /// Jaw to `angle` rad.
    Jaw { angle: f64 },
    /// Jaw to `angle` rad (closed on nothing), then its measured angle is kept as a zero
    /// reference ([`Lane::take_tare`]).
    Tare { angle: f64 },
    /// Do nothing for a while.
    Wait { duration: Duration },
    /// Wait until the arm is ready for motion (enabled, homed, not busy: after a reset it
    /// powers, biases and may home again); a timeout error after `timeout`.
    Ready { timeout: Duration },
}

#[derive(Debug)]
enum Active {
    Move {
        waypoints: Vec<Isometry3<f64>>,
        next: usize,
        setpoint: Option<Isometry3<f64>>,
        speed: f64,
        reached_at: Option<Duration>,
    },
    Jaw {
        angle: f64,
        until: Option<Duration>,
        tare: bool,
    },
    Wait {
        duration: Duration,
        until: Option<Duration>,
    },
    Ready {
        timeout: Duration,
        until: Option<Duration>,
    },
}

/// Per-tick motion parameters.
#[derive(Debug, Clone, Copy)]
pub(crate) struct MotionParams {
    pub(crate) period: f64,
    pub(crate) angular: f64,
    pub(crate) jaw_speed: f64,
    pub(crate) settle_tolerance: f64,
    pub(crate) settle_timeout: Duration,
}

/// The motion queue of one arm.
#[derive(Debug)]
pub(crate) struct Lane {
    queue: VecDeque<Segment>,
    active: Option<Active>,
    /// The last streamed set point (base frame).
    last_setpoint: Option<Isometry3<f64>>,
    /// When the last move or jaw motion ended: the arm has been at rest since (as far as its
    /// set points go).
    at_rest_since: Option<Duration>,
    /// The jaw's measured angle at the end of the last [`Segment::Tare`], rad.
    tare: Option<f64>,
}

impl Lane {
    pub(crate) fn new() -> Self {
        Self {
            queue: VecDeque::with_capacity(16),
            active: None,
            last_setpoint: None,
            at_rest_since: None,
            tare: None,
        }
    }

    /// The jaw's measured angle at the end of the last [`Segment::Tare`] (once).
    pub(crate) fn take_tare(&mut self) -> Option<f64> {
        self.tare.take()
    }

    pub(crate) fn push(&mut self, segment: Segment) {
        self.queue.push_back(segment);
    }

    pub(crate) fn is_idle(&self) -> bool {
        self.active.is_none() && self.queue.is_empty()
    }

    /// Drops everything queued (after a failure).
    pub(crate) fn clear(&mut self) {
        self.queue.clear();
        self.active = None;
        self.last_setpoint = None;
    }

    /// When the lane's last move or jaw motion ended (`None` before the first): a camera frame
    /// exposed before then shows the arm, and what it holds, where it no longer is.
    pub(crate) fn at_rest_since(&self) -> Option<Duration> {
        self.at_rest_since
    }

    /// Whether a move is being streamed right now.
    pub(crate) fn is_moving(&self) -> bool {
        matches!(self.active, Some(Active::Move { .. }))
    }

    /// Advances one control period.
    pub(crate) fn tick<A>(
        &mut self,
        arm: &mut A,
        now: Duration,
        p: &MotionParams,
    ) -> Result<(), HalError>
    where
        A: Arm + Gripper,
        A::Error: Error,
    {
        let erase = |e: A::Error| HalError::from_error(&e);
        if self.active.is_none() {
            self.active = match self.queue.pop_front() {
                None => return Ok(()),
                Some(Segment::Move { waypoints, speed }) => Some(Active::Move {
                    waypoints,
                    next: 0,
                    setpoint: self.last_setpoint,
                    speed,
                    reached_at: None,
                }),
                Some(Segment::Jaw { angle }) => Some(Active::Jaw {
                    angle,
                    until: None,
                    tare: false,
                }),
                Some(Segment::Tare { angle }) => Some(Active::Jaw {
                    angle,
                    until: None,
                    tare: true,
                }),
                Some(Segment::Wait { duration }) => Some(Active::Wait {
                    duration,
                    until: None,
                }),
                Some(Segment::Ready { timeout }) => Some(Active::Ready {
                    timeout,
                    until: None,
                }),
            };
        }
        let done = match self.active.as_mut() {
            None => true,
            Some(Active::Wait { duration, until }) => {
                let end = *until.get_or_insert(now + *duration);
                now >= end
            }
            Some(Active::Ready { timeout, until }) => {
                let end = *until.get_or_insert(now + *timeout);
                let status = arm.operating_state().map_err(erase)?;
                if status.is_ready() {
                    true
                } else if now >= end {
                    return Err(HalError::new(
                        ErrorKind::Timeout,
                        format!(
                            "{} not ready after {:.1} s: {:?}{}",
                            arm.name(),
                            timeout.as_secs_f64(),
                            status.state,
                            status
                                .fault_reason
                                .map(|r| format!(" ({r})"))
                                .unwrap_or_default()
                        ),
                    ));
                } else {
                    false
                }
            }
            Some(Active::Jaw { angle, until, tare }) => match until {
                None => {
                    let current = arm
                        .jaw_setpoint_js()
                        .map_err(erase)?
                        .position
                        .first()
                        .copied()
                        .unwrap_or(*angle);
                    arm.jaw_move_jp(*angle).map_err(erase)?;
                    let dt = (current - *angle).abs() / p.jaw_speed;
                    *until = Some(now + Duration::from_secs_f64(dt.max(p.period)));
                    false
                }
                Some(end) => {
                    let done = now >= *end && !arm.operating_state().map_err(erase)?.is_busy;
                    if done && *tare {
                        let js = arm.jaw_measured_js().map_err(erase)?;
                        self.tare = js.position.first().copied().filter(|a| a.is_finite());
                    }
                    done
                }
            },
            Some(Active::Move {
                waypoints,
                next,
                setpoint,
                speed,
                reached_at,
            }) => {
                let mut sp = match setpoint {
                    Some(s) => *s,
                    None => arm.setpoint_cp().map_err(erase)?.tip_in_base,
                };
                if *next < waypoints.len() {
                    // spend one period of motion, carrying what is left over to the next point
                    let mut budget = p.period;
                    while budget > 0.0 && *next < waypoints.len() {
                        let target = &waypoints[*next];
                        let d = (target.translation.vector - sp.translation.vector).norm();
                        let a = jaw_turn_length(&sp.rotation, &target.rotation);
                        let need = (d / *speed).max(a / p.angular);
                        if need <= budget {
                            sp = *target;
                            *next += 1;
                            budget -= need;
                        } else {
                            sp = interpolate_jaw(&sp, target, budget / need);
                            budget = 0.0;
                        }
                    }
                    arm.servo_cp(&sp).map_err(erase)?;
                    *setpoint = Some(sp);
                    self.last_setpoint = Some(sp);
                    false
                } else {
                    let reached = *reached_at.get_or_insert(now);
                    let status = arm.operating_state().map_err(erase)?;
                    if status.state == OperatingState::Fault {
                        return Err(HalError::new(
                            ErrorKind::Fault,
                            status.fault_reason.unwrap_or_else(|| "arm in FAULT".into()),
                        ));
                    }
                    let m = arm.measured_cp().map_err(erase)?.tip_in_base;
                    let err = (m.translation.vector - sp.translation.vector).norm();
                    if err <= p.settle_tolerance {
                        true
                    } else if now >= reached + p.settle_timeout {
                        return Err(HalError::new(
                            ErrorKind::Timeout,
                            format!(
                                "{} did not reach its goal: {:.2} mm off after {:.1} s",
                                arm.name(),
                                err * 1e3,
                                p.settle_timeout.as_secs_f64()
                            ),
                        ));
                    } else {
                        false
                    }
                }
            }
        };
        if done {
            if matches!(self.active, Some(Active::Move { .. } | Active::Jaw { .. })) {
                self.at_rest_since = Some(now);
            }
            self.active = None;
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mts_hal::mock::{IdealArm, ManualClock};
    use mts_hal::{Clock, StateCommand};
    use std::sync::Arc;

    fn params() -> MotionParams {
        MotionParams {
            period: 0.01,
            angular: 1.0,
            jaw_speed: 2.0,
            settle_tolerance: 1e-4,
            settle_timeout: Duration::from_secs(1),
        }
    }

    /// Ticks `lane` every period until it is idle (at most `max` ticks); the ticks taken.
    fn run(lane: &mut Lane, arm: &mut IdealArm, clock: &ManualClock, max: usize) -> usize {
        for k in 0..max {
            if lane.is_idle() {
                return k;
            }
            lane.tick(arm, clock.now(), &params()).expect("tick");
            clock.advance(Duration::from_millis(10));
        }
        max
    }

    #[test]
    fn a_tare_keeps_the_closed_jaws_reading_once() {
        let clock = Arc::new(ManualClock::new());
        let mut arm = IdealArm::ready_at("PSM1", clock.clone(), &Isometry3::identity());
        let mut lane = Lane::new();
        lane.push(Segment::Jaw { angle: 0.3 });
        assert!(run(&mut lane, &mut arm, &clock, 1000) < 1000);
        assert_eq!(
            lane.take_tare(),
            None,
            "a plain jaw move keeps no reference"
        );
        let closed = mts_hal::gripper::JAW_CLOSED_RAD;
        lane.push(Segment::Tare { angle: closed });
        lane.push(Segment::Jaw {
            angle: mts_hal::gripper::JAW_OPEN_RAD,
        });
        assert!(run(&mut lane, &mut arm, &clock, 1000) < 1000);
        // the reading where the jaw stopped closed, not where it went after
        assert_eq!(lane.take_tare(), Some(closed));
        assert_eq!(lane.take_tare(), None);
    }

    #[test]
    fn ready_waits_for_the_arm_and_times_out_naming_its_state() {
        let clock = Arc::new(ManualClock::new());
        let mut arm = IdealArm::ready_at("PSM1", clock.clone(), &Isometry3::identity());
        arm.trip("board 6 watchdog timeout");
        let mut lane = Lane::new();
        lane.push(Segment::Ready {
            timeout: Duration::from_millis(100),
        });
        // FAULT past the timeout: an error that says so
        let mut err = None;
        for _ in 0..20 {
            if let Err(e) = lane.tick(&mut arm, clock.now(), &params()) {
                err = Some(e);
                break;
            }
            clock.advance(Duration::from_millis(10));
        }
        let err = err.expect("a timeout");
        assert_eq!(err.kind, ErrorKind::Timeout);
        assert!(err.message.contains("Fault"), "{}", err.message);
        // enabled again within the timeout: the lane goes on
        lane.clear();
        lane.push(Segment::Ready {
            timeout: Duration::from_millis(100),
        });
        lane.tick(&mut arm, clock.now(), &params())
            .expect("waiting");
        assert!(!lane.is_idle());
        arm.state_command(StateCommand::Enable).expect("enable");
        assert!(run(&mut lane, &mut arm, &clock, 5) < 5);
    }
}
