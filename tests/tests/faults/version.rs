//! A peer of another contract version or layout is refused, naming both.

use std::time::Duration;

use iceoryx2::prelude::*;
use iceoryx2::service::attribute::{AttributeKey, AttributeValue};
use shared::msg::PlantState;
use shared::services::{self, Service};
use test_support::{assert_nothing_left, exited_with, process, run, short_scenario, TestEnv};

use crate::serial;

/// A `PlantState` of a future contract: other layout, other type name.
#[derive(Debug, Clone, Copy, Default, ZeroCopySend)]
#[repr(C)]
#[type_name("fnnpid.PlantState.v2")]
struct PlantStateV2 {
    tick: u64,
    stamp_ns: u64,
    q: [f64; 3],
}

fn versioned(version: &str) -> AttributeSpecifier {
    let k = AttributeKey::new(services::VERSION_ATTRIBUTE.as_bytes()).unwrap();
    let v = AttributeValue::new(version.as_bytes()).unwrap();
    AttributeSpecifier::new().define(&k, &v).unwrap()
}

/// A state service of payload `T` whose attribute says contract version 2
/// (made by a peer of that version) under a prefix of its own: a controller
/// started there is refused (exit 1), and its refusal names every one of
/// `wants`.
fn refused_beside_a_v2_peer<T: std::fmt::Debug + ZeroCopySend + 'static>(
    name: &str,
    wants: &[&str],
) {
    let env = TestEnv::new(name);
    let q = Service::State.qos(16_384);
    let node = services::node("peer-v2").unwrap();
    let service = ServiceName::new(&Service::State.name(&env.prefix)).unwrap();
    // Our quality of service, another version: only the attribute differs.
    let svc = services::configured::<T>(&node, &service, &q)
        .subscriber_max_buffer_size(q.subscriber_max_buffer)
        .create_with_attributes(&versioned("2"))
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
    let err = exited_with("the controller beside a v2 peer", &out, 1);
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
    // Another layout and type name, contract version 2.
    refused_beside_a_v2_peer::<PlantStateV2>(
        "contractv2",
        &[
            "fnnpid.PlantState.v1",
            "contract v1",
            "fnnpid.PlantState.v2",
            "attribute 2",
        ],
    );
    // The same type name, but the service says contract version 2.
    refused_beside_a_v2_peer::<PlantState>(
        "contractattr",
        &["contract v1", "attribute 2", "another contract version"],
    );
}
