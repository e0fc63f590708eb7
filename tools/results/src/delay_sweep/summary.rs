//! The delay sweep's targets, read from its rows ([`DelaySummary`]), and a
//! cell's label in their lists.

use super::{delay_cells, DelayCell, DelayRow, DelaySurface};
use crate::envelope::ENVELOPE_RATES;
use crate::CONTROLLERS;

/// A cell's label in the targets' lists: `1 kHz paper delay 2 stall 25`.
pub fn delay_cell_label(c: &DelayCell) -> String {
    format!(
        "{} kHz {} delay {} stall {}",
        (c.rate_hz() / 1e3).round(),
        c.surface.name(),
        c.delay,
        if c.stall == 0 {
            "none".to_string()
        } else {
            c.stall.to_string()
        }
    )
}

/// The delay sweep's targets, read from its rows.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DelaySummary {
    /// Per rate of [`ENVELOPE_RATES`]: the paper-surface runs (law: cell)
    /// that fail.
    pub failed: [Vec<String>; 2],
    /// Per rate: the paper-surface runs.
    pub runs: [usize; 2],
    /// Paper-surface cells both the PID and the FNN-PID pass.
    pub both: usize,
    /// ... of which those where the FNN-PID's force IAE is above the PID's.
    pub iae_worse: Vec<String>,
    /// Whether the sweep had every paper-surface cell (a full page).
    pub complete: bool,
}

impl DelaySummary {
    /// Whether each of the three targets is met, in the page's order: every
    /// law passes every paper-surface cell at 1 kHz; the same at 10 kHz;
    /// the FNN-PID's force IAE is at most the PID's in every paper-surface
    /// cell both pass.
    pub fn met(&self) -> [bool; 3] {
        [
            self.complete && self.failed[0].is_empty(),
            self.complete && self.failed[1].is_empty(),
            self.complete && self.iae_worse.is_empty(),
        ]
    }
}

/// The targets of `rows` ([`DelaySummary`]); `complete` only when `rows`
/// holds every paper-surface cell of [`delay_cells`]`(true)`.
pub fn delay_summary(rows: &[DelayRow]) -> DelaySummary {
    let mut s = DelaySummary::default();
    let paper = |r: &&DelayRow| r.cell.surface == DelaySurface::Paper;
    for r in rows.iter().filter(paper) {
        let rate = ENVELOPE_RATES
            .iter()
            .position(|&(p, _)| p == r.cell.period_s)
            .unwrap_or(0);
        for (i, kind) in CONTROLLERS.iter().enumerate() {
            s.runs[rate] += 1;
            if !r.pass(i) {
                s.failed[rate].push(format!("{kind}: {}", delay_cell_label(&r.cell)));
            }
        }
        if let Some(q) = r.iae_ratio() {
            s.both += 1;
            if q > 1.0 {
                s.iae_worse.push(delay_cell_label(&r.cell));
            }
        }
    }
    let want = delay_cells(true)
        .iter()
        .filter(|c| c.surface == DelaySurface::Paper)
        .count();
    s.complete = rows.iter().filter(paper).count() == want;
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_delay_target_can_be_missed() {
        let all = DelaySummary {
            complete: true,
            ..DelaySummary::default()
        };
        assert_eq!(all.met(), [true; 3]);
        let mut s = all.clone();
        s.failed[1].push("pid: x".into());
        assert_eq!(s.met(), [true, false, true]);
        let mut s = all.clone();
        s.iae_worse.push("x".into());
        assert_eq!(s.met(), [true, true, false]);
        assert_eq!(DelaySummary::default().met(), [false; 3]);
    }
}
