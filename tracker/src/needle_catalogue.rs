//! Which needle is in the images, when the caller does not say: a small catalogue of common
//! suture needle sizes, and the cold start tried with each ([`choose_needle`]).
//!
//! The catalogue ([`common_needles`]) holds common taper-point body sizes by their usual
//! (Ethicon) names: chord-independent arc **length** and circle fraction as sold, the wire
//! diameter typical of the size. The tracker's model only needs the radius `length / arc angle`,
//! the arc angle and the wire. Sizes closer than the radius check's tolerance (15 %) are told
//! apart by the free-radius fit (see [`choose_needle`]).
//!
//! (The planner's `NeedleCatalogue` is a 1 mm grid of lengths for planning which needle to use,
//! 213 entries; trying each in a cold start would take tens of seconds, and the tracker does not
//! depend on the planner.)

use crate::{ConfigError, NeedleEstimate, TrackError, Tracker, TrackerConfig};
use mts_hal::{StereoCalibration, StereoFrame, SutureNeedle};
use thiserror::Error;

/// Why no needle was chosen.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ChooseNeedleError {
    /// No candidates were given.
    #[error("no candidate needles to try")]
    NoCandidates,
    /// The tracker refused a candidate (or the calibration, or the configuration).
    #[error("candidate {index}: {source}")]
    Config {
        /// The candidate's index.
        index: usize,
        /// What the tracker refused.
        source: ConfigError,
    },
    /// No candidate gave a pose: the first candidate's error.
    #[error("no candidate needle fits: {0}")]
    Track(TrackError),
}

/// A catalogue needle: its name and geometry.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CatalogueNeedle {
    /// The size's usual name (e.g. `"CT-1"`).
    pub name: &'static str,
    /// Its geometry (radius, wire diameter, arc angle; metres and radians).
    pub needle: SutureNeedle,
}

/// `(name, arc length mm, circle fraction, wire mm)`.
const COMMON: [(&str, f64, f64, f64); 9] = [
    ("RB-1", 17.0, 0.5, 0.5),
    ("SH", 26.0, 0.5, 0.65),
    ("CT-1", 36.0, 0.5, 0.9),
    ("CT", 40.0, 0.5, 1.0),
    ("PS-2", 19.0, 0.375, 0.5),
    ("PS-1", 24.0, 0.375, 0.6),
    ("FS", 26.0, 0.375, 0.65),
    ("report 39 mm 3/8", 39.0, 0.375, 0.9),
    ("UR-6", 27.0, 0.625, 0.7),
];

/// The catalogue: RB-1, SH, CT-1, CT (1/2 circle, 17–40 mm), PS-2, PS-1, FS and the report's
/// 39 mm needle (3/8 circle, 19–39 mm), UR-6 (5/8 circle, 27 mm): radii 5.4–16.6 mm.
pub fn common_needles() -> Vec<CatalogueNeedle> {
    COMMON
        .iter()
        .map(|&(name, length_mm, fraction, wire_mm)| CatalogueNeedle {
            name,
            needle: SutureNeedle::from_length(length_mm * 1e-3, fraction, wire_mm * 1e-3),
        })
        .collect()
}

/// The outcome of [`choose_needle`].
#[derive(Debug)]
pub struct NeedleChoice {
    /// Index of the chosen needle in the candidates.
    pub index: usize,
    /// The chosen needle.
    pub needle: SutureNeedle,
    /// Its estimate on the frame.
    pub estimate: NeedleEstimate,
    /// The tracker of the chosen needle, having seen the frame (its filter holds the
    /// estimate): go on tracking with it.
    pub tracker: Tracker,
    /// Every candidate's outcome on the frame: the pixels its arc explained, or its error.
    pub tried: Vec<Result<usize, TrackError>>,
}

/// Cold-starts `frame` with each of `candidates` and keeps the needle that explains the most
/// needle pixels (the refined arc's inliers in both images). Fits within 5 % of the most
/// pixels count as equal; among them the one with the least
/// `|free radius − r| / r + 0.1 · (unseen arc) / arc angle` wins: the free-radius fit tells
/// close sizes apart, and of needles that explain the pixels equally the one whose whole arc
/// is seen is preferred over a longer one taken as partly occluded.
///
/// Cost: one cold start per candidate (≈ 0.1 s each on a 1280 × 960 pair; BENCHMARKS.md).
///
/// # Errors
/// [`ChooseNeedleError::NoCandidates`], [`ChooseNeedleError::Config`];
/// [`ChooseNeedleError::Track`] with the first candidate's error when none gives a pose (every
/// candidate's error is not returned: see [`NeedleChoice::tried`] on success).
pub fn choose_needle(
    calibration: &StereoCalibration,
    frame: &StereoFrame,
    candidates: &[SutureNeedle],
    config: &TrackerConfig,
) -> Result<NeedleChoice, ChooseNeedleError> {
    if candidates.is_empty() {
        return Err(ChooseNeedleError::NoCandidates);
    }
    let mut tried = Vec::with_capacity(candidates.len());
    let mut fits: Vec<(usize, Tracker, NeedleEstimate)> = Vec::new();
    let mut first_err = None;
    for (i, n) in candidates.iter().enumerate() {
        let mut tr = Tracker::new(calibration.clone(), *n, config.clone())
            .map_err(|source| ChooseNeedleError::Config { index: i, source })?;
        match tr.update(frame, None) {
            Ok(est) => {
                tried.push(Ok(est.quality.inliers[0] + est.quality.inliers[1]));
                fits.push((i, tr, est));
            }
            Err(e) => {
                first_err.get_or_insert_with(|| e.clone());
                tried.push(Err(e));
            }
        }
    }
    let explained = |e: &NeedleEstimate| e.quality.inliers[0] + e.quality.inliers[1];
    let Some(most) = fits.iter().map(|(_, _, e)| explained(e)).max() else {
        return Err(first_err.map_or(ChooseNeedleError::NoCandidates, ChooseNeedleError::Track));
    };
    let cost = |i: usize, e: &NeedleEstimate| {
        let n = &candidates[i];
        let radius = (e.quality.free_radius - n.radius).abs() / n.radius;
        let unseen = (n.arc_angle - e.quality.visible_arc).max(0.0) / n.arc_angle;
        radius + 0.1 * unseen
    };
    let (index, tracker, estimate) = fits
        .into_iter()
        .filter(|(_, _, e)| explained(e) as f64 >= 0.95 * most as f64)
        .min_by(|a, b| cost(a.0, &a.2).total_cmp(&cost(b.0, &b.2)))
        .ok_or(ChooseNeedleError::NoCandidates)?;
    Ok(NeedleChoice {
        index,
        needle: candidates[index],
        estimate,
        tracker,
        tried,
    })
}
