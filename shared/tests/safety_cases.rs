//! Replays `shared/cases/safety.toml` through `shared::safety`; the Python
//! plant's guard replays the same file (`python/test_safety_cases.py`).

use serde::Deserialize;
use shared::msg::{command_flags as cf, CommandReject, JointCommand};
use shared::safety::{Applied, CommandGuard, Decision, Input, InputPolicy, Refusal};
use shared::scenario::{RuntimeSpec, SafePolicy};

#[derive(Debug, Deserialize)]
struct Cases {
    guard: Vec<GuardCase>,
    policy: Vec<PolicyCase>,
}

#[derive(Debug, Deserialize)]
struct GuardCase {
    name: String,
    timeout: u64,
    torque_limit: f64,
    safe_damping: f64,
    #[serde(default)]
    force_limit: f64,
    steps: Vec<Step>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct Step {
    op: String,
    #[serde(default)]
    tick: u64,
    #[serde(default)]
    stamp: u64,
    #[serde(default)]
    state_stamp: u64,
    #[serde(default)]
    tau: [f64; 2],
    #[serde(default)]
    flags: Vec<String>,
    #[serde(default)]
    newest: u64,
    #[serde(default)]
    now: u64,
    #[serde(default)]
    cycle: u64,
    #[serde(default)]
    dq: [f64; 2],
    #[serde(default)]
    f_n: f64,
    expect: Option<String>,
    clamped: Option<u32>,
    safe: Option<bool>,
    /// The command whose torque it is; -1 for none.
    command_tick: Option<i64>,
}

#[derive(Debug, Deserialize)]
struct PolicyCase {
    name: String,
    stale_ticks: u32,
    plant_lost_ticks: u32,
    safe_policy: SafePolicy,
    inputs: Vec<String>,
    decisions: Vec<String>,
    sent: Vec<i64>,
}

fn cases() -> Cases {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/cases/safety.toml");
    let text = std::fs::read_to_string(path).expect("read shared/cases/safety.toml");
    toml::from_str(&text).expect("parse shared/cases/safety.toml")
}

fn flag(name: &str) -> u32 {
    match name {
        "SAFE_STOP" => cf::SAFE_STOP,
        "SATURATED" => cf::SATURATED,
        "SAFE" => cf::SAFE,
        "FINAL" => cf::FINAL,
        other => panic!("unknown command flag `{other}`"),
    }
}

fn outcome(r: &Result<u32, Refusal>) -> String {
    match r {
        Ok(_) => "accepted",
        Err(Refusal::Contract(CommandReject::NonFinite)) => "non-finite",
        Err(Refusal::Contract(CommandReject::Backwards { .. })) => "backwards",
        Err(Refusal::Contract(CommandReject::AheadOfState { .. })) => "ahead-of-state",
        Err(Refusal::Contract(CommandReject::FromTheFuture { .. })) => "from-the-future",
        Err(Refusal::ForeignStamp { .. }) => "foreign-stamp",
    }
    .to_string()
}

fn same(a: [f64; 2], b: [f64; 2]) -> bool {
    a.iter().zip(&b).all(|(x, y)| x.to_bits() == y.to_bits())
}

#[test]
fn the_command_guard_follows_every_case_of_the_table() {
    let cases = cases();
    assert!(cases.guard.len() >= 9, "the table lost its guard cases");
    let mut steps = 0;
    for case in &cases.guard {
        let mut g = CommandGuard::new(case.timeout, case.torque_limit, case.safe_damping)
            .with_force_limit(case.force_limit);
        for (i, s) in case.steps.iter().enumerate() {
            let at = format!("case `{}`, step {}", case.name, i + 1);
            match s.op.as_str() {
                "publish" => g.published(s.tick, s.stamp),
                "offer" => {
                    let c = JointCommand {
                        tick: s.tick,
                        stamp_ns: s.stamp,
                        tau: s.tau,
                        state_stamp_ns: s.state_stamp,
                        flags: s.flags.iter().map(|f| flag(f)).fold(0, |a, b| a | b),
                        reserved: 0,
                    };
                    let r = g.offer(&c, s.newest, s.now, s.cycle);
                    assert_eq!(Some(outcome(&r)), s.expect, "{at}: {r:?}");
                    if let Ok(n) = r {
                        assert_eq!(Some(n), s.clamped, "{at}: clamped");
                    }
                }
                "torque" => {
                    let Applied {
                        tau,
                        safe,
                        command_tick,
                    } = g.torque(s.cycle, s.dq, s.f_n);
                    assert!(same(tau, s.tau), "{at}: torque {tau:?}, table {:?}", s.tau);
                    assert_eq!(Some(safe), s.safe, "{at}: safe");
                    let want = s
                        .command_tick
                        .expect("a torque step names its command_tick");
                    let want = u64::try_from(want).ok();
                    assert_eq!(command_tick, want, "{at}: command_tick");
                }
                "trip" => {
                    let t = g.force_trip().unwrap_or_else(|| panic!("{at}: no trip"));
                    assert_eq!((t.tick, t.f_n.to_bits()), (s.tick, s.f_n.to_bits()), "{at}");
                    assert_eq!(t.limit, case.force_limit, "{at}");
                }
                "no-trip" => assert_eq!(g.force_trip(), None, "{at}"),
                other => panic!("{at}: unknown op `{other}`"),
            }
            steps += 1;
        }
    }
    assert!(steps >= 45, "{steps} steps");
}

#[test]
fn the_input_policy_follows_every_case_of_the_table() {
    let cases = cases();
    assert!(cases.policy.len() >= 3, "the table lost its policy cases");
    for case in &cases.policy {
        let rt = RuntimeSpec {
            stale_ticks: case.stale_ticks,
            plant_lost_ticks: case.plant_lost_ticks,
            safe_policy: case.safe_policy,
            ..RuntimeSpec::default()
        };
        assert_eq!(case.inputs.len(), case.decisions.len(), "{}", case.name);
        assert_eq!(case.inputs.len(), case.sent.len(), "{}", case.name);
        let mut p = InputPolicy::<i64>::new(&rt);
        for (k, input) in case.inputs.iter().enumerate() {
            let at = format!("case `{}`, tick {k}", case.name);
            let input = match input.as_str() {
                "fresh" => Input::Fresh,
                "stale" => Input::Stale,
                "rejected" => Input::Rejected,
                other => panic!("{at}: unknown input `{other}`"),
            };
            let d = p.decide(input);
            let name = match d {
                Decision::Step => "step",
                Decision::Hold => "hold",
                Decision::Safe => "safe",
                Decision::PlantLost => "plant-lost",
            };
            assert_eq!(name, case.decisions[k], "{at}");
            let out = match d {
                Decision::Step => {
                    p.stepped(k as i64);
                    k as i64
                }
                Decision::Hold => p.held().unwrap_or(-1),
                Decision::Safe => p.safe().unwrap_or(-1),
                Decision::PlantLost => {
                    assert_eq!(case.sent[k], -2, "{at}");
                    assert_eq!(k + 1, case.inputs.len(), "{at}: plant lost ends the case");
                    break;
                }
            };
            p.sent(out);
            assert_eq!(out, case.sent[k], "{at}: sent");
        }
    }
}
