//! The suture thread: a fixed length of thread from a stopper at its tail to the needle's suture
//! end `N_S`, threaded through the channels of the completed throws.
//!
//! The thread is inextensible inside the channels (it lies taut along them) and is split outside
//! the tissue into **loose segments**: the tail (from the stopper to the first entry; it can be
//! pulled in until the stopper reaches the entry), one loop over the wound between consecutive
//! throws (exit of throw *k* to entry of throw *k+1*), and the free segment from the last exit to
//! `N_S`. A segment of thread length `ℓ` spanning a straight distance `g` has slack `ℓ − g` when
//! `ℓ ≥ g`, and tension `EA (g − ℓ)/ℓ` otherwise (an elastic thread of axial stiffness `EA`).
//! Pulling the needle lengthens the last span; thread slides from a segment into the next one
//! through a channel when their tension difference exceeds the channel friction, so the most
//! recent loop tightens first and tension reaches older loops only when the newer ones are taut.
//! The loose thread is conserved: what a channel takes as the needle draws the thread into it
//! comes out of the segment at its entry, and a free segment pushed at the needle's exit starts
//! empty and draws its thread out of the exit through the channel; no segment is given thread
//! that is not there, so the tension stays a continuous function of the motion (the strain of
//! each segment against its rest length) and only a real overload (the tail run out and the
//! needle pulled on) takes it to the break tension.
//!
//! The report's estimate (section 6.1) for comparison: the thread used by one throw is a turn of a
//! helix of radius `r` (the needle's) and pitch `w` (the suture pitch),
//! [`helical_loop_length`] `= √((2πr)² + w²)`.
//!
//! What the thread decides ([`ThreadFault`]): a throw whose loop is left with more than
//! [`ThreadConfig::max_slack`] when the throw ends does not appose the wound (left too loose); a
//! loop pulled above [`ThreadConfig::pucker_tension`] puckers the wound, above
//! [`ThreadConfig::cut_through_tension`] it cuts through the tissue, and the thread breaks above
//! [`ThreadConfig::break_tension`] (pulled too tight — what pulling on a thread whose tail has
//! run out comes to: the stopper at the first entry holds the thread and the next pull stretches
//! it). The first throw's loop is the tail, anchored by the stopper at the thread's end: it is
//! not judged loose (the tail is the reserve later throws draw on).

use serde::{Deserialize, Serialize};

/// Length of one turn of a helix of radius `radius` and pitch `pitch` (m): the report's
/// conservative estimate of the thread a throw uses.
pub fn helical_loop_length(radius: f64, pitch: f64) -> f64 {
    ((std::f64::consts::TAU * radius).powi(2) + pitch * pitch).sqrt()
}

/// Thread parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThreadConfig {
    /// Total thread length from the stopper to the needle, m: the main job's 500 mm for four
    /// throws (the report gives none; what the state machine's helical-loop estimate needs, ≈
    /// 104 mm a throw plus the tail, and what it is told it has: `mts_fsm::ThreadConfig`).
    pub length: f64,
    /// Axial stiffness `EA`, N (3-0 nylon, d ≈ 0.25 mm, E ≈ 2 GPa: ≈ 100 N).
    pub axial_stiffness: f64,
    /// Tension difference needed to slide the thread through one channel, N.
    pub channel_friction: f64,
    /// Tension above which a loop counts as taut, N.
    pub taut_tension: f64,
    /// Tension at which the thread breaks, N.
    pub break_tension: f64,
    /// Tension at which a loop cuts through the tissue (the suture tears out), N.
    pub cut_through_tension: f64,
    /// Tension above which a loop puckers the wound (draws its edges over each other), N.
    #[serde(default = "default_pucker_tension")]
    pub pucker_tension: f64,
    /// Largest slack a throw's loop may keep when the throw ends (more: the stitch does not hold
    /// the wound edges together), m.
    #[serde(default = "default_max_slack")]
    pub max_slack: f64,
}

fn default_pucker_tension() -> f64 {
    4.0
}

fn default_max_slack() -> f64 {
    2.0e-3
}

/// What the thread did to a throw, when it failed it.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ThreadFault {
    /// The loop kept this much slack when the throw ended, m: the stitch is loose.
    Loose {
        /// Slack, m.
        slack: f64,
    },
    /// The loop was pulled to this tension, N, above the pucker tension.
    Puckered {
        /// Tension, N.
        tension: f64,
    },
    /// The loop cut through the tissue.
    CutThrough {
        /// Tension, N.
        tension: f64,
    },
    /// The thread broke during the throw.
    Broke {
        /// Tension, N.
        tension: f64,
    },
}

impl Default for ThreadConfig {
    fn default() -> Self {
        Self {
            length: 0.50,
            axial_stiffness: 100.0,
            channel_friction: 0.05,
            taut_tension: 0.1,
            break_tension: 20.0,
            cut_through_tension: 6.0,
            pucker_tension: default_pucker_tension(),
            max_slack: default_max_slack(),
        }
    }
}

impl ThreadConfig {
    pub(crate) fn is_valid(&self) -> bool {
        let f = [
            self.length,
            self.axial_stiffness,
            self.channel_friction,
            self.taut_tension,
            self.break_tension,
            self.cut_through_tension,
            self.pucker_tension,
            self.max_slack,
        ];
        f.iter().all(|v| v.is_finite() && *v >= 0.0)
            && self.length > 0.0
            && self.axial_stiffness > 0.0
    }
}

/// Rest length below which a segment's strain is taken against this length (m): a segment left
/// with less thread than this has been overdrawn by its channel (see [`Segment::tension`]).
pub(crate) const MIN_REST_LENGTH: f64 = 1e-6;

/// One loose segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Segment {
    /// Thread length in the segment, m.
    pub(crate) length: f64,
    /// Straight distance the segment spans, m (0 for the tail).
    pub(crate) span: f64,
    /// Whether this is the tail (bounded by the stopper).
    pub(crate) tail: bool,
}

impl Segment {
    /// Tension, N: the strain of the segment's thread against its rest length `length`, times
    /// `EA`; 0 while slack. Below [`MIN_REST_LENGTH`] (a segment the channels overdrew) the strain
    /// is taken against that length: linear, finite and still growing with the overdraw. The tail
    /// hangs loose from the stopper (0) until it is overdrawn: the stopper pulled into the entry.
    pub(crate) fn tension(&self, ea: f64) -> f64 {
        let taut = if self.tail {
            self.length < 0.0
        } else {
            self.length < self.span
        };
        if taut {
            ea * (self.span - self.length) / self.length.max(MIN_REST_LENGTH)
        } else {
            0.0
        }
    }

    pub(crate) fn slack(&self) -> f64 {
        (self.length - self.span).max(0.0)
    }
}

/// The tension of the last segment for a given length (for the transfer solve).
fn tension_at(seg: &Segment, length: f64, ea: f64) -> f64 {
    Segment { length, ..*seg }.tension(ea)
}

/// Redistributes thread between the loose segments. The loose thread is conserved:
/// `loose_total − Σ length` (what the channels gave back since the last step, negative when they
/// took thread) is credited to segment `feed`, the one whose downstream end is the entry of the
/// channel that took it (the active throw's; the last segment unless a free segment was pushed
/// past it this step). Then thread flows towards the needle through each channel while the
/// downstream tension exceeds the upstream one by more than the friction. Sweeps from the needle
/// backwards until no channel passes thread any more (quasi-static: the thread is in equilibrium
/// at every step; one sweep per step would move thread one channel per step, so that with many
/// throws the needle's pull would stretch the thread before the tail's thread reached it).
/// Returns the last segment's tension.
///
/// No segment is ever given thread that is not there: a segment the channels overdrew (a length
/// below its span, down to zero or below) draws thread through its channel like any taut one,
/// and its tension is the strain against its rest length (linear below 1 µm, finite). Crediting
/// the channel's thread to the segment at the needle instead (a free segment just pushed, of
/// length 0) and flooring that segment at 1 µm made up thread that the final balance took back:
/// a 0.5 mm span on a 1 µm segment read 50 kN while the loop upstream had 16 mm of slack.
pub(crate) fn relax(
    segments: &mut [Segment],
    loose_total: f64,
    feed: usize,
    cfg: &ThreadConfig,
) -> f64 {
    let n = segments.len();
    if n == 0 {
        return 0.0;
    }
    let ea = cfg.axial_stiffness;
    let feed = feed.min(n - 1);
    let balance = |segments: &mut [Segment]| {
        let others: f64 = segments
            .iter()
            .enumerate()
            .filter(|(i, _)| *i != feed)
            .map(|(_, s)| s.length)
            .sum();
        segments[feed].length = loose_total - others;
    };
    balance(segments);
    // each sweep carries thread one channel further; a few more than channels settle it
    for _ in 0..4 * n {
        if !sweep(segments, cfg) {
            break;
        }
    }
    // the transfers conserve thread up to rounding: settle the rounding on the feed so that the
    // loose thread sums to `loose_total` exactly
    balance(segments);
    segments[n - 1].tension(ea)
}

/// One sweep of [`relax`] from the needle backwards; whether any thread moved.
fn sweep(segments: &mut [Segment], cfg: &ThreadConfig) -> bool {
    let n = segments.len();
    let ea = cfg.axial_stiffness;
    let mut moved = false;
    for i in (0..n - 1).rev() {
        let up = segments[i];
        let down = segments[i + 1];
        let t_down = down.tension(ea);
        if t_down - up.tension(ea) <= cfg.channel_friction {
            continue;
        }
        // give Δ ∈ [0, max] from up to down so that T_down − T_up = friction
        let max = if up.tail {
            up.length
        } else {
            up.length - MIN_REST_LENGTH
        }
        .max(0.0);
        let f = |d: f64| {
            tension_at(&down, down.length + d, ea)
                - tension_at(&up, up.length - d, ea)
                - cfg.channel_friction
        };
        let d = if f(max) > 0.0 {
            max
        } else {
            let (mut lo, mut hi) = (0.0, max);
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                if f(mid) > 0.0 {
                    lo = mid;
                } else {
                    hi = mid;
                }
            }
            0.5 * (lo + hi)
        };
        segments[i].length -= d;
        segments[i + 1].length += d;
        moved |= d > 1e-7;
    }
    moved
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn helix_by_hand() {
        // r = 16.55 mm, w = 3 mm: sqrt(104.0² + 3²) = 104.04 mm
        let l = helical_loop_length(0.01655, 0.003);
        assert!((l - 0.104033).abs() < 1e-5, "{l}");
    }

    /// Thread from the tail reaches the needle through many channels within each step: the
    /// needle pulled 40 mm at 30 mm/s (0.3 mm per 10 ms step) past six taut loops draws on the
    /// tail without stretching the free segment (one sweep per step moved thread one channel per
    /// step, and the deficit of the steps in between stretched the thread by several newtons).
    #[test]
    fn the_tails_thread_reaches_the_needle_through_many_channels() {
        let cfg = ThreadConfig::default();
        // tail, six taut loops (22 mm spans), the free segment
        let mut segs = vec![seg(0.3, 0.0, true)];
        segs.extend((0..6).map(|_| seg(0.022, 0.022, false)));
        segs.push(seg(0.0, 0.0, false));
        let loose: f64 = segs.iter().map(|s| s.length).sum();
        relax(&mut segs, loose, 7, &cfg);
        let mut worst: f64 = 0.0;
        for k in 1..=134 {
            segs[7].span = 0.0003 * k as f64;
            worst = worst.max(relax(&mut segs, loose, 7, &cfg));
        }
        assert!(
            worst < 1.0,
            "tension {worst} N: the tail's thread did not get through"
        );
        assert!(segs[0].length < 0.3 - 0.039, "tail {}", segs[0].length);
        let total: f64 = segs.iter().map(|s| s.length).sum();
        assert!((total - loose).abs() < 1e-9);
    }

    #[test]
    fn newest_loop_tightens_first_then_tension_reaches_older() {
        let cfg = ThreadConfig::default();
        let mut segs = vec![
            Segment {
                length: 0.0,
                span: 0.0,
                tail: true,
            },
            Segment {
                length: 0.030,
                span: 0.010,
                tail: false,
            }, // loop 1, 20 mm slack
            Segment {
                length: 0.020,
                span: 0.010,
                tail: false,
            }, // loop 2, 10 mm slack
            Segment {
                length: 0.0,
                span: 0.050,
                tail: false,
            }, // free: needle 50 mm away
        ];
        // loose thread total: 50 mm of loops + 60 mm free
        let t = relax(&mut segs, 0.110, 3, &cfg);
        assert!(t < cfg.taut_tension);
        // pull 22 mm further: free span 72 mm, only 60 mm free thread: loop 2 gives its 10 mm of
        // slack, loop 1 the remaining 2 mm
        segs[3].span = 0.072;
        for _ in 0..5 {
            relax(&mut segs, 0.110, 3, &cfg);
        }
        assert!(segs[2].slack() < 1e-3, "loop 2 taut first: {:?}", segs[2]);
        assert!(segs[1].slack() > 0.010, "loop 1 still loose: {:?}", segs[1]);
        // conservation
        let total: f64 = segs.iter().map(|s| s.length).sum();
        assert!((total - 0.110).abs() < 1e-9);
    }

    fn seg(length: f64, span: f64, tail: bool) -> Segment {
        Segment { length, span, tail }
    }

    /// Seed 10108's throw 1 at the step its needle came through (t = 96.80 s): the tail 414 mm,
    /// the loop over the wound 37.1 mm of thread over a 20.6 mm span (16.5 mm slack), the free
    /// segment just pushed, empty, its suture end already 0.5 mm past the exit, and the channel's
    /// last 0.54 mm counted in at once. The thread the channel took comes out of the loop at its
    /// entry, the free segment's 0.5 mm out of the exit through the channel against friction:
    /// the needle reads the channel friction. (Flooring the free segment at 1 µm made up thread
    /// that the final balance took back, and it read 50 131 N; seeds 10143 and 10148 read 1 568
    /// and 155 N the same way.) Whichever segment is credited with the channel's intake, nothing
    /// but the friction is read, and the thread is conserved.
    #[test]
    fn a_free_segment_pushed_past_its_exit_reads_the_friction() {
        let cfg = ThreadConfig::default();
        let before = [
            seg(0.41427, 0.0, true),
            seg(0.03708, 0.02056, false),
            seg(0.0, 0.00050, false),
        ];
        let had: f64 = before.iter().map(|s| s.length).sum();
        let loose = had - 0.00054;
        for feed in [1, 2] {
            let mut segs = before;
            let t = relax(&mut segs, loose, feed, &cfg);
            assert!(
                t <= cfg.channel_friction + 1e-9 && t < cfg.taut_tension,
                "feed {feed}: tension {t} N at the needle"
            );
            for s in &segs {
                assert!(
                    s.tension(cfg.axial_stiffness) < cfg.taut_tension,
                    "{segs:?}"
                );
            }
            // the free segment holds the 0.5 mm out of the exit, nearly unstrained
            assert!((segs[2].length - 0.0005).abs() < 1e-6, "{segs:?}");
            // the loop gave both the channel's 0.54 mm and the free segment's 0.5 mm
            assert!(
                (segs[1].length - (0.03708 - 0.00104)).abs() < 1e-6,
                "{segs:?}"
            );
            assert_eq!(segs[0].length, before[0].length, "the tail is not reached");
            let total: f64 = segs.iter().map(|s| s.length).sum();
            assert!((total - loose).abs() < 1e-12, "{total} vs {loose}");
        }
    }

    /// Thread is never made up: a channel taking more than the feed segment holds overdraws it,
    /// and the overdrawn segment draws its thread from upstream through its channel; the loose
    /// thread sums to what the channels left, step after step.
    #[test]
    fn relax_conserves_the_thread_when_a_channel_overdraws_its_feed() {
        let cfg = ThreadConfig::default();
        // tail, a loop with 1 mm of slack feeding the active channel
        let mut segs = vec![seg(0.2, 0.0, true), seg(0.021, 0.020, false)];
        let mut loose: f64 = segs.iter().map(|s| s.length).sum();
        let mut worst: f64 = 0.0;
        // the channel takes 0.25 mm a step, 3 mm at once at the 10th step
        for k in 0..40 {
            loose -= if k == 10 { 0.003 } else { 0.00025 };
            worst = worst.max(relax(&mut segs, loose, 1, &cfg));
            let total: f64 = segs.iter().map(|s| s.length).sum();
            assert!(
                (total - loose).abs() < 1e-12,
                "step {k}: {total} vs {loose}"
            );
            assert!(segs.iter().all(|s| s.length >= 0.0), "{segs:?}");
        }
        // the tail fed the loop at the friction, the 3 mm step included
        assert!(worst <= cfg.channel_friction + 1e-9, "tension {worst} N");
        // what the tail gave: all the channel took, less the loop's slack and its strain at
        // the friction
        let taken = 39.0 * 0.00025 + 0.003;
        let loop_at_friction = 0.020 / (1.0 + cfg.channel_friction / cfg.axial_stiffness);
        let tail = 0.2 - (taken - (0.021 - loop_at_friction));
        assert!(
            (segs[0].length - tail).abs() < 1e-9,
            "tail {} vs {tail}",
            segs[0].length
        );
    }

    /// A real overload still breaks the thread: with the tail run out (the stopper at the first
    /// entry) and a taut loop, pulling the needle on stretches the loop and the free segment
    /// together: the tension grows smoothly (≈ EA · 0.3 mm / 70 mm a step) through the break
    /// tension after ≈ 14 mm (20 % strain), instead of jumping.
    #[test]
    fn a_thread_run_out_and_pulled_on_stretches_smoothly_past_its_break_tension() {
        let cfg = ThreadConfig::default();
        let mut segs = vec![
            seg(0.0, 0.0, true),
            seg(0.020, 0.020, false),
            seg(0.050, 0.050, false),
        ];
        let loose: f64 = segs.iter().map(|s| s.length).sum();
        let mut prev = relax(&mut segs, loose, 2, &cfg);
        assert!(prev < cfg.taut_tension);
        let mut broke_at = None;
        for k in 1..=100 {
            segs[2].span = 0.050 + 0.0003 * k as f64;
            let t = relax(&mut segs, loose, 2, &cfg);
            assert!(t >= prev, "step {k}: {t} < {prev}");
            assert!(t - prev < 1.0, "step {k}: jumped from {prev} to {t} N");
            let total: f64 = segs.iter().map(|s| s.length).sum();
            assert!((total - loose).abs() < 1e-12);
            if t > cfg.break_tension {
                broke_at = Some(0.0003 * k as f64);
                break;
            }
            prev = t;
        }
        let pulled = broke_at.expect("the overloaded thread never reached its break tension");
        // 20 N over EA = 100 N: 20 % of the 70 mm of thread, less what the channel's friction
        // keeps in the loop
        assert!((0.012..0.016).contains(&pulled), "broke after {pulled} m");
        assert!(
            segs[1].tension(cfg.axial_stiffness) > cfg.pucker_tension,
            "{segs:?}"
        );
    }
}
