//! Multi-throw planning and the wound JSON: plans produced by the solver, checked here.

use nalgebra::{Point3, Vector3};
use needle_planner::{plan_wound, throw_specs, PlanError, PoseSpec, Settings, WoundSpec};

fn wound(spline: Vec<[f64; 3]>) -> WoundSpec {
    WoundSpec::new(
        spline,
        0.002,
        0.002,
        0.003,
        PoseSpec {
            position: [-0.004, 0.0, 0.0],
            tangent: [0.0, 0.0, -1.0],
            plane_normal: [0.0, -1.0, 0.0],
        },
        PoseSpec {
            position: [0.004, 0.0, 0.0],
            tangent: [0.0, 0.0, 1.0],
            plane_normal: [0.0, -1.0, 0.0],
        },
    )
}

#[test]
fn curved_wound_gets_one_throw_per_pitch_and_every_throw_clears_the_wound() {
    // a gently curved 9 mm wound
    let w = wound(vec![
        [0.0, 0.0, 0.0],
        [0.0005, 0.003, 0.0],
        [0.0015, 0.006, 0.0],
        [0.003, 0.009, 0.0],
    ]);
    let specs = throw_specs(&w).unwrap();
    let n_expected = (needle_planner::WoundSpline::new(&w.spline)
        .unwrap()
        .length()
        / w.pitch)
        .floor() as usize
        + 1;
    assert_eq!(specs.len(), n_expected);
    // each entry is the first turned with the wound's tangent (about the surface normal)
    for s in &specs {
        let turn = s.entry.rotation * specs[0].entry.rotation.inverse();
        let axis = turn.axis().map_or(Vector3::z(), |a| a.into_inner());
        assert!(turn.angle() < 0.5 && (turn.angle() < 1e-9 || axis.z.abs() > 0.999));
    }
    let plan = plan_wound(&w, &Settings::default()).expect("plan");
    assert_eq!(plan.throws.len(), n_expected);
    for (j, t) in plan.throws.iter().enumerate() {
        assert_eq!(t.needle, plan.needle, "one needle for the whole wound");
        // every throw, also the first one at the wound's end, crosses below the wound
        let deepest = t.poses.iter().map(|p| p.translation.z).fold(0.0, f64::min);
        assert!(
            deepest <= -(w.depth + w.safety_margin) + 1e-6,
            "throw {j} reaches only {deepest} m"
        );
        // recheck the wound clearance on a dense resampling of the returned arcs
        for i in 0..=400 {
            let p = t.pose_at(t.trajectory_length * i as f64 / 400.0);
            let q = Point3::from(p.translation.vector);
            for z in &t.spec.zones {
                assert!(
                    z.point_distance(&q).distance >= w.safety_margin - 1e-6,
                    "throw {j}"
                );
            }
        }
        let e = (t.poses[0].translation.vector - t.spec.entry.translation.vector).amax();
        let x = (t.poses[t.steps()].translation.vector - t.spec.exit.translation.vector).amax();
        assert!(e <= 1e-4 + 1e-9 && x <= 1e-4 + 1e-9, "throw {j}: {e} {x}");
        // orthogonal entry: the first tangent points into the tissue
        let t0 = t.poses[0].rotation * Vector3::x();
        assert!(t0.dot(&-Vector3::z()) > 0.999, "throw {j}");
    }
    assert!(plan.thread_per_throw() > std::f64::consts::TAU * plan.needle.radius);
}

#[test]
fn bad_wounds_are_typed_errors_naming_the_field() {
    let field_of = |w: &WoundSpec| match throw_specs(w) {
        Err(PlanError::InvalidInput { field, .. }) => field,
        Err(PlanError::DepthUnreachable { field, .. }) => field.to_string(),
        Err(PlanError::BiteTooWide { field, .. }) => field.to_string(),
        other => panic!("expected an input error, got {other:?}"),
    };
    let mut w = wound(vec![[0.0, 0.0, 0.0]]);
    assert_eq!(field_of(&w), "spline");
    w.spline = vec![[0.0, 0.0, 0.0], [0.0, f64::NAN, 0.0]];
    assert_eq!(field_of(&w), "spline[1][1]");
    w.spline = vec![[0.0, 0.0, 0.0], [0.0, 0.006, 0.0]];
    w.pitch = 0.0;
    assert_eq!(field_of(&w), "pitch");
    w.pitch = -1.0;
    assert_eq!(field_of(&w), "pitch");
    w.pitch = 0.003;
    w.entry.position[2] = f64::INFINITY;
    assert_eq!(field_of(&w), "entry.position[2]");
    w.entry.position[2] = 0.0;
    w.depth = 0.5;
    assert_eq!(field_of(&w), "depth");
    w.depth = f64::NAN;
    assert_eq!(field_of(&w), "depth");
    w.depth = 0.002;
    // the needle would curve away from the exit
    w.entry.plane_normal = [0.0, 1.0, 0.0];
    assert_eq!(field_of(&w), "entry.plane_normal");
    w.entry.plane_normal = [0.0, -1.0, 0.0];
    // entry and exit inside the (too wide) wound
    w.width = 0.0075;
    assert_eq!(field_of(&w), "width");
    w.width = 0.002;
    // throws closer than the margin to each other
    w.pitch = 1e-4;
    assert_eq!(field_of(&w), "pitch");
    w.pitch = 0.003;
    w.grip_length = 0.05;
    assert_eq!(field_of(&w), "grip_length");
    w.grip_length = 0.003;
    w.catalogue = Some(needle_planner::NeedleCatalogue {
        length_step: 1e-9,
        ..Default::default()
    });
    assert_eq!(field_of(&w), "catalogue.length_step");
    w.catalogue = None;
    assert!(throw_specs(&w).is_ok());
}

#[test]
fn wound_json_errors_name_the_field_path() {
    let good = r#"{
        "spline": [[0,0,0],[0,0.006,0]], "depth": 0.002, "width": 0.002, "pitch": 0.003,
        "entry": {"position": [-0.004,0,0], "tangent": [0,0,-1], "plane_normal": [0,-1,0]},
        "exit":  {"position": [0.004,0,0],  "tangent": [0,0,1],  "plane_normal": [0,-1,0]}
    }"#;
    assert!(WoundSpec::from_json(good).is_ok());
    for (text, field) in [
        (good.replace("[0,0.006,0]", "[0,0.006,NaN]"), "spline[1][2]"),
        (good.replace("[0,0.006,0]", "[0,0.006]"), "spline[1]"),
        (good.replace(r#""depth": 0.002,"#, ""), "depth"),
        (good.replace(r#""depth""#, r#""depht""#), "depht"),
        (
            good.replace(r#""tangent": [0,0,-1], "#, ""),
            "entry.tangent",
        ),
        (
            good.replace(r#""pitch": 0.003"#, r#""pitch": "3 mm""#),
            "pitch",
        ),
        ("not json".to_string(), "wound"),
    ] {
        match WoundSpec::from_json(&text) {
            Err(PlanError::InvalidInput { field: f, .. }) => assert_eq!(f, field, "{text}"),
            other => panic!("{text}: {other:?}"),
        }
    }
}

#[test]
fn wound_json_round_trip_uses_defaults() {
    let json = r#"{
        "spline": [[0,0,0],[0,0.006,0]], "depth": 0.002, "width": 0.002, "pitch": 0.003,
        "entry": {"position": [-0.004,0,0], "tangent": [0,0,-1], "plane_normal": [0,-1,0]},
        "exit":  {"position": [0.004,0,0],  "tangent": [0,0,1],  "plane_normal": [0,-1,0]}
    }"#;
    let w: WoundSpec = serde_json::from_str(json).unwrap();
    assert_eq!(w.grip_length, 0.003);
    assert!(w.previous_throw_obstacle);
    assert_eq!(throw_specs(&w).unwrap().len(), 3);
}

/// The one throw placement: a surgeon's row of `k` throws is centred on the wound, each bite
/// across it at the wound's tangent, exactly `k` of them; more than fit is refused by name.
#[test]
fn a_suture_row_is_centred_on_the_wound_with_exactly_its_throws() {
    use needle_planner::SutureRow;
    // a 40 mm-radius arc in the surface z = 0, 16 mm long
    let r = 0.04;
    let centre_line: Vec<[f64; 3]> = (0..=32)
        .map(|i| {
            let a = 0.016 / r * (i as f64 / 32.0 - 0.5);
            [r * a.sin(), r * (1.0 - a.cos()), 0.0]
        })
        .collect();
    let row = SutureRow {
        centre_line: centre_line.clone(),
        surface_normal: [0.0, 0.0, 2.0],
        bite_width: 0.012,
        depth: 0.003,
        opening: 0.001,
        pitch: 0.003,
        throws: Some(4),
    };
    let w = row.wound().expect("wound");
    let specs = throw_specs(&w).expect("throws");
    assert_eq!(specs.len(), 4);
    let spline = needle_planner::WoundSpline::new(&centre_line).unwrap();
    let l = spline.length();
    for (j, s) in specs.iter().enumerate() {
        let a = Point3::from(s.entry.translation.vector);
        let b = Point3::from(s.exit.translation.vector);
        let mid = Point3::from(0.5 * (a.coords + b.coords));
        // centred: throw j at (L - 3 pitch) / 2 + j pitch of arc length, on the wound
        let sj = spline.project(&mid);
        assert!(
            (sj - (0.5 * (l - 0.009) + 0.003 * j as f64)).abs() < 5e-5,
            "{j}: {sj}"
        );
        assert!((mid - spline.point_at(sj)).norm() < 5e-5);
        // the bite is across the wound, on the surface, `bite_width` long
        assert!(((b - a).norm() - 0.012).abs() < 1e-6);
        assert!((b - a).dot(&spline.tangent_at(sj)).abs() < 1e-4);
        assert!(a.z.abs() < 1e-12 && b.z.abs() < 1e-12);
        // the tip enters along the inward normal
        assert!((s.entry.rotation * Vector3::x() - Vector3::new(0.0, 0.0, -1.0)).norm() < 1e-6);
    }
    // without a count: the wound length over the pitch
    let all = SutureRow {
        throws: None,
        ..row.clone()
    };
    assert_eq!(
        throw_specs(&all.wound().unwrap()).unwrap().len(),
        (l / 0.003).floor() as usize
    );
    // more throws than fit, from the row or in the JSON: refused naming `throws`
    let six = SutureRow {
        throws: Some(7),
        ..row.clone()
    };
    assert!(
        matches!(six.wound(), Err(PlanError::InvalidInput { ref field, .. }) if field == "throws")
    );
    let mut w9 = w.clone();
    w9.throws = Some(9);
    assert!(
        matches!(throw_specs(&w9), Err(PlanError::InvalidInput { ref field, .. }) if field == "throws")
    );
    let json = serde_json::to_string(&w).unwrap();
    assert!(json.contains("\"throws\":4"));
    assert_eq!(WoundSpec::from_json(&json).unwrap(), w);
}
