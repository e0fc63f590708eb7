//! The paper's targets, checked against FNN-PID on the two default scenarios,
//! and their table.

use shared::scenario::ControllerKind;

use super::runs::MetricOf;
use super::{law_index, mark, percent, Outcome, CONTROLLERS};
use report::table::{fmt_num, Table};
use runfolder::metrics::SETTLING_BAND;

/// A target check: paper figure, target text, measured text, pass.
pub(super) struct Target {
    /// What is measured.
    pub metric: String,
    /// Which default scenario.
    pub scenario: &'static str,
    /// The paper's figure.
    pub paper: String,
    /// The rule.
    pub target: String,
    /// The value measured.
    pub measured: String,
    /// The rule holds.
    pub pass: bool,
}

/// A target "at most `limit`", its paper figure `paper`.
fn le(
    metric: &str,
    scenario: &'static str,
    paper: f64,
    unit: &str,
    measured: Option<f64>,
    limit: f64,
) -> Target {
    Target {
        metric: metric.to_string(),
        scenario,
        paper: format!("{paper} {unit}"),
        target: format!("≤ {limit} {unit}"),
        measured: measured
            .map_or_else(|| "never".to_string(), |v| format!("{} {unit}", fmt_num(v))),
        pass: measured.is_some_and(|v| v <= limit),
    }
}

/// The targets, from the default runs ([`CONTROLLERS`] on the paper
/// scenario, then on the disturbance scenario).
pub(super) fn paper_targets(main: &[Outcome]) -> Vec<Target> {
    let n = CONTROLLERS.len();
    let (fnn, pid) = (
        law_index(ControllerKind::FnnPid),
        law_index(ControllerKind::Pid),
    );
    let p_fnn = &main[fnn];
    let d_fnn = &main[n + fnn];
    let p_pid = &main[pid];

    let mut targets = vec![
        le(
            &format!("force settling (±{} %)", percent(SETTLING_BAND)),
            "paper",
            1.5,
            "s",
            p_fnn.get(|m| m.force_settling_s),
            1.5,
        ),
        le(
            "max force error, steady interval",
            "paper",
            0.22,
            "N",
            p_fnn.get(|m| m.force_max_err_n),
            0.22,
        ),
        le(
            "max tangential tracking error after 0.8 s",
            "paper",
            0.03,
            "mm",
            p_fnn.get(|m| m.track_tan_max_err_mm),
            0.03,
        ),
        le(
            "max normal tracking error after 0.8 s",
            "paper",
            0.03,
            "mm",
            p_fnn.get(|m| m.track_norm_max_err_mm),
            0.03,
        ),
        le(
            "re-convergence in x after the step",
            "disturbance",
            0.85,
            "s",
            d_fnn.get(|m| m.reconv_x_s),
            0.85,
        ),
        le(
            "re-convergence in y after the step",
            "disturbance",
            0.25,
            "s",
            d_fnn.get(|m| m.reconv_y_s),
            0.25,
        ),
    ];
    let rf = d_fnn.get(|m| m.reconv_force_s);
    targets.push(Target {
        metric: "force re-converges after the step".into(),
        scenario: "disturbance",
        paper: "yes".into(),
        target: "finite".into(),
        measured: rf.map_or_else(|| "never".into(), |v| format!("{} s", fmt_num(v))),
        pass: rf.is_some_and(f64::is_finite),
    });
    let iae: [(MetricOf, &str); 2] = [
        (|m| Some(m.force_iae), "force IAE"),
        (|m| Some(m.track_iae), "tracking IAE"),
    ];
    for (metric, what) in iae {
        let (a, b) = (p_fnn.get(metric), p_pid.get(metric));
        targets.push(Target {
            metric: format!("{what}: FNN-PID vs fixed-gain PID"),
            scenario: "paper",
            paper: "\"better\"".into(),
            target: "FNN-PID < PID".into(),
            measured: format!(
                "{} vs {}",
                a.map_or("—".into(), fmt_num),
                b.map_or("—".into(), fmt_num)
            ),
            pass: matches!((a, b), (Some(a), Some(b)) if a < b),
        });
    }
    targets
}

/// The targets' table.
pub(super) fn table(targets: &[Target]) -> String {
    let mut t = Table::new([
        "metric", "scenario", "paper", "target", "measured", "result",
    ]);
    for x in targets {
        t.row([
            x.metric.clone(),
            x.scenario.to_string(),
            x.paper.clone(),
            x.target.clone(),
            x.measured.clone(),
            mark(x.pass).to_string(),
        ]);
    }
    t.to_markdown()
}
