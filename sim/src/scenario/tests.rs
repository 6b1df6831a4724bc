use super::random::{random_scenario, MAX_RANDOM_TILT, NEEDLES};
use super::*;
use crate::world::tissue::TissueModel;

#[test]
fn the_default_scenario_is_the_main_jobs_world() {
    let s = Scenario::default();
    s.validate().unwrap();
    assert_eq!(s.tissue(), TissuePhantom::default());
    assert_eq!(s.needle.needle(), SutureNeedle::default());
    let mut cfg = WorldConfig::default();
    s.configure_world(&mut cfg);
    assert_eq!(cfg, WorldConfig::default());
    assert_eq!(
        s.suture.thread_length(),
        mts_fsm::ThreadConfig::default().length
    );
    // `{}` is the default, and the default survives a round trip through JSON bit for bit
    assert_eq!(Scenario::from_json("{}").unwrap(), s);
    assert_eq!(Scenario::from_json(&s.to_json()).unwrap(), s);
}

#[test]
fn unknown_keys_and_bad_values_are_refused_by_name() {
    let cases = [
        (r#"{"phantom": {"tilt_deg": 10}}"#, "phantom.tilt_deg"),
        (r#"{"colour": 1}"#, "colour"),
        (r#"{"phantom": {"tilt": 0.7}}"#, "phantom.tilt"),
        (r#"{"phantom": {"tilt": "x"}}"#, "phantom.tilt"),
        (r#"{"wound": {"shape": "arc"}}"#, "wound.radius"),
        (r#"{"wound": {"shape": "zigzag"}}"#, "wound.shape"),
        (r#"{"wound": {"radius": 0.04}}"#, "wound.radius"),
        (
            r#"{"wound": {"shape": "arc", "radius": 0.005}}"#,
            "wound.radius",
        ),
        (r#"{"needle": {"length": 0.0395}}"#, "needle.length"),
        (
            r#"{"needle": {"arc_fraction": 0.3}}"#,
            "needle.arc_fraction",
        ),
        (r#"{"suture": {"throws": 9}}"#, "suture.throws"),
        (
            r#"{"suture": {"throws": 12, "pitch": 0.003}}"#,
            "suture.throws",
        ),
        (r#"{"suture": {"bite_width": 0.04}}"#, "suture.bite_width"),
        (r#"{"wound": {"centre": [0.03, 0.0]}}"#, "wound"),
        (r#"{"camera": {"elevation": 2.0}}"#, "camera.elevation"),
        (
            r#"{"errors": {"kinematic": {"translation": 0.001}}}"#,
            "errors.kinematic",
        ),
        (
            r#"{"phantom": {"position": [0, 0, 1e400]}}"#,
            "phantom.position[2]",
        ),
        ("[", "."),
        (r#"{"": 1}"#, "."),
    ];
    for (text, field) in cases {
        match Scenario::from_json(text) {
            Ok(_) => panic!("{text} was accepted"),
            Err(e) => {
                assert!(
                    e.field() == field || e.field().starts_with(&format!("{field}.")),
                    "{text}: {e} names {:?}, not {field:?}",
                    e.field()
                );
                assert!(e.to_string().contains(e.field()), "{e}");
            }
        }
    }
}

#[test]
fn curved_wounds_have_their_length_and_radius() {
    for (shape, radius) in [(WoundShape::Arc, 0.04), (WoundShape::S, -0.03)] {
        let w = WoundLayout {
            shape,
            length: 0.03,
            radius: Some(radius),
            heading: 0.3,
            centre: [0.002, -0.001],
            ..WoundLayout::default()
        };
        w.validate().unwrap();
        let pts = w.control_points();
        // the control points lie on the curve: the spline through them is as long as asked
        let ph = TissuePhantom {
            wound: w.wound(),
            ..TissuePhantom::default()
        };
        let m = TissueModel::new(ph).unwrap();
        assert!(
            (m.wound_length() - 0.03).abs() < 2e-5,
            "{}",
            m.wound_length()
        );
        // the midpoint is at the centre, heading as asked
        let mid = pts[pts.len() / 2];
        assert!(
            (mid[0] - 0.002).abs() < 1e-9 && (mid[1] + 0.001).abs() < 1e-9,
            "{mid:?}"
        );
        let next = pts[pts.len() / 2 + 1];
        let h = (next[1] - mid[1]).atan2(next[0] - mid[0]);
        let k = if shape == WoundShape::S { -1.0 } else { 1.0 } / radius;
        let expected = 0.3 + 0.5 * k * (next[0] - mid[0]).hypot(next[1] - mid[1]);
        assert!((h - expected).abs() < 1e-5, "{h} vs {expected}");
        // an arc's points are all `radius` from one centre
        if shape == WoundShape::Arc {
            let c = [
                mid[0] - radius * 0.3f64.sin(),
                mid[1] + radius * 0.3f64.cos(),
            ];
            for p in &pts {
                let d = (p[0] - c[0]).hypot(p[1] - c[1]);
                assert!((d - radius.abs()).abs() < 1e-9, "{d}");
            }
        }
    }
}

#[test]
fn a_tilted_phantom_answers_in_its_own_frame() {
    let s = Scenario {
        phantom: PhantomPlacement {
            tilt: 20f64.to_radians(),
            tilt_axis: 0.0,
            position: [0.005, 0.0, 0.002],
            ..PhantomPlacement::default()
        },
        ..Scenario::default()
    };
    s.validate().unwrap();
    let m = TissueModel::new(s.tissue()).unwrap();
    let pose = s.phantom.surface_in_world();
    // tilted about x: the normal leans towards −y
    let n = m.normal();
    assert!(
        (n.z - 20f64.to_radians().cos()).abs() < 1e-12 && n.y < 0.0,
        "{n}"
    );
    // 2 mm along the normal below a point 3 mm to the left of the wound's middle: skin, 2 mm
    let p = pose * Point3::new(0.0, 0.003, -0.0005);
    assert_eq!(
        m.region(&p),
        crate::world::Region::Skin(crate::world::Side::Left)
    );
    assert!((m.depth(&p) - 0.0005).abs() < 1e-12);
    // the same lab point on a level phantom is somewhere else entirely
    let level = TissueModel::new(TissuePhantom::default()).unwrap();
    assert!((level.depth(&p) - m.depth(&p)).abs() > 1e-4);
    // surface points are on the tilted plane, and the centre line too
    let q = m.surface_point(&(pose * Point3::new(0.001, 0.002, -0.004)));
    assert!(m.depth(&q).abs() < 1e-12);
    for c in m.centre_line() {
        assert!(m.depth(&c).abs() < 1e-12);
    }
    let wc = m.wound_coords(&p);
    assert!(
        (wc.lateral - 0.003).abs() < 1e-9 && (wc.along - 0.015).abs() < 1e-9,
        "{wc:?}"
    );
}

#[test]
fn random_scenarios_follow_the_documented_generator() {
    let mut shapes = [0usize; 3];
    for seed in 0..200 {
        let s = random_scenario(seed);
        s.validate().unwrap_or_else(|e| panic!("seed {seed}: {e}"));
        assert_eq!(s, random_scenario(seed), "seed {seed} is not deterministic");
        assert!(s.phantom.tilt <= MAX_RANDOM_TILT);
        assert!((4..=8).contains(&s.suture.throws));
        assert!(NEEDLES
            .iter()
            .any(|n| n.0 == s.needle.length && n.1 == s.needle.arc_fraction));
        match s.wound.shape {
            WoundShape::Straight => shapes[0] += 1,
            WoundShape::Arc => shapes[1] += 1,
            WoundShape::S => shapes[2] += 1,
            WoundShape::Points => panic!("the generator draws no point wounds"),
        }
        if let Some(r) = s.wound.radius {
            assert!(r.abs() >= 0.025);
        }
        // the needle's natural arc over the bite is at least as deep as the suture
        let r = s.needle.needle().radius;
        let half = 0.5 * s.suture.bite_width;
        assert!(r - (r * r - half * half).sqrt() > s.suture.depth);
    }
    assert!(shapes.iter().all(|&n| n > 40), "{shapes:?}");
}

#[test]
fn the_shipped_scenarios_are_valid() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let mut n = 0;
    for e in std::fs::read_dir(&dir).unwrap() {
        let p = e.unwrap().path();
        if p.extension().is_some_and(|x| x == "json") {
            Scenario::from_file(&p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
            n += 1;
        }
    }
    assert!(n >= 5, "{n} scenarios in {}", dir.display());
    let d = Scenario::from_file(&dir.join("default.json")).unwrap();
    assert_eq!(d, Scenario::default());
}
