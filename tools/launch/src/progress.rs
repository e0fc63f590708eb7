//! `fnnpid run`: the progress bar (tick rate, misses), fed by the launcher's
//! own telemetry subscription. A nicety: a run goes on without it.

use iceoryx2::port::subscriber::Subscriber;
use indicatif::{ProgressBar, ProgressStyle};
use shared::msg::Telemetry;
use shared::services;
use shared::Mode;

use super::plan::Plan;

/// The progress bar, fed by the launcher's own telemetry subscription.
pub struct Progress {
    /// The bar (lines are printed above it).
    pub bar: Option<ProgressBar>,
    sub: Option<Subscriber<services::Ipc, Telemetry, ()>>,
    _node: Option<iceoryx2::node::Node<services::Ipc>>,
}

impl Progress {
    /// A bar for `plan`'s ticks, subscribed to its telemetry.
    pub fn new(plan: &Plan, mode: Mode) -> Self {
        let bar = ProgressBar::new(plan.scenario.ticks());
        let style = ProgressStyle::with_template(&format!(
            "{} {{bar:30}} {{pos}}/{{len}} ticks  {{per_sec}}  {{msg}}  eta {{eta}}",
            mode.as_str()
        ))
        .unwrap_or_else(|_| ProgressStyle::default_bar());
        bar.set_style(style);
        bar.set_message("misses 0");
        // Progress is a nicety: a run goes on without it.
        let sub = services::node("fnnpid-run").ok().and_then(|node| {
            // The logger created the service already: take it as it is.
            let factory = services::open_observer::<Telemetry>(&node, &plan.prefix, 64).ok()?;
            let sub =
                services::subscriber(&factory, &plan.prefix, services::LOOP_BUFFER.max(64)).ok()?;
            Some((node, sub))
        });
        let (node, sub) = match sub {
            Some((n, s)) => (Some(n), Some(s)),
            None => (None, None),
        };
        Self {
            bar: Some(bar),
            sub,
            _node: node,
        }
    }

    /// Moves the bar to the newest telemetry.
    pub fn update(&self) {
        let (Some(bar), Some(sub)) = (&self.bar, &self.sub) else {
            return;
        };
        let mut last = None;
        while let Ok(Some(t)) = sub.receive() {
            last = Some((t.tick, t.misses, t.stale));
        }
        if let Some((tick, misses, stale)) = last {
            bar.set_position(tick + 1);
            bar.set_message(format!("misses {misses}  stale {stale}"));
        }
    }

    /// Clears the bar.
    pub fn finish(&self) {
        if let Some(b) = &self.bar {
            b.finish_and_clear();
        }
    }
}
