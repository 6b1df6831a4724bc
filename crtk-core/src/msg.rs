//! The ROS 2 message types of the dVRK's CRTK topics, defined once for the server, the client
//! and the recorder.
//!
//! Each type is a plain struct whose fields are those of its `.msg` file, in the file's order,
//! so that serde's CDR encoding (what ROS 2's `rmw` puts on the wire: XCDR1, little endian, the
//! 4-byte encapsulation header added by the DDS layer) is byte-for-byte the ROS 2 one. The
//! [`RosMessage`] trait names each type as ROS 2 does (`sensor_msgs/msg/JointState`), from which
//! the DDS type name follows (`sensor_msgs::msg::dds_::JointState_`,
//! [`RosMessage::dds_type_name`]), and gives the `.msg` definition that the recorder writes as
//! the MCAP schema.
//!
//! Units are those of ROS (REP 103): m, rad, s, N, N·m; a [`Time`] is seconds and nanoseconds
//! since the UNIX epoch (ROS time).

use serde::{Deserialize, Serialize};

/// A message type with its ROS 2 name.
pub trait RosMessage: Serialize + for<'de> Deserialize<'de> + Clone + Send + 'static {
    /// Package, e.g. `"sensor_msgs"`.
    const PACKAGE: &'static str;
    /// Type, e.g. `"JointState"`.
    const NAME: &'static str;
    /// The `.msg` definition with its dependencies, in the `ros2msg` form that MCAP readers
    /// (Foxglove, `rosbags`, `mcap-ros2-support`) parse: the type's own fields, then each
    /// dependency after a line of `=` and `MSG: package/Type`.
    const DEFINITION: &'static str;

    /// `package/msg/Type`, the ROS 2 name (MCAP schema name).
    fn ros_type_name() -> String {
        format!("{}/msg/{}", Self::PACKAGE, Self::NAME)
    }

    /// `package::msg::dds_::Type_`, the DDS type name ROS 2 uses on the wire.
    fn dds_type_name() -> String {
        format!("{}::msg::dds_::{}_", Self::PACKAGE, Self::NAME)
    }
}

/// `builtin_interfaces/Time`: seconds and nanoseconds since the UNIX epoch (ROS time).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Time {
    /// Whole seconds.
    pub sec: i32,
    /// Nanoseconds, 0..1e9.
    pub nanosec: u32,
}

impl Time {
    /// From a time since the UNIX epoch (saturating at `i32::MAX` seconds).
    pub fn from_duration(d: std::time::Duration) -> Self {
        Self {
            sec: i32::try_from(d.as_secs()).unwrap_or(i32::MAX),
            nanosec: d.subsec_nanos(),
        }
    }

    /// As a time since the UNIX epoch; `None` for a negative time or nanoseconds ≥ 1e9.
    pub fn to_duration(self) -> Option<std::time::Duration> {
        let sec = u64::try_from(self.sec).ok()?;
        (self.nanosec < 1_000_000_000).then(|| std::time::Duration::new(sec, self.nanosec))
    }

    /// True for the zero time (ROS's "no stamp").
    pub fn is_zero(self) -> bool {
        self.sec == 0 && self.nanosec == 0
    }
}

/// `std_msgs/Header`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct Header {
    /// When the data was sampled (ROS time).
    pub stamp: Time,
    /// The frame the data is in (`""` for joint data).
    pub frame_id: String,
}

/// `sensor_msgs/JointState`: rad or m, rad/s or m/s, N·m or N, one entry per joint.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct JointState {
    /// Stamp and frame.
    pub header: Header,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions.
    pub position: Vec<f64>,
    /// Velocities (may be empty).
    pub velocity: Vec<f64>,
    /// Efforts (may be empty).
    pub effort: Vec<f64>,
}

/// `geometry_msgs/Point`, m.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Point {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/Vector3`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Vector3 {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
}

/// `geometry_msgs/Quaternion` (x, y, z, w).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quaternion {
    /// x.
    pub x: f64,
    /// y.
    pub y: f64,
    /// z.
    pub z: f64,
    /// w.
    pub w: f64,
}

impl Default for Quaternion {
    fn default() -> Self {
        Self {
            x: 0.0,
            y: 0.0,
            z: 0.0,
            w: 1.0,
        }
    }
}

/// `geometry_msgs/Pose`.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Pose {
    /// Position, m.
    pub position: Point,
    /// Orientation.
    pub orientation: Quaternion,
}

/// `geometry_msgs/PoseStamped`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct PoseStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The pose.
    pub pose: Pose,
}

/// `geometry_msgs/Twist`: m/s and rad/s.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Twist {
    /// Linear velocity, m/s.
    pub linear: Vector3,
    /// Angular velocity, rad/s.
    pub angular: Vector3,
}

/// `geometry_msgs/TwistStamped`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct TwistStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The twist.
    pub twist: Twist,
}

/// `geometry_msgs/Wrench`: N and N·m.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct Wrench {
    /// Force, N.
    pub force: Vector3,
    /// Torque, N·m.
    pub torque: Vector3,
}

/// `geometry_msgs/WrenchStamped`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct WrenchStamped {
    /// Stamp and frame.
    pub header: Header,
    /// The wrench.
    pub wrench: Wrench,
}

/// `crtk_msgs/OperatingState`: `state` is `"DISABLED"`, `"ENABLED"`, `"PAUSED"` or `"FAULT"`.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct OperatingState {
    /// Stamp.
    pub header: Header,
    /// The CRTK state, upper case.
    pub state: String,
    /// Homing done.
    pub is_homed: bool,
    /// A trajectory (or homing) runs.
    pub is_busy: bool,
}

/// `crtk_msgs/StringStamped` (the dVRK's `state_command`, `error`, `warning`, `status`).
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct StringStamped {
    /// Stamp.
    pub header: Header,
    /// The text.
    pub string: String,
}

/// `sensor_msgs/CompressedImage`: an image in a compressed format (`"png"`, `"jpeg"`), as
/// image transport's `compressed` topics carry it.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
pub struct CompressedImage {
    /// Exposure stamp and the camera's frame.
    pub header: Header,
    /// `"png"` or `"jpeg"`.
    pub format: String,
    /// The compressed bytes.
    pub data: Vec<u8>,
}

macro_rules! header_def {
    () => {
        "================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec"
    };
}

macro_rules! ros_message {
    ($t:ty, $pkg:literal, $name:literal, $def:expr) => {
        impl RosMessage for $t {
            const PACKAGE: &'static str = $pkg;
            const NAME: &'static str = $name;
            const DEFINITION: &'static str = $def;
        }
    };
}

ros_message!(
    JointState,
    "sensor_msgs",
    "JointState",
    concat!(
        "std_msgs/Header header\nstring[] name\nfloat64[] position\nfloat64[] velocity\n",
        "float64[] effort\n",
        header_def!()
    )
);

ros_message!(
    PoseStamped,
    "geometry_msgs",
    "PoseStamped",
    concat!(
        "std_msgs/Header header\ngeometry_msgs/Pose pose\n",
        header_def!(),
        "
================================================================================
MSG: geometry_msgs/Pose
geometry_msgs/Point position
geometry_msgs/Quaternion orientation
================================================================================
MSG: geometry_msgs/Point
float64 x
float64 y
float64 z
================================================================================
MSG: geometry_msgs/Quaternion
float64 x
float64 y
float64 z
float64 w"
    )
);

ros_message!(
    TwistStamped,
    "geometry_msgs",
    "TwistStamped",
    concat!(
        "std_msgs/Header header\ngeometry_msgs/Twist twist\n",
        header_def!(),
        "
================================================================================
MSG: geometry_msgs/Twist
geometry_msgs/Vector3 linear
geometry_msgs/Vector3 angular
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z"
    )
);

ros_message!(
    WrenchStamped,
    "geometry_msgs",
    "WrenchStamped",
    concat!(
        "std_msgs/Header header\ngeometry_msgs/Wrench wrench\n",
        header_def!(),
        "
================================================================================
MSG: geometry_msgs/Wrench
geometry_msgs/Vector3 force
geometry_msgs/Vector3 torque
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z"
    )
);

ros_message!(
    OperatingState,
    "crtk_msgs",
    "OperatingState",
    concat!(
        "std_msgs/Header header\nstring state\nbool is_homed\nbool is_busy\n",
        header_def!()
    )
);

ros_message!(
    StringStamped,
    "crtk_msgs",
    "StringStamped",
    concat!("std_msgs/Header header\nstring string\n", header_def!())
);

ros_message!(
    CompressedImage,
    "sensor_msgs",
    "CompressedImage",
    concat!(
        "std_msgs/Header header\nstring format\nuint8[] data\n",
        header_def!()
    )
);

/// The `std_msgs/Header` part shared by every definition above (exposed for tests and for
/// records of other types).
pub const HEADER_DEFINITION: &str = header_def!();

/// The 4-byte encapsulation header of a little-endian plain CDR payload (what ROS 2 writes, and
/// what an MCAP `cdr` message starts with).
pub const CDR_LE_HEADER: [u8; 4] = [0x00, 0x01, 0x00, 0x00];

/// A message that could not be encoded or decoded as CDR.
#[derive(Debug, thiserror::Error)]
pub enum CdrError {
    /// The payload is shorter than the encapsulation header.
    #[error("CDR payload of {len} bytes has no encapsulation header")]
    Short {
        /// Bytes given.
        len: usize,
    },
    /// The encapsulation is not plain CDR (big or little endian).
    #[error("CDR encapsulation {found:02x?} is not plain CDR (00 00 or 00 01)")]
    Encapsulation {
        /// The first two bytes.
        found: [u8; 2],
    },
    /// The serde CDR codec failed (a field that does not fit the type).
    #[error("{type_name}: {source}")]
    Codec {
        /// The ROS type.
        type_name: String,
        /// The codec's error.
        source: ros2_client::dds::rustdds::serialization::Error,
    },
}

/// `m` as a little-endian CDR payload with its encapsulation header (as on the wire and in
/// MCAP).
///
/// # Errors
/// [`CdrError::Codec`] if serde fails (not for the types of this module).
pub fn to_cdr<M: RosMessage>(m: &M) -> Result<Vec<u8>, CdrError> {
    use ros2_client::dds::rustdds::serialization::to_writer_with_rep_id;
    use ros2_client::dds::rustdds::RepresentationIdentifier;
    let mut out = CDR_LE_HEADER.to_vec();
    to_writer_with_rep_id(&mut out, m, RepresentationIdentifier::CDR_LE).map_err(|source| {
        CdrError::Codec {
            type_name: M::ros_type_name(),
            source,
        }
    })?;
    Ok(out)
}

/// Decodes a CDR payload (with its encapsulation header, either endianness).
///
/// # Errors
/// [`CdrError`] naming what was wrong.
pub fn from_cdr<M: RosMessage>(bytes: &[u8]) -> Result<M, CdrError> {
    use ros2_client::dds::rustdds::serialization::deserialize_from_cdr_with_rep_id;
    use ros2_client::dds::rustdds::RepresentationIdentifier;
    if bytes.len() < 4 {
        return Err(CdrError::Short { len: bytes.len() });
    }
    let rep = match [bytes[0], bytes[1]] {
        [0, 0] => RepresentationIdentifier::CDR_BE,
        [0, 1] => RepresentationIdentifier::CDR_LE,
        found => return Err(CdrError::Encapsulation { found }),
    };
    deserialize_from_cdr_with_rep_id::<M>(&bytes[4..], rep)
        .map(|(m, _)| m)
        .map_err(|source| CdrError::Codec {
            type_name: M::ros_type_name(),
            source,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn joint_state_cdr_is_the_ros2_layout() {
        // laid out by hand from the XCDR1 rules ROS 2 uses: alignment from the body's start,
        // strings as u32 length (with the NUL) + bytes + NUL, sequences as u32 count, f64 on 8
        let m = JointState {
            header: Header {
                stamp: Time { sec: 7, nanosec: 9 },
                frame_id: String::new(),
            },
            name: vec!["a".into()],
            position: vec![1.5],
            velocity: vec![],
            effort: vec![],
        };
        let b = to_cdr(&m).unwrap();
        let mut want = vec![0u8, 1, 0, 0];
        want.extend(7i32.to_le_bytes()); // 0
        want.extend(9u32.to_le_bytes()); // 4
        want.extend(1u32.to_le_bytes()); // 8: frame_id "" = length 1, NUL
        want.extend([0, 0, 0, 0]); // 12: NUL + 3 pad
        want.extend(1u32.to_le_bytes()); // 16: one name
        want.extend(2u32.to_le_bytes()); // 20: "a" + NUL
        want.extend([b'a', 0, 0, 0]); // 24: + 2 pad
        want.extend(1u32.to_le_bytes()); // 28: one position
        want.extend(1.5f64.to_le_bytes()); // 32: aligned on 8
        want.extend(0u32.to_le_bytes()); // 40: no velocity
        want.extend(0u32.to_le_bytes()); // 44: no effort
        assert_eq!(b, want);
        let back: JointState = from_cdr(&b).unwrap();
        assert_eq!(back, m);
    }

    #[test]
    fn from_cdr_names_a_bad_payload() {
        assert!(matches!(
            from_cdr::<JointState>(&[0, 1]),
            Err(CdrError::Short { len: 2 })
        ));
        assert!(matches!(
            from_cdr::<JointState>(&[0, 3, 0, 0, 1]),
            Err(CdrError::Encapsulation { found: [0, 3] })
        ));
        let e = from_cdr::<JointState>(&[0, 1, 0, 0, 1, 2]).unwrap_err();
        assert!(e.to_string().contains("sensor_msgs/msg/JointState"), "{e}");
    }

    #[test]
    fn dds_and_ros_type_names_follow_ros2_mangling() {
        assert_eq!(
            JointState::dds_type_name(),
            "sensor_msgs::msg::dds_::JointState_"
        );
        assert_eq!(JointState::ros_type_name(), "sensor_msgs/msg/JointState");
        assert_eq!(
            OperatingState::dds_type_name(),
            "crtk_msgs::msg::dds_::OperatingState_"
        );
    }

    #[test]
    fn every_definition_carries_the_header_it_uses() {
        for d in [
            JointState::DEFINITION,
            PoseStamped::DEFINITION,
            TwistStamped::DEFINITION,
            WrenchStamped::DEFINITION,
            OperatingState::DEFINITION,
            StringStamped::DEFINITION,
            CompressedImage::DEFINITION,
        ] {
            assert!(d.starts_with("std_msgs/Header header\n"), "{d}");
            assert!(d.contains(HEADER_DEFINITION), "{d}");
        }
    }

    #[test]
    fn time_round_trips_and_refuses_bad_nanoseconds() {
        let d = std::time::Duration::new(1_800_000_000, 123_456_789);
        assert_eq!(Time::from_duration(d).to_duration(), Some(d));
        let bad = Time {
            sec: 1,
            nanosec: 1_000_000_000,
        };
        assert_eq!(bad.to_duration(), None);
        assert_eq!(
            Time {
                sec: -1,
                nanosec: 0
            }
            .to_duration(),
            None
        );
        assert!(Time::default().is_zero());
    }
}
