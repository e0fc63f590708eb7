//! `fnnpid monitor`: a live terminal view of a running run, for the engineer
//! at the bench — force against set-point, the tracking errors, lateness per
//! second, the running misses / stale / rejected, mode, law, tick and rate,
//! and the real-time settings the loops were granted.
//!
//! It is an observer: it reads a [`shared::feed::Feed`] (the iceoryx2 one,
//! [`shared::feed::IpcFeed`], which never publishes nor creates a service) and
//! the run's processes in `/proc`; it writes nothing anywhere. Pieces:
//!
//! * `model.rs`: the view model, pure, fed [`shared::feed::Message`]s;
//! * `series.rs`: its rolling windows, per-second lateness (HdrHistogram
//!   percentiles, as `timing.json`'s), tick rate;
//! * `procs.rs`: mode, law, scenario and granted settings from `/proc`;
//! * `text.rs`: every word shown, as plain lines (also `--once`);
//! * `ui.rs`: the ratatui layout; `app.rs`: the loops;
//! * `keys.rs`: keys read from the tty itself (a terminal gone ends the monitor).

use std::io::IsTerminal;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::{anyhow, Result};
use shared::clock::parse_duration;
use shared::feed::{Feed, IpcFeed};
use shared::services::{self, Service};

pub mod app;
pub mod keys;
pub mod model;
pub mod procs;
pub mod series;
pub mod text;
pub mod ui;

pub use app::{Exit, Watch};
pub use model::View;

/// `fnnpid monitor [--prefix P] [--once]`.
#[derive(Debug, Clone, clap::Args)]
#[command(after_help = "\
Examples:
  fnnpid monitor                       # pick one of the live runs on this machine
  fnnpid monitor --prefix demo         # watch run `demo` (waits for it to start)
  fnnpid monitor --prefix demo --once  # a plain-text snapshot after 1 s, for scripts
  fnnpid monitor --once                # the live runs as a table
  fnnpid monitor --zenoh tcp/127.0.0.1:7447 --prefix demo   # run `demo` through its `fnnpid bridge`

Keys: q, Esc or Ctrl-C quit; in the list, arrows and Enter or the run's number open it.
The monitor only subscribes (state and telemetry, small buffers): it never publishes.
Exit status: 0 quit, 1 no such run (--once) or an error, 2 bad command line,
128+N on signal N.")]
pub struct MonitorArgs {
    /// Service prefix of the run to watch (`fnnpid run --prefix`); without
    /// it, the live runs are listed to pick from.
    #[arg(long, value_name = "P")]
    pub prefix: Option<String>,
    /// Print a plain-text snapshot and exit instead of drawing (no terminal
    /// needed); without --prefix, print the live runs.
    #[arg(long)]
    pub once: bool,
    /// Watch a run bridged to Zenoh (`fnnpid bridge`) through the bridge at
    /// ENDPOINT (e.g. `tcp/127.0.0.1:7447`) instead of this machine's
    /// iceoryx2 services; needs --prefix. The mode, law and granted settings
    /// (read from the run's processes in /proc) are shown only when those
    /// processes are on this machine too.
    #[arg(long, value_name = "ENDPOINT", requires = "prefix")]
    pub zenoh: Option<String>,
    /// Time span of the charts, in run time (e.g. 5s, 500ms).
    #[arg(long, value_name = "DURATION", value_parser = parse_duration, default_value = "5s")]
    pub window: Duration,
    /// With --once: how long to wait for the run to appear.
    #[arg(long, value_name = "DURATION", value_parser = parse_duration, default_value = "10s")]
    pub wait: Duration,
    /// With --once: how long to watch the run before printing.
    #[arg(long = "for", value_name = "DURATION", value_parser = parse_duration, default_value = "1s")]
    pub span: Duration,
}

/// Bad command line or environment (exit status 2).
#[derive(Debug, thiserror::Error)]
#[error("{0}")]
pub struct UsageError(pub String);

/// Samples each of the monitor's subscriptions holds: a quarter second of a
/// 1 kHz run, read every 50 ms.
pub const BUFFER: usize = IpcFeed::DEFAULT_BUFFER;

/// The feed the monitor reads for run `prefix`: state and telemetry.
pub fn ipc_feed(prefix: &str) -> Result<IpcFeed> {
    Ok(IpcFeed::new(
        "monitor",
        prefix,
        &[Service::State, Service::Telemetry],
        BUFFER,
    )?)
}

/// Restores the terminal when dropped, whatever ends the view; ratatui's
/// own panic hook restores it before a panic message is printed.
struct Term(ratatui::DefaultTerminal, keys::Keys);

impl Term {
    fn open() -> Result<Self> {
        // iceoryx2 writing to stderr would tear the screen.
        iceoryx2::prelude::set_log_level_from_env_or(iceoryx2::prelude::LogLevel::Fatal);
        Ok(Self(ratatui::try_init()?, keys::Keys::open()))
    }
}

impl Drop for Term {
    fn drop(&mut self) {
        // Not `ratatui::restore()`: it reports a failure with `eprintln!`,
        // which panics when the terminal went away (a hang-up: writes fail
        // with EIO), and a panic while dropping aborts the monitor instead
        // of ending it as a hang-up (exit 129). A terminal that is gone has
        // nothing left to restore.
        let _ = ratatui::try_restore();
    }
}

fn exit(e: Exit) -> ExitCode {
    match e {
        Exit::Quit => ExitCode::SUCCESS,
        Exit::Signal(s) => ExitCode::from(shared::signal::exit_code(s)),
    }
}

/// Runs `fnnpid monitor`.
pub fn run(a: &MonitorArgs) -> Result<ExitCode> {
    if let Some(p) = &a.prefix {
        services::validate_prefix(p).map_err(|e| UsageError(format!("--prefix: {e}")))?;
    }
    if !a.once && !std::io::stdout().is_terminal() {
        return Err(UsageError(
            "fnnpid monitor draws on a terminal and stdout is not one; \
             use --once for a plain-text snapshot"
                .to_string(),
        )
        .into());
    }
    if a.window.is_zero() {
        return Err(UsageError("--window must be longer than 0".to_string()).into());
    }
    shared::signal::install(&shared::signal::TERMINAL_STOP_SIGNALS);
    let window = a.window.as_secs_f64();
    if let (Some(endpoint), Some(prefix)) = (&a.zenoh, &a.prefix) {
        return remote(a, endpoint, prefix);
    }
    let node = services::node("monitor-list")?;
    if a.once {
        let Some(prefix) = &a.prefix else {
            shared::out!("{}", app::once_list(&mut app::Lister::new(&node)));
            return Ok(ExitCode::SUCCESS);
        };
        let mut feed = ipc_feed(prefix)?;
        let mut w = Watch::new(&mut feed, prefix, window, Some(&node));
        return print_once(&mut w, a);
    }
    let mut term = Term::open()?;
    let prefix = match &a.prefix {
        Some(p) => p.clone(),
        None => match app::pick(&mut term.0, &mut term.1, &mut app::Lister::new(&node))? {
            Ok(p) => p,
            Err(e) => return Ok(exit(e)),
        },
    };
    let mut feed = ipc_feed(&prefix)?;
    let mut w = Watch::new(&mut feed, &prefix, window, Some(&node));
    Ok(exit(app::watch(&mut term.0, &mut term.1, &mut w)?))
}

/// `fnnpid monitor --zenoh ENDPOINT --prefix P`: the same view of a bridged run.
fn remote(a: &MonitorArgs, endpoint: &str, prefix: &str) -> Result<ExitCode> {
    let mut feed = bridge::ZenohFeed::new(&[endpoint.to_string()], prefix).map_err(|e| {
        if e.is_input() {
            anyhow::Error::from(UsageError(e.to_string()))
        } else {
            e.into()
        }
    })?;
    if !a.once {
        return watch_feed(&mut feed, prefix, a.window);
    }
    let mut w = Watch::new(&mut feed, prefix, a.window.as_secs_f64(), None);
    print_once(&mut w, a)
}

/// `--once`: the snapshot after `--for`, or the reason there is none.
fn print_once(w: &mut Watch, a: &MonitorArgs) -> Result<ExitCode> {
    match app::once(w, a.wait, a.span) {
        Ok(text) => {
            shared::out!("{text}");
            Ok(ExitCode::SUCCESS)
        }
        Err(msg) => Err(anyhow!(msg)),
    }
}

/// The live view of any feed (a bridge's, for instance) named `label`, until
/// the user quits; needs a terminal.
pub fn watch_feed(feed: &mut dyn Feed, label: &str, window: Duration) -> Result<ExitCode> {
    let mut term = Term::open()?;
    let mut w = Watch::new(feed, label, window.as_secs_f64(), None);
    Ok(exit(app::watch(&mut term.0, &mut term.1, &mut w)?))
}
