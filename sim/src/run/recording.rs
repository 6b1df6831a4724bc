//! `mts-sim run --record FILE.mcap`: a trial recorded as MCAP, ROS 2 CDR messages with their
//! `ros2msg` schemas (through `mts_crtk_core::record::Recorder`, the recorder of
//! `mts-crtk record`), the form Foxglove, PlotJuggler and the `mcap` Python readers open as a
//! ROS 2 recording. Log and publish times are the lab's clock as ROS time (epoch 0: ROS's
//! "sim time"); every message is logged when the runner writes it, and published at its stamp.
//!
//! | topic | type | what |
//! |---|---|---|
//! | `/PSM1/…`, `/PSM2/…` (the arms' namespaces) | the dVRK's ([`mts_crtk_core::record::ARM_TOPICS`]) | `--arms crtk`: every CRTK topic of each arm as it went over DDS, state and commands (the recorder subscribes to them like any ROS 2 tool, from its subscriptions' matching on; the last messages in flight at the end may be missing). Other arms: `measured_js`, `measured_cp`, `jaw/measured_js` read through the HAL each period (no commands: those arms have no topics) |
//! | `/task/state` | `crtk_msgs/StringStamped` | the state machine's state, `throw K: LABEL`, on each change |
//! | `/task/needle_estimate` | `geometry_msgs/PoseStamped` | each needle estimate the state machine took, in its world frame (`task`: the left camera as its calibration has it), stamped with the frame's exposure |
//! | `/task/needle_belief` | `geometry_msgs/PoseStamped` | the state machine's believed needle after each estimate (`task` frame) |
//! | `/world/needle`, `/world/PSM1/tip`, `/world/PSM2/tip` | `geometry_msgs/PoseStamped` | the world's truth each period (frame `world`): the needle, the true tool tips |
//! | `/world/PSM1/jaw`, `/world/PSM2/jaw` | `sensor_msgs/JointState` | the true jaw angles |
//! | `/camera/left/image/compressed`, `/camera/right/image/compressed` | `sensor_msgs/CompressedImage` | every stereo pair the state machine's camera captured (JPEG, quality 90), stamped with its exposure |

use super::crtk::CrtkOptions;
use crate::render::FrameTap;
use crate::world::{ArmInput, World};
use mts_crtk_core::convert;
use mts_crtk_core::msg::{self, RosMessage};
use mts_crtk_core::record::{RecordError, RecordSummary, Recorder};
use mts_crtk_core::ros::{ArmTopics, RosNode};
use mts_fsm::Manipulator;
use mts_hal::{HalError, Image};
use nalgebra::Isometry3;
use std::io::BufWriter;
use std::path::Path;
use std::sync::{Arc, Mutex};
use std::time::Duration;

/// Why a recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordingError {
    /// The MCAP recorder (file, encoding, subscriptions).
    #[error("recording: {0}")]
    Record(#[from] RecordError),
    /// The recorder's DDS participant.
    #[error("recording: {0}")]
    Ros(#[from] mts_crtk_core::ros::RosError),
    /// A stereo image could not be compressed.
    #[error("recording: JPEG of a {width}x{height} image: {reason}")]
    Jpeg {
        /// Width, pixels.
        width: u32,
        /// Height, pixels.
        height: u32,
        /// The encoder's words.
        reason: String,
    },
}

/// What a run recording writes each period; see the module docs.
pub struct RunRecorder {
    rec: Recorder<BufWriter<std::fs::File>>,
    /// `--arms crtk`: the participant whose subscriptions take the arms' topics.
    node: Option<RosNode>,
    /// The arms' names (the world's topics) and namespaces (the arms' topics).
    arms: [ArmTopics; 2],
    frames: FrameTap,
    last_state: Option<String>,
}

impl std::fmt::Debug for RunRecorder {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RunRecorder")
            .field("crtk", &self.node.is_some())
            .finish_non_exhaustive()
    }
}

fn at(t: Duration) -> msg::Header {
    convert::header(msg::Time::from_duration(t), "")
}

fn pose(t: Duration, frame: &str, p: &Isometry3<f64>) -> msg::PoseStamped {
    msg::PoseStamped {
        header: convert::header(msg::Time::from_duration(t), frame),
        pose: convert::pose_msg(p),
    }
}

/// JPEG quality of the recorded stereo pairs (OpenCV's 0–100; a 1280×960 pair of the
/// renderer's noisy images is about 4 MB as PNG).
const JPEG_QUALITY: i32 = 90;

fn jpeg(image: &Image) -> Result<Vec<u8>, RecordingError> {
    use opencv::core::{Vector, VectorToVec};
    let bad = |reason: String| RecordingError::Jpeg {
        width: image.width,
        height: image.height,
        reason,
    };
    let bgr = needle_tracker::cv_image::bgr_from_image(image).map_err(|e| bad(e.to_string()))?;
    let params = Vector::from_slice(&[opencv::imgcodecs::IMWRITE_JPEG_QUALITY, JPEG_QUALITY]);
    let mut out = Vector::<u8>::new();
    match opencv::imgcodecs::imencode(".jpg", &bgr, &mut out, &params) {
        Ok(true) => Ok(out.to_vec()),
        Ok(false) => Err(bad("imencode wrote nothing".into())),
        Err(e) => Err(bad(e.to_string())),
    }
}

impl RunRecorder {
    /// A recording to `path` of a trial whose arms are named `names` (`PSM1`, `PSM2`); with
    /// `crtk` (`--arms crtk`) it subscribes to both arms' CRTK topics on trial `trial`'s domain.
    ///
    /// # Errors
    /// [`RecordingError`] naming what failed.
    pub fn create(
        path: &Path,
        names: [&str; 2],
        crtk: Option<&CrtkOptions>,
        trial: usize,
    ) -> Result<Self, RecordingError> {
        let mut rec = Recorder::create(path)?;
        let (arms, node) = match crtk {
            Some(c) => {
                let mut node = RosNode::new(c.domain_of(trial), "mts_sim_record")?;
                for ns in &c.namespaces {
                    rec.record_arm(&mut node, ns)?;
                }
                let t = |i: usize| ArmTopics::new(&c.namespaces[i]);
                ([t(0)?, t(1)?], Some(node))
            }
            None => ([ArmTopics::new(names[0])?, ArmTopics::new(names[1])?], None),
        };
        Ok(Self {
            rec,
            node,
            arms,
            frames: Arc::new(Mutex::new(None)),
            last_state: None,
        })
    }

    /// Where the task's camera leaves its frames for the recording.
    pub fn frame_tap(&self) -> FrameTap {
        self.frames.clone()
    }

    fn write<M: RosMessage>(
        &mut self,
        topic: &str,
        now: Duration,
        stamp: Duration,
        m: &M,
    ) -> Result<(), RecordingError> {
        Ok(self.rec.write(topic, now, stamp, m)?)
    }

    /// Whether the arms' topics come from DDS (`--arms crtk`); else the runner gives each
    /// arm's state through [`RunRecorder::arm_state`].
    pub fn takes_arm_topics(&self) -> bool {
        self.node.is_some()
    }

    /// Arm `i`'s `measured_js`, `measured_cp` and `jaw/measured_js` read through the HAL
    /// (arms without topics), logged at lab time `now`.
    ///
    /// # Errors
    /// [`RecordingError`] when a message cannot be encoded or written.
    pub fn arm_state(
        &mut self,
        i: usize,
        now: Duration,
        arm: &mut dyn Manipulator<Error = HalError>,
    ) -> Result<(), RecordingError> {
        let Some(t) = self.arms.get(i).cloned() else {
            return Ok(());
        };
        let names: Vec<String> = arm
            .configuration_js()
            .iter()
            .map(|j| j.name.clone())
            .collect();
        if let Ok(js) = arm.measured_js() {
            let m = convert::joint_state_msg(&js, &names, at(js.timestamp));
            self.write(&t.topic("measured_js"), now, js.timestamp, &m)?;
        }
        if let Ok(cp) = arm.measured_cp() {
            let frame = format!("{}_base", t.arm_name());
            let m = convert::pose_stamped_msg(
                &cp,
                convert::header(msg::Time::from_duration(cp.timestamp), &frame),
            );
            self.write(&t.topic("measured_cp"), now, cp.timestamp, &m)?;
        }
        if let Ok(js) = arm.jaw_measured_js() {
            let m = convert::joint_state_msg(&js, &["jaw".into()], at(js.timestamp));
            self.write(&t.topic("jaw/measured_js"), now, js.timestamp, &m)?;
        }
        Ok(())
    }

    /// A needle estimate the state machine took at lab time `now`, of the frame exposed at
    /// `exposure`, and its belief after it (both in the task's frame).
    ///
    /// # Errors
    /// [`RecordingError`] when a message cannot be encoded or written.
    pub fn estimate(
        &mut self,
        now: Duration,
        exposure: Duration,
        estimate: &Isometry3<f64>,
        belief: &Isometry3<f64>,
    ) -> Result<(), RecordingError> {
        let e = pose(exposure, "task", estimate);
        self.write("/task/needle_estimate", now, exposure, &e)?;
        self.write("/task/needle_belief", now, now, &pose(now, "task", belief))
    }

    /// One period at lab time `now`: the arms' topics taken from DDS (`--arms crtk`), the
    /// state machine's state `state` when it changed, the world's truth (`world`, the arms'
    /// true `inputs`) and the newest stereo pair the task's camera captured (JPEG).
    ///
    /// # Errors
    /// [`RecordingError`] when a message cannot be encoded or written.
    pub fn period(
        &mut self,
        now: Duration,
        state: String,
        world: &World,
        inputs: &[ArmInput; 2],
    ) -> Result<(), RecordingError> {
        if self.node.is_some() {
            self.rec.poll(now)?;
        }
        if self.last_state.as_deref() != Some(state.as_str()) {
            let m = msg::StringStamped {
                header: at(now),
                string: state.clone(),
            };
            self.write("/task/state", now, now, &m)?;
            self.last_state = Some(state);
        }
        self.write(
            "/world/needle",
            now,
            now,
            &pose(now, "world", &world.needle_in_world()),
        )?;
        for (i, input) in inputs.iter().enumerate() {
            let name = self.arms[i].arm_name().to_string();
            let tip = pose(now, "world", &input.tip_in_world);
            self.write(&format!("/world/{name}/tip"), now, now, &tip)?;
            let jaw = msg::JointState {
                header: at(now),
                name: vec!["jaw".into()],
                position: vec![input.jaw_angle],
                ..Default::default()
            };
            self.write(&format!("/world/{name}/jaw"), now, now, &jaw)?;
        }
        let frame = self.frames.lock().unwrap_or_else(|e| e.into_inner()).take();
        if let Some(f) = frame {
            for (side, image) in [("left", &f.left), ("right", &f.right)] {
                let m = msg::CompressedImage {
                    header: convert::header(
                        msg::Time::from_duration(f.timestamp),
                        &format!("{side}_camera"),
                    ),
                    format: "jpeg".into(),
                    data: jpeg(image)?,
                };
                self.write(
                    &format!("/camera/{side}/image/compressed"),
                    now,
                    f.timestamp,
                    &m,
                )?;
            }
        }
        Ok(())
    }

    /// Takes what is still arriving (`--arms crtk`: the last period's messages, for up to
    /// 50 ms of wall time), writes the summary and the footer.
    ///
    /// # Errors
    /// [`RecordingError`] when the file cannot be finished.
    pub fn finish(mut self, now: Duration) -> Result<RecordSummary, RecordingError> {
        if self.node.is_some() {
            for _ in 0..5 {
                std::thread::sleep(Duration::from_millis(10));
                self.rec.poll(now)?;
            }
        }
        let (summary, mut file) = self.rec.finish()?;
        std::io::Write::flush(&mut file).map_err(|source| {
            RecordingError::Record(RecordError::File {
                path: "the recording".into(),
                source,
            })
        })?;
        Ok(summary)
    }
}
