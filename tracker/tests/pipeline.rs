//! End-to-end tests of the tracker on synthetic stereo scenes drawn with OpenCV (ground truth is
//! the drawn pose, never something the tracker produced).

use mts_hal::{Image, StereoFrame, SutureNeedle};
use nalgebra::{Isometry3, Point3, Translation3, UnitQuaternion, Vector3};
use needle_tracker::synth::{self, Occlusion, Scene};
use needle_tracker::{FilterStatus, Prior, TipSource, TrackError, Tracker, TrackerConfig};

fn tracker() -> Tracker {
    Tracker::new(
        synth::report_rig(),
        SutureNeedle::default(),
        TrackerConfig::default(),
    )
    .unwrap()
}

fn perturbed(truth: &Isometry3<f64>, dx: f64, drot: f64) -> Isometry3<f64> {
    let mut g = *truth;
    g.translation.vector += Vector3::new(dx, -dx / 2.0, dx / 3.0);
    g.rotation = UnitQuaternion::from_euler_angles(drot, -drot, drot / 2.0) * g.rotation;
    g
}

fn tip_errors(est: &Isometry3<f64>, truth_needle: &Isometry3<f64>) -> (f64, f64) {
    let tt = truth_needle * SutureNeedle::default().tip_in_needle();
    (
        (est.translation.vector - tt.translation.vector).norm(),
        est.rotation.angle_to(&tt.rotation).to_degrees(),
    )
}

#[test]
fn tracks_random_poses_with_a_prior() {
    let cal = synth::report_rig();
    let mut pos = Vec::new();
    let mut ang = Vec::new();
    let mut failures = Vec::new();
    let total = 10;
    for seed in 100..100 + total {
        let truth = synth::random_pose(seed);
        let frame = synth::render(&cal, &Scene::new(truth, seed)).unwrap();
        let prior = Prior::Needle {
            needle_in_left: perturbed(&truth, 0.002, 0.05),
            position_sigma: 0.004,
        };
        let est = match tracker().update(&frame, Some(&prior)) {
            Ok(e) => e,
            Err(e) => {
                // a rejected fit is allowed (typed), a wrong one is not
                failures.push(e);
                continue;
            }
        };
        assert_eq!(est.tip_source, TipSource::Prior);
        let (p, a) = tip_errors(&est.tip_in_left, &truth);
        let st = truth * SutureNeedle::default().suture_end_in_needle();
        let ps = (est.suture_end_in_left.translation.vector - st.translation.vector).norm();
        assert!(ps < 4e-3, "seed {seed}: suture end error {ps}");
        let c = est.tip_covariance;
        assert!((c - c.transpose()).norm() <= 1e-9 * c.norm());
        assert!(c.symmetric_eigenvalues().min() >= -1e-12 * c.norm());
        pos.push(p);
        ang.push(a);
    }
    assert!(
        pos.len() * 10 >= total as usize * 7,
        "only {} of {total} tracked: {failures:?}",
        pos.len()
    );
    pos.sort_by(f64::total_cmp);
    ang.sort_by(f64::total_cmp);
    let (mp, ma) = (pos[pos.len() / 2], ang[ang.len() / 2]);
    assert!(mp < 1.0e-3, "median tip error {mp} m ({pos:?})");
    assert!(ma < 6.0, "median tip angle error {ma}° ({ang:?})");
    assert!(pos[pos.len() - 1] < 5e-3, "worst tip error {pos:?}");
}

#[test]
fn without_a_prior_the_circle_is_found_and_the_end_is_flagged() {
    let cal = synth::report_rig();
    let mut ok = 0;
    for seed in 200..205 {
        let truth = synth::random_pose(seed);
        let frame = synth::render(&cal, &Scene::new(truth, seed)).unwrap();
        let Ok(est) = tracker().update(&frame, None) else {
            continue;
        };
        ok += 1;
        assert_eq!(est.tip_source, TipSource::Unresolved);
        let c_err = (est.needle_in_left.translation.vector - truth.translation.vector).norm();
        let n_est = est.needle_in_left.rotation * Vector3::z();
        let n_true = truth.rotation * Vector3::z();
        assert!(c_err < 2.5e-3, "seed {seed}: centre error {c_err}");
        assert!(
            n_est.dot(&n_true).abs() > 8f64.to_radians().cos(),
            "seed {seed}: normal"
        );
        // either the tip or the suture end lies where the true tip is
        let tt = (truth * SutureNeedle::default().tip_in_needle())
            .translation
            .vector;
        let d = (est.tip_in_left.translation.vector - tt)
            .norm()
            .min((est.suture_end_in_left.translation.vector - tt).norm());
        assert!(d < 4e-3, "seed {seed}: no end near the true tip ({d})");
    }
    assert!(ok >= 3, "only {ok} of 5 tracked");
}

#[test]
fn occluded_needles_are_still_tracked() {
    let cal = synth::report_rig();
    let mut rejected = Vec::new();
    for (seed, occ) in [
        (300, Occlusion::TipInTissue { fraction: 0.3 }),
        (301, Occlusion::Shaft { fraction: 0.3 }),
        (302, Occlusion::SutureEndHidden { fraction: 0.3 }),
    ] {
        let truth = synth::random_pose(seed);
        let mut scene = Scene::new(truth, seed);
        scene.occlusion = occ;
        let frame = synth::render(&cal, &scene).unwrap();
        let prior = Prior::Needle {
            needle_in_left: perturbed(&truth, 0.001, 0.03),
            position_sigma: 0.003,
        };
        let est = match tracker().update(&frame, Some(&prior)) {
            Ok(e) => e,
            Err(e) => {
                rejected.push((occ, e));
                continue;
            }
        };
        let (p, a) = tip_errors(&est.tip_in_left, &truth);
        assert!(p < 4e-3 && a < 12.0, "{occ:?}: tip error {p} m, {a}°");
        if matches!(occ, Occlusion::TipInTissue { .. }) {
            assert!(est.quality.visible_arc < 0.85 * SutureNeedle::default().arc_angle);
        }
    }
    assert!(rejected.len() <= 1, "rejected: {rejected:?}");
}

#[test]
fn exposure_changes_do_not_need_retuning() {
    let cal = synth::report_rig();
    for (seed, exposure) in [(400, 0.55), (401, 1.35)] {
        let truth = synth::random_pose(seed);
        let mut scene = Scene::new(truth, seed);
        scene.exposure = exposure;
        let frame = synth::render(&cal, &scene).unwrap();
        let prior = Prior::Needle {
            needle_in_left: perturbed(&truth, 0.002, 0.05),
            position_sigma: 0.004,
        };
        let est = tracker()
            .update(&frame, Some(&prior))
            .unwrap_or_else(|e| panic!("exposure {exposure}: {e}"));
        let (p, _) = tip_errors(&est.tip_in_left, &truth);
        assert!(p < 3e-3, "exposure {exposure}: tip error {p}");
    }
}

fn blank_frame(seed: u64) -> StereoFrame {
    // the needle behind the cameras: nothing yellow but specks
    let mut scene = Scene::new(
        Isometry3::from_parts(
            Translation3::new(0.0, 0.0, -1.0),
            UnitQuaternion::identity(),
        ),
        seed,
    );
    scene.clutter = 60;
    synth::render(&synth::report_rig(), &scene).unwrap()
}

#[test]
fn bad_frames_are_typed_errors() {
    let mut t = tracker();
    assert!(matches!(
        t.update(&blank_frame(1), None),
        Err(TrackError::NoNeedle { .. })
    ));
    assert!(matches!(
        t.update(&StereoFrame::default(), None),
        Err(TrackError::MalformedImage { .. })
    ));
    let mut f = blank_frame(2);
    f.right = Image::new(640, 480);
    assert!(matches!(
        t.update(&f, None),
        Err(TrackError::SizeMismatch { .. })
    ));
    let mut g = blank_frame(3);
    g.left.data.truncate(100);
    assert!(matches!(
        t.update(&g, None),
        Err(TrackError::MalformedImage { .. })
    ));
}

/// Paints a thick yellow 3-D segment into both images.
fn paint_bar(frame: &mut StereoFrame, a: Point3<f64>, b: Point3<f64>) {
    let cal = synth::report_rig();
    for (img, cam, to) in [
        (&mut frame.left, &cal.left, Isometry3::identity()),
        (&mut frame.right, &cal.right, cal.left_in_right),
    ] {
        for i in 0..400 {
            let p = a + (b - a) * (i as f64 / 399.0);
            let Some(q) = cam.project(&(to * p)) else {
                continue;
            };
            for dv in -2i32..=2 {
                for du in -2i32..=2 {
                    let (u, v) = (q.x as i32 + du, q.y as i32 + dv);
                    if u >= 0 && v >= 0 && (u as u32) < img.width && (v as u32) < img.height {
                        let k = ((v as u32 * img.width + u as u32) * 3) as usize;
                        img.data[k..k + 3].copy_from_slice(&[230, 200, 30]);
                    }
                }
            }
        }
    }
}

#[test]
fn a_straight_yellow_bar_is_rejected_not_reported() {
    let mut f = blank_frame(5);
    paint_bar(
        &mut f,
        Point3::new(-0.02, 0.005, 0.25),
        Point3::new(0.015, -0.004, 0.26),
    );
    let r = tracker().update(&f, None);
    assert!(
        matches!(
            r,
            Err(TrackError::DegenerateFit { .. }
                | TrackError::RadiusMismatch { .. }
                | TrackError::PoorFit { .. }
                | TrackError::TooFewCorrespondences { .. })
        ),
        "{r:?}"
    );
}

#[test]
fn a_needle_of_the_wrong_radius_is_rejected() {
    let cal = synth::report_rig();
    let truth = synth::random_pose(500);
    let frame = synth::render(&cal, &Scene::new(truth, 500)).unwrap();
    // the tracker believes in a needle 1.6× larger
    let big = SutureNeedle::from_length(0.039 * 1.6, 0.375, 0.9e-3);
    let mut t = Tracker::new(cal, big, TrackerConfig::default()).unwrap();
    let r = t.update(&frame, None);
    assert!(matches!(r, Err(TrackError::RadiusMismatch { .. })), "{r:?}");
}

#[test]
fn held_needle_is_filtered_with_the_gripper_motion_and_lost_after_misses() {
    let cal = synth::report_rig();
    let mut t = tracker();
    let start = synth::random_pose(600);
    // the gripper turns and slides the needle a little each frame
    let step = Isometry3::from_parts(
        Translation3::new(0.0015, -0.0005, 0.001),
        UnitQuaternion::from_euler_angles(0.02, -0.01, 0.03),
    );
    let about = |p: &Isometry3<f64>| {
        // apply `step` about the needle centre, expressed in the left frame
        let c = Translation3::from(p.translation.vector);
        c * step * c.inverse()
    };
    let mut truth = start;
    let mut motion: Option<Isometry3<f64>> = None;
    let mut errs = Vec::new();
    let mut misses = Vec::new();
    for k in 0..6u64 {
        if k > 0 {
            let d = about(&truth);
            truth = d * truth;
            motion = Some(d);
        }
        let mut frame = synth::render(&cal, &Scene::new(truth, 600 + k)).unwrap();
        frame.timestamp = std::time::Duration::from_millis(33 * k);
        let prior = match motion {
            None => Prior::Needle {
                needle_in_left: perturbed(&truth, 0.002, 0.04),
                position_sigma: 0.004,
            },
            Some(d) => Prior::HeldMotion {
                gripper_motion_in_left: d,
            },
        };
        let est = match t.update(&frame, Some(&prior)) {
            Ok(e) => e,
            Err(e) => {
                // a rejected measurement (gate or fit) is a miss, not a wrong pose
                misses.push(e);
                continue;
            }
        };
        if k > 0 {
            assert_eq!(est.tip_source, TipSource::Filter);
            assert!(matches!(
                est.filter,
                needle_tracker::UpdateOutcome::Fused { .. }
            ));
        }
        let (p, _) = tip_errors(&est.filtered_tip_in_left, &truth);
        errs.push(p);
    }
    assert!(misses.len() <= 1, "misses: {misses:?}");
    assert!(errs.iter().all(|e| *e < 3e-3), "filtered errors {errs:?}");
    assert!(t.filter().is_tracking());
    let n = TrackerConfig::default().kalman.lost_after;
    for k in 0..n {
        let mut f = blank_frame(700 + k as u64);
        f.timestamp = std::time::Duration::from_millis(300 + 33 * k as u64);
        assert!(t.update(&f, None).is_err());
    }
    assert_eq!(t.status(), FilterStatus::Lost);
}

/// A needle whose plane holds the right camera's line of sight projects to a line segment in the
/// right image; the left camera sees it open. Pixels of that line have two feet on the circle (a
/// point and its mirror), so measuring the visible arc over the right image spreads it past the
/// needle's length (the refusal "visible arc longer than the needle" the state machine met at
/// the pre-entry pose). The arc's extent comes from the view that sees it open.
#[test]
fn a_needle_seen_edge_on_by_one_camera_is_tracked_from_a_prior() {
    let cal = synth::report_rig();
    let centre = Vector3::new(0.002, 0.004, 0.25);
    let right_eye = cal.left_in_right.inverse().translation.vector;
    let d_r = (centre - right_eye).normalize();
    let d_l = centre.normalize();
    let normal = (d_l - d_r * d_l.dot(&d_r)).normalize();
    let mut errors = Vec::new();
    for k in 0..6 {
        let spin = k as f64 * std::f64::consts::TAU / 6.0;
        let x = UnitQuaternion::from_axis_angle(&nalgebra::Unit::new_normalize(normal), spin)
            * d_r.cross(&normal).normalize();
        let rot = nalgebra::Rotation3::from_basis_unchecked(&[x, normal.cross(&x), normal]);
        let truth = Isometry3::from_parts(
            Translation3::from(centre),
            UnitQuaternion::from_rotation_matrix(&rot),
        );
        let frame = synth::render(&cal, &Scene::new(truth, 700 + k)).unwrap();
        let prior = Prior::Needle {
            needle_in_left: perturbed(&truth, 0.002, 0.05),
            position_sigma: 0.005,
        };
        let est = tracker()
            .update(&frame, Some(&prior))
            .unwrap_or_else(|e| panic!("spin {k}: {e}"));
        let (p, a) = tip_errors(&est.tip_in_left, &truth);
        assert!(
            est.quality.visible_arc <= SutureNeedle::default().arc_angle * 1.15,
            "spin {k}: visible arc {} rad",
            est.quality.visible_arc
        );
        errors.push((p, a));
    }
    let mut pos: Vec<f64> = errors.iter().map(|e| e.0).collect();
    pos.sort_by(f64::total_cmp);
    assert!(pos[pos.len() / 2] < 1.0e-3, "tip errors {errors:?}");
    assert!(pos[pos.len() - 1] < 3.0e-3, "tip errors {errors:?}");
}
