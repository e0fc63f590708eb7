//! The stiffness envelope sweep (docs/MODEL.md §21-§23): its cells
//! (stiffness × sensor noise × rate × surface × command delay), the scenario
//! of each, each law's run on it, and the targets read from the rows.

use shared::safety::Violation;
use shared::scenario::ControllerKind;
use shared::{Scenario, ScenarioError};

use super::predict::Prediction;
use super::runs::{cell_spec, controller_error, iae_ratio, law_runs, predictions};
use super::{law_index, ResultsError};
use runfolder::metrics::Metrics;

/// Stiffnesses of the envelope sweep (N/m): 2e3 … 1e6, log-spaced
/// (2e3·500^(i/5), rounded to two figures).
pub const ENVELOPE_STIFFNESS: [f64; 6] = [2e3, 6.9e3, 2.4e4, 8.3e4, 2.9e5, 1e6];
/// Sensor noise levels (N).
pub const ENVELOPE_NOISE: [f64; 2] = [0.0, 0.05];
/// Control periods (s) and their RK4 substeps: 1 kHz and 10 kHz.
pub const ENVELOPE_RATES: [(f64, u32); 2] = [(1e-3, 10), (1e-4, 4)];
/// Command delays (periods).
pub const ENVELOPE_DELAYS: [u32; 2] = [0, 1];
/// Run length of an envelope cell (s): settling is judged by
/// [`SWEEP_SETTLE_S`](sim::SWEEP_SETTLE_S), the trajectory ends at 4 s.
pub const ENVELOPE_DURATION_S: f64 = 5.0;
/// Tilt of the tilted surface against the believed one (degrees).
pub const ENVELOPE_TILT_DEG: f64 = 2.0;
/// Where the plate begins on the changing surface, as a fraction of the path
/// (the tip reaches it at about 2 s, a second before settling is judged).
pub const ENVELOPE_PLATE_AT: f64 = 0.25;
/// Stiffness ratio of the soft stretch of the changing surface.
pub const ENVELOPE_FOAM_RATIO: f64 = 5.0;

/// Target: the median FNN-PID / PID force IAE over the cells both pass is at
/// most this.
pub const ENVELOPE_IAE_RATIO_TARGET: f64 = 0.8;
/// Target, per rate of [`ENVELOPE_RATES`]: FNN-PID passes every noisy
/// (σ = `ENVELOPE_NOISE[1]`), flat, undelayed cell up to this stiffness (N/m).
pub const ENVELOPE_REACH_TARGETS: [f64; 2] = [2e5, 1e6];

/// The surface of an envelope cell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SurfaceCase {
    /// One material, where the controller believes it.
    Flat,
    /// Foam (k / [`ENVELOPE_FOAM_RATIO`]) up to [`ENVELOPE_PLATE_AT`] of the
    /// path, then the cell's k.
    Changing,
    /// Rotated [`ENVELOPE_TILT_DEG`] about the path start; the controller
    /// believes it flat.
    Tilted,
}

impl SurfaceCase {
    /// Name in the tables.
    pub fn name(self) -> String {
        match self {
            SurfaceCase::Flat => "flat".into(),
            SurfaceCase::Changing => "foam→plate".into(),
            SurfaceCase::Tilted => format!("tilted {ENVELOPE_TILT_DEG}°"),
        }
    }
}

/// The surface cases, in table order.
pub const SURFACE_CASES: [SurfaceCase; 3] = [
    SurfaceCase::Flat,
    SurfaceCase::Changing,
    SurfaceCase::Tilted,
];

/// One cell of the envelope sweep.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Cell {
    /// Surface stiffness (N/m; the plate's on the changing surface).
    pub stiffness: f64,
    /// Sensor noise (N).
    pub noise: f64,
    /// Control period (s).
    pub period_s: f64,
    /// RK4 substeps.
    pub substeps: u32,
    /// Surface case.
    pub surface: SurfaceCase,
    /// Command delay (periods).
    pub delay: u32,
}

impl Cell {
    /// Control rate (Hz), rounded.
    pub fn rate_hz(&self) -> f64 {
        (1.0 / self.period_s).round()
    }

    /// Flat surface, no command delay: the cells of the reach target and
    /// of the settling plot.
    pub fn flat_undelayed(&self) -> bool {
        self.surface == SurfaceCase::Flat && self.delay == 0
    }
}

/// Every cell, in table order (rate, delay, surface, noise, stiffness) when
/// `full`; else the reduced set the page test regenerates: every 1 kHz cell
/// and the 10 kHz cells at the two ends of the stiffness range.
pub fn envelope_cells(full: bool) -> Vec<Cell> {
    let mut out = Vec::new();
    for &(period_s, substeps) in &ENVELOPE_RATES {
        for &delay in &ENVELOPE_DELAYS {
            for &surface in &SURFACE_CASES {
                for &noise in &ENVELOPE_NOISE {
                    for &stiffness in &ENVELOPE_STIFFNESS {
                        let ends = stiffness == ENVELOPE_STIFFNESS[0]
                            || stiffness == ENVELOPE_STIFFNESS[ENVELOPE_STIFFNESS.len() - 1];
                        if full || period_s == ENVELOPE_RATES[0].0 || ends {
                            out.push(Cell {
                                stiffness,
                                noise,
                                period_s,
                                substeps,
                                surface,
                                delay,
                            });
                        }
                    }
                }
            }
        }
    }
    out
}

/// `base` (the paper scenario) changed to the cell.
pub fn cell_scenario(base: &Scenario, cell: &Cell) -> Result<Scenario, ScenarioError> {
    let mut spec = cell_spec(
        base,
        (cell.period_s, cell.substeps),
        ENVELOPE_DURATION_S,
        cell.delay,
    );
    spec.surface.stiffness = cell.stiffness;
    spec.sensor.noise_std = cell.noise;
    let n = base.surface.unit_normal();
    let t = [-n[1], n[0]];
    let (a, b) = (spec.trajectory.start, spec.trajectory.end);
    let s0 = t[0] * a[0] + t[1] * a[1];
    let s1 = t[0] * b[0] + t[1] * b[1];
    match cell.surface {
        SurfaceCase::Flat => {}
        SurfaceCase::Changing => {
            let foam = shared::scenario::SurfaceSegment {
                from: s0 + ENVELOPE_PLATE_AT * (s1 - s0),
                stiffness: cell.stiffness / ENVELOPE_FOAM_RATIO,
                damping: spec.surface.damping,
            };
            if s1 > s0 {
                // Moving towards larger t·p: the base material (before
                // ENVELOPE_PLATE_AT of the path) is the foam, the plate a
                // segment from there on.
                spec.surface.stiffness = foam.stiffness;
                spec.surface.segments = vec![shared::scenario::SurfaceSegment {
                    stiffness: cell.stiffness,
                    ..foam
                }];
            } else {
                spec.surface.segments = vec![foam];
            }
        }
        SurfaceCase::Tilted => {
            let (sn, cs) = ENVELOPE_TILT_DEG.to_radians().sin_cos();
            let m = [cs * n[0] - sn * n[1], sn * n[0] + cs * n[1]];
            spec.controller.model.surface_normal = Some(n);
            spec.surface.normal = m;
            spec.surface.offset = m[0] * a[0] + m[1] * a[1];
        }
    }
    Scenario::from_spec(
        spec,
        &format!(
            "{} (k = {}, noise = {}, {} Hz, {}, delay {})",
            base.name,
            cell.stiffness,
            cell.noise,
            cell.rate_hz(),
            cell.surface.name(),
            cell.delay
        ),
    )
}

/// One law on one cell.
#[derive(Debug, Clone, PartialEq)]
pub struct CellRun {
    /// Every value finite and the tip within `SWEEP_MAX_DEVIATION_M` of x_cmd.
    pub bounded: bool,
    /// Force settling time (s), if it settles.
    pub settling_s: Option<f64>,
    /// Force IAE (N·s).
    pub force_iae: f64,
    /// The safety envelope stopped the run (`[safety]`): a failed cell.
    pub stopped: Option<Violation>,
}

impl CellRun {
    /// Not stopped by the safety envelope, bounded and settled within
    /// [`SWEEP_SETTLE_S`](sim::SWEEP_SETTLE_S) ([`sim::passes`]).
    pub fn pass(&self) -> bool {
        self.stopped.is_none() && sim::passes(self.bounded, self.settling_s)
    }
}

/// Runs `kind` on a cell.
pub fn run_cell(
    base: &Scenario,
    cell: &Cell,
    kind: ControllerKind,
) -> Result<CellRun, ResultsError> {
    let s = cell_scenario(base, cell)?;
    let (recs, end) = sim::run_collect_checked(&s, kind).map_err(controller_error(&s.name))?;
    let (bounded, _) = sim::bounded(&recs);
    let m = Metrics::compute(&recs, &s);
    Ok(CellRun {
        bounded,
        settling_s: m.force_settling_s,
        force_iae: m.force_iae,
        stopped: end.stop,
    })
}

/// One envelope cell: the cell, each law's run and prediction
/// ([`CONTROLLERS`] order).
#[derive(Debug, Clone, PartialEq)]
pub struct EnvelopeRow {
    /// The cell.
    pub cell: Cell,
    /// The runs.
    pub runs: Vec<CellRun>,
    /// The linearised model's predictions.
    pub predictions: Vec<Prediction>,
}

impl EnvelopeRow {
    /// The run of `kind` (one of [`CONTROLLERS`]).
    pub fn run(&self, kind: ControllerKind) -> &CellRun {
        &self.runs[law_index(kind)]
    }

    /// FNN-PID / PID force IAE, when both pass (and the PID's IAE is positive).
    pub fn iae_ratio(&self) -> Option<f64> {
        let law = |kind| {
            let r = self.run(kind);
            (r.pass(), r.force_iae)
        };
        iae_ratio(law(ControllerKind::Pid), law(ControllerKind::FnnPid))
    }
}

/// The envelope's targets, read from its rows.
#[derive(Debug, Clone, PartialEq)]
pub struct EnvelopeSummary {
    /// The cells FNN-PID fails where the PID passes (their labels).
    pub lost: Vec<String>,
    /// Cells both pass.
    pub both: usize,
    /// Median FNN-PID / PID force IAE over the cells both pass.
    pub median_iae_ratio: Option<f64>,
    /// Per rate of [`ENVELOPE_RATES`], the largest stiffness up to which
    /// FNN-PID passes every noisy, flat, undelayed cell.
    pub reach: [Option<f64>; 2],
}

impl EnvelopeSummary {
    /// Whether each of the envelope's four targets is met, in the page's
    /// order: FNN-PID loses no cell the PID passes; the median force-IAE
    /// ratio is at most [`ENVELOPE_IAE_RATIO_TARGET`]; FNN-PID reaches
    /// [`ENVELOPE_REACH_TARGETS`] at each rate of [`ENVELOPE_RATES`].
    pub fn met(&self) -> [bool; 4] {
        let reached = |i: usize| self.reach[i].is_some_and(|k| k >= ENVELOPE_REACH_TARGETS[i]);
        [
            self.lost.is_empty(),
            self.median_iae_ratio
                .is_some_and(|m| m <= ENVELOPE_IAE_RATIO_TARGET),
            reached(0),
            reached(1),
        ]
    }
}

/// The envelope targets of `rows` ([`EnvelopeSummary`]).
pub fn envelope_summary(rows: &[EnvelopeRow]) -> EnvelopeSummary {
    let lost = rows
        .iter()
        .filter(|r| r.run(ControllerKind::Pid).pass() && !r.run(ControllerKind::FnnPid).pass())
        .map(|r| cell_label(&r.cell))
        .collect();
    let ratios: Vec<f64> = rows.iter().filter_map(EnvelopeRow::iae_ratio).collect();
    let mut reach = [None, None];
    for (slot, &(period, _)) in reach.iter_mut().zip(&ENVELOPE_RATES) {
        for &k in &ENVELOPE_STIFFNESS {
            let ok = rows
                .iter()
                .filter(|r| {
                    r.cell.period_s == period
                        && r.cell.stiffness == k
                        && r.cell.noise == ENVELOPE_NOISE[1]
                        && r.cell.flat_undelayed()
                })
                .all(|r| r.run(ControllerKind::FnnPid).pass());
            if ok {
                *slot = Some(k);
            } else {
                break;
            }
        }
    }
    EnvelopeSummary {
        lost,
        both: ratios.len(),
        median_iae_ratio: median(ratios),
        reach,
    }
}

pub(super) fn cell_label(c: &Cell) -> String {
    format!(
        "{} N/m, σ {} N, {} Hz, {}, delay {}",
        c.stiffness,
        c.noise,
        c.rate_hz(),
        c.surface.name(),
        c.delay
    )
}

/// The median of `v` (none when empty).
fn median(mut v: Vec<f64>) -> Option<f64> {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n == 0 {
        None
    } else if n % 2 == 1 {
        Some(v[n / 2])
    } else {
        Some(0.5 * (v[n / 2 - 1] + v[n / 2]))
    }
}

/// Runs every law on every cell of `cells` over `threads` threads, each
/// cell with the linearised model's predictions beside its runs.
pub fn envelope_rows(
    paper: &Scenario,
    cells: &[Cell],
    threads: usize,
) -> Result<Vec<EnvelopeRow>, ResultsError> {
    let runs = law_runs(cells, threads, |cell, c| run_cell(paper, cell, c))?;
    cells
        .iter()
        .zip(runs)
        .map(|(cell, runs)| {
            Ok(EnvelopeRow {
                cell: *cell,
                runs,
                predictions: predictions(&cell_scenario(paper, cell)?),
            })
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn each_envelope_target_can_be_missed() {
        let all_met = EnvelopeSummary {
            lost: Vec::new(),
            both: 3,
            median_iae_ratio: Some(ENVELOPE_IAE_RATIO_TARGET),
            reach: ENVELOPE_REACH_TARGETS.map(Some),
        };
        assert_eq!(all_met.met(), [true; 4]);
        let mut s = all_met.clone();
        s.lost.push("a cell".into());
        assert_eq!(s.met(), [false, true, true, true]);
        let mut s = all_met.clone();
        s.median_iae_ratio = Some(ENVELOPE_IAE_RATIO_TARGET * 1.01);
        assert_eq!(s.met(), [true, false, true, true]);
        s.median_iae_ratio = None;
        assert_eq!(s.met(), [true, false, true, true]);
        let mut s = all_met.clone();
        s.reach = [Some(ENVELOPE_REACH_TARGETS[0] / 2.0), None];
        assert_eq!(s.met(), [true, true, false, false]);
    }
}
