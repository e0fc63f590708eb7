//! Scenario variants: the user's scenario with the bench's rate, length and
//! real-time settings written over it, validated before any process starts.

use std::path::Path;

use anyhow::{Context, Result};
use shared::Scenario;
use toml::{Table, Value};

/// What a bench stage changes in the scenario.
#[derive(Debug, Clone, Default)]
pub struct Variant {
    /// `timing.period_s`.
    pub period_s: Option<f64>,
    /// `timing.duration_s`.
    pub duration_s: Option<f64>,
    /// `runtime.priority`.
    pub priority: Option<u8>,
    /// `runtime.cpu`.
    pub cpu: Option<usize>,
    /// Other `runtime.*` keys (for example the bounded spin), set as given.
    pub runtime: Vec<(String, Value)>,
}

fn section<'a>(t: &'a mut Table, name: &str) -> &'a mut Table {
    let v = t
        .entry(name.to_string())
        .or_insert_with(|| Value::Table(Table::new()));
    if !v.is_table() {
        *v = Value::Table(Table::new());
    }
    match v {
        Value::Table(t) => t,
        _ => unreachable!("just made a table"),
    }
}

/// When `scenario`'s reference starts to move (s): `trajectory.t_start_s`
/// of a `line`, else 0. A variant shorter than that does not validate (the
/// motion must start within the run).
pub fn motion_start_s(scenario: &Scenario) -> f64 {
    let t = &scenario.trajectory;
    if t.kind == shared::scenario::TrajectoryKind::Line {
        t.t_start_s
    } else {
        0.0
    }
}

/// The shortest timing run of `scenario` at `period_s` (s): through the
/// motion start and one period of the moving reference beyond it.
pub fn min_run_s(scenario: &Scenario, period_s: f64) -> f64 {
    motion_start_s(scenario) + period_s
}

/// `runtime.*` keys of a timing run: the given bounded spin, and no fault
/// handling that would end the run early: never safe-stop on a run of
/// misses (the bench counts them) and never declare the plant lost (at the
/// end of a realtime run the plant, started first, may stop a few hundred
/// ticks before the controller; the bench measures timing, not that).
pub fn timing_run_keys(spin_us: u64) -> Vec<(String, Value)> {
    vec![
        ("spin_ns".into(), Value::Integer((spin_us * 1000) as i64)),
        ("max_consecutive_misses".into(), Value::Integer(0)),
        ("plant_lost_ticks".into(), Value::Integer(1_000_000)),
    ]
}

/// The `runtime.cpu_latency_us` key: `0` holds a CPU latency request of 0 µs
/// for the whole loop (the default on a clock, as cyclictest does), `"off"`
/// makes none (as `cyclictest --laptop`).
pub fn cpu_latency_key(request: bool) -> (String, Value) {
    (
        "cpu_latency_us".into(),
        if request {
            Value::Integer(0)
        } else {
            Value::String("off".into())
        },
    )
}

/// [`timing_run_keys`] plus [`cpu_latency_key`].
pub fn timing_run_keys_with(spin_us: u64, request: bool) -> Vec<(String, Value)> {
    let mut keys = timing_run_keys(spin_us);
    keys.push(cpu_latency_key(request));
    keys
}

impl Variant {
    /// One realtime timing run: `period_s` for `duration_s` at `priority`
    /// on `cpu`, spinning `spin_us` before each release, with or without
    /// the CPU latency request ([`timing_run_keys_with`]). Every stage that
    /// times the loop on a clock builds its scenario here.
    pub fn timing_run(
        period_s: f64,
        duration_s: f64,
        priority: u8,
        cpu: usize,
        spin_us: u64,
        request: bool,
    ) -> Self {
        // A scenario's duration is a whole number of periods (the rule of
        // `timing`): the stage's seconds, split into rounds, are rounded to one.
        let duration_s = (duration_s / period_s).round().max(1.0) * period_s;
        Self {
            period_s: Some(period_s),
            duration_s: Some(duration_s),
            priority: Some(priority),
            cpu: Some(cpu),
            runtime: timing_run_keys_with(spin_us, request),
        }
    }

    /// Applies the variant to scenario text; returns the new text, validated.
    pub fn apply(&self, base: &str, origin: &str) -> Result<String> {
        let mut t: Table = toml::from_str(base).with_context(|| format!("{origin} is not TOML"))?;
        // Disturbance steps are scheduled in simulated time and may fall after
        // a shortened run; they do not change the timing being measured.
        if self.duration_s.is_some() {
            t.remove("disturbance");
        }
        {
            let timing = section(&mut t, "timing");
            if let Some(p) = self.period_s {
                timing.insert("period_s".into(), Value::Float(p));
            }
            if let Some(d) = self.duration_s {
                timing.insert("duration_s".into(), Value::Float(d));
            }
        }
        {
            let rt = section(&mut t, "runtime");
            if let Some(p) = self.priority {
                rt.insert("priority".into(), Value::Integer(i64::from(p)));
            }
            if let Some(c) = self.cpu {
                rt.insert("cpu".into(), Value::Integer(c as i64));
            }
            for (k, v) in &self.runtime {
                rt.insert(k.clone(), v.clone());
            }
        }
        let text = toml::to_string_pretty(&t).context("cannot write the scenario variant")?;
        Scenario::parse(&text, &format!("{origin} (bench variant)"))
            .map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok(text)
    }

    /// Applies the variant and writes it to `path`.
    pub fn write(&self, base: &str, origin: &str, path: &Path) -> Result<()> {
        let text = self.apply(base, origin)?;
        std::fs::write(path, text).with_context(|| format!("cannot write {}", path.display()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const BASE: &str = r#"
[initial]
q = [0.3, 0.5]
dq = [0.0, 0.0]
[surface]
enabled = false
normal = [0.0, 1.0]
offset = -0.5
stiffness = 1e4
[timing]
period_s = 0.001
duration_s = 10.0
[trajectory]
kind = "none"
[controller]
kind = "none"
torque_limit = 10.0
"#;

    #[test]
    fn sets_rate_length_and_priority() {
        let v = Variant {
            period_s: Some(1e-4),
            duration_s: Some(2.0),
            priority: Some(70),
            cpu: Some(1),
            runtime: Vec::new(),
        };
        let text = v.apply(BASE, "base").unwrap();
        let s = Scenario::parse(&text, "x").unwrap();
        assert_eq!(s.timing.period_s, 1e-4);
        assert_eq!(s.timing.duration_s, 2.0);
        assert_eq!(s.runtime.priority, 70);
        assert_eq!(s.runtime.cpu, Some(1));
    }

    #[test]
    fn refuses_an_invalid_variant() {
        let v = Variant {
            priority: Some(0),
            ..Variant::default()
        };
        assert!(v.apply(BASE, "base").is_err());
    }

    #[test]
    fn the_shipped_scenarios_accept_every_bench_variant() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../../scenarios");
        let files = std::fs::read_dir(&dir)
            .unwrap_or_else(|e| panic!("the shipped scenarios, {}: {e}", dir.display()));
        let mut checked = 0;
        for f in files.flatten() {
            checked += 1;
            let text = std::fs::read_to_string(f.path()).unwrap();
            for hz in [1000u64, 2000, 5000, 10_000, 20_000] {
                for request in [true, false] {
                    let v = Variant::timing_run(1.0 / hz as f64, 1.0, 80, 1, 10, request);
                    if let Err(e) = v.apply(&text, &f.path().display().to_string()) {
                        panic!("{hz} Hz, request {request}: {e:#}");
                    }
                }
            }
        }
        assert!(checked > 0, "no scenario in {}", dir.display());
    }
}
