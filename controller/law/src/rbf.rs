//! The RBF network of the paper's section 3 (NOTES.md items 11-12): a plant
//! identifier with 3 inputs and 6 Gaussian nodes, trained online by gradient
//! descent with momentum, whose input sensitivity ∂y/∂u (eq. (21)) scales the
//! online gain correction of the FNN-PID.
//!
//! * nodes (17): `h_j = exp(−‖x − c_j‖² / (2 b_j²))`;
//! * output (18): `y_m = Σ w_j h_j`;
//! * error (19): `ε = y − y_m`, objective `½ ε²`;
//! * updates (20), all increments computed from the parameters before the
//!   step, then applied with momentum `α·(p(k−1) − p(k−2))`:
//!   `w_j += η ε h_j`,
//!   `b_j += η ε w_j h_j ‖x − c_j‖² / b_j³` (then `b_j >= min_width`),
//!   `c_ji += η ε w_j h_j (x_i − c_ji) / b_j²` — the exact gradient; the
//!   paper's printed (20) drops the factor `h_j` here, which we restore;
//! * Jacobian (21): `∂y_m/∂x_1 = Σ w_j h_j (c_j1 − x_1) / b_j²`, x_1 being the
//!   plant input u.

use scenario::RbfSpec;

/// Number of Gaussian nodes.
pub const NODES: usize = 6;
/// Number of inputs.
pub const INPUTS: usize = 3;

/// The network and its momentum memory.
#[derive(Debug, Clone, PartialEq)]
pub struct Rbf {
    /// Output weights w_j.
    pub w: [f64; NODES],
    /// Widths b_j.
    pub b: [f64; NODES],
    /// Centres c_j (one row per node).
    pub c: [[f64; INPUTS]; NODES],
    w_prev: [f64; NODES],
    b_prev: [f64; NODES],
    c_prev: [[f64; INPUTS]; NODES],
    eta: f64,
    alpha: f64,
    min_width: f64,
}

impl Rbf {
    /// The network of a scenario (defaults: eq. (22), η = 0.25, α = 0.04).
    pub fn new(spec: &RbfSpec) -> Self {
        Self {
            w: spec.weights,
            b: spec.widths,
            c: spec.centres,
            w_prev: spec.weights,
            b_prev: spec.widths,
            c_prev: spec.centres,
            eta: spec.eta,
            alpha: spec.alpha,
            min_width: spec.min_width,
        }
    }

    /// Node activations h_j(x), eq. (17).
    pub fn activations(&self, x: &[f64; INPUTS]) -> [f64; NODES] {
        self.activations_and_dist2(x).0
    }

    /// h_j(x) and the squared distances ‖x − c_j‖² they were computed from.
    #[inline]
    fn activations_and_dist2(&self, x: &[f64; INPUTS]) -> ([f64; NODES], [f64; NODES]) {
        let mut h = [0.0; NODES];
        let mut d2 = [0.0; NODES];
        for j in 0..NODES {
            d2[j] = dist2(x, &self.c[j]);
            h[j] = (-d2[j] / (2.0 * self.b[j] * self.b[j])).exp();
        }
        (h, d2)
    }

    /// Network output y_m(x), eq. (18).
    pub fn output(&self, x: &[f64; INPUTS]) -> f64 {
        let h = self.activations(x);
        (0..NODES).map(|j| self.w[j] * h[j]).sum()
    }

    /// Sensitivity ∂y_m/∂x_1 at x, eq. (21).
    pub fn jacobian(&self, x: &[f64; INPUTS]) -> f64 {
        let h = self.activations(x);
        (0..NODES)
            .map(|j| self.w[j] * h[j] * (self.c[j][0] - x[0]) / (self.b[j] * self.b[j]))
            .sum()
    }

    /// One training step on the sample (x, y), eq. (20); returns the error
    /// ε = y − y_m(x) before the step. A non-finite sample is ignored (ε = 0).
    pub fn train(&mut self, x: &[f64; INPUTS], y: f64) -> f64 {
        if !(y.is_finite() && x.iter().all(|v| v.is_finite())) {
            return 0.0;
        }
        // The squared distances of (17) are reused by the width update: the
        // same numbers `dist2(x, &c0[j])` would give again.
        let (h, d2) = self.activations_and_dist2(x);
        let ym: f64 = (0..NODES).map(|j| self.w[j] * h[j]).sum();
        let eps = y - ym;
        let (w0, b0, c0) = (self.w, self.b, self.c);
        for j in 0..NODES {
            let bj2 = b0[j] * b0[j];
            let dw = eps * h[j];
            let db = eps * w0[j] * h[j] * d2[j] / (bj2 * b0[j]);
            self.w[j] = w0[j] + self.eta * dw + self.alpha * (w0[j] - self.w_prev[j]);
            let b = b0[j] + self.eta * db + self.alpha * (b0[j] - self.b_prev[j]);
            self.b[j] = b.max(self.min_width);
            for i in 0..INPUTS {
                let dc = eps * w0[j] * h[j] * (x[i] - c0[j][i]) / bj2;
                self.c[j][i] =
                    c0[j][i] + self.eta * dc + self.alpha * (c0[j][i] - self.c_prev[j][i]);
            }
        }
        self.w_prev = w0;
        self.b_prev = b0;
        self.c_prev = c0;
        eps
    }
}

fn dist2(x: &[f64; INPUTS], c: &[f64; INPUTS]) -> f64 {
    (0..INPUTS).map(|i| (x[i] - c[i]) * (x[i] - c[i])).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn tiny() -> RbfSpec {
        // One active node (the others have zero weight and far centres) so the
        // step can be done by hand.
        RbfSpec {
            weights: [0.5, 0.0, 0.0, 0.0, 0.0, 0.0],
            widths: [1.0; 6],
            centres: [
                [0.0; 3], [50.0; 3], [50.0; 3], [50.0; 3], [50.0; 3], [50.0; 3],
            ],
            ..RbfSpec::default()
        }
    }

    #[test]
    fn one_hand_computed_step_with_momentum() {
        let mut n = Rbf::new(&tiny());
        let x = [1.0, 0.0, 0.0];
        // h1 = exp(−1/2); y_m = 0.5·h1; target y = 1.
        let h1 = (-0.5f64).exp();
        let eps = 1.0 - 0.5 * h1;
        assert!((n.train(&x, 1.0) - eps).abs() < 1e-15);
        // First step: no momentum yet (prev = current).
        let w1 = 0.5 + 0.25 * eps * h1;
        let b1 = 1.0 + 0.25 * eps * 0.5 * h1 * 1.0 / 1.0;
        let c1 = 0.0 + 0.25 * eps * 0.5 * h1 * (1.0 - 0.0) / 1.0;
        assert!((n.w[0] - w1).abs() < 1e-15, "{} vs {w1}", n.w[0]);
        assert!((n.b[0] - b1).abs() < 1e-15);
        assert!((n.c[0][0] - c1).abs() < 1e-15);
        assert_eq!(n.c[0][1], 0.0);
        // Second step: momentum α = 0.04 times the first step's change.
        let d2 = (1.0 - c1) * (1.0 - c1);
        let h = (-d2 / (2.0 * b1 * b1)).exp();
        let eps2 = 1.0 - w1 * h;
        assert!((n.train(&x, 1.0) - eps2).abs() < 1e-15);
        let w2 = w1 + 0.25 * eps2 * h + 0.04 * (w1 - 0.5);
        let b2 = b1 + 0.25 * eps2 * w1 * h * d2 / (b1 * b1 * b1) + 0.04 * (b1 - 1.0);
        let c2 = c1 + 0.25 * eps2 * w1 * h * (1.0 - c1) / (b1 * b1) + 0.04 * (c1 - 0.0);
        assert!((n.w[0] - w2).abs() < 1e-15);
        assert!((n.b[0] - b2).abs() < 1e-15);
        assert!((n.c[0][0] - c2).abs() < 1e-15);
    }

    #[test]
    fn jacobian_matches_finite_difference_with_paper_init() {
        let n = Rbf::new(&RbfSpec::default());
        let x = [0.3, -0.2, 0.7];
        let hstep = 1e-6;
        let fd = (n.output(&[x[0] + hstep, x[1], x[2]]) - n.output(&[x[0] - hstep, x[1], x[2]]))
            / (2.0 * hstep);
        assert!((n.jacobian(&x) - fd).abs() < 1e-8);
    }

    #[test]
    fn training_reduces_the_error_on_a_fixed_sample() {
        let mut n = Rbf::new(&RbfSpec::default());
        let x = [0.5, 0.5, 0.5];
        let e0 = n.train(&x, 1.0).abs();
        let mut e = e0;
        for _ in 0..200 {
            e = n.train(&x, 1.0).abs();
        }
        assert!(e < 0.1 * e0, "{e} vs {e0}");
    }

    #[test]
    fn widths_never_fall_below_the_floor_and_nan_is_ignored() {
        let mut n = Rbf::new(&RbfSpec::default());
        let before = n.clone();
        assert_eq!(n.train(&[f64::NAN, 0.0, 0.0], 1.0), 0.0);
        assert_eq!(n, before);
        for k in 0..1000 {
            n.train(&[3.0, -3.0, 3.0], if k % 2 == 0 { 50.0 } else { -50.0 });
        }
        assert!(n.b.iter().all(|b| *b >= 0.05));
    }
}
