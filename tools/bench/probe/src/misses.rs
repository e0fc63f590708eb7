//! The late ticks of the rate sweep by cause: each row's from its runs'
//! `summary.json` `misses` (`fnnpid run` joins the controller's
//! `misses.csv` with what the machine did, `launch::misses`), and
//! bench.json's `misses` over the whole sweep.

use std::collections::BTreeMap;

use runfolder::{Cause, MissSummary};
use serde::{Deserialize, Serialize};

/// Late ticks by cause, pooled over runs.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct MissCauses {
    /// Rows of the runs' `misses.csv`.
    pub rows: u64,
    /// Rows put down to a cause.
    pub attributed: u64,
    /// `attributed / rows` (1 when there are none).
    #[serde(deserialize_with = "crate::nan::f64")]
    pub attributed_share: f64,
    /// Rows per cause.
    pub by_cause: BTreeMap<Cause, u64>,
}

impl MissCauses {
    /// The pool of `summaries`; `None` when there is none (no run wrote a
    /// `misses.csv`).
    pub fn of<'a>(summaries: impl IntoIterator<Item = &'a MissSummary>) -> Option<Self> {
        let mut any = false;
        let mut p = Self::default();
        for s in summaries {
            any = true;
            p.rows += s.rows;
            p.attributed += s.attributed;
            for (c, n) in &s.by_cause {
                *p.by_cause.entry(*c).or_default() += n;
            }
        }
        p.attributed_share = if p.rows == 0 {
            1.0
        } else {
            p.attributed as f64 / p.rows as f64
        };
        any.then_some(p)
    }

    /// The pool of pools (the sweep's rows).
    pub fn merge<'a>(pools: impl IntoIterator<Item = &'a MissCauses>) -> Option<Self> {
        let as_summaries: Vec<MissSummary> = pools
            .into_iter()
            .map(|p| MissSummary {
                rows: p.rows,
                attributed: p.attributed,
                by_cause: p.by_cause.clone(),
                ..MissSummary::default()
            })
            .collect();
        Self::of(&as_summaries)
    }

    /// "steal 3, preempted 1" (the causes by count, largest first).
    pub fn text(&self) -> String {
        let mut v: Vec<(&Cause, &u64)> = self.by_cause.iter().collect();
        v.sort_by(|a, b| b.1.cmp(a.1));
        v.iter()
            .map(|(c, n)| format!("{} {n}", c.name()))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn runs_pool_into_rows_and_rows_into_the_sweep() {
        let a = MissSummary::of([Cause::Steal, Cause::Unexplained]);
        let b = MissSummary::of([Cause::Steal, Cause::Compute]);
        let row = MissCauses::of([&a, &b]).unwrap();
        assert_eq!((row.rows, row.attributed), (4, 3));
        assert_eq!(row.text(), "steal 2, compute 1, unexplained 1");
        let empty = MissCauses::of([&MissSummary::of([])]).unwrap();
        let sweep = MissCauses::merge([&row, &empty]).unwrap();
        assert_eq!(sweep.attributed_share, 0.75);
        assert!(MissCauses::of([]).is_none());
    }
}
