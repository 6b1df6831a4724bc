//! The wound JSON's extensions (obstacles, γ schedule, tissue surface, tolerances, throw
//! orientation along curved wounds), the proven refusals, and wounds the planner used to give
//! up on. Every plan is checked by the independent `verify_plan`.

use nalgebra::{Point3, Vector3};
use needle_planner::{
    plan_wound, throw_specs, verify_plan, GammaSchedule, PlanError, Settings, WoundSpec,
};

/// A straight wound along `y` (`length` m) on the level surface `z = 0`, bite 12 mm, the
/// first throw 3 mm from its start, with `extra` JSON keys.
fn wound_json(length: f64, depth: f64, extra: &str) -> String {
    format!(
        r#"{{
        "spline": [[0, 0, 0], [0, {length}, 0]], "depth": {depth}, "width": 0.002, "pitch": 0.004,
        "entry": {{"position": [-0.006, 0.003, 0], "tangent": [0, 0, -1], "plane_normal": [0, -1, 0]}},
        "exit":  {{"position": [0.006, 0.003, 0],  "tangent": [0, 0, 1],  "plane_normal": [0, -1, 0]}}
        {extra}
    }}"#
    )
}

fn plan_checked(w: &WoundSpec) -> needle_planner::MultiThrowPlan {
    let plan = plan_wound(w, &Settings::default()).unwrap_or_else(|e| panic!("{e}"));
    for (j, t) in plan.throws.iter().enumerate() {
        let v = verify_plan(t, 50);
        assert!(v.max() <= 1e-6, "throw {j}: {v:?}");
    }
    plan
}

#[test]
fn unknown_keys_are_refused_by_name_at_any_depth() {
    for (extra, field) in [
        (r#", "obstacle": []"#, "obstacle"),
        (
            r#", "obstacles": [{"sphere": {"centre": [0,0,-0.01], "radiu": 0.001}}]"#,
            "obstacles[0].sphere.radiu",
        ),
        (
            r#", "obstacles": [{"cylinder": {"centre": [0,0,-0.01]}}]"#,
            "obstacles[0]",
        ),
        (r#", "gamma": {"start": 300, "ramp": 0.01}"#, "gamma.ramp"),
        (
            r#", "surface": {"plane": {"point": [0,0,0], "up": [0,0,1]}}"#,
            "surface.plane.up",
        ),
        (
            r#", "entry_tolerance": {"position": 1e-4, "angle": 0.1}"#,
            "entry_tolerance.angle",
        ),
        (r#", "throw_orientation": "sideways""#, "throw_orientation"),
        // an empty key (found by the fuzz loop: it used to be named by an empty string)
        (r#", "": 1"#, "\"\""),
        (r#", "gamma": {"start": 1, "": 1}"#, "gamma.\"\""),
    ] {
        let text = wound_json(0.012, 0.003, extra);
        match WoundSpec::from_json(&text) {
            Err(PlanError::InvalidInput { field: f, reason }) => {
                assert_eq!(f, field, "{extra}: {reason}")
            }
            other => panic!("{extra}: {other:?}"),
        }
    }
}

#[test]
fn bad_values_in_the_new_keys_name_the_field() {
    for (extra, field) in [
        (
            r#", "obstacles": [{"sphere": {"centre": [0,0,-0.01], "radius": -1}}]"#,
            "obstacles[0].sphere.radius",
        ),
        (
            r#", "obstacles": [{"box": {"centre": [0,0,-0.01], "half_extents": [0.001, 0, 0.001]}}]"#,
            "obstacles[0].box.half_extents[1]",
        ),
        (
            r#", "obstacles": [{"convex_mesh": {"vertices": [[0,0,0],[1,0,0],[0,1,0],[1,1,0]]}}]"#,
            "obstacles[0].convex_mesh.vertices",
        ),
        (r#", "gamma": {"start": 100, "end": 200}"#, "gamma.end"),
        (r#", "gamma": {"start": 100}, "gamma0": 50"#, "gamma"),
        (
            r#", "surface": {"plane": {"point": [0,0,0], "normal": [0,0,0]}}"#,
            "surface.plane.normal",
        ),
        (
            r#", "surface": {"height_field": {"origin": [0,0], "spacing": [0.001, 0.001], "heights": [[0, 0, 0], [0, 0]]}}"#,
            "surface.height_field.heights[1]",
        ),
        (
            r#", "surface": {"plane": {"point": [0,0,-0.002], "normal": [0,0,1]}}"#,
            "entry.position",
        ),
        (
            r#", "exit_tolerance": {"position": 0}"#,
            "exit_tolerance.position",
        ),
        (
            r#", "exit_tolerance": {"position": 1e-4, "orientation": 0.1}"#,
            "exit_tolerance.orientation",
        ),
    ] {
        let w = WoundSpec::from_json(&wound_json(0.012, 0.003, extra))
            .unwrap_or_else(|e| panic!("{extra}: {e}"));
        match throw_specs(&w) {
            Err(PlanError::InvalidInput { field: f, reason }) => {
                assert_eq!(f, field, "{extra}: {reason}")
            }
            other => panic!("{extra}: {other:?}"),
        }
    }
}

#[test]
fn an_obstacle_across_the_bite_is_a_proven_refusal() {
    // a slab 1 mm thick across the bite at its middle, 40 mm wide and deep, under a plane
    // surface: every path short enough for an 80 mm needle must pass through it
    let extra = r#", "surface": {"plane": {"point": [0,0,0], "normal": [0,0,1]}},
        "obstacles": [{"box": {"centre": [0, 0.003, -0.02], "half_extents": [0.0005, 0.045, 0.0205]}}]"#;
    let w = WoundSpec::from_json(&wound_json(0.012, 0.003, extra)).unwrap();
    match throw_specs(&w) {
        Err(PlanError::ObstacleCoversBite { field, throw, .. }) => {
            assert_eq!(field, "obstacles[0]");
            assert_eq!(throw, 0);
        }
        other => panic!("{other:?}"),
    }
    // the same slab only 10 mm wide is no proof (the path may go round it)
    let extra = extra.replace("0.045", "0.005");
    let w = WoundSpec::from_json(&wound_json(0.012, 0.003, &extra)).unwrap();
    assert!(throw_specs(&w).is_ok());
}

#[test]
fn obstacles_and_the_surface_are_kept_clear() {
    // a sphere where the throws' natural arcs would pass, and a box further along
    let extra = r#", "surface": {"plane": {"point": [0,0,0], "normal": [0,0,1]}},
        "obstacles": [{"sphere": {"centre": [0.0035, 0.003, -0.0055], "radius": 0.0012}},
                      {"box": {"centre": [-0.004, 0.007, -0.006], "half_extents": [0.001, 0.001, 0.001], "rotation": [0, 0, 0.5]}}]"#;
    let w = WoundSpec::from_json(&wound_json(0.008, 0.003, extra)).unwrap();
    let plan = plan_checked(&w);
    assert_eq!(plan.throws.len(), 2);
    for t in &plan.throws {
        // the zones include both obstacles and the surface
        assert!(t.spec.zones.len() >= 4, "{:?}", t.spec.zones);
        for i in 0..=200 {
            let p = t
                .pose_at(t.trajectory_length * i as f64 / 200.0)
                .translation
                .vector;
            assert!(p.z <= 1e-4 + 1e-9, "above the surface: {p}");
            let c = Vector3::new(0.0035, 0.003, -0.0055);
            assert!((p - c).norm() >= 0.0012 + w.safety_margin - 1e-6);
        }
    }
}

#[test]
fn gamma_schedule_and_tolerances_are_honoured() {
    let extra = r#", "gamma": {"start": 300, "end": 60, "ramp_length": 0.006},
        "exit_tolerance": {"position": 5e-4}, "entry_tolerance": {"position": 2e-4, "orientation": 0.05}"#;
    let w = WoundSpec::from_json(&wound_json(0.008, 0.003, extra)).unwrap();
    let plan = plan_checked(&w);
    for t in &plan.throws {
        assert_eq!(
            t.spec.gamma,
            GammaSchedule::Ramp {
                start: 300.0,
                end: 60.0,
                ramp_length: Some(0.006)
            }
        );
        // the bounds are the schedule at the plan's own step length
        let expect = t.spec.gamma.bounds_for(t.steps(), t.step_length);
        for (g, e) in t.gamma_bounds.iter().zip(&expect) {
            assert!(
                *g <= e + 1e-9 || t.deviations.iter().all(|d| d[0].hypot(d[1]) <= *e + 1e-9),
                "{g} vs {e}"
            );
        }
        assert!(
            (expect[t.steps() - 1] - 60.0).abs() < 1e-9,
            "ends at 60 1/m"
        );
        let x = (t.poses[t.steps()].translation.vector - t.spec.exit.translation.vector).amax();
        assert!(x <= 5e-4 + 1e-9);
    }
}

#[test]
fn throws_follow_the_tangent_of_a_curved_wound() {
    // a 30 mm arc of radius 30 mm
    let r: f64 = 0.03;
    let pts: Vec<String> = (0..=6)
        .map(|k| {
            let a = 0.03 * k as f64 / 6.0 / r;
            format!("[{}, {}, 0]", r * (1.0 - a.cos()), r * a.sin())
        })
        .collect();
    let text = format!(
        r#"{{ "spline": [{}], "depth": 0.003, "width": 0.002, "pitch": 0.006,
        "entry": {{"position": [-0.005, 0.0, 0], "tangent": [0, 0, -1], "plane_normal": [0, -1, 0]}},
        "exit":  {{"position": [0.005, 0.0, 0],  "tangent": [0, 0, 1],  "plane_normal": [0, -1, 0]}} }}"#,
        pts.join(", ")
    );
    let w = WoundSpec::from_json(&text).unwrap();
    let specs = throw_specs(&w).unwrap();
    assert!(specs.len() >= 4);
    let spline = needle_planner::WoundSpline::new(&w.spline).unwrap();
    let angle_to_tangent = |s: &needle_planner::ThrowSpec| {
        let mid = Point3::from(0.5 * (s.entry.translation.vector + s.exit.translation.vector));
        let t = spline.tangent_at(spline.project(&mid));
        (s.entry.rotation * Vector3::z()).angle(&-t)
    };
    let a0 = angle_to_tangent(&specs[0]);
    assert!(a0 < 0.1, "the first throw is across the wound: {a0}");
    for s in &specs {
        let mid = Point3::from(0.5 * (s.entry.translation.vector + s.exit.translation.vector));
        // the needle plane turns with the wound: its normal keeps its angle to the tangent
        let a = angle_to_tangent(s);
        assert!(
            (a - a0).abs() < 0.02,
            "plane normal at {a} rad to the tangent, first {a0}"
        );
        // the bite is centred on the wound
        assert!((spline.point_at(spline.project(&mid)) - mid).norm() < 1e-4);
    }
    let plan = plan_checked(&w);
    assert_eq!(plan.throws.len(), specs.len());
    // the report's placement keeps the first throw's orientation
    let mut constant = w.clone();
    constant.throw_orientation = needle_planner::ThrowOrientation::Constant;
    let specs = throw_specs(&constant).unwrap();
    for s in &specs {
        assert!(s.entry.rotation.angle_to(&specs[0].entry.rotation) < 1e-12);
    }
}

#[test]
fn a_height_field_surface_is_stayed_below() {
    // a surface bulging 1 mm up around the wound, sampled every 2 mm
    let heights: Vec<String> = (0..11)
        .map(|i| {
            let row: Vec<String> = (0..11)
                .map(|j| {
                    let (x, y) = (-0.01 + 0.002 * j as f64, -0.004 + 0.002 * i as f64);
                    let h = 0.001 * (-(x * x + (y - 0.006).powi(2)) / 1e-4).exp();
                    format!("{h}")
                })
                .collect();
            format!("[{}]", row.join(", "))
        })
        .collect();
    let h0 = 0.001 * (-(0.006f64.powi(2) + 0.003f64.powi(2)) / 1e-4).exp();
    let text = format!(
        r#"{{ "spline": [[0, 0, 0], [0, 0.008, 0]], "depth": 0.003, "width": 0.002, "pitch": 0.004,
        "entry": {{"position": [-0.006, 0.003, {h0}], "tangent": [0, 0, -1], "plane_normal": [0, -1, 0]}},
        "exit":  {{"position": [0.006, 0.003, {h0}],  "tangent": [0, 0, 1],  "plane_normal": [0, -1, 0]}},
        "surface": {{"height_field": {{"origin": [-0.01, -0.004], "spacing": [0.002, 0.002], "heights": [{}]}}}} }}"#,
        heights.join(", ")
    );
    let w = WoundSpec::from_json(&text).unwrap();
    let plan = plan_checked(&w);
    assert_eq!(plan.throws.len(), 2);
}

/// Wounds of the kinds the planner used to refuse ("solver ended with Infeasible").
#[test]
fn wounds_the_old_planner_gave_up_on_are_planned() {
    // a short straight wound: a single 6 mm throw
    let w = WoundSpec::from_json(&wound_json(0.006, 0.003, "")).unwrap();
    plan_checked(&w);
    // an 8 mm deep bite of 12 mm
    let w = WoundSpec::from_json(&wound_json(0.008, 0.008, "")).unwrap();
    plan_checked(&w);
    // a surface tilted 20° about the wound's axis (entry and exit on it, orthogonal to it)
    let (s, c) = 20f64.to_radians().sin_cos();
    let text = format!(
        r#"{{ "spline": [[0, 0, 0], [0, 0.009, 0]], "depth": 0.003, "width": 0.002, "pitch": 0.003,
        "entry": {{"position": [{ex}, 0.003, {ez}], "tangent": [{tx}, 0, {tz}], "plane_normal": [0, -1, 0]}},
        "exit":  {{"position": [{xx}, 0.003, {xz}], "tangent": [{nx}, 0, {nz}], "plane_normal": [0, -1, 0]}},
        "surface_normal": [{nx}, 0, {nz}] }}"#,
        ex = -0.006 * c,
        ez = 0.006 * s,
        xx = 0.006 * c,
        xz = -0.006 * s,
        tx = -s,
        tz = -c,
        nx = s,
        nz = c,
    );
    let w = WoundSpec::from_json(&text).unwrap();
    plan_checked(&w);
}

/// Found by the fuzz loop: a 1e305 m box made the layout panic; huge values are refused by
/// name, and a box of a million metres is still laid out without a panic.
#[test]
fn huge_values_are_refused_by_name() {
    let base = wound_json(
        0.008,
        0.003,
        r#", "surface": {"plane": {"point": [0,0,0], "normal": [0,0,1]}},
        "obstacles": [{"box": {"centre": [-0.004, 0.007, -0.006], "half_extents": [0.001, HALF, 0.001], "rotation": [0, 0, 0.5]}}]"#,
    );
    let w = WoundSpec::from_json(&base.replace("HALF", "0.001e308")).unwrap();
    match throw_specs(&w) {
        Err(PlanError::InvalidInput { field, .. }) => {
            assert_eq!(field, "obstacles[0].box.half_extents[1]")
        }
        other => panic!("{other:?}"),
    }
    let w = WoundSpec::from_json(&base.replace("HALF", "1e6")).unwrap();
    let _ = throw_specs(&w);
}
