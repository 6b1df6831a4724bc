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
