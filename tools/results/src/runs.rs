//! The runs behind the page: one closed-loop case in process with its
//! metrics, a pool that spreads independent runs over a few threads, and
//! what the envelope and the delay sweeps share: every law on every cell,
//! and a cell's scenario's rate, length and command delay.

use std::sync::atomic::{AtomicUsize, Ordering};

use controller::ControllerError;
use shared::safety::Violation;
use shared::scenario::{ControllerKind, ScenarioSpec};
use shared::Scenario;

use super::predict::{predict, Prediction};
use super::{ResultsError, CONTROLLERS};
use runfolder::metrics::Metrics;

/// Picks one metric of a run ([`Outcome::get`]).
pub type MetricOf = fn(&Metrics) -> Option<f64>;

/// One closed-loop run to make.
#[derive(Debug, Clone)]
pub struct Case {
    /// Name in tables and errors.
    pub name: String,
    /// The scenario.
    pub scenario: Scenario,
    /// The controller.
    pub kind: ControllerKind,
}

/// What one run gave.
#[derive(Debug, Clone)]
pub struct Outcome {
    /// The [`Metrics`] over the ticks run.
    pub metrics: Metrics,
    /// Ticks run.
    pub ticks: usize,
    /// The safety envelope stopped the run (`[safety]`): it fails every
    /// target ([`Outcome::get`]).
    pub stopped: Option<Violation>,
}

impl Outcome {
    /// The metric `metric` picks (`None` when it has none or it is not
    /// finite, as `summary.json` has it null, and for a run the safety
    /// envelope stopped: a stopped run meets no target).
    pub fn get(&self, metric: impl Fn(&Metrics) -> Option<f64>) -> Option<f64> {
        if self.stopped.is_some() {
            return None;
        }
        metric(&self.metrics).filter(|v| v.is_finite())
    }
}

/// Runs one case in process and computes its metrics.
pub fn run_case(case: &Case) -> Result<Outcome, ResultsError> {
    let mut ticks = Vec::with_capacity(usize::try_from(case.scenario.ticks()).unwrap_or(0));
    let (_, end) = sim::run_checked(&case.scenario, case.kind, |r| ticks.push(*r))
        .map_err(controller_error(&case.name))?;
    let metrics = Metrics::compute(&ticks, &case.scenario);
    Ok(Outcome {
        metrics,
        ticks: ticks.len(),
        stopped: end.stop,
    })
}

/// Applies `job` to every item over `threads` threads (at least one); the
/// results come back in item order.
pub fn run_parallel<T: Sync, R: Send>(
    items: &[T],
    threads: usize,
    job: impl Fn(&T) -> R + Sync,
) -> Vec<R> {
    let next = AtomicUsize::new(0);
    let mut done: Vec<(usize, R)> = std::thread::scope(|s| {
        let workers: Vec<_> = (0..threads.max(1))
            .map(|_| {
                s.spawn(|| {
                    let mut mine = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(item) = items.get(i) else { break };
                        mine.push((i, job(item)));
                    }
                    mine
                })
            })
            .collect();
        workers
            .into_iter()
            .flat_map(|w| match w.join() {
                Ok(v) => v,
                // A panicking run is a bug in a law or the plant: re-raise it.
                Err(p) => std::panic::resume_unwind(p),
            })
            .collect()
    });
    done.sort_by_key(|(i, _)| *i);
    done.into_iter().map(|(_, r)| r).collect()
}

/// The error of a controller that could not be built for case `case`.
pub(super) fn controller_error(case: &str) -> impl FnOnce(ControllerError) -> ResultsError + '_ {
    move |source| ResultsError::Controller {
        case: case.to_string(),
        source,
    }
}

/// Runs every law of [`CONTROLLERS`] on every cell of `cells` over
/// `threads` threads (`run` makes one run); per cell, its runs in
/// [`CONTROLLERS`] order. The first error, in cell and law order, wins.
pub(super) fn law_runs<C: Sync, R: Send + Clone>(
    cells: &[C],
    threads: usize,
    run: impl Fn(&C, ControllerKind) -> Result<R, ResultsError> + Sync,
) -> Result<Vec<Vec<R>>, ResultsError> {
    let jobs: Vec<(usize, ControllerKind)> = (0..cells.len())
        .flat_map(|i| CONTROLLERS.iter().map(move |&c| (i, c)))
        .collect();
    let runs = run_parallel(&jobs, threads, |&(i, c)| run(&cells[i], c))
        .into_iter()
        .collect::<Result<Vec<_>, _>>()?;
    Ok(runs.chunks(CONTROLLERS.len()).map(<[R]>::to_vec).collect())
}

/// The linearised model's prediction for each law of [`CONTROLLERS`] on
/// scenario `s`.
pub(super) fn predictions(s: &Scenario) -> Vec<Prediction> {
    CONTROLLERS.iter().map(|&c| predict(s, c)).collect()
}

/// `base` (the paper scenario)'s spec at a sweep cell's rate (`period_s`,
/// `substeps` RK4 substeps), run length `duration_s` and device command
/// delay `delay` (periods): what every envelope and delay cell changes.
pub(super) fn cell_spec(
    base: &Scenario,
    (period_s, substeps): (f64, u32),
    duration_s: f64,
    delay: u32,
) -> ScenarioSpec {
    let mut spec = base.spec().clone();
    spec.timing.period_s = period_s;
    spec.timing.substeps = substeps;
    spec.timing.duration_s = duration_s;
    spec.device.command_delay_periods = delay;
    spec
}

/// FNN-PID / PID force IAE, when both pass (each a run's pass and its force
/// IAE) and the PID's IAE is positive.
pub(super) fn iae_ratio(
    (pid_pass, pid_iae): (bool, f64),
    (fnn_pass, fnn_iae): (bool, f64),
) -> Option<f64> {
    (pid_pass && fnn_pass && pid_iae > 0.0).then(|| fnn_iae / pid_iae)
}
