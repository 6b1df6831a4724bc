//! # mts-crtk: CRTK over ROS 2, both ways
//!
//! Labs run the dVRK with ROS 2: the dVRK console publishes each arm as CRTK topics
//! (`/PSM1/measured_js`, `/PSM1/servo_jp`, …) and their tools talk to those over DDS. This crate
//! speaks the same topics with a pure-Rust ROS 2 client (`ros2-client` over RustDDS: DDS/RTPS,
//! no ROS installation), both ways:
//!
//! | module | what |
//! |---|---|
//! | [`msg`] | the ROS 2 message types of the dVRK's topics, defined once (serde CDR, ROS 2 type names) |
//! | [`convert`] | between `mts-hal` values and those messages |
//! | [`ros`] | a ROS 2 node on a DDS domain; an arm's topic names; the QoS |
//! | [`server`] | [`server::ArmServer`]: any `mts-hal` arm served as the dVRK's topics, behind the HAL's safety decorators |
//! | [`client`] | [`client::CrtkArm`]: someone else's arm, through its topics, as a `mts-hal` `Arm` + `Gripper` |
//! | [`record`] | [`record::Recorder`]: the arms' CRTK topics (state and commands) as an MCAP file of ROS 2 CDR messages with their schemas |
//! | [`sim`] | the arms `mts-crtk serve` drives: simulated PSMs in-process (feature `sim`), or real boards through a dVRK port |
//!
//! All but [`sim`] are `mts-crtk-core`'s modules, re-exported under the same names: that crate
//! depends on neither the driver nor the simulator, so the simulator's main job builds on it too
//! (`mts-sim run --arms crtk:…`), while this crate's `sim` (and so `mts-crtk serve --sim`) builds
//! on the simulator.
//!
//! The binary `mts-crtk serve --sim PSM1,PSM2` serves simulated PSMs driven by `dvrk-driver`;
//! `mts-crtk serve --port udp:IP --io-config FILE` the same driver on real boards;
//! `mts-crtk record FILE.mcap --arms PSM1,PSM2` records every arm's topics.
//!
//! ```
//! use mts_crtk::msg::{JointState, RosMessage};
//! use mts_crtk::ros::ArmTopics;
//! // the DDS names ROS 2 gives the dVRK's topics
//! assert_eq!(JointState::dds_type_name(), "sensor_msgs::msg::dds_::JointState_");
//! assert_eq!(ArmTopics::new("PSM1").unwrap().topic("jaw/measured_js"), "/PSM1/jaw/measured_js");
//! ```

pub use mts_crtk_core::{client, convert, lockstep, msg, record, ros, ros2_client, server};
pub mod sim;
