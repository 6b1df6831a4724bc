//! The world's own classification of a failed task, by what physically happened (the report's
//! Table 7.3 classes), independent of what the state machine believed.
//!
//! The first throw that did not physically complete decides the class:
//!
//! - **N.I.** (needle orientation or insertion): the throw's needle path failed Figure 3.1's
//!   criteria (did not connect the sides, too shallow, no exit, left the phantom, entry or exit
//!   off its intended bite,
//!   too little needle out to re-grasp), the skin tore before the tip came out, or the tip never
//!   entered the tissue although the right arm held the needle;
//! - **G.P.** (re-grasp and pull): the insertion came out right but the needle was not pulled
//!   through, the skin tore after the exit, or the thread failed the stitch: left too loose,
//!   pulled too tight (the wound puckered, the thread cut through the tissue or broke:
//!   [`super::thread::ThreadFault`]);
//! - **H.O.** (hand-off): the needle was pulled through but the right arm never took it back for
//!   the next throw (or it was taken back and dropped before the next insertion began).
//!
//! A throw is judged against its *intended* bite ([`intended_bites`]: laid out from the world's
//! wound and the surgeon's width and pitch, as the report's Table 7.3 judges them), never
//! against the state machine's plan.

use super::insertion::{ThrowFailure, ThrowOutcome, ThrowRecord, ThrowTarget};
use super::{EventKind, WorldEvent};
use nalgebra::{Isometry3, Point3, Vector3};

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
            ThrowOutcome::Failed(ThrowFailure::Thread(_)) => return Some((k, P::GraspPull)),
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

/// The suture the surgeon asked for, as the world lays it out to judge the throws by: the
/// report's layout (Section 3: throw `j`'s entry and exit are the first throw's moved along the
/// wound by `j · pitch`; Table 7.3 judges the throws against these intended bites), computed
/// from the world's own wound, independently of what the state machine planned.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct SutureIntent {
    /// Distance from entry to exit across the wound, m.
    pub width: f64,
    /// Distance between consecutive throws along the wound, m.
    pub pitch: f64,
    /// Suture depth below the skin, m.
    pub depth: f64,
    /// Number of throws.
    pub throws: usize,
}

/// The intended bite of each throw: `intent.throws` bites `intent.pitch` apart (arc length)
/// along the wound's centre line `line` (the phantom's surface frame, `z = 0`), centred on its
/// length, each with its two points `intent.width / 2` either side of the line, across it on the
/// skin, mapped to the world by `surface_in_world`. Which point is the entry is the throw's
/// choice: the world swaps the target's points when the needle enters on the other side
/// ([`super::World::lay_out_suture`]). Empty for a line of fewer than two points.
pub fn intended_bites(
    line: &[Point3<f64>],
    surface_in_world: &Isometry3<f64>,
    intent: &SutureIntent,
) -> Vec<ThrowTarget> {
    let mut cum = Vec::with_capacity(line.len());
    let mut s = 0.0;
    for (i, p) in line.iter().enumerate() {
        if i > 0 {
            s += (p - line[i - 1]).norm();
        }
        cum.push(s);
    }
    if line.len() < 2 || s <= 0.0 {
        return Vec::new();
    }
    let span = intent.throws.saturating_sub(1) as f64 * intent.pitch;
    let s0 = (0.5 * (s - span)).max(0.0);
    (0..intent.throws)
        .map(|j| {
            let at = (s0 + j as f64 * intent.pitch).min(s);
            let i = cum
                .iter()
                .rposition(|c| *c <= at)
                .unwrap_or(0)
                .min(line.len() - 2);
            let (a, b) = (line[i], line[i + 1]);
            let seg = (cum[i + 1] - cum[i]).max(1e-12);
            let c = a + (b - a) * ((at - cum[i]) / seg).clamp(0.0, 1.0);
            let t = Vector3::new(b.x - a.x, b.y - a.y, 0.0)
                .try_normalize(1e-12)
                .unwrap_or_else(Vector3::x);
            // positive lateral is the wound's left (`Vector3::z() × t`)
            let left = Vector3::z().cross(&t) * (0.5 * intent.width);
            ThrowTarget {
                entry: surface_in_world * (c + left),
                exit: surface_in_world * (c - left),
                depth: intent.depth,
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::insertion::SurfacePoint;
    use crate::world::tissue::{Side, WoundCoords};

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
    fn intended_bites_lie_pitch_apart_across_the_wound_centred_on_it() {
        // a 20 mm straight wound along x, the surface tilted and moved in the world
        let line = [Point3::new(-0.01, 0.0, 0.0), Point3::new(0.01, 0.0, 0.0)];
        let surface = Isometry3::new(Vector3::new(0.1, 0.0, 0.05), Vector3::new(0.3, 0.0, 0.0));
        let intent = SutureIntent {
            width: 0.02,
            pitch: 0.003,
            depth: 0.003,
            throws: 4,
        };
        let bites = intended_bites(&line, &surface, &intent);
        assert_eq!(bites.len(), 4);
        for (j, b) in bites.iter().enumerate() {
            let (e, x) = (surface.inverse() * b.entry, surface.inverse() * b.exit);
            let along = -0.0045 + 0.003 * j as f64;
            assert!((e - Point3::new(along, 0.01, 0.0)).norm() < 1e-12, "{e}");
            assert!((x - Point3::new(along, -0.01, 0.0)).norm() < 1e-12, "{x}");
            assert_eq!(b.depth, 0.003);
        }
        // along a bent line the bites turn with it and keep their arc-length spacing
        let bent = [
            Point3::new(0.0, 0.0, 0.0),
            Point3::new(0.01, 0.0, 0.0),
            Point3::new(0.01, 0.01, 0.0),
        ];
        let one = SutureIntent {
            throws: 1,
            ..intent
        };
        let b = intended_bites(&bent, &Isometry3::identity(), &one);
        // the middle of the 20 mm line is the corner, where it turns to +y: across is ∓x
        assert!(
            (b[0].entry - Point3::new(0.0, 0.0, 0.0)).norm() < 1e-12,
            "{}",
            b[0].entry
        );
        assert!(
            (b[0].exit - Point3::new(0.02, 0.0, 0.0)).norm() < 1e-12,
            "{}",
            b[0].exit
        );
        assert!(intended_bites(&line[..1], &surface, &intent).is_empty());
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
