//! Nothing leaks from the world to the state machine: one trial's set-up (kinematic arms, the
//! lab's calibration, registration and clicked wound), audited.
//!
//! - every value the runner sets in the task's configuration is on the documented list
//!   (`mts_sim::run::lab::HANDED`, shown in the `run` module's docs);
//! - every *observation* handed over differs from the world's truth it observes: the camera
//!   calibration from the renderer's, each registration from the true one, every wound point
//!   from the true centre line, the surface normal from the true one; and the tracker uses the
//!   calibration the camera reports, not another;
//! - and they are close to the truth (a lab's set-up, not noise): what a broken estimate would
//!   show.

use mts_sim::run::lab::{documented, Kind};
use mts_sim::run::{audit_trial, ArmBackend, RunOptions};

#[test]
fn the_state_machine_is_handed_only_listed_values_and_no_truth() {
    let opts = RunOptions {
        arms: ArmBackend::Kinematic,
        seed: 5,
        ..RunOptions::default()
    };
    let (audit, record) = audit_trial(&opts, 0).expect("the lab sets up");
    println!("{record:?}");

    // 1. the configuration: only listed paths differ from the defaults
    for (path, value) in &audit.config_changes {
        let row = documented(path).unwrap_or_else(|| {
            panic!("{path} = {value} is handed to the state machine but not on the list")
        });
        assert_ne!(row.kind, Kind::Device, "{path}");
    }

    // 2. the calibration: estimated, near the rig's but equal in none of its parameters (k3 is
    //    held at 0 by the lab's model, as the rig's is)
    let (est, rig) = (&audit.calibration, &audit.truth.rig_calibration);
    for (e, t) in [(&est.left, &rig.left), (&est.right, &rig.right)] {
        let (ek, tk) = (&e.intrinsics, &t.intrinsics);
        for (name, a, b, tol) in [
            ("fx", ek.fx, tk.fx, 40.0),
            ("fy", ek.fy, tk.fy, 40.0),
            ("cx", ek.cx, tk.cx, 20.0),
            ("cy", ek.cy, tk.cy, 20.0),
            ("k1", e.distortion.k1, t.distortion.k1, 0.1),
            ("p1", e.distortion.p1, t.distortion.p1, 0.01),
        ] {
            assert!(a != b, "{name} is the renderer's own {b}");
            assert!((a - b).abs() < tol, "{name} {a} is far from {b}");
        }
    }
    let d = (est.left_in_right.translation.vector - rig.left_in_right.translation.vector).norm();
    assert!(d > 0.0 && d < 5e-3, "stereo baseline off by {d} m");
    assert_eq!(
        audit.perception_calibration.as_ref(),
        Some(est),
        "the tracker must use the camera's reported calibration"
    );

    // 3. the registrations: estimated, within millimetres of the truth, equal to it nowhere
    assert_eq!(est.registrations.len(), 2);
    for (i, reg) in est.registrations.iter().enumerate() {
        let t = audit.truth.left_camera_in_base[i];
        let e = reg.left_camera_in_base;
        let dt = (e.translation.vector - t.translation.vector).norm();
        assert!(dt > 1e-9, "arm {i}'s registration is the true one");
        assert!(dt < 0.03, "arm {i}'s registration is {dt} m off");
        assert!(
            record.registration_error_mm_deg[i][0] < 5.0,
            "{:?}",
            record.registration_error_mm_deg
        );
    }

    // 4. the wound: clicked, no point on a true one, within a few millimetres of the line
    let truth = &audit.truth.wound_path;
    for p in &audit.surgeon.wound_path {
        let nearest = truth
            .iter()
            .map(|q| (p - q).norm())
            .fold(f64::INFINITY, f64::min);
        assert!(
            nearest > 1e-9,
            "wound point {p} is a true centre-line point"
        );
    }
    assert!(
        record.wound_error_mm > 0.0 && record.wound_error_mm < 3.0,
        "{record:?}"
    );
    let n = audit.surgeon.surface_normal;
    let angle = n.angle(&audit.truth.surface_normal);
    assert!(
        angle > 1e-9 && angle < 5f64.to_radians(),
        "normal off by {angle} rad"
    );
}
