//! The envelope's two windowed limits: the force error's RMS and the
//! torque's saturation duty, exponentially weighted averages over
//! `safety.force_error_rms_window_s` and `safety.saturation_duty_window_s`.
//!
//! A limit with a hold stops a value that stays beyond it; these stop a run
//! that swings. A loop that has lost control by chattering (the torque
//! slamming between its limits in bursts shorter than
//! `safety.saturation_max_s`, the force bouncing between 0 and three times
//! its set-point) keeps every instantaneous value inside its limit for long
//! enough to pass every hold; its average error and its saturated share of
//! the time do not pass.
//!
//! Each average is `m ← x + (m − x)·e^(−Δ·T/τ)` per checked tick, with `x`
//! the tick's value (the squared force error, or 1 for a saturated tick and
//! 0 otherwise), `Δ` the ticks since the last checked tick (at least 1: the
//! ticks between, which did not step the law, count as time with the value
//! of the tick that ends them, as the holds count them), `T` the period and
//! `τ` the window. O(1), no buffer, so any window at any rate costs the same.
//!
//! The RMS arms on the first checked tick whose force has come within 5 %
//! of its set-point or passed it (`f_ref − f_n ≤ 0.05·|f_ref|`, the band
//! `fnnpid results` judges settling by) and starts from 0 there: the
//! approach to the surface and the build-up of the force are no violation,
//! the swings after it are. The duty counts from the first checked tick.

/// The RMS arms once the force is within this share of its set-point.
pub(super) const ARM_BAND: f64 = 0.05;

/// `T/τ` of a window of `window_s` at a loop of `period_s`: the decay
/// exponent per tick.
fn rate(window_s: f64, period_s: f64) -> f64 {
    if window_s > 0.0 {
        period_s / window_s
    } else {
        f64::INFINITY
    }
}

/// A window of `rate` in whole ticks (at least 1): how a violation names it.
fn ticks(rate: f64) -> u64 {
    if rate.is_finite() && rate > 0.0 {
        ((1.0 / rate).round() as u64).max(1)
    } else {
        1
    }
}

/// The state of both averages.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Window {
    /// `T/τ` of the RMS and of the duty.
    rms_rate: f64,
    duty_rate: f64,
    /// The last tick checked.
    last: Option<u64>,
    /// The force has reached its set-point once: the RMS is armed.
    armed: bool,
    /// The weighted mean of the squared force error (N²), once armed.
    mean_square: f64,
    /// The weighted share of saturated ticks.
    duty: f64,
}

/// What one checked tick leaves: the RMS (0 until armed) and the duty.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Averages {
    pub rms: f64,
    pub duty: f64,
}

impl Window {
    /// The RMS over `rms_window_s` and the duty over `duty_window_s` at a
    /// loop of `period_s`.
    pub fn new(rms_window_s: f64, duty_window_s: f64, period_s: f64) -> Self {
        Self {
            rms_rate: rate(rms_window_s, period_s),
            duty_rate: rate(duty_window_s, period_s),
            last: None,
            armed: false,
            mean_square: 0.0,
            duty: 0.0,
        }
    }

    /// The RMS's window in whole ticks (at least 1).
    pub fn rms_ticks(&self) -> u64 {
        ticks(self.rms_rate)
    }

    /// The duty's window in whole ticks (at least 1).
    pub fn duty_ticks(&self) -> u64 {
        ticks(self.duty_rate)
    }

    /// Takes one checked tick: its force and set-point (N), whether its
    /// torque was saturated.
    pub fn take(&mut self, tick: u64, f_n: f64, f_ref: f64, saturated: bool) -> Averages {
        let e = f_ref - f_n;
        let reached = e <= ARM_BAND * f_ref.abs();
        let steps = match self.last {
            Some(last) if tick > last => (tick - last) as f64,
            _ => 1.0,
        };
        self.last = Some(tick);
        let mix = |m: f64, x: f64, rate: f64| x + (m - x) * (-steps * rate).exp();
        let sat = if saturated { 1.0 } else { 0.0 };
        self.duty = mix(self.duty, sat, self.duty_rate);
        if !self.armed && reached {
            self.armed = true;
        }
        if self.armed {
            self.mean_square = mix(self.mean_square, e * e, self.rms_rate);
        }
        Averages {
            // NaN in, NaN out: a value that is not a number breaks the limit.
            rms: self.mean_square.sqrt(),
            duty: self.duty,
        }
    }
}
