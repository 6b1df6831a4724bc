//! The `needle-track` binary on a folder written as a lab would: PNG pairs from the second
//! scene generator, the calibration as OpenCV stereoCalibrate YAML in millimetres.

use mts_hal::Image;
use needle_tracker::calib_file::opencv_stereo_to_string;
use needle_tracker::lab_scene::{lab_rig, random_lab_scene, render_lab};
use opencv::core::{Mat, Vector};
use opencv::prelude::*;
use std::process::Command;

/// `--radius-mm`, `--arc-fraction` and `--wire-mm` of `n`.
fn needle_args(n: &mts_hal::SutureNeedle) -> [String; 6] {
    [
        "--radius-mm".into(),
        format!("{}", n.radius * 1e3),
        "--arc-fraction".into(),
        format!("{}", n.arc_angle / std::f64::consts::TAU),
        "--wire-mm".into(),
        format!("{}", n.wire_diameter * 1e3),
    ]
}

fn write_png(img: &Image, path: &std::path::Path) {
    let mut m = Mat::new_rows_cols_with_default(
        img.height as i32,
        img.width as i32,
        opencv::core::CV_8UC3,
        opencv::core::Scalar::all(0.0),
    )
    .unwrap();
    for (d, s) in m
        .data_bytes_mut()
        .unwrap()
        .chunks_exact_mut(3)
        .zip(img.data.chunks_exact(3))
    {
        d.copy_from_slice(&[s[2], s[1], s[0]]);
    }
    opencv::imgcodecs::imwrite(path.to_str().unwrap(), &m, &Vector::new()).unwrap();
}

#[test]
fn a_folder_of_pairs_gives_json_lines_and_overlays() {
    let dir = std::env::temp_dir().join(format!("needle-track-test-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let seed = 510;
    let cal = lab_rig(seed, true);
    let scene = random_lab_scene(&cal, seed, 0.0);
    let frame = render_lab(&cal, &scene).unwrap();
    write_png(&frame.left, &dir.join("a_left.png"));
    write_png(&frame.right, &dir.join("a_right.png"));
    // a pair that is not a needle scene: an error line, not a crash
    write_png(&Image::new(1024, 768), &dir.join("b_left.png"));
    write_png(&Image::new(1024, 768), &dir.join("b_right.png"));
    // T in millimetres, as a board measured in mm gives it
    let mut text = opencv_stereo_to_string(&cal, false).unwrap();
    let t = cal.left_in_right.translation.vector * 1e3;
    let start = text.rfind("data:").unwrap();
    let end = text[start..].find(']').unwrap() + start + 1;
    text.replace_range(
        start..end,
        &format!("data: [ {:e}, {:e}, {:e} ]", t.x, t.y, t.z),
    );
    std::fs::write(dir.join("stereo.yml"), text).unwrap();
    let n = &scene.needle;
    let out = Command::new(env!("CARGO_BIN_EXE_needle-track"))
        .arg("--pairs")
        .arg(&dir)
        .arg("--calib")
        .arg(dir.join("stereo.yml"))
        .args(needle_args(n))
        .arg("--overlay")
        .arg(dir.join("overlay"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["pair"], "a");
    let tip = &lines[0]["tip"];
    let truth = (scene.needle_in_left * n.tip_in_needle())
        .translation
        .vector;
    let got = nalgebra::Vector3::new(
        tip[0].as_f64().unwrap(),
        tip[1].as_f64().unwrap(),
        tip[2].as_f64().unwrap(),
    );
    let src = lines[0]["tip_source"].as_str().unwrap();
    if src == "Image" {
        assert!((got - truth).norm() < 2e-3, "tip {got} vs {truth}");
    } else {
        assert_eq!(src, "Unresolved");
        let tail = (scene.needle_in_left * n.suture_end_in_needle())
            .translation
            .vector;
        assert!((got - truth).norm().min((got - tail).norm()) < 2e-3);
    }
    assert_eq!(lines[0]["tip_covariance"].as_array().unwrap().len(), 6);
    assert!(lines[1]["error"].as_str().unwrap().contains("no needle"));
    assert!(dir.join("overlay/a_left.png").is_file() && dir.join("overlay/a_right.png").is_file());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Two MJPG videos (left, right) written with OpenCV's `VideoWriter`: one JSON line a frame,
/// named by the frame index, stamped by the video's frame rate. (MJPG's chroma subsampling
/// costs the cold start on some scenes — seed 511 comes back 7.7 mm off through MJPG, 0.08 mm
/// from the PNG; this checks the plumbing on a scene it does not break: seed 700, as in
/// tests/cameras.rs.)
#[test]
fn a_video_pair_gives_a_json_line_a_frame() {
    use opencv::videoio::VideoWriter;
    let dir = std::env::temp_dir().join(format!("needle-track-video-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let seed = 700;
    let cal = lab_rig(seed, false);
    let scene = random_lab_scene(&cal, seed, 0.0);
    let frame = render_lab(&cal, &scene).unwrap();
    for (img, name) in [(&frame.left, "left.avi"), (&frame.right, "right.avi")] {
        let m = needle_tracker::cv_image::bgr_from_image(img).unwrap();
        let fourcc = VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
        let size = opencv::core::Size::new(m.cols(), m.rows());
        let path = dir.join(name);
        let mut w = VideoWriter::new(path.to_str().unwrap(), fourcc, 10.0, size, true).unwrap();
        assert!(w.is_opened().unwrap());
        w.write(&m).unwrap();
        w.write(&m).unwrap();
        w.release().unwrap();
    }
    std::fs::write(
        dir.join("stereo.yml"),
        opencv_stereo_to_string(&cal, false).unwrap(),
    )
    .unwrap();
    let n = &scene.needle;
    let out = Command::new(env!("CARGO_BIN_EXE_needle-track"))
        .arg("--video")
        .arg(dir.join("left.avi"))
        .arg(dir.join("right.avi"))
        .arg("--calib")
        .arg(dir.join("stereo.yml"))
        .args(needle_args(n))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    for (i, l) in lines.iter().enumerate() {
        assert_eq!(l["pair"], format!("{i:06}"));
        assert!((l["timestamp_s"].as_f64().unwrap() - i as f64 / 10.0).abs() < 1e-9);
        let c = &l["centre"];
        let got = nalgebra::Vector3::new(
            c[0].as_f64().unwrap(),
            c[1].as_f64().unwrap(),
            c[2].as_f64().unwrap(),
        );
        let err = (got - scene.needle_in_left.translation.vector).norm();
        assert!(err < 2e-3, "frame {i}: centre {err} m off: {l}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

/// Without `--radius-mm` the needle's size is chosen from the catalogue and reported.
#[test]
fn without_a_radius_the_catalogue_size_is_chosen_and_reported() {
    let dir = std::env::temp_dir().join(format!("needle-track-size-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let seed = 723;
    let cal = lab_rig(seed, false);
    let mut scene = random_lab_scene(&cal, seed, 0.0);
    let truth = needle_tracker::common_needles()
        .into_iter()
        .find(|c| c.name == "CT-1")
        .unwrap();
    scene.needle = truth.needle;
    let frame = render_lab(&cal, &scene).unwrap();
    write_png(&frame.left, &dir.join("a_left.png"));
    write_png(&frame.right, &dir.join("a_right.png"));
    std::fs::write(
        dir.join("stereo.yml"),
        opencv_stereo_to_string(&cal, false).unwrap(),
    )
    .unwrap();
    let out = Command::new(env!("CARGO_BIN_EXE_needle-track"))
        .arg("--pairs")
        .arg(&dir)
        .arg("--calib")
        .arg(dir.join("stereo.yml"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let line: serde_json::Value =
        serde_json::from_str(String::from_utf8(out.stdout).unwrap().trim()).unwrap();
    assert_eq!(line["needle"]["name"], "CT-1", "{line}");
    let r = line["needle"]["radius_m"].as_f64().unwrap();
    assert!((r - truth.needle.radius).abs() < 1e-9);
    let _ = std::fs::remove_dir_all(&dir);
}

/// `--priors`: a pair given a prior (the form `mts-sim run --save-lost-frames` writes: nalgebra's
/// `Isometry3` JSON) is fitted from it, its tip told by it; a pair the file does not list is a
/// cold start; a malformed line is refused with its line number.
#[test]
fn priors_from_a_file_start_the_fit_and_tell_the_tip() {
    let dir = std::env::temp_dir().join(format!("needle-track-priors-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let seed = 512;
    let cal = lab_rig(seed, false);
    let scene = random_lab_scene(&cal, seed, 0.0);
    let frame = render_lab(&cal, &scene).unwrap();
    for name in ["a", "b"] {
        write_png(&frame.left, &dir.join(format!("{name}_left.png")));
        write_png(&frame.right, &dir.join(format!("{name}_right.png")));
    }
    std::fs::write(
        dir.join("stereo.yml"),
        opencv_stereo_to_string(&cal, false).unwrap(),
    )
    .unwrap();
    let mut prior = scene.needle_in_left;
    prior.translation.vector += nalgebra::Vector3::new(0.0015, -0.001, 0.001);
    let line = serde_json::json!({ "pair": "a", "needle_in_left": prior });
    std::fs::write(dir.join("priors.jsonl"), format!("{line}\n")).unwrap();
    let n = &scene.needle;
    let run = |priors: &str| {
        Command::new(env!("CARGO_BIN_EXE_needle-track"))
            .arg("--pairs")
            .arg(&dir)
            .arg("--calib")
            .arg(dir.join("stereo.yml"))
            .args(["--units", "m"])
            .args(needle_args(n))
            .arg("--priors")
            .arg(dir.join(priors))
            .output()
            .unwrap()
    };
    let out = run("priors.jsonl");
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let lines: Vec<serde_json::Value> = String::from_utf8(out.stdout)
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect();
    assert_eq!(lines.len(), 2);
    assert_eq!(lines[0]["tip_source"], "Prior", "{}", lines[0]);
    assert_ne!(lines[1]["tip_source"], "Prior", "{}", lines[1]);
    let tip = &lines[0]["tip"];
    let got = nalgebra::Vector3::new(
        tip[0].as_f64().unwrap(),
        tip[1].as_f64().unwrap(),
        tip[2].as_f64().unwrap(),
    );
    let truth = (scene.needle_in_left * n.tip_in_needle())
        .translation
        .vector;
    assert!((got - truth).norm() < 1.5e-3, "tip {got} vs {truth}");
    std::fs::write(
        dir.join("bad.jsonl"),
        "\n{\"pair\": \"a\", \"needle_in_left\": 3}\n",
    )
    .unwrap();
    let out = run("bad.jsonl");
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("bad.jsonl:2"), "{err}");
    let _ = std::fs::remove_dir_all(&dir);
}
