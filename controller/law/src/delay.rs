//! The loop delay and the gain schedule on it (docs/MODEL.md, "Delay").
//!
//! * [`DelayMeter`]: the loop delay measured online, from the command each
//!   state says the device applied (`PlantState::applied_age`): one
//!   measurement per command first seen applied, its age at that state. The
//!   delay the law schedules on is a peak follower of the measurements (it
//!   rises within a few measurements, falls over a second), so a run of late
//!   commands lowers the gains at once and a single late one barely does.
//!   Without a measurement the scenario's declared delay is used.
//! * [`delay_scale`]: the factor on the trajectory channel's three gains.
//!   The channel's velocity loop crosses over near ω = Kd / m (m the
//!   smallest effective mass of the tip, from the arm model at this pose);
//!   a loop delay of L periods, with the hold, lags it by about (L − ½)·T.
//!   The scale keeps the phase lag ω·(L − ½)·T at or below
//!   [`DELAY_PHASE_BUDGET`] rad: `s = min(1, budget · m / (Kd · (L − ½) · T))`.
//!   On the paper's arm at 1 kHz that leaves one period (L = 1) untouched for
//!   every gain the adaptive laws can reach, and at L = 2, 3, 4 gives
//!   s ≈ 0.51, 0.31, 0.22 at the base gains; the linearised normal-axis
//!   loop (`tools::results::predict`) puts the stability limit 1.35-2.3×
//!   above these on the paper's surface (docs/MODEL.md, "Delay").

use arm::Arm;
use nalgebra::Vector2;
use scenario::{DelaySpec, MAX_LOOP_DELAY};

/// The loop delay at one tick (periods; docs/MODEL.md, "Delay"; `controller::DelayInfo`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct DelayInfo {
    /// This tick's measurement: the age of the command the state says was
    /// applied, when the state reports one and it is a command not seen
    /// applied before (`None` otherwise).
    pub measured: Option<u32>,
    /// The delay the law scheduled its gains on this tick.
    pub used: u32,
    /// `used` is the scenario's `controller.delay.declared_periods`: the
    /// device has not reported a delay.
    pub declared: bool,
}

/// The phase the loop delay may take from the trajectory channel's
/// velocity loop at its crossover (rad). The linearised normal axis of the
/// paper's case (1 kHz, 1e4 N/m) goes unstable at 0.68-1.16 rad over
/// L = 2 … 11 and both rates (docs/MODEL.md, "Delay"): 0.5 keeps 1.35× or
/// more, and at L = 1 stays above every Kd the adaptive laws reach
/// (gain_max 120 N·s/m: 0.49 rad).
pub const DELAY_PHASE_BUDGET: f64 = 0.5;

/// Below this scale the channel's shape changes with it
/// ([`delay_gains`]), and the adaptive corrections fade
/// ([`adaptive_weight`]).
pub const SHAPE_KNEE: f64 = 0.2;

/// Measurements over which the followed delay rises 63 % of a step up.
const RISE_MEASUREMENTS: f64 = 4.0;
/// Time over which it falls 63 % of a step down (s).
const FALL_S: f64 = 1.0;

/// The loop delay, measured and followed.
#[derive(Debug, Clone)]
pub struct DelayMeter {
    declared: f64,
    /// The newest command tick seen applied.
    newest_applied: Option<u64>,
    /// The tick of the previous state observed.
    prev_tick: Option<u64>,
    /// The followed delay (periods), once measured.
    followed: Option<f64>,
    /// The last measurement (periods).
    last: Option<u32>,
    rise: f64,
    fall: f64,
    /// Whether the law schedules on the delay at all.
    schedule: bool,
}

impl DelayMeter {
    /// A meter for period `dt` (s) with the scenario's declared delay.
    pub fn new(spec: &DelaySpec, dt: f64) -> Self {
        let fall_ticks = (FALL_S / dt).max(1.0);
        Self {
            declared: f64::from(spec.declared_periods.clamp(1, MAX_LOOP_DELAY)),
            newest_applied: None,
            prev_tick: None,
            followed: None,
            last: None,
            rise: 1.0 / RISE_MEASUREMENTS,
            fall: 1.0 / fall_ticks,
            schedule: spec.schedule,
        }
    }

    /// Takes the state of tick `tick`, which reports (or not) the age of the
    /// command applied over the period that produced it. Once per stepped
    /// state; allocates nothing.
    ///
    /// A state that does not follow the previous one (a stall, lost states)
    /// gives no measurement: the states that would have carried the command
    /// first were never published, so its age there holds the gap too (a
    /// 30 ms stall at 1 kHz would read as a delay of 32). The command is
    /// still taken as seen.
    pub fn observe(&mut self, tick: u64, applied_age: Option<u32>) -> DelayInfo {
        let mut measured = None;
        let follows = self.prev_tick.is_none_or(|p| tick == p.wrapping_add(1));
        self.prev_tick = Some(tick);
        if let Some(age) = applied_age {
            let applied = tick.checked_sub(u64::from(age));
            if let Some(c) = applied {
                if self.newest_applied.is_none_or(|n| c > n) {
                    self.newest_applied = Some(c);
                    if follows {
                        let l = age.clamp(1, MAX_LOOP_DELAY);
                        measured = Some(l);
                        self.last = Some(l);
                    }
                }
            }
        }
        if let Some(m) = measured {
            let m = f64::from(m);
            self.followed = Some(match self.followed {
                None => m,
                Some(f) if m > f => f + self.rise * (m - f),
                Some(f) => f,
            });
        }
        // The fall runs every state, so it is a time constant in ticks.
        if let (Some(f), Some(l)) = (self.followed, self.last) {
            let l = f64::from(l);
            if l < f {
                self.followed = Some(f + self.fall * (l - f));
            }
        }
        DelayInfo {
            measured,
            used: self.used().round() as u32,
            declared: self.followed.is_none(),
        }
    }

    /// After a tick that did not move forward (a restarted device): the
    /// commands seen applied are forgotten, the followed delay is kept.
    pub fn restart(&mut self) {
        self.newest_applied = None;
        self.prev_tick = None;
    }

    /// The delay the law schedules on (periods, fractional): the followed
    /// measurement, or the declared delay before the first.
    pub fn used(&self) -> f64 {
        self.followed.unwrap_or(self.declared)
    }

    /// Whether a delay has been measured (the device reports it).
    pub fn measured_once(&self) -> bool {
        self.followed.is_some()
    }

    /// Whether the gains are scheduled on the delay (`controller.delay.schedule`).
    pub fn schedules(&self) -> bool {
        self.schedule
    }
}

/// The smallest effective mass of the tip at joint angles `q` (kg):
/// 1 / λ_max(J M⁻¹ Jᵀ); infinite where the arm model is singular.
pub fn smallest_tip_mass(arm: &Arm, q: &Vector2<f64>, jacobian: &nalgebra::Matrix2<f64>) -> f64 {
    let Some(minv) = arm.mass(q).try_inverse() else {
        return f64::INFINITY;
    };
    let l = jacobian * minv * jacobian.transpose();
    // Largest eigenvalue of the symmetric 2×2 matrix.
    let (a, b, d) = (l[(0, 0)], 0.5 * (l[(0, 1)] + l[(1, 0)]), l[(1, 1)]);
    let mean = 0.5 * (a + d);
    let lmax = mean + (0.25 * (a - d) * (a - d) + b * b).sqrt();
    if lmax > 0.0 && lmax.is_finite() {
        1.0 / lmax
    } else {
        f64::INFINITY
    }
}

/// The factor on the trajectory channel's gains for a loop delay of
/// `delay` periods (fractional, >= 1), period `dt`, derivative gain `kd`
/// and tip mass `mass` (module documentation). 1 where the lag is within
/// the budget, and for a non-positive or non-finite input.
pub fn delay_scale(delay: f64, dt: f64, kd: f64, mass: f64) -> f64 {
    let lag = kd * (delay.max(1.0) - 0.5) * dt / mass;
    if lag.is_finite() && lag > DELAY_PHASE_BUDGET {
        DELAY_PHASE_BUDGET / lag
    } else {
        1.0
    }
}

/// The trajectory channel's gains `[Kp, Ki, Kd]` under the delay scale
/// `s`: down to [`SHAPE_KNEE`] all three are multiplied by `s` (the
/// crossover moves, the PID's zeros stay); below it Kp takes a further
/// `b = s / SHAPE_KNEE` and Ki `b²`, so the zeros follow the crossover down
/// (a slower loop of the same shape) instead of ending above it, where the
/// PD's phase lead is gone. With `s = 1` the gains are returned unchanged.
pub fn delay_gains(g: [f64; 3], s: f64) -> [f64; 3] {
    let b = (s / SHAPE_KNEE).min(1.0);
    [g[0] * s * b, g[1] * s * b * b, g[2] * s]
}

/// The weight of the adaptive corrections (fuzzy and network) under the
/// delay scale `s` of the base gains: 1 down to [`SHAPE_KNEE`], then
/// `(s / SHAPE_KNEE)²`. Gains that change every tick are a loop of their
/// own; with a long delay the laws move toward the fixed PID, which holds
/// longest (docs/MODEL.md §25).
pub fn adaptive_weight(s: f64) -> f64 {
    if s.is_finite() {
        (s / SHAPE_KNEE).clamp(0.0, 1.0).powi(2)
    } else {
        1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meter(declared: u32) -> DelayMeter {
        DelayMeter::new(
            &DelaySpec {
                declared_periods: declared,
                schedule: true,
            },
            1e-3,
        )
    }

    #[test]
    fn without_a_report_the_declared_delay_is_used() {
        let mut m = meter(3);
        let d = m.observe(10, None);
        assert_eq!(
            d,
            DelayInfo {
                measured: None,
                used: 3,
                declared: true
            }
        );
    }

    #[test]
    fn one_measurement_per_command_first_seen_applied() {
        let mut m = meter(1);
        assert_eq!(m.observe(2, Some(2)).measured, Some(2));
        // The same command still applied at the next state: no new measurement.
        assert_eq!(m.observe(3, Some(3)).measured, None);
        let d = m.observe(4, Some(2));
        assert_eq!(d.measured, Some(2));
        assert_eq!((d.used, d.declared), (2, false));
        // An older command than one already seen is not a measurement.
        assert_eq!(m.observe(5, Some(5)).measured, None);
        // After a gap the age holds the gap: no measurement.
        assert_eq!(m.observe(40, Some(33)).measured, None);
        assert_eq!(m.observe(41, Some(2)).measured, Some(2));
        assert_eq!(m.used(), 2.0);
    }

    #[test]
    fn the_followed_delay_rises_fast_and_falls_slowly() {
        let mut m = meter(1);
        let mut k = 0;
        for _ in 0..100 {
            k += 1;
            m.observe(k, Some(1));
        }
        assert_eq!(m.used(), 1.0);
        // One late command barely moves it.
        k += 1;
        m.observe(k, Some(3));
        assert!(m.used() < 1.6, "{}", m.used());
        // A run of them takes it there within a few.
        for _ in 0..12 {
            k += 1;
            m.observe(k, Some(3));
        }
        assert!(m.used() > 2.9, "{}", m.used());
        // Back to 1: after a second (1000 states) it has fallen 63 %.
        for _ in 0..1000 {
            k += 1;
            m.observe(k, Some(1));
        }
        assert!((m.used() - (1.0 + 2.0 / std::f64::consts::E)).abs() < 0.05);
    }

    #[test]
    fn the_scale_keeps_one_period_and_shrinks_with_the_delay() {
        let (dt, kd, m) = (1e-3, 80.0, 0.122);
        assert_eq!(delay_scale(1.0, dt, kd, m), 1.0);
        assert_eq!(delay_scale(1.0, dt, 120.0, m), 1.0);
        let s: Vec<f64> = [2.0, 3.0, 4.0]
            .iter()
            .map(|&l| delay_scale(l, dt, kd, m))
            .collect();
        assert!((s[0] - 0.508).abs() < 0.01, "{s:?}");
        assert!((s[1] - 0.305).abs() < 0.01, "{s:?}");
        assert!((s[2] - 0.218).abs() < 0.01, "{s:?}");
        assert_eq!(delay_scale(3.0, dt, kd, f64::INFINITY), 1.0);
        assert_eq!(delay_scale(f64::NAN, dt, kd, m), 1.0);
    }

    #[test]
    fn the_shape_is_kept_down_to_the_knee_and_follows_below() {
        let g = [1e4, 4e5, 80.0];
        assert_eq!(delay_gains(g, 1.0), g);
        assert_eq!(delay_gains(g, 0.5), [5e3, 2e5, 40.0]);
        let low = delay_gains(g, 0.1);
        assert!((low[0] - 500.0).abs() < 1e-9 && (low[1] - 1e4).abs() < 1e-6);
        assert!((low[2] - 8.0).abs() < 1e-12);
        assert_eq!(adaptive_weight(1.0), 1.0);
        assert_eq!(adaptive_weight(0.2), 1.0);
        assert!((adaptive_weight(0.1) - 0.25).abs() < 1e-12);
    }

    #[test]
    fn the_smallest_tip_mass_of_the_paper_arm() {
        let arm = Arm::new(&scenario::ArmParams::default());
        let q = Vector2::new(1.0224468793320458, -1.8073719376404398);
        let j = arm.jacobian(&q);
        let m = smallest_tip_mass(&arm, &q, &j);
        // numpy: 1 / max eig(J M⁻¹ Jᵀ) = 0.12221 kg at the path start.
        assert!((m - 0.12221).abs() < 1e-4, "{m}");
    }
}
