//! What rmw_zenoh calls things (its `docs/design.md`, "Topic and Service name
//! mapping to Zenoh key expressions", "Graph Cache", "Publishers"): the key
//! expression of a topic, the liveliness tokens of a node and of a
//! publisher, the compact QoS text, the publisher's GID and the attachment
//! every sample carries. Pure functions, no Zenoh.

use ros2msg::Schema;

/// The hermetic prefix of every rmw_zenoh liveliness token.
pub const ADMIN_SPACE: &str = "@ros2_lv";

/// `pkg/msg/Type` as the type is declared in DDS: `pkg::msg::dds_::Type_`.
pub fn dds_type_name(ros_name: &str) -> String {
    let mut parts: Vec<&str> = ros_name.split('/').collect();
    let last = parts.pop().unwrap_or("");
    let mut out = String::new();
    for p in parts {
        out.push_str(p);
        out.push_str("::");
    }
    out.push_str("dds_::");
    out.push_str(last);
    out.push('_');
    out
}

/// A name with each `/` replaced by `%`; `%` for an empty name.
pub fn mangle(name: &str) -> String {
    if name.is_empty() {
        "%".to_string()
    } else {
        name.replace('/', "%")
    }
}

/// The key expression of a topic: `<domain>/<fully qualified name without
/// its leading slash>/<type name>/<type hash>`.
pub fn topic_key(domain: u32, fqn: &str, type_name: &str, type_hash: &str) -> String {
    format!(
        "{domain}/{}/{type_name}/{type_hash}",
        fqn.trim_start_matches('/')
    )
}

/// A ROS 2 QoS profile as far as rmw_zenoh's `qos_to_keyexpr` writes it:
/// each policy is the `rmw_qos_*_policy_e` number, left empty when it is
/// rmw_zenoh's default (reliable, volatile, keep last, depth 42, deadline,
/// lifespan and lease infinite, liveliness automatic).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Qos {
    /// `RMW_QOS_POLICY_RELIABILITY_*`: 1 reliable, 2 best effort.
    pub reliability: u8,
    /// `RMW_QOS_POLICY_DURABILITY_*`: 1 transient local, 2 volatile.
    pub durability: u8,
    /// `RMW_QOS_POLICY_HISTORY_*`: 1 keep last, 2 keep all.
    pub history: u8,
    /// History depth (keep last).
    pub depth: usize,
}

impl Qos {
    /// rmw_zenoh's default profile.
    pub const DEFAULT: Qos = Qos {
        reliability: 1,
        durability: 2,
        history: 1,
        depth: 42,
    };

    /// The bridge's publishers: reliable, volatile, keep all. In rmw_zenoh a
    /// reliable keep-all publisher is the one that blocks under congestion
    /// (`CongestionControl::Block`), which is what the bridge does.
    pub const BRIDGE: Qos = Qos {
        reliability: 1,
        durability: 2,
        history: 2,
        depth: 42,
    };

    /// `<reliability>:<durability>:<history>,<depth>:<deadline s>,<ns>:<lifespan s>,<ns>:<liveliness>,<lease s>,<ns>`,
    /// with every default left empty.
    pub fn to_keyexpr(&self) -> String {
        let d = Self::DEFAULT;
        let field = |v: usize, default: usize| {
            if v == default {
                String::new()
            } else {
                v.to_string()
            }
        };
        format!(
            "{}:{}:{},{}:,:,:,,",
            field(self.reliability.into(), d.reliability.into()),
            field(self.durability.into(), d.durability.into()),
            field(self.history.into(), d.history.into()),
            field(self.depth, d.depth),
        )
    }
}

/// The node of an rmw_zenoh context: what its tokens name.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Node {
    /// `ROS_DOMAIN_ID`.
    pub domain: u32,
    /// The Zenoh session id, as Zenoh writes it (lowercase hex).
    pub session_id: String,
    /// The node's id in its context.
    pub node_id: u64,
    /// SROS enclave (`/` when none).
    pub enclave: String,
    /// Namespace (`/` for the root).
    pub namespace: String,
    /// Node name.
    pub name: String,
}

impl Node {
    fn head(&self, entity_id: u64, kind: &str) -> String {
        format!(
            "{ADMIN_SPACE}/{}/{}/{}/{entity_id}/{kind}/{}/{}/{}",
            self.domain,
            self.session_id,
            self.node_id,
            mangle_ns(&self.enclave),
            mangle_ns(&self.namespace),
            self.name
        )
    }

    /// The node's token: `@ros2_lv/<domain>/<session>/<node id>/<node id>/NN/<enclave>/<namespace>/<name>`.
    pub fn token(&self) -> String {
        self.head(self.node_id, "NN")
    }

    /// A publisher's token: the node's head with the publisher's entity id
    /// and `MP`, then the mangled topic name, the type name, the type hash
    /// and the QoS.
    pub fn publisher_token(&self, entity_id: u64, topic: &Topic, qos: &Qos) -> String {
        format!(
            "{}/{}/{}/{}/{}",
            self.head(entity_id, "MP"),
            mangle(topic.fqn),
            topic.type_name,
            topic.type_hash,
            qos.to_keyexpr()
        )
    }
}

/// `/` and `` as `%`; `/a/b` as `%a%b`.
fn mangle_ns(ns: &str) -> String {
    if ns.is_empty() || ns == "/" {
        "%".to_string()
    } else {
        mangle(ns)
    }
}

/// One topic the bridge publishes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Topic {
    /// Fully qualified name, e.g. `/joint_states`.
    pub fqn: &'static str,
    /// `pkg/msg/Type`.
    pub ros_type: &'static str,
    /// `pkg::msg::dds_::Type_`.
    pub type_name: String,
    /// `RIHS01_<hex>`.
    pub type_hash: String,
}

impl Topic {
    /// The topic `fqn` of the type `schema` describes (its hash computed from
    /// the schema's text).
    pub fn new(fqn: &'static str, schema: &Schema) -> Result<Self, ros2msg::rihs01::Rihs01Error> {
        Ok(Self {
            fqn,
            ros_type: schema.name,
            type_name: dds_type_name(schema.name),
            type_hash: ros2msg::rihs01::type_hash(schema)?,
        })
    }

    /// The topic's key expression in `domain`.
    pub fn key(&self, domain: u32) -> String {
        topic_key(domain, self.fqn, &self.type_name, &self.type_hash)
    }
}

/// A publisher's GID, as rmw_zenoh makes it: the XXH3 128-bit hash of its
/// liveliness token's key, its low 64 bits then its high 64 bits, each
/// little-endian.
pub fn gid(token: &str) -> [u8; 16] {
    let h = twox_hash::XxHash3_128::oneshot(token.as_bytes());
    let mut out = [0u8; 16];
    out[..8].copy_from_slice(&(h as u64).to_le_bytes());
    out[8..].copy_from_slice(&((h >> 64) as u64).to_le_bytes());
    out
}

/// Length of an attachment.
pub const ATTACHMENT_LEN: usize = 33;

/// The attachment of a sample: the sequence number (i64, little-endian),
/// the source timestamp (ns since the UNIX epoch, i64, little-endian), the
/// GID's length (one byte, 16) and the GID.
pub fn attachment(sequence: i64, source_timestamp_ns: i64, gid: &[u8; 16]) -> [u8; ATTACHMENT_LEN] {
    let mut out = [0u8; ATTACHMENT_LEN];
    out[..8].copy_from_slice(&sequence.to_le_bytes());
    out[8..16].copy_from_slice(&source_timestamp_ns.to_le_bytes());
    out[16] = 16;
    out[17..].copy_from_slice(gid);
    out
}

#[cfg(test)]
mod tests;
