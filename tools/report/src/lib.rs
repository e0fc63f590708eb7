//! Plots and summaries of run folders: the paper's Figures 6-12 as PNG files
//! (plotters), the lateness percentile distribution of process runs, and a
//! Markdown table of every run's metrics (`report.md`).
//!
//! * [`load_run`] reads a run folder (any mode: `sim`, `lockstep`, `realtime`);
//! * [`render`] writes every figure the given runs support, and `report.md`;
//! * [`surface`] renders the fuzzy gain-correction surfaces (Figure 6);
//! * [`plot_percentiles`] is the HdrHistogram-style plot, reusable by any
//!   producer of (percentile, latency) points.

pub mod chart;
pub mod figures;
pub mod hlog;
pub mod percentiles;
pub mod surface;
pub mod table;

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use shared::Scenario;

use runfolder::record::TickRecord;
pub use runfolder::recording::Source;
use runfolder::recording::{read_run, ReadError};
use runfolder::{RunFolderError, Summary, Timing};

pub use percentiles::plot_percentiles;

/// Why a report could not be made.
#[derive(Debug, thiserror::Error)]
pub enum ReportError {
    /// A run folder could not be read.
    #[error(transparent)]
    RunFolder(#[from] RunFolderError),
    /// A run's `run.mcap` could not be read (or the folder has no ticks file).
    #[error(transparent)]
    Recording(#[from] ReadError),
    /// The scenario of a run folder is missing or invalid.
    #[error("run folder `{dir}`: {source}")]
    Scenario {
        /// The run folder.
        dir: PathBuf,
        /// Why the scenario did not load.
        source: shared::ScenarioError,
    },
    /// A run folder has no ticks.
    #[error("run folder `{dir}` has no ticks")]
    Empty {
        /// The run folder.
        dir: PathBuf,
    },
    /// A figure could not be drawn (font, backend, file).
    #[error("cannot draw `{path}`: {message}")]
    Plot {
        /// The PNG being drawn.
        path: PathBuf,
        /// The backend's message.
        message: String,
    },
    /// A report file could not be written.
    #[error("cannot write `{path}`: {source}")]
    Write {
        /// The file.
        path: PathBuf,
        /// The underlying error.
        source: std::io::Error,
    },
}

impl ReportError {
    /// True when the error is about what the user gave (a folder that is not a
    /// readable run folder) rather than a failure while drawing or writing.
    pub fn is_input(&self) -> bool {
        match self {
            ReportError::RunFolder(e) => e.is_input(),
            ReportError::Recording(e) => e.is_input(),
            ReportError::Scenario { .. } | ReportError::Empty { .. } => true,
            ReportError::Plot { .. } | ReportError::Write { .. } => false,
        }
    }
}

/// One run folder, read back.
#[derive(Debug, Clone)]
pub struct LoadedRun {
    /// The folder.
    pub dir: PathBuf,
    /// Legend label: the controller, plus the folder name when two runs share it.
    pub label: String,
    /// `summary.json`.
    pub summary: Summary,
    /// `scenario.toml`.
    pub scenario: Scenario,
    /// `ticks.csv`'s rows (read from it, or from `run.mcap`).
    pub ticks: Vec<TickRecord>,
    /// The file they were read from.
    pub ticks_file: PathBuf,
    /// Lateness percentiles (percent, ns): from `timing.hlog`, `lateness.hgrm`
    /// or `timing.lateness_ns`, whichever is richest.
    pub lateness: Option<Vec<(f64, f64)>>,
    /// Files that were present but could not be read (the report goes on).
    pub notes: Vec<String>,
}

impl LoadedRun {
    /// The controller name of the run.
    pub fn controller(&self) -> &str {
        &self.summary.controller
    }

    /// Start of the earliest disturbance (s), if the scenario has one.
    pub fn disturbance_start(&self) -> Option<f64> {
        self.scenario
            .disturbances
            .iter()
            .map(|d| d.start_s)
            .min_by(f64::total_cmp)
    }
}

/// Reads a run folder: `summary.json`, `scenario.toml`, the ticks (`ticks.csv`,
/// else `run.mcap`) and, if present, the lateness distribution (see
/// [`LoadedRun::lateness`]).
pub fn load_run(dir: &Path) -> Result<LoadedRun, ReportError> {
    load_run_from(dir, Source::Auto)
}

/// [`load_run`], the ticks read from `source`: the same rows either way.
pub fn load_run_from(dir: &Path, source: Source) -> Result<LoadedRun, ReportError> {
    let summary = runfolder::read_summary(&dir.join(runfolder::SUMMARY_FILE))?;
    let scenario = Scenario::load(dir.join(runfolder::SCENARIO_FILE)).map_err(|source| {
        ReportError::Scenario {
            dir: dir.to_path_buf(),
            source,
        }
    })?;
    let read = read_run(dir, source)?;
    let ticks = read.rows;
    if ticks.is_empty() {
        return Err(ReportError::Empty {
            dir: dir.to_path_buf(),
        });
    }
    let mut notes = Vec::new();
    let lateness = percentiles::of_run(dir, &summary, &mut notes);
    Ok(LoadedRun {
        dir: dir.to_path_buf(),
        label: summary.controller.clone(),
        summary,
        scenario,
        ticks,
        ticks_file: read.file,
        lateness,
        notes,
    })
}

/// The run folders of a report, read back.
#[derive(Debug, Clone)]
pub struct Loaded {
    /// The runs with ticks, in the order given, each with a distinct label.
    pub runs: Vec<LoadedRun>,
    /// The folders left out, each with why: no ticks, or given more than
    /// once (drawn once).
    pub left_out: Vec<String>,
}

/// Reads several run folders and gives each a distinct legend label.
///
/// A folder without ticks (a run that stopped before its first tick) is
/// left out and named in [`Loaded::left_out`] when another folder has ticks:
/// one failed run must not cost the comparison of the others. Every other
/// error, and a report whose every folder is empty, is an error.
pub fn load_runs(dirs: &[PathBuf]) -> Result<Loaded, ReportError> {
    load_runs_from(dirs, Source::Auto)
}

/// [`load_runs`], each run's ticks read from `source`.
pub fn load_runs_from(dirs: &[PathBuf], source: Source) -> Result<Loaded, ReportError> {
    let mut runs = Vec::new();
    let mut empty = Vec::new();
    let mut seen = Vec::new();
    let mut twice = Vec::new();
    for d in dirs {
        let key = std::fs::canonicalize(d).unwrap_or_else(|_| d.clone());
        if seen.contains(&key) {
            twice.push(format!(
                "run folder `{}` given more than once: drawn once",
                d.display()
            ));
            continue;
        }
        seen.push(key);
        match load_run_from(d, source) {
            Ok(r) => runs.push(r),
            Err(e @ ReportError::Empty { .. }) => empty.push(e),
            Err(e) => return Err(e),
        }
    }
    if runs.is_empty() && !empty.is_empty() {
        return Err(empty.swap_remove(0));
    }
    // Runs of one controller are told apart by folder name, and by the whole
    // path where two folders share a name (`a/run`, `b/run`).
    let named = |r: &LoadedRun| {
        r.dir.file_name().map_or_else(
            || r.dir.display().to_string(),
            |n| n.to_string_lossy().into_owned(),
        )
    };
    let labels: Vec<String> = runs.iter().map(|r| r.label.clone()).collect();
    let names: Vec<String> = runs.iter().map(named).collect();
    for (i, r) in runs.iter_mut().enumerate() {
        let same = |j: usize| labels[j] == labels[i];
        if (0..labels.len()).filter(|&j| same(j)).count() > 1 {
            let name_shared = (0..labels.len()).any(|j| j != i && same(j) && names[j] == names[i]);
            let shown = if name_shared {
                r.dir.display().to_string()
            } else {
                names[i].clone()
            };
            r.label = format!("{} ({shown})", r.label);
        }
    }
    let mut left_out: Vec<String> = empty.iter().map(|e| format!("{e}: left out")).collect();
    left_out.extend(twice);
    Ok(Loaded { runs, left_out })
}

/// What [`render`] wrote.
#[derive(Debug, Clone, Default)]
pub struct Rendered {
    /// The PNG files, in figure order.
    pub figures: Vec<PathBuf>,
    /// `report.md`.
    pub markdown: PathBuf,
    /// Figures that were skipped, and why.
    pub skipped: Vec<String>,
}

/// Writes every figure the runs support into `out`, and `report.md`.
///
/// Figures 7-10 use the runs without a disturbance (all runs if every run has
/// one); Figures 11-12 use the runs with a disturbance; the lateness plot uses
/// the runs with timing data.
pub fn render(loaded: &Loaded, out: &Path) -> Result<Rendered, ReportError> {
    let runs = &loaded.runs[..];
    let mut done = Rendered::default();
    let calm: Vec<&LoadedRun> = runs
        .iter()
        .filter(|r| r.disturbance_start().is_none())
        .collect();
    let disturbed: Vec<&LoadedRun> = runs
        .iter()
        .filter(|r| r.disturbance_start().is_some())
        .collect();
    let steady = if calm.is_empty() {
        disturbed.clone()
    } else {
        calm
    };
    let mut figs = figures::Figures::new(out);
    figs.steady(&steady)?;
    if disturbed.is_empty() {
        done.skipped.push(
            "Figures 11-12 (disturbance response): no run folder with a disturbance".to_string(),
        );
    } else {
        figs.disturbance(&disturbed)?;
    }
    done.figures = figs.written;
    let timed: Vec<(&str, &[(f64, f64)])> = runs
        .iter()
        .filter_map(|r| r.lateness.as_deref().map(|l| (r.label.as_str(), l)))
        .collect();
    if timed.is_empty() {
        done.skipped.push(
            "lateness percentiles: no run folder with timing data (sim runs have none)".to_string(),
        );
    } else {
        let path = out.join("lateness_percentiles.png");
        percentiles::plot_percentiles_titled(
            &timed,
            "Release lateness of the control loop, by percentile",
            &path,
        )?;
        done.figures.push(path);
    }
    for r in runs {
        done.skipped
            .extend(r.notes.iter().map(|n| format!("{}: {n}", r.dir.display())));
    }
    done.skipped.extend(loaded.left_out.iter().cloned());
    done.markdown = out.join("report.md");
    let md = markdown(runs, &done, out);
    std::fs::write(&done.markdown, md).map_err(|source| ReportError::Write {
        path: done.markdown.clone(),
        source,
    })?;
    Ok(done)
}

/// The metrics table of the runs (one row per run).
pub fn metrics_table(runs: &[LoadedRun]) -> table::Table {
    let mut header = vec!["run", "controller", "mode", "ticks"];
    header.extend(table::METRICS.iter().map(|(_, h)| *h));
    let mut t = table::Table::new(header);
    for r in runs {
        let mut cells = vec![
            r.dir.display().to_string(),
            r.summary.controller.clone(),
            r.summary.mode.clone(),
            r.summary.ticks.to_string(),
        ];
        cells.extend(table::metric_cells(r.summary.metrics.values()));
        t.row(cells);
    }
    t
}

/// The runs that have timing data (`summary.json`'s `timing`), with it.
fn timed(runs: &[LoadedRun]) -> impl Iterator<Item = (&LoadedRun, &Timing)> {
    runs.iter()
        .filter_map(|r| r.summary.timing.as_ref().map(|t| (r, t)))
}

fn timing_table(runs: &[LoadedRun]) -> Option<table::Table> {
    let mut t = table::Table::new([
        "run",
        "histogram",
        "p50 (ns)",
        "p90",
        "p99",
        "p99.9",
        "p99.99",
        "max",
    ]);
    for (r, timing) in timed(runs) {
        for (h, v) in timing.histograms() {
            let mut cells = vec![r.label.clone(), h.to_string()];
            cells.extend(
                [v.p50, v.p90, v.p99, v.p999, v.p9999, v.max].map(|n| table::fmt_num(n as f64)),
            );
            t.row(cells);
        }
    }
    (!t.is_empty()).then_some(t)
}

fn timing_markdown(runs: &[LoadedRun]) -> Option<String> {
    let lat = timing_table(runs)?;
    let mut misses = table::Table::new([
        "run",
        "ticks",
        "misses",
        "max consecutive",
        "stale",
        "rejected",
        "logged",
        "lost",
    ]);
    for (r, timing) in timed(runs) {
        let log = r.summary.log.as_ref();
        let mut cells = vec![r.label.clone()];
        cells.extend(
            [
                timing.ticks,
                timing.misses,
                u64::from(timing.max_consecutive_misses),
                timing.stale,
                timing.rejected,
            ]
            .map(|n| table::fmt_num(n as f64)),
        );
        cells.extend(
            [log.map(|l| l.ticks_logged), log.map(|l| l.ticks_lost)]
                .map(|n| table::fmt_opt(n.map(|n| n as f64))),
        );
        misses.row(cells);
    }
    Some(format!("{}\n{}", lat.to_markdown(), misses.to_markdown()))
}

fn markdown(runs: &[LoadedRun], done: &Rendered, out: &Path) -> String {
    let mut md = String::new();
    let _ = writeln!(md, "# Run report\n");
    let _ = writeln!(
        md,
        "Generated by `fnnpid report` from {} run folder(s). Metrics are defined in \
         `docs/MODEL.md`; \"—\" means not applicable (no disturbance).\n",
        runs.len()
    );
    let _ = writeln!(md, "## Metrics\n");
    md.push_str(&metrics_table(runs).to_markdown());
    md.push('\n');
    if let Some(t) = timing_markdown(runs) {
        let _ = writeln!(md, "## Loop timing\n");
        md.push_str(&t);
        md.push('\n');
    }
    let degraded: Vec<String> = runs
        .iter()
        .flat_map(|r| {
            r.summary
                .degraded
                .iter()
                .map(move |d| format!("- {}: degraded: {d}", r.label))
        })
        .collect();
    if !degraded.is_empty() {
        let _ = writeln!(
            md,
            "## Real-time settings refused\n\n{}\n",
            degraded.join("\n")
        );
    }
    let _ = writeln!(md, "## Figures\n");
    for f in &done.figures {
        let rel = f.strip_prefix(out).unwrap_or(f);
        let name = rel.display().to_string();
        let _ = writeln!(md, "![{name}]({name})\n");
    }
    for s in &done.skipped {
        let _ = writeln!(md, "- skipped: {s}");
    }
    md
}
