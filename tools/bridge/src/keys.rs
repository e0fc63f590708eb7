//! The key expressions of a bridged run, its liveliness token, and what
//! `--every N` forwards.
//!
//! * `fnnpid/<prefix>/state`, `fnnpid/<prefix>/command`,
//!   `fnnpid/<prefix>/telemetry`: one Zenoh sample per forwarded message, its
//!   payload the message's exact bytes;
//! * `fnnpid/<prefix>/bridge/every/<N>`: a liveliness token the bridge holds
//!   while it bridges the run (declared before its first sample, undeclared
//!   after its last, dropped by Zenoh when the bridge's session dies). Its
//!   disappearance is the far side's end-of-run signal; `<N>` is the
//!   decimation, so a remote logger can tell the ticks not sent from the ticks
//!   lost.

use shared::feed::Message;
use shared::msg::{command_flags, telemetry_flags};
use shared::services::Service;

/// First chunk of every key of the project.
pub const ROOT: &str = "fnnpid";

/// The key of `service` of run `prefix`: `fnnpid/<prefix>/<suffix>`.
pub fn data(prefix: &str, service: Service) -> String {
    format!("{ROOT}/{prefix}/{}", service.suffix())
}

/// The liveliness token of a bridge of run `prefix` forwarding every
/// `every`-th tick.
pub fn token(prefix: &str, every: u64) -> String {
    format!("{ROOT}/{prefix}/bridge/every/{every}")
}

/// What a far side subscribes to for the tokens of run `prefix`.
pub fn tokens(prefix: &str) -> String {
    format!("{ROOT}/{prefix}/bridge/**")
}

/// The decimation in a token key of [`token`], if it is one.
pub fn every_of(token_key: &str) -> Option<u64> {
    let n: u64 = token_key.rsplit_once("/every/")?.1.parse().ok()?;
    (n >= 1).then_some(n)
}

/// The stream of a message.
pub fn service_of(m: &Message) -> Service {
    match m {
        Message::State(_) => Service::State,
        Message::Command(_) => Service::Command,
        Message::Telemetry(_) => Service::Telemetry,
    }
}

/// Is `m` forwarded by a bridge with `--every every`? A message whose `tick`
/// is a multiple of `every` is; so is, whatever its tick, the last telemetry
/// of the run (`FINAL`) and a command flagged `SAFE_STOP` or `FINAL`, so the
/// far side sees how the run ended. `every = 1` forwards everything.
pub fn forwarded(m: &Message, every: u64) -> bool {
    let every = every.max(1);
    match m {
        Message::State(s) => s.tick % every == 0,
        Message::Command(c) => {
            c.tick % every == 0 || c.flags & (command_flags::SAFE_STOP | command_flags::FINAL) != 0
        }
        Message::Telemetry(t) => t.tick % every == 0 || t.flags & telemetry_flags::FINAL != 0,
    }
}

/// States [`Thinning`] holds back, newest last: the state the run's last
/// command answered is at most this many states behind the newest one read.
const HELD: usize = 4;

/// What a bridge with `--every N` forwards, message by message: what
/// [`forwarded`] says, plus the state the run's last command answered (the
/// end of the run is known only from the command or telemetry that follows
/// it, so the few newest states not forwarded are held until then). Without
/// it the far side's last row had no state when the last tick was not a
/// multiple of N. No allocation: the held states are a fixed array.
#[derive(Debug, Clone)]
pub struct Thinning {
    every: u64,
    /// The state tick the run's last command or telemetry answered.
    last: Option<u64>,
    held: [Option<shared::msg::PlantState>; HELD],
    next: usize,
}

impl Thinning {
    /// Forwarding every `every`-th tick (0 is taken as 1).
    pub fn new(every: u64) -> Self {
        Self {
            every: every.max(1),
            last: None,
            held: [None; HELD],
            next: 0,
        }
    }

    /// Calls `send` with each message to forward now that `m` was read: `m`
    /// itself when it is forwarded, and before or after it the state `m`
    /// shows the run ended on.
    pub fn offer(&mut self, m: &Message, send: &mut dyn FnMut(&Message)) {
        let pass = forwarded(m, self.every);
        if pass {
            send(m);
        }
        match m {
            Message::State(s) if !pass => {
                if self.last == Some(s.tick) {
                    send(m);
                } else {
                    self.held[self.next] = Some(*s);
                    self.next = (self.next + 1) % HELD;
                }
            }
            Message::Command(c)
                if c.flags & (command_flags::SAFE_STOP | command_flags::FINAL) != 0 =>
            {
                self.ended_on(c.tick, send)
            }
            Message::Telemetry(t) if t.flags & telemetry_flags::FINAL != 0 => {
                self.ended_on(t.state_tick, send)
            }
            _ => {}
        }
    }

    fn ended_on(&mut self, tick: u64, send: &mut dyn FnMut(&Message)) {
        if self.last == Some(tick) {
            return;
        }
        self.last = Some(tick);
        for slot in &mut self.held {
            if let Some(s) = slot.take_if(|s| s.tick == tick) {
                send(&Message::State(s));
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared::msg::{JointCommand, PlantState, Telemetry};

    #[test]
    fn the_state_the_last_command_answered_is_forwarded_in_either_order() {
        let state = |tick| {
            Message::State(PlantState {
                tick,
                ..PlantState::default()
            })
        };
        let last = Message::Telemetry(Telemetry {
            tick: 2999,
            state_tick: 2999,
            flags: telemetry_flags::FINAL,
            ..Telemetry::default()
        });
        let fin = Message::Command(JointCommand {
            tick: 2999,
            flags: command_flags::FINAL,
            ..JointCommand::default()
        });
        let ticks = |msgs: &[Message]| {
            let mut t = Thinning::new(10);
            let mut out = Vec::new();
            for m in msgs {
                t.offer(m, &mut |m| {
                    out.push(match m {
                        Message::State(s) => format!("s{}", s.tick),
                        Message::Command(c) => format!("c{}", c.tick),
                        Message::Telemetry(t) => format!("t{}", t.tick),
                    })
                });
            }
            out
        };
        // The state before the end (and the one after the last step, 3000,
        // a multiple of 10, forwarded as such).
        let msgs = [
            state(2990),
            state(2998),
            state(2999),
            state(3000),
            last,
            fin,
        ];
        assert_eq!(ticks(&msgs), ["s2990", "s3000", "t2999", "s2999", "c2999"]);
        // The end read first (the feed drains telemetry before states).
        let msgs = [last, fin, state(2998), state(2999)];
        assert_eq!(ticks(&msgs), ["t2999", "c2999", "s2999"]);
        // Every tick: each once.
        let mut t = Thinning::new(1);
        let mut n = 0;
        for m in [state(5), last, fin] {
            t.offer(&m, &mut |_| n += 1);
        }
        assert_eq!(n, 3);
    }

    #[test]
    fn keys_and_tokens() {
        assert_eq!(data("run-1", Service::Telemetry), "fnnpid/run-1/telemetry");
        assert_eq!(data("run-1", Service::State), "fnnpid/run-1/state");
        assert_eq!(token("run-1", 10), "fnnpid/run-1/bridge/every/10");
        assert_eq!(every_of(&token("run-1", 10)), Some(10));
        assert_eq!(every_of("fnnpid/run-1/bridge/every/0"), None);
        assert_eq!(every_of("fnnpid/run-1/bridge"), None);
    }

    #[test]
    fn every_n_forwards_the_multiples_and_the_end_of_the_run() {
        let tele = |tick, flags| {
            Message::Telemetry(Telemetry {
                tick,
                flags,
                ..Telemetry::default()
            })
        };
        let cmd = |tick, flags| {
            Message::Command(JointCommand {
                tick,
                flags,
                ..JointCommand::default()
            })
        };
        let kept: Vec<u64> = (0..25).filter(|&k| forwarded(&tele(k, 0), 10)).collect();
        assert_eq!(kept, [0, 10, 20]);
        assert!(forwarded(&tele(23, telemetry_flags::FINAL), 10));
        assert!(forwarded(&cmd(23, command_flags::SAFE_STOP), 10));
        assert!(!forwarded(&cmd(23, command_flags::SATURATED), 10));
        assert!(!forwarded(
            &Message::State(PlantState {
                tick: 5,
                ..PlantState::default()
            }),
            10
        ));
        assert!((0..25).all(|k| forwarded(&tele(k, 0), 1)));
    }
}
