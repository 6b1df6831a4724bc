//! The recorder against the server over RustDDS (in a private network namespace, root; else one
//! line and a skip): an ideal arm served, commanded through the client while
//! [`Recorder`] records its topics; the MCAP file read back with the `mcap` crate must hold every
//! topic with its ROS 2 schema and CDR messages that decode to what was sent.

use mts_crtk::client::{ClientOptions, CrtkArm};
use mts_crtk::msg::{self, RosMessage};
use mts_crtk::record::{Recorder, ARM_TOPICS};
use mts_crtk::ros::RosNode;
use mts_crtk::server::{guard, ArmServer, GuardConfig, ServerOptions};
use mts_hal::mock::IdealArm;
use mts_hal::{Arm, Clock, StateCommand, SystemClock, UtcClock};
use nalgebra::{Isometry3, Vector3};
use std::collections::BTreeMap;
use std::sync::Arc;
use std::time::{Duration, Instant};

#[test]
fn a_run_recorded_as_mcap_reads_back_with_schemas_and_cdr() {
    let r = hil_tests::netns::in_netns(|_| {
        use hil_tests::netns::ip;
        if !(ip(&["link", "set", "lo", "multicast", "on"])
            && ip(&["route", "add", "224.0.0.0/4", "dev", "lo"]))
        {
            return None;
        }
        record_a_run();
        Some(())
    });
    match r {
        Ok(Some(())) => {}
        Ok(None) => println!("a_run_recorded_as_mcap: skipped: no multicast route on lo"),
        Err(why) => println!("a_run_recorded_as_mcap: skipped: {why}"),
    }
}

fn record_a_run() {
    let clock = Arc::new(SystemClock::new());
    let arm = IdealArm::new("PSM1", clock.clone());
    let joints = arm.configuration_js().to_vec();
    let epoch = UtcClock.now().saturating_sub(clock.now());
    let mut server = ArmServer::new(
        RosNode::new(23, "server").unwrap(),
        vec![(
            "PSM1".to_string(),
            guard(arm, clock.clone(), &GuardConfig::default()),
        )],
        ServerOptions::default(),
        epoch,
    )
    .unwrap();
    let mut client = CrtkArm::new(
        RosNode::new(23, "client").unwrap(),
        "PSM1",
        ClientOptions {
            joints,
            busy_grace: Duration::from_millis(100),
        },
        UtcClock,
    )
    .unwrap();
    let mut node = RosNode::new(23, "recorder").unwrap();
    let mut rec = Recorder::new(std::io::Cursor::new(Vec::new())).unwrap();
    rec.record_arm(&mut node, "/PSM1").unwrap();

    let goal = Isometry3::new(Vector3::new(0.02, 0.01, -0.12), Vector3::zeros());
    let mut phase = 0;
    let t0 = Instant::now();
    while t0.elapsed() < Duration::from_secs(20) {
        server.step(clock.now());
        rec.poll(UtcClock.now()).unwrap();
        let Ok(s) = client.operating_state() else {
            std::thread::sleep(Duration::from_millis(1));
            continue;
        };
        match phase {
            0 => {
                client.state_command(StateCommand::Enable).unwrap();
                phase = 1;
            }
            1 if s.state == mts_hal::OperatingState::Enabled => {
                client.state_command(StateCommand::Home).unwrap();
                phase = 2;
            }
            2 if s.is_ready() => {
                client.move_cp(&goal).unwrap();
                phase = 3;
            }
            3 if s.is_ready() => {
                // an out-of-range goal: refused, on `error`
                client.move_jp(&[0.0, 0.0, 0.9, 0.0, 0.0, 0.0]).unwrap();
                phase = 4;
            }
            4 if rec.summary().messages.contains_key("/PSM1/error")
                && rec.summary().messages.get("/PSM1/measured_js") > Some(&20) =>
            {
                break;
            }
            _ => {}
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    assert_eq!(phase, 4, "the run did not get through: {:?}", rec.summary());
    let (summary, cursor) = rec.finish().unwrap();
    let bytes = cursor.into_inner();

    // read it back: every channel, its schema, and the messages
    let mut channels: BTreeMap<String, (String, String, String)> = BTreeMap::new();
    let mut counts: BTreeMap<String, u64> = BTreeMap::new();
    let mut move_cp = None;
    let mut names = None;
    let mut refused = None;
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        let s = m
            .channel
            .schema
            .as_ref()
            .expect("every channel has a schema");
        channels.insert(
            m.channel.topic.clone(),
            (
                s.name.clone(),
                s.encoding.clone(),
                m.channel.message_encoding.clone(),
            ),
        );
        *counts.entry(m.channel.topic.clone()).or_default() += 1;
        assert!(
            m.log_time > 1_600_000_000_000_000_000,
            "log time is ROS time"
        );
        match m.channel.topic.as_str() {
            "/PSM1/move_cp" => move_cp = Some(msg::from_cdr::<msg::PoseStamped>(&m.data).unwrap()),
            "/PSM1/measured_js" => {
                names = Some(msg::from_cdr::<msg::JointState>(&m.data).unwrap().name)
            }
            "/PSM1/error" => {
                refused = Some(msg::from_cdr::<msg::StringStamped>(&m.data).unwrap().string)
            }
            _ => {}
        }
    }
    assert_eq!(counts, summary.messages);
    let (schema, enc, msg_enc) = &channels["/PSM1/measured_js"];
    assert_eq!(
        (schema.as_str(), enc.as_str(), msg_enc.as_str()),
        ("sensor_msgs/msg/JointState", "ros2msg", "cdr")
    );
    for (topic, ty) in [
        ("/PSM1/measured_cp", msg::PoseStamped::ros_type_name()),
        (
            "/PSM1/operating_state",
            msg::OperatingState::ros_type_name(),
        ),
        ("/PSM1/state_command", msg::StringStamped::ros_type_name()),
        ("/PSM1/move_jp", msg::JointState::ros_type_name()),
    ] {
        assert_eq!(channels[topic].0, ty, "{topic}");
    }
    let p = move_cp
        .expect("the move_cp command was recorded")
        .pose
        .position;
    assert!(
        (p.x - 0.02).abs() < 1e-12 && (p.z + 0.12).abs() < 1e-12,
        "{p:?}"
    );
    assert_eq!(names.unwrap(), ["x", "y", "z", "rx", "ry", "rz"]);
    assert!(refused.unwrap().contains("move_jp refused"));
    // every topic that carried something in this run is in the file (the rest of ARM_TOPICS,
    // servo_* and jaw commands, were not used)
    for (suffix, ty) in ARM_TOPICS {
        let topic = format!("/PSM1/{suffix}");
        if suffix.starts_with("servo") || suffix.starts_with("jaw/servo") || suffix == "jaw/move_jp"
        {
            continue;
        }
        assert_eq!(
            channels.get(&topic).map(|c| c.0.as_str()),
            Some(ty),
            "{topic}"
        );
    }
}
