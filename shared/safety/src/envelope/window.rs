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
//!
//! The RMS's growth: once armed, the RMS is kept every quarter of its
//! window (a checkpoint); a quarter grows when its checkpoint is beyond
//! the previous one times the limit and that previous one was at least the
//! floor (`safety.force_error_growth_floor_n`). The growth is the smallest
//! factor of the last three quarters (0 while any of them was not judged):
//! beyond the limit, an RMS that has kept growing for three quarters of its
//! window (at the default 1.25, about doubled). A loop beyond its
//! stable envelope (a delay it cannot hold) oscillates with an amplitude
//! that grows like that long before its RMS passes the RMS limit; a
//! disturbance that decays (a stall, a step of the surface) raises the RMS
//! over the quarters it spans (two for a stall shorter than a quarter) and
//! then lets it fall.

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
    /// The RMS from which growth is judged (N).
    growth_floor: f64,
    /// The RMS at the last checkpoint (0 before it).
    checkpoint: f64,
    /// The factor of each of the last three quarters, newest last (0: not
    /// judged, its start below the floor).
    quarters: [f64; 3],
    /// The tick of the next checkpoint, once armed.
    next_checkpoint: Option<u64>,
}

/// What one checked tick leaves: the RMS (0 until armed) and the duty.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Averages {
    pub rms: f64,
    pub duty: f64,
    /// The smallest factor of the last three quarters of the RMS's window
    /// (0 unless each was judged: see the module documentation).
    pub growth: f64,
}

impl Window {
    /// The RMS over `rms_window_s` (its growth judged from `growth_floor`
    /// N) and the duty over `duty_window_s` at a loop of `period_s`.
    pub fn new(rms_window_s: f64, duty_window_s: f64, growth_floor: f64, period_s: f64) -> Self {
        Self {
            rms_rate: rate(rms_window_s, period_s),
            duty_rate: rate(duty_window_s, period_s),
            last: None,
            armed: false,
            mean_square: 0.0,
            duty: 0.0,
            growth_floor,
            checkpoint: 0.0,
            quarters: [0.0; 3],
            next_checkpoint: None,
        }
    }

    /// The RMS's window in whole ticks (at least 1).
    pub fn rms_ticks(&self) -> u64 {
        ticks(self.rms_rate)
    }

    /// The ticks between two checkpoints of the RMS: a quarter of its
    /// window (at least 1).
    fn quarter_ticks(&self) -> u64 {
        (self.rms_ticks() / 4).max(1)
    }

    /// The ticks over which a growth is judged: three quarters.
    pub fn growth_ticks(&self) -> u64 {
        3 * self.quarter_ticks()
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
        let rms = self.mean_square.sqrt();
        if self.armed {
            let quarter = self.quarter_ticks();
            let next = *self.next_checkpoint.get_or_insert(tick + quarter);
            if tick >= next {
                let before = self.checkpoint;
                let factor = if before >= self.growth_floor && before > 0.0 {
                    rms / before
                } else {
                    0.0
                };
                self.quarters = [self.quarters[1], self.quarters[2], factor];
                self.checkpoint = rms;
                self.next_checkpoint = Some(tick + quarter);
            }
        }
        Averages {
            // NaN in, NaN out: a value that is not a number breaks the limit.
            rms,
            duty: self.duty,
            growth: self.quarters.iter().copied().fold(f64::INFINITY, f64::min),
        }
    }
}
