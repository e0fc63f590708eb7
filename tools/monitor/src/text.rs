//! The words and numbers the monitor shows, as plain lines: the terminal view
//! (`ui.rs`) draws them in boxes, `--once` prints them as they are. One place,
//! so the two never disagree.

use shared::feed::FeedStatus;

use crate::model::View;
use crate::procs::RunInfo;
use crate::series::SecondStats;

/// What one frame shows.
#[derive(Debug)]
pub struct Screen<'a> {
    /// The run prefix.
    pub prefix: &'a str,
    /// The feed's own description (`iceoryx2 prefix …`).
    pub source: String,
    /// Where the run is.
    pub status: FeedStatus,
    /// What its messages said.
    pub view: &'a View,
    /// What its processes said.
    pub info: &'a RunInfo,
    /// The live runs under other prefixes, told while this one is not there.
    pub others: &'a [String],
    /// The last error of the feed, if any.
    pub error: Option<&'a str>,
}

const UNKNOWN: &str = "unknown";

fn or_unknown(v: Option<String>) -> String {
    v.unwrap_or_else(|| UNKNOWN.to_string())
}

/// A number with about 4 significant digits, without an exponent.
pub fn num(x: f64) -> String {
    if !x.is_finite() {
        return "-".to_string();
    }
    if x == 0.0 {
        return "0".to_string();
    }
    let magnitude = x.abs().log10().floor() as i32;
    let decimals = (3 - magnitude).clamp(0, 9) as usize;
    format!("{x:.decimals$}")
}

impl Screen<'_> {
    /// One word for the run's state.
    pub fn state_word(&self) -> &'static str {
        match self.status {
            FeedStatus::Waiting => "WAITING",
            FeedStatus::Live => "LIVE",
            FeedStatus::Ended => "ENDED",
        }
    }

    /// The status line: what a person must know now.
    pub fn status_line(&self) -> String {
        if let Some(e) = self.error {
            return format!("error: {e}");
        }
        match self.status {
            FeedStatus::Waiting => {
                let others = if self.others.is_empty() {
                    "none".to_string()
                } else {
                    self.others.join(", ")
                };
                format!(
                    "no run with prefix {} on this machine (waiting for one); live runs: {others}",
                    self.prefix
                )
            }
            FeedStatus::Live => "live".to_string(),
            FeedStatus::Ended => match self.view.tick() {
                Some(k) => format!(
                    "run ended ({}) at tick {k}; last view kept",
                    self.view.ending().describe()
                ),
                None => "run ended before this monitor received anything".to_string(),
            },
        }
    }

    /// The header: run, tick and rate, counts, real-time settings, files.
    pub fn header(&self) -> Vec<String> {
        let v = self.view;
        let i = self.info;
        let period = i.period_s.or(v.period_s());
        let tick = match (v.tick(), i.ticks) {
            (Some(k), Some(n)) => format!("{k} (of 0..{})", n.saturating_sub(1)),
            (Some(k), None) => k.to_string(),
            (None, _) => "-".to_string(),
        };
        let rate = match (v.rate_per_s(), period) {
            (Some(r), Some(p)) => format!("{} ticks/s (period {} ms)", num(r), num(p * 1e3)),
            (Some(r), None) => format!("{} ticks/s", num(r)),
            (None, Some(p)) => format!("- ticks/s (period {} ms)", num(p * 1e3)),
            (None, None) => "- ticks/s".to_string(),
        };
        let counts = match v.counts() {
            Some(c) => format!(
                "misses {}  stale {}  rejected {}  consecutive {}",
                c.misses, c.stale, c.rejected, c.consecutive
            ),
            None => "misses -  stale -  rejected -".to_string(),
        };
        let flags = v.flag_names();
        let flags = if flags.is_empty() {
            "-".to_string()
        } else {
            flags.join(",")
        };
        let rt = |g: &Option<crate::procs::Granted>| {
            g.as_ref()
                .map_or_else(|| UNKNOWN.to_string(), crate::procs::Granted::describe)
        };
        vec![
            format!(
                "prefix {}  {}  mode {}  law {}",
                self.prefix,
                self.state_word(),
                or_unknown(i.mode.clone()),
                or_unknown(i.law.clone())
            ),
            format!("tick {tick}  rate {rate}"),
            format!(
                "{counts}  skipped {}  flags {flags}  | received {}, unseen {}",
                v.skipped_seen,
                v.telemetry_seen,
                v.unseen()
            ),
            format!(
                "rt granted: controller {}; plant {}",
                rt(&i.controller_rt),
                rt(&i.plant_rt)
            ),
            format!(
                "run folder {}  scenario {}  source {}",
                or_unknown(i.out.as_ref().map(|p| p.display().to_string())),
                or_unknown(i.scenario_file.as_ref().map(|p| p.display().to_string())),
                self.source
            ),
        ]
    }

    /// The force chart's title, with the newest values.
    pub fn force_title(&self) -> String {
        let f = self
            .view
            .force
            .last()
            .map_or("-".to_string(), |(_, v)| num(v));
        let r = self
            .view
            .set_point
            .last()
            .map_or("-".to_string(), |(_, v)| num(v));
        format!("force f_n {f} N vs set-point f_ref {r} N")
    }

    /// The error chart's title, with the newest values.
    pub fn errors_title(&self) -> String {
        let v = self.view;
        if v.normal().is_none() {
            return "tracking error: unknown (surface normal not known yet)".to_string();
        }
        let t = v.err_t.last().map_or("-".to_string(), |(_, x)| num(x));
        let n = v.err_n.last().map_or("-".to_string(), |(_, x)| num(x));
        format!("tracking error: tangential e_t {t} µm, normal e_n {n} µm")
    }

    /// The lateness table's header and rows (µs), newest first.
    pub fn lateness_rows(&self) -> (Vec<&'static str>, Vec<Vec<String>>) {
        let us = |ns: u64| num(ns as f64 / 1e3);
        let rows = self
            .view
            .lateness_stats()
            .iter()
            .rev()
            .map(|s: &SecondStats| {
                vec![
                    s.second.to_string(),
                    s.samples.to_string(),
                    us(s.p50),
                    us(s.p99),
                    us(s.max),
                ]
            })
            .collect();
        (vec!["second", "n", "p50 µs", "p99 µs", "max µs"], rows)
    }

    /// Everything, as plain text (`--once`).
    pub fn plain(&self) -> String {
        let mut out = String::new();
        for l in self.header() {
            out.push_str(&l);
            out.push('\n');
        }
        out.push_str(&self.force_title());
        out.push('\n');
        out.push_str(&self.errors_title());
        out.push('\n');
        let (head, rows) = self.lateness_rows();
        out.push_str("lateness per second of run time:\n");
        out.push_str(&table(&head, &rows));
        out.push_str(&self.status_line());
        out.push('\n');
        out
    }
}

/// One live run, as the lister shows it.
#[derive(Debug, Clone, PartialEq)]
pub struct RunRow {
    /// Its prefix.
    pub prefix: String,
    /// Its mode, if known.
    pub mode: Option<String>,
    /// Its newest tick, if received.
    pub tick: Option<u64>,
    /// Its misses so far, if received.
    pub misses: Option<u64>,
}

/// Headings of the lister's table.
pub const RUN_HEADS: [&str; 5] = ["#", "prefix", "mode", "tick", "misses"];

/// The lister's cells: number, prefix, mode, tick, misses.
pub fn run_cells(rows: &[RunRow]) -> Vec<Vec<String>> {
    rows.iter()
        .enumerate()
        .map(|(i, r)| {
            vec![
                (i + 1).to_string(),
                r.prefix.clone(),
                or_unknown(r.mode.clone()),
                r.tick.map_or("-".to_string(), |k| k.to_string()),
                r.misses.map_or("-".to_string(), |k| k.to_string()),
            ]
        })
        .collect()
}

/// The lister's table: `#  prefix  mode  tick  misses`.
pub fn runs_table(rows: &[RunRow]) -> String {
    table(&RUN_HEADS, &run_cells(rows))
}

/// Left-aligned columns separated by two spaces.
pub fn table(head: &[&str], rows: &[Vec<String>]) -> String {
    let mut width: Vec<usize> = head.iter().map(|h| h.chars().count()).collect();
    for r in rows {
        for (w, c) in width.iter_mut().zip(r) {
            *w = (*w).max(c.chars().count());
        }
    }
    let line = |cells: &mut dyn Iterator<Item = &str>| {
        let mut l = String::new();
        for (c, w) in cells.zip(&width) {
            l.push_str(&format!("{c:<w$}  "));
        }
        l.truncate(l.trim_end().len());
        l.push('\n');
        l
    };
    let mut out = line(&mut head.iter().copied());
    for r in rows {
        out.push_str(&line(&mut r.iter().map(String::as_str)));
    }
    out
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;
    fn view() -> View {
        crate::model::fixture(1500, 9.87654)
    }

    /// The screen of run `prefix` read from iceoryx2, in `status`, no other
    /// runs, no error (for this module's tests and the ui's).
    pub(crate) fn screen<'a>(
        prefix: &'a str,
        status: FeedStatus,
        view: &'a View,
        info: &'a RunInfo,
    ) -> Screen<'a> {
        Screen {
            prefix,
            source: format!("iceoryx2 prefix {prefix}"),
            status,
            view,
            info,
            others: &[],
            error: None,
        }
    }

    #[test]
    fn the_plain_snapshot_names_everything_and_says_what_is_unknown() {
        let v = view();
        let info = RunInfo::default();
        let s = screen("run-1", FeedStatus::Live, &v, &info);
        let text = s.plain();
        for want in [
            "prefix run-1  LIVE  mode unknown  law unknown",
            "tick 1499  rate 1000 ticks/s (period 1.000 ms)",
            "misses 2  stale 0",
            "rt granted: controller unknown; plant unknown",
            "force f_n 9.877 N vs set-point f_ref 10.00 N",
            "tangential e_t",
            // 20 µs each: the HdrHistogram's highest equivalent value at 3
            // significant digits (timing.json's estimator) is 20.02 µs.
            "1       500   20.02   20.02   20.02",
            "live",
        ] {
            assert!(text.contains(want), "`{want}` missing from:\n{text}");
        }
        let ended = Screen {
            status: FeedStatus::Ended,
            ..s
        };
        assert_eq!(
            ended.status_line(),
            "run ended (completed) at tick 1499; last view kept"
        );
    }

    #[test]
    fn a_missing_run_is_told_with_the_live_ones() {
        let v = View::new(5.0, None);
        let info = RunInfo::default();
        let others = ["a".to_string(), "b".to_string()];
        let s = Screen {
            source: String::new(),
            others: &others,
            ..screen("nope", FeedStatus::Waiting, &v, &info)
        };
        assert_eq!(
            s.status_line(),
            "no run with prefix nope on this machine (waiting for one); live runs: a, b"
        );
        assert!(s.errors_title().contains("unknown"));
    }

    #[test]
    fn the_runs_table_numbers_the_runs() {
        let t = runs_table(&[RunRow {
            prefix: "fnnpid-1-ab".to_string(),
            mode: Some("realtime".to_string()),
            tick: Some(42),
            misses: None,
        }]);
        assert_eq!(
            t,
            "#  prefix       mode      tick  misses\n1  fnnpid-1-ab  realtime  42    -\n"
        );
        assert_eq!(num(1234.5), "1234");
        assert_eq!(num(-0.0023456), "-0.002346");
        assert_eq!(num(0.0), "0");
        assert_eq!(num(f64::NAN), "-");
    }
}
