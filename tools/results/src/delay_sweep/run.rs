//! The delay sweep's runs: one law on one cell with its stall
//! ([`DelayRun`]: its outcome, the force error over the judged window) and a
//! cell's row of every law beside the linearised model's predictions.

use runfolder::metrics::Metrics;
use runfolder::record::TickRecord;
use shared::scenario::ControllerKind;
use shared::Scenario;

use super::{delay_scenario, DelayCell, HOLD_BAND_N};
use crate::predict::Prediction;
use crate::runs::{controller_error, iae_ratio, law_runs, predictions};
use crate::{law_index, ResultsError};

/// One law on one delay cell.
#[derive(Debug, Clone, PartialEq)]
pub struct DelayRun {
    /// How the run ended: `completed`, or the stop (`safe stop: …`, or the
    /// safety envelope's `safety envelope: …`) as `fnnpid sim` reports it.
    pub outcome: String,
    /// Every value finite and the tip within `SWEEP_MAX_DEVIATION_M` of x_cmd.
    pub bounded: bool,
    /// Force settling time (s), if it settles.
    pub settling_s: Option<f64>,
    /// Largest |f_n − f_ref| over the judged window (N; infinite for a value
    /// that is not a number, or an empty window).
    pub judged_err_n: f64,
    /// Force IAE over the run (N·s).
    pub force_iae: f64,
}

impl DelayRun {
    /// The run was not stopped.
    pub fn completed(&self) -> bool {
        self.outcome == "completed"
    }

    /// The force stayed within [`HOLD_BAND_N`] over the judged window.
    pub fn held(&self) -> bool {
        self.judged_err_n <= HOLD_BAND_N
    }

    /// The cell's verdict for a run with a stall of `stall` ticks: not
    /// stopped, bounded, and held; without a stall also settled by
    /// [`SWEEP_SETTLE_S`](sim::SWEEP_SETTLE_S) ([`sim::passes`]).
    pub fn pass(&self, stall: u32) -> bool {
        self.completed()
            && self.held()
            && if stall == 0 {
                sim::passes(self.bounded, self.settling_s)
            } else {
                self.bounded
            }
    }

    /// Why the run fails, first reason first (`None` when it passes).
    pub fn why_failed(&self, stall: u32) -> Option<String> {
        if !self.completed() {
            Some(self.outcome.clone())
        } else if !self.bounded {
            Some("unbounded".into())
        } else if stall == 0 && !sim::passes(true, self.settling_s) {
            Some("unsettled".into())
        } else if !self.held() {
            Some("out of band".into())
        } else {
            None
        }
    }
}

/// Runs `kind` on a delay cell with its stall.
pub fn run_delay_cell(
    base: &Scenario,
    cell: &DelayCell,
    kind: ControllerKind,
) -> Result<DelayRun, ResultsError> {
    let s = delay_scenario(base, cell)?;
    let (recs, counts) =
        sim::run_with_faults(&s, kind, &cell.faults()).map_err(controller_error(&s.name))?;
    let (bounded, _) = sim::bounded(&recs);
    let from = usize::try_from(cell.judged_from_tick()).unwrap_or(usize::MAX);
    let m = Metrics::compute(&recs, &s);
    Ok(DelayRun {
        outcome: counts.outcome(),
        bounded,
        settling_s: m.force_settling_s,
        judged_err_n: largest_error(recs.get(from..).unwrap_or(&[])),
        force_iae: m.force_iae,
    })
}

/// Largest |f_n − f_ref| over `window` (N): infinite for an empty window or
/// an error that is not a number (it breaks the band).
fn largest_error(window: &[TickRecord]) -> f64 {
    if window.is_empty() {
        return f64::INFINITY;
    }
    window.iter().fold(0.0_f64, |m, r| {
        let e = (r.f_n - r.f_ref).abs();
        if e <= m {
            m
        } else if e.is_nan() {
            f64::INFINITY
        } else {
            e
        }
    })
}

/// One delay cell: the cell, each law's run and the linearised model's
/// prediction ([`CONTROLLERS`] order).
#[derive(Debug, Clone, PartialEq)]
pub struct DelayRow {
    /// The cell.
    pub cell: DelayCell,
    /// The runs.
    pub runs: Vec<DelayRun>,
    /// The predictions (of the cell without its stall).
    pub predictions: Vec<Prediction>,
    /// The force set-point (N).
    pub f_ref: f64,
}

impl DelayRow {
    /// The run of `kind` (one of [`CONTROLLERS`]).
    pub fn run(&self, kind: ControllerKind) -> &DelayRun {
        &self.runs[law_index(kind)]
    }

    /// Whether the run of law `i` ([`CONTROLLERS`] order) passes.
    pub fn pass(&self, i: usize) -> bool {
        self.runs[i].pass(self.cell.stall)
    }

    /// Whether the model puts law `i` inside its envelope (stable, within
    /// travel; the cells are noise-free).
    pub fn predicted_inside(&self, i: usize) -> bool {
        self.predictions[i].outside(0.0, self.f_ref).is_none()
    }

    /// FNN-PID / PID force IAE, when both pass (and the PID's IAE is positive).
    pub fn iae_ratio(&self) -> Option<f64> {
        let law = |kind| {
            let i = law_index(kind);
            (self.pass(i), self.runs[i].force_iae)
        };
        iae_ratio(law(ControllerKind::Pid), law(ControllerKind::FnnPid))
    }
}

/// Runs every law on every cell of `cells` over `threads` threads, each
/// cell with the linearised model's predictions beside its runs.
pub fn delay_rows(
    paper: &Scenario,
    cells: &[DelayCell],
    threads: usize,
) -> Result<Vec<DelayRow>, ResultsError> {
    let runs = law_runs(cells, threads, |cell, c| run_delay_cell(paper, cell, c))?;
    cells
        .iter()
        .zip(runs)
        .map(|(cell, runs)| {
            let sc = delay_scenario(paper, &cell.unstalled())?;
            Ok(DelayRow {
                cell: *cell,
                runs,
                predictions: predictions(&sc),
                f_ref: paper.controller.force_setpoint,
            })
        })
        .collect()
}
