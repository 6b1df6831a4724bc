//! Tracker accuracy and time on stereo frames from any renderer (or cameras) written to a
//! directory, e.g. by `cargo run --release -p hil-tests --features tracking --example
//! tracking_table -- dump DIR 30`:
//!
//! `cargo run --release -p needle-tracker --example frames_accuracy -- DIR`
//!
//! * `DIR/calibration.txt`: line 1 the left camera, line 2 the right (`width height fx fy cx cy
//!   k1 k2 p1 p2 k3`), line 3 `left_in_right` (`tx ty tz qx qy qz qw`, metres);
//! * `DIR/cases.txt`: one line per frame pair: `file occlusion truth prior` with `truth` and
//!   `prior` the needle frame `N` in the left camera as `tx ty tz qx qy qz qw` (`truth` is only
//!   used to score);
//! * `DIR/<file>`: the left then the right image, RGB8, row major.
//!
//! Prints per occlusion level the tracked count, the median / p90 tip errors, and the median
//! time of `Tracker::update` per pair.

use mts_hal::{
    CameraModel, Distortion, Image, Intrinsics, StereoCalibration, StereoFrame, SutureNeedle,
};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use needle_tracker::{Prior, Tracker, TrackerConfig};
use std::collections::BTreeMap;
use std::time::Duration;

type Res<T> = Result<T, Box<dyn std::error::Error>>;

/// CPU time of this process (all threads, OpenCV's too), s: the machine may be shared, so wall
/// time includes waiting.
fn thread_cpu() -> f64 {
    cpu_time::ProcessTime::now().as_duration().as_secs_f64()
}

fn nums(line: &str) -> Res<Vec<f64>> {
    Ok(line
        .split_whitespace()
        .map(str::parse::<f64>)
        .collect::<Result<_, _>>()?)
}

fn camera(v: &[f64]) -> Res<CameraModel> {
    if v.len() != 11 {
        return Err("a camera line has 11 numbers".into());
    }
    Ok(CameraModel {
        intrinsics: Intrinsics {
            width: v[0] as u32,
            height: v[1] as u32,
            fx: v[2],
            fy: v[3],
            cx: v[4],
            cy: v[5],
        },
        distortion: Distortion {
            k1: v[6],
            k2: v[7],
            p1: v[8],
            p2: v[9],
            k3: v[10],
        },
    })
}

fn iso(v: &[f64]) -> Res<Isometry3<f64>> {
    if v.len() != 7 {
        return Err("a pose has 7 numbers".into());
    }
    Ok(Isometry3::from_parts(
        Translation3::new(v[0], v[1], v[2]),
        UnitQuaternion::from_quaternion(Quaternion::new(v[6], v[3], v[4], v[5])),
    ))
}

fn quantile(v: &mut [f64], q: f64) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() as f64 * q) as usize).min(v.len() - 1)]
}

fn main() -> Res<()> {
    let dir = std::path::PathBuf::from(
        std::env::args()
            .nth(1)
            .ok_or("usage: frames_accuracy DIR [sigma_m=0.004]")?,
    );
    let sigma: f64 = std::env::args()
        .nth(2)
        .and_then(|a| a.parse().ok())
        .unwrap_or(0.004);
    let verbose = std::env::var_os("VERBOSE").is_some();
    let cal_text = std::fs::read_to_string(dir.join("calibration.txt"))?;
    let lines: Vec<&str> = cal_text.lines().collect();
    if lines.len() < 3 {
        return Err("calibration.txt needs 3 lines".into());
    }
    let cal = StereoCalibration {
        left: camera(&nums(lines[0])?)?,
        right: camera(&nums(lines[1])?)?,
        left_in_right: iso(&nums(lines[2])?)?,
        registrations: vec![],
    };
    let needle = SutureNeedle::default();
    // occlusion → (tried, pos errors, angle errors, seconds)
    type Row = (usize, Vec<f64>, Vec<f64>, Vec<f64>, Vec<f64>);
    let mut rows: BTreeMap<String, Row> = BTreeMap::new();
    let (w, h) = (cal.left.intrinsics.width, cal.left.intrinsics.height);
    for line in std::fs::read_to_string(dir.join("cases.txt"))?.lines() {
        let mut it = line.split_whitespace();
        let (Some(file), Some(occ)) = (it.next(), it.next()) else {
            continue;
        };
        let rest: Vec<&str> = it.collect();
        let v = nums(&rest.join(" "))?;
        if v.len() != 14 {
            return Err(format!("{file}: expected 14 numbers").into());
        }
        let (truth, prior) = (iso(&v[..7])?, iso(&v[7..])?);
        let bytes = std::fs::read(dir.join(file))?;
        let n = (w * h * 3) as usize;
        if bytes.len() != 2 * n {
            return Err(format!("{file}: {} bytes, expected {}", bytes.len(), 2 * n).into());
        }
        let frame = StereoFrame {
            left: Image {
                width: w,
                height: h,
                data: bytes[..n].to_vec(),
            },
            right: Image {
                width: w,
                height: h,
                data: bytes[n..].to_vec(),
            },
            timestamp: Duration::ZERO,
        };
        let mut tracker = Tracker::new(cal.clone(), needle, TrackerConfig::default())?;
        let p = Prior::Needle {
            needle_in_left: prior,
            position_sigma: sigma,
        };
        let (t0, c0) = (std::time::Instant::now(), thread_cpu());
        let r = tracker.update(&frame, Some(&p));
        let dt = t0.elapsed().as_secs_f64();
        let dc = thread_cpu() - c0;
        let row = rows.entry(occ.to_string()).or_default();
        row.0 += 1;
        row.3.push(dt);
        row.4.push(dc);
        let tt = truth * needle.tip_in_needle();
        match r {
            Ok(est) => {
                let e = (est.tip_in_left.translation.vector - tt.translation.vector).norm();
                let a = est.tip_in_left.rotation.angle_to(&tt.rotation).to_degrees();
                if verbose {
                    // error in the true tip frame: x tangent, y toward the centre, z normal
                    let d = tt.rotation.inverse()
                        * (est.tip_in_left.translation.vector - tt.translation.vector);
                    let r = (tt.rotation.inverse() * est.tip_in_left.rotation).scaled_axis();
                    let ts = truth * needle.suture_end_in_needle();
                    let ds = ts.rotation.inverse()
                        * (est.suture_end_in_left.translation.vector - ts.translation.vector);
                    println!(
                        "{file} occ {occ}: {:.3} mm {:.2}°  d(t,c,n) mm {:6.3} {:6.3} {:6.3}  rot(t,c,n)° {:6.2} {:6.2} {:6.2}  vis {:.3} suture-end along {:6.3}",
                        e * 1e3,
                        a,
                        d.x * 1e3,
                        d.y * 1e3,
                        d.z * 1e3,
                        r.x.to_degrees(),
                        r.y.to_degrees(),
                        r.z.to_degrees(),
                        est.quality.visible_arc,
                        ds.x * 1e3
                    );
                }
                row.1.push(e * 1e3);
                row.2.push(a);
            }
            Err(e) => {
                if verbose {
                    println!("{file} occ {occ}: {e}");
                }
            }
        }
    }
    println!(
        "{:>9} {:>9} {:>10} {:>8} {:>9} {:>7} {:>12} {:>12}",
        "occluded",
        "tracked",
        "median mm",
        "p90 mm",
        "median °",
        "p90 °",
        "wall ms med",
        "cpu ms med"
    );
    for (occ, (tried, mut pos, mut ang, mut secs, mut cpu)) in rows {
        println!(
            "{:>9} {:>5}/{:<3} {:10.3} {:8.3} {:9.2} {:7.2} {:12.2} {:12.2}",
            occ,
            pos.len(),
            tried,
            quantile(&mut pos, 0.5),
            quantile(&mut pos, 0.9),
            quantile(&mut ang, 0.5),
            quantile(&mut ang, 0.9),
            quantile(&mut secs, 0.5) * 1e3,
            quantile(&mut cpu, 0.5) * 1e3
        );
    }
    Ok(())
}
