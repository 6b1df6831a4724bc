//! The needle in tissue: a quasi-static channel model, and the per-throw records.
//!
//! As the needle's tip advances through tissue it cuts a **channel**: a polyline of points fixed
//! in the tissue's material (points of the undeformed phantom, world frame). The needle is rigid
//! and held by a jaw, so it goes where the arm drives it; the tissue around it deflects:
//!
//! - each channel point the needle occupies is tied to the nearest point of the needle's arc by a
//!   lateral spring (a Winkler foundation, `k` per unit length: skin or foam);
//! - each side of the wound moves as a body by a deflection `D` (a translation, one per side)
//!   against a bulk stiffness `K`: `D = Σ kΔs (n_i − m_i) / (K + Σ kΔs)`, so the deflection grows
//!   with the engaged length (insertion depth) and with the mismatch between the needle and its
//!   channel (motion not tangent to the needle's arc);
//! - where the lateral load per unit length exceeds the yield load, the needle cuts sideways: the
//!   channel point moves towards the needle (plastic); cutting the skin sideways by more than
//!   [`InsertionConfig::skin_tear_length`] tears it;
//! - the tip cuts new channel where it is in the *deflected* tissue (material point = tip − D), so
//!   after the tissue relaxes the channel, and the exit point, lie where the tissue was, not where
//!   the needle was driven: steering against the needle's curvature is only partly effective and a
//!   pose error at entry carries through to the exit (magnified by the arc's lever).
//!
//! Forces on the needle are the spring forces (bounded by the yield) plus an axial drag per
//! engaged length; they load the grasp: above the jaw's holding force the needle is pulled out of
//! the jaw, above its holding torque it rotates in the jaw (slips).

use super::tissue::{Side, WoundCoords};
use nalgebra::Point3;
use serde::{Deserialize, Serialize};

/// Tissue–needle interaction parameters (order-of-magnitude values for silicone skin over foam).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct InsertionConfig {
    /// Lateral foundation stiffness of the foam per unit needle length, N/m² (≈ 2E, E ≈ 50 kPa).
    pub foam_stiffness: f64,
    /// Lateral foundation stiffness of the skin per unit length, N/m².
    pub skin_stiffness: f64,
    /// Bulk stiffness of one side of the wound against rigid deflection, N/m.
    pub bulk_stiffness: f64,
    /// Lateral load per unit length above which the needle cuts sideways through foam, N/m.
    pub foam_yield: f64,
    /// The same for skin, N/m.
    pub skin_yield: f64,
    /// Sideways cut of the skin that counts as a tear, m.
    pub skin_tear_length: f64,
    /// Axial drag (friction and cutting) per engaged length, N/m.
    pub axial_drag: f64,
    /// Spacing of channel points, m.
    pub channel_spacing: f64,
    /// A channel point farther than this from the needle's arc is not occupied by it, m.
    pub capture_distance: f64,
    /// Time constant of the tissue's relaxation once the needle is out, s.
    pub relaxation_time: f64,
}

impl Default for InsertionConfig {
    fn default() -> Self {
        Self {
            foam_stiffness: 1.0e5,
            skin_stiffness: 4.0e5,
            bulk_stiffness: 800.0,
            foam_yield: 60.0,
            skin_yield: 300.0,
            skin_tear_length: 1.0e-3,
            axial_drag: 15.0,
            channel_spacing: 0.25e-3,
            capture_distance: 3.0e-3,
            relaxation_time: 0.3,
        }
    }
}

impl InsertionConfig {
    pub(crate) fn is_valid(&self) -> bool {
        let f = [
            self.foam_stiffness,
            self.skin_stiffness,
            self.bulk_stiffness,
            self.foam_yield,
            self.skin_yield,
            self.skin_tear_length,
            self.axial_drag,
            self.channel_spacing,
            self.capture_distance,
            self.relaxation_time,
        ];
        f.iter().all(|v| v.is_finite() && *v > 0.0)
    }
}

/// What a throw must achieve (Figure 3.1).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThrowCriteria {
    /// Smallest depth below the skin surface the needle path must reach, m (case 2 otherwise).
    pub min_depth: f64,
    /// Smallest length of needle (arc length) that must protrude from the exit for the other arm
    /// to re-grasp it, m (case 4 otherwise). Default 6 mm: the SNAP needs ≥ 4.9 mm of arc beyond
    /// its groove for the 39 mm needle, plus the jaw's half width.
    pub min_protrusion: f64,
    /// Largest distance between the actual and target exit points, m, when a target is set.
    pub exit_tolerance: f64,
    /// Largest distance between the actual and target entry points, m, when a target is set.
    #[serde(default = "default_entry_tolerance")]
    pub entry_tolerance: f64,
}

fn default_entry_tolerance() -> f64 {
    2.0e-3
}

impl Default for ThrowCriteria {
    fn default() -> Self {
        Self {
            min_depth: 2.5e-3,
            min_protrusion: 6.0e-3,
            exit_tolerance: 2.0e-3,
            entry_tolerance: default_entry_tolerance(),
        }
    }
}

/// The intended entry/exit of a throw (world frame), to judge its entry and exit errors by.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct ThrowTarget {
    /// Planned entry point on the skin, m.
    pub entry: Point3<f64>,
    /// Planned exit point on the skin, m.
    pub exit: Point3<f64>,
    /// Planned suture depth, m.
    pub depth: f64,
}

/// A point where the needle's tip crossed the skin surface (material point, world frame).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SurfacePoint {
    /// The point, m.
    pub point: Point3<f64>,
    /// Its position relative to the wound.
    pub wound: WoundCoords,
    /// When, s.
    pub time: f64,
}

/// The thread at a completed throw (see [`super::thread`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize, Default)]
pub struct ThreadAtThrow {
    /// Largest length of thread pulled out of this throw's exit, m.
    pub pulled_through: f64,
    /// Slack left in the loop this throw closes (the tail before the stopper for the first
    /// throw, the loop over the wound from the previous throw otherwise), m.
    pub slack: f64,
    /// Tension in that loop at the end of the throw, N.
    pub tension: f64,
    /// Largest tension in that loop during the throw, N.
    pub max_tension: f64,
    /// Thread the stitch uses: this throw's channel plus the loop from the previous throw, m.
    pub consumed: f64,
    /// The report's helical-loop estimate for this throw (radius = needle radius, pitch =
    /// distance from the previous entry), m; `None` for the first throw.
    pub helical_estimate: Option<f64>,
}

/// Why a throw failed (Figure 3.1 and the events of the world).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ThrowFailure {
    /// The needle exited on the side it entered: it did not connect the tissue sides (case 1).
    NotConnecting,
    /// The path did not reach the required depth (case 2).
    TooShallow {
        /// Reached depth, m.
        depth: f64,
        /// Required depth, m.
        required: f64,
    },
    /// Too little needle protruded from the exit to re-grasp it (case 4).
    InsufficientProtrusion {
        /// Largest protrusion, m of arc.
        protrusion: f64,
        /// Required, m.
        required: f64,
    },
    /// The needle never exited the tissue (case 5).
    NoExit,
    /// The needle left the phantom through its bottom or sides.
    ExitedPhantom,
    /// The entry is too far from the target.
    EntryOffTarget {
        /// Distance from the target entry, m.
        error: f64,
        /// Allowed, m.
        tolerance: f64,
    },
    /// The exit is too far from the target.
    OffTarget {
        /// Distance from the target exit, m.
        error: f64,
        /// Allowed, m.
        tolerance: f64,
    },
    /// The needle tore the skin (sideways cut beyond the tear length).
    TissueTorn,
    /// The thread failed the stitch: left too loose, or pulled too tight
    /// ([`super::thread::ThreadFault`]).
    Thread(super::thread::ThreadFault),
}

/// A throw's outcome as judged by [`ThrowRecord::outcome`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub enum ThrowOutcome {
    /// Still going (the needle has not been pulled through and the throw was not ended).
    InProgress,
    /// Entered on one side, exited on the other, deep enough, re-graspable, on target.
    Succeeded,
    /// Failed, with the first reason found.
    Failed(ThrowFailure),
}

/// Largest distance between a throw's entry and exit points that counts as the tip leaving
/// through its own entry hole, m: a needle withdrawn along its channel comes out where it went
/// in (the skin's deflection moves the hole by tenths of a millimetre), while a bite that
/// surfaces on the side it entered (case 1 of the report) comes out millimetres away.
pub const WITHDRAWN_DISTANCE: f64 = 1.5e-3;

/// Everything recorded about one throw.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ThrowRecord {
    /// 0-based throw number.
    pub index: usize,
    /// When the tip first entered the tissue, s.
    pub started_at: f64,
    /// When the throw ended (needle pulled through, next throw started or ended by the caller).
    pub ended_at: Option<f64>,
    /// Entry point.
    pub entry: Option<SurfacePoint>,
    /// Side of the wound entered.
    pub entry_side: Option<Side>,
    /// Exit point (the last one, if the tip exited several times).
    pub exit: Option<SurfacePoint>,
    /// Side of the wound exited.
    pub exit_side: Option<Side>,
    /// Whether the tip passed from one side's tissue to the other's (through the wound's walls,
    /// or beneath the cleft).
    pub crossed_wound: bool,
    /// Whether the tip left the phantom through its bottom or sides.
    pub exited_phantom: bool,
    /// Times the tip re-entered the skin after exiting within this throw.
    pub reentries: u32,
    /// Times the insertion was withdrawn (the tip back out of its entry hole, the needle out of
    /// the tissue, the wound not crossed) before the entry this record judges.
    #[serde(default)]
    pub withdrawals: u32,
    /// Deepest point of the channel below the skin surface, m.
    pub max_depth: f64,
    /// Lateral distance between entry and exit across the wound, m.
    pub bite_width: Option<f64>,
    /// Largest arc length of needle protruding from the exit, m.
    pub max_protrusion: f64,
    /// Whether the needle was pulled completely through.
    pub needle_through: bool,
    /// Largest tissue deflection, m.
    pub max_deflection: f64,
    /// Largest lateral tissue force on the needle, N.
    pub max_tissue_force: f64,
    /// Sideways cut through tissue (plastic channel displacement summed over points × spacing),
    /// m²: a measure of tissue damage.
    pub lateral_cut_area: f64,
    /// Whether the skin was torn.
    pub torn: bool,
    /// The channel (material points, world frame), from entry to exit.
    pub channel: Vec<Point3<f64>>,
    /// The planned entry/exit, if the caller set one.
    pub target: Option<ThrowTarget>,
    /// The thread once the needle is through.
    pub thread: Option<ThreadAtThrow>,
    /// What the thread did to this throw, if it failed it (set by the world).
    #[serde(default)]
    pub thread_fault: Option<super::thread::ThreadFault>,
}

impl ThrowRecord {
    /// Whether the tip left the tissue through its own entry hole (within
    /// [`WITHDRAWN_DISTANCE`]) on the side it entered, the wound not crossed.
    pub(crate) fn is_withdrawal(&self) -> bool {
        let (Some(entry), Some(exit)) = (self.entry, self.exit) else {
            return false;
        };
        self.entry_side == self.exit_side
            && !self.crossed_wound
            && (exit.point - entry.point).norm() < WITHDRAWN_DISTANCE
    }

    /// Forgets the withdrawn insertion's bite (entry, exit, channel, depth, protrusion) and
    /// keeps its damage (tear, cut area, largest force and deflection) for the next entry.
    pub(crate) fn withdraw(&mut self) {
        let fresh = Self::new(self.index, self.started_at, self.target);
        *self = Self {
            withdrawals: self.withdrawals + 1,
            torn: self.torn,
            lateral_cut_area: self.lateral_cut_area,
            max_tissue_force: self.max_tissue_force,
            max_deflection: self.max_deflection,
            exited_phantom: self.exited_phantom,
            ..fresh
        };
    }

    pub(crate) fn new(index: usize, t: f64, target: Option<ThrowTarget>) -> Self {
        Self {
            index,
            started_at: t,
            ended_at: None,
            entry: None,
            entry_side: None,
            exit: None,
            exit_side: None,
            crossed_wound: false,
            exited_phantom: false,
            reentries: 0,
            withdrawals: 0,
            max_depth: 0.0,
            bite_width: None,
            max_protrusion: 0.0,
            needle_through: false,
            max_deflection: 0.0,
            max_tissue_force: 0.0,
            lateral_cut_area: 0.0,
            torn: false,
            channel: Vec::new(),
            target,
            thread: None,
            thread_fault: None,
        }
    }

    /// Distance of the exit from the target exit, m (when both exist).
    pub fn exit_error(&self) -> Option<f64> {
        Some((self.exit?.point - self.target?.exit).norm())
    }

    /// Distance of the entry from the target entry, m (when both exist).
    pub fn entry_error(&self) -> Option<f64> {
        Some((self.entry?.point - self.target?.entry).norm())
    }

    /// The throw's outcome under `criteria`. A throw whose needle is not through and which has
    /// not ended is [`ThrowOutcome::InProgress`] unless it has already failed irrecoverably (torn,
    /// left the phantom, exited on the wrong side).
    pub fn outcome(&self, criteria: &ThrowCriteria) -> ThrowOutcome {
        use ThrowFailure as F;
        if self.torn {
            return ThrowOutcome::Failed(F::TissueTorn);
        }
        if self.exited_phantom {
            return ThrowOutcome::Failed(F::ExitedPhantom);
        }
        if let (Some(a), Some(b)) = (self.entry_side, self.exit_side) {
            if a == b && !self.crossed_wound {
                return ThrowOutcome::Failed(F::NotConnecting);
            }
        }
        let done = self.needle_through || self.ended_at.is_some();
        if !done {
            return ThrowOutcome::InProgress;
        }
        if self.exit.is_none() {
            return ThrowOutcome::Failed(F::NoExit);
        }
        if self.entry_side == self.exit_side {
            return ThrowOutcome::Failed(F::NotConnecting);
        }
        let required = self
            .target
            .map(|t| 0.6 * t.depth)
            .unwrap_or(0.0)
            .max(criteria.min_depth);
        if self.max_depth < required {
            return ThrowOutcome::Failed(F::TooShallow {
                depth: self.max_depth,
                required,
            });
        }
        if self.max_protrusion < criteria.min_protrusion {
            return ThrowOutcome::Failed(F::InsufficientProtrusion {
                protrusion: self.max_protrusion,
                required: criteria.min_protrusion,
            });
        }
        if let Some(e) = self.entry_error() {
            if e > criteria.entry_tolerance {
                return ThrowOutcome::Failed(F::EntryOffTarget {
                    error: e,
                    tolerance: criteria.entry_tolerance,
                });
            }
        }
        if let Some(e) = self.exit_error() {
            if e > criteria.exit_tolerance {
                return ThrowOutcome::Failed(F::OffTarget {
                    error: e,
                    tolerance: criteria.exit_tolerance,
                });
            }
        }
        if let Some(f) = self.thread_fault {
            return ThrowOutcome::Failed(F::Thread(f));
        }
        ThrowOutcome::Succeeded
    }
}

/// A channel point with its bookkeeping.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ChannelPoint {
    /// Material point (undeformed tissue, world frame).
    pub(crate) m: Point3<f64>,
    /// Where it was cut.
    pub(crate) origin: Point3<f64>,
    pub(crate) side: Side,
    pub(crate) skin: bool,
    /// Cumulative channel length from the entry up to this point, m.
    pub(crate) cum: f64,
    /// Whether the needle occupies it (set each step).
    pub(crate) occupied: bool,
    /// Nearest arc parameter on the needle (set each step).
    pub(crate) phi: f64,
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::world::tissue::WoundCoords;

    fn sp(y: f64) -> SurfacePoint {
        SurfacePoint {
            point: Point3::new(0.0, y, 0.0),
            wound: WoundCoords {
                along: 0.01,
                lateral: y,
                interior: true,
            },
            time: 0.0,
        }
    }

    #[test]
    fn outcomes_follow_figure_3_1() {
        let c = ThrowCriteria::default();
        let mut r = ThrowRecord::new(0, 0.0, None);
        r.entry = Some(sp(0.005));
        r.entry_side = Some(Side::Left);
        r.max_depth = 0.004;
        assert_eq!(r.outcome(&c), ThrowOutcome::InProgress);
        r.ended_at = Some(1.0);
        assert_eq!(r.outcome(&c), ThrowOutcome::Failed(ThrowFailure::NoExit));
        r.exit = Some(sp(-0.005));
        r.exit_side = Some(Side::Right);
        r.crossed_wound = true;
        r.max_protrusion = 0.003;
        assert!(matches!(
            r.outcome(&c),
            ThrowOutcome::Failed(ThrowFailure::InsufficientProtrusion { .. })
        ));
        r.max_protrusion = 0.010;
        assert_eq!(r.outcome(&c), ThrowOutcome::Succeeded);
        r.target = Some(ThrowTarget {
            entry: Point3::new(0.0, 0.005, 0.0),
            exit: Point3::new(0.0, -0.009, 0.0),
            depth: 0.004,
        });
        assert!(matches!(
            r.outcome(&c),
            ThrowOutcome::Failed(ThrowFailure::OffTarget { .. })
        ));
        r.target = None;
        r.max_depth = 0.001;
        assert!(matches!(
            r.outcome(&c),
            ThrowOutcome::Failed(ThrowFailure::TooShallow { .. })
        ));
        r.exit_side = Some(Side::Left);
        r.crossed_wound = false;
        assert_eq!(
            r.outcome(&c),
            ThrowOutcome::Failed(ThrowFailure::NotConnecting)
        );
    }
}
