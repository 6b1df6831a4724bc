//! Perception and the belief update: one look at the needle with bounded retries, the Kalman
//! update of the holding arm's error belief, and the check that the grasp held.

use super::SutureTask;
use crate::belief::Outlier;
use crate::geometry::pose_error;
use crate::motion::Segment;
use crate::perception::{NeedleEstimate, NeedleHint, NeedlePerception};
use crate::planning::ThrowPlanner;
use crate::report::{FailureCause, Role};
use mts_hal::{Arm, Error, Gripper, StereoCamera};
use nalgebra::Isometry3;
use std::time::Duration;

/// What one look at the needle gave (`perceive_maybe_hidden`).
#[derive(Debug, Clone)]
pub(super) enum Sight {
    /// An accepted estimate.
    Seen(NeedleEstimate),
    /// Not seen yet; a retry wait is queued.
    Retry,
    /// Not seen within the retries (why): go on from the belief.
    Hidden(String),
}

impl<A, S, P, N> SutureTask<A, S, P, N>
where
    A: Arm + Gripper,
    S: StereoCamera,
    P: ThrowPlanner,
    N: NeedlePerception,
{
    /// Updates the error belief of `role`, which holds the needle, from an estimate: the
    /// registration, kinematic and grasp errors by a Kalman update ([`crate::belief`]). An
    /// ill-conditioned update is skipped (the belief stays as it was).
    pub(super) fn fuse(&mut self, est: &NeedleEstimate, role: Role) -> Result<(), FailureCause> {
        self.fuse_scaled(est, role, 1.0)
    }

    /// [`Self::fuse`] with the measurement noise scaled by `noise` (≥ 1: an estimate of a needle
    /// partly hidden in tissue).
    pub(super) fn fuse_scaled(
        &mut self,
        est: &NeedleEstimate,
        role: Role,
        noise: f64,
    ) -> Result<(), FailureCause> {
        self.fuse_with(est, role, noise, Outlier::Slip)
    }

    /// [`Self::fuse_scaled`], with what an estimate far off the belief means given by
    /// `outlier` (a slip of the grasp, or a wrong estimate).
    pub(super) fn fuse_with(
        &mut self,
        est: &NeedleEstimate,
        role: Role,
        noise: f64,
        outlier: Outlier,
    ) -> Result<(), FailureCause> {
        let i = role.index();
        let raw = self.raw_jaw_in_world(role)?;
        let nominal = self.belief.grasp_nominal;
        let result = self.belief.errors[i].observe(
            &self.cfg.belief,
            &self.belief.pivot,
            &raw,
            &nominal,
            &est.needle_in_world,
            est.quality / noise.max(1.0),
            outlier,
        );
        if let Ok(update) = result {
            if update.slipped {
                self.report.grasp_slips += 1;
            }
            if update.rejected {
                self.report.estimates_rejected += 1;
            }
        }
        self.belief.needle_in_jaw = self.belief.errors[i].needle_in_jaw(&nominal);
        Ok(())
    }

    /// Fails with [`FailureCause::GraspNotHeld`] when the measured needle is not where the
    /// belief of `role` puts it (largest distance of `N_S`, mid-arc and `N_T`, and rotation), or,
    /// given where the needle was before the last motion, when it is nearer to that than to
    /// where the jaw should have carried it.
    pub(super) fn check_held(
        &mut self,
        est: &NeedleEstimate,
        role: Role,
        before: Option<Isometry3<f64>>,
    ) -> Result<(), FailureCause> {
        let expected = self.believed_needle(role)?;
        let t = needle_distance(&self.cfg.needle, &expected, &est.needle_in_world);
        let r = pose_error(&expected, &est.needle_in_world).1;
        let p = &self.cfg.perception;
        // "it stayed where it was" only means something if the jaw should have moved it
        let stayed = before.is_some_and(|b| {
            needle_distance(&self.cfg.needle, &b, &expected) > 0.5 * p.consistency_translation
                && needle_distance(&self.cfg.needle, &b, &est.needle_in_world) <= t
        });
        if t > p.consistency_translation || r > p.consistency_rotation || stayed {
            return Err(FailureCause::GraspNotHeld {
                role,
                translation: t,
                rotation: r,
            });
        }
        Ok(())
    }

    /// One capture and estimate: `Ok(None)` on a miss (not found or low quality).
    pub(super) fn perceive_once(&mut self) -> Result<Result<NeedleEstimate, String>, FailureCause> {
        let predicted = self.predicted_needle();
        // a needle carried away since the last estimate is a new start for a tracker's filter
        // (its motion model is a needle at rest)
        let moved = self.seen.last_estimate.as_ref().is_some_and(|e| {
            let (t, r) = pose_error(&e.needle_in_world, &predicted);
            t > 1.0e-3 || r > 2f64.to_radians()
        });
        let hint = NeedleHint {
            predicted_needle_in_world: predicted,
            held: self.belief.holder.is_some(),
            regrasped: self.seen.regrasped || moved,
            time: self.rig.clock.now(),
        };
        self.rig
            .camera
            .capture_into(&mut self.seen.frame)
            .map_err(|e| FailureCause::Camera {
                kind: e.kind(),
                message: e.to_string(),
            })?;
        // a frame exposed while an arm still moved shows the needle where it no longer is
        let now = self.rig.clock.now();
        let exposed = self.seen.frame.timestamp;
        let age = now.saturating_sub(exposed);
        if age <= MAX_FRAME_AGE {
            self.seen.frame_age = self.seen.frame_age.max(age);
            if self.at_rest_since().is_some_and(|rest| exposed < rest) {
                return Ok(Err(STALE_FRAME.to_string()));
            }
        }
        let result =
            self.perception
                .estimate(&self.seen.frame, self.rig.camera.calibration(), Some(&hint));
        Ok(match result {
            Ok(e) if e.quality >= self.cfg.perception.min_quality && finite(&e) => {
                self.seen.regrasped = false;
                self.seen.last_estimate = Some(e.clone());
                Ok(e)
            }
            Ok(e) if !finite(&e) => Err("estimate is not finite".to_string()),
            Ok(e) => Err(format!(
                "quality {:.2} below {:.2}",
                e.quality, self.cfg.perception.min_quality
            )),
            Err(err) => Err(err.to_string()),
        })
    }

    /// Perceives with bounded retries: `Ok(None)` means a retry wait was queued (call again
    /// when idle), an error that the retries are used up.
    pub(super) fn perceive(&mut self) -> Result<Option<NeedleEstimate>, FailureCause> {
        if self.wait_for_fresh_frame(0) {
            return Ok(None);
        }
        match self.perceive_once()? {
            Ok(e) => {
                self.seen.misses = 0;
                self.seen.stale_waits = 0;
                Ok(Some(e))
            }
            Err(reason) if reason == STALE_FRAME && self.wait_for_fresh_frame(0) => Ok(None),
            Err(reason) => {
                self.seen.misses += 1;
                if self.seen.misses > self.cfg.perception.retries {
                    self.seen.misses = 0;
                    Err(FailureCause::PerceptionLost { reason })
                } else {
                    self.rig.lanes[0].push(Segment::Wait {
                        duration: Duration::from_secs_f64(self.cfg.perception.retry_wait),
                    });
                    Ok(None)
                }
            }
        }
    }

    /// When the last move or jaw motion of either arm ended.
    pub(super) fn at_rest_since(&self) -> Option<Duration> {
        self.rig
            .lanes
            .iter()
            .filter_map(|l| l.at_rest_since())
            .max()
    }

    /// Queues a wait on lane `lane` until the camera can deliver a frame exposed after the arms
    /// came to rest (their last motion's end plus the oldest frame age seen), and says whether
    /// it did: `false` when the newest frame may already be one, or after
    /// [`MAX_STALE_WAITS`] waits in a row (a camera whose frames stop coming is then the
    /// perception's miss, not a wait forever).
    pub(super) fn wait_for_fresh_frame(&mut self, lane: usize) -> bool {
        let Some(rest) = self.at_rest_since() else {
            return false;
        };
        let ready = rest + self.seen.frame_age;
        let now = self.rig.clock.now();
        if ready <= now {
            self.seen.stale_waits = 0;
            return false;
        }
        if self.seen.stale_waits >= MAX_STALE_WAITS {
            return false;
        }
        self.seen.stale_waits += 1;
        self.rig.lanes[lane].push(Segment::Wait {
            duration: ready - now,
        });
        true
    }

    /// [`Self::perceive`] where losing sight of the needle is expected and the caller has
    /// something else to go on (the belief mid-pull, the jaw's reading after a hand-off): a lost
    /// estimate is [`Sight::Hidden`] instead of an error.
    pub(super) fn perceive_maybe_hidden(&mut self) -> Result<Sight, FailureCause> {
        match self.perceive() {
            Ok(Some(e)) => Ok(Sight::Seen(e)),
            Ok(None) => Ok(Sight::Retry),
            Err(FailureCause::PerceptionLost { reason }) => Ok(Sight::Hidden(reason)),
            Err(e) => Err(e),
        }
    }
}

/// Why [`SutureTask::perceive_once`] refused a frame: it was exposed before the arms came to
/// rest.
pub(super) const STALE_FRAME: &str = "frame exposed before the arms came to rest";

/// The oldest frame age the machine waits out after a motion: a frame older than this is not a
/// live camera's at its usual latency (a test double's, or a camera that stalled) and is used as
/// it comes.
const MAX_FRAME_AGE: Duration = Duration::from_millis(250);

/// Waits in a row for a fresh frame before a stale one counts as a miss.
const MAX_STALE_WAITS: u32 = 3;

/// Largest distance between corresponding points (`N_S`, mid-arc, `N_T`) of two needle poses, m.
pub(super) fn needle_distance(
    needle: &mts_hal::SutureNeedle,
    a: &Isometry3<f64>,
    b: &Isometry3<f64>,
) -> f64 {
    [0.0, 0.5 * needle.arc_angle, needle.arc_angle]
        .iter()
        .map(|&s| {
            let p = needle.point_at(s);
            (a * p - b * p).norm()
        })
        .fold(0.0, f64::max)
}

pub(super) fn finite(e: &NeedleEstimate) -> bool {
    [&e.needle_in_world, &e.tip_in_world, &e.suture_end_in_world]
        .iter()
        .all(|p| {
            p.translation.vector.iter().all(|v| v.is_finite())
                && p.rotation.coords.iter().all(|v| v.is_finite())
        })
}
