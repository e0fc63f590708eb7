//! The delay and stall sweep's section of the page (what was changed, the
//! targets, the per-law tally, one row per cell) and its map
//! (`results_delay.png`: every run's verdict and judged force error).

use std::fmt::Write as _;
use std::path::Path;

use super::delay_sweep::{
    delay_summary, DelayRow, DelayRun, DelaySurface, DELAY_DURATION_S, DELAY_PERIODS, HOLD_BAND_N,
    HOLD_WINDOW_S, RECOVER_AFTER_S, STALL_AT_S, STALL_TICKS, STIFF_STIFFNESS,
};
use super::envelope::ENVELOPE_RATES;
use super::{mark, percent, CONTROLLERS};
use report::table::{fmt_num, Table};
use runfolder::metrics::SETTLING_BAND;
use sim::{SWEEP_MAX_DEVIATION_M, SWEEP_SETTLE_S};

/// The delay and stall sweep's every cell, beside the page (CSV).
pub const DELAY_CSV_FILE: &str = "results_delay.csv";

/// File name of the delay sweep's map, next to the page.
pub const DELAY_PLOT: &str = "results_delay.png";

/// Control rate of a period of [`ENVELOPE_RATES`] (kHz), rounded.
fn khz(period_s: f64) -> f64 {
    (1e-3 / period_s).round()
}

/// A stall as the table writes it.
fn stall_name(stall: u32) -> String {
    if stall == 0 {
        "none".into()
    } else {
        format!("{stall} ticks")
    }
}

/// The delays of rate `i` as the text writes them: `0–3`, `0, 5, 10`.
fn delays_text(i: usize) -> String {
    let d = DELAY_PERIODS[i];
    let consecutive = d.windows(2).all(|w| w[1] == w[0] + 1);
    match (d.first(), d.last()) {
        (Some(a), Some(b)) if consecutive && d.len() > 2 => format!("{a}–{b}"),
        _ => d.iter().map(u32::to_string).collect::<Vec<_>>().join(", "),
    }
}

/// Writes the delay sweep's section for the scenario file `paper` (whose
/// surface stiffness is `k_paper`); the targets, the tally and the map only
/// when `full` (they need every cell).
pub(super) fn section(
    md: &mut String,
    files: &mut Vec<(&'static str, String)>,
    paper: &Path,
    rows: &[DelayRow],
    k_paper: f64,
    full: bool,
) {
    let [(p1, n1), (p2, n2)] = ENVELOPE_RATES;
    let stalls: Vec<String> = STALL_TICKS
        .iter()
        .filter(|s| **s > 0)
        .map(u32::to_string)
        .collect();
    let _ = writeln!(md, "\n## Delay and stall\n");
    let _ = writeln!(
        md,
        "`{}` run for {DELAY_DURATION_S} s with the rate ({} kHz: {n1} RK4 substeps; \
         {} kHz: {n2}), the surface (paper: its own {k_paper} N/m; stiff: \
         {STIFF_STIFFNESS} N/m) and the device's command delay \
         (`[device] command_delay_periods`: {} periods at {} kHz, {} at {} kHz; \
         the loop delay is one period more) changed (`tools::results::delay_scenario`), \
         and a plant stall of {} ticks injected at {STALL_AT_S} s (`stall:N@TICK` of \
         the fault simulation, as `fnnpid sim --faults` injects it): the middle of \
         the run, after the force has settled, in the slide (1 s to 4 s) at its \
         peak speed, so the reference moves on while the plant stands still. A \
         run passes when \
         it is not stopped (the controller's safe stop, the safety envelope), \
         stays bounded (every value finite, the tip within {SWEEP_MAX_DEVIATION_M} m \
         of its reference) and, without a stall, settles within ±{} % by \
         {SWEEP_SETTLE_S} s and holds |f_n − f_ref| ≤ {HOLD_BAND_N} N over the last \
         {HOLD_WINDOW_S} s; with a stall, holds ≤ {HOLD_BAND_N} N from \
         {RECOVER_AFTER_S} s after the stall's end to the end of the run. Entries: \
         pass or FAIL (why: the stop, unbounded, unsettled, out of band), the \
         largest force error over the judged window (N), the force IAE (N·s). \
         \"predicted\" is the linearised model (docs/MODEL.md §23 and \"Delay in \
         the linearised model\", `tools::results::predict`) of the cell without \
         its stall, per law: stable (its spectral radius ρ), or why it is \
         outside.\n",
        paper.display(),
        khz(p1),
        khz(p2),
        delays_text(0),
        khz(p1),
        delays_text(1),
        khz(p2),
        stalls.join(" or "),
        percent(SETTLING_BAND),
    );
    if full {
        targets(md, rows);
    }
    let mut header: Vec<String> = ["rate (Hz)", "surface", "delay", "stall"]
        .iter()
        .map(|s| (*s).to_string())
        .collect();
    header.extend(CONTROLLERS.iter().map(|k| k.name().to_string()));
    header.push("fnn/pid IAE".into());
    header.push(format!(
        "predicted ({})",
        CONTROLLERS.map(|k| k.name()).join(" / ")
    ));
    let mut t = Table::new(header);
    for r in rows {
        let c = &r.cell;
        let mut row = vec![
            c.rate_hz().to_string(),
            c.surface.name().to_string(),
            c.delay.to_string(),
            stall_name(c.stall),
        ];
        row.extend(r.runs.iter().map(|run| entry(run, c.stall)));
        row.push(r.iae_ratio().map_or_else(|| "—".to_string(), fmt_num));
        let predicted: Vec<String> = r
            .predictions
            .iter()
            .map(|p| {
                p.outside(0.0, r.f_ref)
                    .unwrap_or_else(|| format!("stable (ρ = {:.3})", p.radius))
            })
            .collect();
        row.push(predicted.join(" / "));
        t.row(row);
    }
    let _ = writeln!(
        md,
        "\nEvery cell, one row each: [results_delay.csv](results_delay.csv) (columns: {}).",
        t.header().join(", ")
    );
    files.push((DELAY_CSV_FILE, t.to_csv()));
}

/// One law's entry in the table.
fn entry(run: &DelayRun, stall: u32) -> String {
    let verdict = match run.why_failed(stall) {
        None => "pass".to_string(),
        Some(why) => format!("FAIL ({why})"),
    };
    format!(
        "{verdict}, {} N, {} N·s",
        fmt_num(run.judged_err_n),
        fmt_num(run.force_iae)
    )
}

/// The delay sweep's targets, the per-law tally and the map's caption.
fn targets(md: &mut String, rows: &[DelayRow]) {
    let s = delay_summary(rows);
    let met = s.met();
    let _ = writeln!(
        md,
        "**Targets** (paper surface; the stiff surface is reported, not a target).\n"
    );
    for (i, &(period, _)) in ENVELOPE_RATES.iter().enumerate() {
        let failed = &s.failed[i];
        let _ = writeln!(
            md,
            "* Every law passes every cell at {} kHz, delay {}, with and without a stall: \
             {} ({} of {} runs fail{}{}).",
            khz(period),
            delays_text(i),
            mark(met[i]),
            failed.len(),
            s.runs[i],
            if failed.is_empty() { "" } else { ": " },
            failed.join("; ")
        );
    }
    let _ = writeln!(
        md,
        "* FNN-PID's force IAE is at most the PID's in every cell both pass: {} \
         ({} of {} cells where it is above{}{}).",
        mark(met[2]),
        s.iae_worse.len(),
        s.both,
        if s.iae_worse.is_empty() { "" } else { ": " },
        s.iae_worse.join("; ")
    );
    let _ = writeln!(md);
    let mut t = Table::new([
        "law",
        "paper cells passed",
        "stiff cells passed",
        "predicted stable = passes without a stall",
    ]);
    let on = |surface: DelaySurface| rows.iter().filter(move |r| r.cell.surface == surface);
    let unstalled = || rows.iter().filter(|r| r.cell.stall == 0);
    for (i, kind) in CONTROLLERS.iter().enumerate() {
        let passed = |surface| on(surface).filter(|r| r.pass(i)).count();
        let agree = unstalled()
            .filter(|r| r.predicted_inside(i) == r.pass(i))
            .count();
        t.row([
            kind.name().to_string(),
            format!(
                "{} of {}",
                passed(DelaySurface::Paper),
                on(DelaySurface::Paper).count()
            ),
            format!(
                "{} of {}",
                passed(DelaySurface::Stiff),
                on(DelaySurface::Stiff).count()
            ),
            format!("{agree} of {}", unstalled().count()),
        ]);
    }
    md.push_str(&t.to_markdown());
    let _ = writeln!(
        md,
        "\n![delay and stall: verdict and force error per run]({DELAY_PLOT})\n\n\
         Every run: green passes, red fails, grey was stopped; the number is the \
         largest force error (N) over the judged window (the last {HOLD_WINDOW_S} s, \
         or from {RECOVER_AFTER_S} s after the stall's end).\n"
    );
}

/// A force error as the map writes it: three figures, short.
fn map_number(v: f64) -> String {
    if !v.is_finite() {
        "∞".into()
    } else if v >= 1.0 {
        format!("{v:.1}")
    } else if v >= 0.01 {
        format!("{v:.3}")
    } else {
        format!("{v:.1e}")
    }
}

/// Draws the delay sweep's map of a full page: one column per rate and
/// delay, one row per surface, stall and law; each run's verdict as its
/// colour and its judged force error as its text.
pub fn draw_delay_plot(rows: &[DelayRow], path: &Path) -> Result<(), report::ReportError> {
    report::chart::plotted(path, draw_map(rows, path))
}

fn draw_map(rows: &[DelayRow], path: &Path) -> report::chart::PlotResult {
    use plotters::prelude::*;
    use plotters::style::text_anchor::{HPos, Pos, VPos};

    const LABEL_W: i32 = 250;
    const CELL_W: i32 = 130;
    const ROW_H: i32 = 24;
    const TOP: i32 = 100;
    const GROUP_GAP: i32 = 14;
    const STALL_GAP: i32 = 5;
    const PASS: RGBColor = RGBColor(170, 222, 170);
    const FAIL: RGBColor = RGBColor(240, 140, 125);
    const FAIL_FAR: RGBColor = RGBColor(205, 60, 50);
    const STOPPED: RGBColor = RGBColor(185, 185, 185);

    let columns: Vec<(usize, u32)> = DELAY_PERIODS
        .iter()
        .enumerate()
        .flat_map(|(r, ds)| ds.iter().map(move |&d| (r, d)))
        .collect();
    let n_rows = DelaySurface::ALL.len() * STALL_TICKS.len() * CONTROLLERS.len();
    let width = LABEL_W + CELL_W * columns.len() as i32 + 20;
    let height = TOP
        + ROW_H * n_rows as i32
        + GROUP_GAP * (DelaySurface::ALL.len() as i32 - 1)
        + STALL_GAP * (DelaySurface::ALL.len() * (STALL_TICKS.len() - 1)) as i32
        + 70;
    let root = report::chart::canvas(path, (width as u32, height as u32));
    root.fill(&WHITE)?;
    let font = |size: f64| ("sans-serif", size).into_font();
    let centred = |size: f64| {
        font(size)
            .color(&BLACK)
            .pos(Pos::new(HPos::Center, VPos::Center))
    };
    let left = |size: f64| {
        font(size)
            .color(&BLACK)
            .pos(Pos::new(HPos::Left, VPos::Center))
    };
    root.draw(&Text::new(
        format!("Delay and stall: verdict and force error (N) per run, band {HOLD_BAND_N} N"),
        (width / 2, 20),
        centred(24.0),
    ))?;
    // Column headers: the rate over its delays.
    for (r, &(period, _)) in ENVELOPE_RATES.iter().enumerate() {
        let first = columns.iter().position(|c| c.0 == r).unwrap_or(0) as i32;
        let n = DELAY_PERIODS[r].len() as i32;
        let x0 = LABEL_W + CELL_W * first;
        root.draw(&Text::new(
            format!("{} kHz", khz(period)),
            (x0 + CELL_W * n / 2, 52),
            centred(18.0),
        ))?;
        root.draw(&PathElement::new(
            vec![(x0 + 6, 64), (x0 + CELL_W * n - 6, 64)],
            BLACK.stroke_width(1),
        ))?;
    }
    for (j, &(_, d)) in columns.iter().enumerate() {
        root.draw(&Text::new(
            format!("delay {d}"),
            (LABEL_W + CELL_W * j as i32 + CELL_W / 2, 82),
            centred(15.0),
        ))?;
    }
    let mut y = TOP;
    for (si, surface) in DelaySurface::ALL.iter().enumerate() {
        if si > 0 {
            y += GROUP_GAP;
        }
        for (ti, &stall) in STALL_TICKS.iter().enumerate() {
            if ti > 0 {
                y += STALL_GAP;
            }
            for (li, kind) in CONTROLLERS.iter().enumerate() {
                root.draw(&Text::new(
                    format!(
                        "{}, stall {}, {}",
                        surface.name(),
                        stall_name(stall),
                        kind.name()
                    ),
                    (8, y + ROW_H / 2),
                    left(14.0),
                ))?;
                for (j, &(r, d)) in columns.iter().enumerate() {
                    let x = LABEL_W + CELL_W * j as i32;
                    let row = rows.iter().find(|row| {
                        let c = &row.cell;
                        c.period_s == ENVELOPE_RATES[r].0
                            && c.delay == d
                            && c.stall == stall
                            && c.surface == *surface
                    });
                    let (color, text) = match row {
                        None => (WHITE, "—".to_string()),
                        Some(row) => {
                            let run = &row.runs[li];
                            let text = map_number(run.judged_err_n);
                            if !run.completed() {
                                (STOPPED, format!("stop, {text}"))
                            } else if row.pass(li) {
                                (PASS, text)
                            } else if run.judged_err_n > 1.0 || !run.bounded {
                                (FAIL_FAR, text)
                            } else {
                                (FAIL, text)
                            }
                        }
                    };
                    root.draw(&Rectangle::new(
                        [(x + 1, y + 1), (x + CELL_W - 1, y + ROW_H - 1)],
                        color.filled(),
                    ))?;
                    root.draw(&Text::new(
                        text,
                        (x + CELL_W / 2, y + ROW_H / 2),
                        centred(13.0),
                    ))?;
                }
                y += ROW_H;
            }
        }
    }
    // Legend.
    let y = y + 25;
    let mut x = LABEL_W;
    for (color, label) in [
        (PASS, "pass"),
        (FAIL, "fail, error ≤ 1 N"),
        (FAIL_FAR, "fail, error > 1 N or unbounded"),
        (STOPPED, "stopped (safe stop, safety envelope)"),
    ] {
        root.draw(&Rectangle::new(
            [(x, y - 9), (x + 28, y + 9)],
            color.filled(),
        ))?;
        root.draw(&Text::new(label, (x + 36, y), left(14.0)))?;
        x += 56 + 7 * label.chars().count() as i32;
    }
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn delays_read_as_a_range_or_a_list() {
        assert_eq!(delays_text(0), "0–3");
        assert_eq!(delays_text(1), "0, 5, 10");
    }

    #[test]
    fn map_numbers_are_short() {
        assert_eq!(map_number(27.104), "27.1");
        assert_eq!(map_number(0.01256), "0.013");
        assert_eq!(map_number(8.845e-5), "8.8e-5");
        assert_eq!(map_number(f64::INFINITY), "∞");
    }
}
