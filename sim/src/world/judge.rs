//! The world's own classification of a failed task, by what physically happened (the report's
//! Table 7.3 classes), independent of what the state machine believed.
//!
//! The first throw that did not physically complete decides the class:
//!
//! - **N.I.** (needle orientation or insertion): the throw's needle path failed Figure 3.1's
//!   criteria (did not connect the sides, too shallow, no exit, left the phantom, off target,
//!   too little needle out to re-grasp), the skin tore before the tip came out, or the tip never
//!   entered the tissue although the right arm held the needle;
//! - **G.P.** (re-grasp and pull): the insertion came out right but the needle was not pulled
//!   through, the skin tore after the exit, or the thread cut through the tissue or broke;
//! - **H.O.** (hand-off): the needle was pulled through but the right arm never took it back for
//!   the next throw (or it was taken back and dropped before the next insertion began).

use super::insertion::{ThrowFailure, ThrowOutcome, ThrowRecord};
use super::{EventKind, WorldEvent};

/// The report's failure classes as the world sees them.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub enum PhysicalFailure {
    /// Needle orientation or insertion.
    NeedleInsertion,
    /// Re-grasp and pull after the insertion.
    GraspPull,
    /// Hand-off back to the first arm.
    HandOff,
}

impl PhysicalFailure {
    /// The report's label: `"N.I."`, `"G.P."`, `"H.O."`.
    pub fn label(&self) -> &'static str {
        match self {
            Self::NeedleInsertion => "N.I.",
            Self::GraspPull => "G.P.",
            Self::HandOff => "H.O.",
        }
    }
}

/// The first failed throw of a task of `planned` throws and its class, from the world's records,
/// their outcomes (same order) and events; `None` if every planned throw physically completed.
pub fn classify(
    planned: usize,
    throws: &[ThrowRecord],
    outcomes: &[ThrowOutcome],
    events: &[WorldEvent],
) -> Option<(usize, PhysicalFailure)> {
    use PhysicalFailure as P;
    let tear_after_exit = |k: usize, r: &ThrowRecord| {
        events.iter().any(|e| {
            matches!(e.kind, EventKind::TissueTorn { throw } if throw == k)
                && r.exit.is_some_and(|x| x.time <= e.time)
        })
    };
    // a broken thread belongs to the throw under way when it broke
    let during = |k: usize, t: f64| {
        throws.get(k).is_some_and(|r| r.started_at <= t)
            && throws.get(k + 1).is_none_or(|n| t < n.started_at)
    };
    let thread_failed = |k: usize| {
        events.iter().any(|e| match e.kind {
            EventKind::SutureCutThrough { throw } => throw == k,
            EventKind::ThreadBroke { .. } => during(k, e.time),
            _ => false,
        })
    };
    for k in 0..planned.max(1) {
        let Some(r) = throws.get(k) else {
            // the tip never entered for throw k: the needle never came back to the right arm
            // after throw k − 1's pull (H.O.), or it did and the insertion did not happen (N.I.)
            if k == 0 {
                return Some((0, P::NeedleInsertion));
            }
            let since = throws[k - 1].ended_at.unwrap_or(f64::INFINITY);
            let taken_back = events
                .iter()
                .any(|e| e.time >= since && matches!(e.kind, EventKind::Grasped { arm: 0, .. }));
            return Some(if taken_back {
                (k, P::NeedleInsertion)
            } else {
                (k - 1, P::HandOff)
            });
        };
        match outcomes.get(k).copied().unwrap_or(ThrowOutcome::InProgress) {
            ThrowOutcome::Failed(ThrowFailure::TissueTorn) => {
                let class = if tear_after_exit(k, r) {
                    P::GraspPull
                } else {
                    P::NeedleInsertion
                };
                return Some((k, class));
            }
            ThrowOutcome::Failed(_) => return Some((k, P::NeedleInsertion)),
            ThrowOutcome::InProgress if r.exit.is_none() => return Some((k, P::NeedleInsertion)),
            _ => {}
        }
        if !r.needle_through || thread_failed(k) {
            return Some((k, P::GraspPull));
        }
    }
    None
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::insertion::SurfacePoint;
    use crate::world::tissue::{Side, WoundCoords};
    use nalgebra::Point3;

    fn point(y: f64, time: f64) -> SurfacePoint {
        SurfacePoint {
            point: Point3::new(0.0, y, 0.0),
            wound: WoundCoords {
                along: 0.0,
                lateral: y,
                interior: true,
            },
            time,
        }
    }

    /// A throw that entered left at `t0`, exited right at `t0 + 10` and was pulled through.
    fn good(k: usize, t0: f64) -> ThrowRecord {
        let mut r = ThrowRecord::new(k, t0, None);
        r.entry = Some(point(0.005, t0));
        r.entry_side = Some(Side::Left);
        r.exit = Some(point(-0.005, t0 + 10.0));
        r.exit_side = Some(Side::Right);
        r.crossed_wound = true;
        r.max_depth = 0.004;
        r.max_protrusion = 0.01;
        r.needle_through = true;
        r.ended_at = Some(t0 + 20.0);
        r
    }

    fn ev(time: f64, kind: EventKind) -> WorldEvent {
        WorldEvent { time, kind }
    }

    fn judged(throws: &[ThrowRecord], events: &[WorldEvent]) -> Option<(usize, PhysicalFailure)> {
        let c = crate::world::ThrowCriteria::default();
        let outcomes: Vec<ThrowOutcome> = throws.iter().map(|r| r.outcome(&c)).collect();
        classify(4, throws, &outcomes, events)
    }

    #[test]
    fn four_good_throws_are_no_failure() {
        let throws: Vec<ThrowRecord> = (0..4).map(|k| good(k, 30.0 * k as f64)).collect();
        assert_eq!(judged(&throws, &[]), None);
    }

    #[test]
    fn each_class_by_what_happened() {
        use PhysicalFailure as P;
        let regrasp = ev(
            25.0,
            EventKind::Grasped {
                arm: 0,
                grasp_s: 0.3,
                seated: true,
            },
        );
        // exited on the side it entered: N.I.
        let mut bad = good(1, 30.0);
        bad.exit_side = Some(Side::Left);
        bad.crossed_wound = false;
        let throws = [good(0, 0.0), bad];
        assert_eq!(judged(&throws, &[regrasp]), Some((1, P::NeedleInsertion)));
        // came out right but never pulled through: G.P.
        let mut stuck = good(1, 30.0);
        stuck.needle_through = false;
        stuck.ended_at = Some(60.0);
        let throws = [good(0, 0.0), stuck];
        assert_eq!(judged(&throws, &[regrasp]), Some((1, P::GraspPull)));
        // a tear before the exit is the insertion's, after it the pull's
        let mut torn = good(1, 30.0);
        torn.torn = true;
        let early = [regrasp, ev(35.0, EventKind::TissueTorn { throw: 1 })];
        let late = [regrasp, ev(45.0, EventKind::TissueTorn { throw: 1 })];
        let throws = [good(0, 0.0), torn.clone()];
        assert_eq!(judged(&throws, &early), Some((1, P::NeedleInsertion)));
        assert_eq!(judged(&throws, &late), Some((1, P::GraspPull)));
        // pulled through, the right arm never took the needle back: H.O. of that throw
        assert_eq!(judged(&[good(0, 0.0)], &[]), Some((0, P::HandOff)));
        // taken back, but the next insertion never began: N.I. of the next throw
        assert_eq!(
            judged(&[good(0, 0.0)], &[regrasp]),
            Some((1, P::NeedleInsertion))
        );
        // the thread cut through the tissue during throw 0's pull: G.P.
        let cut = [ev(18.0, EventKind::SutureCutThrough { throw: 0 })];
        let throws: Vec<ThrowRecord> = (0..4).map(|k| good(k, 30.0 * k as f64)).collect();
        assert_eq!(judged(&throws, &cut), Some((0, P::GraspPull)));
        // the thread broke during throw 2 (started at 60 s): G.P. of throw 2, not of throw 0
        let broke = [ev(75.0, EventKind::ThreadBroke { tension: 25.0 })];
        assert_eq!(judged(&throws, &broke), Some((2, P::GraspPull)));
        // no throw at all: N.I.
        assert_eq!(judged(&[], &[]), Some((0, P::NeedleInsertion)));
    }
}
