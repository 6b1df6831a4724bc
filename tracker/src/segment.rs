//! Needle segmentation with OpenCV: HSV thresholds, morphology, connected components.
//!
//! The needle is painted yellow. A pixel is a needle candidate when its hue lies in a band
//! ([`HsvBand`], OpenCV hue units 0–180, so yellow ≈ 30) and its saturation and value exceed
//! floors. The value floor is **adaptive**: besides the absolute floor, a candidate must reach
//! `value_relative` × the `value_percentile` of the candidates' values, so the threshold follows
//! exposure changes instead of being tuned to one scene. Opening (off by default: it erases the
//! needle's tapered tip and thin anti-aliased ends) removes speckle, closing bridges
//! specular highlights (white, so rejected by the saturation floor) and the wire's thin shadows;
//! connected components smaller than `min_component_px`, or than `min_component_fraction` of the
//! largest component, are dropped (clutter); all others are kept, since occluders split the needle.
//!
//! Work is done on an image reduced by `downsample` (INTER_AREA), and the point set handed to
//! CPD is thinned on a grid; coordinates are returned in full-resolution pixels.

use mts_hal::Image;
use nalgebra::Point2;
use opencv::core::{self, Mat, Point, Scalar, Size};
use opencv::imgproc;
use opencv::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::{ConfigError, Side, TrackError};

/// A box in HSV space (OpenCV units: hue 0–180, saturation and value 0–255).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct HsvBand {
    /// Lowest hue (inclusive).
    pub hue_min: u8,
    /// Highest hue (inclusive).
    pub hue_max: u8,
    /// Saturation floor.
    pub saturation_min: u8,
    /// Absolute value floor.
    pub value_min: u8,
}

impl HsvBand {
    /// Yellow paint under white to warm light: hue 16–42 (32°–84°), S ≥ 80, V ≥ 50.
    pub fn yellow() -> Self {
        Self {
            hue_min: 16,
            hue_max: 42,
            saturation_min: 80,
            value_min: 50,
        }
    }
}

/// Segmentation settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SegmentationConfig {
    /// The needle paint.
    pub needle: HsvBand,
    /// Adaptive value floor: fraction of the candidates' `value_percentile` (0 disables).
    pub value_relative: f64,
    /// Percentile (0–1) of candidate values used by the adaptive floor.
    pub value_percentile: f64,
    /// Image reduction factor before thresholding (1 = full resolution, 2 = half).
    pub downsample: u32,
    /// Opening kernel size, px of the reduced image (0 disables).
    pub open_px: i32,
    /// Closing kernel size, px of the reduced image (0 disables).
    pub close_px: i32,
    /// Smallest component kept, px of the reduced image.
    pub min_component_px: i32,
    /// Components smaller than this fraction of the largest are dropped as clutter.
    pub min_component_fraction: f64,
    /// Fewest needle pixels (reduced image) for a detection.
    pub min_needle_px: usize,
    /// Most points handed to CPD per image.
    pub max_points: usize,
    /// Most needle pixels handed to the model-to-image refinement per image.
    pub max_fine_points: usize,
}

impl Default for SegmentationConfig {
    fn default() -> Self {
        Self {
            needle: HsvBand::yellow(),
            value_relative: 0.35,
            value_percentile: 0.9,
            downsample: 2,
            open_px: 0,
            close_px: 3,
            min_component_px: 6,
            min_component_fraction: 0.04,
            min_needle_px: 25,
            max_points: 160,
            max_fine_points: 300,
        }
    }
}

impl SegmentationConfig {
    /// Checks the ranges.
    ///
    /// # Errors
    /// [`ConfigError::OutOfRange`] naming the field.
    pub fn validate(&self) -> Result<(), ConfigError> {
        let bad = |field, reason| Err(ConfigError::OutOfRange { field, reason });
        if self.needle.hue_min > self.needle.hue_max || self.needle.hue_max > 180 {
            return bad("segmentation.needle.hue", "0 ≤ hue_min ≤ hue_max ≤ 180");
        }
        if !(0.0..1.0).contains(&self.value_relative) {
            return bad("segmentation.value_relative", "0 ≤ x < 1");
        }
        if !(0.0..=1.0).contains(&self.value_percentile) {
            return bad("segmentation.value_percentile", "0 ≤ x ≤ 1");
        }
        if !(1..=8).contains(&self.downsample) {
            return bad("segmentation.downsample", "1 ≤ x ≤ 8");
        }
        if self.open_px < 0 || self.close_px < 0 || self.min_component_px < 1 {
            return bad("segmentation kernel/area", "non-negative kernels, area ≥ 1");
        }
        // an even kernel's anchor is off centre: it shifts the mask by half a pixel, which
        // biases every centre-line measurement
        if self.open_px % 2 == 0 && self.open_px > 0 || self.close_px % 2 == 0 && self.close_px > 0
        {
            return bad("segmentation.open_px/close_px", "0 or odd");
        }
        if !(0.0..=1.0).contains(&self.min_component_fraction) {
            return bad("segmentation.min_component_fraction", "0 ≤ x ≤ 1");
        }
        if self.max_points < 16 || self.max_fine_points < 16 || self.min_needle_px < 4 {
            return bad("segmentation.max_points/min_needle_px", "≥ 16 / ≥ 4");
        }
        Ok(())
    }
}

/// A rectangular search region in full-resolution pixels.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct SearchRegion {
    /// Left edge, px.
    pub u_min: f64,
    /// Top edge, px.
    pub v_min: f64,
    /// Right edge, px.
    pub u_max: f64,
    /// Bottom edge, px.
    pub v_max: f64,
}

/// The needle pixels of one image.
#[derive(Debug, Clone, Default)]
pub struct Segmentation {
    /// Thinned needle points for CPD, full-resolution pixels (distorted image).
    pub points: Vec<Point2<f64>>,
    /// Needle pixels for the refinement (all, or thinned to `max_fine_points`), full-resolution
    /// pixels (distorted image).
    pub fine: Vec<Point2<f64>>,
    /// Needle pixels in the reduced mask after filtering.
    pub pixels: usize,
    /// Connected components kept.
    pub components: usize,
    /// The adaptive value floor used (0–255).
    pub value_floor: u8,
    /// The reduced-resolution filtered mask (CV_8UC1, 255 = needle).
    pub mask: Mat,
    /// Reduction factor of `mask`.
    pub downsample: u32,
    /// Full-resolution pixel of the mask's top-left corner (the search region's corner).
    pub origin: (u32, u32),
}

impl Segmentation {
    /// True if the full-resolution pixel `(u, v)` has a needle pixel within `radius_px`.
    pub fn near_needle(&self, u: f64, v: f64, radius_px: f64) -> bool {
        let f = self.downsample.max(1) as f64;
        let (u, v) = (u - self.origin.0 as f64, v - self.origin.1 as f64);
        let (cu, cv) = ((u - (f - 1.0) / 2.0) / f, (v - (f - 1.0) / 2.0) / f);
        let r = (radius_px / f).ceil() as i32;
        let (w, h) = (self.mask.cols(), self.mask.rows());
        let (iu, iv) = (cu.round() as i32, cv.round() as i32);
        for dv in -r..=r {
            for du in -r..=r {
                let (x, y) = (iu + du, iv + dv);
                if x < 0 || y < 0 || x >= w || y >= h || du * du + dv * dv > r * r {
                    continue;
                }
                if matches!(self.mask.at_2d::<u8>(y, x), Ok(&p) if p > 0) {
                    return true;
                }
            }
        }
        false
    }
}

/// One image's segmenter with reusable buffers (no per-frame allocation of the big images
/// after the first). [`crate::Tracker`] keeps one per camera; it is public for benchmarks and
/// for callers that want the needle mask alone.
#[derive(Debug, Default)]
pub struct Segmenter {
    rgb: Mat,
    small: Mat,
    hsv: Mat,
    mask: Mat,
    tmp: Mat,
    labels: Mat,
    stats: Mat,
    centroids: Mat,
}

/// Copies the rectangle `(x, y, w, h)` of `img` into `out` (CV_8UC3).
fn rgb_to_mat(
    img: &Image,
    rect: (usize, usize, usize, usize),
    out: &mut Mat,
) -> Result<(), TrackError> {
    let (x, y, w, h) = rect;
    if out.rows() != h as i32 || out.cols() != w as i32 || out.typ() != core::CV_8UC3 {
        *out =
            Mat::new_rows_cols_with_default(h as i32, w as i32, core::CV_8UC3, Scalar::all(0.0))?;
    }
    let bytes = out.data_bytes_mut()?;
    let stride = img.width as usize * 3;
    if bytes.len() != w * h * 3 || (y + h) * stride > img.data.len() || x + w > img.width as usize {
        return Err(TrackError::OpenCv {
            message: "Mat buffer size differs from image".into(),
        });
    }
    for (row, dst) in bytes.chunks_exact_mut(w * 3).enumerate() {
        let start = (y + row) * stride + x * 3;
        if let Some(src) = img.data.get(start..start + w * 3) {
            dst.copy_from_slice(src);
        }
    }
    Ok(())
}

/// The search region clipped to the image and aligned to the reduction factor `f`:
/// `(x, y, w, h)` in full-resolution pixels, or `None` if it misses the image.
fn clip_region(
    img: &Image,
    region: Option<&SearchRegion>,
    f: usize,
) -> Option<(usize, usize, usize, usize)> {
    let (iw, ih) = (img.width as usize, img.height as usize);
    let Some(r) = region else {
        return Some((0, 0, iw / f * f, ih / f * f));
    };
    if !(r.u_min.is_finite() && r.u_max.is_finite() && r.v_min.is_finite() && r.v_max.is_finite()) {
        return None;
    }
    let x0 = (r.u_min.max(0.0) as usize) / f * f;
    let y0 = (r.v_min.max(0.0) as usize) / f * f;
    let x1 = (r.u_max.min(iw as f64).max(0.0) as usize).min(iw);
    let y1 = (r.v_max.min(ih as f64).max(0.0) as usize).min(ih);
    let (w, h) = (x1.saturating_sub(x0) / f * f, y1.saturating_sub(y0) / f * f);
    (w >= 4 * f && h >= 4 * f).then_some((x0, y0, w, h))
}

impl Segmenter {
    /// Segments one image: only inside `region` (at full resolution) if given, else the whole
    /// image reduced by `cfg.downsample`.
    ///
    /// # Errors
    /// [`TrackError::NoNeedle`] when too few needle pixels remain (or the region misses the
    /// image), [`TrackError::OpenCv`] if OpenCV fails.
    pub fn segment(
        &mut self,
        img: &Image,
        side: Side,
        cfg: &SegmentationConfig,
        region: Option<&SearchRegion>,
    ) -> Result<Segmentation, TrackError> {
        let f = if region.is_some() {
            1
        } else {
            cfg.downsample.max(1) as i32
        };
        let no_needle = TrackError::NoNeedle {
            side,
            pixels: 0,
            needed: cfg.min_needle_px,
        };
        let rect = clip_region(img, region, f as usize).ok_or(no_needle)?;
        rgb_to_mat(img, rect, &mut self.rgb)?;
        let (ox, oy) = (rect.0, rect.1);
        let src = if f > 1 {
            let size = Size::new(rect.2 as i32 / f, rect.3 as i32 / f);
            imgproc::resize(
                &self.rgb,
                &mut self.small,
                size,
                0.0,
                0.0,
                imgproc::INTER_AREA,
            )?;
            &self.small
        } else {
            &self.rgb
        };
        imgproc::cvt_color(src, &mut self.hsv, imgproc::COLOR_RGB2HSV, 0)?;
        let b = &cfg.needle;
        let lo = Scalar::new(
            b.hue_min as f64,
            b.saturation_min as f64,
            b.value_min as f64,
            0.0,
        );
        let hi = Scalar::new(b.hue_max as f64, 255.0, 255.0, 0.0);
        core::in_range(&self.hsv, &lo, &hi, &mut self.mask)?;

        // adaptive value floor from the candidates' value distribution
        let mut value_floor = b.value_min;
        if cfg.value_relative > 0.0 {
            let mut hist = [0usize; 256];
            let mut count = 0usize;
            let hsv = self.hsv.data_bytes()?;
            let m = self.mask.data_bytes()?;
            for (i, &mv) in m.iter().enumerate() {
                if mv > 0 {
                    if let Some(&v) = hsv.get(i * 3 + 2) {
                        hist[v as usize] += 1;
                        count += 1;
                    }
                }
            }
            if count > 0 {
                let target = (cfg.value_percentile * count as f64).ceil() as usize;
                let mut acc = 0;
                let mut pv = 255usize;
                for (v, &c) in hist.iter().enumerate() {
                    acc += c;
                    if acc >= target.max(1) {
                        pv = v;
                        break;
                    }
                }
                let adaptive = (cfg.value_relative * pv as f64).round() as u8;
                if adaptive > value_floor {
                    value_floor = adaptive;
                    // raise the floor on the (few) candidates instead of a second full pass
                    let hsv = self.hsv.data_bytes()?;
                    let m = self.mask.data_bytes_mut()?;
                    for (i, mv) in m.iter_mut().enumerate() {
                        if *mv > 0 && hsv.get(i * 3 + 2).is_none_or(|&v| v < value_floor) {
                            *mv = 0;
                        }
                    }
                }
            }
        }

        let anchor = Point::new(-1, -1);
        let border = imgproc::morphology_default_border_value()?;
        if cfg.open_px > 0 {
            let k = imgproc::get_structuring_element(
                imgproc::MORPH_ELLIPSE,
                Size::new(cfg.open_px, cfg.open_px),
                anchor,
            )?;
            imgproc::morphology_ex(
                &self.mask,
                &mut self.tmp,
                imgproc::MORPH_OPEN,
                &k,
                anchor,
                1,
                core::BORDER_CONSTANT,
                border,
            )?;
            std::mem::swap(&mut self.mask, &mut self.tmp);
        }
        if cfg.close_px > 0 {
            let k = imgproc::get_structuring_element(
                imgproc::MORPH_ELLIPSE,
                Size::new(cfg.close_px, cfg.close_px),
                anchor,
            )?;
            imgproc::morphology_ex(
                &self.mask,
                &mut self.tmp,
                imgproc::MORPH_CLOSE,
                &k,
                anchor,
                1,
                core::BORDER_CONSTANT,
                border,
            )?;
            std::mem::swap(&mut self.mask, &mut self.tmp);
        }

        let n = imgproc::connected_components_with_stats(
            &self.mask,
            &mut self.labels,
            &mut self.stats,
            &mut self.centroids,
            8,
            core::CV_32S,
        )?;
        // component 0 is the background
        let mut areas = Vec::with_capacity(n.max(0) as usize);
        for l in 1..n {
            let area = *self.stats.at_2d::<i32>(l, imgproc::CC_STAT_AREA)?;
            let inside = true;
            areas.push((l, area, inside));
        }
        let largest = areas.iter().filter(|a| a.2).map(|a| a.1).max().unwrap_or(0);
        let min_area = (cfg.min_component_px as f64)
            .max(cfg.min_component_fraction * largest as f64)
            .ceil() as i32;
        let mut keep = vec![false; n.max(1) as usize];
        let mut pixels = 0usize;
        let mut components = 0usize;
        for &(l, area, inside) in &areas {
            if inside && area >= min_area {
                keep[l as usize] = true;
                pixels += area as usize;
                components += 1;
            }
        }
        if pixels < cfg.min_needle_px {
            return Err(TrackError::NoNeedle {
                side,
                pixels,
                needed: cfg.min_needle_px,
            });
        }

        // filtered mask and thinned point list
        let (w, h) = (self.mask.cols(), self.mask.rows());
        let step = ((pixels as f64 / cfg.max_points as f64).sqrt().floor() as i32).max(1);
        let fine_step = pixels.div_ceil(cfg.max_fine_points).max(1);
        let mut filtered = Mat::new_rows_cols_with_default(h, w, core::CV_8UC1, Scalar::all(0.0))?;
        let mut pts = Vec::with_capacity(cfg.max_points * 2);
        let mut fine = Vec::with_capacity(cfg.max_fine_points + 1);
        let mut seen = 0usize;
        let ff = f as f64;
        let at = |x: i32, y: i32| {
            Point2::new(
                x as f64 * ff + (ff - 1.0) / 2.0 + ox as f64,
                y as f64 * ff + (ff - 1.0) / 2.0 + oy as f64,
            )
        };
        {
            let labels = self.labels.data_typed::<i32>()?;
            let out = filtered.data_bytes_mut()?;
            for y in 0..h {
                for x in 0..w {
                    let i = (y * w + x) as usize;
                    let l = labels.get(i).copied().unwrap_or(0);
                    if l > 0 && keep.get(l as usize).copied().unwrap_or(false) {
                        if let Some(o) = out.get_mut(i) {
                            *o = 255;
                        }
                        if x % step == 0 && y % step == 0 {
                            pts.push(at(x, y));
                        }
                        if seen.is_multiple_of(fine_step) {
                            fine.push(at(x, y));
                        }
                        seen += 1;
                    }
                }
            }
        }
        if pts.len() > cfg.max_points {
            let stride = pts.len() as f64 / cfg.max_points as f64;
            pts = (0..cfg.max_points)
                .filter_map(|i| pts.get((i as f64 * stride) as usize).copied())
                .collect();
        }
        Ok(Segmentation {
            points: pts,
            fine,
            pixels,
            components,
            value_floor,
            mask: filtered,
            downsample: f as u32,
            origin: (ox as u32, oy as u32),
        })
    }
}
