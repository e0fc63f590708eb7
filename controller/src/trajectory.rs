//! The end-effector reference: position, velocity and acceleration at time t,
//! from the scenario's [`TrajectorySpec`]. A `line` moves from `start` to
//! `end` with the quintic (minimum-jerk) time law
//! `s(τ) = 10τ³ − 15τ⁴ + 6τ⁵`, τ = (t − t_start)/(t_end − t_start),
//! so velocity and acceleration are zero at both ends (peak speed 1.875·L/T).

use nalgebra::Vector2;
use shared::scenario::{TrajectoryKind, TrajectorySpec};

/// One sample of the reference.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RefSample {
    /// Position (m).
    pub p: Vector2<f64>,
    /// Velocity (m/s).
    pub v: Vector2<f64>,
    /// Acceleration (m/s²).
    pub a: Vector2<f64>,
}

/// A reference trajectory.
#[derive(Debug, Clone, PartialEq)]
pub struct Trajectory {
    kind: TrajectoryKind,
    start: Vector2<f64>,
    end: Vector2<f64>,
    t0: f64,
    t1: f64,
}

impl Trajectory {
    /// The trajectory of a scenario. `fallback` is held for `kind = none`.
    pub fn new(spec: &TrajectorySpec, fallback: Vector2<f64>) -> Self {
        let start = match spec.kind {
            TrajectoryKind::None => fallback,
            _ => Vector2::new(spec.start[0], spec.start[1]),
        };
        let end = match spec.kind {
            TrajectoryKind::Line => Vector2::new(spec.end[0], spec.end[1]),
            _ => start,
        };
        Self {
            kind: spec.kind,
            start,
            end,
            t0: spec.t_start_s,
            t1: spec.t_end_s,
        }
    }

    /// The reference at time t (s).
    pub fn sample(&self, t: f64) -> RefSample {
        let zero = Vector2::zeros();
        if self.kind != TrajectoryKind::Line || !(self.t1 > self.t0) {
            return RefSample { p: self.start, v: zero, a: zero };
        }
        let dur = self.t1 - self.t0;
        let tau = ((t - self.t0) / dur).clamp(0.0, 1.0);
        let (t2, t3) = (tau * tau, tau * tau * tau);
        let s = t3 * (10.0 - 15.0 * tau + 6.0 * t2);
        let (ds, dds) = if t > self.t0 && t < self.t1 {
            (
                30.0 * t2 * (1.0 - 2.0 * tau + t2) / dur,
                60.0 * tau * (1.0 - 3.0 * tau + 2.0 * t2) / (dur * dur),
            )
        } else {
            (0.0, 0.0)
        };
        let d = self.end - self.start;
        RefSample { p: self.start + d * s, v: d * ds, a: d * dds }
    }

    /// Length of the path (m).
    pub fn length(&self) -> f64 {
        (self.end - self.start).norm()
    }

    /// Peak speed (m/s).
    pub fn peak_speed(&self) -> f64 {
        if self.kind == TrajectoryKind::Line && self.t1 > self.t0 {
            1.875 * self.length() / (self.t1 - self.t0)
        } else {
            0.0
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line() -> Trajectory {
        Trajectory::new(
            &TrajectorySpec { kind: TrajectoryKind::Line, start: [0.7, 0.4], end: [0.9, 0.4], t_start_s: 1.0, t_end_s: 5.0 },
            Vector2::zeros(),
        )
    }

    #[test]
    fn line_holds_outside_and_moves_inside() {
        let tr = line();
        assert_eq!(tr.sample(0.0).p, Vector2::new(0.7, 0.4));
        assert_eq!(tr.sample(9.0).p, Vector2::new(0.9, 0.4));
        assert_eq!(tr.sample(0.5).v, Vector2::zeros());
        let mid = tr.sample(3.0);
        assert!((mid.p.x - 0.8).abs() < 1e-12);
        assert!((mid.v.x - tr.peak_speed()).abs() < 1e-12);
    }

    #[test]
    fn velocity_and_acceleration_are_the_derivatives() {
        let tr = line();
        let h = 1e-6;
        for t in [1.3, 2.2, 3.7, 4.9] {
            let fd_v = (tr.sample(t + h).p - tr.sample(t - h).p) / (2.0 * h);
            let fd_a = (tr.sample(t + h).v - tr.sample(t - h).v) / (2.0 * h);
            assert!((fd_v - tr.sample(t).v).norm() < 1e-7);
            assert!((fd_a - tr.sample(t).a).norm() < 1e-6);
        }
    }
}
