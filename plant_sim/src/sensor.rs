//! The force sensor at the end-effector: the true contact force plus optional
//! Gaussian noise, clipped to the sensor's range.
//!
//! The noise comes from a ChaCha8 generator seeded with `sensor.seed` and is
//! drawn exactly once per sample (two standard-normal numbers, x then y; none
//! when `noise_std` is 0), so the same scenario gives the same readings bit for
//! bit on every machine.

use nalgebra::Vector2;
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use shared::scenario::SensorParams;

/// The force sensor and its noise generator.
#[derive(Debug, Clone)]
pub struct Sensor {
    rng: ChaCha8Rng,
    noise_std: f64,
    range: f64,
}

/// One reading.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Reading {
    /// Measured force (N, world frame), noise included, clipped.
    pub force: Vector2<f64>,
    /// A component exceeded the range and was clipped.
    pub clipped: bool,
}

impl Sensor {
    /// A sensor with the scenario's noise, seed and range.
    pub fn new(p: &SensorParams) -> Sensor {
        Sensor {
            rng: ChaCha8Rng::seed_from_u64(p.seed),
            noise_std: p.noise_std,
            range: p.range,
        }
    }

    /// Measures the true force `f`; draws the noise of this sample.
    pub fn measure(&mut self, f: &Vector2<f64>) -> Reading {
        let mut m = *f;
        if self.noise_std > 0.0 {
            let nx: f64 = StandardNormal.sample(&mut self.rng);
            let ny: f64 = StandardNormal.sample(&mut self.rng);
            m += Vector2::new(nx, ny) * self.noise_std;
        }
        let clipped = m.x.abs() > self.range || m.y.abs() > self.range;
        Reading {
            force: m.map(|x| x.clamp(-self.range, self.range)),
            clipped,
        }
    }
}
