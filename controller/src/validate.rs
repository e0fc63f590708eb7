//! Validation of incoming states: a sample the controller must not use is
//! rejected (and counted) before it reaches the control law, so a bad value
//! never enters an integrator or the network's weights.

use shared::msg::PlantState;

/// A state stamped later than this after the controller's own clock is "from
/// the future" (ns): the contract's one tolerance, also the plant's for
/// commands. All processes share one machine's CLOCK_MONOTONIC.
pub use shared::msg::FUTURE_TOLERANCE_NS;

/// Tick jumps up to this many ticks beyond what the timestamps explain are
/// accepted (a plant catching up after a stall publishes several ticks
/// back to back); a larger jump is a corrupt or foreign sample.
pub const MAX_UNEXPLAINED_JUMP: u64 = 1_000;

/// Why a state was rejected.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Reject {
    /// A field is NaN or infinite.
    NonFinite,
    /// The tick is not after the last accepted one.
    TickBackwards {
        /// Tick received.
        got: u64,
        /// Last accepted tick.
        last: u64,
    },
    /// The tick advanced far more than the time between the samples explains.
    TickJump {
        /// Tick received.
        got: u64,
        /// Last accepted tick.
        last: u64,
    },
    /// Lockstep: the tick is not the one expected.
    TickUnexpected {
        /// Tick received.
        got: u64,
        /// Tick expected.
        expected: u64,
    },
    /// `stamp_ns` is ahead of the controller's clock.
    FromTheFuture {
        /// How far ahead (ns).
        ahead_ns: u64,
    },
    /// A force value beyond the sensor range.
    ForceOutOfRange {
        /// The largest magnitude seen (N).
        value: f64,
        /// The range (N).
        range: f64,
    },
}

impl std::fmt::Display for Reject {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Reject::NonFinite => write!(f, "non-finite value"),
            Reject::TickBackwards { got, last } => {
                write!(f, "tick {got} is not after the last accepted tick {last}")
            }
            Reject::TickJump { got, last } => write!(
                f,
                "tick {got} jumps {} ticks past the last accepted tick {last}, more than the timestamps explain",
                got - last
            ),
            Reject::TickUnexpected { got, expected } => {
                write!(f, "tick {got} where tick {expected} was expected")
            }
            Reject::FromTheFuture { ahead_ns } => {
                write!(f, "timestamp {ahead_ns} ns ahead of this machine's clock")
            }
            Reject::ForceOutOfRange { value, range } => {
                write!(f, "force {value} N beyond the sensor range {range} N")
            }
        }
    }
}

/// Checks states one after the other.
#[derive(Debug, Clone)]
pub struct StateCheck {
    last_tick: Option<u64>,
    last_stamp: u64,
    period_ns: u64,
    range: f64,
}

impl StateCheck {
    /// A checker for a sensor of full-scale `range` (N).
    pub fn new(range: f64) -> Self {
        Self {
            last_tick: None,
            last_stamp: 0,
            period_ns: 0,
            range,
        }
    }

    /// Also rejects tick jumps the timestamps do not explain: more than
    /// `MAX_UNEXPLAINED_JUMP + 2 · (stamp advance / period)` ticks past the
    /// last accepted one
    /// (0: no such check).
    pub fn with_period(mut self, period_ns: u64) -> Self {
        self.period_ns = period_ns;
        self
    }

    /// Tick of the last accepted state.
    pub fn last_tick(&self) -> Option<u64> {
        self.last_tick
    }

    /// Accepts `s` (and remembers its tick) or says why not. `expected` is the
    /// tick lockstep requires; `now_ns` the controller's clock.
    pub fn check(
        &mut self,
        s: &PlantState,
        now_ns: u64,
        expected: Option<u64>,
    ) -> Result<(), Reject> {
        if !s.is_finite() {
            return Err(Reject::NonFinite);
        }
        if let Some(e) = expected {
            if s.tick != e {
                return Err(Reject::TickUnexpected {
                    got: s.tick,
                    expected: e,
                });
            }
        } else if let Some(last) = self.last_tick {
            if s.tick <= last {
                return Err(Reject::TickBackwards { got: s.tick, last });
            }
            // period_ns == 0: no jump check.
            let elapsed = s.stamp_ns.saturating_sub(self.last_stamp);
            if let Some(periods) = elapsed.checked_div(self.period_ns) {
                if s.tick - last > MAX_UNEXPLAINED_JUMP.saturating_add(periods.saturating_mul(2)) {
                    return Err(Reject::TickJump { got: s.tick, last });
                }
            }
        }
        if s.stamp_ns > now_ns + FUTURE_TOLERANCE_NS {
            return Err(Reject::FromTheFuture {
                ahead_ns: s.stamp_ns - now_ns,
            });
        }
        // The sensor clips each component to its range; f_n is a projection
        // of the (at most √2·range long) force vector.
        let slack = 1.0 + 1e-9;
        let comp = s.force[0].abs().max(s.force[1].abs());
        if comp > self.range * slack || s.f_n.abs() > self.range * std::f64::consts::SQRT_2 * slack
        {
            return Err(Reject::ForceOutOfRange {
                value: comp.max(s.f_n.abs()),
                range: self.range,
            });
        }
        self.last_tick = Some(s.tick);
        self.last_stamp = s.stamp_ns;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn state(tick: u64) -> PlantState {
        PlantState {
            tick,
            stamp_ns: 1_000,
            f_n: 5.0,
            force: [0.0, 5.0],
            ..PlantState::default()
        }
    }

    #[test]
    fn accepts_increasing_ticks() {
        let mut c = StateCheck::new(200.0);
        assert_eq!(c.check(&state(0), 2_000, None), Ok(()));
        assert_eq!(c.check(&state(3), 2_000, None), Ok(()));
        assert_eq!(c.last_tick(), Some(3));
    }

    #[test]
    fn rejects_non_finite_values() {
        let mut c = StateCheck::new(200.0);
        for f in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut s = state(0);
            s.dq[1] = f;
            assert_eq!(c.check(&s, 2_000, None), Err(Reject::NonFinite));
            let mut s = state(0);
            s.f_n = f;
            assert_eq!(c.check(&s, 2_000, None), Err(Reject::NonFinite));
        }
        assert_eq!(c.last_tick(), None, "a rejected sample is not remembered");
    }

    #[test]
    fn rejects_ticks_that_go_backwards_or_repeat() {
        let mut c = StateCheck::new(200.0);
        c.check(&state(5), 2_000, None).unwrap();
        assert_eq!(
            c.check(&state(4), 2_000, None),
            Err(Reject::TickBackwards { got: 4, last: 5 })
        );
        assert!(c.check(&state(5), 2_000, None).is_err());
    }

    #[test]
    fn rejects_tick_jumps_the_timestamps_do_not_explain() {
        let mut c = StateCheck::new(200.0).with_period(1_000);
        c.check(&state(5), 2_000, None).unwrap();
        let mut s = state(1_000_005);
        s.stamp_ns = 3_000;
        assert_eq!(
            c.check(&s, 4_000, None),
            Err(Reject::TickJump {
                got: 1_000_005,
                last: 5
            })
        );
        // 300 periods later a jump of 300 ticks is an overrun, not a fault.
        let mut s = state(305);
        s.stamp_ns = 1_000 + 300 * 1_000;
        assert_eq!(c.check(&s, 400_000, None), Ok(()));
    }

    #[test]
    fn lockstep_wants_the_exact_tick() {
        let mut c = StateCheck::new(200.0);
        assert_eq!(
            c.check(&state(2), 2_000, Some(1)),
            Err(Reject::TickUnexpected {
                got: 2,
                expected: 1
            })
        );
        assert_eq!(c.check(&state(1), 2_000, Some(1)), Ok(()));
    }

    #[test]
    fn rejects_timestamps_from_the_future() {
        let mut c = StateCheck::new(200.0);
        let mut s = state(0);
        s.stamp_ns = 10_000_000;
        assert!(matches!(
            c.check(&s, 1_000, None),
            Err(Reject::FromTheFuture { .. })
        ));
        // within the tolerance: fine
        s.stamp_ns = 1_000 + FUTURE_TOLERANCE_NS;
        assert_eq!(c.check(&s, 1_000, None), Ok(()));
    }

    #[test]
    fn rejects_forces_beyond_the_sensor_range() {
        let mut c = StateCheck::new(200.0);
        let mut s = state(0);
        s.force = [0.0, 200.0];
        s.f_n = 200.0;
        assert_eq!(
            c.check(&s, 2_000, None),
            Ok(()),
            "clipped to the range is valid"
        );
        let mut s = state(1);
        s.force = [250.0, 0.0];
        assert!(matches!(
            c.check(&s, 2_000, None),
            Err(Reject::ForceOutOfRange { .. })
        ));
    }
}
