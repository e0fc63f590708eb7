//! The fuzzy gain-correction surfaces ΔKp, ΔKi, ΔKd over the (e, ec) universe
//! [−3, 3]² (the paper's Figure 6): a CSV of the grid, heat maps with a colour
//! bar, and a 3-D wire-frame view of each surface.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use plotters::prelude::*;

use super::chart::{plotted, tick_label, PlotResult};
use super::ReportError;

/// Half-width of the fuzzy input universe.
pub const UNIVERSE: f64 = 3.0;

/// The three outputs: CSV column, title with universe.
pub const OUTPUTS: [(&str, &str); 3] = [
    ("dkp", "ΔKp (universe ±0.3)"),
    ("dki", "ΔKi (universe ±0.06)"),
    ("dkd", "ΔKd (universe ±3)"),
];

/// The surfaces sampled on an `n × n` grid: rows of `[e, ec, dkp, dki, dkd]`,
/// `e` varying slowest.
#[derive(Debug, Clone, PartialEq)]
pub struct Grid {
    /// Points per axis.
    pub n: usize,
    /// `n²` rows.
    pub rows: Vec<[f64; 5]>,
}

impl Grid {
    /// Samples `infer(e, ec) -> [ΔKp, ΔKi, ΔKd]` on `n ≥ 2` evenly spaced
    /// points per axis from −3 to 3 (ends included).
    pub fn sample(n: usize, infer: impl Fn(f64, f64) -> [f64; 3]) -> Grid {
        let n = n.max(2);
        let at = |i: usize| -UNIVERSE + 2.0 * UNIVERSE * i as f64 / (n - 1) as f64;
        let mut rows = Vec::with_capacity(n * n);
        for i in 0..n {
            for j in 0..n {
                let (e, ec) = (at(i), at(j));
                let [a, b, c] = infer(e, ec);
                rows.push([e, ec, a, b, c]);
            }
        }
        Grid { n, rows }
    }

    /// The grid as CSV text with header `e,ec,dkp,dki,dkd` (round-trip f64).
    pub fn to_csv(&self) -> String {
        let mut s = String::from("e,ec,dkp,dki,dkd\n");
        for r in &self.rows {
            let _ = writeln!(s, "{:?},{:?},{:?},{:?},{:?}", r[0], r[1], r[2], r[3], r[4]);
        }
        s
    }

    fn value(&self, i: usize, j: usize, k: usize) -> f64 {
        self.rows[i * self.n + j][2 + k]
    }

    fn coord(&self, i: usize) -> f64 {
        self.rows[i * self.n][0]
    }

    fn range(&self, k: usize) -> (f64, f64) {
        let (lo, hi) = self
            .rows
            .iter()
            .map(|r| r[2 + k])
            .filter(|v| v.is_finite())
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(v), b.max(v))
            });
        if !lo.is_finite() {
            (0.0, 1.0)
        } else if hi > lo {
            (lo, hi)
        } else {
            (lo - 1e-9, hi + 1e-9)
        }
    }
}

/// A perceptually ordered colour map (viridis, 5 stops, linear between).
pub fn viridis(h: f64) -> RGBColor {
    const STOPS: [(f64, f64, f64); 5] = [
        (68.0, 1.0, 84.0),
        (59.0, 82.0, 139.0),
        (33.0, 145.0, 140.0),
        (94.0, 201.0, 98.0),
        (253.0, 231.0, 37.0),
    ];
    let h = if h.is_finite() {
        h.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let x = h * (STOPS.len() - 1) as f64;
    let i = (x.floor() as usize).min(STOPS.len() - 2);
    let f = x - i as f64;
    let (a, b) = (STOPS[i], STOPS[i + 1]);
    let mix = |p: f64, q: f64| (p + (q - p) * f).round() as u8;
    RGBColor(mix(a.0, b.0), mix(a.1, b.1), mix(a.2, b.2))
}

/// Writes `surface.csv`, `fig06_surfaces.png` (three heat maps) and
/// `fig06_<output>_3d.png` (three wire frames) into `out`; returns the paths.
pub fn write_all(grid: &Grid, out: &Path) -> Result<Vec<PathBuf>, ReportError> {
    let csv = out.join("surface.csv");
    std::fs::write(&csv, grid.to_csv()).map_err(|source| ReportError::Write {
        path: csv.clone(),
        source,
    })?;
    let mut paths = vec![csv];
    let heat = out.join("fig06_surfaces.png");
    plotted(&heat, heatmaps(grid, &heat))?;
    paths.push(heat);
    for (k, (name, title)) in OUTPUTS.iter().enumerate() {
        let p = out.join(format!("fig06_{name}_3d.png"));
        plotted(&p, wireframe(grid, k, title, &p))?;
        paths.push(p);
    }
    Ok(paths)
}

fn heatmaps(grid: &Grid, path: &Path) -> PlotResult {
    let root = super::chart::canvas(path, (1500, 560));
    root.fill(&WHITE)?;
    let root = root.titled(
        "Figure 6 — fuzzy gain corrections over (e, ec)",
        ("sans-serif", 26),
    )?;
    let n = grid.n;
    let half = UNIVERSE / (n - 1) as f64;
    for (k, area) in root.split_evenly((1, 3)).iter().enumerate() {
        let (main, bar) = area.split_horizontally(area.dim_in_pixel().0.saturating_sub(90));
        let (lo, hi) = grid.range(k);
        let mut chart = ChartBuilder::on(&main)
            .caption(OUTPUTS[k].1, ("sans-serif", 20))
            .margin(10)
            .x_label_area_size(45)
            .y_label_area_size(50)
            .build_cartesian_2d(
                -UNIVERSE - half..UNIVERSE + half,
                -UNIVERSE - half..UNIVERSE + half,
            )?;
        chart
            .configure_mesh()
            .disable_mesh()
            .x_desc("error e (universe units)")
            .y_desc("error rate ec")
            .x_label_formatter(&|v| tick_label(*v, 6.0))
            .y_label_formatter(&|v| tick_label(*v, 6.0))
            .label_style(("sans-serif", 14))
            .axis_desc_style(("sans-serif", 16))
            .draw()?;
        chart.draw_series(
            (0..n)
                .flat_map(|i| (0..n).map(move |j| (i, j)))
                .map(|(i, j)| {
                    let (e, ec) = (grid.coord(i), grid.coord(j));
                    let v = grid.value(i, j, k);
                    Rectangle::new(
                        [(e - half, ec - half), (e + half, ec + half)],
                        viridis((v - lo) / (hi - lo)).filled(),
                    )
                }),
        )?;
        // Colour bar.
        let mut cb = ChartBuilder::on(&bar)
            .margin_top(40)
            .margin_bottom(55)
            .margin_right(5)
            .y_label_area_size(55)
            .build_cartesian_2d(0.0..1.0, lo..hi)?;
        cb.configure_mesh()
            .disable_mesh()
            .disable_x_axis()
            .y_label_formatter(&|v| tick_label(*v, hi - lo))
            .label_style(("sans-serif", 13))
            .draw()?;
        let steps = 100;
        cb.draw_series((0..steps).map(|s| {
            let a = lo + (hi - lo) * s as f64 / steps as f64;
            let b = lo + (hi - lo) * (s + 1) as f64 / steps as f64;
            Rectangle::new(
                [(0.0, a), (1.0, b)],
                viridis(s as f64 / steps as f64).filled(),
            )
        }))?;
    }
    root.present()?;
    Ok(())
}

fn wireframe(grid: &Grid, k: usize, title: &str, path: &Path) -> PlotResult {
    let root = super::chart::canvas(path, (900, 750));
    root.fill(&WHITE)?;
    let (lo, hi) = grid.range(k);
    let mut chart = ChartBuilder::on(&root)
        .caption(
            format!("Figure 6 — {title} over (e, ec)"),
            ("sans-serif", 22),
        )
        .margin(20)
        .build_cartesian_3d(-UNIVERSE..UNIVERSE, lo..hi, -UNIVERSE..UNIVERSE)?;
    chart.with_projection(|mut p| {
        p.pitch = 0.45;
        p.yaw = 0.7;
        p.scale = 0.8;
        p.into_matrix()
    });
    chart
        .configure_axes()
        .label_style(("sans-serif", 13))
        .light_grid_style(BLACK.mix(0.1))
        .max_light_lines(3)
        .draw()?;
    let n = grid.n;
    let color = |v: f64| viridis((v - lo) / (hi - lo));
    // Grid lines along e (fixed ec) and along ec (fixed e), each segment
    // coloured by its mean height.
    let mut segments = Vec::with_capacity(2 * n * n);
    for a in 0..n {
        for b in 0..n - 1 {
            for (p, q) in [((b, a), (b + 1, a)), ((a, b), (a, b + 1))] {
                let (vp, vq) = (grid.value(p.0, p.1, k), grid.value(q.0, q.1, k));
                segments.push((
                    [
                        (grid.coord(p.0), vp, grid.coord(p.1)),
                        (grid.coord(q.0), vq, grid.coord(q.1)),
                    ],
                    color(0.5 * (vp + vq)),
                ));
            }
        }
    }
    chart.draw_series(
        segments
            .into_iter()
            .map(|(pts, c)| PathElement::new(pts.to_vec(), c.stroke_width(1))),
    )?;
    root.draw(&Text::new(
        "x: error e   y: correction   z: error rate ec (universe units)",
        (20, 45),
        ("sans-serif", 15),
    ))?;
    root.present()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn grid_spans_the_universe_e_slowest() {
        let g = Grid::sample(3, |e, ec| [e, ec, e * ec]);
        assert_eq!(g.rows.len(), 9);
        assert_eq!(g.rows[0], [-3.0, -3.0, -3.0, -3.0, 9.0]);
        assert_eq!(g.rows[1][..2], [-3.0, 0.0]);
        assert_eq!(g.rows[8][..2], [3.0, 3.0]);
        let csv = g.to_csv();
        assert_eq!(csv.lines().count(), 10);
        assert!(csv.starts_with("e,ec,dkp,dki,dkd\n-3.0,-3.0,"));
    }

    #[test]
    fn colour_map_ends() {
        assert_eq!(viridis(0.0), RGBColor(68, 1, 84));
        assert_eq!(viridis(1.0), RGBColor(253, 231, 37));
        assert_eq!(viridis(f64::NAN), RGBColor(68, 1, 84));
    }
}
