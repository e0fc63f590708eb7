//! `runtime.cpu_latency_us`: an integer number of µs in the kernel's range or
//! `"off"`; anything else is refused naming the key and what is allowed.

use shared::scenario::CpuLatency;
use shared::Scenario;

fn paper_with(line: &str) -> Result<Scenario, String> {
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../scenarios/paper.toml");
    let text = std::fs::read_to_string(path).expect("paper.toml");
    let text = if text.contains("[runtime]") {
        text.replace("[runtime]", &format!("[runtime]\n{line}"))
    } else {
        format!("{text}\n[runtime]\n{line}\n")
    };
    Scenario::parse(&text, "test").map_err(|e| e.to_string())
}

#[test]
fn default_is_zero_on_a_clock_and_off_in_lockstep() {
    let s = paper_with("").unwrap();
    assert_eq!(s.runtime.cpu_latency_us, None);
    assert_eq!(s.runtime.cpu_latency_for(false), Some(0));
    assert_eq!(s.runtime.cpu_latency_for(true), None);
}

#[test]
fn a_value_applies_in_every_mode_and_off_turns_it_off() {
    let s = paper_with("cpu_latency_us = 50").unwrap();
    assert_eq!(s.runtime.cpu_latency_us, Some(CpuLatency::Us(50)));
    assert_eq!(s.runtime.cpu_latency_for(true), Some(50));
    assert_eq!(s.runtime.cpu_latency_for(false), Some(50));
    let s = paper_with("cpu_latency_us = \"off\"").unwrap();
    assert_eq!(s.runtime.cpu_latency_for(false), None);
    let s = paper_with("cpu_latency_us = 2000000000").unwrap();
    assert_eq!(s.runtime.cpu_latency_for(false), Some(2_000_000_000));
}

#[test]
fn the_value_survives_the_scenario_as_run() {
    for line in [
        "cpu_latency_us = 0",
        "cpu_latency_us = \"off\"",
        "cpu_latency_us = 75",
    ] {
        let s = paper_with(line).unwrap();
        let again = Scenario::parse(&s.to_toml(), "as run").unwrap();
        assert_eq!(
            again.runtime.cpu_latency_us, s.runtime.cpu_latency_us,
            "{line}"
        );
    }
}

#[test]
fn bad_values_name_the_key_and_what_is_allowed() {
    for bad in ["-1", "2000000001", "\"on\"", "1.5", "true", "\"\""] {
        let e = paper_with(&format!("cpu_latency_us = {bad}")).unwrap_err();
        assert!(e.contains("cpu_latency_us"), "{bad}: {e}");
        assert!(
            e.contains("\"off\"") && e.contains("2000000000"),
            "{bad}: {e}"
        );
    }
}
