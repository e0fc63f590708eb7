//! Recovery after a disruption: how the laws come back without a bump
//! (docs/MODEL.md, "Recovery").
//!
//! A disruption is a gap in the states stepped on longer than
//! [`RecoveryWindow::gap_limit`] periods (a device stall, a safe-mode
//! episode of the controller, lost states), a tick that does not move
//! forward (a restarted device), or a state of a device that reports the
//! command it applied and reports none (it applied its own safe torque:
//! the law's output was not what moved the arm). From it a recovery window of [`RECOVERY_S`] runs; over
//! its first half the weight is 0, over the second it ramps to 1:
//!
//! * the integrators integrate the error times the weight: a transient
//!   error right after the gap does not wind them up, and what they held
//!   before the gap (the set-point's share of the output) is kept, so the
//!   output does not jump;
//! * the fuzzy gain corrections enter times the weight, the network does
//!   not learn, and the stiffness estimate takes no sample: each adaptive
//!   law runs as its fixed PID (with its schedules and the network
//!   correction it had learned) until the transient is over, so it
//!   recovers wherever the fixed PID does;
//! * the force-error derivative and the identifier's history restart (a
//!   difference across the gap is no rate of anything).

/// Length of the recovery window (s).
pub const RECOVERY_S: f64 = 0.1;

/// Smallest gap (periods) that counts as a disruption: single late or
/// missed states of a realtime loop do not.
pub const MIN_GAP_TICKS: u64 = 5;

/// The recovery window of one controller.
#[derive(Debug, Clone)]
pub struct RecoveryWindow {
    /// Ticks of the window.
    len: u64,
    /// States stepped since the last disruption (saturating).
    since: u64,
    /// Disruptions seen.
    count: u64,
}

impl RecoveryWindow {
    /// A window for period `dt` (s); a run starts outside any window.
    pub fn new(dt: f64) -> Self {
        let len = ((RECOVERY_S / dt).round() as u64).max(2);
        Self {
            len,
            since: len,
            count: 0,
        }
    }

    /// The gap (periods) beyond which a state counts as after a
    /// disruption, for a loop delay of `delay` periods: twice the delay,
    /// at least [`MIN_GAP_TICKS`].
    pub fn gap_limit(delay: f64) -> u64 {
        ((2.0 * delay).ceil() as u64).max(MIN_GAP_TICKS)
    }

    /// A disruption: the window starts again.
    pub fn disrupt(&mut self) {
        self.since = 0;
        self.count = self.count.saturating_add(1);
    }

    /// One state stepped on; returns the weight for it (0 … 1).
    pub fn step(&mut self) -> f64 {
        let w = self.weight();
        self.since = self.since.saturating_add(1);
        w
    }

    /// The weight of the next state: 0 over the first half of the window,
    /// then a linear ramp to 1.
    pub fn weight(&self) -> f64 {
        let half = self.len / 2;
        if self.since >= self.len {
            1.0
        } else if self.since < half {
            0.0
        } else {
            (self.since - half) as f64 / (self.len - half) as f64
        }
    }

    /// Whether the next state is inside a window.
    pub fn active(&self) -> bool {
        self.since < self.len
    }

    /// Disruptions seen so far.
    pub fn count(&self) -> u64 {
        self.count
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_run_starts_outside_and_a_disruption_opens_a_ramped_window() {
        let mut w = RecoveryWindow::new(1e-3);
        assert!(!w.active());
        assert_eq!(w.step(), 1.0);
        w.disrupt();
        let weights: Vec<f64> = (0..120).map(|_| w.step()).collect();
        assert!(weights[..50].iter().all(|&x| x == 0.0));
        assert!(weights[50..100].windows(2).all(|p| p[1] > p[0]));
        assert!(weights[100..].iter().all(|&x| x == 1.0));
        assert_eq!(w.count(), 1);
    }

    #[test]
    fn the_gap_limit_follows_the_delay() {
        assert_eq!(RecoveryWindow::gap_limit(1.0), MIN_GAP_TICKS);
        assert_eq!(RecoveryWindow::gap_limit(4.2), 9);
    }
}
