//! # mts-crtk-core: CRTK over ROS 2, without the simulator
//!
//! Labs run the dVRK with ROS 2: the dVRK console publishes each arm as CRTK topics
//! (`/PSM1/measured_js`, `/PSM1/servo_jp`, …) and their tools talk to those over DDS. This crate
//! speaks the same topics with a pure-Rust ROS 2 client (`ros2-client` over RustDDS: DDS/RTPS,
//! no ROS installation), both ways, over any `mts-hal` arm:
//!
//! | module | what |
//! |---|---|
//! | [`msg`] | the ROS 2 message types of the dVRK's topics, defined once (serde CDR, ROS 2 type names) |
//! | [`convert`] | between `mts-hal` values and those messages |
//! | [`ros`] | a ROS 2 node on a DDS domain; an arm's topic names; the QoS |
//! | [`server`] | [`server::ArmServer`]: any `mts-hal` arm served as the dVRK's topics, behind the HAL's safety decorators |
//! | [`client`] | [`client::CrtkArm`]: someone else's arm, through its topics, as a `mts-hal` `Arm` + `Gripper` |
//! | [`lockstep`] | [`lockstep::LockstepLink`]: a server and its clients in one process on a virtual clock, every message delivered before the clock moves on (the simulator's `--arms crtk`) |
//! | [`record`] | [`record::Recorder`]: CRTK topics (state and commands) and messages of the caller's own as an MCAP file of ROS 2 CDR messages with their schemas |
//!
//! It depends on neither the driver nor the simulator, so that both the simulator's main job
//! (`mts-sim run --arms crtk:…`, `--record`) and the server binary `mts-crtk` (package
//! `mts-crtk`, which serves simulated or real arms: `mts-crtk serve --sim PSM1,PSM2`) build
//! on it; `mts_crtk` re-exports every module under the same names.
//!
//! ```
//! use mts_crtk_core::msg::{JointState, RosMessage};
//! use mts_crtk_core::ros::ArmTopics;
//! // the DDS names ROS 2 gives the dVRK's topics
//! assert_eq!(JointState::dds_type_name(), "sensor_msgs::msg::dds_::JointState_");
//! assert_eq!(ArmTopics::new("PSM1").unwrap().topic("jaw/measured_js"), "/PSM1/jaw/measured_js");
//! ```

pub mod client;
pub mod convert;
pub mod lockstep;
pub mod msg;
pub mod record;
pub mod ros;
pub mod server;

/// The ROS 2 client library the endpoints are made with (its `Subscription` and `Publisher`
/// appear in this crate's API).
pub use ros2_client;
