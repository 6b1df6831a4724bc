//! `needle-track`: the needle's pose in every stereo pair of a folder, as JSON lines.
//!
//! ```text
//! needle-track --calib stereo.yml --pairs DIR [--radius-mm 16.55 --arc-fraction 0.375]
//!              [--overlay OUT] [--track] > poses.jsonl
//! needle-track --ros-left left.yaml --ros-right right.yaml --pairs DIR ...
//! ```
//!
//! **Pairs**: `DIR/<name>_left.<ext>` with `DIR/<name>_right.<ext>`, or `DIR/left/<name>.<ext>`
//! with `DIR/right/<name>.<ext>` (`ext` png, jpg or jpeg), taken in the order of `<name>`. Time
//! stamps from `DIR/timestamps.txt` (`<name> <seconds>` a line) if present, else the pair's index
//! over `--fps`.
//!
//! **Calibration**: OpenCV `stereoCalibrate` YAML/XML (`--calib`, `T` in metres or millimetres:
//! `--units`) or a ROS `camera_info` pair; see `needle_tracker::calib_file`.
//!
//! **Output**, one JSON object a pair: `pair`, `timestamp_s`, and either `error` or, in the left
//! camera frame (OpenCV axes, metres), `tip`, `tail` (the suture end `N_S`), `centre`,
//! `normal` (the needle frame's `z`), `tip_tangent` (the direction the tip moves when driven),
//! `tip_covariance` (6 × 6, `(δp, δθ)`, m² and rad²), `tip_source` (`Image`, `Filter` or
//! `Unresolved`), `tip_confidence` (probability the tip is the tip), `rms_m`, `visible_arc_rad`.
//! Each pair is a cold start unless `--track` (then the filter's track is the prior of the next).
//! `--overlay OUT` writes `OUT/<name>_left.png` and `_right.png` with the fitted arc (green), the
//! tip (red) and the suture end (blue) drawn.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use clap::Parser;
use mts_hal::{Image, StereoCalibration, StereoFrame, SutureNeedle};
use nalgebra::{Isometry3, Point3, Vector3};
use needle_tracker::calib_file::{load_opencv_stereo, load_ros_pair, Units};
use needle_tracker::{NeedleEstimate, Tracker, TrackerConfig};
use opencv::core::{Mat, Point, Scalar, Vector};
use opencv::prelude::*;
use opencv::{imgcodecs, imgproc};

#[derive(Parser, Debug)]
#[command(
    name = "needle-track",
    about = "Stereo needle poses of a folder of image pairs, as JSON lines"
)]
struct Args {
    /// Folder of stereo pairs (see the naming in the docs).
    #[arg(long)]
    pairs: PathBuf,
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
    /// Needle radius, mm (default: the report's 39 mm 3/8 needle, 16.55 mm).
    #[arg(long)]
    radius_mm: Option<f64>,
    /// Fraction of a circle the needle spans.
    #[arg(long, default_value_t = 0.375)]
    arc_fraction: f64,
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
}

type Res<T> = Result<T, String>;

fn read_rgb(path: &Path) -> Res<(Image, Mat)> {
    let p = path.to_str().ok_or("non-UTF-8 path")?;
    let bgr =
        imgcodecs::imread(p, imgcodecs::IMREAD_COLOR).map_err(|e| format!("{p}: {}", e.message))?;
    if bgr.empty() {
        return Err(format!("{p}: not an image OpenCV can read"));
    }
    let (w, h) = (bgr.cols() as u32, bgr.rows() as u32);
    let mut data = Vec::with_capacity((w * h * 3) as usize);
    let cont = bgr.try_clone().map_err(|e| e.message)?;
    for px in cont.data_bytes().map_err(|e| e.message)?.chunks_exact(3) {
        data.extend_from_slice(&[px[2], px[1], px[0]]);
    }
    Ok((
        Image {
            width: w,
            height: h,
            data,
        },
        bgr,
    ))
}

/// `(name, left, right)` of every pair in `dir`, sorted by name.
fn find_pairs(dir: &Path) -> Res<Vec<(String, PathBuf, PathBuf)>> {
    let is_img = |p: &Path| {
        p.extension()
            .and_then(|e| e.to_str())
            .is_some_and(|e| matches!(e.to_ascii_lowercase().as_str(), "png" | "jpg" | "jpeg"))
    };
    let list = |d: &Path| -> Res<Vec<PathBuf>> {
        let rd = std::fs::read_dir(d).map_err(|e| format!("{}: {e}", d.display()))?;
        Ok(rd
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| is_img(p))
            .collect())
    };
    let mut out = BTreeMap::new();
    if dir.join("left").is_dir() && dir.join("right").is_dir() {
        let rights: BTreeMap<String, PathBuf> = list(&dir.join("right"))?
            .into_iter()
            .filter_map(|p| Some((p.file_stem()?.to_str()?.to_owned(), p)))
            .collect();
        for l in list(&dir.join("left"))? {
            let Some(stem) = l.file_stem().and_then(|s| s.to_str()).map(str::to_owned) else {
                continue;
            };
            if let Some(r) = rights.get(&stem) {
                out.insert(stem, (l, r.clone()));
            }
        }
    } else {
        let files = list(dir)?;
        for l in &files {
            let Some(stem) = l.file_stem().and_then(|s| s.to_str()) else {
                continue;
            };
            let Some(name) = stem.strip_suffix("_left") else {
                continue;
            };
            if let Some(r) = files
                .iter()
                .find(|r| r.file_stem().and_then(|s| s.to_str()) == Some(&format!("{name}_right")))
            {
                out.insert(name.to_owned(), (l.clone(), r.clone()));
            }
        }
    }
    if out.is_empty() {
        return Err(format!(
            "{}: no pairs (<name>_left.png + <name>_right.png, or left/ and right/)",
            dir.display()
        ));
    }
    Ok(out.into_iter().map(|(n, (l, r))| (n, l, r)).collect())
}

fn timestamps(dir: &Path) -> Res<BTreeMap<String, f64>> {
    let p = dir.join("timestamps.txt");
    let Ok(text) = std::fs::read_to_string(&p) else {
        return Ok(BTreeMap::new());
    };
    let mut m = BTreeMap::new();
    for (i, line) in text.lines().enumerate() {
        let mut it = line.split_whitespace();
        let (Some(n), Some(t)) = (it.next(), it.next()) else {
            continue;
        };
        let t: f64 = t
            .parse()
            .map_err(|_| format!("{}:{}: `{t}` is not seconds", p.display(), i + 1))?;
        m.insert(n.to_owned(), t);
    }
    Ok(m)
}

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
    bgr: &Mat,
    cam: &mts_hal::CameraModel,
    to_cam: &Isometry3<f64>,
    needle: &SutureNeedle,
    est: &NeedleEstimate,
    path: &Path,
) -> Res<()> {
    let mut img = bgr.try_clone().map_err(|e| e.message)?;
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

fn calibration(a: &Args, first: &Path) -> Res<StereoCalibration> {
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
    // the image size from the first image, for files that do not say it
    let size = read_rgb(first).ok().map(|(i, _)| (i.width, i.height));
    load_opencv_stereo(c, units, size).map_err(|e| format!("{}: {e}", c.display()))
}

fn run(a: &Args) -> Res<()> {
    let pairs = find_pairs(&a.pairs)?;
    let stamps = timestamps(&a.pairs)?;
    let cal = calibration(a, &pairs[0].1)?;
    let default = SutureNeedle::default();
    let radius = a.radius_mm.map_or(default.radius, |r| r * 1e-3);
    let needle = SutureNeedle {
        radius,
        wire_diameter: a.wire_mm * 1e-3,
        arc_angle: a.arc_fraction * std::f64::consts::TAU,
    };
    let make =
        || Tracker::new(cal.clone(), needle, TrackerConfig::default()).map_err(|e| e.to_string());
    let mut tracker = make()?;
    if let Some(o) = &a.overlay {
        std::fs::create_dir_all(o).map_err(|e| format!("{}: {e}", o.display()))?;
    }
    for (i, (name, l, r)) in pairs.iter().enumerate() {
        let t = stamps
            .get(name)
            .copied()
            .unwrap_or(i as f64 / a.fps.max(1e-9));
        let mut line = serde_json::json!({ "pair": name, "timestamp_s": t });
        let images = read_rgb(l).and_then(|x| Ok((x, read_rgb(r)?)));
        match images {
            Err(e) => line["error"] = e.into(),
            Ok(((li, lm), (ri, rm))) => {
                if !a.track {
                    tracker = make()?;
                }
                let frame = StereoFrame {
                    left: li,
                    right: ri,
                    timestamp: std::time::Duration::from_secs_f64(t.max(0.0)),
                };
                match tracker.update(&frame, None) {
                    Ok(est) => {
                        if let serde_json::Value::Object(m) = pose_json(&est) {
                            for (k, v) in m {
                                line[k] = v;
                            }
                        }
                        if let Some(o) = &a.overlay {
                            draw_overlay(
                                &lm,
                                &cal.left,
                                &Isometry3::identity(),
                                &needle,
                                &est,
                                &o.join(format!("{name}_left.png")),
                            )?;
                            draw_overlay(
                                &rm,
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
