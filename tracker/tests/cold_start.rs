//! The cold start (no prior) on the second scene generator ([`needle_tracker::lab_scene`]):
//! ground truth is the drawn pose; the tracker is told the needle's size.

use nalgebra::{Isometry3, Vector3};
use needle_tracker::lab_scene::{lab_rig, random_lab_scene, render_lab};
use needle_tracker::{SearchRegion, Segmenter, Side, TipSource, Tracker, TrackerConfig};

/// Seeds 500.. (not among those looked at while developing, 0..40).
#[test]
fn a_needle_is_found_without_a_prior_on_distorted_rotated_rigs() {
    let mut found = 0;
    let mut called = 0;
    let cases = [(500, 0.0), (501, 0.3), (502, 0.6)];
    for &(seed, occ) in &cases {
        let cal = lab_rig(seed, true);
        let scene = random_lab_scene(&cal, seed, occ);
        let frame = render_lab(&cal, &scene).unwrap();
        let mut tr = Tracker::new(cal, scene.needle, TrackerConfig::default()).unwrap();
        let Ok(est) = tr.update(&frame, None) else {
            continue;
        };
        found += 1;
        let truth = scene.needle_in_left;
        let c_err = (est.needle_in_left.translation.vector - truth.translation.vector).norm();
        let n_est = est.needle_in_left.rotation * Vector3::z();
        let n_true = truth.rotation * Vector3::z();
        assert!(c_err < 2e-3, "seed {seed}: centre error {c_err} m");
        assert!(
            n_est.dot(&n_true).abs() > 5f64.to_radians().cos(),
            "seed {seed}: normal off by {}°",
            n_est.dot(&n_true).abs().acos().to_degrees()
        );
        // the end: called from the image (taper, thread) and then right, or flagged
        let tip_true = (truth * scene.needle.tip_in_needle()).translation.vector;
        let tip_err = (est.tip_in_left.translation.vector - tip_true).norm();
        match est.tip_source {
            TipSource::Image => {
                called += 1;
                assert!(
                    est.tip_confidence >= 0.9,
                    "seed {seed}: {}",
                    est.tip_confidence
                );
                assert!(tip_err < 2e-3, "seed {seed}: tip called {tip_err} m off");
            }
            TipSource::Unresolved => assert_eq!(est.tip_confidence, 0.5),
            other => panic!("seed {seed}: tip source {other:?} without a prior"),
        }
    }
    assert!(found >= 2, "only {found} of {} found", cases.len());
    assert!(
        called >= 2,
        "the tip was called in only {called} of {found}"
    );
}

/// Seed 1013, plain rig, 30 % hidden (looked at while writing the rule): the shaft hides the
/// suture end in the right view only, and the left view sees the thread leave it. Before each
/// view was asked whether it sees an end, the right view's "end" there (the shaft's edge: no
/// thread) halved the thread's evidence and the end came back unresolved.
#[test]
fn an_end_hidden_in_one_view_is_read_from_the_other() {
    let seed = 1013;
    let cal = lab_rig(seed, false);
    let scene = random_lab_scene(&cal, seed, 0.3);
    let frame = render_lab(&cal, &scene).unwrap();
    // the premise: needle pixels at the suture end in the left view, none in the right
    let tail = scene.needle_in_left * scene.needle.suture_end_in_needle();
    let tail = nalgebra::Point3::from(tail.translation.vector);
    let cfg = TrackerConfig::default();
    let mut seg = Segmenter::default();
    for (img, side, cam, to, seen) in [
        (
            &frame.left,
            Side::Left,
            &cal.left,
            Isometry3::identity(),
            true,
        ),
        (
            &frame.right,
            Side::Right,
            &cal.right,
            cal.left_in_right,
            false,
        ),
    ] {
        let all = SearchRegion {
            u_min: 0.0,
            v_min: 0.0,
            u_max: img.width as f64,
            v_max: img.height as f64,
        };
        let s = seg
            .segment(img, side, &cfg.segmentation, Some(&all))
            .unwrap();
        let p = cam.project(&(to * tail)).unwrap();
        assert_eq!(s.near_needle(p.x, p.y, 4.0), seen, "{side:?}");
    }
    let mut tr = Tracker::new(cal, scene.needle, cfg).unwrap();
    let est = tr.update(&frame, None).unwrap();
    assert_eq!(est.tip_source, TipSource::Image);
    assert!(est.tip_confidence >= 0.9, "{}", est.tip_confidence);
    let tip_true = (scene.needle_in_left * scene.needle.tip_in_needle())
        .translation
        .vector;
    let err = (est.tip_in_left.translation.vector - tip_true).norm();
    assert!(err < 2e-3, "tip {err} m off");
}
