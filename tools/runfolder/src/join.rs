//! The join of a run's telemetry with its states into `ticks.csv` rows, by
//! the logger's rule (`tools/logger/src/lib.rs`, "Joining"): a row is one
//! telemetry sample joined with the state of its `state_tick`, written once
//! that state is there or once a later state proves it will not come (then
//! the state's values are NaN); states are kept in a ring of [`RING`] slots,
//! and a queue of [`RING`]` / 2` rows waiting for their state writes its
//! oldest as it is.
//!
//! Fed the samples in the order the logger took them (the order they sit in
//! `run.mcap`, which the logger writes as it takes them), [`Join`] gives
//! the rows of `ticks.csv` bit for bit ([`crate::recording::read_run`]).

use std::collections::VecDeque;

use shared::msg::{PlantState, Telemetry};

use crate::record::TickRecord;

/// Slots of the state ring, a power of two: the logger's `logger::RING`
/// (a test of the logger's checks that they are equal).
pub const RING: usize = 1 << 13;
const MASK: u64 = RING as u64 - 1;

/// The `ticks.csv` row of telemetry `t` joined with `state`, the state of
/// its `state_tick` (`None`: lost, the state's values NaN and `t` the
/// telemetry's).
pub fn row(t: &Telemetry, state: Option<&PlantState>) -> TickRecord {
    let nan2 = [f64::NAN; 2];
    TickRecord {
        tick: t.tick,
        t: state.map_or(t.t, |s| s.t),
        q: state.map_or(nan2, |s| s.q),
        dq: state.map_or(nan2, |s| s.dq),
        x: state.map_or(nan2, |s| s.ee),
        x_ref: t.x_ref,
        x_cmd: t.x_cmd,
        f_n: state.map_or(f64::NAN, |s| s.f_n),
        f_ref: t.f_ref,
        tau: t.tau,
        gains_position: t.gains_position,
        gains_force: t.gains_force,
        penetration: state.map_or(f64::NAN, |s| s.penetration),
        applied_age: state.map_or(f64::NAN, |s| TickRecord::applied_cell(s.applied())),
        delay_measured: f64::from(t.delay_measured),
        delay_used: f64::from(t.delay_used),
    }
}

/// The rows of a run, joined as the logger joins them.
pub struct Join {
    states: Vec<Option<PlantState>>,
    newest: Option<u64>,
    pending: VecDeque<Telemetry>,
    rows: Vec<TickRecord>,
    incomplete: u64,
}

impl Default for Join {
    fn default() -> Self {
        Self::new()
    }
}

impl Join {
    /// An empty join.
    pub fn new() -> Self {
        Self {
            states: vec![None; RING],
            newest: None,
            pending: VecDeque::new(),
            rows: Vec::new(),
            incomplete: 0,
        }
    }

    /// Takes a state (of a tick of the run).
    pub fn state(&mut self, s: &PlantState) {
        self.states[(s.tick & MASK) as usize] = Some(*s);
        self.newest = Some(self.newest.map_or(s.tick, |n| n.max(s.tick)));
        self.emit(false);
    }

    /// Takes the telemetry of a tick logged (in order, of a tick of the run).
    pub fn telemetry(&mut self, t: &Telemetry) {
        if self.pending.len() >= RING / 2 {
            self.emit_front();
        }
        self.pending.push_back(*t);
        self.emit(false);
    }

    /// The rows, every queued one written; and how many have no state.
    pub fn finish(mut self) -> (Vec<TickRecord>, u64) {
        self.emit(true);
        (self.rows, self.incomplete)
    }

    fn get(&self, tick: u64) -> Option<&PlantState> {
        self.states[(tick & MASK) as usize]
            .as_ref()
            .filter(|s| s.tick == tick)
    }

    fn emit(&mut self, force: bool) {
        while let Some(t) = self.pending.front() {
            let st = t.state_tick;
            let ready = self.get(st).is_some() || self.newest.is_some_and(|n| n > st);
            if !(force || ready) {
                break;
            }
            self.emit_front();
        }
    }

    fn emit_front(&mut self) {
        let Some(t) = self.pending.pop_front() else {
            return;
        };
        let state = self.get(t.state_tick).copied();
        self.incomplete += u64::from(state.is_none());
        self.rows.push(row(&t, state.as_ref()));
    }
}

#[cfg(test)]
pub(crate) mod tests {
    use super::*;

    /// A state of `tick` (also the recording's tests').
    pub(crate) fn state(tick: u64) -> PlantState {
        PlantState {
            tick,
            t: tick as f64 * 1e-3,
            q: [tick as f64, 1.0],
            ..Default::default()
        }
    }

    fn tel(tick: u64, state_tick: u64) -> Telemetry {
        Telemetry {
            tick,
            state_tick,
            t: tick as f64 * 1e-3,
            ..Default::default()
        }
    }

    #[test]
    fn a_row_waits_for_its_state_and_a_later_state_proves_it_lost() {
        let mut j = Join::new();
        j.telemetry(&tel(0, 0));
        j.state(&state(0));
        j.telemetry(&tel(1, 1));
        // State 1 lost: state 2 proves it.
        j.state(&state(2));
        j.telemetry(&tel(2, 2));
        // Stale: tick 3 used state 2 again.
        j.telemetry(&tel(3, 2));
        let (rows, incomplete) = j.finish();
        assert_eq!(
            rows.iter().map(|r| r.tick).collect::<Vec<_>>(),
            [0, 1, 2, 3]
        );
        assert_eq!(incomplete, 1);
        assert_eq!(rows[0].q, [0.0, 1.0]);
        assert!(rows[1].q[0].is_nan() && rows[1].f_n.is_nan());
        assert_eq!(rows[1].t, 1e-3, "no state: the telemetry's time");
        assert_eq!(rows[3].q, [2.0, 1.0]);
        assert_eq!(rows[3].applied_age, crate::record::NOT_REPORTED);
    }

    #[test]
    fn a_state_overwritten_in_the_ring_is_lost_as_in_the_logger() {
        let mut j = Join::new();
        j.state(&state(0));
        j.state(&state(RING as u64));
        j.telemetry(&tel(0, 0));
        let (rows, incomplete) = j.finish();
        assert!(rows[0].q[0].is_nan());
        assert_eq!(incomplete, 1);
    }
}
