//! `tools::soak` for a few seconds: realtime at 1 kHz with logger restarts,
//! every tick accounted for, nothing grown, nothing left.
//!
//! Needs the `plant_sim`, `controller` and `logger` binaries next to the test
//! executable's directory (`cargo test --workspace` builds them).

use std::time::Duration;

use tools::soak::{soak, SoakArgs};

#[test]
fn short_soak_accounts_for_every_tick_and_grows_nothing() {
    let dir = tempfile::tempdir().unwrap();
    let out = dir.path().join("soak");
    let args = SoakArgs {
        duration: Duration::from_secs(8),
        logger_restart_every: Duration::from_secs(2),
        out: out.clone(),
    };
    let r = soak(&args).expect("the soak runs");
    let text = std::fs::read_to_string(out.join("soak.json")).expect("soak.json");
    eprintln!("{text}");
    assert!(r.passed, "soak failed: {:?}", r.failures);
    assert_eq!(r.controller_ticks, 8_000);
    assert!(r.logger_restarts >= 2, "{} restarts", r.logger_restarts);
    assert_eq!(r.segments.len() as u64, r.logger_restarts + 1);
    assert_eq!(r.ticks_logged + r.ticks_lost, r.ticks);
    assert_eq!(r.ticks_logged_twice, 0);
    assert!(
        r.ticks_lost > 0,
        "a restart loses the ticks while no logger runs"
    );
    assert!(r.ticks_logged > r.ticks / 2);
    assert_eq!(r.nodes_left, 0);
}

#[test]
fn bad_soak_arguments_are_refused() {
    let dir = tempfile::tempdir().unwrap();
    let args = SoakArgs {
        duration: Duration::from_secs(1),
        logger_restart_every: Duration::from_secs(0),
        out: dir.path().join("soak"),
    };
    let e = soak(&args).unwrap_err();
    assert!(e.to_string().contains("too short"), "{e}");
    assert!(!dir.path().join("soak").exists(), "nothing created");
}

/// The long soak, on demand: `FNNPID_SOAK_DURATION=1h FNNPID_SOAK_OUT=soak-1h
/// cargo test --release -p tools --test soak -- --ignored --nocapture`.
#[test]
#[ignore = "long: run on demand with FNNPID_SOAK_DURATION and FNNPID_SOAK_OUT"]
fn long_soak_on_demand() {
    let duration = std::env::var("FNNPID_SOAK_DURATION").unwrap_or_else(|_| "1h".into());
    let out = std::env::var("FNNPID_SOAK_OUT").unwrap_or_else(|_| "soak".into());
    let args = SoakArgs {
        duration: tools::soak::parse_duration(&duration).expect("FNNPID_SOAK_DURATION"),
        logger_restart_every: Duration::from_secs(60),
        out: out.into(),
    };
    let r = soak(&args).expect("the soak runs");
    eprintln!("{}", serde_json::to_string_pretty(&r).unwrap_or_default());
    assert!(r.passed, "soak failed: {:?}", r.failures);
}
