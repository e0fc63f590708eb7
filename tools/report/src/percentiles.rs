//! Latency percentile distributions in the HdrHistogram style: latency against
//! percentile on a log-scaled "1/(1 − percentile)" axis, so 90 %, 99 %, 99.9 %,
//! 99.99 % sit one decade apart and the tail is as visible as the median.
//!
//! [`plot_percentiles`] takes plain (percentile, nanoseconds) points, so any
//! producer can use it: the run report (from `lateness.hgrm` or the `timing`
//! section of `summary.json`) and a benchmark comparing the controller with
//! cyclictest. Percentiles are in percent, `0 ≤ p ≤ 100`.

use std::path::Path;

use plotters::prelude::*;

use super::chart::{controller_color, draw_legend, legend_line, padded_range, plotted, PlotResult};
use super::ReportError;
use runfolder::Percentiles;

/// Draws one line per series of (percentile %, latency ns) points into `path`.
/// The y axis is in microseconds (milliseconds when the tail reaches 10 ms). A point at 100 % (the maximum) is drawn at
/// the right edge of the axis, one decade past the highest other percentile.
pub fn plot_percentiles(series: &[(&str, &[(f64, f64)])], path: &Path) -> Result<(), ReportError> {
    plot_percentiles_titled(series, "Latency by percentile", path)
}

/// [`plot_percentiles`] with a caption of the caller's choosing.
pub fn plot_percentiles_titled(
    series: &[(&str, &[(f64, f64)])],
    title: &str,
    path: &Path,
) -> Result<(), ReportError> {
    plotted(path, plot_inner(series, path, title))
}

/// x coordinate of a percentile: 1 / (1 − p/100), capped at `cap`.
fn x_of(p: f64, cap: f64) -> f64 {
    let rest = 1.0 - p / 100.0;
    if rest <= 1.0 / cap {
        cap
    } else {
        1.0 / rest
    }
}

/// Label of an x coordinate: the percentile it stands for.
fn label_of(x: f64) -> String {
    let p = 100.0 * (1.0 - 1.0 / x);
    if p <= 0.0 {
        "0%".to_string()
    } else {
        // Enough decimals to tell 99.9 from 99.99.
        let decimals = (-(100.0 - p).log10()).ceil().clamp(0.0, 6.0) as usize + 1;
        let s = format!("{p:.decimals$}");
        let s = s.trim_end_matches('0').trim_end_matches('.');
        format!("{s}%")
    }
}

fn plot_inner(series: &[(&str, &[(f64, f64)])], path: &Path, title: &str) -> PlotResult {
    // The axis reaches one decade past the highest finite percentile given.
    let top = series
        .iter()
        .flat_map(|(_, pts)| pts.iter())
        .filter(|(p, v)| p.is_finite() && v.is_finite() && *p < 100.0)
        .map(|(p, _)| x_of(*p, 1e9))
        .fold(10.0f64, f64::max);
    let cap = 10f64.powf(top.log10().ceil() + 1.0).min(1e9);
    // Microseconds, or milliseconds when the tail reaches 10 ms.
    let peak = series
        .iter()
        .flat_map(|(_, pts)| pts.iter().map(|q| q.1))
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max);
    let (scale, unit) = if peak >= 1e7 {
        (1e6, "ms")
    } else {
        (1e3, "µs")
    };
    let (_, y1) = padded_range(
        series
            .iter()
            .flat_map(|(_, pts)| pts.iter().map(|q| q.1 / scale))
            .chain(std::iter::once(0.0)),
    );
    let root = super::chart::canvas(path, (1000, 600));
    root.fill(&WHITE)?;
    let mut chart = ChartBuilder::on(&root)
        .caption(title, ("sans-serif", 24))
        .margin(15)
        .margin_right(45)
        .x_label_area_size(50)
        .y_label_area_size(80)
        .build_cartesian_2d((1.0..cap).log_scale(), 0.0..y1)?;
    chart
        .configure_mesh()
        .x_desc("percentile (log scale of 1/(1 − p))")
        .y_desc(format!("latency ({unit})"))
        .x_label_formatter(&|x| label_of(*x))
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .draw()?;
    for (i, (name, pts)) in series.iter().enumerate() {
        let color = controller_color(name, i);
        let mut line: Vec<(f64, f64)> = pts
            .iter()
            .filter(|(p, v)| p.is_finite() && v.is_finite())
            .map(|(p, v)| (x_of(*p, cap), v / scale))
            .collect();
        line.sort_by(|a, b| a.0.total_cmp(&b.0));
        chart
            .draw_series(LineSeries::new(line.iter().copied(), color.stroke_width(2)))?
            .label(*name)
            .legend(legend_line(color, 2));
        chart.draw_series(
            line.iter()
                .map(|&(x, y)| Circle::new((x, y), 3, color.filled())),
        )?;
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
    root.present()?;
    Ok(())
}

/// Parses an HdrHistogram percentile distribution (`.hgrm`, the text that
/// `outputPercentileDistribution` prints: `Value Percentile TotalCount
/// 1/(1-Percentile)` rows, percentile as a fraction). Values are taken as
/// nanoseconds. Returns (percent, ns) points; `None` if no row parses.
pub fn parse_hgrm(text: &str) -> Option<Vec<(f64, f64)>> {
    let mut out = Vec::new();
    for line in text.lines() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let mut cols = line.split_whitespace();
        let (Some(v), Some(p)) = (cols.next(), cols.next()) else {
            continue;
        };
        if let (Ok(v), Ok(p)) = (v.parse::<f64>(), p.parse::<f64>()) {
            if v.is_finite() && (0.0..=1.0).contains(&p) {
                out.push((p * 100.0, v));
            }
        }
    }
    (!out.is_empty()).then_some(out)
}

/// Points of one histogram of a `timing` section ([`Percentiles`], ns),
/// the maximum placed at 100 % (right edge).
pub fn from_timing(hist: &Percentiles) -> Vec<(f64, f64)> {
    let mut out: Vec<(f64, f64)> = hist.points().iter().map(|&(p, v)| (p, v as f64)).collect();
    out.push((100.0, hist.max as f64));
    out
}

/// Lateness percentiles of a run, from the richest source present: an
/// HdrHistogram interval log (`timing.hlog`, tag `lateness`), a percentile
/// distribution (`lateness.hgrm`), or the percentiles of `timing.lateness_ns`
/// in `summary.json`.
pub(crate) fn of_run(
    dir: &Path,
    summary: &runfolder::Summary,
    notes: &mut Vec<String>,
) -> Option<Vec<(f64, f64)>> {
    let hlog_path = dir.join(runfolder::TIMING_HLOG_FILE);
    if hlog_path.is_file() {
        match crate::hlog::read(&hlog_path, Some("lateness")) {
            Ok(Some(h)) => return Some(crate::hlog::percentile_points(&h)),
            Ok(None) => {}
            Err(e) => notes.push(e),
        }
    }
    if let Some(p) = std::fs::read_to_string(dir.join(runfolder::LATENESS_FILE))
        .ok()
        .and_then(|t| parse_hgrm(&t))
    {
        return Some(p);
    }
    summary.timing.as_ref().map(|t| from_timing(&t.lateness_ns))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_name_the_percentile() {
        let cases = [
            (1.0, "0%"),
            (10.0, "90%"),
            (100.0, "99%"),
            (1e3, "99.9%"),
            (1e4, "99.99%"),
        ];
        for (x, want) in cases {
            assert_eq!(label_of(x), want, "label_of({x})");
        }
    }

    #[test]
    fn hgrm_rows_parse() {
        let text = "       Value     Percentile TotalCount 1/(1-Percentile)\n\n\
                    1000.000 0.000000000000          1           1.00\n\
                    2000.000 0.900000000000         90          10.00\n\
                    #[Mean    =     1500.000, StdDeviation   =      500.000]\n";
        let pts = parse_hgrm(text).unwrap();
        assert_eq!(pts, vec![(0.0, 1000.0), (90.0, 2000.0)]);
        assert!(parse_hgrm("nothing here").is_none());
    }

    #[test]
    fn timing_section_gives_six_points() {
        let v = Percentiles {
            p50: 1,
            p90: 2,
            p99: 3,
            p999: 4,
            p9999: 5,
            max: 6,
        };
        let pts = from_timing(&v);
        assert_eq!(pts.len(), 6);
        assert_eq!((pts[3], pts[5]), ((99.9, 4.0), (100.0, 6.0)));
    }
}
