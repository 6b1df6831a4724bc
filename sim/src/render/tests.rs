//! Tests of the renderer against geometry it does not compute itself (HAL projection, pixel
//! colours, visibility cross-checked by pixel counts).

#![allow(clippy::field_reassign_with_default)] // scenes are built by editing the default lab

use super::*;
use mts_hal::{Image, SutureNeedle};
use nalgebra::{Isometry3, Point3, Rotation3, Translation3, UnitQuaternion, Vector3};

/// Half-resolution default rig (640×480, f = 800 px): keeps tests fast.
fn small_rig() -> StereoRig {
    StereoRig::report_default()
        .scaled(0.5)
        .expect("valid factor")
}

/// A needle whose plane faces the middle of the rig, centre `height` m above the tissue top.
fn facing_needle(rig: &StereoRig, centre: Point3<f64>) -> NeedleInstance {
    let mid = 0.5
        * (rig.camera_in_world(Side::Left).translation.vector
            + rig.camera_in_world(Side::Right).translation.vector);
    let z = (mid - centre.coords).normalize();
    let x = (Vector3::x() - z * z.x).normalize();
    let y = z.cross(&x);
    let rot = UnitQuaternion::from_rotation_matrix(&Rotation3::from_basis_unchecked(&[x, y, z]));
    NeedleInstance::new(
        SutureNeedle::default(),
        Isometry3::from_parts(Translation3::from(centre.coords), rot),
    )
}

fn yellow(p: [u8; 3]) -> bool {
    let [h, s, v] = rgb8_to_hsv_opencv(p);
    (20.0..=35.0).contains(&h) && s >= 110.0 && v >= 70.0
}

fn count(img: &Image, f: impl Fn([u8; 3]) -> bool) -> usize {
    img.data
        .chunks_exact(3)
        .filter(|p| f([p[0], p[1], p[2]]))
        .count()
}

fn image(frame: &StereoFrame, side: Side) -> &Image {
    match side {
        Side::Left => &frame.left,
        Side::Right => &frame.right,
    }
}

fn needle_scene(rig: &StereoRig) -> Scene {
    let mut scene = Scene::default();
    scene.needle = Some(facing_needle(rig, Point3::new(0.0, 0.0, 0.035)));
    scene
}

#[test]
fn a_known_point_lands_on_the_expected_pixel() {
    let rig = small_rig();
    let mut r = Renderer::new(rig.clone()).expect("rig");
    let mut plain = Scene::default();
    plain.sensor = SensorModel::ideal();
    let base = r.render(&plain, 0).expect("scene");
    // a 3 mm white cube off-centre (where distortion moves pixels by several px)
    for p in [
        Point3::new(0.04, 0.03, 0.03),
        Point3::new(-0.05, -0.02, 0.02),
    ] {
        let mut scene = plain.clone();
        scene.tools.push(ToolShape::Cuboid {
            pose: Isometry3::translation(p.x, p.y, p.z),
            half_extents: Vector3::repeat(0.0015),
            material: Material::new([1.0, 1.0, 1.0], 0.0, 1.0),
        });
        let f = r.render(&scene, 0).expect("scene");
        for side in Side::BOTH {
            let (a, b) = (image(&base, side), image(&f, side));
            let (mut su, mut sv, mut n) = (0.0, 0.0, 0.0);
            for v in 0..a.height {
                for u in 0..a.width {
                    if a.pixel(u, v) != b.pixel(u, v) {
                        su += u as f64;
                        sv += v as f64;
                        n += 1.0;
                    }
                }
            }
            assert!(n > 20.0, "cube not drawn in {side:?}");
            let expected = rig.project(side, &p).expect("in front");
            // the centroid of a cube's silhouette sits within a fraction of a pixel of the
            // projected centre (perspective shifts it slightly)
            let (cu, cv) = (su / n, sv / n);
            let err = ((cu - expected.x).powi(2) + (cv - expected.y).powi(2)).sqrt();
            assert!(
                err < 0.6,
                "{side:?}: centroid ({cu:.2}, {cv:.2}) vs {expected}"
            );
        }
    }
}

#[test]
fn needle_pixels_are_yellow_and_where_expected() {
    let rig = small_rig();
    let mut r = Renderer::new(rig.clone()).expect("rig");
    let scene = needle_scene(&rig);
    let f = r.render(&scene, 3).expect("scene");
    let n = scene.needle.as_ref().expect("needle");
    for side in Side::BOTH {
        let img = image(&f, side);
        let mut on = 0;
        let samples = 60;
        // mask of pixels within 3 px of the projected centre line
        let mut near = vec![false; (img.width * img.height) as usize];
        for i in 0..=600 {
            let s = n.needle.arc_angle * i as f64 / 600.0;
            let q = rig.project(side, &n.point_in_world(s)).expect("in front");
            for dv in -3..=3 {
                for du in -3..=3 {
                    let (u, v) = (q.x.round() as i64 + du, q.y.round() as i64 + dv);
                    if u >= 0 && v >= 0 && (u as u32) < img.width && (v as u32) < img.height {
                        near[(v as u32 * img.width + u as u32) as usize] = true;
                    }
                }
            }
        }
        for i in 0..=samples {
            // skip the tapered tip
            let s = 0.95 * n.needle.arc_angle * i as f64 / samples as f64;
            let q = rig.project(side, &n.point_in_world(s)).expect("in front");
            let p = img
                .pixel(q.x.round() as u32, q.y.round() as u32)
                .expect("in image");
            if yellow(p) {
                on += 1;
            }
        }
        assert!(
            on as f64 >= 0.9 * (samples + 1) as f64,
            "{side:?}: {on} of {samples} yellow"
        );
        let (mut inside, mut outside) = (0, 0);
        for (k, p) in img.data.chunks_exact(3).enumerate() {
            if yellow([p[0], p[1], p[2]]) {
                if near[k] {
                    inside += 1;
                } else {
                    outside += 1;
                }
            }
        }
        // area: 39 mm × 0.9 mm at ≈ 0.27 m with f = 800 px ≈ 115 × 2.7 px
        assert!(inside > 150, "{side:?}: only {inside} yellow pixels");
        assert!(
            outside * 50 < inside,
            "{side:?}: {outside} yellow pixels away from the needle"
        );
    }
}

#[test]
fn thin_wire_coverage_scales_with_its_width() {
    // the summed coverage of the needle (difference to a needle-free image) grows linearly with
    // the wire diameter, also below one pixel
    let rig = small_rig();
    let mut r = Renderer::new(rig.clone()).expect("rig");
    let mut scene = needle_scene(&rig);
    scene.sensor = SensorModel::ideal();
    scene.tissue = None;
    let mut empty = scene.clone();
    empty.needle = None;
    let base = r.render(&empty, 0).expect("scene");
    let mut sums = Vec::new();
    for d in [0.3e-3, 0.6e-3, 1.2e-3] {
        if let Some(n) = scene.needle.as_mut() {
            n.needle.wire_diameter = d;
            n.tip_taper = 0.0;
        }
        let f = r.render(&scene, 0).expect("scene");
        let sum: i64 = f
            .left
            .data
            .iter()
            .zip(&base.left.data)
            .step_by(3) // the red channel: yellow on blue-green raises it strongly
            .map(|(&a, &b)| (a as i64 - b as i64).abs())
            .sum();
        sums.push(sum as f64);
    }
    let r1 = sums[1] / sums[0];
    let r2 = sums[2] / sums[1];
    assert!((1.5..2.5).contains(&r1), "{sums:?}");
    assert!((1.5..2.5).contains(&r2), "{sums:?}");
}

#[test]
fn occluders_hide_the_needle_and_the_fraction_helper_agrees_with_pixels() {
    let rig = small_rig();
    let mut r = Renderer::new(rig.clone()).expect("rig");
    let mut scene = needle_scene(&rig);
    scene.sensor = SensorModel::ideal();
    let vis = r.needle_visibility(&scene, 100).expect("scene");
    assert_eq!(vis.visible_fraction(Side::Left), 1.0);
    assert_eq!(vis.visible_fraction(Side::Right), 1.0);
    let full = r.render(&scene, 0).expect("scene");
    let full_px = count(&full.left, yellow) as f64;
    for (target, anchor) in [(0.3, OcclusionAnchor::Tip), (0.6, OcclusionAnchor::Middle)] {
        let (occ, vis) = r.fit_arc_occluder(&scene, target, anchor).expect("fit");
        let occ = occ.expect("fraction > 0");
        assert!(
            (vis.mean_occluded_fraction() - target).abs() < 0.03,
            "{target}: {vis:?}"
        );
        for side in Side::BOTH {
            assert!((vis.occluded_fraction(side) - target).abs() < 0.12);
        }
        assert_eq!(vis.tip_visible(Side::Left), anchor != OcclusionAnchor::Tip);
        let mut hidden = scene.clone();
        hidden.tools.push(occ);
        // an independent check of the helper: count yellow pixels
        let f = r.render(&hidden, 0).expect("scene");
        let px = count(&f.left, yellow) as f64;
        let seen = px / full_px;
        let expected = vis.visible_fraction(Side::Left);
        assert!(
            (seen - expected).abs() < 0.1,
            "pixels {seen:.2} vs helper {expected:.2}"
        );
    }
    // a shaft straight across the camera's view of the whole needle hides it
    let c = scene.needle.as_ref().expect("needle").point_in_world(1.2);
    let cam = rig.camera_in_world(Side::Left).translation.vector;
    let towards = (cam - c.coords).normalize();
    let at = c + towards * 0.02;
    let mut blocked = scene.clone();
    blocked.tools.push(ToolShape::Cuboid {
        pose: Isometry3::translation(at.x, at.y, at.z),
        half_extents: Vector3::repeat(0.03),
        material: Material::steel(),
    });
    let vis = r.needle_visibility(&blocked, 50).expect("scene");
    assert_eq!(vis.visible_fraction(Side::Left), 0.0);
    let f = r.render(&blocked, 0).expect("scene");
    assert!(count(&f.left, yellow) < 5);
}

#[test]
fn a_needle_inside_tissue_is_hidden_there() {
    let rig = small_rig();
    let mut r = Renderer::new(rig.clone()).expect("rig");
    let mut scene = Scene::default();
    // needle plane vertical (normal along world y), centre on the tissue surface: the lower
    // half of the circle is inside the tissue
    let pose = Isometry3::from_parts(
        Translation3::new(0.0, 0.0, 0.01),
        UnitQuaternion::from_axis_angle(&Vector3::x_axis(), std::f64::consts::FRAC_PI_2)
            * UnitQuaternion::from_axis_angle(&Vector3::z_axis(), -std::f64::consts::FRAC_PI_4),
    );
    scene.needle = Some(NeedleInstance::new(SutureNeedle::default(), pose));
    let vis = r.needle_visibility(&scene, 91).expect("scene");
    for a in &vis.samples {
        let p = scene.needle.as_ref().expect("needle").point_in_world(a.s);
        if p.z < 0.0095 {
            assert!(
                !a.left && !a.right,
                "s = {} below the surface but visible",
                a.s
            );
        }
        if p.z > 0.0115 {
            assert!(
                a.left && a.right,
                "s = {} above the surface but hidden",
                a.s
            );
        }
    }
    let f = vis.visible_fraction(Side::Left);
    assert!(f > 0.2 && f < 0.8, "{f}");
}

#[test]
fn same_seed_same_bytes_other_seed_other_noise() {
    let rig = small_rig();
    let mut r = Renderer::new(rig.clone()).expect("rig");
    let scene = needle_scene(&rig);
    let a = r.render(&scene, 42).expect("scene");
    let b = r.render(&scene, 42).expect("scene");
    let c = r.render(&scene, 43).expect("scene");
    assert_eq!(a, b);
    assert_ne!(a.left.data, c.left.data);
    assert_ne!(a.right.data, c.right.data);
    // a fresh renderer (fresh background cache) gives the same bytes too
    let mut r2 = Renderer::new(rig).expect("rig");
    assert_eq!(r2.render(&scene, 42).expect("scene"), a);
    // noise differs pixel to pixel, but only by a few digital numbers
    let diff: Vec<i32> = a
        .left
        .data
        .iter()
        .zip(&c.left.data)
        .map(|(&x, &y)| x as i32 - y as i32)
        .collect();
    let changed = diff.iter().filter(|&&d| d != 0).count();
    assert!(
        changed * 2 > diff.len(),
        "only {changed} of {} bytes changed",
        diff.len()
    );
    // without noise and jitter the seed does not matter
    let mut ideal = scene.clone();
    ideal.sensor = SensorModel::ideal();
    assert_eq!(
        r.render(&ideal, 1).expect("scene"),
        r.render(&ideal, 2).expect("scene")
    );
}

#[test]
fn exposure_and_vignetting_change_brightness() {
    let rig = small_rig();
    let mut r = Renderer::new(rig).expect("rig");
    let mut scene = Scene::default();
    scene.sensor = SensorModel::ideal();
    let mean = |img: &Image, u0: u32, v0: u32| {
        let mut s = 0.0;
        for v in v0..v0 + 20 {
            for u in u0..u0 + 20 {
                let p = img.pixel(u, v).expect("in image");
                s += p.iter().map(|&c| c as f64).sum::<f64>();
            }
        }
        s / 1200.0
    };
    let a = r.render(&scene, 0).expect("scene");
    scene.sensor.exposure = 1.6;
    let b = r.render(&scene, 0).expect("scene");
    assert!(mean(&b.left, 300, 220) > 1.1 * mean(&a.left, 300, 220));
    scene.sensor.exposure = 1.0;
    scene.sensor.vignetting = 0.5;
    let c = r.render(&scene, 0).expect("scene");
    // corners lose more than the centre
    let corner = mean(&c.left, 0, 0) / mean(&a.left, 0, 0);
    let centre = mean(&c.left, 310, 230) / mean(&a.left, 310, 230);
    assert!(corner < 0.7 && centre > 0.97, "{corner} {centre}");
}

#[test]
fn sim_camera_implements_the_hal_trait() {
    let rig = small_rig();
    let scene: SharedScene = std::sync::Arc::new(std::sync::Mutex::new(needle_scene(&rig)));
    // it reports the calibration it is given, not the rig's it renders with
    let mut told = rig.calibration.clone();
    told.left.intrinsics.fx += 3.0;
    let mut cam = SimStereoCamera::new(rig.clone(), scene.clone(), 9, told.clone()).expect("rig");
    assert_eq!(cam.calibration(), &told);
    assert_ne!(cam.calibration(), &rig.calibration);
    let a = cam.capture().expect("frame");
    let b = cam.capture().expect("frame");
    assert!(b.timestamp > a.timestamp);
    assert_eq!((a.left.width, a.left.height), (640, 480));
    assert_ne!(a.left.data, b.left.data, "per-frame noise");
    let yellow_before = count(&b.left, yellow);
    scene.lock().expect("lock").needle = None;
    let c = cam.capture().expect("frame");
    assert!(yellow_before > 100 && count(&c.left, yellow) < 5);
    assert_eq!(cam.frames_captured(), 3);
}

#[test]
fn bad_input_is_a_typed_error() {
    let rig = small_rig();
    let mut r = Renderer::new(rig.clone()).expect("rig");
    let mut scene = needle_scene(&rig);
    if let Some(n) = scene.needle.as_mut() {
        n.needle_in_world.translation.x = f64::NAN;
    }
    let e = r.render(&scene, 0).unwrap_err();
    assert!(
        matches!(
            e,
            RenderError::InvalidInput {
                what: "needle_in_world",
                ..
            }
        ),
        "{e}"
    );
    assert_eq!(
        mts_hal::Error::kind(&e),
        mts_hal::ErrorKind::InvalidArgument
    );
    let mut bad = rig.clone();
    bad.calibration.left.intrinsics.width = 0;
    assert!(matches!(
        Renderer::new(bad),
        Err(RenderError::ImageSize { .. })
    ));
    assert!(StereoRig::converging(Point3::origin(), 0.3, 0.2, 2.0).is_err());
    let mut t = Scene::default();
    t.tools.push(ToolShape::shaft(
        Point3::origin(),
        Point3::new(0.0, 0.0, 0.1),
        -1.0,
    ));
    assert!(r.render(&t, 0).is_err());
    assert!(r
        .fit_arc_occluder(&Scene::default(), 0.3, OcclusionAnchor::Tip)
        .is_err());
}

#[test]
fn png_files_round_trip() {
    let rig = small_rig();
    let frame = render(&needle_scene(&rig), &rig, 5).expect("scene");
    let dir = std::env::temp_dir().join(format!("mts-render-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let (l, _r) = write_stereo_png(dir.join("pair"), &frame).expect("write");
    let decoder = png::Decoder::new(std::io::BufReader::new(
        std::fs::File::open(&l).expect("open"),
    ));
    let mut reader = decoder.read_info().expect("png");
    let mut buf = vec![0; reader.output_buffer_size().expect("size")];
    let info = reader.next_frame(&mut buf).expect("frame");
    assert_eq!((info.width, info.height), (640, 480));
    assert_eq!(&buf[..info.buffer_size()], &frame.left.data[..]);
    let _ = std::fs::remove_dir_all(&dir);
    assert!(write_png(dir.join("nowhere").join("x.png"), &frame.left).is_err());
    assert!(matches!(
        write_png(dir.join("y.png"), &Image::default()),
        Err(RenderError::ImageSize { .. })
    ));
}

#[test]
fn default_rig_matches_the_report() {
    let rig = StereoRig::report_default();
    let b = rig.calibration.baseline();
    assert!((0.15..=0.25).contains(&b), "{b}");
    assert_eq!(rig.calibration.left.intrinsics.width, 1280);
    assert_eq!(rig.calibration.right.intrinsics.height, 960);
    // both optical axes pass ~0.3 m from the cameras through the workspace centre
    let target = Point3::new(0.0, 0.0, 0.01);
    for side in Side::BOTH {
        let q = rig.project(side, &target).expect("in front");
        let k = rig.camera(side).intrinsics;
        assert!((q.x - k.cx).abs() < 1.0 && (q.y - k.cy).abs() < 1.0);
        let d = (rig.camera_in_world(side).translation.vector - target.coords).norm();
        assert!((0.25..0.35).contains(&d));
    }
    // the registration maps the left camera into the robot base
    let base = Isometry3::translation(0.1, 0.2, 0.0);
    let rig = rig.with_registration("PSM1", &base);
    let reg = rig.calibration.registration("PSM1").expect("registered");
    let p = Point3::new(0.01, 0.02, 0.3);
    let via_base = base * (reg * p);
    assert!((via_base - rig.left_camera_in_world * p).norm() < 1e-12);
}

#[test]
fn a_delayed_camera_hands_over_exposures_a_latency_late() {
    use mts_hal::mock::ManualClock;
    use std::time::Duration;
    let rig = small_rig();
    let feed: SharedFeed = std::sync::Arc::new(std::sync::Mutex::new(SceneFeed::lab_default()));
    let clock = std::sync::Arc::new(ManualClock::new());
    let mut cam = SimStereoCamera::delayed(
        rig.clone(),
        feed.clone(),
        clock.clone(),
        3,
        rig.calibration.clone(),
    )
    .expect("rig");
    assert!(matches!(cam.capture(), Err(RenderError::NoExposure)));
    let with_needle = needle_scene(&rig);
    let mut without = with_needle.clone();
    without.needle = None;
    // the needle is in view until 0.5 s, then gone; the world steps at 100 Hz
    let step = Duration::from_millis(10);
    let mut stamps = Vec::new();
    for k in 0..=60u32 {
        let now = step * k;
        clock.advance(if k == 0 { Duration::ZERO } else { step });
        let scene = if now < Duration::from_millis(500) {
            &with_needle
        } else {
            &without
        };
        feed.lock().expect("feed").offer(now, scene);
        if k >= 10 {
            let f = cam.capture().expect("frame");
            let age = now - f.timestamp;
            // exposed every 1/30 s, delivered 1/30 s late: between one and two frames old
            assert!(
                age >= Duration::from_secs_f64(1.0 / 30.0) && age < Duration::from_millis(80),
                "age {age:?} at {now:?}"
            );
            stamps.push((now, f.timestamp, count(&f.left, yellow)));
        }
    }
    // the frame at 0.52 s still shows the needle removed at 0.5 s: it was exposed before
    let (_, stamp, yellow_px) = stamps
        .iter()
        .find(|(now, _, _)| *now == Duration::from_millis(520))
        .copied()
        .expect("capture at 0.52 s");
    assert!(
        stamp < Duration::from_millis(500) && yellow_px > 100,
        "{stamp:?} {yellow_px}"
    );
    let (_, stamp, yellow_px) = *stamps.last().expect("captures");
    assert!(
        stamp >= Duration::from_millis(500) && yellow_px < 5,
        "{stamp:?} {yellow_px}"
    );
    assert!(SceneFeed::new(0.0, 0.0).is_err() && SceneFeed::new(30.0, -1.0).is_err());
}
