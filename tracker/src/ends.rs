//! Which end of a fitted needle is the tip, read from the images (used when there is no prior).
//!
//! Two cues, each measured at both visible ends in both images:
//! - **taper**: a needle's tip is ground to a point, so the needle mask narrows over its last
//!   millimetre while the swaged tail keeps the wire's width to its end. The cue is the mask's
//!   mean width over the last [`EndConfig::taper_probe`] of the visible arc, as a fraction of the
//!   width further in; the thinner end is the tip.
//! - **thread**: the suture leaves the needle at its tail `N_S`, roughly along the needle's
//!   tangent. Just beyond each end, on a fan of lines around the tangent's continuation (at least
//!   8 px long however foreshortened the tangent is), a pixel counts when it differs from both
//!   pixels beside it (across the line) more than those two differ from each other: a thin line
//!   of another colour. The end with more such pixels is the tail. (A background of tissue
//!   texture gives both ends about the same count.)
//!
//! An image counts at an end only where it sees that end: where its needle mask stops well short
//! of where the other image's does (farther than 5 px or 0.6 mm), something in front of the
//! needle hides the end in that image (an instrument a few centimetres nearer the cameras shifts
//! by tens of pixels between the views), and its cues there would describe the occluder's edge:
//! no thread, an abrupt "blunt" end or a sliver that looks tapered.
//!
//! The cues are averaged over the images that see each end, turned into a score in units of
//! their typical separation and summed; the tip is called when the logistic of the score reaches
//! [`EndConfig::min_confidence`]. The units are the weights of a logistic regression of the true
//! end on the two cues (no intercept), fitted on the second scene generator's seeds 1000–1039 and
//! 2000–2039 (both rigs, 0/30/60 % hidden; BENCHMARKS.md, issue 18, third pass), so the
//! confidence is the probability of a right call on scenes like those. The call also says which
//! visible end is a real end of the needle (the one whose cue was stronger), so an occluded end
//! can be placed from it. A needle in full view without thread and without a visible taper (a
//! drawing, say) gives no call: the caller then reports the end unresolved.

use mts_hal::{CameraModel, Image, StereoCalibration, StereoFrame};
use nalgebra::{Isometry3, Point2, Point3, Vector2, Vector3};
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::ConfigError;
use crate::segment::Segmentation;

/// Settings of the tip-end call.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct EndConfig {
    /// Arc length at each end whose mask width is compared with the wire's, m.
    pub taper_probe: f64,
    /// Difference of the two ends' width fractions taken as one unit of evidence.
    pub taper_unit: f64,
    /// Length beyond each end searched for the thread, m.
    pub thread_probe: f64,
    /// Smallest colour difference (mean of R, G, B, 0–255) of a thread pixel from its sides.
    pub thread_contrast: f64,
    /// Difference of the two ends' thread-pixel fractions taken as one unit of evidence.
    pub thread_unit: f64,
    /// Least confidence (probability) for which the tip is called.
    pub min_confidence: f64,
}

impl Default for EndConfig {
    fn default() -> Self {
        Self {
            taper_probe: 0.8e-3,
            taper_unit: 0.1,
            thread_probe: 2.5e-3,
            thread_contrast: 14.0,
            thread_unit: 0.18,
            min_confidence: 0.9,
        }
    }
}

impl EndConfig {
    /// Checks the ranges.
    ///
    /// # Errors
    /// [`ConfigError::OutOfRange`] naming the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let pos = [
            ("ends.taper_probe", self.taper_probe),
            ("ends.taper_unit", self.taper_unit),
            ("ends.thread_probe", self.thread_probe),
            ("ends.thread_contrast", self.thread_contrast),
            ("ends.thread_unit", self.thread_unit),
        ];
        for (field, v) in pos {
            if !(v.is_finite() && v > 0.0) {
                return Err(ConfigError::OutOfRange {
                    field,
                    reason: "finite and > 0",
                });
            }
        }
        if !(self.min_confidence > 0.5 && self.min_confidence <= 1.0) {
            return Err(ConfigError::OutOfRange {
                field: "ends.min_confidence",
                reason: "0.5 < x ≤ 1",
            });
        }
        Ok(())
    }
}

/// The image's call on the ends.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct EndCall {
    /// The end at the low angle of the visible arc is the tip.
    pub(crate) low_is_tip: bool,
    /// Probability that the call is right.
    pub(crate) confidence: f64,
    /// The tail's visible end is a real end (true) or the tip's is (false).
    pub(crate) tail_anchored: bool,
}

/// What one image measured at one visible end of the fitted arc.
#[derive(Debug, Clone, Copy)]
struct EndSeen {
    /// Arc angle where this image's needle mask ends.
    phi_end: f64,
    /// How far inside another image's end this one may stop and still see the same end, rad.
    tolerance: f64,
    /// Mean mask width over the probe as a fraction of the wire's.
    taper: Option<f64>,
    /// Thread evidence beyond the end ([`thread_at`]).
    thread: Option<f64>,
}

/// The cues of one end, summed over the images that measured them.
#[derive(Debug, Clone, Copy, Default)]
struct Cues {
    taper: f64,
    taper_n: f64,
    thread: f64,
    thread_n: f64,
}

fn mask_at(seg: &Segmentation, u: f64, v: f64) -> bool {
    let f = seg.downsample.max(1) as f64;
    let x = ((u - seg.origin.0 as f64 - (f - 1.0) / 2.0) / f).round();
    let y = ((v - seg.origin.1 as f64 - (f - 1.0) / 2.0) / f).round();
    if x < 0.0 || y < 0.0 || x >= seg.mask.cols() as f64 || y >= seg.mask.rows() as f64 {
        return false;
    }
    matches!(seg.mask.at_2d::<u8>(y as i32, x as i32), Ok(&p) if p > 0)
}

/// Bilinear RGB at a pixel position, or `None` outside the image.
fn rgb_at(img: &Image, p: &Point2<f64>) -> Option<[f64; 3]> {
    let (x0, y0) = (p.x.floor(), p.y.floor());
    if x0 < 0.0 || y0 < 0.0 || x0 + 1.0 >= img.width as f64 || y0 + 1.0 >= img.height as f64 {
        return None;
    }
    let (tx, ty) = (p.x - x0, p.y - y0);
    let mut out = [0.0; 3];
    for (dx, dy, w) in [
        (0, 0, (1.0 - tx) * (1.0 - ty)),
        (1, 0, tx * (1.0 - ty)),
        (0, 1, (1.0 - tx) * ty),
        (1, 1, tx * ty),
    ] {
        let px = img.pixel(x0 as u32 + dx, y0 as u32 + dy)?;
        for c in 0..3 {
            out[c] += w * px[c] as f64;
        }
    }
    Some(out)
}

fn colour_diff(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    ((a[0] - b[0]).abs() + (a[1] - b[1]).abs() + (a[2] - b[2]).abs()) / 3.0
}

/// A fitted arc: centre `c`, unit axes `ex`, `ey` in its plane, radius `r` (left camera frame).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Arc3 {
    pub(crate) c: Vector3<f64>,
    pub(crate) ex: Vector3<f64>,
    pub(crate) ey: Vector3<f64>,
    pub(crate) r: f64,
}

impl Arc3 {
    fn at(&self, phi: f64) -> Point3<f64> {
        Point3::from(self.c + (self.ex * phi.cos() + self.ey * phi.sin()) * self.r)
    }
    /// Unit tangent toward increasing angle.
    fn tangent(&self, phi: f64) -> Vector3<f64> {
        -self.ex * phi.sin() + self.ey * phi.cos()
    }
}

/// Mask width across the projected arc at angle `phi`, px (0.5 px steps, within `reach`).
fn width_at(
    seg: &Segmentation,
    cam: &CameraModel,
    to_cam: &Isometry3<f64>,
    arc: &Arc3,
    phi: f64,
    reach: f64,
) -> Option<f64> {
    let p = cam.project(&(to_cam * arc.at(phi)))?;
    let q = cam.project(&(to_cam * (arc.at(phi) + arc.tangent(phi) * 1e-4)))?;
    let t = (q - p).try_normalize(1e-12)?;
    let n = Vector2::new(-t.y, t.x);
    let steps = (reach / 0.5).ceil() as i32;
    let count = (-steps..=steps)
        .filter(|&k| {
            let s = p + n * (k as f64 * 0.5);
            mask_at(seg, s.x, s.y)
        })
        .count();
    Some(count as f64 * 0.5)
}

/// Thread evidence beyond the end at `phi` (outward tangent `out`): the largest fraction, over a
/// fan of directions, of samples that look like a thin line.
#[allow(clippy::too_many_arguments)]
fn thread_at(
    img: &Image,
    seg: &Segmentation,
    cam: &CameraModel,
    to_cam: &Isometry3<f64>,
    end: &Point3<f64>,
    out: &Vector3<f64>,
    probe: f64,
    side_px: f64,
    contrast: f64,
) -> Option<f64> {
    let p0 = cam.project(&(to_cam * end))?;
    let p1 = cam.project(&(to_cam * (end + out * probe)))?;
    let len = (p1 - p0).norm();
    if len < 1.0 {
        return None;
    }
    let base = (p1 - p0) / len;
    let start = side_px.max(2.0);
    // an end whose tangent leans toward the camera foreshortens the probe, not the thread's
    // width: look at least 8 px past the wire's side
    let len = len.max(start + 8.0);
    let n = ((len - start).max(0.0)).ceil() as usize;
    if n < 3 {
        return None;
    }
    let mut best: Option<f64> = None;
    for deg in [-30.0f64, -20.0, -10.0, 0.0, 10.0, 20.0, 30.0] {
        let (s, c) = deg.to_radians().sin_cos();
        let d = Vector2::new(base.x * c - base.y * s, base.x * s + base.y * c);
        let nrm = Vector2::new(-d.y, d.x);
        let mut hits = 0usize;
        let mut seen = 0usize;
        for k in 0..n {
            let q = p0 + d * (start + k as f64);
            if mask_at(seg, q.x, q.y) {
                continue;
            }
            let (Some(mid), Some(a), Some(b)) = (
                rgb_at(img, &q),
                rgb_at(img, &(q + nrm * side_px)),
                rgb_at(img, &(q - nrm * side_px)),
            ) else {
                continue;
            };
            seen += 1;
            let sides = colour_diff(&a, &b);
            if colour_diff(&mid, &a) > contrast.max(2.0 * sides)
                && colour_diff(&mid, &b) > contrast.max(2.0 * sides)
            {
                hits += 1;
            }
        }
        if seen >= 3 {
            let f = hits as f64 / seen as f64;
            best = Some(best.map_or(f, |b: f64| b.max(f)));
        }
    }
    best
}

/// The image's call on which visible end (`lo` or `hi`, angles of `arc`) is the tip, from the
/// full-resolution segmentations `segs` of `frame`, or `None` when the cues are too weak or
/// disagree. `wire` is the wire diameter, m.
#[allow(clippy::too_many_arguments)]
pub(crate) fn call_ends(
    frame: &StereoFrame,
    segs: &[Segmentation; 2],
    cal: &StereoCalibration,
    arc: &Arc3,
    lo: f64,
    hi: f64,
    wire: f64,
    cfg: &EndConfig,
) -> Option<EndCall> {
    let probe_rad = cfg.taper_probe / arc.r;
    let visible = hi - lo;
    if visible <= 4.0 * probe_rad {
        return None;
    }
    // what each view (index 0 left, 1 right) sees at each end (0 the low angle, 1 the high)
    let mut seen: [[Option<EndSeen>; 2]; 2] = [[None; 2]; 2];
    for (v, (img, seg, cam, to_cam)) in [
        (&frame.left, &segs[0], &cal.left, Isometry3::identity()),
        (&frame.right, &segs[1], &cal.right, cal.left_in_right),
    ]
    .into_iter()
    .enumerate()
    {
        let z = (to_cam * Point3::from(arc.c)).z.max(1e-3);
        let f = cam.intrinsics.fx;
        let wire_px = f * wire / z;
        let reach = wire_px + 3.0;
        // arc angle per pixel
        let px_rad = z / f / arc.r;
        // reference width: the median over the visible arc's inner 70 % where there is mask
        // (an occluder may hide any part of it)
        let mut refw: Vec<f64> = (0..30)
            .filter_map(|k| {
                let phi = lo + visible * (0.15 + 0.7 * k as f64 / 29.0);
                width_at(seg, cam, &to_cam, arc, phi, reach)
            })
            .filter(|w| *w > 0.0)
            .collect();
        refw.sort_by(f64::total_cmp);
        if refw.len() < 5 {
            continue;
        }
        let w_ref = refw[refw.len() / 2];
        if w_ref < 1.5 {
            continue;
        }
        for (e, (phi_fit, inward)) in [(lo, 1.0), (hi, -1.0)].into_iter().enumerate() {
            // where the mask ends: walk outward from 2 mm inside the fitted end, one pixel a
            // step, to the last sample with mask (gaps of up to 2 samples bridged)
            let inside = (2e-3 / arc.r).min(0.5 * visible);
            let n_walk = ((inside + 2e-3 / arc.r) / px_rad).ceil() as usize;
            let mut phi_end = None;
            let mut misses = 0;
            for k in 0..=n_walk {
                let phi = phi_fit + inward * inside - inward * k as f64 * px_rad;
                match width_at(seg, cam, &to_cam, arc, phi, reach) {
                    Some(w) if w > 0.0 => {
                        phi_end = Some(phi);
                        misses = 0;
                    }
                    _ => {
                        misses += 1;
                        if misses > 2 && phi_end.is_some() {
                            break;
                        }
                    }
                }
            }
            // no needle near this end in this view
            let Some(phi_end) = phi_end else {
                continue;
            };
            // taper: mean width over the probe, from half a pixel inside the mask's end
            let steps = ((probe_rad / px_rad).ceil() as usize).max(3);
            let ws: Vec<f64> = (0..steps)
                .filter_map(|k| {
                    let a = (0.5 + k as f64) * px_rad;
                    let phi = phi_end + inward * a.min(probe_rad);
                    width_at(seg, cam, &to_cam, arc, phi, reach)
                })
                .collect();
            let taper = (!ws.is_empty()).then(|| ws.iter().sum::<f64>() / ws.len() as f64 / w_ref);
            // thread: beyond the end along the outward tangent
            let out = arc.tangent(phi_end) * -inward;
            let side = (0.5 * wire_px + 2.5).max(3.0);
            let thread = thread_at(
                img,
                seg,
                cam,
                &to_cam,
                &arc.at(phi_end),
                &out,
                cfg.thread_probe,
                side,
                cfg.thread_contrast,
            );
            seen[v][e] = Some(EndSeen {
                phi_end,
                tolerance: (5.0 * px_rad).max(0.6e-3 / arc.r),
                taper,
                thread,
            });
        }
    }
    // a view whose mask stops well short of where the other view sees this end has something in
    // front of the needle there: its cues would describe that occluder's edge, not the end
    let mut cues = [Cues::default(); 2];
    for (e, inward) in [1.0, -1.0].into_iter().enumerate() {
        let outer = seen
            .iter()
            .filter_map(|s| s[e].map(|o| o.phi_end * inward))
            .fold(f64::INFINITY, f64::min);
        for s in seen.iter().filter_map(|s| s[e]) {
            if s.phi_end * inward - outer > s.tolerance {
                continue;
            }
            if let Some(t) = s.taper {
                cues[e].taper += t;
                cues[e].taper_n += 1.0;
            }
            if let Some(t) = s.thread {
                cues[e].thread += t;
                cues[e].thread_n += 1.0;
            }
        }
    }
    let mean = |s: f64, n: f64| (n > 0.0).then(|| s / n);
    // evidence that the low end is the tip: it is thinner, and the high end has the thread
    let taper = match (
        mean(cues[0].taper, cues[0].taper_n),
        mean(cues[1].taper, cues[1].taper_n),
    ) {
        (Some(a), Some(b)) => (b - a) / cfg.taper_unit,
        _ => 0.0,
    };
    let thread = match (
        mean(cues[0].thread, cues[0].thread_n),
        mean(cues[1].thread, cues[1].thread_n),
    ) {
        (Some(a), Some(b)) => (b - a) / cfg.thread_unit,
        _ => 0.0,
    };
    let score = taper + thread;
    let p_low = 1.0 / (1.0 + (-score).exp());
    let confidence = p_low.max(1.0 - p_low);
    if confidence.is_nan() || confidence < cfg.min_confidence {
        return None;
    }
    Some(EndCall {
        low_is_tip: p_low > 0.5,
        confidence,
        tail_anchored: thread.abs() >= taper.abs(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use mts_hal::{Distortion, Intrinsics};

    /// A thread leaving an end whose tangent points nearly at the camera: the 2.5 mm probe
    /// projects to about a pixel, the thread in the image runs on (it bends away from the
    /// tangent). The probe still looks 8 px past the wire's side.
    #[test]
    fn a_thread_beyond_a_foreshortened_end_is_seen() {
        let cam = CameraModel {
            intrinsics: Intrinsics {
                fx: 1000.0,
                fy: 1000.0,
                cx: 100.0,
                cy: 100.0,
                width: 200,
                height: 200,
            },
            distortion: Distortion::default(),
        };
        let mut img = Image::new(200, 200);
        img.data.fill(180);
        // a dark line 2 px wide from the end's pixel (100, 100) to the right
        for x in 100..140u32 {
            for y in 99..101u32 {
                let k = ((y * 200 + x) * 3) as usize;
                img.data[k..k + 3].copy_from_slice(&[40, 40, 120]);
            }
        }
        let end = Point3::new(0.0, 0.0, 0.2);
        let out = Vector3::new(0.08, 0.0, -1.0).normalize();
        let seg = Segmentation::default();
        let to_cam = Isometry3::identity();
        let probe_px =
            (cam.project(&(end + out * 2.5e-3)).unwrap() - Point2::new(100.0, 100.0)).norm();
        assert!(probe_px < 4.0, "{probe_px}");
        let t = thread_at(&img, &seg, &cam, &to_cam, &end, &out, 2.5e-3, 3.0, 14.0);
        assert!(t.is_some_and(|f| f > 0.8), "{t:?}");
        // and no thread where there is none
        let mut plain = img.clone();
        plain.data.fill(180);
        let t = thread_at(&plain, &seg, &cam, &to_cam, &end, &out, 2.5e-3, 3.0, 14.0);
        assert_eq!(t, Some(0.0));
    }
}
