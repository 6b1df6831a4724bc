//! The SCP solver on real problems: every check is on a plan the solver produced, recomputed
//! here from the returned poses and controls (not from the solver's own statistics).

use nalgebra::{Isometry3, Point3, Vector3, Vector6};
use needle_planner::lie::se3_exp;
use needle_planner::zones::StayOutZone;
use needle_planner::{
    plan_throw, replan_from, tip_pose, verify_plan, GammaSchedule, NeedleModel, NeedleSpec,
    PlanError, PlanStatus, PoseConstraint, Settings, ThrowPlan, ThrowSpec,
};

fn wound_throw(chord: f64, depth: f64) -> ThrowSpec {
    let entry = tip_pose(Point3::origin(), -Vector3::z(), -Vector3::y());
    let exit = tip_pose(Point3::new(chord, 0.0, 0.0), Vector3::z(), -Vector3::y());
    let mut s = ThrowSpec::new(entry, exit);
    let w = 0.2 * chord;
    s.zones.push(
        StayOutZone::aabb(
            Point3::new(0.5 * chord - 0.5 * w, -0.005, -depth),
            Point3::new(0.5 * chord + 0.5 * w, 0.005, 0.005),
        )
        .unwrap(),
    );
    s
}

/// Every constraint of the SPP recomputed from the plan's poses and controls
/// ([`verify_plan`], 40 samples per arc for the zones), plus the plan's own consistency.
fn check_plan(plan: &ThrowPlan, tol: f64) {
    let t_n = plan.steps();
    assert_eq!(plan.deviations.len(), t_n);
    let v = verify_plan(plan, 40);
    assert!(v.kinematic <= 1e-6, "kinematic residual {}", v.kinematic);
    assert!(v.max() <= tol, "violations {v:?}");
    // γ_t monotone (4.3), the needle's curvature is the plan's
    assert!(plan.gamma_bounds.windows(2).all(|w| w[1] <= w[0]));
    assert!((plan.curvature - 1.0 / plan.needle.radius).abs() < 1e-9 * plan.curvature);
    if matches!(plan.spec.entry_constraint, PoseConstraint::Fixed) {
        let d = plan.poses[0].inverse() * plan.spec.entry;
        assert!(d.translation.vector.norm() < 1e-9 && d.rotation.angle() < 1e-9);
    }
}

#[test]
fn plans_under_a_wound_with_a_catalogue_needle() {
    let spec = wound_throw(0.010, 0.003);
    let plan = plan_throw(&spec, &Settings::default()).expect("plan");
    assert_eq!(plan.status, PlanStatus::Converged);
    check_plan(&plan, 1e-6);
    let choice = plan.needle_choice.as_ref().expect("catalogue choice");
    assert!(!choice.reason.is_empty());
    // the needle is a catalogue needle: whole millimetres
    let mm = plan.needle.length() * 1e3;
    assert!((mm - mm.round()).abs() < 1e-6, "{mm}");
    // the path passes below the wound (depth 3 mm + margin)
    let deepest = plan
        .poses
        .iter()
        .map(|p| p.translation.z)
        .fold(0.0, f64::min);
    assert!(deepest <= -0.0035 + 1e-6, "deepest {deepest}");
    eprintln!(
        "needle {:.0} mm {} ; TL {:.2} mm ; {} its, {} QPs, {:.1} ms",
        mm,
        plan.needle.arc_fraction,
        plan.trajectory_length * 1e3,
        plan.stats.iterations,
        plan.stats.qp_solves,
        plan.stats.solve_time * 1e3
    );
}

#[test]
fn continuous_curvature_with_gamma_schedule() {
    let mut spec = wound_throw(0.012, 0.002);
    spec.needle = NeedleModel::Continuous {
        arc_fraction: 0.5,
        min_radius: 0.002,
        max_radius: 0.05,
    };
    spec.gamma = GammaSchedule::Linear { initial: 100.0 };
    spec.exit_constraint = PoseConstraint::Position { tolerance: 1e-4 };
    let plan = plan_throw(&spec, &Settings::default()).expect("plan");
    check_plan(&plan, 1e-6);
}

#[test]
fn replans_from_a_perturbed_measured_pose() {
    let spec = wound_throw(0.010, 0.003);
    let set = Settings::default();
    let plan = plan_throw(&spec, &set).expect("plan");
    let k = 6;
    // the tracker sees the needle 0.2 mm deeper (away from its centre) and tilted by 0.02 rad
    let measured = plan.poses[k] * se3_exp(&Vector6::new(0.0, -2e-4, 1e-4, 0.0, 0.01, 0.02));
    let re = replan_from(&plan, k, &measured, &set).expect("re-plan");
    assert_eq!(re.start_step, k);
    assert_eq!(re.steps(), plan.steps() - k);
    assert!((re.poses[0].translation.vector - measured.translation.vector).norm() < 1e-12);
    assert_eq!(re.needle, plan.needle, "the needle in hand is kept");
    check_plan(&re, 1e-6);
    // the needle already inserted counts against its length
    assert!((re.spec.inserted_length - k as f64 * plan.step_length).abs() < 1e-12);
    // a measured pose far off the plan (2 mm sideways, out of the needle plane, with γ = 0)
    // cannot reach the exit: reported, not faked
    let mut rigid = plan.clone();
    rigid.gamma_bounds = vec![0.0; plan.steps()];
    let far = plan.poses[k] * se3_exp(&Vector6::new(0.0, 0.0, 2e-3, 0.0, 0.0, 0.0));
    match replan_from(&rigid, k, &far, &set) {
        Err(PlanError::NotConverged { tried, .. }) => assert_eq!(tried.len(), 1, "{tried:?}"),
        Ok(p) => check_plan(&p, 1e-6),
        Err(e) => panic!("{e}"),
    }
    assert!(matches!(
        replan_from(&plan, plan.steps(), &measured, &set),
        Err(PlanError::StepOutOfRange { .. })
    ));
}

#[test]
fn impossible_depth_is_reported_not_faked() {
    // 40 mm deep wound, 10 mm bite, needle fixed at radius 6 mm: no plan exists
    let mut spec = wound_throw(0.010, 0.040);
    spec.needle = NeedleModel::Fixed(NeedleSpec {
        radius: 0.006,
        arc_fraction: 0.5,
    });
    match plan_throw(&spec, &Settings::default()) {
        Err(PlanError::NotConverged { violations, tried }) => {
            assert!(violations.max() > 1e-6);
            // the whole ladder was tried before the answer
            assert!(tried.len() >= 5, "{tried:?}");
            assert!(tried.iter().any(|t| t.contains("T = 40")), "{tried:?}");
        }
        other => panic!("expected NotConverged, got {other:?}"),
    }
}

#[test]
fn bad_input_is_a_typed_error() {
    let mut spec = wound_throw(0.010, 0.003);
    spec.grip_length = f64::NAN;
    match plan_throw(&spec, &Settings::default()) {
        Err(PlanError::InvalidInput { field, .. }) => assert_eq!(field, "grip_length"),
        other => panic!("{other:?}"),
    }
    assert!(matches!(
        Settings::builder().steps(1).build(),
        Err(PlanError::InvalidSettings { field: "steps", .. })
    ));
    let _ = Isometry3::<f64>::identity();
}
