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
//!
//! The report's estimate (section 6.1) for comparison: the thread used by one throw is a turn of a
//! helix of radius `r` (the needle's) and pitch `w` (the suture pitch),
//! [`helical_loop_length`] `= √((2πr)² + w²)`.

use serde::{Deserialize, Serialize};

/// Length of one turn of a helix of radius `radius` and pitch `pitch` (m): the report's
/// conservative estimate of the thread a throw uses.
pub fn helical_loop_length(radius: f64, pitch: f64) -> f64 {
    ((std::f64::consts::TAU * radius).powi(2) + pitch * pitch).sqrt()
}

/// Thread parameters.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThreadConfig {
    /// Total thread length from the stopper to the needle, m.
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
}

impl Default for ThreadConfig {
    fn default() -> Self {
        Self {
            length: 0.40,
            axial_stiffness: 100.0,
            channel_friction: 0.05,
            taut_tension: 0.1,
            break_tension: 20.0,
            cut_through_tension: 6.0,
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
        ];
        f.iter().all(|v| v.is_finite() && *v >= 0.0)
            && self.length > 0.0
            && self.axial_stiffness > 0.0
    }
}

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
    pub(crate) fn tension(&self, ea: f64) -> f64 {
        if self.tail || self.length >= self.span {
            0.0
        } else {
            ea * (self.span - self.length) / self.length.max(1e-6)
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

/// Redistributes thread between the loose segments: the last segment's length is whatever is
/// left of `loose_total`; thread flows towards the needle through each channel while the
/// downstream tension exceeds the upstream one by more than the friction. Sweeps from the needle
/// backwards until no channel passes thread any more (quasi-static: the thread is in equilibrium
/// at every step; one sweep per step would move thread one channel per step, so that with many
/// throws the needle's pull would stretch the thread before the tail's thread reached it).
/// Returns the last segment's tension.
pub(crate) fn relax(segments: &mut [Segment], loose_total: f64, cfg: &ThreadConfig) -> f64 {
    let n = segments.len();
    if n == 0 {
        return 0.0;
    }
    let ea = cfg.axial_stiffness;
    let others: f64 = segments[..n - 1].iter().map(|s| s.length).sum();
    segments[n - 1].length = (loose_total - others).max(1e-6);
    // each sweep carries thread one channel further; a few more than channels settle it
    for _ in 0..4 * n {
        if !sweep(segments, cfg) {
            break;
        }
    }
    // the last segment was topped up above only through transfers into it: recompute it from the
    // total so thread is conserved exactly
    let others: f64 = segments[..n - 1].iter().map(|s| s.length).sum();
    segments[n - 1].length = (loose_total - others).max(1e-6);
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
            (up.length - 1e-6).max(0.0)
        };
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
        let seg = |length: f64, span: f64, tail: bool| Segment { length, span, tail };
        // tail, six taut loops (22 mm spans), the free segment
        let mut segs = vec![seg(0.3, 0.0, true)];
        segs.extend((0..6).map(|_| seg(0.022, 0.022, false)));
        segs.push(seg(0.0, 0.0, false));
        let loose: f64 = segs.iter().map(|s| s.length).sum();
        relax(&mut segs, loose, &cfg);
        let mut worst: f64 = 0.0;
        for k in 1..=134 {
            segs[7].span = 0.0003 * k as f64;
            worst = worst.max(relax(&mut segs, loose, &cfg));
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
        let t = relax(&mut segs, 0.110, &cfg);
        assert!(t < cfg.taut_tension);
        // pull 22 mm further: free span 72 mm, only 60 mm free thread: loop 2 gives its 10 mm of
        // slack, loop 1 the remaining 2 mm
        segs[3].span = 0.072;
        for _ in 0..5 {
            relax(&mut segs, 0.110, &cfg);
        }
        assert!(segs[2].slack() < 1e-3, "loop 2 taut first: {:?}", segs[2]);
        assert!(segs[1].slack() > 0.010, "loop 1 still loose: {:?}", segs[1]);
        // conservation
        let total: f64 = segs.iter().map(|s| s.length).sum();
        assert!((total - 0.110).abs() < 1e-9);
    }
}
