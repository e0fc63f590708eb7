//! Positional PID, `u = Kp·e + ∫Ki·e dt + Kd·de/dt`. The integral term
//! integrates the gained error (not `Ki·∫e`), so a gain that changes every tick
//! (fuzzy, FNN) never makes the integral term jump — without this a gain
//! flipping at the sampling rate bumps `Ki·∫e` and sustains a limit cycle.
//! Anti-windup is conditional integration: the caller computes the output
//! with the candidate integral and commits it only if nothing saturated.

/// The state of one PID axis.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pid {
    /// The integral term ∫Ki·e dt so far (output units).
    pub integral: f64,
    /// ∫e dt so far (error units·s), for the gain tuners.
    pub raw: f64,
}

/// A tentative integration step, applied by [`Pid::commit`].
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Candidate {
    /// The integral term after the step.
    pub integral: f64,
    /// ∫e dt after the step.
    pub raw: f64,
}

impl Pid {
    /// The integrals if this tick's error were integrated with gain `ki`
    /// (rectangle rule).
    pub fn candidate(&self, ki: f64, e: f64, dt: f64) -> Candidate {
        Candidate {
            integral: self.integral + ki * e * dt,
            raw: self.raw + e * dt,
        }
    }

    /// Accepts a candidate.
    pub fn commit(&mut self, c: Candidate) {
        self.integral = c.integral;
        self.raw = c.raw;
    }
}

/// `Kp·e + i + Kd·de` for gains `[Kp, Ki, Kd]` and integral term `i`.
pub fn output(g: &[f64; 3], e: f64, integral: f64, de: f64) -> f64 {
    g[0] * e + integral + g[2] * de
}

/// Backward-difference derivative through a first-order low-pass filter of
/// time constant `tau` (0: the raw difference). The first sample gives 0.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Derivative {
    prev: f64,
    value: f64,
    primed: bool,
}

impl Derivative {
    /// Feeds sample `x` taken `dt` after the previous one; returns d x/dt.
    pub fn update(&mut self, x: f64, dt: f64, tau: f64) -> f64 {
        if !self.primed {
            self.primed = true;
            self.prev = x;
            self.value = 0.0;
            return 0.0;
        }
        let raw = (x - self.prev) / dt;
        self.prev = x;
        let a = if tau > 0.0 { dt / (tau + dt) } else { 1.0 };
        self.value += a * (raw - self.value);
        self.value
    }

    /// The last value returned.
    pub fn value(&self) -> f64 {
        self.value
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn output_is_the_weighted_sum() {
        assert_eq!(output(&[2.0, 3.0, 5.0], 1.0, 10.0, -1.0), 2.0 + 10.0 - 5.0);
    }

    #[test]
    fn integral_only_moves_when_committed() {
        let mut p = Pid::default();
        let c = p.candidate(3.0, 2.0, 0.5);
        assert_eq!(
            c,
            Candidate {
                integral: 3.0,
                raw: 1.0
            }
        );
        assert_eq!(p.integral, 0.0);
        p.commit(c);
        // A new gain changes the slope of the integral term, not its value.
        assert_eq!(
            p.candidate(10.0, 0.0, 0.5),
            Candidate {
                integral: 3.0,
                raw: 1.0
            }
        );
        assert_eq!(p.candidate(10.0, 2.0, 0.5).integral, 13.0);
    }

    #[test]
    fn derivative_of_a_ramp_converges_to_its_slope() {
        let mut d = Derivative::default();
        assert_eq!(d.update(0.0, 0.001, 0.0), 0.0);
        assert!((d.update(0.003, 0.001, 0.0) - 3.0).abs() < 1e-12);
        let mut f = Derivative::default();
        let mut v = 0.0;
        for k in 0..2000 {
            v = f.update(3.0 * f64::from(k) * 0.001, 0.001, 0.01);
        }
        assert!((v - 3.0).abs() < 1e-9);
    }
}
