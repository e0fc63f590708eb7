//! One tick of every mode, once its input is decided: the input policy's
//! choice (step the law, hold, safe output, plant lost), the command and the
//! telemetry it publishes, and what it measures; on a tick that stepped the
//! law, the safety envelope (checked once the command is out: a limit broken
//! for its hold ends the run with the safe stop after this tick); the
//! telemetry of a skipped release; the final `SAFE_STOP`.

use anyhow::Result;
use controller::misses::MissRow;
use controller::Observation;
use nalgebra::Vector2;
use shared::msg::{
    command_flags as cf, state_flags as sf, telemetry_flags as tf, JointCommand, PlantState,
    Telemetry,
};
use shared::safety::{self, envelope, Decision, Reading};
use shared::scenario::MAX_LOOP_DELAY;

use super::{Input, Loop, Mode, Outcome, Release, Sent};
use crate::clock::{now_ns, TickTiming};

/// How long the controller keeps its ports after the final `SAFE_STOP`, in
/// periods (clamped to 1 ms – 1 s): a subscriber loses what a publisher sent
/// once the publisher is gone, and a realtime plant reads commands once a
/// period.
const SAFE_STOP_LINGER_PERIODS: u64 = 3;

impl Loop {
    /// One tick: act on `input`, publish command and telemetry, measure.
    /// Returns an outcome when the loop must stop.
    pub(super) fn tick(&mut self, release: Release, input: Input) -> Result<Option<Outcome>> {
        let Release {
            k,
            planned_ns,
            woke_ns,
            drain_ns,
            final_tick,
        } = release;
        let mut tflags = 0u32;
        let mut cflags = 0u32;
        let mut compute_ns = 0u64;
        // When the law's step ended (the decision, when it did not step).
        let mut computed_ns = woke_ns + drain_ns;
        // The state the law stepped on, for the safety envelope.
        let mut stepped = None;
        let decision = self.policy.decide(match input {
            Input::Fresh(_) => safety::Input::Fresh,
            Input::Stale => safety::Input::Stale,
            Input::Rejected(_) => safety::Input::Rejected,
        });
        let (out, state_tick, state_stamp, t) = match (decision, input) {
            (Decision::Step, Input::Fresh(s)) => {
                let obs = Observation {
                    tick: s.tick,
                    t: s.t,
                    q: Vector2::new(s.q[0], s.q[1]),
                    dq: Vector2::new(s.dq[0], s.dq[1]),
                    f_n: s.f_n,
                    applied_age: s.applied(),
                };
                let t0 = now_ns();
                let out = self.ctrl.step(&obs);
                computed_ns = now_ns();
                compute_ns = computed_ns - t0;
                self.stats
                    .delay
                    .step(out.delay.measured, out.delay.declared);
                self.applied_report(&s);
                self.policy.stepped((out, s.tick, s.stamp_ns, s.t));
                stepped = Some(s);
                (out, s.tick, s.stamp_ns, s.t)
            }
            _ => {
                if matches!(input, Input::Stale) {
                    self.stats.stale += 1;
                    tflags |= tf::STALE;
                } else {
                    tflags |= tf::REJECTED;
                }
                let (prev, mut pt, mut ps, mut ptime) = self.last_sent();
                if let Input::Rejected(Some(s)) = input {
                    // Lockstep: the answer to state k carries its tick and stamp.
                    (pt, ps) = (s.tick, s.stamp_ns);
                    if s.t.is_finite() {
                        ptime = s.t;
                    }
                }
                if decision == Decision::PlantLost {
                    if let Input::Rejected(Some(s)) = input {
                        self.stop_answer = Some((s.tick, s.stamp_ns));
                    }
                    let why = self
                        .last_reject
                        .map(|r| format!("; last sample rejected: {r}"))
                        .unwrap_or_default();
                    return Ok(Some(Outcome::SafeStop(format!(
                        "plant lost: no valid state for {} ticks (last valid state tick: {}; limit runtime.plant_lost_ticks){why}",
                        self.policy.run_without_state(),
                        self.check.last_tick().map_or("none".to_string(), |t| t.to_string())
                    ))));
                }
                let out = if decision == Decision::Safe {
                    tflags |= tf::SAFE;
                    cflags |= cf::SAFE;
                    self.stats.safe += 1;
                    self.safe()
                } else {
                    tflags |= tf::HOLD;
                    prev
                };
                (out, pt, ps, ptime)
            }
        };
        if out.saturated {
            tflags |= tf::SATURATED;
            cflags |= cf::SATURATED;
        }
        if final_tick {
            tflags |= tf::FINAL;
            cflags |= cf::FINAL;
        }
        let published = now_ns();
        self.last_command_ns = Some(published);
        self.first_command.get_or_insert(state_tick);
        self.ports.send_command(JointCommand {
            tick: state_tick,
            stamp_ns: published,
            tau: [out.tau.x, out.tau.y],
            state_stamp_ns: state_stamp,
            flags: cflags,
            reserved: 0,
        })?;
        let sent = (out, state_tick, state_stamp, t);
        self.policy.sent(sent);
        // The envelope, on what the law stepped on and gave (the in-process
        // simulation checks the same, `tools::sim::envelope_reading`).
        let violation = stepped.and_then(|s| {
            self.envelope.check(&Reading {
                tick: k,
                f_n: s.f_n,
                f_ref: out.f_ref,
                tracking_error_m: envelope::tracking_error(s.ee, [out.x_cmd.x, out.x_cmd.y]),
                saturated: out.saturated,
                dq: s.dq,
            })
        });

        self.stats.ticks += 1;
        let deadline = planned_ns + self.cfg.deadline_ns;
        if self.cfg.mode != Mode::Lockstep && published > deadline {
            tflags |= tf::MISS;
            self.stats.miss(1);
        } else {
            self.stats.hit();
        }
        let timing = TickTiming {
            lateness_ns: woke_ns as i64 - planned_ns as i64,
            compute_ns,
            cycle_ns: self.prev_release.map(|p| woke_ns.saturating_sub(p)),
            state_age_ns: if state_stamp == 0 {
                0
            } else {
                published.saturating_sub(state_stamp)
            },
            fresh: matches!(input, Input::Fresh(_)),
        };
        self.prev_release = Some(woke_ns);
        self.ports
            .send_telemetry(self.telemetry(k, &sent, &timing, tflags))?;
        self.stats.drain.saturating_record(drain_ns);
        let send_ns = now_ns().saturating_sub(published);
        self.stats.send.saturating_record(send_ns);
        let lateness_ns = published as i64 - planned_ns as i64;
        if self.cfg.mode != Mode::Lockstep && self.stats.late.is_late(lateness_ns) {
            self.stats.late.record(MissRow {
                tick: k,
                planned_ns,
                wake_ns: timing.lateness_ns,
                drain_ns,
                compute_ns,
                publish_ns: published.saturating_sub(computed_ns.max(woke_ns + drain_ns)),
                send_ns,
                lateness_ns,
                skipped: false,
            });
        }
        if self.cfg.mode != Mode::Lockstep {
            // The tick's command is out: a subscriber that joined or left
            // since the last update is paid here, with the period ahead,
            // instead of in the next tick's send. The update at the lead
            // wake-up (`connection_lead_ns`) catches what changes after this
            // one; with nothing changed a call costs well under a microsecond.
            super::update_connections(&self.ports, &mut self.stats);
        }
        self.started(woke_ns);
        if let Some(s0) = self.loop_start {
            self.stats.elapsed_ns = now_ns() - s0;
        }
        self.stats.hist.record(&timing);
        self.hlog.record(published, &timing);
        Ok(violation
            .map(Outcome::Envelope)
            .or_else(|| self.miss_limit()))
    }

    /// Notes whether the device reports the command it applied: the first
    /// fresh state that does settles it; a fresh state [`MAX_LOOP_DELAY`]
    /// periods after the first command that still does not is a device
    /// that never will (no law schedules a longer delay), and the one
    /// warning, printed after the loop, says what the laws assume instead.
    fn applied_report(&mut self, s: &PlantState) {
        if self.applied_seen {
            return;
        }
        if s.flags & sf::APPLIED_REPORTED != 0 {
            self.applied_seen = true;
        } else if self
            .first_command
            .is_some_and(|c| s.tick > c.saturating_add(u64::from(MAX_LOOP_DELAY)))
        {
            self.applied_seen = true;
            // Said once the loop has ended (`Loop::run`): a tick formats
            // and writes nothing.
            self.unreported = true;
        }
    }

    /// The telemetry of tick `k`: what `sent` commanded (and the state it
    /// answered), the tick's timing, the running counters and the loop delay.
    fn telemetry(&self, k: u64, sent: &Sent, timing: &TickTiming, flags: u32) -> Telemetry {
        let (out, state_tick, _, t) = *sent;
        let flags = if out.delay.declared {
            flags | tf::DELAY_DECLARED
        } else {
            flags
        };
        Telemetry {
            tick: k,
            state_tick,
            t,
            x_ref: [out.x_ref.x, out.x_ref.y],
            x_cmd: [out.x_cmd.x, out.x_cmd.y],
            f_ref: out.f_ref,
            gains_position: out.gains.position,
            gains_force: out.gains.force,
            tau: [out.tau.x, out.tau.y],
            lateness_ns: timing.lateness_ns,
            compute_ns: timing.compute_ns,
            cycle_ns: timing.cycle_ns.unwrap_or(0),
            state_age_ns: timing.state_age_ns,
            misses: self.stats.misses,
            stale: self.stats.stale,
            rejected: self.stats.rejected,
            consecutive_misses: self.stats.consecutive_misses,
            flags,
            delay_measured: self.stats.delay.last_measured(),
            delay_used: out.delay.used,
        }
    }

    /// A release skipped: with `miss`, one this loop was late for (after an
    /// overrun, at a late start, a triggered window that closed while it was
    /// off the CPU: counted as a miss, flags MISS | SKIPPED); without, a
    /// device cycle the device never published (triggered; flags SKIPPED).
    /// No command, and a telemetry sample so every tick is accounted for.
    pub(super) fn skip(&mut self, k: u64, planned_ns: u64, miss: bool) -> Result<()> {
        self.stats.ticks += 1;
        self.stats.skipped += 1;
        let mut flags = tf::SKIPPED;
        if miss {
            self.stats.miss(1);
            flags |= tf::MISS;
        }
        let timing = TickTiming {
            lateness_ns: now_ns() as i64 - planned_ns as i64,
            ..TickTiming::default()
        };
        if miss {
            self.stats.late.record(MissRow {
                tick: k,
                planned_ns,
                lateness_ns: timing.lateness_ns,
                skipped: true,
                ..MissRow::default()
            });
        }
        let sample = self.telemetry(k, &self.last_sent(), &timing, flags);
        self.ports.send_telemetry(sample)?;
        Ok(())
    }

    /// Publishes the safe command with SAFE_STOP, then keeps the ports for a
    /// few periods so that the plant reads it (best effort: the loop is ending).
    pub(super) fn send_safe_stop(&mut self) {
        let out = self.safe();
        let (tick, stamp) = self
            .stop_answer
            .or(self.policy.held().map(|(_, t, s, _)| (t, s)))
            .unwrap_or((0, 0));
        let _ = self.ports.send_command(JointCommand {
            tick,
            stamp_ns: now_ns(),
            tau: [out.tau.x, out.tau.y],
            state_stamp_ns: stamp,
            flags: cf::SAFE_STOP | cf::SAFE | cf::FINAL,
            reserved: 0,
        });
        let linger =
            (SAFE_STOP_LINGER_PERIODS * self.cfg.period_ns).clamp(1_000_000, 1_000_000_000);
        std::thread::sleep(std::time::Duration::from_nanos(linger));
    }
}
