//! The cameras of `needle_tracker::camera` on real files: a folder of PNG pairs written here, and
//! MJPG `.avi` videos written here with OpenCV's `VideoWriter` (side by side, and a pair). No
//! device is needed; a device index that does not exist must be a typed error.

use mts_hal::{ErrorKind, Image, StereoCalibration, StereoCamera, StereoFrame};
use needle_tracker::camera::{CameraError, FolderCamera, StereoVideo, VideoCamera, VideoSource};
use needle_tracker::cv_image::{bgr_from_image, write_image};
use needle_tracker::lab_scene::{lab_rig, random_lab_scene, render_lab};
use needle_tracker::{Tracker, TrackerConfig};
use opencv::core::{Mat, Size};
use opencv::prelude::*;
use opencv::videoio::VideoWriter;
use std::path::{Path, PathBuf};
use std::time::Duration;

fn temp(name: &str) -> PathBuf {
    let d = std::env::temp_dir().join(format!("mts-cameras-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// Three lab_scene frames of one rig (seed 700.., not used for tuning).
fn frames() -> (
    StereoCalibration,
    Vec<StereoFrame>,
    Vec<mts_hal::SutureNeedle>,
) {
    let cal = lab_rig(700, false);
    let mut fs = Vec::new();
    let mut needles = Vec::new();
    for s in 700..703 {
        let scene = random_lab_scene(&cal, s, 0.0);
        fs.push(render_lab(&cal, &scene).unwrap());
        needles.push(scene.needle);
    }
    (cal, fs, needles)
}

/// Mean absolute difference per byte.
fn mad(a: &Image, b: &Image) -> f64 {
    assert_eq!((a.width, a.height), (b.width, b.height));
    a.data
        .iter()
        .zip(&b.data)
        .map(|(x, y)| (*x as f64 - *y as f64).abs())
        .sum::<f64>()
        / a.data.len() as f64
}

fn write_video(path: &Path, images: &[Mat], fps: f64) {
    let size = Size::new(images[0].cols(), images[0].rows());
    let fourcc = VideoWriter::fourcc('M', 'J', 'P', 'G').unwrap();
    let mut w = VideoWriter::new(path.to_str().unwrap(), fourcc, fps, size, true).unwrap();
    assert!(w.is_opened().unwrap(), "VideoWriter MJPG");
    for m in images {
        w.write(m).unwrap();
    }
    w.release().unwrap();
}

fn side_by_side(f: &StereoFrame) -> Mat {
    let l = bgr_from_image(&f.left).unwrap();
    let r = bgr_from_image(&f.right).unwrap();
    let mut v = opencv::core::Vector::<Mat>::new();
    v.push(l);
    v.push(r);
    let mut out = Mat::default();
    opencv::core::hconcat(&v, &mut out).unwrap();
    out
}

#[test]
fn a_recorded_folder_plays_back_with_its_timestamps_then_ends() {
    let (cal, fs, _) = frames();
    let d = temp("folder");
    for (i, f) in fs.iter().enumerate() {
        write_image(&d.join(format!("{i:03}_left.png")), &f.left).unwrap();
        write_image(&d.join(format!("{i:03}_right.png")), &f.right).unwrap();
    }
    std::fs::write(d.join("timestamps.txt"), "000 10.0\n001 10.04\n").unwrap();
    let mut cam = FolderCamera::open(&d, cal.clone()).unwrap().with_fps(25.0);
    let mut got = StereoFrame::default();
    for (i, f) in fs.iter().enumerate() {
        cam.capture_into(&mut got).unwrap();
        assert_eq!(got.left, f.left, "pair {i}: PNG is lossless");
        assert_eq!(got.right, f.right);
        assert_eq!(cam.last_name(), Some(format!("{i:03}").as_str()));
    }
    // 002 is not in timestamps.txt: index 2 over 25 frames/s
    assert_eq!(got.timestamp, Duration::from_secs_f64(2.0 / 25.0));
    let e = cam.capture_into(&mut got).unwrap_err();
    assert!(matches!(e, CameraError::EndOfStream { .. }), "{e}");
    assert_eq!(mts_hal::Error::kind(&e), ErrorKind::CommunicationLost);
    cam.rewind();
    assert_eq!(cam.capture().unwrap().timestamp, Duration::from_secs(10));

    // a calibration of another size: the frame is refused, naming the side and both sizes
    let mut small = cal;
    small.left.intrinsics.width -= 2;
    let mut cam = FolderCamera::open(&d, small).unwrap();
    match cam.capture() {
        Err(CameraError::SizeMismatch {
            width, got_width, ..
        }) => {
            assert_eq!(got_width, width + 2)
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn a_side_by_side_video_file_gives_the_two_views_and_the_tracker_finds_the_needle() {
    let (cal, fs, needles) = frames();
    let d = temp("sbs");
    let path = d.join("stereo.avi");
    write_video(
        &path,
        &fs.iter().map(side_by_side).collect::<Vec<_>>(),
        20.0,
    );
    let src = VideoSource::parse(path.to_str().unwrap());
    assert_eq!(src, VideoSource::File(path.clone()));
    let mut cam = VideoCamera::open(&StereoVideo::SideBySide(src), cal.clone()).unwrap();
    let mut got = StereoFrame::default();
    for (i, f) in fs.iter().enumerate() {
        cam.capture_into(&mut got).unwrap();
        assert_eq!(
            (got.left.width, got.left.height),
            (f.left.width, f.left.height)
        );
        // MJPG is lossy: close to the rendered frame, and much closer to its own view than to
        // the other
        let (ll, lr) = (mad(&got.left, &f.left), mad(&got.left, &f.right));
        assert!(
            ll < 4.0 && ll < lr,
            "frame {i}: left/left {ll}, left/right {lr}"
        );
        assert!(mad(&got.right, &f.right) < 4.0, "frame {i}");
        assert_eq!(got.timestamp, Duration::from_secs_f64(i as f64 / 20.0));
    }
    assert!(matches!(
        cam.capture_into(&mut got),
        Err(CameraError::EndOfStream { .. })
    ));

    // the tracker on the decoded frame: the same cold start as on the rendered one
    let mut cam = VideoCamera::open(
        &StereoVideo::SideBySide(VideoSource::File(path)),
        cal.clone(),
    )
    .unwrap();
    let frame = cam.capture().unwrap();
    let scene = random_lab_scene(&cal, 700, 0.0);
    let mut tr = Tracker::new(cal, needles[0], TrackerConfig::default()).unwrap();
    let est = tr
        .update(&frame, None)
        .expect("cold start on the decoded frame");
    let err =
        (est.needle_in_left.translation.vector - scene.needle_in_left.translation.vector).norm();
    assert!(err < 2e-3, "centre {err} m off");
}

#[test]
fn a_video_pair_is_read_in_step_and_a_size_mismatch_is_named() {
    let (cal, fs, _) = frames();
    let d = temp("pair");
    let (lp, rp) = (d.join("left.avi"), d.join("right.avi"));
    let ls: Vec<Mat> = fs
        .iter()
        .map(|f| bgr_from_image(&f.left).unwrap())
        .collect();
    let rs: Vec<Mat> = fs
        .iter()
        .map(|f| bgr_from_image(&f.right).unwrap())
        .collect();
    write_video(&lp, &ls, 30.0);
    write_video(&rp, &rs[..2], 30.0);
    let pair = StereoVideo::Pair {
        left: VideoSource::File(lp.clone()),
        right: VideoSource::File(rp.clone()),
    };
    let mut cam = VideoCamera::open(&pair, cal.clone()).unwrap();
    for f in &fs[..2] {
        let got = cam.capture().unwrap();
        assert!(mad(&got.left, &f.left) < 4.0);
        assert!(mad(&got.right, &f.right) < 4.0);
    }
    // the right file is one frame shorter: the pair ends with it
    assert!(
        matches!(cam.capture(), Err(CameraError::EndOfStream { source_name }) if source_name.contains("right.avi"))
    );

    // a right video of another size than the calibration's
    let small: Vec<Mat> = rs
        .iter()
        .map(|m| {
            let mut s = Mat::default();
            opencv::imgproc::resize_def(m, &mut s, Size::new(m.cols() / 2, m.rows() / 2)).unwrap();
            s
        })
        .collect();
    let sp = d.join("small.avi");
    write_video(&sp, &small, 30.0);
    let mut cam = VideoCamera::open(
        &StereoVideo::Pair {
            left: VideoSource::File(lp),
            right: VideoSource::File(sp),
        },
        cal,
    )
    .unwrap();
    match cam.capture() {
        Err(CameraError::SizeMismatch {
            side,
            width,
            got_width,
            ..
        }) => {
            assert_eq!(side, needle_tracker::Side::Right);
            assert_eq!(got_width, width / 2);
        }
        other => panic!("{other:?}"),
    }
}

#[test]
fn missing_files_and_devices_are_typed_open_errors() {
    let cal = lab_rig(700, false);
    let missing = StereoVideo::SideBySide(VideoSource::File("/nonexistent/stereo.avi".into()));
    match VideoCamera::open(&missing, cal.clone()) {
        Err(e @ CameraError::Open { .. }) => {
            assert!(e.to_string().contains("/nonexistent/stereo.avi"), "{e}");
            assert_eq!(mts_hal::Error::kind(&e), ErrorKind::CommunicationLost);
        }
        other => panic!("{other:?}"),
    }
    let dev = VideoSource::parse("97");
    assert_eq!(dev, VideoSource::Device(97));
    assert!(matches!(
        VideoCamera::open(&StereoVideo::SideBySide(dev), cal.clone()),
        Err(CameraError::Open { .. })
    ));
    // a file that is not a video
    let d = temp("notvideo");
    std::fs::write(d.join("x.avi"), b"not a video").unwrap();
    assert!(matches!(
        VideoCamera::open(
            &StereoVideo::SideBySide(VideoSource::File(d.join("x.avi"))),
            cal
        ),
        Err(CameraError::Open { .. })
    ));
    assert_eq!(
        VideoSource::parse("v4l2src device=/dev/video0 ! videoconvert ! appsink"),
        VideoSource::Pipeline("v4l2src device=/dev/video0 ! videoconvert ! appsink".into())
    );
}
