//! The runs behind the page: one closed-loop case in process with its
//! metrics, and a pool that spreads independent runs over a few threads.

use std::sync::atomic::{AtomicUsize, Ordering};

use shared::safety::Violation;
use shared::scenario::ControllerKind;
use shared::Scenario;

use super::ResultsError;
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
    let (_, end) = crate::sim::run_checked(&case.scenario, case.kind, |r| ticks.push(*r)).map_err(
        |source| ResultsError::Controller {
            case: case.name.clone(),
            source,
        },
    )?;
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
