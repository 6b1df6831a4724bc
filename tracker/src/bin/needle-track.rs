//! `needle-track`: the needle's pose in every stereo pair of a folder, as JSON lines.
//!
//! ```text
//! needle-track --calib stereo.yml --pairs DIR [--radius-mm 16.55 --arc-fraction 0.375]
//!              [--overlay OUT] [--track] > poses.jsonl
//! needle-track --ros-left left.yaml --ros-right right.yaml --pairs DIR ...
//! needle-track --calib stereo.yml --video left.avi right.avi ...     # two videos
//! needle-track --calib stereo.yml --video side_by_side.mp4 ...       # one, left|right halves
//! needle-track --calib stereo.yml --video 0 1 ...                    # V4L2 devices
//! needle-track --calib stereo.yml --video "decklinkvideosrc ! videoconvert ! appsink" ...
//! ```
//!
//! **Pairs**: `DIR/<name>_left.<ext>` with `DIR/<name>_right.<ext>`, or `DIR/left/<name>.<ext>`
//! with `DIR/right/<name>.<ext>` (`ext` png, jpg or jpeg), taken in the order of `<name>`. Time
//! stamps from `DIR/timestamps.txt` (`<name> <seconds>` a line) if present, else the pair's index
//! over `--fps` (see `needle_tracker::recording`).
//!
//! **Video** (`--video`, through `needle_tracker::camera::VideoCamera`): one source (a file, a
//! device index or a GStreamer pipeline) holding side-by-side frames, or two sources, left then
//! right. Pairs are named by their frame index (`000000`, `000001`, ...); time stamps as
//! `VideoCamera` gives them. `--frames N` stops after N pairs (for a live device).
//!
//! **Calibration**: OpenCV `stereoCalibrate` YAML/XML (`--calib`, `T` in metres or millimetres:
//! `--units`) or a ROS `camera_info` pair; see `needle_tracker::calib_file`.
//!
//! **Output**, one JSON object a pair: `pair`, `timestamp_s`, and either `error` or, in the left
//! camera frame (OpenCV axes, metres), `tip`, `tail` (the suture end `N_S`), `centre`,
//! `normal` (the needle frame's `z`), `tip_tangent` (the direction the tip moves when driven),
//! `tip_covariance` (6 × 6, `(δp, δθ)`, m² and rad²), `tip_source` (`Image`, `Filter` or
//! `Unresolved`), `tip_confidence` (probability the tip is the tip), `rms_m`, `visible_arc_rad`,
//! and `needle` (`name` — `given` or the catalogue size chosen —, `radius_m`, `arc_fraction`,
//! `wire_m`).
//!
//! **Needle**: `--radius-mm` (with `--arc-fraction`, default 0.375, and `--wire-mm`), or without
//! it the size is chosen from `needle_tracker::needle_catalogue::common_needles` (each tried, the
//! one explaining the most needle pixels kept; about 1 s a pair), optionally only those of
//! `--arc-fraction`.
//! Each pair is a cold start unless `--track` (then the filter's track is the prior of the next)
//! or `--priors FILE` gives it a prior: JSON lines with `pair` (the pair's name) and
//! `needle_in_left` (the predicted needle frame in the left camera frame, nalgebra's `Isometry3`
//! JSON form, metres; `null` for none), optionally `position_sigma_m` (default 5 mm) — the form
//! `mts-sim run --save-lost-frames` writes, to replay a lost track as the state machine saw it.
//! A pair the file does not list is a cold start.
//! `--overlay OUT` writes `OUT/<name>_left.png` and `_right.png` with the fitted arc (green), the
//! tip (red) and the suture end (blue) drawn.

use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use mts_hal::{StereoCalibration, StereoCamera, StereoFrame, SutureNeedle};
use nalgebra::{Isometry3, Point3, Vector3};
use needle_tracker::calib_file::{load_opencv_stereo, load_ros_pair, Units};
use needle_tracker::camera::{CameraError, FolderCamera, StereoVideo, VideoCamera, VideoSource};
use needle_tracker::cv_image::{bgr_from_image, read_image};
use needle_tracker::recording::Recording;
use needle_tracker::{
    choose_needle, common_needles, ChooseNeedleError, NeedleEstimate, Prior, Tracker, TrackerConfig,
};
use opencv::core::{Point, Scalar, Vector};
use opencv::{imgcodecs, imgproc};

#[derive(Parser, Debug)]
#[command(
    name = "needle-track",
    about = "Stereo needle poses of a folder of image pairs or a video, as JSON lines"
)]
struct Args {
    /// Folder of stereo pairs (see the naming in the docs).
    #[arg(long, required_unless_present = "video", conflicts_with = "video")]
    pairs: Option<PathBuf>,
    /// Video: one side-by-side source, or two (left right); a file, a device index or a
    /// GStreamer pipeline.
    #[arg(long, num_args = 1..=2, value_names = ["LEFT_OR_SBS", "RIGHT"])]
    video: Option<Vec<String>>,
    /// Stop after this many pairs.
    #[arg(long)]
    frames: Option<u64>,
    /// OpenCV stereoCalibrate file (YAML or XML).
    #[arg(long, conflicts_with_all = ["ros_left", "ros_right"])]
    calib: Option<PathBuf>,
    /// Unit of the stereoCalibrate file's T: auto, m or mm.
    #[arg(long, default_value = "auto")]
    units: String,
    /// ROS camera_info YAML of the left camera.
    #[arg(long, requires = "ros_right")]
    ros_left: Option<PathBuf>,
    /// ROS camera_info YAML of the right camera.
    #[arg(long, requires = "ros_left")]
    ros_right: Option<PathBuf>,
    /// Needle radius, mm. Without it the size is chosen from the catalogue
    /// (`needle_tracker::needle_catalogue`) on each pair (on the first only with --track).
    #[arg(long)]
    radius_mm: Option<f64>,
    /// Fraction of a circle the needle spans (with --radius-mm: default 0.375; without:
    /// only catalogue needles of this fraction are tried).
    #[arg(long)]
    arc_fraction: Option<f64>,
    /// Wire diameter, mm.
    #[arg(long, default_value_t = 0.9)]
    wire_mm: f64,
    /// Frames per second for time stamps when there is no timestamps.txt.
    #[arg(long, default_value_t = 30.0)]
    fps: f64,
    /// Keep the track from pair to pair (a video) instead of a cold start for each.
    #[arg(long)]
    track: bool,
    /// Write overlay images here.
    #[arg(long)]
    overlay: Option<PathBuf>,
    /// Per-pair priors (JSON lines with `pair` and `needle_in_left`; see the docs); needs
    /// --radius-mm.
    #[arg(long, requires = "radius_mm")]
    priors: Option<PathBuf>,
}

/// One prior of a `--priors` file.
#[derive(serde::Deserialize)]
struct PriorLine {
    pair: String,
    needle_in_left: Option<Isometry3<f64>>,
    #[serde(default = "default_prior_sigma")]
    position_sigma_m: f64,
}

fn default_prior_sigma() -> f64 {
    0.005
}

/// The priors of a `--priors` file by pair name.
fn read_priors(path: &Path) -> Res<std::collections::HashMap<String, Prior>> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
    let mut out = std::collections::HashMap::new();
    for (i, line) in text.lines().enumerate() {
        if line.trim().is_empty() {
            continue;
        }
        let p: PriorLine =
            serde_json::from_str(line).map_err(|e| format!("{}:{}: {e}", path.display(), i + 1))?;
        if let Some(n) = p.needle_in_left {
            out.insert(
                p.pair,
                Prior::Needle {
                    needle_in_left: n,
                    position_sigma: p.position_sigma_m,
                },
            );
        }
    }
    Ok(out)
}

type Res<T> = Result<T, String>;

fn v3(v: &Vector3<f64>) -> serde_json::Value {
    serde_json::json!([v.x, v.y, v.z])
}

fn pose_json(est: &NeedleEstimate) -> serde_json::Value {
    let tip = est.tip_in_left.translation.vector;
    let tail = est.suture_end_in_left.translation.vector;
    let centre = est.needle_in_left.translation.vector;
    let normal = est.needle_in_left.rotation * Vector3::z();
    let tangent = est.tip_in_left.rotation * Vector3::x();
    let cov: Vec<Vec<f64>> = (0..6)
        .map(|i| (0..6).map(|j| est.tip_covariance[(i, j)]).collect())
        .collect();
    serde_json::json!({
        "tip": v3(&tip),
        "tail": v3(&tail),
        "centre": v3(&centre),
        "normal": v3(&normal),
        "tip_tangent": v3(&tangent),
        "tip_covariance": cov,
        "tip_source": format!("{:?}", est.tip_source),
        "tip_confidence": est.tip_confidence,
        "rms_m": est.quality.rms,
        "visible_arc_rad": est.quality.visible_arc,
    })
}

fn draw_overlay(
    image: &mts_hal::Image,
    cam: &mts_hal::CameraModel,
    to_cam: &Isometry3<f64>,
    needle: &SutureNeedle,
    est: &NeedleEstimate,
    path: &Path,
) -> Res<()> {
    let mut img = bgr_from_image(image).map_err(|e| e.to_string())?;
    let cv = |e: opencv::Error| e.message;
    let pts: Vector<Point> = needle
        .sample(120)
        .iter()
        .filter_map(|p| cam.project(&(to_cam * (est.needle_in_left * p))))
        .map(|q| Point::new(q.x.round() as i32, q.y.round() as i32))
        .collect();
    let mut polys: Vector<Vector<Point>> = Vector::new();
    polys.push(pts);
    imgproc::polylines(
        &mut img,
        &polys,
        false,
        Scalar::new(0.0, 255.0, 0.0, 0.0),
        1,
        imgproc::LINE_AA,
        0,
    )
    .map_err(cv)?;
    for (pose, colour) in [
        (est.tip_in_left, Scalar::new(0.0, 0.0, 255.0, 0.0)),
        (est.suture_end_in_left, Scalar::new(255.0, 0.0, 0.0, 0.0)),
    ] {
        if let Some(q) = cam.project(&(to_cam * (pose * Point3::origin()))) {
            let c = Point::new(q.x.round() as i32, q.y.round() as i32);
            imgproc::circle(&mut img, c, 6, colour, 2, imgproc::LINE_AA, 0).map_err(cv)?;
        }
    }
    let p = path.to_str().ok_or("non-UTF-8 path")?;
    imgcodecs::imwrite(p, &img, &Vector::new()).map_err(cv)?;
    Ok(())
}

/// The image size of the source's views, for calibration files that do not say it.
fn source_size(a: &Args) -> Option<(u32, u32)> {
    match (&a.pairs, &a.video) {
        (Some(dir), _) => {
            let rec = Recording::open(dir).ok()?;
            let img = read_image(&rec.pairs.first()?.left).ok()?;
            Some((img.width, img.height))
        }
        (None, Some(v)) => VideoCamera::probe_size(&stereo_video(v)?).ok(),
        _ => None,
    }
}

fn stereo_video(v: &[String]) -> Option<StereoVideo> {
    match v {
        [one] => Some(StereoVideo::SideBySide(VideoSource::parse(one))),
        [l, r] => Some(StereoVideo::Pair {
            left: VideoSource::parse(l),
            right: VideoSource::parse(r),
        }),
        _ => None,
    }
}

fn calibration(a: &Args) -> Res<StereoCalibration> {
    if let (Some(l), Some(r)) = (&a.ros_left, &a.ros_right) {
        return load_ros_pair(l, r).map_err(|e| e.to_string());
    }
    let Some(c) = &a.calib else {
        return Err("give --calib FILE or --ros-left/--ros-right".into());
    };
    let units = match a.units.as_str() {
        "auto" => Units::Auto,
        "m" => Units::Metres,
        "mm" => Units::Millimetres,
        u => return Err(format!("--units {u}: auto, m or mm")),
    };
    load_opencv_stereo(c, units, source_size(a)).map_err(|e| format!("{}: {e}", c.display()))
}

/// The folder or video as a camera, and how to name the pair just captured.
enum Source {
    Folder(FolderCamera),
    Video(VideoCamera),
}

impl Source {
    fn capture(&mut self, frame: &mut StereoFrame) -> Result<(), CameraError> {
        match self {
            Source::Folder(c) => c.capture_into(frame),
            Source::Video(c) => c.capture_into(frame),
        }
    }

    fn name(&self, index: u64) -> String {
        match self {
            Source::Folder(c) => c.last_name().unwrap_or_default().to_owned(),
            Source::Video(_) => format!("{index:06}"),
        }
    }
}

fn run(a: &Args) -> Res<()> {
    let cal = calibration(a)?;
    let mut source = match (&a.pairs, &a.video) {
        (Some(dir), _) => Source::Folder(
            FolderCamera::open(dir, cal.clone())
                .map_err(|e| e.to_string())?
                .with_fps(a.fps),
        ),
        (None, Some(v)) => {
            let video = stereo_video(v).ok_or("--video takes one or two sources")?;
            Source::Video(VideoCamera::open(&video, cal.clone()).map_err(|e| e.to_string())?)
        }
        (None, None) => return Err("give --pairs DIR or --video SOURCE [RIGHT]".into()),
    };
    // the needle given, or the catalogue's candidates
    let candidates: Vec<(String, SutureNeedle)> = match a.radius_mm {
        Some(r) => vec![(
            "given".into(),
            SutureNeedle {
                radius: r * 1e-3,
                wire_diameter: a.wire_mm * 1e-3,
                arc_angle: a.arc_fraction.unwrap_or(0.375) * std::f64::consts::TAU,
            },
        )],
        None => common_needles()
            .into_iter()
            .filter(|c| {
                a.arc_fraction
                    .is_none_or(|f| (c.needle.arc_angle - f * std::f64::consts::TAU).abs() < 1e-6)
            })
            .map(|c| (c.name.to_owned(), c.needle))
            .collect(),
    };
    if candidates.is_empty() {
        return Err("no catalogue needle has that --arc-fraction".into());
    }
    let needles: Vec<SutureNeedle> = candidates.iter().map(|c| c.1).collect();
    let config = TrackerConfig::default();
    // the tracker kept from pair to pair with --track, and its needle's index
    let mut kept: Option<(usize, Tracker)> = None;
    if let Some(o) = &a.overlay {
        std::fs::create_dir_all(o).map_err(|e| format!("{}: {e}", o.display()))?;
    }
    let priors = match &a.priors {
        Some(p) => read_priors(p)?,
        None => Default::default(),
    };
    let mut frame = StereoFrame::default();
    for i in 0.. {
        if a.frames.is_some_and(|n| i >= n) {
            break;
        }
        let captured = source.capture(&mut frame);
        if let Err(CameraError::EndOfStream { .. }) = captured {
            break;
        }
        let name = source.name(i);
        let mut line = serde_json::json!({ "pair": name });
        match captured {
            Err(e) => line["error"] = e.to_string().into(),
            Ok(()) => {
                line["timestamp_s"] = frame.timestamp.as_secs_f64().into();
                let prior = priors.get(&name);
                let result = match &mut kept {
                    Some((k, tr)) if a.track => tr.update(&frame, prior).map(|e| (*k, e)),
                    _ if prior.is_some() => {
                        // a given prior: the given needle (the file's predictions are of it)
                        let mut tr = Tracker::new(cal.clone(), needles[0], config.clone())
                            .map_err(|e| e.to_string())?;
                        let r = tr.update(&frame, prior).map(|e| (0, e));
                        kept = Some((0, tr));
                        r
                    }
                    _ => match choose_needle(&cal, &frame, &needles, &config) {
                        Ok(c) => {
                            let out = (c.index, c.estimate);
                            kept = Some((c.index, c.tracker));
                            Ok(out)
                        }
                        Err(ChooseNeedleError::Track(e)) => Err(e),
                        Err(e) => return Err(e.to_string()),
                    },
                };
                match result {
                    Ok((k, est)) => {
                        let needle = needles[k];
                        if let serde_json::Value::Object(m) = pose_json(&est) {
                            for (key, v) in m {
                                line[key] = v;
                            }
                        }
                        line["needle"] = serde_json::json!({
                            "name": candidates[k].0,
                            "radius_m": needle.radius,
                            "arc_fraction": needle.arc_angle / std::f64::consts::TAU,
                            "wire_m": needle.wire_diameter,
                        });
                        if let Some(o) = &a.overlay {
                            draw_overlay(
                                &frame.left,
                                &cal.left,
                                &Isometry3::identity(),
                                &needle,
                                &est,
                                &o.join(format!("{name}_left.png")),
                            )?;
                            draw_overlay(
                                &frame.right,
                                &cal.right,
                                &cal.left_in_right,
                                &needle,
                                &est,
                                &o.join(format!("{name}_right.png")),
                            )?;
                        }
                    }
                    Err(e) => line["error"] = e.to_string().into(),
                }
            }
        }
        println!("{line}");
    }
    Ok(())
}

fn main() -> ExitCode {
    let a = Args::parse();
    match run(&a) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("needle-track: {e}");
            ExitCode::FAILURE
        }
    }
}
