//! Between `mts-hal`'s types and the ROS 2 messages of [`crate::msg`]: pure functions, the one
//! place where a stamp, a pose, a joint vector or an operating state changes form.
//!
//! Stamps: the HAL's timestamps are [`Duration`]s on the arm's clock; a message's stamp is ROS
//! time (since the UNIX epoch). The server adds an offset (ROS time at the arm clock's zero)
//! passed in by its caller, never read here. Incoming poses must be finite with a quaternion
//! of norm 1 ± [`QUATERNION_NORM_TOLERANCE`] (normalised then); joint vectors are taken by name
//! when the message names its joints.

use crate::msg;
use mts_hal::{CartesianState, JointInfo, OperatingState, OperatingStatus};
use nalgebra::{Isometry3, Quaternion, Translation3, UnitQuaternion};
use std::time::Duration;

/// How far from 1 the norm of an incoming quaternion may be (ROS tools send rounded ones).
pub const QUATERNION_NORM_TOLERANCE: f64 = 1e-3;

/// A message that does not make a HAL value; each variant names what was wrong.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConvertError {
    /// A value is NaN or infinite.
    #[error("{what} is not finite")]
    NonFinite {
        /// The field, e.g. `"position[2]"`, `"pose.orientation"`.
        what: String,
    },
    /// The quaternion is not a rotation.
    #[error("orientation quaternion has norm {norm}, not 1")]
    Quaternion {
        /// Its norm.
        norm: f64,
    },
    /// A joint vector of the wrong length.
    #[error("{got} joint positions for {want} joints")]
    Length {
        /// Given.
        got: usize,
        /// Expected.
        want: usize,
    },
    /// The message names a joint the arm does not have (or names one twice).
    #[error("joint {name:?} is not one of the arm's joints {known:?} (or is named twice)")]
    UnknownJoint {
        /// The name given.
        name: String,
        /// The arm's joints.
        known: Vec<String>,
    },
    /// An operating state string that is not CRTK's.
    #[error("operating state {0:?} is not DISABLED, ENABLED, PAUSED or FAULT")]
    State(String),
}

/// ROS time of an arm-clock time `t`, given the ROS time of the arm clock's zero.
pub fn stamp(ros_epoch: Duration, t: Duration) -> msg::Time {
    if t.is_zero() {
        return msg::Time::default();
    }
    msg::Time::from_duration(ros_epoch + t)
}

/// A header with `stamp` and `frame_id`.
pub fn header(stamp: msg::Time, frame_id: &str) -> msg::Header {
    msg::Header {
        stamp,
        frame_id: frame_id.to_string(),
    }
}

/// A HAL joint state as `sensor_msgs/JointState` with the joints' names.
pub fn joint_state_msg(
    js: &mts_hal::JointState,
    names: &[String],
    header: msg::Header,
) -> msg::JointState {
    msg::JointState {
        header,
        name: names.to_vec(),
        position: js.position.clone(),
        velocity: js.velocity.clone(),
        effort: js.effort.clone(),
    }
}

/// A HAL joint state from a message (timestamp from its stamp, ROS time).
pub fn joint_state_from_msg(m: &msg::JointState) -> mts_hal::JointState {
    mts_hal::JointState {
        position: m.position.clone(),
        velocity: m.velocity.clone(),
        effort: m.effort.clone(),
        timestamp: m.header.stamp.to_duration().unwrap_or_default(),
    }
}

/// The joint positions of a command, in `joints` order: by name when the message names its
/// joints, else as given; every value finite.
///
/// # Errors
/// [`ConvertError::Length`], [`ConvertError::UnknownJoint`], [`ConvertError::NonFinite`].
pub fn joint_positions(
    m: &msg::JointState,
    joints: &[JointInfo],
) -> Result<Vec<f64>, ConvertError> {
    let want = joints.len();
    if m.position.len() != want {
        return Err(ConvertError::Length {
            got: m.position.len(),
            want,
        });
    }
    let q = if m.name.is_empty() {
        m.position.clone()
    } else {
        let known = || joints.iter().map(|j| j.name.clone()).collect::<Vec<_>>();
        if m.name.len() != want {
            return Err(ConvertError::Length {
                got: m.name.len(),
                want,
            });
        }
        let mut q = vec![f64::NAN; want];
        let mut seen = vec![false; want];
        for (n, v) in m.name.iter().zip(&m.position) {
            match joints.iter().position(|j| &j.name == n) {
                Some(i) if !seen[i] => {
                    seen[i] = true;
                    q[i] = *v;
                }
                _ => {
                    return Err(ConvertError::UnknownJoint {
                        name: n.clone(),
                        known: known(),
                    })
                }
            }
        }
        q
    };
    if let Some(i) = q.iter().position(|v| !v.is_finite()) {
        return Err(ConvertError::NonFinite {
            what: format!("position of joint {}", joints[i].name),
        });
    }
    Ok(q)
}

/// The single position of a jaw command (`jaw/servo_jp`, `jaw/move_jp`).
///
/// # Errors
/// [`ConvertError::Length`] unless exactly one position; [`ConvertError::NonFinite`].
pub fn jaw_position(m: &msg::JointState) -> Result<f64, ConvertError> {
    match m.position.as_slice() {
        [v] if v.is_finite() => Ok(*v),
        [_] => Err(ConvertError::NonFinite {
            what: "jaw position".into(),
        }),
        p => Err(ConvertError::Length {
            got: p.len(),
            want: 1,
        }),
    }
}

/// An isometry as `geometry_msgs/Pose`.
pub fn pose_msg(p: &Isometry3<f64>) -> msg::Pose {
    let t = p.translation.vector;
    let q = p.rotation.quaternion();
    msg::Pose {
        position: msg::Point {
            x: t.x,
            y: t.y,
            z: t.z,
        },
        orientation: msg::Quaternion {
            x: q.i,
            y: q.j,
            z: q.k,
            w: q.w,
        },
    }
}

/// A `geometry_msgs/Pose` as an isometry.
///
/// # Errors
/// [`ConvertError::NonFinite`] for a NaN or infinite field, [`ConvertError::Quaternion`] for
/// an orientation whose norm is not 1 ± [`QUATERNION_NORM_TOLERANCE`].
pub fn pose_from_msg(p: &msg::Pose) -> Result<Isometry3<f64>, ConvertError> {
    let (t, o) = (p.position, p.orientation);
    if ![t.x, t.y, t.z].iter().all(|v| v.is_finite()) {
        return Err(ConvertError::NonFinite {
            what: "pose.position".into(),
        });
    }
    if ![o.x, o.y, o.z, o.w].iter().all(|v| v.is_finite()) {
        return Err(ConvertError::NonFinite {
            what: "pose.orientation".into(),
        });
    }
    let q = Quaternion::new(o.w, o.x, o.y, o.z);
    let norm = q.norm();
    if (norm - 1.0).abs() > QUATERNION_NORM_TOLERANCE {
        return Err(ConvertError::Quaternion { norm });
    }
    Ok(Isometry3::from_parts(
        Translation3::new(t.x, t.y, t.z),
        UnitQuaternion::from_quaternion(q),
    ))
}

/// A HAL Cartesian state as `geometry_msgs/PoseStamped`.
pub fn pose_stamped_msg(c: &CartesianState, header: msg::Header) -> msg::PoseStamped {
    msg::PoseStamped {
        header,
        pose: pose_msg(&c.tip_in_base),
    }
}

/// The CRTK state string (`"ENABLED"`, …).
pub fn state_name(s: OperatingState) -> &'static str {
    match s {
        OperatingState::Disabled => "DISABLED",
        OperatingState::Enabled => "ENABLED",
        OperatingState::Paused => "PAUSED",
        OperatingState::Fault => "FAULT",
    }
}

/// A HAL operating status as `crtk_msgs/OperatingState`.
pub fn operating_state_msg(s: &OperatingStatus, header: msg::Header) -> msg::OperatingState {
    msg::OperatingState {
        header,
        state: state_name(s.state).to_string(),
        is_homed: s.is_homed,
        is_busy: s.is_busy,
    }
}

/// A `crtk_msgs/OperatingState` as a HAL status (no fault reason: the message has none; the
/// dVRK sends it on the `error` topic).
///
/// # Errors
/// [`ConvertError::State`] for a state string that is not CRTK's.
pub fn operating_status_from_msg(m: &msg::OperatingState) -> Result<OperatingStatus, ConvertError> {
    let state = match m.state.as_str() {
        "DISABLED" => OperatingState::Disabled,
        "ENABLED" => OperatingState::Enabled,
        "PAUSED" => OperatingState::Paused,
        "FAULT" => OperatingState::Fault,
        other => return Err(ConvertError::State(other.to_string())),
    };
    Ok(OperatingStatus {
        state,
        is_homed: m.is_homed,
        is_busy: m.is_busy,
        fault_reason: None,
    })
}

/// The tool tip's twist in the base frame (linear m/s, angular rad/s) between two measured
/// poses, by finite difference over their timestamps; zero when they are not strictly ordered
/// in time or either timestamp is invalid (zero).
pub fn twist_between(before: &CartesianState, after: &CartesianState) -> msg::Twist {
    if before.timestamp.is_zero() || after.timestamp <= before.timestamp {
        return msg::Twist::default();
    }
    let dt = (after.timestamp - before.timestamp).as_secs_f64();
    let v = (after.tip_in_base.translation.vector - before.tip_in_base.translation.vector) / dt;
    // rotation from before to after, in the base frame: R_a = ΔR · R_b
    let w = (after.tip_in_base.rotation * before.tip_in_base.rotation.inverse()).scaled_axis() / dt;
    msg::Twist {
        linear: msg::Vector3 {
            x: v.x,
            y: v.y,
            z: v.z,
        },
        angular: msg::Vector3 {
            x: w.x,
            y: w.y,
            z: w.z,
        },
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use mts_hal::JointKind;
    use nalgebra::Vector3;

    fn joints() -> Vec<JointInfo> {
        ["a", "b"]
            .iter()
            .map(|n| JointInfo {
                name: n.to_string(),
                kind: JointKind::Revolute,
                lower: -1.0,
                upper: 1.0,
                max_velocity: 1.0,
            })
            .collect()
    }

    #[test]
    fn joint_positions_by_name_or_order() {
        let mut m = msg::JointState {
            position: vec![0.1, 0.2],
            ..Default::default()
        };
        assert_eq!(joint_positions(&m, &joints()).unwrap(), vec![0.1, 0.2]);
        m.name = vec!["b".into(), "a".into()];
        assert_eq!(joint_positions(&m, &joints()).unwrap(), vec![0.2, 0.1]);
        m.name = vec!["b".into(), "b".into()];
        assert!(matches!(
            joint_positions(&m, &joints()),
            Err(ConvertError::UnknownJoint { name, .. }) if name == "b"
        ));
        m.name = vec!["a".into(), "c".into()];
        assert!(matches!(
            joint_positions(&m, &joints()),
            Err(ConvertError::UnknownJoint { name, .. }) if name == "c"
        ));
        m.name.clear();
        m.position = vec![0.1, f64::NAN];
        let e = joint_positions(&m, &joints()).unwrap_err();
        assert_eq!(e.to_string(), "position of joint b is not finite");
        m.position = vec![0.1];
        assert_eq!(
            joint_positions(&m, &joints()),
            Err(ConvertError::Length { got: 1, want: 2 })
        );
    }

    #[test]
    fn jaw_position_wants_one_finite_value() {
        let m = |p: Vec<f64>| msg::JointState {
            position: p,
            ..Default::default()
        };
        assert_eq!(jaw_position(&m(vec![0.3])), Ok(0.3));
        assert!(jaw_position(&m(vec![f64::INFINITY])).is_err());
        assert!(jaw_position(&m(vec![])).is_err());
    }

    #[test]
    fn pose_round_trips_and_bad_quaternions_are_refused() {
        let p = Isometry3::new(
            Vector3::new(0.01, -0.02, -0.1),
            Vector3::new(0.3, -0.2, 1.0),
        );
        let back = pose_from_msg(&pose_msg(&p)).unwrap();
        assert!((back.translation.vector - p.translation.vector).norm() < 1e-15);
        assert!(back.rotation.angle_to(&p.rotation) < 1e-12);
        let mut m = pose_msg(&p);
        m.orientation.w *= 2.0;
        assert!(matches!(
            pose_from_msg(&m),
            Err(ConvertError::Quaternion { .. })
        ));
        let mut m = pose_msg(&p);
        m.position.y = f64::NAN;
        assert_eq!(
            pose_from_msg(&m),
            Err(ConvertError::NonFinite {
                what: "pose.position".into()
            })
        );
    }

    #[test]
    fn operating_state_round_trips() {
        for state in [
            OperatingState::Disabled,
            OperatingState::Enabled,
            OperatingState::Paused,
            OperatingState::Fault,
        ] {
            let s = OperatingStatus {
                state,
                is_homed: true,
                is_busy: false,
                fault_reason: None,
            };
            let m = operating_state_msg(&s, msg::Header::default());
            assert_eq!(operating_status_from_msg(&m).unwrap(), s);
        }
        let m = msg::OperatingState {
            state: "enabled".into(),
            ..Default::default()
        };
        assert!(operating_status_from_msg(&m).is_err());
    }

    #[test]
    fn stamps_add_the_epoch_and_keep_zero_invalid() {
        let epoch = Duration::from_secs(1_800_000_000);
        assert!(stamp(epoch, Duration::ZERO).is_zero());
        let s = stamp(epoch, Duration::from_millis(1500));
        assert_eq!((s.sec, s.nanosec), (1_800_000_001, 500_000_000));
    }

    #[test]
    fn twist_is_the_finite_difference() {
        let a = CartesianState {
            tip_in_base: Isometry3::identity(),
            timestamp: Duration::from_millis(100),
        };
        let b = CartesianState {
            tip_in_base: Isometry3::new(
                Vector3::new(0.001, 0.0, 0.0),
                Vector3::new(0.0, 0.0, 0.01),
            ),
            timestamp: Duration::from_millis(110),
        };
        let t = twist_between(&a, &b);
        assert!((t.linear.x - 0.1).abs() < 1e-9, "{t:?}");
        assert!((t.angular.z - 1.0).abs() < 1e-9, "{t:?}");
        assert_eq!(twist_between(&b, &a), msg::Twist::default());
    }
}
