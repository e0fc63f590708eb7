//! The control side: PID, fuzzy PID and FNN-PID laws, the reference trajectory,
//! and (in the process) the real-time loop.
//!
//! [`Controller`] is the pure part: one [`Controller::step`] per tick turns an
//! [`Observation`] into joint torques, allocates nothing and is deterministic.
//! The `controller` process (`src/main.rs`) only moves messages and keeps time.
//!
//! Control structure (the same for every law; `docs/MODEL.md (Part II)`), with n the
//! surface's unit outward normal and t its tangent:
//!
//! * force channel (outer): `e_f = f_ref − f_n`, a PID gives the normal shift
//!   `δ = clamp(Kp_f·e_f + ∫Ki_f·e_f + Kd_f·ė_f, ±force_bound)` and the
//!   force-adjusted reference `x_cmd = x_ref − n·δ` (δ > 0 presses deeper);
//! * trajectory channel (inner): `e = x_cmd − x`, `ė = ẋ_ref − n·Ki_f·e_f − ẋ`
//!   (the rate of δ's integral part fed forward), a PID per
//!   surface axis (tangential, normal) with the same base gains, each axis's
//!   gains tuned from its own error, gives a Cartesian force
//!   `F = t·PID_t(e_t) + n·PID_n(e_n)`;
//! * joint torques `τ = Jᵀ(q)·F + G(q) − Jᵀ(q)·(f_n·n)` (gravity and measured
//!   contact force compensated, the latter optional), each joint clamped to
//!   ±torque_limit; while clamped, no integrator moves (anti-windup).
#![deny(missing_docs)]

mod channel;
pub use law;
pub mod misses;
pub mod trajectory;

use arm::Arm;
use channel::{Channel, TickTuning};
pub use law::delay::DelayInfo;
use law::delay::{adaptive_weight, delay_scale, smallest_tip_mass, DelayMeter};
use law::fnn_pid::{GainTuner, Tuning};
use law::pid::{Candidate, Derivative};
use law::recovery::RecoveryWindow;
use law::stiffness::StiffnessEstimator;
use nalgebra::Vector2;
use shared::scenario::ControllerKind;
use shared::Scenario;
use trajectory::Trajectory;

/// What the controller sees at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// Tick number of the sample.
    pub tick: u64,
    /// Sample time (s).
    pub t: f64,
    /// Joint angles (rad).
    pub q: Vector2<f64>,
    /// Joint velocities (rad/s).
    pub dq: Vector2<f64>,
    /// Measured normal contact force (N).
    pub f_n: f64,
    /// Periods from the tick of the command the device applied over the
    /// period that produced this sample to the sample's tick
    /// (`PlantState::applied_age` when the state carries
    /// `APPLIED_REPORTED`); `None` when the device does not report it.
    pub applied_age: Option<u32>,
}

/// The gains in use at one tick, per channel: `[kp, ki, kd]`.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Gains {
    /// Trajectory (position) channel, tangential axis.
    pub position: [f64; 3],
    /// Trajectory (position) channel, normal axis (same base gains, tuned
    /// from the normal error).
    pub position_normal: [f64; 3],
    /// Constant-force channel.
    pub force: [f64; 3],
}

/// What one tick produces.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ControlOutput {
    /// Joint torques (N·m), saturated to the configured limit.
    pub tau: Vector2<f64>,
    /// Nominal end-effector reference (m).
    pub x_ref: Vector2<f64>,
    /// Force-adjusted reference actually tracked (m).
    pub x_cmd: Vector2<f64>,
    /// Force set-point (N).
    pub f_ref: f64,
    /// Gains in use.
    pub gains: Gains,
    /// The torque was saturated this tick.
    pub saturated: bool,
    /// The loop delay measured and used this tick.
    pub delay: DelayInfo,
}

/// Why a controller could not be built.
#[derive(Debug, thiserror::Error)]
pub enum ControllerError {
    /// A parameter combination the law cannot run with.
    #[error("controller cannot be built: {0}")]
    Config(String),
}

/// A control law with its trajectory, ready to step.
#[derive(Debug, Clone)]
pub struct Controller {
    kind: ControllerKind,
    arm: Arm,
    normal: Vector2<f64>,
    tangent: Vector2<f64>,
    force_active: bool,
    traj: Trajectory,
    f_ref: f64,
    bound: f64,
    tau_limit: f64,
    anti_windup: bool,
    contact_ff: bool,
    dt: f64,
    force_filter_s: f64,
    /// Trajectory channel, tangential axis.
    tangential: Channel,
    /// Trajectory channel, normal axis (the position channel's base gains).
    normal_axis: Channel,
    /// Constant-force channel.
    force: Channel,
    d_force: Derivative,
    /// The force gains' stiffness schedule: the fuzzy PID and the FNN-PID
    /// with `controller.stiffness.enabled` only (nothing else reads it).
    stiffness: Option<StiffnessEstimator>,
    /// The loop delay, measured or declared ([`law::delay`]).
    delay: DelayMeter,
    /// The recovery window after a disruption ([`law::recovery`]).
    recovery: RecoveryWindow,
    /// The trajectory channel's base Kd, on which the adaptive weight of
    /// the delay schedule is taken.
    base_kd: f64,
    delta: f64,
    u_t_prev: f64,
    u_n_prev: f64,
    prev_tick: Option<u64>,
    last_gap: u64,
    last: ControlOutput,
}

/// Longest gap between two stepped states, in periods, that the force-error
/// rate is taken over (see [`Controller::step`]). A longer gap counts as this
/// many periods: after a long outage the difference is no longer a rate of
/// anything, and a larger divisor would only hide a real change.
pub const MAX_GAP_TICKS: u64 = 10;

impl Controller {
    /// Builds the law `kind` (overriding the scenario's) for a scenario.
    pub fn new(scenario: &Scenario, kind: ControllerKind) -> Result<Self, ControllerError> {
        let c = &scenario.controller;
        // The controller's model: the plant's parameters unless the scenario
        // gives it its own beliefs (`controller.model`).
        let arm = Arm::new(c.model.arm.as_ref().unwrap_or(&scenario.arm));
        let n = c.model.unit_normal(scenario.surface.unit_normal());
        let normal = Vector2::new(n[0], n[1]);
        if !normal.iter().all(|v| v.is_finite()) || (normal.norm() - 1.0).abs() > 1e-9 {
            return Err(ControllerError::Config(format!(
                "surface.normal {:?} cannot be normalised",
                scenario.surface.normal
            )));
        }
        let tangent = Vector2::new(-normal.y, normal.x);
        let q0 = Vector2::new(scenario.initial.q[0], scenario.initial.q[1]);
        let traj = Trajectory::new(&scenario.trajectory, arm.fk(&q0));
        let force_active = scenario.surface.enabled;
        let x0 = traj.sample(0.0).p;
        let last = ControlOutput {
            tau: Vector2::zeros(),
            x_ref: x0,
            x_cmd: x0,
            f_ref: if force_active { c.force_setpoint } else { 0.0 },
            gains: Gains::default(),
            saturated: false,
            delay: DelayInfo::default(),
        };
        Ok(Self {
            kind,
            arm,
            normal,
            tangent,
            force_active,
            traj,
            f_ref: c.force_setpoint,
            bound: c.force_bound,
            tau_limit: c.torque_limit,
            anti_windup: c.anti_windup,
            contact_ff: c.contact_feedforward,
            dt: scenario.timing.period_s,
            force_filter_s: c.force.derivative_filter_s,
            tangential: Channel::new(GainTuner::new(kind, &c.position, &c.rbf)),
            normal_axis: Channel::new(GainTuner::new(kind, &c.position, &c.rbf)),
            force: Channel::new(GainTuner::new(kind, &c.force, &c.rbf)),
            d_force: Derivative::default(),
            stiffness: (c.stiffness.enabled
                && matches!(kind, ControllerKind::FuzzyPid | ControllerKind::FnnPid))
            .then(|| {
                StiffnessEstimator::new(&c.stiffness, scenario.timing.period_s, c.force_setpoint)
            }),
            delay: DelayMeter::new(&c.delay, scenario.timing.period_s),
            recovery: RecoveryWindow::new(scenario.timing.period_s),
            base_kd: c.position.kd,
            delta: 0.0,
            u_t_prev: 0.0,
            u_n_prev: 0.0,
            prev_tick: None,
            last_gap: 1,
            last,
        })
    }

    /// The reference trajectory.
    pub fn trajectory(&self) -> &Trajectory {
        &self.traj
    }

    /// The current normal shift δ of the position reference (m).
    pub fn force_shift(&self) -> f64 {
        self.delta
    }

    /// Disruptions the law has recovered from (or is recovering from):
    /// gaps, ticks that did not move forward, states under the device's
    /// safe torque ([`law::recovery`]).
    pub fn disruptions(&self) -> u64 {
        self.recovery.count()
    }

    /// Periods between the last two states stepped on (1 when none was
    /// missed; capped at [`MAX_GAP_TICKS`]).
    pub fn last_gap(&self) -> u64 {
        self.last_gap
    }

    /// Periods since the previous state stepped on: 1 for the first state and
    /// for a repeated or older tick (a restarted source), capped at
    /// [`MAX_GAP_TICKS`].
    fn gap_to(&self, tick: u64) -> u64 {
        match self.prev_tick {
            Some(p) if tick > p => (tick - p).min(MAX_GAP_TICKS),
            _ => 1,
        }
    }

    /// One control tick. Allocates nothing, locks nothing. A non-finite
    /// observation gives the safe output (zero torque) and leaves the state as it was.
    ///
    /// Gaps: when states were missed (`obs.tick` more than one past the
    /// previous state stepped on), the force-error rate is taken over the
    /// elapsed `gap·period` (at most [`MAX_GAP_TICKS`] periods); the
    /// integrals, the gain tuners and the identifier count one period per
    /// state, which measured better under injected gaps than integrating the
    /// newest error over the whole gap (`docs/MODEL.md` §11a). With no gap
    /// the arithmetic is exactly the one-period one.
    pub fn step(&mut self, obs: &Observation) -> ControlOutput {
        let r = self.traj.sample(obs.t);
        let finite = obs.t.is_finite()
            && obs.q.iter().all(|v| v.is_finite())
            && obs.dq.iter().all(|v| v.is_finite())
            && obs.f_n.is_finite();
        if self.kind == ControllerKind::None || !finite {
            self.last = ControlOutput {
                tau: Vector2::zeros(),
                x_ref: r.p,
                x_cmd: r.p,
                f_ref: self.last.f_ref,
                gains: Gains::default(),
                saturated: false,
                delay: self.last.delay,
            };
            return self.last;
        }
        let dt = self.dt;
        // Disruptions (law::recovery): a tick that does not move forward, a
        // long gap, a state under the device's own safe torque.
        let backwards = matches!(self.prev_tick, Some(p) if obs.tick <= p);
        if backwards {
            self.delay.restart();
        }
        // A device that has reported the commands it applied and reports
        // none now applied its own (safe) torque over this period.
        let lapsed = obs.applied_age.is_none() && self.delay.measured_once();
        let delay_info = self.delay.observe(obs.tick, obs.applied_age);
        let delay_used = self.delay.used();
        let long_gap = matches!(self.prev_tick,
            Some(p) if obs.tick > p && obs.tick - p > RecoveryWindow::gap_limit(delay_used));
        if backwards || long_gap || lapsed {
            self.recovery.disrupt();
            self.d_force = Derivative::default();
            self.tangential.tuner.restart();
            self.normal_axis.tuner.restart();
            self.force.tuner.restart();
        }
        // The delay schedule (law::delay): the trajectory channel's gains
        // fall with the loop delay, on the tip's smallest effective mass
        // here; beyond its knee the adaptive corrections fade too.
        let kin = self.arm.terms(&obs.q, &obs.dq);
        let (p, jac, v) = (kin.ee, kin.jacobian, kin.ee_vel);
        let mass = if self.delay.schedules() {
            smallest_tip_mass(&self.arm, &obs.q, &jac)
        } else {
            f64::INFINITY
        };
        let schedule = |kd: f64| delay_scale(delay_used, dt, kd, mass);
        let adaptive = adaptive_weight(schedule(self.base_kd));
        let recovering = self.recovery.active();
        let weight = self.recovery.step();
        let tick = TickTuning {
            weight,
            tuning: if recovering {
                Tuning {
                    fuzzy_weight: weight * adaptive,
                    learn: false,
                }
            } else if adaptive < 1.0 {
                Tuning {
                    fuzzy_weight: adaptive,
                    learn: true,
                }
            } else {
                Tuning::FULL
            },
        };
        // The force-error rate is a difference quotient: over a gap it is
        // taken over the time that really elapsed (`docs/MODEL.md` §11a).
        let gap = self.gap_to(obs.tick);
        let dt_rate = if gap == 1 { dt } else { dt * gap as f64 };

        // The one `terms` call above gave position, Jacobian and J·q̇ from a
        // single set of sines and cosines (the same numbers `fk`, `jacobian`
        // and `jacobian * dq` would give, with 3 `sin_cos` instead of 6).

        // Force channel: normal shift δ of the reference, bounded. The
        // adaptive laws scale its gains by the stiffness schedule's three
        // bands at the estimate k̂ (`law::stiffness::gain_scale`,
        // docs/MODEL.md §21).
        let scale = match &mut self.stiffness {
            Some(est) if self.force_active => {
                let consecutive = !recovering
                    && matches!(self.prev_tick, Some(t) if obs.tick == t.wrapping_add(1));
                est.observe(
                    obs.f_n,
                    self.normal.dot(&p),
                    self.tangent.dot(&p),
                    consecutive,
                );
                est.gain_scale()
            }
            _ => 1.0,
        };
        let (delta, delta_i, g_f, force_clamped, delta_rate) = if self.force_active {
            let e = self.f_ref - obs.f_n;
            let de = self.d_force.update(e, dt_rate, self.force_filter_s);
            let f = self
                .force
                .step((e, de, self.delta, obs.f_n), dt, scale, &tick, |_| 1.0);
            let raw = f.u;
            let d = raw.clamp(-self.bound, self.bound);
            // Clamped and the error pushes further out: hold the integral.
            let clamped = d != raw && e * raw > 0.0;
            // Rate of the integral part of δ, fed forward to the normal axis.
            let rate = if d == raw { f.gains[1] * e } else { 0.0 };
            (d, f.integral, f.gains, clamped, rate)
        } else {
            (0.0, Candidate::default(), [0.0; 3], false, 0.0)
        };

        // Trajectory channel on the force-adjusted reference.
        let x_cmd = r.p - self.normal * delta;
        let e = x_cmd - p;
        let de = r.v - self.normal * delta_rate - v;
        let (t, n) = (self.tangent, self.normal);
        let st = self.tangential.step(
            (t.dot(&e), t.dot(&de), self.u_t_prev, t.dot(&p)),
            dt,
            1.0,
            &tick,
            schedule,
        );
        let sn = self.normal_axis.step(
            (n.dot(&e), n.dot(&de), self.u_n_prev, n.dot(&p)),
            dt,
            1.0,
            &tick,
            schedule,
        );
        let (f_t, f_n) = (st.u, sn.u);
        let mut force = self.tangent * f_t + self.normal * f_n;
        if self.contact_ff && self.force_active {
            force -= self.normal * obs.f_n;
        }
        let raw = jac.transpose() * force + self.arm.gravity(&obs.q);
        let lim = self.tau_limit;
        let tau = raw.map(|x| x.clamp(-lim, lim));
        let saturated = tau != raw;

        if !(self.anti_windup && saturated) {
            self.tangential.pid.commit(st.integral);
            self.normal_axis.pid.commit(sn.integral);
            if !(self.anti_windup && force_clamped) {
                self.force.pid.commit(delta_i);
            }
        }
        self.prev_tick = Some(obs.tick);
        self.last_gap = gap;
        self.delta = delta;
        self.u_t_prev = f_t;
        self.u_n_prev = f_n;
        self.last = ControlOutput {
            tau,
            x_ref: r.p,
            x_cmd,
            f_ref: if self.force_active { self.f_ref } else { 0.0 },
            gains: Gains {
                position: st.gains,
                position_normal: sn.gains,
                force: g_f,
            },
            saturated,
            delay: delay_info,
        };
        self.last
    }

    /// The command to send when the loop must stop safely: zero torque, with
    /// the last references and gains for the record.
    pub fn safe_output(&self) -> ControlOutput {
        ControlOutput {
            tau: Vector2::zeros(),
            saturated: false,
            ..self.last
        }
    }
}
