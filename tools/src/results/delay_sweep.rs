//! The delay and stall sweep (issue 23): the paper scenario with a command
//! delay of the device (`[device] command_delay_periods`) and a plant stall
//! at mid-run (the fault simulation's `stall:N@TICK`,
//! [`crate::sim::run_with_faults`], as `fnnpid sim --faults` injects it), per
//! rate, surface and law; each cell's verdict, and the targets read from the
//! rows.
//!
//! **Run length and stall.** A cell runs [`DELAY_DURATION_S`] (5 s, the
//! envelope's length); the paper's slide runs from 1 s to 4 s. The stall
//! begins at [`STALL_AT_S`] (2.5 s, the middle of the run): the force has
//! settled (0.2-0.3 s on the paper surface) and the tip slides at its peak
//! speed (0.094 m/s), so the reference moves on while the plant stands
//! still; the controller holds its command, then (after
//! `runtime.stale_ticks`) sends the safe output, and the plant catches up
//! with the newest command. A stall after the slide, at rest, was tried
//! (the paper scenario cut to 7 s, `stall:25@5000` and `stall:100@5000`
//! against the same at 2500, PID and FNN-PID): contact is lost in both
//! (f_n 0, the tip 4-5 mm off x_cmd) and the force is back within
//! [`HOLD_BAND_N`] 0.08-0.10 s after the stall's end in both, so the
//! stall in the slide loses nothing and keeps the run at 5 s. Its end
//! plus [`RECOVER_AFTER_S`] (3.6 s at most) and the last
//! [`HOLD_WINDOW_S`] (4-5 s) both lie inside the run. Stalls are counted in
//! ticks at both rates (25 ticks: 25 ms at 1 kHz, 2.5 ms at 10 kHz).

use shared::scenario::ControllerKind;
use shared::{Scenario, ScenarioError};

use super::envelope::ENVELOPE_RATES;
use super::predict::{predict, Prediction};
use super::runs::run_parallel;
use super::{law_index, ResultsError, CONTROLLERS};
use crate::sim::{self, Fault, FaultSchedule};
use runfolder::metrics::Metrics;

/// Command delays (periods of `[device] command_delay_periods`) at each rate
/// of [`ENVELOPE_RATES`]: 1 kHz, 10 kHz.
pub const DELAY_PERIODS: [&[u32]; 2] = [&[0, 1, 2, 3], &[0, 5, 10]];
/// Plant stalls (ticks; 0: none) at [`STALL_AT_S`].
pub const STALL_TICKS: [u32; 3] = [0, 25, 100];
/// Run length of a cell (s).
pub const DELAY_DURATION_S: f64 = 5.0;
/// Where the stall begins (s): the middle of the run.
pub const STALL_AT_S: f64 = 2.5;
/// The force error a cell must hold (N).
pub const HOLD_BAND_N: f64 = 0.05;
/// Without a stall: the band is held over the last this many seconds.
pub const HOLD_WINDOW_S: f64 = 1.0;
/// With a stall: the band is held from this long after the stall's end to
/// the end of the run (s).
pub const RECOVER_AFTER_S: f64 = 1.0;
/// Stiffness of the stiff surface (N/m): ten times the paper's, the plate of
/// `scenarios/foam-plate.toml`, and between the envelope's 8.3e4 N/m (where
/// the fixed PID still settles at 1 kHz) and 2.9e5 N/m (where no law does
/// with a period of delay).
pub const STIFF_STIFFNESS: f64 = 1e5;

/// The surface of a delay cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DelaySurface {
    /// The paper scenario's own (1e4 N/m): the targets.
    Paper,
    /// [`STIFF_STIFFNESS`]: reported, not a target.
    Stiff,
}

impl DelaySurface {
    /// Both, in table order.
    pub const ALL: [DelaySurface; 2] = [DelaySurface::Paper, DelaySurface::Stiff];

    /// Name in the tables.
    pub fn name(self) -> &'static str {
        match self {
            DelaySurface::Paper => "paper",
            DelaySurface::Stiff => "stiff",
        }
    }
}

/// One cell of the delay sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DelayCell {
    /// Control period (s).
    pub period_s: f64,
    /// RK4 substeps.
    pub substeps: u32,
    /// `[device] command_delay_periods`.
    pub delay: u32,
    /// Plant stall at [`STALL_AT_S`] (ticks; 0: none).
    pub stall: u32,
    /// Surface.
    pub surface: DelaySurface,
}

impl DelayCell {
    /// Control rate (Hz), rounded.
    pub fn rate_hz(&self) -> f64 {
        (1.0 / self.period_s).round()
    }

    /// Ticks of `seconds` at this cell's period.
    fn ticks(&self, seconds: f64) -> u64 {
        (seconds / self.period_s).round() as u64
    }

    /// The tick the stall begins at.
    pub fn stall_tick(&self) -> u64 {
        self.ticks(STALL_AT_S)
    }

    /// The fault schedule of the cell: `stall:N@TICK`, or none.
    pub fn faults(&self) -> FaultSchedule {
        if self.stall == 0 {
            FaultSchedule::none()
        } else {
            FaultSchedule::none().with(self.stall_tick(), Fault::PlantStall(self.stall))
        }
    }

    /// The first tick of the window the band is judged over: the last
    /// [`HOLD_WINDOW_S`] without a stall, from [`RECOVER_AFTER_S`] after the
    /// stall's end with one.
    pub fn judged_from_tick(&self) -> u64 {
        if self.stall == 0 {
            self.ticks(DELAY_DURATION_S - HOLD_WINDOW_S)
        } else {
            self.stall_tick() + u64::from(self.stall) + self.ticks(RECOVER_AFTER_S)
        }
    }

    /// The cell without its stall: the cell of its prediction.
    pub fn unstalled(&self) -> DelayCell {
        DelayCell { stall: 0, ..*self }
    }
}

/// Every cell, in table order (rate, surface, delay, stall) when `full`;
/// else only the 1 kHz cells on the paper surface (the test's subset).
pub fn delay_cells(full: bool) -> Vec<DelayCell> {
    let mut out = Vec::new();
    for (r, &(period_s, substeps)) in ENVELOPE_RATES.iter().enumerate() {
        for surface in DelaySurface::ALL {
            for &delay in DELAY_PERIODS[r] {
                for &stall in &STALL_TICKS {
                    if full || (r == 0 && surface == DelaySurface::Paper) {
                        out.push(DelayCell {
                            period_s,
                            substeps,
                            delay,
                            stall,
                            surface,
                        });
                    }
                }
            }
        }
    }
    out
}

/// `base` (the paper scenario) changed to the cell: rate, substeps, run
/// length, command delay and surface stiffness (the stall is the cell's
/// [`DelayCell::faults`], not in the scenario).
pub fn delay_scenario(base: &Scenario, cell: &DelayCell) -> Result<Scenario, ScenarioError> {
    let mut spec = base.spec().clone();
    spec.timing.period_s = cell.period_s;
    spec.timing.substeps = cell.substeps;
    spec.timing.duration_s = DELAY_DURATION_S;
    spec.device.command_delay_periods = cell.delay;
    if cell.surface == DelaySurface::Stiff {
        spec.surface.stiffness = STIFF_STIFFNESS;
    }
    Scenario::from_spec(
        spec,
        &format!(
            "{} ({} Hz, {} surface, delay {})",
            base.name,
            cell.rate_hz(),
            cell.surface.name(),
            cell.delay
        ),
    )
}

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
    /// [`SWEEP_SETTLE_S`](crate::sim::SWEEP_SETTLE_S) ([`sim::passes`]).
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
    let (recs, counts) = sim::run_with_faults(&s, kind, &cell.faults()).map_err(|source| {
        ResultsError::Controller {
            case: s.name.clone(),
            source,
        }
    })?;
    let (bounded, _) = sim::bounded(&recs);
    let from = usize::try_from(cell.judged_from_tick()).unwrap_or(usize::MAX);
    let window = recs.get(from..).unwrap_or(&[]);
    let judged_err_n = if window.is_empty() {
        f64::INFINITY
    } else {
        window.iter().fold(0.0_f64, |m, r| {
            let e = (r.f_n - r.f_ref).abs();
            // A NaN error breaks the band.
            if e <= m {
                m
            } else if e.is_nan() {
                f64::INFINITY
            } else {
                e
            }
        })
    };
    let m = Metrics::compute(&recs, &s);
    Ok(DelayRun {
        outcome: counts.outcome(),
        bounded,
        settling_s: m.force_settling_s,
        judged_err_n,
        force_iae: m.force_iae,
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
        let (p, f) = (
            law_index(ControllerKind::Pid),
            law_index(ControllerKind::FnnPid),
        );
        let (ip, i_f) = (self.runs[p].force_iae, self.runs[f].force_iae);
        (self.pass(p) && self.pass(f) && ip > 0.0).then(|| i_f / ip)
    }
}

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

/// Runs every law on every cell of `cells` over `threads` threads, each
/// cell with the linearised model's predictions beside its runs.
pub fn delay_rows(
    paper: &Scenario,
    cells: &[DelayCell],
    threads: usize,
) -> Result<Vec<DelayRow>, ResultsError> {
    let jobs: Vec<(usize, ControllerKind)> = (0..cells.len())
        .flat_map(|i| CONTROLLERS.iter().map(move |&c| (i, c)))
        .collect();
    let runs = run_parallel(&jobs, threads, |&(i, c)| {
        run_delay_cell(paper, &cells[i], c)
    })
    .into_iter()
    .collect::<Result<Vec<_>, _>>()?;
    let n = CONTROLLERS.len();
    cells
        .iter()
        .zip(runs.chunks(n))
        .map(|(cell, runs)| {
            let sc = delay_scenario(paper, &cell.unstalled())?;
            Ok(DelayRow {
                cell: *cell,
                runs: runs.to_vec(),
                predictions: CONTROLLERS.iter().map(|&c| predict(&sc, c)).collect(),
                f_ref: paper.controller.force_setpoint,
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn windows_and_stalls_lie_inside_the_run() {
        for c in delay_cells(true) {
            let n = c.ticks(DELAY_DURATION_S);
            let from = c.judged_from_tick();
            assert!(from < n, "{}", delay_cell_label(&c));
            if c.stall > 0 {
                assert!(c.faults().check_run(n).is_ok());
                // The stall ends before the last second.
                assert!(from <= c.ticks(DELAY_DURATION_S - HOLD_WINDOW_S) + 1);
            } else {
                assert!(c.faults().is_empty());
            }
        }
        let c = delay_cells(false)[1];
        assert_eq!(
            (c.stall, c.stall_tick(), c.judged_from_tick()),
            (25, 2500, 3525)
        );
        assert_eq!(delay_cell_label(&c), "1 kHz paper delay 0 stall 25");
    }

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
