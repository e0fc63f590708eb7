//! Opening services: a peer of another payload type or contract version is
//! refused with a message naming both sides; a second publisher is refused
//! with "already running under prefix". Each test uses its own prefix.

use iceoryx2::prelude::ZeroCopySend;
use shared::msg::{PlantState, CONTRACT_VERSION};
use shared::services::{self, Service, ServiceError};

fn prefix(tag: &str) -> String {
    let nanos = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map(|d| d.subsec_nanos())
        .unwrap_or(0);
    format!("fnnpid-t-{tag}-{}-{nanos}", std::process::id())
}

#[test]
fn second_publisher_is_refused_with_a_clear_message() {
    let p = prefix("dup");
    let node = services::node("test-dup").unwrap();
    let f = services::open_state(&node, &p, 16).unwrap();
    let _first = services::publisher(&f, &p, Service::State).unwrap();
    let err = services::publisher(&f, &p, Service::State).unwrap_err();
    assert!(matches!(
        err,
        ServiceError::AlreadyRunning { role: "plant", .. }
    ));
    assert!(
        err.to_string()
            .contains(&format!("a plant is already running under prefix `{p}`")),
        "{err}"
    );
}

/// A payload of another contract version: same fields, another type name.
#[derive(Debug, Clone, Copy, ZeroCopySend)]
#[repr(C)]
#[type_name("fnnpid.PlantState.v999")]
struct OtherVersion {
    inner: [u8; std::mem::size_of::<PlantState>()],
}

#[test]
fn another_contract_version_is_refused_naming_both() {
    let p = prefix("ver");
    let node = services::node("test-ver").unwrap();
    let _theirs = services::open::<OtherVersion>(&node, &p, Service::State, 16).unwrap();
    let err = services::open_state(&node, &p, 16).unwrap_err();
    let msg = err.to_string();
    assert!(matches!(err, ServiceError::Incompatible { .. }), "{msg}");
    assert!(msg.contains("fnnpid.PlantState.v999"), "{msg}");
    assert!(
        msg.contains(&format!("fnnpid.PlantState.v{CONTRACT_VERSION}")),
        "{msg}"
    );
}
