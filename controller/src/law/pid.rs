//! Positional PID, `u = Kp·e + Ki·∫e dt + Kd·de/dt`, with the integral kept
//! outside the gain so that gains may change every tick without a bump in the
//! integral term's state, and conditional integration for anti-windup: the
//! caller computes the output with the candidate integral and commits it only
//! if nothing saturated.

/// The state of one PID axis: its integral of the error.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Pid {
    /// ∫e dt so far.
    pub integral: f64,
}

impl Pid {
    /// The integral if this tick's error were integrated (rectangle rule).
    pub fn candidate(&self, e: f64, dt: f64) -> f64 {
        self.integral + e * dt
    }

    /// Accepts a candidate integral.
    pub fn commit(&mut self, integral: f64) {
        self.integral = integral;
    }
}

/// `Kp·e + Ki·i + Kd·de` for gains `[Kp, Ki, Kd]`.
pub fn output(g: &[f64; 3], e: f64, integral: f64, de: f64) -> f64 {
    g[0] * e + g[1] * integral + g[2] * de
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
        assert_eq!(output(&[2.0, 3.0, 5.0], 1.0, 10.0, -1.0), 2.0 + 30.0 - 5.0);
    }

    #[test]
    fn integral_only_moves_when_committed() {
        let mut p = Pid::default();
        let c = p.candidate(2.0, 0.5);
        assert_eq!(c, 1.0);
        assert_eq!(p.integral, 0.0);
        p.commit(c);
        assert_eq!(p.candidate(2.0, 0.5), 2.0);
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
