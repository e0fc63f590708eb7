//! A small line-chart layer over plotters: one PNG of one or more stacked
//! panels, each with titled axes (units in the label), a legend, optional
//! horizontal guide lines (set-point, tolerance band) and vertical markers
//! (disturbance onset). The figures of the paper are all built from it.

use std::path::Path;
use std::sync::Once;

use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::{register_font, FontStyle};

use super::ReportError;

/// The plots' one font, embedded (licence beside it in `tools/assets/fonts/`).
const SANS: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// A PNG canvas of `size` (px) at `path`, the embedded font registered: every
/// plot starts here.
pub fn canvas(path: &Path, size: (u32, u32)) -> DrawingArea<BitMapBackend<'_>, Shift> {
    embed_font();
    BitMapBackend::new(path, size).into_drawing_area()
}

/// Registers the embedded font as `sans-serif` (once per process), so text
/// needs no system font and no fontconfig.
pub fn embed_font() {
    static FONT: Once = Once::new();
    FONT.call_once(|| {
        // Fixed bytes, tested to parse and draw (`the_embedded_font_draws_text`);
        // were they refused, each plot would fail naming the missing font.
        let _ = register_font("sans-serif", FontStyle::Normal, SANS);
    });
}

/// How a line is drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Stroke {
    /// Solid, 2 px.
    Solid,
    /// Dashed, 1 px (references, guides).
    Dashed,
}

/// One plotted series.
#[derive(Debug, Clone)]
pub struct Line {
    /// Legend entry.
    pub label: String,
    /// (x, y) points; non-finite points are dropped.
    pub points: Vec<(f64, f64)>,
    /// Colour.
    pub color: RGBColor,
    /// Solid or dashed.
    pub stroke: Stroke,
}

/// A horizontal guide line across a panel.
#[derive(Debug, Clone)]
pub struct Guide {
    /// Legend entry (empty: none, for the second line of a band).
    pub label: String,
    /// y value.
    pub y: f64,
}

/// One chart: axes, lines, guides and markers.
#[derive(Debug, Clone, Default)]
pub struct Panel {
    /// Caption above the panel.
    pub title: String,
    /// x-axis label with unit.
    pub x_label: String,
    /// y-axis label with unit.
    pub y_label: String,
    /// The series.
    pub lines: Vec<Line>,
    /// Horizontal guides (drawn grey, dashed).
    pub guides: Vec<Guide>,
    /// Vertical markers at these x values, with their legend entry.
    pub markers: Vec<(f64, String)>,
}

/// Colour of a controller, the same in every figure.
/// `controller` may be a legend label such as `fnn-pid (run-3)`: its first
/// word decides.
pub fn controller_color(controller: &str, fallback_index: usize) -> RGBColor {
    match controller.split_whitespace().next().unwrap_or("") {
        "pid" => RGBColor(31, 119, 180),
        "fuzzy-pid" => RGBColor(255, 127, 14),
        "fnn-pid" => RGBColor(44, 160, 44),
        "none" => RGBColor(127, 127, 127),
        _ => {
            const MORE: [RGBColor; 5] = [
                RGBColor(214, 39, 40),
                RGBColor(148, 103, 189),
                RGBColor(140, 86, 75),
                RGBColor(227, 119, 194),
                RGBColor(23, 190, 207),
            ];
            MORE[fallback_index % MORE.len()]
        }
    }
}

/// An axis tick label for an axis spanning `span`: enough decimals to tell
/// neighbouring ticks apart, and no "-0.0".
pub fn tick_label(v: f64, span: f64) -> String {
    let decimals = if span > 0.0 && span.is_finite() {
        ((-span.log10()).floor() as i32 + 2).clamp(0, 12) as usize
    } else {
        2
    };
    let s = format!("{v:.decimals$}");
    if s.trim_start_matches('-')
        .bytes()
        .all(|c| c == b'0' || c == b'.')
    {
        "0".to_string()
    } else {
        s
    }
}

/// Colour of references and guides.
pub const REFERENCE: RGBColor = RGBColor(0, 0, 0);
const GUIDE: RGBColor = RGBColor(150, 150, 150);
const MARKER: RGBColor = RGBColor(200, 40, 40);

/// Pixel size of one panel.
const PANEL_W: u32 = 1000;
const PANEL_H: u32 = 420;

/// Draws `panels` stacked vertically into the PNG `path`, under `title`.
pub fn draw(path: &Path, title: &str, panels: &[Panel]) -> Result<(), ReportError> {
    plotted(path, draw_inner(path, title, panels))
}

/// What drawing with plotters gives: its backend's error, boxed.
pub type PlotResult = Result<(), Box<dyn std::error::Error + Send + Sync>>;

/// The result of drawing the PNG `path`, as a [`ReportError::Plot`] naming it.
pub fn plotted(path: &Path, drawn: PlotResult) -> Result<(), ReportError> {
    drawn.map_err(|e| ReportError::Plot {
        path: path.to_path_buf(),
        message: e.to_string(),
    })
}

fn draw_inner(path: &Path, title: &str, panels: &[Panel]) -> PlotResult {
    let rows = panels.len().max(1);
    let height = PANEL_H * rows as u32 + 50;
    let root = canvas(path, (PANEL_W, height));
    root.fill(&WHITE)?;
    let root = root.titled(title, ("sans-serif", 26))?;
    for (area, panel) in root.split_evenly((rows, 1)).iter().zip(panels) {
        draw_panel(area, panel)?;
    }
    root.present()?;
    Ok(())
}

/// The finite range of all values, padded by 5 % (and widened when flat).
pub fn padded_range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    let span = hi - lo;
    let pad = if span > 0.0 {
        0.05 * span
    } else {
        (0.05 * lo.abs()).max(1e-9)
    };
    (lo - pad, hi + pad)
}

fn draw_panel<DB: DrawingBackend>(
    area: &DrawingArea<DB, plotters::coord::Shift>,
    p: &Panel,
) -> PlotResult
where
    DB::ErrorType: 'static,
{
    let finite = |l: &Line| {
        l.points
            .iter()
            .copied()
            .filter(|(x, y)| x.is_finite() && y.is_finite())
            .collect::<Vec<_>>()
    };
    let lines: Vec<(&Line, Vec<(f64, f64)>)> = p.lines.iter().map(|l| (l, finite(l))).collect();
    let (x0, x1) = padded_range(lines.iter().flat_map(|(_, pts)| pts.iter().map(|q| q.0)));
    let (x0, x1) = if lines.iter().all(|(_, pts)| pts.is_empty()) {
        (0.0, 1.0)
    } else {
        // Time axes start where the data starts; no padding on x.
        let lo = lines
            .iter()
            .flat_map(|(_, v)| v.iter().map(|q| q.0))
            .fold(f64::INFINITY, f64::min);
        let hi = lines
            .iter()
            .flat_map(|(_, v)| v.iter().map(|q| q.0))
            .fold(f64::NEG_INFINITY, f64::max);
        if hi > lo {
            (lo, hi)
        } else {
            (x0, x1)
        }
    };
    // Guides far outside the data (a tolerance the runs are orders of magnitude
    // inside) would flatten the curves: they are left out and named in the
    // caption instead.
    let (d0, d1) = padded_range(lines.iter().flat_map(|(_, pts)| pts.iter().map(|q| q.1)));
    let span = d1 - d0;
    let (shown, off): (Vec<&Guide>, Vec<&Guide>) = p
        .guides
        .iter()
        .partition(|g| g.y >= d0 - 3.0 * span && g.y <= d1 + 3.0 * span);
    let (y0, y1) = padded_range(
        lines
            .iter()
            .flat_map(|(_, pts)| pts.iter().map(|q| q.1))
            .chain(shown.iter().map(|g| g.y)),
    );
    let off_labels: Vec<&str> = off
        .iter()
        .map(|g| g.label.as_str())
        .filter(|l| !l.is_empty())
        .collect();
    let caption = if off_labels.is_empty() {
        p.title.clone()
    } else {
        format!("{} — off scale: {}", p.title, off_labels.join(", "))
    };
    let mut chart = ChartBuilder::on(area)
        .caption(&caption, ("sans-serif", 20))
        .margin(12)
        .x_label_area_size(45)
        .y_label_area_size(80)
        .build_cartesian_2d(x0..x1, y0..y1)?;
    chart
        .configure_mesh()
        .x_desc(&p.x_label)
        .y_desc(&p.y_label)
        .x_label_formatter(&|v| tick_label(*v, x1 - x0))
        .y_label_formatter(&|v| tick_label(*v, y1 - y0))
        .label_style(("sans-serif", 15))
        .axis_desc_style(("sans-serif", 17))
        .light_line_style(WHITE.mix(0.0))
        .draw()?;

    for g in shown {
        let anno = chart.draw_series(DashedLineSeries::new(
            [(x0, g.y), (x1, g.y)],
            6,
            4,
            GUIDE.stroke_width(1),
        ))?;
        // Guides of one band share a legend entry: only labelled ones get one.
        if !g.label.is_empty() {
            anno.label(&g.label).legend(legend_line(GUIDE, 1));
        }
    }
    for (m, label) in &p.markers {
        chart
            .draw_series(LineSeries::new(
                [(*m, y0), (*m, y1)],
                MARKER.stroke_width(1),
            ))?
            .label(label)
            .legend(legend_line(MARKER, 1));
    }
    for (line, pts) in &lines {
        let color = line.color;
        let anno = match line.stroke {
            Stroke::Solid => {
                chart.draw_series(LineSeries::new(pts.iter().copied(), color.stroke_width(2)))?
            }
            Stroke::Dashed => chart.draw_series(DashedLineSeries::new(
                pts.iter().copied(),
                8,
                5,
                color.stroke_width(1),
            ))?,
        };
        anno.label(&line.label).legend(legend_line(color, 2));
    }
    draw_legend(&mut chart, SeriesLabelPosition::UpperRight)
}

/// A legend entry: a short line in `color`, `width` pixels thick.
pub fn legend_line(color: RGBColor, width: u32) -> impl Fn((i32, i32)) -> PathElement<(i32, i32)> {
    move |(x, y)| PathElement::new([(x, y), (x + 20, y)], color.stroke_width(width))
}

/// Draws the legend of `chart` at `position`, in the style of every report
/// chart.
pub fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> PlotResult
where
    DB::ErrorType: 'static,
{
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.85))
        .border_style(BLACK)
        .label_font(("sans-serif", 15))
        .draw()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_embedded_font_draws_text() {
        embed_font();
        let (w, h) = (240u32, 40u32);
        let mut buf = vec![255u8; (w * h * 3) as usize];
        {
            let area = BitMapBackend::with_buffer(&mut buf, (w, h)).into_drawing_area();
            let text = Text::new("Force F (N) −0.5 µs θ", (4, 8), ("sans-serif", 20));
            area.draw(&text).expect("text drawn with the embedded font");
            area.present().expect("present");
        }
        let inked = buf.chunks(3).filter(|px| px[0] < 128).count();
        assert!(inked > 200, "only {inked} dark pixels: no glyphs drawn");
    }

    #[test]
    fn tick_labels_fit_the_span_and_never_say_minus_zero() {
        assert_eq!(tick_label(-0.0, 1.0), "0");
        assert_eq!(tick_label(-1e-17, 0.4), "0");
        assert_eq!(tick_label(0.05, 0.44), "0.05");
        assert_eq!(tick_label(0.0001, 0.00035), "0.00010");
        assert_eq!(tick_label(10.0, 10.0), "10.0");
        assert_eq!(
            controller_color("fnn-pid (run 2)", 0),
            controller_color("fnn-pid", 3)
        );
    }
}
