//! Markdown tables and number formatting shared by `report.md`, the terminal
//! summary of `fnnpid sim` and `docs/RESULTS.md`.

use std::fmt::Write as _;

/// The metric keys of `summary.json` → `metrics`, in display order (that of
/// [`runfolder::metrics::Metrics::values`]), with a column title that carries
/// the unit.
pub const METRICS: [(&str, &str); 9] = [
    ("force_settling_s", "force settling (s)"),
    ("force_max_err_n", "max force err (N)"),
    ("track_tan_max_err_mm", "max tan. err (mm)"),
    ("track_norm_max_err_mm", "max norm. err (mm)"),
    ("reconv_x_s", "reconv. x (s)"),
    ("reconv_y_s", "reconv. y (s)"),
    ("reconv_force_s", "reconv. force (s)"),
    ("force_iae", "force IAE (N·s)"),
    ("track_iae", "track IAE (m·s)"),
];

/// A number with four significant digits, without exponent noise for
/// ordinary magnitudes.
pub fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v == 0.0 {
        return "0".to_string();
    }
    // Whole numbers (counts, nanoseconds) are shown whole.
    if v.fract() == 0.0 && v.abs() < 1e15 {
        return format!("{v:.0}");
    }
    let mag = v.abs().log10().floor() as i32;
    if !(-4..6).contains(&mag) {
        return format!("{v:.3e}");
    }
    let decimals = (3 - mag).max(0) as usize;
    format!("{v:.decimals$}")
}

/// A value as a table cell: a number via [`fmt_num`], none as "—".
pub fn fmt_opt(v: Option<f64>) -> String {
    v.map_or_else(|| "—".to_string(), fmt_num)
}

/// The cells of [`METRICS`] for one run, from its metrics' values
/// ([`runfolder::metrics::Metrics::values`], [`runfolder::SummaryMetrics::values`]).
pub fn metric_cells<const N: usize>(values: [(&str, Option<f64>); N]) -> Vec<String> {
    values.iter().map(|(_, v)| fmt_opt(*v)).collect()
}

/// A Markdown table built row by row.
#[derive(Debug, Clone, Default)]
pub struct Table {
    header: Vec<String>,
    rows: Vec<Vec<String>>,
}

impl Table {
    /// A table with these column titles.
    pub fn new<S: Into<String>>(header: impl IntoIterator<Item = S>) -> Self {
        Self {
            header: header.into_iter().map(Into::into).collect(),
            rows: Vec::new(),
        }
    }

    /// Appends a row (missing cells are left empty, extra cells dropped).
    pub fn row<S: Into<String>>(&mut self, cells: impl IntoIterator<Item = S>) {
        let mut r: Vec<String> = cells.into_iter().map(Into::into).collect();
        r.resize(self.header.len(), String::new());
        self.rows.push(r);
    }

    /// The column titles.
    pub fn header(&self) -> &[String] {
        &self.header
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    /// True when there is no row.
    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The table as GitHub-flavoured Markdown (pipes in cells escaped).
    pub fn to_markdown(&self) -> String {
        let esc = |s: &str| s.replace('|', "\\|");
        let mut out = String::new();
        let line = |out: &mut String, cells: &[String]| {
            out.push('|');
            for c in cells {
                let _ = write!(out, " {} |", esc(c));
            }
            out.push('\n');
        };
        line(&mut out, &self.header);
        line(&mut out, &vec!["---".to_string(); self.header.len()]);
        for r in &self.rows {
            line(&mut out, r);
        }
        out
    }

    /// The table as CSV (RFC 4180: a cell with a comma, a quote or a line
    /// break is quoted, its quotes doubled), header first.
    pub fn to_csv(&self) -> String {
        let cell = |c: &str| {
            if c.contains([',', '"', '\n', '\r']) {
                format!("\"{}\"", c.replace('"', "\"\""))
            } else {
                c.to_string()
            }
        };
        let mut out = String::new();
        for r in std::iter::once(&self.header).chain(&self.rows) {
            let cells: Vec<String> = r.iter().map(|c| cell(c)).collect();
            out.push_str(&cells.join(","));
            out.push('\n');
        }
        out
    }

    /// The table aligned in columns for a terminal.
    pub fn to_text(&self) -> String {
        self.text(true)
    }

    /// The rows aligned in columns, without the header (key/value listings).
    pub fn to_text_rows(&self) -> String {
        self.text(false)
    }

    fn text(&self, with_header: bool) -> String {
        let mut widths: Vec<usize> = self
            .header
            .iter()
            .map(|h| if with_header { h.chars().count() } else { 0 })
            .collect();
        for r in &self.rows {
            for (w, c) in widths.iter_mut().zip(r) {
                *w = (*w).max(c.chars().count());
            }
        }
        let mut out = String::new();
        let line = |out: &mut String, cells: &[String]| {
            let mut l = String::new();
            for (i, (c, w)) in cells.iter().zip(&widths).enumerate() {
                if i > 0 {
                    l.push_str("  ");
                }
                l.push_str(c);
                l.extend(std::iter::repeat_n(' ', w - c.chars().count()));
            }
            out.push_str(l.trim_end());
            out.push('\n');
        };
        if with_header {
            line(&mut out, &self.header);
            let rule: Vec<String> = widths.iter().map(|w| "-".repeat(*w)).collect();
            line(&mut out, &rule);
        }
        for r in &self.rows {
            line(&mut out, r);
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_columns_are_the_metrics_in_their_order() {
        let keys = METRICS.map(|(k, _)| k);
        assert_eq!(keys, runfolder::metrics::METRIC_KEYS);
    }

    #[test]
    fn numbers_have_four_significant_digits() {
        let cases = [(1.23456, "1.235"), (0.0123456, "0.01235"), (1234.5, "1234")];
        let ends = [(7782399.0, "7782399"), (0.0, "0"), (1e-7, "1.000e-7")];
        for (x, want) in cases.into_iter().chain(ends) {
            assert_eq!(fmt_num(x), want, "fmt_num({x})");
        }
    }

    #[test]
    fn markdown_has_header_rule_and_rows() {
        let mut t = Table::new(["a", "b"]);
        t.row(["1", "x|y"]);
        assert_eq!(t.to_markdown(), "| a | b |\n| --- | --- |\n| 1 | x\\|y |\n");
        assert!(t.to_text().starts_with("a  b"));
        let mut kv = Table::new(["", ""]);
        kv.row(["key", "value"]);
        kv.row(["", ""]);
        kv.row(["k", "v"]);
        assert_eq!(kv.to_text_rows(), "key  value\n\nk    v\n");
    }
}
