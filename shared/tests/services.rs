//! Opening services: a peer of another payload type or contract version is
//! refused with a message naming both sides; a second publisher is refused
//! with "already running under prefix". Each test uses its own prefix.

use iceoryx2::prelude::{Node, ZeroCopySend};
use shared::msg::{PlantState, CONTRACT_VERSION};
use shared::services::{self, Factory, Ipc, Payload, Service, ServiceError};
use test_support::unique_prefix;

/// A prefix of the test's own and a node `test-<tag>`.
fn fresh(tag: &str) -> (String, Node<Ipc>) {
    let node = services::node(&format!("test-{tag}")).unwrap();
    (unique_prefix(tag), node)
}

/// A peer opens the state service of run `p` as `Theirs`, asking for
/// `theirs`; ours, a `PlantState` asking for `ours`, must then be refused.
/// Returns the peer's service (which keeps the service there while held) and
/// the refusal with its message.
fn refused_beside<Theirs: Payload>(
    node: &Node<Ipc>,
    p: &str,
    theirs: usize,
    ours: usize,
) -> (Factory<Theirs>, ServiceError, String) {
    let peer = services::open::<Theirs>(node, p, theirs).unwrap();
    let err = services::open::<PlantState>(node, p, ours).unwrap_err();
    let msg = err.to_string();
    (peer, err, msg)
}

#[test]
fn second_publisher_is_refused_with_a_clear_message() {
    let (p, node) = fresh("dup");
    let f = services::open::<PlantState>(&node, &p, 16).unwrap();
    let _first = services::publisher(&f, &p).unwrap();
    let err = services::publisher(&f, &p).unwrap_err();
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

impl Payload for OtherVersion {
    const SERVICE: Service = Service::State;
}

#[test]
fn another_contract_version_is_refused_naming_both() {
    let (p, node) = fresh("ver");
    let (_theirs, err, msg) = refused_beside::<OtherVersion>(&node, &p, 16, 16);
    assert!(matches!(err, ServiceError::Incompatible { .. }), "{msg}");
    assert!(msg.contains("fnnpid.PlantState.v999"), "{msg}");
    assert!(
        msg.contains(&format!("fnnpid.PlantState.v{CONTRACT_VERSION}")),
        "{msg}"
    );
}

#[test]
fn a_peer_asking_for_a_larger_buffer_than_the_service_has_is_refused_naming_both() {
    let (p, node) = fresh("buf");
    // Created by a realtime peer (runtime.realtime_logger_buffer); a
    // lockstep peer asks for runtime.logger_buffer.
    let (_rt, err, msg) = refused_beside::<PlantState>(&node, &p, 2_048, 16_384);
    assert!(
        matches!(
            err,
            ServiceError::BufferMismatch {
                ours: 16_384,
                theirs: 2_048,
                ..
            }
        ),
        "{msg}"
    );
    assert!(msg.contains("2048") && msg.contains("16384"), "{msg}");
    assert!(msg.contains("--mode"), "{msg}");
    // Asking for less than the service has is fine.
    services::open::<PlantState>(&node, &p, 64).unwrap();
}

#[test]
fn an_observer_takes_an_existing_service_as_it_is_and_creates_a_missing_one() {
    let (p, node) = fresh("obs");
    let created = services::open::<PlantState>(&node, &p, 2_048).unwrap();
    let seen = services::open_observer::<PlantState>(&node, &p, 16_384).unwrap();
    assert_eq!(services::max_buffer(&seen), 2_048);
    assert_eq!(services::max_buffer(&created), 2_048);
    let q = unique_prefix("obsnew");
    let made = services::open_observer::<PlantState>(&node, &q, 512).unwrap();
    assert_eq!(services::max_buffer(&made), 512);
}

#[test]
fn a_plant_that_times_out_says_whether_the_controller_or_an_observer_is_missing() {
    use shared::ports::{ControllerPorts, PlantPorts, PortError};
    let (p, _node) = fresh("handshake");
    let plant = PlantPorts::open("test-plant", &p, 16).unwrap();
    // Nobody there: the controller is missing.
    let err = plant.wait_for_controller(1, 20, || true).unwrap_err();
    assert!(matches!(err, PortError::NoController { .. }), "{err}");
    assert!(err.to_string().contains("no controller on"), "{err}");
    // The controller (one state subscriber), but three waited for (under
    // fnnpid run: the controller, the logger and one observer); two never came.
    let ctrl = ControllerPorts::open(&p, 16).unwrap();
    // The message of a timeout waiting for `n` subscribers, the controller
    // the only one there.
    let too_few = |n: usize| {
        let err = plant.wait_for_controller(n, 20, || true).unwrap_err();
        let msg = err.to_string();
        assert!(
            matches!(err, PortError::TooFewSubscribers { subscribers: 1, wanted, .. } if wanted == n),
            "{msg}"
        );
        msg
    };
    let msg = too_few(3);
    assert!(
        msg.contains("has 1 of the 3 subscribers")
            && msg.contains("the controller plus 2 other(s): the logger and the observers"),
        "{msg}"
    );
    assert!(!msg.contains("no controller"), "{msg}");
    // A plant started by hand with `--wait-subscribers 2` and no logger in
    // the run: the message counts the one missing subscriber and names what
    // it may be (a logger, an observer, whatever the flag counted) without
    // claiming a count of either it cannot know.
    let msg = too_few(2);
    assert!(
        msg.contains("has 1 of the 2 subscribers")
            && msg.contains(
                "the controller plus 1 other(s): the logger and the observers of fnnpid run \
                 --wait-observers, or what the plant's --wait-subscribers counts beyond the controller"
            ),
        "{msg}"
    );
    assert!(
        !msg.contains("observer(s)") && !msg.contains("the controller, the logger"),
        "no count of observers it does not know: {msg}"
    );
    // Enough subscribers: the handshake is done.
    assert_eq!(
        plant.wait_for_controller(1, 20, || true).unwrap(),
        shared::ports::Handshake::Ready
    );
    drop((ctrl, plant));
}
