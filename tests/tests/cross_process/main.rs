//! Cross-process tests: the three processes over iceoryx2, alone and under
//! `fnnpid run`. Each test has its own prefix and directory (`test_support::TestEnv`)
//! and checks that it leaves no process and no shared memory behind.
//!
//! The binaries are found next to this test executable; `cargo test
//! --workspace` builds them all.

mod controller_process;
mod delay;
mod launcher;
mod lockstep;
mod logger;
mod misses;
mod realtime;
mod refusal;

use std::path::Path;

use test_support::{json, read_csv};

/// Checks the logger's accounting in run folder `dir` for a run of `ticks`
/// ticks: logged + lost = ticks, the gaps add up to the lost ticks, one
/// `ticks.csv` and one `telemetry.csv` row per logged tick, and the ticks not
/// in the gaps are exactly the ticks logged. Returns (logged, lost).
pub fn check_accounting(dir: &Path, ticks: u64) -> (u64, u64) {
    let log = json(&dir.join("log.json"));
    let logged = log["ticks_logged"].as_u64().expect("ticks_logged");
    let lost = log["ticks_lost"].as_u64().expect("ticks_lost");
    assert_eq!(log["ticks"].as_u64(), Some(ticks), "log.json ticks");
    assert_eq!(
        logged + lost,
        ticks,
        "logged + lost must equal ticks: {log}"
    );

    let (gh, gaps) = read_csv(&dir.join("gaps.csv"));
    assert_eq!(gh, ["first_tick", "last_tick", "count"]);
    let mut in_gap = vec![false; ticks as usize];
    let mut sum = 0;
    for g in &gaps {
        let (a, b, n): (u64, u64, u64) = (
            g[0].parse().unwrap(),
            g[1].parse().unwrap(),
            g[2].parse().unwrap(),
        );
        assert_eq!(b - a + 1, n, "gap {g:?}");
        for k in a..=b {
            assert!(!in_gap[k as usize], "tick {k} in two gaps");
            in_gap[k as usize] = true;
        }
        sum += n;
    }
    assert_eq!(sum, lost, "gaps.csv must add up to ticks_lost");

    for file in ["ticks.csv", "telemetry.csv"] {
        let (_, rows) = read_csv(&dir.join(file));
        assert_eq!(rows.len() as u64, logged, "{file}: one row per logged tick");
        let mut seen = vec![false; ticks as usize];
        for r in &rows {
            let k: u64 = r[0]
                .parse()
                .unwrap_or_else(|_| panic!("{file}: bad tick {:?}", r[0]));
            assert!(k < ticks, "{file}: tick {k} beyond the run");
            assert!(!seen[k as usize], "{file}: tick {k} twice");
            assert!(!in_gap[k as usize], "{file}: tick {k} is also in a gap");
            seen[k as usize] = true;
        }
    }
    (logged, lost)
}
