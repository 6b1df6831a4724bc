//! The task through CRTK over ROS 2 (`mts-sim run --arms crtk:/PSM1,/PSM2`): the driver lab's
//! two PSMs (simulated boards with PSM physics behind `dvrk-driver`) served in-process as the
//! dVRK's CRTK topics, the state machine driving them through CRTK clients over real DDS
//! (RustDDS on both ends, UDP), in lockstep. Judged by the world (ground truth: the plants'
//! true tool tips behind the server), not by the state machine's belief.
//!
//! The trial is recorded (`--record`) and the recording read back: the CRTK topics as they
//! went over DDS, the state machine's commands among them.
//!
//! DDS discovery multicasts: the trial runs inside a private network namespace whose loopback
//! carries the multicast route (root; otherwise the test prints one line and skips).
//!
//! CI time: one single-throw trial (51 s simulated: 13-30 s wall in the test profile on a
//! loaded 2-core machine; the four-throw trial took 60 s: `mts-sim run --arms crtk --errors
//! none --ideal-camera`).

use mts_sim::plant::ErrorProfile;
use mts_sim::run::crtk::CrtkOptions;
use mts_sim::run::{run_trial, ArmBackend, RunError, RunOptions};
use mts_sim::scenario::Scenario;
use mts_sim::world::ThrowOutcome;

fn single_throw() -> RunOptions {
    let scenario = Scenario::from_file(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../sim/scenarios/single-throw.json"),
    )
    .expect("the single-throw scenario");
    RunOptions {
        arms: ArmBackend::Crtk,
        crtk: CrtkOptions {
            namespaces: vec!["/lab/PSM1".into(), "/lab/PSM2".into()],
            domain: 31,
        },
        kinematic_error: (0.0, 0.0),
        registration_error: (0.0, 0.0),
        ideal_camera: true,
        scenarios: vec![scenario],
        ..RunOptions::default()
    }
    .with_errors(ErrorProfile::None)
}

#[test]
fn a_throw_through_crtk_arms_over_dds() {
    let r = hil_tests::netns::in_netns(|_| {
        use hil_tests::netns::ip;
        let ok = ip(&["link", "set", "lo", "multicast", "on"])
            && ip(&["route", "add", "224.0.0.0/4", "dev", "lo"]);
        ok.then(|| {
            let path =
                std::env::temp_dir().join(format!("mts-crtk-task-{}.mcap", std::process::id()));
            let opts = RunOptions {
                record: Some(path.clone()),
                ..single_throw()
            };
            let t = run_trial(&opts, 0);
            let bytes = std::fs::read(&path);
            let _ = std::fs::remove_file(&path);
            (t, bytes)
        })
    });
    let (t, bytes) = match r {
        Ok(Some((t, bytes))) => (
            t.expect("the CRTK lab sets up"),
            bytes.expect("the recording"),
        ),
        Ok(None) => {
            println!("a_throw_through_crtk_arms_over_dds: skipped: no multicast route on the namespace's loopback");
            return;
        }
        Err(why) => {
            println!("a_throw_through_crtk_arms_over_dds: skipped: {why}");
            return;
        }
    };
    println!(
        "crtk: {}/{} throws, {:.1} s simulated, {:.1} s wall, outcomes {:?}",
        t.throws_completed, t.throws_attempted, t.sim_time, t.wall_time, t.world_outcomes
    );
    assert_eq!(t.world_outcomes.len(), 1, "{:?}", t.world_events);
    assert!(
        matches!(t.world_outcomes[0], ThrowOutcome::Succeeded),
        "{:?}",
        t.world_events
    );
    assert!(t.success && t.throws_completed == 1);
    // the driver lab behind the server ran its IO loop without a fault
    let io = t.io.expect("the driver lab's IO report");
    assert!(io.cycles > 0, "{io:?}");
    assert!(io.arms.iter().all(|a| a.faults == 0), "{:?}", io.arms);
    // the recording: every state topic as the server published it, the task's commands
    let all = mts_crtk_core::record::read(&bytes).expect("a readable MCAP file");
    let count = |topic: &str| all.iter().filter(|m| m.topic == topic).count();
    let periods = (t.sim_time / 0.01).round() as usize;
    for arm in ["/lab/PSM1", "/lab/PSM2"] {
        for suffix in [
            "measured_js",
            "measured_cp",
            "jaw/measured_js",
            "setpoint_cp",
        ] {
            let n = count(&format!("{arm}/{suffix}"));
            assert!(
                n + 200 > periods,
                "{arm}/{suffix}: {n} messages, {periods} periods"
            );
        }
        assert!(count(&format!("{arm}/operating_state")) > 0);
        assert!(count(&format!("{arm}/servo_cp")) > 100, "{arm}: servo_cp");
        assert!(
            count(&format!("{arm}/jaw/move_jp")) > 0,
            "{arm}: jaw/move_jp"
        );
    }
    let js = all
        .iter()
        .find(|m| m.topic == "/lab/PSM1/measured_js")
        .expect("measured_js");
    assert_eq!(js.schema, "sensor_msgs/msg/JointState");
    let m: mts_crtk_core::msg::JointState =
        mts_crtk_core::msg::from_cdr(&js.data).expect("a JointState");
    assert_eq!(m.position.len(), 6);
    assert!(count("/world/needle") > 0 && count("/task/state") > 0);
}

#[test]
fn bad_crtk_namespaces_are_refused_by_name() {
    for (namespaces, says) in [
        (vec!["PSM1".to_string(), "/PSM1".into()], "twice"),
        (vec!["PSM1".to_string()], "give two"),
        (vec!["PSM 1".to_string(), "PSM2".into()], "PSM 1"),
    ] {
        let opts = RunOptions {
            crtk: CrtkOptions {
                namespaces,
                domain: 0,
            },
            ..single_throw()
        };
        match run_trial(&opts, 0) {
            Err(RunError::Option { field, reason }) => {
                assert_eq!(field, "crtk");
                assert!(reason.contains(says), "{reason}");
            }
            other => panic!("{says}: {:?}", other.map(|t| t.success)),
        }
    }
}
