//! Runs recorded as MCAP (the `mcap` crate): every CRTK topic of the arms, state and commands,
//! as ROS 2 CDR messages with their `ros2msg` schemas, the form Foxglove, PlotJuggler and the
//! `mcap` / `rosbags` Python readers open as a ROS 2 recording (profile `ros2`).
//!
//! [`Recorder::record_arm`] subscribes to an arm's topics (see [`ARM_TOPICS`]);
//! [`Recorder::poll`] writes what has arrived, each message logged at the time it is given
//! (ROS time) and published at its header's stamp; [`Recorder::write`] adds a message of the
//! caller's own (a needle estimate, say) on a topic of its own; [`read`] reads a recording back. Chunks are not compressed, so
//! that any reader opens the file without a codec.

use crate::msg::{self, RosMessage};
use crate::ros::{ArmTopics, RosError, RosNode};
use ros2_client::Subscription;
use std::collections::BTreeMap;
use std::io::{Seek, Write};
use std::time::Duration;

/// Why a recording failed.
#[derive(Debug, thiserror::Error)]
pub enum RecordError {
    /// The MCAP writer (I/O, or a record it refused).
    #[error("MCAP: {0}")]
    Mcap(#[from] mcap::McapError),
    /// A subscription could not be made.
    #[error(transparent)]
    Ros(#[from] RosError),
    /// A message could not be encoded.
    #[error(transparent)]
    Cdr(#[from] msg::CdrError),
    /// The file could not be created.
    #[error("{path}: {source}")]
    File {
        /// The path.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
}

/// An arm's topics the recorder takes: `(suffix, ROS type)`.
pub const ARM_TOPICS: [(&str, &str); 16] = [
    ("measured_js", "sensor_msgs/msg/JointState"),
    ("setpoint_js", "sensor_msgs/msg/JointState"),
    ("measured_cp", "geometry_msgs/msg/PoseStamped"),
    ("setpoint_cp", "geometry_msgs/msg/PoseStamped"),
    ("measured_cv", "geometry_msgs/msg/TwistStamped"),
    ("jaw/measured_js", "sensor_msgs/msg/JointState"),
    ("jaw/setpoint_js", "sensor_msgs/msg/JointState"),
    ("operating_state", "crtk_msgs/msg/OperatingState"),
    ("error", "crtk_msgs/msg/StringStamped"),
    ("state_command", "crtk_msgs/msg/StringStamped"),
    ("servo_jp", "sensor_msgs/msg/JointState"),
    ("move_jp", "sensor_msgs/msg/JointState"),
    ("servo_cp", "geometry_msgs/msg/PoseStamped"),
    ("move_cp", "geometry_msgs/msg/PoseStamped"),
    ("jaw/servo_jp", "sensor_msgs/msg/JointState"),
    ("jaw/move_jp", "sensor_msgs/msg/JointState"),
];

/// A message type whose header stamp the recorder reads.
trait Stamped {
    fn stamp(&self) -> msg::Time;
}

macro_rules! stamped {
    ($($t:ty),*) => {$(
        impl Stamped for $t {
            fn stamp(&self) -> msg::Time {
                self.header.stamp
            }
        }
    )*};
}
stamped!(
    msg::CompressedImage,
    msg::JointState,
    msg::PoseStamped,
    msg::TwistStamped,
    msg::WrenchStamped,
    msg::OperatingState,
    msg::StringStamped
);

/// What one subscription has brought: `(channel, publish time ns, CDR)`.
type Taken = Vec<(u16, u64, Vec<u8>)>;

trait Tap {
    fn take(&mut self) -> Result<Taken, msg::CdrError>;
}

struct TopicTap<M> {
    sub: Subscription<M>,
    channel: u16,
}

fn nanos(t: msg::Time) -> u64 {
    t.to_duration().map_or(0, |d| d.as_nanos() as u64)
}

impl<M: RosMessage + Stamped> Tap for TopicTap<M> {
    fn take(&mut self) -> Result<Taken, msg::CdrError> {
        let mut out = Vec::new();
        while let Ok(Some((m, _))) = self.sub.take() {
            out.push((self.channel, nanos(m.stamp()), msg::to_cdr(&m)?));
        }
        Ok(out)
    }
}

/// What a recording holds, per topic.
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct RecordSummary {
    /// Messages written per topic.
    pub messages: BTreeMap<String, u64>,
}

/// An MCAP recording of CRTK topics.
pub struct Recorder<W: Write + Seek> {
    writer: mcap::Writer<W>,
    taps: Vec<Box<dyn Tap>>,
    schemas: BTreeMap<String, u16>,
    channels: BTreeMap<String, u16>,
    topics: BTreeMap<u16, String>,
    sequence: u32,
    summary: RecordSummary,
}

impl<W: Write + Seek> std::fmt::Debug for Recorder<W> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Recorder")
            .field("channels", &self.channels.keys().collect::<Vec<_>>())
            .finish_non_exhaustive()
    }
}

impl Recorder<std::io::BufWriter<std::fs::File>> {
    /// A recording to a new file at `path`.
    ///
    /// # Errors
    /// [`RecordError::File`], [`RecordError::Mcap`].
    pub fn create(path: &std::path::Path) -> Result<Self, RecordError> {
        let f = std::fs::File::create(path).map_err(|source| RecordError::File {
            path: path.display().to_string(),
            source,
        })?;
        Self::new(std::io::BufWriter::new(f))
    }
}

impl<W: Write + Seek> Recorder<W> {
    /// A recording into `w` (profile `ros2`, uncompressed chunks).
    ///
    /// # Errors
    /// [`RecordError::Mcap`] when the header cannot be written.
    pub fn new(w: W) -> Result<Self, RecordError> {
        let writer = mcap::WriteOptions::new()
            .profile("ros2")
            .library(concat!("mts-crtk-core ", env!("CARGO_PKG_VERSION")))
            .compression(None)
            .create(w)?;
        Ok(Self {
            writer,
            taps: Vec::new(),
            schemas: BTreeMap::new(),
            channels: BTreeMap::new(),
            topics: BTreeMap::new(),
            sequence: 0,
            summary: RecordSummary::default(),
        })
    }

    /// The channel of `topic` carrying `M` (made on first use).
    fn channel<M: RosMessage>(&mut self, topic: &str) -> Result<u16, RecordError> {
        if let Some(c) = self.channels.get(topic) {
            return Ok(*c);
        }
        let name = M::ros_type_name();
        let schema = match self.schemas.get(&name) {
            Some(s) => *s,
            None => {
                let s = self
                    .writer
                    .add_schema(&name, "ros2msg", M::DEFINITION.as_bytes())?;
                self.schemas.insert(name, s);
                s
            }
        };
        let c = self
            .writer
            .add_channel(schema, topic, "cdr", &BTreeMap::new())?;
        self.channels.insert(topic.to_string(), c);
        self.topics.insert(c, topic.to_string());
        Ok(c)
    }

    fn tap<M: RosMessage + Stamped>(
        &mut self,
        node: &mut RosNode,
        topic: &str,
    ) -> Result<(), RecordError> {
        let channel = self.channel::<M>(topic)?;
        let sub = node.subscription::<M>(topic)?;
        self.taps.push(Box::new(TopicTap { sub, channel }));
        Ok(())
    }

    /// Subscribes (on `node`) to every topic of [`ARM_TOPICS`] of the arm under `namespace`.
    ///
    /// # Errors
    /// [`RecordError::Ros`] for a bad namespace or a subscription DDS refuses.
    pub fn record_arm(&mut self, node: &mut RosNode, namespace: &str) -> Result<(), RecordError> {
        let t = ArmTopics::new(namespace)?;
        for (suffix, ty) in ARM_TOPICS {
            let topic = t.topic(suffix);
            match ty {
                "sensor_msgs/msg/JointState" => self.tap::<msg::JointState>(node, &topic)?,
                "geometry_msgs/msg/PoseStamped" => self.tap::<msg::PoseStamped>(node, &topic)?,
                "geometry_msgs/msg/TwistStamped" => self.tap::<msg::TwistStamped>(node, &topic)?,
                "crtk_msgs/msg/OperatingState" => self.tap::<msg::OperatingState>(node, &topic)?,
                _ => self.tap::<msg::StringStamped>(node, &topic)?,
            }
        }
        Ok(())
    }

    fn put(
        &mut self,
        channel: u16,
        log: u64,
        publish: u64,
        data: &[u8],
    ) -> Result<(), RecordError> {
        self.sequence = self.sequence.wrapping_add(1);
        self.writer.write_to_known_channel(
            &mcap::records::MessageHeader {
                channel_id: channel,
                sequence: self.sequence,
                log_time: log,
                publish_time: if publish == 0 { log } else { publish },
            },
            data,
        )?;
        if let Some(t) = self.topics.get(&channel) {
            *self.summary.messages.entry(t.clone()).or_default() += 1;
        }
        Ok(())
    }

    /// Writes every message that has arrived, logged at `log_time` (ROS time); returns how many.
    ///
    /// # Errors
    /// [`RecordError`] when a message cannot be encoded or written.
    pub fn poll(&mut self, log_time: Duration) -> Result<usize, RecordError> {
        let log = log_time.as_nanos() as u64;
        let mut taken = Vec::new();
        for t in &mut self.taps {
            taken.extend(t.take()?);
        }
        for (c, publish, data) in &taken {
            self.put(*c, log, *publish, data)?;
        }
        Ok(taken.len())
    }

    /// Writes `m` on `topic` (a channel of its own, made on first use), logged at `log_time`.
    ///
    /// # Errors
    /// [`RecordError`] when it cannot be encoded or written.
    pub fn write<M: RosMessage>(
        &mut self,
        topic: &str,
        log_time: Duration,
        publish_time: Duration,
        m: &M,
    ) -> Result<(), RecordError> {
        let c = self.channel::<M>(topic)?;
        let data = msg::to_cdr(m)?;
        self.put(
            c,
            log_time.as_nanos() as u64,
            publish_time.as_nanos() as u64,
            &data,
        )
    }

    /// Messages written so far, per topic.
    pub fn summary(&self) -> &RecordSummary {
        &self.summary
    }

    /// Writes the summary section and the footer; returns what was written and the stream
    /// (flush a buffered file).
    ///
    /// # Errors
    /// [`RecordError::Mcap`].
    pub fn finish(mut self) -> Result<(RecordSummary, W), RecordError> {
        self.writer.finish()?;
        Ok((self.summary, self.writer.into_inner()))
    }
}

/// One message of a recording, as [`read`] returns it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedMessage {
    /// The channel's topic.
    pub topic: String,
    /// The channel's schema name (`sensor_msgs/msg/JointState`).
    pub schema: String,
    /// Log time, ns (ROS time).
    pub log_time: u64,
    /// Publish time, ns (the header's stamp where the message has one).
    pub publish_time: u64,
    /// The CDR payload ([`msg::from_cdr`]).
    pub data: Vec<u8>,
}

/// Every message of the MCAP recording `bytes`, in the file's order.
///
/// # Errors
/// [`RecordError::Mcap`] for a file the `mcap` reader refuses.
pub fn read(bytes: &[u8]) -> Result<Vec<RecordedMessage>, RecordError> {
    let mut out = Vec::new();
    for m in mcap::MessageStream::new(bytes)? {
        let m = m?;
        out.push(RecordedMessage {
            topic: m.channel.topic.clone(),
            schema: m
                .channel
                .schema
                .as_ref()
                .map(|s| s.name.clone())
                .unwrap_or_default(),
            log_time: m.log_time,
            publish_time: m.publish_time,
            data: m.data.into_owned(),
        });
    }
    Ok(out)
}
