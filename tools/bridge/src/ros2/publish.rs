//! The ROS 2 bridge: one rmw_zenoh "context" (a Zenoh session) holding one
//! node, `/fnnpid_bridge`, with five publishers. Each state read from the run
//! becomes a `sensor_msgs/msg/JointState` on `/joint_states`, a
//! `geometry_msgs/msg/WrenchStamped` on `/contact_wrench` and a
//! `fnnpid_msgs/msg/PlantState` on `/fnnpid/state`; each command a
//! `fnnpid_msgs/msg/JointCommand` on `/fnnpid/command`, each telemetry a
//! `fnnpid_msgs/msg/Telemetry` on `/fnnpid/telemetry`. CDR from
//! [`ros2msg`]; keys, tokens and attachments from [`super::names`].
//!
//! Read-only like the plain bridge: an [`IpcFeed`] observer on the iceoryx2
//! side, Zenoh publishers and liveliness tokens only on the other (no
//! subscriber, no queryable).

use std::time::{SystemTime, UNIX_EPOCH};

use shared::feed::{Feed, FeedStatus, IpcFeed, Message};
use shared::msg::PlantState;
use shared::services::{self, Service};
use zenoh::liveliness::LivelinessToken;
use zenoh::pubsub::Publisher;
use zenoh::{Session, Wait};

use super::names::{self, Node, Qos, Topic};
use crate::republish::{
    index, matching, publisher, tick_of, withdraw_and_close, Bridged, Serve, BUFFER,
};
use crate::{keys, session, BridgeError};

/// The node's name.
pub const NODE_NAME: &str = "fnnpid_bridge";

/// The topics, in the order of [`Ros2Bridge::published`].
pub const TOPICS: [&str; 5] = [
    ros2msg::topics::JOINT_STATES,
    ros2msg::topics::CONTACT_WRENCH,
    ros2msg::topics::STATE,
    ros2msg::topics::COMMAND,
    ros2msg::topics::TELEMETRY,
];

const JOINT_STATES: usize = 0;
const CONTACT_WRENCH: usize = 1;
const STATE: usize = 2;
const COMMAND: usize = 3;
const TELEMETRY: usize = 4;

/// The topics with their types (hashes computed from [`ros2msg`]'s schemas).
pub fn topics() -> Result<[Topic; 5], BridgeError> {
    let schemas = [
        ros2msg::JOINT_STATE,
        ros2msg::WRENCH_STAMPED,
        ros2msg::PLANT_STATE,
        ros2msg::JOINT_COMMAND,
        ros2msg::TELEMETRY,
    ];
    let mut out = Vec::with_capacity(5);
    for (fqn, s) in TOPICS.into_iter().zip(&schemas) {
        out.push(Topic::new(fqn, s).map_err(|e| BridgeError::Input(e.to_string()))?);
    }
    out.try_into()
        .map_err(|_| BridgeError::Input("five topics".into()))
}

/// One publisher: its topic, Zenoh publisher, token, GID and next sequence
/// number.
struct Outlet {
    topic: Topic,
    key: String,
    token_key: String,
    publisher: Publisher<'static>,
    token: Option<LivelinessToken>,
    gid: [u8; 16],
    sequence: i64,
}

/// Nanoseconds since the UNIX epoch now (CLOCK_REALTIME).
fn realtime_ns() -> i64 {
    SystemTime::now()
        .duration_since(UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_nanos()).unwrap_or(i64::MAX))
}

/// A ROS 2 view of one run.
pub struct Ros2Bridge {
    feed: IpcFeed,
    thinning: keys::Thinning,
    outlets: Vec<Outlet>,
    node: Node,
    node_token: Option<LivelinessToken>,
    /// CLOCK_REALTIME − CLOCK_MONOTONIC at start (ns): a state's
    /// `stamp_ns` plus this is its header stamp.
    offset_ns: i128,
    buf: Vec<u8>,
    counts: Bridged,
    published: [u64; 5],
    // Dropped last.
    session: Session,
}

impl Ros2Bridge {
    /// Opens the session, declares the node's token, then each publisher
    /// and its token, then the feed of run `prefix`.
    pub fn open(
        prefix: &str,
        domain: u32,
        listen: &[String],
        connect: &[String],
        every: u64,
    ) -> Result<Self, BridgeError> {
        services::validate_prefix(prefix).map_err(BridgeError::Input)?;
        let topics = topics()?;
        let session = session::open(listen, connect)?;
        let node = Node {
            domain,
            session_id: session.zid().to_string(),
            node_id: 0,
            enclave: "/".into(),
            namespace: "/".into(),
            name: NODE_NAME.into(),
        };
        let token = |key: String| {
            session
                .liveliness()
                .declare_token(key.clone())
                .wait()
                .map_err(|e| BridgeError::zenoh(format!("liveliness token `{key}`"), e))
        };
        let node_token = token(node.token())?;
        let mut outlets = Vec::with_capacity(topics.len());
        for (i, topic) in topics.into_iter().enumerate() {
            let key = topic.key(domain);
            let publisher = publisher(&session, key.clone())?;
            let token_key = node.publisher_token(i as u64 + 1, &topic, &Qos::BRIDGE);
            let gid = names::gid(&token_key);
            let t = token(token_key.clone())?;
            outlets.push(Outlet {
                topic,
                key,
                token_key,
                publisher,
                token: Some(t),
                gid,
                sequence: 1,
            });
        }
        let wanted = [Service::Telemetry, Service::Command, Service::State];
        let feed = IpcFeed::new("bridge", prefix, &wanted, BUFFER)?;
        let offset_ns = i128::from(realtime_ns()) - i128::from(shared::clock::now_ns());
        Ok(Self {
            feed,
            thinning: keys::Thinning::new(every),
            outlets,
            node,
            node_token: Some(node_token),
            offset_ns,
            buf: Vec::with_capacity(512),
            counts: Bridged::default(),
            published: [0; 5],
            session,
        })
    }

    /// The node's token key.
    pub fn node_token(&self) -> String {
        self.node.token()
    }

    /// `(topic, key expression, publisher token)` of each publisher.
    pub fn describe(&self) -> Vec<(String, String, String)> {
        self.outlets
            .iter()
            .map(|o| (o.topic.fqn.to_string(), o.key.clone(), o.token_key.clone()))
            .collect()
    }

    /// What was read from the run.
    pub fn counts(&self) -> Bridged {
        self.counts
    }

    /// Samples published per topic ([`TOPICS`] order).
    pub fn published(&self) -> [u64; 5] {
        self.published
    }

    /// Withdraws the publishers' tokens, then the node's (after [`LINGER`],
    /// so the last samples leave first), and closes the session.
    ///
    /// [`LINGER`]: crate::republish::LINGER
    pub fn close(mut self) -> Result<(Bridged, [u64; 5]), BridgeError> {
        let tokens = self
            .outlets
            .iter_mut()
            .filter_map(|o| o.token.take())
            .chain(self.node_token.take());
        withdraw_and_close(&self.session, tokens)?;
        Ok((self.counts, self.published))
    }
}

impl Serve for Ros2Bridge {
    fn pass(&mut self) -> Result<usize, BridgeError> {
        let Self {
            feed,
            thinning,
            outlets,
            offset_ns,
            buf,
            counts,
            published,
            ..
        } = self;
        let mut failed = None;
        let n = feed.drain(&mut |m: Message| {
            counts.read(index(keys::service_of(&m)), tick_of(&m));
            thinning.offer(&m, &mut |m: &Message| {
                if failed.is_some() {
                    return;
                }
                let mut send = |i: usize, buf: &[u8]| match put(&mut outlets[i], buf) {
                    Ok(()) => published[i] += 1,
                    Err(e) => failed = Some(e),
                };
                match m {
                    Message::State(s) => {
                        joint_state(s, *offset_ns, buf);
                        send(JOINT_STATES, buf);
                        wrench(s, *offset_ns, buf);
                        send(CONTACT_WRENCH, buf);
                        ros2msg::encode_exact(s.as_bytes(), buf);
                        send(STATE, buf);
                    }
                    Message::Command(c) => {
                        ros2msg::encode_exact(c.as_bytes(), buf);
                        send(COMMAND, buf);
                    }
                    Message::Telemetry(t) => {
                        ros2msg::encode_exact(t.as_bytes(), buf);
                        send(TELEMETRY, buf);
                    }
                }
            });
        })?;
        failed.map_or(Ok(n), |e| Err(BridgeError::zenoh("put", e)))
    }

    fn status(&mut self) -> FeedStatus {
        self.feed.status()
    }

    /// In [`TOPICS`] order.
    fn subscribed(&self) -> Result<Vec<bool>, BridgeError> {
        matching(self.outlets.iter().map(|o| &o.publisher))
    }
}

/// Puts `payload` with the outlet's attachment, then counts the sequence.
fn put(o: &mut Outlet, payload: &[u8]) -> Result<(), String> {
    let a = names::attachment(o.sequence, realtime_ns(), &o.gid);
    o.publisher
        .put(payload)
        .attachment(a.to_vec())
        .wait()
        .map_err(|e| format!("{}: {e}", o.key))?;
    o.sequence += 1;
    Ok(())
}

/// A state's header stamp: its `stamp_ns` (CLOCK_MONOTONIC) moved to
/// CLOCK_REALTIME, as ROS 2 stamps are.
fn stamp(s: &PlantState, offset_ns: i128) -> ros2msg::Time {
    let ns = (i128::from(s.stamp_ns) + offset_ns).clamp(0, i128::from(u64::MAX));
    ros2msg::Time::from_ns(ns as u64)
}

/// The state's `JointState`: the two joints' angles and velocities (no
/// effort: a state carries none).
fn joint_state(s: &PlantState, offset_ns: i128, out: &mut Vec<u8>) {
    let js = ros2msg::JointStateRef {
        stamp: stamp(s, offset_ns),
        frame_id: "",
        name: &ros2msg::JOINT_NAMES,
        position: &s.q,
        velocity: &s.dq,
        effort: &[],
    };
    ros2msg::encode_joint_state(&js, out);
}

/// The state's measured contact force as a `WrenchStamped` in the world
/// frame (z and the torque 0: the arm is planar).
fn wrench(s: &PlantState, offset_ns: i128, out: &mut Vec<u8>) {
    ros2msg::encode_wrench_stamped(
        stamp(s, offset_ns),
        ros2msg::WORLD_FRAME,
        [s.force[0], s.force[1], 0.0],
        [0.0; 3],
        out,
    );
}
