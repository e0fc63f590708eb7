//! A peer of another contract version or layout is refused, naming both.

use std::process::Command;
use std::time::Duration;

use iceoryx2::prelude::*;
use iceoryx2::service::attribute::{AttributeKey, AttributeValue};
use shared::msg::PlantState;
use shared::services::{self, Service};
use test_support::{assert_nothing_left, bin, run, short_scenario, TestEnv};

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

fn refused_controller(env: &TestEnv) -> String {
    let scenario = env.path("scenario.toml");
    short_scenario(&scenario, 1.0, None);
    let out = run(
        "controller",
        Command::new(bin("controller"))
            .arg("--scenario")
            .arg(&scenario)
            .args(["--prefix", &env.prefix, "--mode", "realtime"]),
        Duration::from_secs(30),
    );
    let err = String::from_utf8_lossy(&out.stderr).into_owned();
    assert_eq!(out.status.code(), Some(1), "refused:\n{err}");
    err
}

#[test]
fn a_peer_of_another_contract_version_or_layout_is_refused_naming_both() {
    let _serial = serial();
    let q = Service::State.qos(16_384);
    // Another layout and type name, contract version 2.
    {
        let env = TestEnv::new("contractv2");
        let node = services::node("peer-v2").unwrap();
        let name = ServiceName::new(&Service::State.name(&env.prefix)).unwrap();
        let _svc = node
            .service_builder(&name)
            .publish_subscribe::<PlantStateV2>()
            .max_publishers(q.max_publishers)
            .max_subscribers(q.max_subscribers)
            .max_nodes(q.max_nodes)
            .history_size(q.history)
            .subscriber_max_buffer_size(q.subscriber_max_buffer)
            .create_with_attributes(&versioned("2"))
            .unwrap();
        let err = refused_controller(&env);
        eprintln!("{err}");
        for want in [
            "fnnpid.PlantState.v1",
            "contract v1",
            "fnnpid.PlantState.v2",
            "attribute 2",
        ] {
            assert!(err.contains(want), "the refusal must name `{want}`:\n{err}");
        }
        drop(_svc);
        drop(node);
        assert_nothing_left(&env.prefix);
    }
    // The same type name, but the service says contract version 2.
    {
        let env = TestEnv::new("contractattr");
        let node = services::node("peer-attr").unwrap();
        let name = ServiceName::new(&Service::State.name(&env.prefix)).unwrap();
        let _svc = node
            .service_builder(&name)
            .publish_subscribe::<PlantState>()
            .max_publishers(q.max_publishers)
            .max_subscribers(q.max_subscribers)
            .max_nodes(q.max_nodes)
            .history_size(q.history)
            .subscriber_max_buffer_size(q.subscriber_max_buffer)
            .create_with_attributes(&versioned("2"))
            .unwrap();
        let err = refused_controller(&env);
        eprintln!("{err}");
        for want in ["contract v1", "attribute 2", "another contract version"] {
            assert!(err.contains(want), "the refusal must name `{want}`:\n{err}");
        }
        drop(_svc);
        drop(node);
        assert_nothing_left(&env.prefix);
    }
}
