//! The gate (`--baseline`, `--compare`, `--check`) on the quick run's
//! bench.json and on doctored copies of it.

use std::path::Path;
use std::process::ExitCode;

use super::quick_args;

/// `bench --baseline OLD --compare NEW --check`'s exit code.
fn check(old: &Path, new: &Path) -> ExitCode {
    let dir = new.parent().expect("bench folder");
    let w = quick_args(
        dir,
        &[
            "--baseline",
            old.to_str().expect("utf-8 path"),
            "--compare",
            new.to_str().expect("utf-8 path"),
            "--check",
        ],
    );
    bench::run(&w.bench).expect("the gate runs")
}

/// `bench --baseline B --compare N --check` on the quick run's bench.json:
/// against itself nothing is worse; a copy whose sleep lateness ratio is
/// raised by ten spreads (as a CPU hog on the controller's CPU would) fails.
pub(crate) fn passes_a_run_against_itself_and_fails_a_worse_one(json: &Path) {
    const KEY: &str = "jitter.sleep_over_cyclictest.p99";
    let old = bench::output::BenchReport::read(json).expect("bench.json reads back as its type");
    let rows = bench::gate::compare(&old, &old);
    assert!(
        !bench::gate::failed(&rows),
        "a run is worse than itself: {rows:?}"
    );
    let row = rows
        .iter()
        .find(|r| r.key == KEY)
        .expect("the sleep ratio is a target");
    assert!(row.spread.is_finite(), "two rounds give a spread: {row:?}");
    assert_eq!(row.verdict, bench::gate::Verdict::Same);

    let mut worse = old.clone();
    let bump = 10.0 * row.spread.max(0.01);
    let t = worse
        .targets
        .iter_mut()
        .find(|t| t.key == KEY)
        .expect("target");
    t.value += bump;
    let dir = json.parent().expect("bench folder");
    let worse_path = dir.join("worse.json");
    std::fs::write(
        &worse_path,
        serde_json::to_string(&worse).expect("serializes"),
    )
    .expect("write worse.json");
    let check = |new: &Path| check(json, new);
    assert_eq!(
        check(json),
        ExitCode::SUCCESS,
        "a run against itself passes"
    );
    assert_eq!(
        check(&worse_path),
        ExitCode::FAILURE,
        "a worse run fails --check"
    );
    let rows = bench::gate::compare(&old, &worse);
    let row = rows.iter().find(|r| r.key == KEY).expect("row");
    assert_eq!(row.verdict, bench::gate::Verdict::Worse, "{row:?}");
    // A run beside a hog is also noisier: its own rounds spread wider than
    // the bump. The gate holds it to the baseline's spread, so it still
    // fails.
    let mut noisy = worse.clone();
    if let Some(j) = noisy.jitter.as_mut() {
        if let Some(r) = j.rounds.first_mut() {
            r.sleep_over_cyclictest.p99 += 20.0 * bump;
        }
    }
    assert!(
        bench::gate::spread(&noisy, KEY) > bump,
        "the noisy copy's own spread is wider than the bump"
    );
    let rows = bench::gate::compare(&old, &noisy);
    let row = rows.iter().find(|r| r.key == KEY).expect("row");
    assert_eq!(row.verdict, bench::gate::Verdict::Worse, "{row:?}");
    // A figure the baseline measured and this run lacks (its stage not run)
    // is worse too.
    let mut fewer = old.clone();
    fewer.targets.retain(|t| t.key != KEY);
    let rows = bench::gate::compare(&old, &fewer);
    let row = rows
        .iter()
        .find(|r| r.key == KEY)
        .expect("the lost figure is listed");
    assert_eq!(row.verdict, bench::gate::Verdict::Worse, "{row:?}");
}

/// A copy of the run's bench.json whose `key` (a `≥` target) is higher by
/// ten spreads (at least `floor`) fails `--check` against the run: the
/// figure fell by more than its spread. The bound is measured only where
/// the launcher pins the pair to one CPU, the split ratio on two CPUs or
/// more; elsewhere they are not targets.
pub(crate) fn a_higher_baseline_fails(json: &Path, key: &str) {
    let new = bench::output::BenchReport::read(json).expect("bench.json reads back");
    let Some(row) = bench::gate::compare(&new, &new)
        .into_iter()
        .find(|r| r.key == key)
    else {
        let cpus = bench::procs::child_cpus().len();
        let pinned = (2..tools::launch::placement::PAIR_BELOW_CPUS).contains(&cpus);
        let expected = match key {
            "lockstep.ratio_over_bound" => pinned,
            "lockstep.split.ratio" => cpus >= 2,
            _ => true,
        };
        assert!(!expected, "`{key}` is not a target on {cpus} CPUs");
        return;
    };
    assert!(
        row.spread.is_finite(),
        "two rounds give `{key}` a spread: {row:?}"
    );
    assert!(row.new.is_finite(), "`{key}` measured: {row:?}");
    let floor = if key == "rate.max_clean_hz" {
        1000.0
    } else {
        0.01
    };
    let mut higher = new.clone();
    let t = higher
        .targets
        .iter_mut()
        .find(|t| t.key == key)
        .expect("target");
    t.value += 10.0 * row.spread.max(floor);
    let dir = json.parent().expect("bench folder");
    let path = dir.join(format!("higher-{key}.json"));
    std::fs::write(&path, serde_json::to_string(&higher).expect("serializes"))
        .expect("write the doctored baseline");
    assert_eq!(
        check(&path, json),
        ExitCode::FAILURE,
        "a baseline with `{key}` higher by ten spreads passes --check"
    );
    let rows = bench::gate::compare(&higher, &new);
    let row = rows.iter().find(|r| r.key == key).expect("row");
    assert_eq!(row.verdict, bench::gate::Verdict::Worse, "{row:?}");
}
