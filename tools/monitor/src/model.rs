//! The view model: what the monitor shows, computed from the run's messages
//! alone (any [`shared::feed::Feed`]), without a terminal, so it is
//! unit-tested on made-up messages.
//!
//! Definitions (those of `tools::metrics`, docs/MODEL.md): with n the
//! surface's unit normal and t = (−n_y, n_x) its tangent, the tangential error
//! is e_t = t·(x_ref − x) and the normal error e_n = n·(x_cmd − x), x the
//! end-effector of the state the controller used (`state_tick`). Force is the
//! state's measured normal force f_n against the telemetry's set-point f_ref.
//! Run time is the state's sample time `t` (wall time on a clock, simulated
//! time in lockstep); the windows and the per-second lateness are in run time.
//! Errors are in µm: the laws hold them to micrometres, where mm shows zeros.

use shared::feed::Message;
use shared::msg::{telemetry_flags, PlantState, Telemetry};

use crate::series::{PerSecond, Rate, SecondStats, Window};

/// Slots of the state ring used to join a telemetry sample with its state.
const JOIN: usize = 4096;

/// How a run ended, as its last messages tell.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Ending {
    /// The telemetry of the last tick arrived (flag `FINAL`).
    Completed,
    /// The controller safe-stopped (flag `SAFE_STOP`).
    SafeStop,
    /// Neither: the controller went without a last word (killed, stopped).
    Gone,
}

impl Ending {
    /// For people.
    pub fn describe(self) -> &'static str {
        match self {
            Ending::Completed => "completed",
            Ending::SafeStop => "safe stop",
            Ending::Gone => "controller gone",
        }
    }
}

/// Everything the monitor shows about one run.
#[derive(Debug, Clone)]
pub struct View {
    /// Measured normal force f_n (N), by run time.
    pub force: Window,
    /// Force set-point f_ref (N), by run time.
    pub set_point: Window,
    /// Tangential tracking error e_t (µm), by run time.
    pub err_t: Window,
    /// Normal tracking error e_n (µm), by run time.
    pub err_n: Window,
    /// Release lateness per second of run time.
    pub lateness: PerSecond,
    rate: Rate,
    /// The newest telemetry.
    pub last_telemetry: Option<Telemetry>,
    /// The newest state.
    pub last_state: Option<PlantState>,
    /// Telemetry samples received.
    pub telemetry_seen: u64,
    /// State samples received.
    pub states_seen: u64,
    /// First telemetry tick received.
    pub first_tick: Option<u64>,
    /// Ticks flagged `SKIPPED` received.
    pub skipped_seen: u64,
    /// Ticks flagged `SATURATED` received.
    pub saturated_seen: u64,
    /// The surface's unit normal: given (from the scenario) or inferred from
    /// the telemetry (x_cmd − x_ref lies along it).
    normal: Option<[f64; 2]>,
    states: Vec<Option<PlantState>>,
    // Telemetry whose state had not arrived yet, by state tick.
    waiting: Vec<Option<Telemetry>>,
}

impl View {
    /// An empty view showing the last `window_s` seconds; `normal` is the
    /// surface's normal when known (the scenario's), else it is inferred.
    pub fn new(window_s: f64, normal: Option<[f64; 2]>) -> Self {
        let normal = normal.and_then(unit);
        Self {
            force: Window::new(window_s),
            set_point: Window::new(window_s),
            err_t: Window::new(window_s),
            err_n: Window::new(window_s),
            lateness: PerSecond::default(),
            rate: Rate::default(),
            last_telemetry: None,
            last_state: None,
            telemetry_seen: 0,
            states_seen: 0,
            first_tick: None,
            skipped_seen: 0,
            saturated_seen: 0,
            normal,
            states: vec![None; JOIN],
            waiting: vec![None; JOIN],
        }
    }

    /// Sets the surface normal once it is known (overrides an inferred one).
    pub fn set_normal(&mut self, normal: [f64; 2]) {
        if let Some(n) = unit(normal) {
            self.normal = Some(n);
        }
    }

    /// The surface normal used for the errors, if known yet.
    pub fn normal(&self) -> Option<[f64; 2]> {
        self.normal
    }

    /// Takes one message.
    pub fn on_message(&mut self, m: Message) {
        match m {
            Message::State(s) => self.on_state(s),
            Message::Telemetry(t) => self.on_telemetry(t),
            Message::Command(_) => {}
        }
    }

    fn on_state(&mut self, s: PlantState) {
        self.states_seen += 1;
        self.force.push(s.t, s.f_n);
        self.rate.push(s.tick, s.stamp_ns);
        let slot = (s.tick % JOIN as u64) as usize;
        self.states[slot] = Some(s);
        self.last_state = Some(s);
        if let Some(t) = self.waiting[slot].take() {
            if t.state_tick == s.tick {
                self.errors(&t, &s);
            }
        }
    }

    fn on_telemetry(&mut self, t: Telemetry) {
        self.telemetry_seen += 1;
        self.first_tick.get_or_insert(t.tick);
        if t.flags & telemetry_flags::SKIPPED != 0 {
            self.skipped_seen += 1;
        }
        if t.flags & telemetry_flags::SATURATED != 0 {
            self.saturated_seen += 1;
        }
        self.set_point.push(t.t, t.f_ref);
        self.lateness.push(t.t, t.lateness_ns);
        if self.normal.is_none() {
            // x_cmd = x_ref − n·δ, and δ > 0 (pressing) as the run starts:
            // the first clear offset gives n, kept for the rest of the run.
            let d = [t.x_cmd[0] - t.x_ref[0], t.x_cmd[1] - t.x_ref[1]];
            if d[0].hypot(d[1]) > 1e-9 {
                self.normal = unit([-d[0], -d[1]]);
            }
        }
        let slot = (t.state_tick % JOIN as u64) as usize;
        match self.states[slot] {
            Some(s) if s.tick == t.state_tick => self.errors(&t, &s),
            _ => self.waiting[slot] = Some(t),
        }
        if self.last_telemetry.is_none_or(|l| t.tick >= l.tick) {
            self.last_telemetry = Some(t);
        }
    }

    fn errors(&mut self, t: &Telemetry, s: &PlantState) {
        let Some(n) = self.normal else {
            return;
        };
        let tg = [-n[1], n[0]];
        let e_t = tg[0] * (t.x_ref[0] - s.ee[0]) + tg[1] * (t.x_ref[1] - s.ee[1]);
        let e_n = n[0] * (t.x_cmd[0] - s.ee[0]) + n[1] * (t.x_cmd[1] - s.ee[1]);
        self.err_t.push(t.t, e_t * 1e6);
        self.err_n.push(t.t, e_n * 1e6);
    }

    /// The newest tick (telemetry's, else the state's).
    pub fn tick(&self) -> Option<u64> {
        self.last_telemetry
            .map(|t| t.tick)
            .or(self.last_state.map(|s| s.tick))
    }

    /// Ticks per second, from the states' stamps.
    pub fn rate_per_s(&self) -> Option<f64> {
        self.rate.per_s()
    }

    /// The period the run's own numbers imply: state time over state tick (s).
    pub fn period_s(&self) -> Option<f64> {
        let t = self.last_telemetry?;
        (t.state_tick > 0 && t.t > 0.0).then(|| t.t / t.state_tick as f64)
    }

    /// Cumulative misses, stale and rejected ticks, and the current run of
    /// consecutive misses, from the newest telemetry.
    pub fn counts(&self) -> Option<Counts> {
        self.last_telemetry.map(|t| Counts {
            misses: t.misses,
            stale: t.stale,
            rejected: t.rejected,
            consecutive: t.consecutive_misses,
        })
    }

    /// Ticks between the first and the newest telemetry that this monitor did
    /// not receive (its buffer overflowed: the run went faster than it reads).
    pub fn unseen(&self) -> u64 {
        match (self.first_tick, self.last_telemetry) {
            (Some(f), Some(l)) => (l.tick - f + 1).saturating_sub(self.telemetry_seen),
            _ => 0,
        }
    }

    /// The lateness statistics of the seconds kept.
    pub fn lateness_stats(&self) -> Vec<SecondStats> {
        self.lateness.stats()
    }

    /// How the run ended, from its newest telemetry (for a feed that ended).
    pub fn ending(&self) -> Ending {
        match self.last_telemetry {
            Some(t) if t.flags & telemetry_flags::FINAL != 0 => Ending::Completed,
            Some(t) if t.flags & telemetry_flags::SAFE_STOP != 0 => Ending::SafeStop,
            _ => Ending::Gone,
        }
    }

    /// The newest telemetry's flags, by name.
    pub fn flag_names(&self) -> Vec<&'static str> {
        let Some(t) = self.last_telemetry else {
            return Vec::new();
        };
        FLAG_NAMES
            .iter()
            .filter(|(bit, _)| t.flags & bit != 0)
            .map(|(_, n)| *n)
            .collect()
    }
}

/// The running totals of one run.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Counts {
    /// Deadline misses.
    pub misses: u64,
    /// Ticks without a new state.
    pub stale: u64,
    /// States rejected.
    pub rejected: u64,
    /// The current run of consecutive misses.
    pub consecutive: u32,
}

const FLAG_NAMES: [(u32, &str); 9] = [
    (telemetry_flags::MISS, "miss"),
    (telemetry_flags::STALE, "stale"),
    (telemetry_flags::REJECTED, "rejected"),
    (telemetry_flags::SAFE_STOP, "safe-stop"),
    (telemetry_flags::SATURATED, "saturated"),
    (telemetry_flags::HOLD, "hold"),
    (telemetry_flags::SAFE, "safe"),
    (telemetry_flags::FINAL, "final"),
    (telemetry_flags::SKIPPED, "skipped"),
];

/// A view fed `ticks` ticks of a 1 kHz run pressing `f_n` against 10 N, with
/// 20 µs lateness, 2 misses, the last tick FINAL (for the other modules' tests).
#[cfg(test)]
pub(crate) fn fixture(ticks: u64, f_n: f64) -> View {
    let mut v = View::new(5.0, Some([0.0, 1.0]));
    for k in 0..ticks {
        v.on_message(Message::State(PlantState {
            tick: k,
            stamp_ns: k * 1_000_000,
            t: k as f64 * 1e-3,
            f_n,
            ..PlantState::default()
        }));
        v.on_message(Message::Telemetry(Telemetry {
            tick: k,
            state_tick: k,
            t: k as f64 * 1e-3,
            f_ref: 10.0,
            lateness_ns: 20_000,
            misses: 2,
            flags: if k + 1 == ticks {
                telemetry_flags::FINAL
            } else {
                0
            },
            ..Telemetry::default()
        }));
    }
    v
}

fn unit(v: [f64; 2]) -> Option<[f64; 2]> {
    let n = v[0].hypot(v[1]);
    (n.is_finite() && n > 0.0).then(|| [v[0] / n, v[1] / n])
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Tick `k` of a 1 kHz run on the floor y = 0 (normal +y), pressing 10 N.
    fn state(k: u64) -> PlantState {
        PlantState {
            tick: k,
            stamp_ns: 1_000_000_000 + k * 1_000_000,
            t: k as f64 * 1e-3,
            ee: [0.3 + k as f64 * 1e-5, -0.001],
            f_n: 9.5,
            ..PlantState::default()
        }
    }

    fn telemetry(k: u64) -> Telemetry {
        Telemetry {
            tick: k,
            state_tick: k,
            t: k as f64 * 1e-3,
            x_ref: [0.3 + k as f64 * 1e-5 + 0.002, 0.0],
            x_cmd: [0.3 + k as f64 * 1e-5 + 0.002, -0.0015],
            f_ref: 10.0,
            lateness_ns: 1000 * (k as i64 % 100),
            misses: k / 500,
            stale: 1,
            rejected: 0,
            ..Telemetry::default()
        }
    }

    fn fed(ticks: std::ops::Range<u64>, normal: Option<[f64; 2]>) -> View {
        let mut v = View::new(5.0, normal);
        for k in ticks {
            v.on_message(Message::State(state(k)));
            v.on_message(Message::Telemetry(telemetry(k)));
        }
        v
    }

    #[test]
    fn force_set_point_and_errors_follow_the_messages() {
        let v = fed(0..2000, Some([0.0, 2.0]));
        assert_eq!(v.force.last(), Some((1.999, 9.5)));
        assert_eq!(v.set_point.last(), Some((1.999, 10.0)));
        let (_, e_t) = v.err_t.last().expect("e_t");
        let (_, e_n) = v.err_n.last().expect("e_n");
        // Tangent (-1, 0): e_t = -(x_ref - x) = -2000 µm; e_n = (-1.5 + 1) mm.
        assert!((e_t + 2000.0).abs() < 1e-6, "{e_t}");
        assert!((e_n + 500.0).abs() < 1e-6, "{e_n}");
        assert_eq!(v.tick(), Some(1999));
        assert_eq!(
            v.counts(),
            Some(Counts {
                misses: 3,
                stale: 1,
                rejected: 0,
                consecutive: 0
            })
        );
        let hz = v.rate_per_s().expect("rate");
        assert!((hz - 1000.0).abs() < 1e-6, "{hz}");
        assert!((v.period_s().expect("period") - 1e-3).abs() < 1e-12);
        assert_eq!(v.unseen(), 0);
    }

    #[test]
    fn lateness_is_summarised_per_second_of_run_time() {
        let v = fed(0..2500, Some([0.0, 1.0]));
        let s = v.lateness_stats();
        assert_eq!(s.len(), 3);
        assert_eq!((s[0].second, s[0].samples), (0, 1000));
        // Lateness 0, 1, …, 99 µs, ten of each: HdrHistogram's figures at 3
        // significant digits (the highest value equivalent to 49, 98, 99 µs).
        assert_eq!((s[0].p50, s[0].p99, s[0].max), (49_023, 98_047, 99_007));
        assert_eq!((s[2].second, s[2].samples), (2, 500));
    }

    #[test]
    fn telemetry_before_its_state_is_joined_when_the_state_comes() {
        let mut v = View::new(5.0, Some([0.0, 1.0]));
        v.on_message(Message::Telemetry(telemetry(7)));
        assert!(v.err_t.is_empty());
        v.on_message(Message::State(state(7)));
        assert_eq!(v.err_t.len(), 1);
        assert_eq!(v.err_n.len(), 1);
    }

    #[test]
    fn the_normal_is_inferred_from_the_references_when_not_given() {
        let v = fed(0..10, None);
        let n = v.normal().expect("inferred");
        assert!((n[0]).abs() < 1e-9 && (n[1] - 1.0).abs() < 1e-9, "{n:?}");
        let (_, e_n) = v.err_n.last().expect("e_n");
        assert!((e_n + 500.0).abs() < 1e-6, "{e_n}");
        // Without a normal and equal references there is nothing to show.
        let mut w = View::new(5.0, None);
        let mut t = telemetry(1);
        t.x_cmd = t.x_ref;
        w.on_message(Message::State(state(1)));
        w.on_message(Message::Telemetry(t));
        assert!(w.err_t.is_empty() && w.normal().is_none());
    }

    #[test]
    fn ticks_the_monitor_missed_and_the_ending_are_told() {
        let mut v = View::new(5.0, None);
        for k in [10, 11, 15] {
            v.on_message(Message::Telemetry(telemetry(k)));
        }
        assert_eq!(v.unseen(), 3);
        assert_eq!(v.ending(), Ending::Gone);
        let mut last = telemetry(16);
        last.flags = telemetry_flags::FINAL | telemetry_flags::MISS;
        v.on_message(Message::Telemetry(last));
        assert_eq!(v.ending(), Ending::Completed);
        assert_eq!(v.flag_names(), ["miss", "final"]);
        let mut stop = telemetry(17);
        stop.flags = telemetry_flags::SAFE_STOP;
        v.on_message(Message::Telemetry(stop));
        assert_eq!(v.ending(), Ending::SafeStop);
        // An older sample never replaces the newest.
        v.on_message(Message::Telemetry(telemetry(3)));
        assert_eq!(v.tick(), Some(17));
    }
}
