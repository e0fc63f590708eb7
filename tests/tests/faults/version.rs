//! A peer of another contract version or layout is refused, naming both.

use std::time::Duration;

use iceoryx2::prelude::*;
use iceoryx2::service::attribute::{AttributeKey, AttributeValue};
use shared::msg::PlantState;
use shared::services::{self, Service};
use test_support::{assert_nothing_left, exited_with, process, run, short_scenario, TestEnv};

use crate::serial;

/// A `PlantState` of contract version 1, as an old peer has it: the same
/// 128 bytes, the last word `reserved`, the type name of version 1.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("fnnpid.PlantState.v1")]
struct PlantStateV1 {
    tick: u64,
    stamp_ns: u64,
    t: f64,
    q: [f64; 2],
    dq: [f64; 2],
    ee: [f64; 2],
    ee_vel: [f64; 2],
    force: [f64; 2],
    f_n: f64,
    penetration: f64,
    flags: u32,
    reserved: u32,
}

fn versioned(version: &str) -> AttributeSpecifier {
    let k = AttributeKey::new(services::VERSION_ATTRIBUTE.as_bytes()).unwrap();
    let v = AttributeValue::new(version.as_bytes()).unwrap();
    AttributeSpecifier::new().define(&k, &v).unwrap()
}

/// A state service of payload `T` whose attribute says contract `version`
/// (made by a peer of that version) under a prefix of its own: a controller
/// started there is refused (exit 1), and its refusal names every one of
/// `wants`.
fn refused_beside_a_peer_of<T: std::fmt::Debug + ZeroCopySend + 'static>(
    name: &str,
    version: &str,
    wants: &[&str],
) {
    let env = TestEnv::new(name);
    let q = Service::State.qos(16_384);
    let node = services::node("peer-other").unwrap();
    let service = ServiceName::new(&Service::State.name(&env.prefix)).unwrap();
    // Our quality of service, another version: only the payload and the
    // attribute differ.
    let svc = services::configured::<T>(&node, &service, &q)
        .subscriber_max_buffer_size(q.subscriber_max_buffer)
        .create_with_attributes(&versioned(version))
        .unwrap();
    let scenario = env.path("scenario.toml");
    short_scenario(&scenario, 1.0, None);
    let folder = env.path("run");
    let out = run(
        "controller",
        process("controller", &scenario, &env.prefix, "realtime")
            .arg("--out")
            .arg(&folder),
        Duration::from_secs(30),
    );
    let err = exited_with("the controller beside a peer of another version", &out, 1);
    // Refused before its first tick: no timing file of a loop that never ran.
    let left: Vec<_> = std::fs::read_dir(&folder)
        .map(|d| d.filter_map(|e| e.ok()).map(|e| e.file_name()).collect())
        .unwrap_or_default();
    assert!(left.is_empty(), "the refused controller left {left:?}");
    eprintln!("{err}");
    for want in wants {
        assert!(err.contains(want), "the refusal must name `{want}`:\n{err}");
    }
    drop((svc, node));
    assert_nothing_left(&env.prefix);
}

#[test]
fn a_peer_of_another_contract_version_or_layout_is_refused_naming_both() {
    let _serial = serial();
    // An old peer: contract version 1 (its type name and attribute) made the
    // services first. The refusal names both versions and what the old peer
    // must change.
    refused_beside_a_peer_of::<PlantStateV1>(
        "contractv1",
        "1",
        &[
            "fnnpid.PlantState.v2",
            "contract v2",
            "fnnpid.PlantState.v1",
            "attribute 1",
            "update the contract-v1 peer to contract v2",
            "applied_age",
            "APPLIED_REPORTED",
        ],
    );
    // The same type name, but the service says a later contract version.
    refused_beside_a_peer_of::<PlantState>(
        "contractattr",
        "3",
        &[
            "contract v2",
            "attribute 3",
            "another contract version",
            "this build is older",
        ],
    );
}
