//! `fnnpid bench --baseline OLD/bench.json --check`: this run's figures
//! against an earlier run's, target by target, as ratios (new / old).
//!
//! A figure is *worse* when it moved the wrong way (up for a `≤` target,
//! down for a `≥` one) by more than its measured spread: the range of its
//! per-round values in the baseline (`max − min` over the rounds of the
//! same stage), the reference's own noise; the new run's only when the
//! baseline has none (an older bench.json). Not the wider of the two: a run
//! beside a CPU hog widens its own rounds' range, and a gate that took it
//! would pass the very run it should stop. A figure with no per-round
//! values in either run has no spread: it is listed, marked "no spread",
//! and never fails the check (one
//! measurement on a noisy machine cannot tell a change from noise; run the
//! bench with `--rounds` ≥ 2 to gate it). Per-round values: the one-way IPC
//! ratios, the lateness ratios, the lockstep ratios (`lockstep.rounds`) and
//! the highest clean rate (`rate.round_max_clean_hz`). A `=` target
//! (the CPU latency granted) is worse when it was met and is not any more.
//! A figure measured in the baseline and missing or invalid now is worse.

use std::fmt::Write as _;

use crate::output::{BenchReport, Target};

/// How a figure moved.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    /// Moved the right way by more than the spread.
    Better,
    /// Within the spread.
    Same,
    /// Moved the wrong way by more than the spread: fails `--check`.
    Worse,
    /// No spread in one of the runs: shown, not gated.
    NoSpread,
    /// Not in the baseline (a new figure): shown, not gated.
    New,
}

impl Verdict {
    fn text(self) -> &'static str {
        match self {
            Verdict::Better => "better",
            Verdict::Same => "same (within spread)",
            Verdict::Worse => "WORSE",
            Verdict::NoSpread => "no spread: not gated",
            Verdict::New => "new: not gated",
        }
    }
}

/// One figure of the comparison.
#[derive(Debug, Clone)]
pub struct Row {
    /// What is compared (the target's text).
    pub figure: String,
    /// Its key in bench.json.
    pub key: String,
    /// The baseline's value (NaN when absent).
    pub old: f64,
    /// This run's value (NaN when absent or invalid).
    pub new: f64,
    /// The spread the move is held against (NaN when unknown).
    pub spread: f64,
    /// The verdict.
    pub verdict: Verdict,
}

/// Which way is better for a target's rule text (`≤ 1.2`, `≥ 5`, `= 0`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Better {
    Lower,
    Higher,
    Exact,
}

fn direction(rule: &str) -> Better {
    match rule.chars().next() {
        Some('≤') => Better::Lower,
        Some('≥') => Better::Higher,
        _ => Better::Exact,
    }
}

/// `max − min` of `values`, NaN when fewer than two are finite.
pub fn range(values: impl IntoIterator<Item = f64>) -> f64 {
    let (mut lo, mut hi, mut n) = (f64::INFINITY, f64::NEG_INFINITY, 0);
    for v in values.into_iter().filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
        n += 1;
    }
    if n < 2 {
        f64::NAN
    } else {
        hi - lo
    }
}

/// The spread over the rounds of the figure at `key` in `r` (NaN: none).
pub fn spread(r: &BenchReport, key: &str) -> f64 {
    let ow = r.ipc.as_ref().map(|i| &i.one_way);
    let width = |p: [f64; 2]| {
        if p[0].is_finite() && p[1].is_finite() {
            p[1] - p[0]
        } else {
            f64::NAN
        }
    };
    let jit = |f: fn(&crate::jitter::JitterRound) -> f64| {
        r.jitter
            .as_ref()
            .map_or(f64::NAN, |j| range(j.rounds.iter().map(f)))
    };
    let lock = |f: fn(&crate::lockstep::LockstepRound) -> Option<f64>| {
        r.lockstep.as_ref().map_or(f64::NAN, |l| {
            range(l.rounds.iter().map(|x| f(x).unwrap_or(f64::NAN)))
        })
    };
    match key {
        "lockstep.ratio" => lock(|x| Some(x.ratio)),
        "lockstep.ratio_over_bound" => lock(|x| x.ratio_over_bound),
        "lockstep.split.ratio" => lock(|x| x.split_ratio),
        "rate.max_clean_hz" => r
            .rate
            .as_ref()
            .map_or(f64::NAN, |x| range(x.round_max_clean_hz.iter().copied())),
        "ipc.one_way.command_over_iceoryx2.p50" => {
            ow.map_or(f64::NAN, |o| width(o.command_over_iceoryx2.p50_spread))
        }
        "ipc.one_way.command_over_iceoryx2.p99" => {
            ow.map_or(f64::NAN, |o| width(o.command_over_iceoryx2.p99_spread))
        }
        "ipc.one_way.state_over_iceoryx2.p50" => {
            ow.map_or(f64::NAN, |o| width(o.state_over_iceoryx2.p50_spread))
        }
        "ipc.one_way.state_over_iceoryx2.p99" => {
            ow.map_or(f64::NAN, |o| width(o.state_over_iceoryx2.p99_spread))
        }
        "jitter.sleep_over_cyclictest.p99" => jit(|x| x.sleep_over_cyclictest.p99),
        "jitter.spin_over_cyclictest.p99" => jit(|x| x.spin_over_cyclictest.p99),
        _ => f64::NAN,
    }
}

fn judge(t: &Target, old: Option<&Target>, spread: f64) -> Verdict {
    let Some(old) = old else { return Verdict::New };
    let dir = direction(&t.target);
    if dir == Better::Exact {
        return match (old.met, t.met) {
            (true, false) => Verdict::Worse,
            (false, true) => Verdict::Better,
            _ => Verdict::Same,
        };
    }
    if old.value.is_finite() && !t.value.is_finite() {
        return Verdict::Worse;
    }
    if !spread.is_finite() {
        return Verdict::NoSpread;
    }
    let up = t.value - old.value;
    let worse = if dir == Better::Lower { up } else { -up };
    if worse > spread {
        Verdict::Worse
    } else if -worse > spread {
        Verdict::Better
    } else {
        Verdict::Same
    }
}

/// This run's targets against the baseline's, in this run's order, then
/// the baseline's targets this run does not have (a stage not run): worse
/// when the baseline measured them.
pub fn compare(old: &BenchReport, new: &BenchReport) -> Vec<Row> {
    let gone = old
        .targets
        .iter()
        .filter(|o| !new.targets.iter().any(|t| t.key == o.key))
        .map(|o| Row {
            figure: o.figure.clone(),
            key: o.key.clone(),
            old: o.value,
            new: f64::NAN,
            spread: f64::NAN,
            verdict: if o.value.is_finite() {
                Verdict::Worse
            } else {
                Verdict::Same
            },
        });
    new.targets
        .iter()
        .map(|t| {
            let o = old.targets.iter().find(|o| o.key == t.key);
            // The baseline's spread; the new run's if it has none; NaN
            // (no spread) if neither has one.
            let (a, b) = (spread(new, &t.key), spread(old, &t.key));
            let s = if b.is_nan() { a } else { b };
            Row {
                figure: t.figure.clone(),
                key: t.key.clone(),
                old: o.map_or(f64::NAN, |o| o.value),
                new: t.value,
                spread: s,
                verdict: judge(t, o, s),
            }
        })
        .chain(gone)
        .collect()
}

/// True when a row is worse.
pub fn failed(rows: &[Row]) -> bool {
    rows.iter().any(|r| r.verdict == Verdict::Worse)
}

/// The comparison as a Markdown table, worse first.
pub fn markdown(rows: &[Row], baseline: &str) -> String {
    let mut m = String::new();
    let _ = writeln!(m, "## Against the baseline `{baseline}`\n");
    let _ = writeln!(
        m,
        "| figure | key | baseline | this run | new / old | spread | verdict |"
    );
    let _ = writeln!(m, "|---|---|---|---|---|---|---|");
    let mut sorted: Vec<&Row> = rows.iter().collect();
    sorted.sort_by_key(|r| r.verdict != Verdict::Worse);
    let num = |v: f64| {
        if v.is_finite() {
            format!("{v:.3}")
        } else {
            "—".into()
        }
    };
    for r in sorted {
        let _ = writeln!(
            m,
            "| {} | `{}` | {} | {} | {} | {} | {} |",
            r.figure,
            r.key,
            num(r.old),
            num(r.new),
            num(r.new / r.old),
            num(r.spread),
            r.verdict.text()
        );
    }
    m
}

/// Prints the comparison of `new` against `old` (and writes it to
/// `DIR/baseline.md` after a run), and returns the exit code: the run's own
/// (`run_code`, none for `--compare`) unless `--check` finds a figure worse.
pub fn verdict(
    old: &BenchReport,
    new: &BenchReport,
    args: &crate::BenchArgs,
    run_code: Option<std::process::ExitCode>,
) -> std::process::ExitCode {
    let name = args
        .baseline
        .as_ref()
        .map_or_else(String::new, |p| p.display().to_string());
    let rows = compare(old, new);
    let table = markdown(&rows, &name);
    shared::out!("{table}");
    if run_code.is_some() {
        let p = args.out.join("baseline.md");
        if let Err(e) = std::fs::write(&p, &table) {
            shared::errln!("bench: cannot write {}: {e}", p.display());
        }
    }
    let worse = rows.iter().filter(|r| r.verdict == Verdict::Worse).count();
    let better = rows.iter().filter(|r| r.verdict == Verdict::Better).count();
    let ungated = rows
        .iter()
        .filter(|r| matches!(r.verdict, Verdict::NoSpread | Verdict::New))
        .count();
    shared::errln!(
        "bench: against {name}: {worse} worse, {better} better, {} within the spread, {ungated} not gated",
        rows.len() - worse - better - ungated
    );
    if args.check && worse > 0 {
        shared::errln!("bench: --check failed: {worse} figure(s) worse than the baseline by more than their spread");
        return std::process::ExitCode::FAILURE;
    }
    run_code.unwrap_or(std::process::ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests;
