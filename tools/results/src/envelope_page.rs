//! The stiffness envelope's section of the page (what was changed, the
//! targets, the per-law tally, one row per cell) and its settling-time plot.

use std::fmt::Write as _;
use std::path::Path;

use super::envelope::{
    envelope_summary, EnvelopeRow, SurfaceCase, ENVELOPE_DURATION_S, ENVELOPE_FOAM_RATIO,
    ENVELOPE_IAE_RATIO_TARGET, ENVELOPE_NOISE, ENVELOPE_PLATE_AT, ENVELOPE_RATES,
    ENVELOPE_REACH_TARGETS, ENVELOPE_TILT_DEG,
};
use super::{mark, percent, CONTROLLERS};
use report::table::{fmt_num, Table};
use runfolder::metrics::SETTLING_BAND;
use sim::{SWEEP_MAX_DEVIATION_M, SWEEP_SETTLE_S};

/// The envelope's every cell, beside the page (CSV: the page keeps its
/// targets and tally).
pub const ENVELOPE_CSV_FILE: &str = "results_envelope.csv";

/// File name of the settling-time plot, next to the page.
pub const SETTLING_PLOT: &str = "results_settling.png";

/// Control rate of a period of [`ENVELOPE_RATES`] (kHz), rounded.
fn khz(period_s: f64) -> f64 {
    (1e-3 / period_s).round()
}

/// Writes the envelope section for the scenario file `paper` (whose force
/// set-point is `f_ref`); the targets, the tally and the plot only when
/// `full` (they need every cell).
pub(super) fn section(
    md: &mut String,
    files: &mut Vec<(&'static str, String)>,
    paper: &Path,
    rows: &[EnvelopeRow],
    f_ref: f64,
    full: bool,
) {
    let [(p1, n1), (p2, n2)] = ENVELOPE_RATES;
    let _ = writeln!(md, "\n## Stiffness envelope\n");
    let _ = writeln!(
        md,
        "`{}` run for {ENVELOPE_DURATION_S} s with the stiffness \
         (N/m), the sensor noise σ (N), the rate ({} kHz: {n1} RK4 substeps; {} kHz: {n2}), \
         the surface (flat; {}: k/{ENVELOPE_FOAM_RATIO} for the first {} % \
         of the path, then k; {}: the plant's surface rotated {ENVELOPE_TILT_DEG}° \
         about the path start while the controller believes it flat) and the \
         command delay (periods) changed (`tools::results::cell_scenario`). A cell \
         passes when every value stays finite, the tip within {SWEEP_MAX_DEVIATION_M} m \
         of its reference, and the force settles within ±{} % by {SWEEP_SETTLE_S} s. \
         Entries: settling time (s), or FAIL. \"derived\" names the laws the \
         linearised normal-axis model (docs/MODEL.md §23, `tools::results::predict`) \
         puts outside their envelope, and why.\n",
        paper.display(),
        khz(p1),
        khz(p2),
        SurfaceCase::Changing.name(),
        percent(ENVELOPE_PLATE_AT),
        SurfaceCase::Tilted.name(),
        percent(SETTLING_BAND),
    );
    if full {
        targets(md, rows, f_ref);
    }
    let mut header: Vec<String> = ["rate (Hz)", "delay", "surface", "σ (N)", "k (N/m)"]
        .iter()
        .map(|s| (*s).to_string())
        .collect();
    header.extend(CONTROLLERS.iter().map(|k| k.name().to_string()));
    header.push("fnn/pid IAE".into());
    header.push("derived: outside".into());
    let mut t = Table::new(header);
    for r in rows {
        let c = &r.cell;
        let mut row = vec![
            c.rate_hz().to_string(),
            c.delay.to_string(),
            c.surface.name(),
            c.noise.to_string(),
            c.stiffness.to_string(),
        ];
        for run in &r.runs {
            row.push(if run.pass() {
                run.settling_s.map_or_else(String::new, fmt_num)
            } else if let Some(v) = &run.stopped {
                format!("FAIL stopped ({})", v.key)
            } else if !run.bounded {
                "FAIL unbounded".to_string()
            } else {
                run.settling_s.map_or_else(
                    || "FAIL never".to_string(),
                    |t| format!("FAIL {}", fmt_num(t)),
                )
            });
        }
        row.push(r.iae_ratio().map_or_else(|| "—".to_string(), fmt_num));
        let why: Vec<String> = CONTROLLERS
            .iter()
            .zip(&r.predictions)
            .filter_map(|(k, pr)| {
                pr.outside(c.noise, f_ref)
                    .map(|w| format!("{}: {w}", k.name()))
            })
            .collect();
        row.push(if why.is_empty() {
            "—".to_string()
        } else {
            why.join("; ")
        });
        t.row(row);
    }
    let _ = writeln!(
        md,
        "\nEvery cell, one row each: [results_envelope.csv](results_envelope.csv) (columns: {}).",
        t.header().join(", ")
    );
    files.push((ENVELOPE_CSV_FILE, t.to_csv()));
}

/// The envelope's targets, the per-law tally and the plot's caption.
fn targets(md: &mut String, rows: &[EnvelopeRow], f_ref: f64) {
    let s = envelope_summary(rows);
    let met = s.met();
    let pass = |i: usize| rows.iter().filter(|r| r.runs[i].pass()).count();
    let agree = |i: usize| {
        rows.iter()
            .filter(|r| r.predictions[i].outside(r.cell.noise, f_ref).is_none() == r.runs[i].pass())
            .count()
    };
    let _ = writeln!(md, "**Targets.**\n");
    let _ = writeln!(
        md,
        "* FNN-PID passes every cell the PID passes: {} ({} cells where it does not{}{}).",
        mark(met[0]),
        s.lost.len(),
        if s.lost.is_empty() { "" } else { ": " },
        s.lost.join("; ")
    );
    let med = s.median_iae_ratio;
    let _ = writeln!(
        md,
        "* Median FNN-PID / PID force IAE over the {} cells both pass: {} (target ≤ {ENVELOPE_IAE_RATIO_TARGET}): {}.",
        s.both,
        med.map_or_else(|| "—".to_string(), fmt_num),
        mark(met[1])
    );
    let show = |k: Option<f64>| k.map_or_else(|| "none".to_string(), |k| format!("{k} N/m"));
    let reached = |i: usize| {
        format!(
            "up to {} at {} kHz (target ≥ {:e} N/m): {}",
            show(s.reach[i]),
            khz(ENVELOPE_RATES[i].0),
            ENVELOPE_REACH_TARGETS[i],
            mark(met[2 + i])
        )
    };
    let _ = writeln!(
        md,
        "* σ = {} N, flat, no delay: FNN-PID settles by {SWEEP_SETTLE_S} s {}; {}.",
        ENVELOPE_NOISE[1],
        reached(0),
        reached(1),
    );
    let _ = writeln!(md);
    let mut t = Table::new([
        "law",
        "cells passed",
        "derived envelope agrees with the run",
    ]);
    for (i, kind) in CONTROLLERS.iter().enumerate() {
        t.row([
            kind.name().to_string(),
            format!("{} of {}", pass(i), rows.len()),
            format!("{} of {}", agree(i), rows.len()),
        ]);
    }
    md.push_str(&t.to_markdown());
    let _ = writeln!(
        md,
        "\n![settling time against stiffness]({SETTLING_PLOT})\n\n\
         Settling time against stiffness, flat surface, no delay (a missing point: the \
         run did not settle by {SWEEP_SETTLE_S} s).\n"
    );
}

/// Draws the settling-time plot of a full page: one line per law and rate,
/// flat surface, no delay, one panel per noise level.
pub fn draw_settling_plot(rows: &[EnvelopeRow], path: &Path) -> Result<(), report::ReportError> {
    use report::chart::{self, Line, Panel, Stroke};
    let mut panels = Vec::new();
    for &noise in &ENVELOPE_NOISE {
        let mut lines = Vec::new();
        for (ci, kind) in CONTROLLERS.iter().enumerate() {
            for (ri, &(period, _)) in ENVELOPE_RATES.iter().enumerate() {
                let points = rows
                    .iter()
                    .filter(|r| {
                        r.cell.period_s == period
                            && r.cell.noise == noise
                            && r.cell.flat_undelayed()
                    })
                    .filter_map(|r| {
                        let run = &r.runs[ci];
                        run.pass()
                            .then(|| (r.cell.stiffness.log10(), run.settling_s.unwrap_or(f64::NAN)))
                    })
                    .collect();
                lines.push(Line {
                    label: format!("{} {} kHz", kind.name(), khz(period)),
                    points,
                    color: chart::controller_color(kind.name(), ci),
                    stroke: if ri == 0 {
                        Stroke::Solid
                    } else {
                        Stroke::Dashed
                    },
                });
            }
        }
        panels.push(Panel {
            title: format!("sensor noise σ = {noise} N"),
            x_label: "log10 stiffness (N/m)".into(),
            y_label: "force settling time (s)".into(),
            lines,
            ..Panel::default()
        });
    }
    chart::draw(
        path,
        &format!(
            "Settling time (±{} %) against surface stiffness",
            percent(SETTLING_BAND)
        ),
        &panels,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rates_read_in_khz() {
        assert_eq!(khz(ENVELOPE_RATES[0].0), 1.0);
        assert_eq!(khz(ENVELOPE_RATES[1].0), 10.0);
        assert_eq!(format!("{:e}", ENVELOPE_REACH_TARGETS[0]), "2e5");
    }
}
