//! The closed loop with the realtime run's failures injected on a schedule
//! ([`FaultSchedule`]), around the processes' own input policy and command
//! guard.
//!
//! Its modules: `schedule` (the faults and their grammar), `counts` (what
//! the run went through, and its words), `plant` (the realtime plant behind
//! its command guard, and the commands in flight).

mod counts;
mod plant;
mod schedule;

use controller::{ControlOutput, Controller, ControllerError};
use shared::delay::{DelayLog, DelaySummary};
use shared::safety::{self, Decision, Envelope, InputPolicy};
use shared::scenario::ControllerKind;
use shared::Scenario;

use runfolder::record::TickRecord;

use super::{envelope_reading, observe, record};
pub use counts::{FaultCounts, StopCause};
use plant::{InFlight, RealtimePlant, STOP_FLAGS};
pub use schedule::{Fault, FaultParseError, FaultRangeError, FaultSchedule};

/// [`run_collect`](super::run_collect) with `faults` injected, the controller's input policy
/// (`runtime.stale_ticks`, `runtime.safe_policy`, `runtime.plant_lost_ticks`:
/// hold the last command, then the safe output, then the safe stop) and the
/// realtime plant's command guard (hold, timeout, safe stop), and the
/// controller's miss limit (`runtime.max_consecutive_misses` missed releases
/// in a row: the safe stop). Per period k:
/// the plant steps to sample k (unless stalled), then the controller's
/// release k takes the newest visible state. After a safe stop the
/// controller sends nothing more (the process has ended).
///
/// Record k holds the true plant sample of tick k, the controller's output of
/// release k (the last one sent if the release was missed or held; its
/// references re-sampled at t_k, with the force shift it carries, when it was
/// not computed from sample k), and as `tau` the torque the plant applied
/// from sample k to k+1.
pub fn run_with_faults(
    scenario: &Scenario,
    kind: ControllerKind,
    faults: &FaultSchedule,
) -> Result<(Vec<TickRecord>, FaultCounts), ControllerError> {
    run_with_faults_and_delay(scenario, kind, faults).map(|(r, c, _)| (r, c))
}

/// [`run_with_faults`], with the loop delay the law measured
/// (`summary.json` `delay`).
pub fn run_with_faults_and_delay(
    scenario: &Scenario,
    kind: ControllerKind,
    faults: &FaultSchedule,
) -> Result<(Vec<TickRecord>, FaultCounts, DelaySummary), ControllerError> {
    let n = scenario.ticks();
    let cap = usize::try_from(n + 1).unwrap_or(0);
    let rt = &scenario.runtime;
    let mut ctrl = Controller::new(scenario, kind)?;
    let late_state = |k: u64| -> u64 {
        faults
            .at(k)
            .map(|f| match f {
                Fault::StateLost => u64::MAX,
                Fault::StateLate(d) => u64::from(d),
                _ => 0,
            })
            .max()
            .unwrap_or(0)
    };
    let mut plant = RealtimePlant::new(scenario, cap, late_state(0));
    let mut cmds: Vec<InFlight> = Vec::with_capacity(cap);
    let mut outs: Vec<ControlOutput> = Vec::with_capacity(cap);
    // Telemetry's `delay_measured` at each release.
    let mut measured: Vec<u32> = Vec::with_capacity(cap);
    let mut delay = DelayLog::new(scenario.controller.delay.declared_periods);
    // The tick a held or safe command repeats (0 before any: the process's).
    let mut last_answer = 0u64;
    let mut fresh: Vec<bool> = Vec::with_capacity(cap);
    let mut counts = FaultCounts::default();
    let mut stalled_until = 0u64;
    let mut consumed: Option<u64> = None;
    let mut policy = InputPolicy::<ControlOutput>::new(rt);
    let mut env = Envelope::for_law(scenario, kind);
    let miss_limit = rt.max_consecutive_misses(&scenario.timing);
    let mut misses_in_a_row = 0u32;
    for k in 0..n {
        for f in faults.at(k) {
            if let Fault::PlantStall(d) = f {
                stalled_until = stalled_until.max(k + u64::from(d));
            }
        }
        if k > 0 && k >= stalled_until {
            plant.catch_up(k, k, &cmds, late_state);
        }
        let stopped = counts.safe_stop_at.is_some();
        if stopped || faults.at(k).any(|f| f == Fault::ReleaseMissed) {
            if stopped {
                counts.after_stop += 1;
                outs.push(policy.held().unwrap_or_else(|| ctrl.safe_output()));
            } else {
                counts.missed += 1;
                misses_in_a_row = misses_in_a_row.saturating_add(1);
                if miss_limit > 0 && misses_in_a_row >= miss_limit {
                    // The controller's miss limit: no command for the missed
                    // release, then the safe stop (the process exits 1).
                    counts.safe_stop_at = Some(k);
                    counts.stop_cause = Some(StopCause::Misses(miss_limit));
                    counts.last_state = consumed;
                    let out = policy.safe().unwrap_or_else(|| ctrl.safe_output());
                    cmds.push(InFlight::safe_stop(k, last_answer, out.tau, k + 1));
                    outs.push(out);
                } else {
                    outs.push(policy.held().unwrap_or_else(|| ctrl.safe_output()));
                }
            }
            measured.push(delay.last_measured());
            fresh.push(false);
            continue;
        }
        misses_in_a_row = 0;
        // The newest sample visible at release k.
        let produced = plant.samples.len() as u64;
        let newest = (0..produced)
            .rev()
            .take_while(|s| consumed.is_none_or(|c| *s > c))
            .find(|s| plant.visible_from[*s as usize] <= k);
        let decision = policy.decide(match newest {
            Some(_) => safety::Input::Fresh,
            None => safety::Input::Stale,
        });
        let mut flags = 0;
        let mut envelope_stop = false;
        let out = match (decision, newest) {
            (Decision::Step, Some(s)) => {
                counts.fresh += 1;
                if s < k {
                    counts.old_states += 1;
                }
                if let Some(c) = consumed {
                    counts.max_gap = counts.max_gap.max(s - c);
                }
                consumed = Some(s);
                last_answer = s;
                let o = ctrl.step(&observe(&plant.samples[s as usize]));
                delay.step(o.delay.measured, o.delay.declared);
                policy.stepped(o);
                if let Some(v) = env.check(&envelope_reading(k, &plant.samples[s as usize], &o)) {
                    // The controller process sends this tick's command,
                    // then the safe stop, and exits.
                    counts.safe_stop_at = Some(k);
                    counts.stop_cause = Some(StopCause::Envelope(v));
                    counts.last_state = consumed;
                    envelope_stop = true;
                }
                o
            }
            (Decision::Hold, _) => {
                counts.stale += 1;
                counts.held += 1;
                policy.held().unwrap_or_else(|| ctrl.safe_output())
            }
            (Decision::PlantLost, _) => {
                // The controller stops: its last command is the safe stop.
                counts.stale += 1;
                counts.safe_stop_at = Some(k);
                counts.stop_cause = Some(StopCause::PlantLost);
                counts.last_state = consumed;
                flags = STOP_FLAGS;
                policy.safe().unwrap_or_else(|| ctrl.safe_output())
            }
            _ => {
                counts.stale += 1;
                counts.safe += 1;
                policy.safe().unwrap_or_else(|| ctrl.safe_output())
            }
        };
        let late = faults
            .at(k)
            .map(|f| match f {
                Fault::CommandLate(d) => u64::from(d),
                _ => 0,
            })
            .max()
            .unwrap_or(0);
        cmds.push(InFlight {
            release: k,
            answers: last_answer,
            tau: out.tau,
            flags,
            arrives: k + 1 + late,
        });
        policy.sent(out);
        if envelope_stop {
            let safe = policy.safe().unwrap_or_else(|| ctrl.safe_output());
            cmds.push(InFlight::safe_stop(k, last_answer, safe.tau, k + 1 + late));
        }
        outs.push(out);
        measured.push(delay.last_measured());
        fresh.push(newest == Some(k));
    }
    // The step after the last sample, so every record has its applied torque.
    plant.catch_up(n, n.max(stalled_until), &cmds, late_state);
    counts.plant_safe = plant.plant_safe;
    counts.releases = n;
    let recs = outs
        .iter()
        .enumerate()
        .map(|(k, o)| {
            let s = &plant.samples[k];
            let mut r = record(s, o, measured[k]);
            r.tau = [plant.applied[k].x, plant.applied[k].y];
            if !fresh[k] {
                // A held or missed release, or one on an older state: what it
                // stood for at this tick is the reference now, shifted by the
                // force shift it carries.
                let now = ctrl.trajectory().sample(s.t).p;
                let cmd = now + (o.x_cmd - o.x_ref);
                r.x_ref = [now.x, now.y];
                r.x_cmd = [cmd.x, cmd.y];
            }
            r
        })
        .collect();
    Ok((recs, counts, delay.summary()))
}

#[cfg(test)]
mod tests;
