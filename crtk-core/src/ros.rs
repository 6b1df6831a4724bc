//! The ROS 2 side: a node on a DDS domain (RustDDS through `ros2-client`, no ROS installation),
//! the dVRK's topic names under an arm's namespace, and the QoS the dVRK's topics use.
//!
//! A topic `/PSM1/measured_js` is the DDS topic `rt/PSM1/measured_js` (ROS 2's `rt/` prefix for
//! topics), of DDS type `sensor_msgs::msg::dds_::JointState_`; both follow from [`RosMessage`]
//! and `ros2-client`'s name mangling.

use crate::msg::RosMessage;
use ros2_client::{
    Context, ContextOptions, MessageTypeName, Name, Node, NodeName, NodeOptions, Publisher,
    QosProfile, Subscription,
};

/// What the ROS 2 layer refused.
#[derive(Debug, thiserror::Error)]
pub enum RosError {
    /// The DDS participant or an endpoint could not be made (sockets, domain id).
    #[error("DDS: {what}: {reason}")]
    Dds {
        /// What was being made.
        what: String,
        /// Why, as the DDS layer says.
        reason: String,
    },
    /// A name that ROS 2 does not accept.
    #[error("ROS 2 name {name:?}: {reason}")]
    Name {
        /// The name.
        name: String,
        /// Why.
        reason: String,
    },
}

/// A topic name, split for `ros2-client`: `"/PSM1/jaw/measured_js"`.
fn parse_name(full: &str) -> Result<Name, RosError> {
    Name::parse(full).map_err(|e| RosError::Name {
        name: full.to_string(),
        reason: e.to_string(),
    })
}

/// The QoS of the dVRK's state topics and of commands: reliable, volatile, the last 10 (rclcpp's
/// and rclpy's default profile, which the dVRK and the crtk Python client use).
pub fn default_qos() -> QosProfile {
    QosProfile::publisher_default()
        .reliability_reliable(ros2_client::qos::WhenFull::DEFAULT)
        .durability(ros2_client::qos::Durability::Volatile)
        .history(ros2_client::qos::History::KeepLast { depth: 10 })
}

/// One ROS 2 node on a DDS domain.
pub struct RosNode {
    // the node keeps the context alive; both are dropped together
    node: Node,
    _context: Context,
    domain_id: u16,
}

impl std::fmt::Debug for RosNode {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("RosNode")
            .field("name", &self.node.fully_qualified_name())
            .field("domain_id", &self.domain_id)
            .finish()
    }
}

impl RosNode {
    /// A node `name` (no slashes) in namespace `/` on DDS domain `domain_id` (ROS_DOMAIN_ID).
    ///
    /// # Errors
    /// [`RosError::Dds`] when the participant cannot open its sockets,
    /// [`RosError::Name`] for a bad node name.
    pub fn new(domain_id: u16, name: &str) -> Result<Self, RosError> {
        let context =
            Context::with_options(ContextOptions::new().domain_id(domain_id)).map_err(|e| {
                RosError::Dds {
                    what: format!("participant on domain {domain_id}"),
                    reason: e.to_string(),
                }
            })?;
        let node_name = NodeName::new("/", name).map_err(|e| RosError::Name {
            name: name.to_string(),
            reason: e.to_string(),
        })?;
        let node = context
            .new_node(node_name, NodeOptions::new().enable_rosout(false))
            .map_err(|e| RosError::Dds {
                what: format!("node {name}"),
                reason: format!("{e:?}"),
            })?;
        Ok(Self {
            node,
            _context: context,
            domain_id,
        })
    }

    /// The DDS domain.
    pub fn domain_id(&self) -> u16 {
        self.domain_id
    }

    fn topic<M: RosMessage>(
        &mut self,
        name: &str,
    ) -> Result<ros2_client::dds::rustdds::Topic, RosError> {
        let n = parse_name(name)?;
        self.node
            .create_topic(
                &n,
                MessageTypeName::new(M::PACKAGE, M::NAME),
                &default_qos(),
            )
            .map_err(|e| RosError::Dds {
                what: format!("topic {name}"),
                reason: e.to_string(),
            })
    }

    /// A publisher of `M` on topic `name` (absolute, e.g. `/PSM1/measured_js`).
    ///
    /// # Errors
    /// As [`RosNode::new`].
    pub fn publisher<M: RosMessage>(&mut self, name: &str) -> Result<Publisher<M>, RosError> {
        let t = self.topic::<M>(name)?;
        self.node
            .create_publisher(&t, None)
            .map_err(|e| RosError::Dds {
                what: format!("publisher {name}"),
                reason: e.to_string(),
            })
    }

    /// A subscription to `M` on topic `name`.
    ///
    /// # Errors
    /// As [`RosNode::new`].
    pub fn subscription<M: RosMessage>(&mut self, name: &str) -> Result<Subscription<M>, RosError> {
        let t = self.topic::<M>(name)?;
        self.node
            .create_subscription(&t, None)
            .map_err(|e| RosError::Dds {
                what: format!("subscription {name}"),
                reason: e.to_string(),
            })
    }
}

/// Messages sent or taken per topic of one arm, by topic suffix (`"measured_js"`): for a
/// publisher the messages it has published, for a subscription the DDS sequence number of the
/// last sample it took. A DDS writer numbers its samples 1, 2, 3, … and a reliable reader
/// receives them in order once matched, so a reader has everything a writer has sent when its
/// last sequence number reaches the writer's count (the lockstep link's barrier,
/// [`crate::lockstep`]).
pub type TopicCounts = std::collections::BTreeMap<&'static str, i64>;

/// A publisher that counts what it published.
pub(crate) struct CountedPublisher<M: RosMessage> {
    publisher: Publisher<M>,
    suffix: &'static str,
    sent: i64,
}

impl<M: RosMessage> CountedPublisher<M> {
    /// A publisher of `M` on `topics.topic(suffix)`.
    pub(crate) fn new(
        node: &mut RosNode,
        topics: &ArmTopics,
        suffix: &'static str,
    ) -> Result<Self, RosError> {
        Ok(Self {
            publisher: node.publisher(&topics.topic(suffix))?,
            suffix,
            sent: 0,
        })
    }

    /// Publishes `m`; counted when DDS took it.
    pub(crate) fn publish(&mut self, m: M) -> Result<(), String> {
        self.publisher.publish(m).map_err(|e| e.to_string())?;
        self.sent += 1;
        Ok(())
    }

    /// Adds this publisher's count to `counts`.
    pub(crate) fn count_into(&self, counts: &mut TopicCounts) {
        counts.insert(self.suffix, self.sent);
    }
}

/// A subscription that keeps the sequence number of the last sample it took.
pub(crate) struct CountedSubscription<M: RosMessage> {
    subscription: Subscription<M>,
    suffix: &'static str,
    last: i64,
}

impl<M: RosMessage> CountedSubscription<M> {
    /// A subscription to `M` on `topics.topic(suffix)`.
    pub(crate) fn new(
        node: &mut RosNode,
        topics: &ArmTopics,
        suffix: &'static str,
    ) -> Result<Self, RosError> {
        Ok(Self {
            subscription: node.subscription(&topics.topic(suffix))?,
            suffix,
            last: 0,
        })
    }

    /// The next sample that has arrived, if any (a read error is logged and ends the batch).
    pub(crate) fn take(&mut self) -> Option<M> {
        match self.subscription.take() {
            Ok(Some((m, info))) => {
                self.last = self.last.max(info.sequence_number());
                Some(m)
            }
            Ok(None) => None,
            Err(e) => {
                tracing::warn!("{}: {e}", self.suffix);
                None
            }
        }
    }

    /// Every sample that has arrived.
    pub(crate) fn drain(&mut self) -> Vec<M> {
        std::iter::from_fn(|| self.take()).collect()
    }

    /// Adds this subscription's last sequence number to `counts`.
    pub(crate) fn count_into(&self, counts: &mut TopicCounts) {
        counts.insert(self.suffix, self.last);
    }
}

/// How one end of an arm's topics is opened: a counted publisher or a counted subscription of
/// each topic of a set ([`StateTopics`], [`CommandTopics`]).
pub(crate) trait Endpoint {
    /// The endpoint of a topic of `M`.
    type Of<M: RosMessage>;
    /// The endpoint of `topics.topic(suffix)`.
    fn open<M: RosMessage>(
        node: &mut RosNode,
        topics: &ArmTopics,
        suffix: &'static str,
    ) -> Result<Self::Of<M>, RosError>;
    /// Adds the endpoint's count to `counts`.
    fn count<M: RosMessage>(e: &Self::Of<M>, counts: &mut TopicCounts);
}

/// Publishers ([`Endpoint`]).
pub(crate) struct Publish;

/// Subscriptions ([`Endpoint`]).
pub(crate) struct Subscribe;

impl Endpoint for Publish {
    type Of<M: RosMessage> = CountedPublisher<M>;
    fn open<M: RosMessage>(
        node: &mut RosNode,
        topics: &ArmTopics,
        suffix: &'static str,
    ) -> Result<CountedPublisher<M>, RosError> {
        CountedPublisher::new(node, topics, suffix)
    }
    fn count<M: RosMessage>(e: &CountedPublisher<M>, counts: &mut TopicCounts) {
        e.count_into(counts);
    }
}

impl Endpoint for Subscribe {
    type Of<M: RosMessage> = CountedSubscription<M>;
    fn open<M: RosMessage>(
        node: &mut RosNode,
        topics: &ArmTopics,
        suffix: &'static str,
    ) -> Result<CountedSubscription<M>, RosError> {
        CountedSubscription::new(node, topics, suffix)
    }
    fn count<M: RosMessage>(e: &CountedSubscription<M>, counts: &mut TopicCounts) {
        e.count_into(counts);
    }
}

/// A set of an arm's topics, each field an endpoint of one topic (its suffix given once).
macro_rules! topic_set {
    ($(#[$doc:meta])* $name:ident { $($field:ident: $ty:ty = $suffix:literal),* $(,)? }) => {
        $(#[$doc])*
        pub(crate) struct $name<E: Endpoint> {
            $(pub(crate) $field: E::Of<$ty>,)*
        }

        impl<E: Endpoint> $name<E> {
            /// Every topic's endpoint under `topics` on `node`.
            pub(crate) fn open(node: &mut RosNode, topics: &ArmTopics) -> Result<Self, RosError> {
                Ok(Self {
                    $($field: E::open::<$ty>(node, topics, $suffix)?,)*
                })
            }

            /// Every endpoint's count, by topic suffix.
            pub(crate) fn counts(&self) -> TopicCounts {
                let mut c = TopicCounts::new();
                $(E::count::<$ty>(&self.$field, &mut c);)*
                c
            }
        }
    };
}

topic_set!(
    /// The state topics of one arm and its `error`: the server publishes them, a client takes
    /// them.
    StateTopics {
        measured_js: crate::msg::JointState = "measured_js",
        setpoint_js: crate::msg::JointState = "setpoint_js",
        measured_cp: crate::msg::PoseStamped = "measured_cp",
        setpoint_cp: crate::msg::PoseStamped = "setpoint_cp",
        measured_cv: crate::msg::TwistStamped = "measured_cv",
        jaw_measured_js: crate::msg::JointState = "jaw/measured_js",
        jaw_setpoint_js: crate::msg::JointState = "jaw/setpoint_js",
        operating_state: crate::msg::OperatingState = "operating_state",
        error: crate::msg::StringStamped = "error",
    }
);

topic_set!(
    /// The command topics of one arm: a client publishes them, the server takes them.
    CommandTopics {
        state_command: crate::msg::StringStamped = "state_command",
        servo_jp: crate::msg::JointState = "servo_jp",
        move_jp: crate::msg::JointState = "move_jp",
        servo_cp: crate::msg::PoseStamped = "servo_cp",
        move_cp: crate::msg::PoseStamped = "move_cp",
        jaw_servo_jp: crate::msg::JointState = "jaw/servo_jp",
        jaw_move_jp: crate::msg::JointState = "jaw/move_jp",
    }
);

/// The dVRK's CRTK topic names of one arm (`/PSM1/...`).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ArmTopics {
    ns: String,
}

impl ArmTopics {
    /// Topics under `namespace` (`"PSM1"`, `"/PSM1"` or `"/lab/PSM1"`).
    ///
    /// # Errors
    /// [`RosError::Name`] for a namespace ROS 2 refuses.
    pub fn new(namespace: &str) -> Result<Self, RosError> {
        let ns = format!("/{}", namespace.trim_matches('/'));
        // check it once with a topic under it
        parse_name(&format!("{ns}/measured_js"))?;
        Name::new(&ns, "measured_js").map_err(|e| RosError::Name {
            name: ns.clone(),
            reason: e.to_string(),
        })?;
        Ok(Self { ns })
    }

    /// The namespace, `/PSM1`.
    pub fn namespace(&self) -> &str {
        &self.ns
    }

    /// The arm's name: the namespace's last part (`PSM1`).
    pub fn arm_name(&self) -> &str {
        self.ns.rsplit('/').next().unwrap_or(&self.ns)
    }

    /// `/NS/<suffix>`, e.g. `topic("jaw/measured_js")`.
    pub fn topic(&self, suffix: &str) -> String {
        format!("{}/{}", self.ns, suffix)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn topics_under_a_namespace_and_their_dds_names() {
        let t = ArmTopics::new("PSM1").unwrap();
        assert_eq!(t.namespace(), "/PSM1");
        assert_eq!(t.arm_name(), "PSM1");
        assert_eq!(t.topic("jaw/measured_js"), "/PSM1/jaw/measured_js");
        let n = parse_name(&t.topic("jaw/measured_js")).unwrap();
        let node = NodeName::new("/", "x").unwrap();
        assert_eq!(n.to_dds_name("rt", &node, ""), "rt/PSM1/jaw/measured_js");
        assert_eq!(ArmTopics::new("/lab/PSM2/").unwrap().arm_name(), "PSM2");
        assert!(matches!(
            ArmTopics::new("PSM 1"),
            Err(RosError::Name { .. })
        ));
    }
}
