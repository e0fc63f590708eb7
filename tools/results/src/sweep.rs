//! The robustness sweep (stiffness × force set-point × sensor noise, each
//! point [`sim::sweep_point`]): its runs and its section of the page.

use std::fmt::Write as _;
use std::path::Path;

use shared::scenario::ControllerKind;

use super::{law_index, percent, CONTROLLERS};
use report::table::{fmt_num, Table};
use runfolder::metrics::SETTLING_BAND;
use sim::{self, SweepRow, SWEEP_MAX_DEVIATION_M, SWEEP_SETTLE_S};

/// The sweep runs, point-major ([`sim::sweep_points`] order) and
/// controller-minor ([`CONTROLLERS`] order).
pub fn sweep_jobs() -> Vec<(f64, f64, f64, ControllerKind)> {
    sim::sweep_points()
        .into_iter()
        .flat_map(|(k, f, n)| CONTROLLERS.iter().map(move |&c| (k, f, n, c)))
        .collect()
}

/// What the sweep's section counted.
pub(super) struct Tally {
    /// Runs that failed.
    pub failed: usize,
    /// Runs.
    pub runs: usize,
}

/// Writes the sweep's section for the scenario file `paper`; `sweep` in
/// [`sweep_jobs`] order.
pub(super) fn section(md: &mut String, paper: &Path, sweep: &[SweepRow]) -> Tally {
    let n = CONTROLLERS.len();
    let _ = writeln!(md, "\n## Robustness sweep\n");
    let _ = writeln!(
        md,
        "`{}` with surface stiffness × force set-point × force-sensor noise (σ per \
         component) changed, each variant re-validated (`tools::sim::sweep_point`). \
         A run passes when it stays bounded (every value finite, the tip never \
         farther than {} m from its force-adjusted reference) and the force settles \
         within ±{} % by {} s. Cells: force settling time (s), or \"never\".\n",
        paper.display(),
        SWEEP_MAX_DEVIATION_M,
        percent(SETTLING_BAND),
        SWEEP_SETTLE_S
    );
    let mut header: Vec<String> = ["stiffness (N/m)", "set-point (N)", "noise σ (N)"]
        .iter()
        .map(|s| (*s).to_string())
        .collect();
    header.extend(
        CONTROLLERS
            .iter()
            .map(|k| format!("{} settling (s)", k.name())),
    );
    header.push("fnn-pid max force err (N)".into());
    header.push("fnn-pid max deviation (mm)".into());
    header.push("result".into());
    let mut t = Table::new(header);
    let mut failed = 0;
    let mut fnn_failed = 0;
    for point in sweep.chunks(n) {
        let Some(first) = point.first() else { continue };
        let mut row = vec![
            first.stiffness.to_string(),
            first.setpoint.to_string(),
            first.noise.to_string(),
        ];
        let mut row_fail = Vec::new();
        for r in point {
            if !r.ok() {
                failed += 1;
                if r.controller == ControllerKind::FnnPid.name() {
                    fnn_failed += 1;
                }
                row_fail.push(r.controller.clone());
            }
            let mut cell = r
                .metrics
                .force_settling_s
                .map_or_else(|| "never".to_string(), fmt_num);
            if !r.bounded {
                cell.push_str(" (unbounded)");
            }
            if let Some(v) = &r.stopped {
                cell.push_str(&format!(" (stopped: {})", v.key));
            }
            row.push(cell);
        }
        let f = &point[law_index(ControllerKind::FnnPid).min(point.len() - 1)];
        row.push(
            f.metrics
                .force_max_err_n
                .map_or_else(|| "—".to_string(), fmt_num),
        );
        row.push(fmt_num(1e3 * f.max_deviation_m));
        row.push(if row_fail.is_empty() {
            "pass".to_string()
        } else {
            format!("FAIL: {}", row_fail.join(", "))
        });
        t.row(row);
    }
    let runs = sweep.len();
    let points = runs / n.max(1);
    let _ = writeln!(
        md,
        "**{} of {runs} runs pass; FNN-PID: {} of {points}.**\n",
        runs - failed,
        points - fnn_failed,
    );
    md.push_str(&t.to_markdown());
    Tally { failed, runs }
}
