//! One PID channel or axis of the law: how its gains are set (the tuner,
//! then the delay schedule) and its integrals, and what the recovery window
//! asks of one tick.

use crate::law::delay::delay_gains;
use crate::law::fnn_pid::{ChannelSignals, GainTuner, Tuning};
use crate::law::pid::{self, Candidate, Pid};

/// One PID channel or axis: how its gains are set and its integrals.
#[derive(Debug, Clone)]
pub(crate) struct Channel {
    pub(crate) tuner: GainTuner,
    pub(crate) pid: Pid,
}

/// What a [`Channel`] computes at one tick, before its integral is committed.
#[derive(Debug, Clone, Copy)]
pub(crate) struct ChannelStep {
    /// The gains in use `[kp, ki, kd]`.
    pub(crate) gains: [f64; 3],
    /// The integrals if this tick's error is integrated.
    pub(crate) integral: Candidate,
    /// The output `Kp·e + ∫Ki·e + Kd·ė` with that integral.
    pub(crate) u: f64,
}

impl Channel {
    pub(crate) fn new(tuner: GainTuner) -> Self {
        Self {
            tuner,
            pid: Pid::default(),
        }
    }

    /// The tick of error `e`, its rate `de`, the previous output `u_prev` and
    /// the measured output `y`, with the gains scaled by `scale`
    /// ([`GainTuner::tuned_gains`], the adaptive parts weighted by `tick`)
    /// and then all three by `delay` (a function of the tuned Kd), and the
    /// error integrated times `tick.weight`.
    pub(crate) fn step(
        &mut self,
        sig: (f64, f64, f64, f64),
        dt: f64,
        scale: f64,
        tick: &TickTuning,
        delay: impl Fn(f64) -> f64,
    ) -> ChannelStep {
        let (e, de, u_prev, y) = sig;
        let sig = ChannelSignals {
            e,
            ec: de,
            integral: self.pid.raw,
            u_prev,
            y,
        };
        let tuned = self.tuner.tuned_gains(&sig, dt, scale, tick.tuning);
        let gains = delay_gains(tuned, delay(tuned[2]));
        let integral = self.pid.candidate(gains[1], e * tick.weight, dt);
        ChannelStep {
            gains,
            integral,
            u: pid::output(&gains, e, integral.integral, de),
        }
    }
}

/// What the recovery window ([`crate::law::recovery`]) asks of one tick.
#[derive(Debug, Clone, Copy)]
pub(crate) struct TickTuning {
    /// The weight on the integrated error (1 outside a window).
    pub(crate) weight: f64,
    /// How the adaptive parts take part.
    pub(crate) tuning: Tuning,
}
