//! `mts-sim run --record`: a single-throw trial on kinematic arms recorded as MCAP, read back
//! with `mts_crtk_core::record::read` and decoded from CDR: every topic with its ROS 2 schema,
//! the world's truth each period, the state machine's transitions, its needle estimates, and
//! the stereo pairs as JPEG; and the run itself unchanged by the recording.

use mts_crtk_core::msg::{self, CompressedImage, JointState, PoseStamped, StringStamped};
use mts_crtk_core::record::{read, RecordedMessage};
use mts_sim::plant::ErrorProfile;
use mts_sim::run::{run_trial, ArmBackend, RunOptions};
use mts_sim::scenario::Scenario;
use std::collections::BTreeMap;

fn single_throw() -> RunOptions {
    let scenario = Scenario::from_file(
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios/single-throw.json"),
    )
    .expect("the single-throw scenario");
    RunOptions {
        arms: ArmBackend::Kinematic,
        kinematic_error: (0.0, 0.0),
        registration_error: (0.0, 0.0),
        ideal_camera: true,
        scenarios: vec![scenario],
        ..RunOptions::default()
    }
    .with_errors(ErrorProfile::None)
}

fn decode<M: msg::RosMessage>(m: &RecordedMessage) -> M {
    msg::from_cdr(&m.data).unwrap_or_else(|e| panic!("{}: {e}", m.topic))
}

#[test]
fn a_recorded_trial_reads_back_with_every_topic() {
    let dir = std::env::temp_dir().join(format!("mts-record-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("trial.mcap");
    let plain = run_trial(&single_throw(), 0).expect("the lab sets up");
    let opts = RunOptions {
        record: Some(path.clone()),
        ..single_throw()
    };
    let t = run_trial(&opts, 0).expect("the lab sets up");
    assert!(t.success, "{:?}", t.world_outcomes);
    // the recording changes nothing in the run
    assert_eq!(t.world_events, plain.world_events);
    assert_eq!(t.task.total_time, plain.task.total_time);

    let bytes = std::fs::read(&path).unwrap();
    let all = read(&bytes).expect("a readable MCAP file");
    let _ = std::fs::remove_dir_all(&dir);
    let mut by_topic: BTreeMap<&str, Vec<&RecordedMessage>> = BTreeMap::new();
    for m in &all {
        by_topic.entry(m.topic.as_str()).or_default().push(m);
    }
    let schema = |t: &str| by_topic.get(t).map(|v| v[0].schema.as_str());
    for (topic, ty) in [
        ("/PSM1/measured_js", "sensor_msgs/msg/JointState"),
        ("/PSM1/measured_cp", "geometry_msgs/msg/PoseStamped"),
        ("/PSM2/jaw/measured_js", "sensor_msgs/msg/JointState"),
        ("/world/needle", "geometry_msgs/msg/PoseStamped"),
        ("/world/PSM1/tip", "geometry_msgs/msg/PoseStamped"),
        ("/world/PSM2/jaw", "sensor_msgs/msg/JointState"),
        ("/task/state", "crtk_msgs/msg/StringStamped"),
        ("/task/needle_estimate", "geometry_msgs/msg/PoseStamped"),
        ("/task/needle_belief", "geometry_msgs/msg/PoseStamped"),
        (
            "/camera/left/image/compressed",
            "sensor_msgs/msg/CompressedImage",
        ),
        (
            "/camera/right/image/compressed",
            "sensor_msgs/msg/CompressedImage",
        ),
    ] {
        assert_eq!(schema(topic), Some(ty), "{topic}: {:?}", by_topic.keys());
    }
    // the world's truth every control period of the task (10 ms)
    let needle = &by_topic["/world/needle"];
    let periods = (t.sim_time / 0.01).round() as usize;
    assert!(
        needle.len().abs_diff(periods) <= 2,
        "{} needle poses for {periods} periods",
        needle.len()
    );
    let p: PoseStamped = decode(needle[0]);
    assert_eq!(p.header.frame_id, "world");
    let q = p.pose.orientation;
    assert!((q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w - 1.0).abs() < 1e-9);
    let jaw: JointState = decode(by_topic["/world/PSM2/jaw"][0]);
    assert_eq!(jaw.position.len(), 1);
    // the state machine's transitions, in time order, each a change
    let states: Vec<String> = by_topic["/task/state"]
        .iter()
        .map(|m| decode::<StringStamped>(m).string)
        .collect();
    assert!(states.len() > 5, "{states:?}");
    assert!(states.windows(2).all(|w| w[0] != w[1]), "{states:?}");
    assert!(states.iter().any(|s| s.contains("s2")), "{states:?}");
    let times: Vec<u64> = by_topic["/task/state"].iter().map(|m| m.log_time).collect();
    assert!(times.windows(2).all(|w| w[0] < w[1]), "{times:?}");
    // an estimate per frame the task took, stamped with its exposure, before it was logged
    let estimates = &by_topic["/task/needle_estimate"];
    assert_eq!(estimates.len(), t.perception.len());
    assert!(estimates.iter().all(|m| m.publish_time <= m.log_time));
    // the stereo pairs as JPEG, one a frame the camera captured
    let left = &by_topic["/camera/left/image/compressed"];
    assert_eq!(left.len(), by_topic["/camera/right/image/compressed"].len());
    assert!(!left.is_empty() && left.len() as u64 <= t.frames);
    let image: CompressedImage = decode(left[0]);
    assert_eq!(image.format, "jpeg");
    assert_eq!(&image.data[..3], b"\xff\xd8\xff");
    assert_eq!(image.header.frame_id, "left_camera");
}
