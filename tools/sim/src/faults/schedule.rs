//! The fault schedule: which [`Fault`] happens at which tick, its grammar
//! (`KIND[:N]@TICK[/EVERY[..UNTIL]]`, [`FaultSchedule::parse`]) and the check
//! that each of its rules injects something into the run at hand.

use serde::Serialize;

/// A failure of the realtime loop, injected at one tick by [`run_with_faults`](super::run_with_faults).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Fault {
    /// The plant's sample of this tick never reaches the controller.
    StateLost,
    /// The sample of this tick becomes visible to the controller this many
    /// releases late (a newer sample visible by then supersedes it).
    StateLate(u32),
    /// The controller misses this release (an overrun): no command is sent,
    /// the plant holds the previous one.
    ReleaseMissed,
    /// The command of this release reaches the plant this many periods late
    /// (the plant holds its previous command meanwhile).
    CommandLate(u32),
    /// The plant is descheduled for this many periods from this tick on, then
    /// catches up: it steps the missed periods back to back with the newest
    /// command it has by then and publishes their samples at once (what
    /// `plant_sim`'s realtime loop does after oversleeping). The controller
    /// sees no new state meanwhile.
    PlantStall(u32),
}

/// Which faults happen at which tick: rules `fault` at `first`,
/// `first + every`, … before `until`.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct FaultSchedule {
    pub(super) rules: Vec<Rule>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Rule {
    fault: Fault,
    first: u64,
    every: u64,
    until: u64,
}

impl FaultSchedule {
    /// No fault: [`run_with_faults`](super::run_with_faults) is then [`run`](crate::run).
    pub fn none() -> Self {
        Self::default()
    }

    /// Adds `fault` at `tick`.
    pub fn with(self, tick: u64, fault: Fault) -> Self {
        self.every(fault, tick, 1, tick.saturating_add(1))
    }

    /// Adds `fault` at `first`, `first + every`, … before `until`
    /// (`every` 0 counts as 1).
    pub fn every(mut self, fault: Fault, first: u64, every: u64, until: u64) -> Self {
        self.rules.push(Rule {
            fault,
            first,
            every: every.max(1),
            until,
        });
        self
    }

    /// True when nothing is injected.
    pub fn is_empty(&self) -> bool {
        self.rules.is_empty()
    }

    /// The faults at `tick`, in the order their rules were added.
    pub fn at(&self, tick: u64) -> impl Iterator<Item = Fault> + '_ {
        self.rules
            .iter()
            .filter(move |r| {
                tick >= r.first && tick < r.until && (tick - r.first).is_multiple_of(r.every)
            })
            .map(|r| r.fault)
    }
}

impl Fault {
    /// The schedule's spelling of the fault: `lost`, `late:2`, `stall:8`, ...
    fn spec(self) -> String {
        match self {
            Self::StateLost => "lost".into(),
            Self::StateLate(d) => format!("late:{d}"),
            Self::ReleaseMissed => "miss".into(),
            Self::CommandLate(d) => format!("cmd-late:{d}"),
            Self::PlantStall(d) => format!("stall:{d}"),
        }
    }

    /// What the fault does, for messages.
    fn what(self) -> &'static str {
        match self {
            Self::StateLost => "state lost",
            Self::StateLate(_) => "state late",
            Self::ReleaseMissed => "release missed",
            Self::CommandLate(_) => "command late",
            Self::PlantStall(_) => "plant stalled",
        }
    }
}

impl std::fmt::Display for Rule {
    /// The rule in the schedule's grammar, `KIND[:N]@TICK[/EVERY[..UNTIL]]`.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}@{}", self.fault.spec(), self.first)?;
        if self.until == self.first.saturating_add(1) {
            return Ok(());
        }
        write!(f, "/{}", self.every)?;
        if self.until != u64::MAX {
            write!(f, "..{}", self.until)?;
        }
        Ok(())
    }
}

/// A fault schedule item that cannot inject anything into the run at hand.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("fault schedule item `{item}` ({what}) injects nothing: {why} (this run has ticks 0..={last}, {ticks} in all)")]
pub struct FaultRangeError {
    /// The item at fault, in the schedule's grammar.
    pub item: String,
    /// The fault, in words.
    pub what: &'static str,
    /// Why it injects nothing.
    pub why: String,
    /// The run's number of ticks (`scenario.ticks()`).
    pub ticks: u64,
    /// The run's last tick.
    pub last: u64,
}

impl FaultSchedule {
    /// Checks that every rule injects something into a run of `ticks` ticks
    /// (0 .. ticks − 1): a TICK within the run, an UNTIL after the TICK, and
    /// a delay N of at least 1 for `late`, `cmd-late` and `stall`. A rule
    /// that could inject nothing is a mistake in the schedule (a typo in a
    /// tick, a schedule meant for a longer run), not an experiment.
    pub fn check_run(&self, ticks: u64) -> Result<(), FaultRangeError> {
        for r in &self.rules {
            let err = |why: String| FaultRangeError {
                item: r.to_string(),
                what: r.fault.what(),
                why,
                ticks,
                last: ticks.saturating_sub(1),
            };
            if let Fault::StateLate(0) | Fault::CommandLate(0) | Fault::PlantStall(0) = r.fault {
                return Err(err("N = 0 delays nothing".into()));
            }
            if r.until <= r.first {
                return Err(err(format!(
                    "UNTIL {} is not after TICK {}, so no tick is in the rule",
                    r.until, r.first
                )));
            }
            if r.first >= ticks {
                return Err(err(format!(
                    "TICK {} is past the run's last tick {}",
                    r.first,
                    ticks.saturating_sub(1)
                )));
            }
        }
        Ok(())
    }
}

/// Why a fault schedule could not be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("fault schedule item `{item}`: {why} (expected KIND[:N]@TICK[/EVERY[..UNTIL]], KIND one of lost, late:N, miss, cmd-late:N, stall:N)")]
pub struct FaultParseError {
    /// The item at fault.
    pub item: String,
    /// What is wrong with it.
    pub why: &'static str,
}

impl FaultSchedule {
    /// Reads a schedule from comma-separated items `KIND[:N]@TICK[/EVERY[..UNTIL]]`:
    /// `lost@500` (state 500 lost), `late:2@500` (state 500 two releases
    /// late), `miss@500` (release 500 missed), `cmd-late:1@500` (command 500
    /// one period late), `stall:10@500` (plant stalled 10 periods from 500);
    /// `/EVERY` repeats the fault every EVERY ticks before UNTIL (default: to
    /// the end of the run).
    pub fn parse(text: &str) -> Result<Self, FaultParseError> {
        let mut out = Self::none();
        for item in text.split(',').map(str::trim).filter(|s| !s.is_empty()) {
            let err = |why| FaultParseError {
                item: item.to_string(),
                why,
            };
            let (kind, when) = item.split_once('@').ok_or_else(|| err("no `@TICK`"))?;
            let (name, arg) = match kind.split_once(':') {
                Some((n, a)) => (n, Some(a.parse::<u32>().map_err(|_| err("bad count N"))?)),
                None => (kind, None),
            };
            let fault = match (name, arg) {
                ("lost", None) => Fault::StateLost,
                ("late", Some(d)) => Fault::StateLate(d),
                ("miss", None) => Fault::ReleaseMissed,
                ("cmd-late", Some(d)) => Fault::CommandLate(d),
                ("stall", Some(d)) => Fault::PlantStall(d),
                _ => return Err(err("unknown kind or missing/extra `:N`")),
            };
            let num = |t: &str| t.parse::<u64>().map_err(|_| err("bad tick number"));
            match when.split_once('/') {
                None => out = out.with(num(when)?, fault),
                Some((first, rep)) => {
                    let (every, until) = match rep.split_once("..") {
                        Some((e, u)) => (num(e)?, num(u)?),
                        None => (num(rep)?, u64::MAX),
                    };
                    if every == 0 {
                        return Err(err("EVERY must be > 0"));
                    }
                    out = out.every(fault, num(first)?, every, until);
                }
            }
        }
        Ok(out)
    }
}
