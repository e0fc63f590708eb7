//! The delay and stall sweep (issue 23): the paper scenario with a command
//! delay of the device (`[device] command_delay_periods`) and a plant stall
//! at mid-run (the fault simulation's `stall:N@TICK`,
//! [`sim::run_with_faults`], as `fnnpid sim --faults` injects it), per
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
//!
//! Its modules: `run` (one law on a cell, and a cell's row) and `summary`
//! (the targets read from the rows).

mod run;
mod summary;

use shared::{Scenario, ScenarioError};

use super::envelope::ENVELOPE_RATES;
use super::runs::cell_spec;
pub use run::{delay_rows, run_delay_cell, DelayRow, DelayRun};
use sim::{Fault, FaultSchedule};
pub use summary::{delay_cell_label, delay_summary, DelaySummary};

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
    let mut spec = cell_spec(
        base,
        (cell.period_s, cell.substeps),
        DELAY_DURATION_S,
        cell.delay,
    );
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
}
