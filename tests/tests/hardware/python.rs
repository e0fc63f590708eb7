//! The Python plant (`python/plant.py`): it closes the loop, its own clock
//! drives a triggered controller, and its mirror of the contract
//! (`python/fnnpid_contract.py`) and its pinned `iceoryx2` match the Rust side.

use std::process::{Command, Output};

use test_support::repo_file;

use crate::{
    check_success, device_clock_drives_a_triggered_controller, lockstep_loop_closes, python,
    python_plant, python_ready,
};

#[test]
fn python_plant_closes_the_loop_with_controller_and_logger() {
    if !python_ready() {
        return;
    }
    let out = lockstep_loop_closes("pylock", python_plant);
    assert!(out.contains("plant.py: ready: prefix"), "{out}");
}

#[test]
fn python_plant_with_its_own_clock_drives_a_triggered_controller() {
    if !python_ready() {
        return;
    }
    let (out, _, _) = device_clock_drives_a_triggered_controller("pytrig", python_plant);
    assert!(out.contains("plant.py: stopping: run ended"), "{out}");
}

/// Runs the Python `script` after `import fnnpid_contract as c` (the
/// repository's `python/`, which is `sys.argv[1]`; `args` follow it).
fn contract_probe(script: &str, args: &[&str]) -> Output {
    let script = format!(
        "import sys\nsys.path.insert(0, sys.argv[1])\nimport fnnpid_contract as c\n{script}"
    );
    Command::new(python())
        .args(["-c", &script])
        .arg(repo_file("python"))
        .args(args)
        .output()
        .expect("run python")
}

#[test]
fn python_mirror_matches_the_rust_messages() {
    use shared::msg::{JointCommand, PlantState, Telemetry};
    use std::mem::{align_of, offset_of, size_of};
    if !python_ready() {
        return;
    }
    let script = r#"
import ctypes
for t in (c.PlantState, c.JointCommand, c.Telemetry):
    fields = ",".join(f"{n}@{getattr(t, n).offset}" for n, _ in t._fields_)
    print(t.type_name(), ctypes.sizeof(t), ctypes.alignment(t), fields)
"#;
    let stdout = check_success("python layout probe", &contract_probe(script, &[]));
    // What the probe prints of a type: its iceoryx2 type name, size,
    // alignment and `field@offset` for each field, in declaration order.
    macro_rules! layout {
        ($t:ident: $($field:ident),+) => {{
            // SAFETY: `type_name` is unsafe only because an impl could lie; these are derived.
            let name = unsafe { <$t as iceoryx2::prelude::ZeroCopySend>::type_name() };
            let fields = [$(format!("{}@{}", stringify!($field), offset_of!($t, $field))),+];
            format!("{name} {} {} {}", size_of::<$t>(), align_of::<$t>(), fields.join(","))
        }};
    }
    let expected = [
        layout!(PlantState: tick, stamp_ns, t, q, dq, ee, ee_vel, force, f_n, penetration,
            flags, applied_age),
        layout!(JointCommand: tick, stamp_ns, tau, state_stamp_ns, flags, reserved),
        layout!(Telemetry: tick, state_tick, t, x_ref, x_cmd, f_ref, gains_position, gains_force, tau,
            lateness_ns, compute_ns, cycle_ns, state_age_ns, misses, stale, rejected,
            consecutive_misses, flags, delay_measured, delay_used),
    ];
    let got: Vec<&str> = stdout.lines().collect();
    assert_eq!(
        got, expected,
        "python/fnnpid_contract.py has drifted from shared/src/msg.rs"
    );
}

#[test]
fn python_requirement_pins_the_iceoryx2_version_of_cargo_lock() {
    let lock = std::fs::read_to_string(repo_file("Cargo.lock")).expect("Cargo.lock");
    let mut rust = None;
    let mut lines = lock.lines();
    while let Some(l) = lines.next() {
        if l.trim() == "name = \"iceoryx2\"" {
            rust = lines
                .next()
                .and_then(|v| v.trim().strip_prefix("version = \""))
                .and_then(|v| v.strip_suffix('"'))
                .map(str::to_string);
            break;
        }
    }
    let rust = rust.expect("iceoryx2 in Cargo.lock");
    let req = std::fs::read_to_string(repo_file("python/requirements.txt")).expect("requirements");
    let pins: Vec<&str> = req
        .lines()
        .map(str::trim)
        .filter(|l| l.starts_with("iceoryx2"))
        .collect();
    assert_eq!(
        pins,
        [format!("iceoryx2=={rust}")],
        "python/requirements.txt must pin iceoryx2 to the crate's exact version"
    );
}

/// `fnnpid_contract.sleep_until` (the Python plant's waits) reads the clock
/// once per wait: given a clock with one reading only, a future deadline
/// sleeps the rest and a past one returns at once, never handing
/// `time.sleep` a negative length (the plant died of that under load when it
/// read the clock twice).
#[test]
fn python_sleep_until_reads_the_clock_once() {
    if !python_ready() {
        return;
    }
    let script = r#"
slept = []
def one_reading(v):
    it = iter([v])
    return lambda: next(it)
print(c.sleep_until(100, now_ns=one_reading(40), sleep=slept.append),
      c.sleep_until(100, now_ns=one_reading(150), sleep=slept.append),
      c.sleep_until(100, now_ns=one_reading(100), sleep=slept.append), slept)
"#;
    let stdout = check_success("python sleep_until probe", &contract_probe(script, &[]));
    assert_eq!(stdout.trim(), "True False False [6e-08]");
}

#[test]
fn python_mirror_has_the_flags_and_the_changes_of_contract_2() {
    use shared::msg::{state_flags, telemetry_flags};
    if !python_ready() {
        return;
    }
    let script = r#"
print(c.StateFlags.APPLIED_REPORTED, c.TelemetryFlags.DELAY_DECLARED)
print(c.CHANGES_SINCE_V1)
"#;
    let stdout = check_success("python flags probe", &contract_probe(script, &[]));
    let expected = format!(
        "{} {}\n{}",
        state_flags::APPLIED_REPORTED,
        telemetry_flags::DELAY_DECLARED,
        shared::msg::CHANGES_SINCE_V1
    );
    assert_eq!(
        stdout.trim(),
        expected,
        "python/fnnpid_contract.py has drifted"
    );
}

#[test]
fn python_mirror_matches_the_rust_constants() {
    if !python_ready() {
        return;
    }
    let script = r#"
print(c.CONTRACT_VERSION, c.LOOP_BUFFER, c.DEFAULT_LOGGER_BUFFER,
      c.DEFAULT_REALTIME_LOGGER_BUFFER, c.FUTURE_TOLERANCE_NS,
      c.logger_buffer_for({}, True), c.logger_buffer_for({}, False),
      c.logger_buffer_for({"realtime_logger_buffer": 64}, False),
      c.connection_lead_ns({}, 1_000_000), c.connection_lead_ns({}, 100_000),
      c.connection_lead_ns({"connection_lead_ns": 0}, 1_000_000),
      c.CPU_DMA_LATENCY, c.cpu_latency_for({}, False), c.cpu_latency_for({}, True),
      c.cpu_latency_for({"cpu_latency_us": "off"}, False),
      c.cpu_latency_for({"cpu_latency_us": 50}, True))
"#;
    let stdout = check_success("python constants probe", &contract_probe(script, &[]));
    let rt = shared::scenario::RuntimeSpec::default();
    let lead = |period_s: f64| {
        rt.connection_lead_ns(&shared::scenario::Timing {
            period_s,
            substeps: 10,
            duration_s: 1.0,
        })
    };
    let expected = format!(
        "{} {} {} {} {} {} {} 64 {} {} 0 {} 0 None None 50",
        shared::msg::CONTRACT_VERSION,
        shared::services::LOOP_BUFFER,
        rt.logger_buffer,
        rt.realtime_logger_buffer,
        shared::msg::FUTURE_TOLERANCE_NS,
        rt.logger_buffer_for(true),
        rt.logger_buffer_for(false),
        lead(1e-3),
        lead(1e-4),
        shared::pm_qos::CPU_DMA_LATENCY,
    );
    assert_eq!(rt.cpu_latency_for(false), Some(0));
    assert_eq!(rt.cpu_latency_for(true), None);
    assert_eq!(
        stdout.trim(),
        expected,
        "python/fnnpid_contract.py's constants have drifted from shared/"
    );
}

#[test]
fn python_namespace_follows_the_rust_rule_root_prefix_and_refusals() {
    use shared::namespace::{self, CONFIG_ENV, ROOT_ENV};
    use std::collections::HashMap;
    use std::os::unix::fs::PermissionsExt;
    if !python_ready() {
        return;
    }
    let t = tempfile::tempdir().expect("tempdir");
    let chmod = |p: &std::path::Path, m: u32| {
        std::fs::set_permissions(p, std::fs::Permissions::from_mode(m)).expect("chmod")
    };
    chmod(t.path(), 0o755);
    let d = |rel: &str| t.path().join(rel).display().to_string();
    for (dir, mode) in [("xdg", 0o700), ("open-xdg", 0o755), ("shared", 0o777)] {
        std::fs::create_dir(t.path().join(dir)).expect("mkdir");
        chmod(&t.path().join(dir), mode);
    }
    std::fs::write(
        t.path().join("peer.toml"),
        format!(
            "[global]\nroot-path = \"{}/\"\nprefix = \"team_\"\n",
            d("from-file")
        ),
    )
    .expect("write toml");
    // Each case: the environment both sides see.
    let mut cases: Vec<Vec<(&str, String)>> = vec![
        vec![],
        vec![(ROOT_ENV, d("root"))],
        vec![("XDG_RUNTIME_DIR", d("xdg"))],
        vec![("XDG_RUNTIME_DIR", d("open-xdg"))],
        vec![(CONFIG_ENV, d("peer.toml"))],
        vec![(ROOT_ENV, d("shared"))],
        vec![(ROOT_ENV, "relative".into())],
        vec![(ROOT_ENV, d("no/such/parent"))],
        vec![(ROOT_ENV, d("root")), (CONFIG_ENV, d("peer.toml"))],
        vec![(CONFIG_ENV, d("none.toml"))],
    ];
    let euid = namespace::euid();
    // Last: the default root of a uid that is not ours, which this process
    // creates (owned by us) and then refuses, as if another user had made it.
    let other = 4_000_000_000 - euid % 1000;
    cases.push(vec![]);
    let uids: Vec<u32> = (0..cases.len())
        .map(|i| if i + 1 == cases.len() { other } else { euid })
        .collect();
    let rust: Vec<String> = cases
        .iter()
        .zip(&uids)
        .map(|(env, uid)| {
            let m: HashMap<&str, String> = env.iter().cloned().collect();
            match namespace::resolve(|k| m.get(k).cloned(), *uid) {
                Ok(ns) => format!("{} {}", ns.root(), ns.prefix()),
                Err(e) => format!("error: {e}"),
            }
        })
        .collect();
    let json: Vec<(HashMap<&str, String>, u32)> = cases
        .iter()
        .zip(&uids)
        .map(|(env, uid)| (env.iter().cloned().collect(), *uid))
        .collect();
    let script = r#"
import json
for env, uid in json.loads(sys.argv[2]):
    try:
        g = c.iox2_config(env, uid).global_cfg
        print(g.root_path.to_string(), g.prefix.to_string())
    except c.NamespaceError as e:
        print(f"error: {e}")
"#;
    let out = contract_probe(script, &[&serde_json::to_string(&json).expect("json")]);
    let _ = std::fs::remove_dir(format!("/tmp/iceoryx2-{other}"));
    let stdout = check_success("python namespace probe", &out);
    let got: Vec<&str> = stdout.lines().collect();
    assert_eq!(
        got, rust,
        "python/fnnpid_contract.py's iox2_config has drifted from shared/src/namespace.rs"
    );
    // The cases cover every outcome: two defaults, the override, the file, refusals.
    assert_eq!(rust[0], format!("/tmp/iceoryx2-{euid}/ iox2_u{euid}_"));
    assert_eq!(rust[2], format!("{}/iceoryx2/ iox2_u{euid}_", d("xdg")));
    assert_eq!(rust[3], rust[0]);
    assert_eq!(rust[4], format!("{}/ team_", d("from-file")));
    assert!(
        rust[5..].iter().all(|r| r.starts_with("error: ")),
        "{rust:#?}"
    );
    let last = &rust[rust.len() - 1];
    assert!(
        last.contains(&format!(
            "belongs to uid {euid}, not to this user (uid {other}); remove it"
        )),
        "{last}"
    );
}
