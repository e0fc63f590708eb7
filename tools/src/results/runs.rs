//! The runs behind the page: one closed-loop case in process with its
//! metrics, and a pool that spreads independent runs over a few threads.

use std::sync::atomic::{AtomicUsize, Ordering};

use serde_json::Value;
use shared::safety::Violation;
use shared::scenario::ControllerKind;
use shared::Scenario;

use super::ResultsError;
use runfolder::metrics::Metrics;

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
    /// [`Metrics`] as JSON (keys of `summary.json` → `metrics`), over the
    /// ticks run.
    pub metrics: Value,
    /// Ticks run.
    pub ticks: usize,
    /// The safety envelope stopped the run (`[safety]`): it fails every
    /// target ([`Outcome::get`]).
    pub stopped: Option<Violation>,
}

impl Outcome {
    /// A metric as a number (`None` when absent or null, and for a run the
    /// safety envelope stopped: a stopped run meets no target).
    pub fn get(&self, key: &str) -> Option<f64> {
        if self.stopped.is_some() {
            return None;
        }
        self.metrics.get(key).and_then(Value::as_f64)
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
        // Serializing a struct of numbers cannot fail; Null keeps the page going.
        metrics: serde_json::to_value(&metrics).unwrap_or(Value::Null),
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
