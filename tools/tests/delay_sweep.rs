//! Issue 23's delay and stall sweep, pinned: every cell's pass/fail per law
//! (`tools::results::delay_rows`, the runs behind `docs/RESULTS.md`'s
//! "Delay and stall") and the three targets read from them. A change to a
//! law that moves a verdict makes this fail until the table below and the
//! page (`cargo run --release -p fnnpid -- results`) are updated.
// A test file: a failure prints the table it got, to paste below.
#![allow(clippy::print_stderr)]

use std::time::Instant;

use shared::Scenario;
use tools::results::{delay_cell_label, delay_cells, delay_rows, delay_summary, DelayRow};

/// `label: pid fuzzy-pid fnn-pid` with `pass` or `FAIL` per law.
fn verdicts(rows: &[DelayRow]) -> Vec<String> {
    rows.iter()
        .map(|r| {
            let v: Vec<&str> = (0..r.runs.len())
                .map(|i| if r.pass(i) { "pass" } else { "FAIL" })
                .collect();
            format!("{}: {}", delay_cell_label(&r.cell), v.join(" "))
        })
        .collect()
}

/// The verdicts of every cell (`rate surface delay stall: pid fuzzy-pid
/// fnn-pid`).
const PINNED: &[&str] = &[
    "1 kHz paper delay 0 stall none: pass pass pass",
    "1 kHz paper delay 0 stall 25: pass pass pass",
    "1 kHz paper delay 0 stall 100: pass pass pass",
    "1 kHz paper delay 1 stall none: pass pass pass",
    "1 kHz paper delay 1 stall 25: pass pass pass",
    "1 kHz paper delay 1 stall 100: pass pass pass",
    "1 kHz paper delay 2 stall none: pass pass pass",
    "1 kHz paper delay 2 stall 25: pass pass pass",
    "1 kHz paper delay 2 stall 100: pass pass pass",
    "1 kHz paper delay 3 stall none: pass pass pass",
    "1 kHz paper delay 3 stall 25: pass pass pass",
    "1 kHz paper delay 3 stall 100: pass pass pass",
    "1 kHz stiff delay 0 stall none: pass pass pass",
    "1 kHz stiff delay 0 stall 25: pass pass pass",
    "1 kHz stiff delay 0 stall 100: pass pass pass",
    "1 kHz stiff delay 1 stall none: FAIL pass pass",
    "1 kHz stiff delay 1 stall 25: FAIL pass pass",
    "1 kHz stiff delay 1 stall 100: FAIL pass pass",
    "1 kHz stiff delay 2 stall none: FAIL pass pass",
    "1 kHz stiff delay 2 stall 25: FAIL pass pass",
    "1 kHz stiff delay 2 stall 100: FAIL pass pass",
    "1 kHz stiff delay 3 stall none: FAIL FAIL FAIL",
    "1 kHz stiff delay 3 stall 25: FAIL FAIL FAIL",
    "1 kHz stiff delay 3 stall 100: FAIL FAIL FAIL",
    "10 kHz paper delay 0 stall none: pass pass pass",
    "10 kHz paper delay 0 stall 25: pass pass pass",
    "10 kHz paper delay 0 stall 100: pass pass pass",
    "10 kHz paper delay 5 stall none: pass pass pass",
    "10 kHz paper delay 5 stall 25: pass pass pass",
    "10 kHz paper delay 5 stall 100: pass pass pass",
    "10 kHz paper delay 10 stall none: pass pass pass",
    "10 kHz paper delay 10 stall 25: pass pass pass",
    "10 kHz paper delay 10 stall 100: pass pass pass",
    "10 kHz stiff delay 0 stall none: pass pass pass",
    "10 kHz stiff delay 0 stall 25: pass pass pass",
    "10 kHz stiff delay 0 stall 100: pass pass pass",
    "10 kHz stiff delay 5 stall none: FAIL pass FAIL",
    "10 kHz stiff delay 5 stall 25: FAIL FAIL FAIL",
    "10 kHz stiff delay 5 stall 100: FAIL FAIL FAIL",
    "10 kHz stiff delay 10 stall none: FAIL FAIL FAIL",
    "10 kHz stiff delay 10 stall 25: FAIL FAIL FAIL",
    "10 kHz stiff delay 10 stall 100: FAIL FAIL FAIL",
];

/// The three targets (every law passes every paper-surface cell at 1 kHz;
/// at 10 kHz; FNN-PID's force IAE at most the PID's where both pass).
const PINNED_TARGETS: [bool; 3] = [true, true, true];

#[test]
fn delay_and_stall_cells_are_pinned() {
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/..");
    let paper = Scenario::load(format!("{root}/scenarios/paper.toml")).expect("paper.toml");
    let start = Instant::now();
    let rows = delay_rows(&paper, &delay_cells(true), 2).expect("the sweep runs");
    eprintln!(
        "delay sweep: {} cells in {:.1} s",
        rows.len(),
        start.elapsed().as_secs_f64()
    );
    let got = verdicts(&rows);
    assert!(
        got == PINNED,
        "the delay sweep's verdicts moved; got:\n{}",
        got.iter()
            .map(|l| format!("    \"{l}\","))
            .collect::<Vec<_>>()
            .join("\n")
    );
    let s = delay_summary(&rows);
    assert_eq!(s.met(), PINNED_TARGETS, "{s:?}");
}
