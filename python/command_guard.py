"""The plant's command guard, as ``shared::safety::CommandGuard`` in Rust
(shared/src/safety/command_guard.rs): accept or refuse, clamp, hold, time out.
No I/O, no clock (the caller passes the time), no iceoryx2: the case table
``shared/cases/safety.toml`` checks it (``python/test_safety_cases.py``).

Per cycle: ``published(tick, stamp)`` for each state published, ``offer(...)``
for each command received, then ``torque(cycle, dq)``.

* A command is refused when a torque is not finite, its tick is older than
  the last accepted one or beyond the newest state published, its stamp is
  more than FUTURE_TOLERANCE_NS ahead of the clock, or its ``state_stamp_ns``
  is not 0 and not the stamp published for its tick (of the last STAMP_RING).
* Accepted torques beyond ``torque_limit`` are clamped; the last accepted
  torque is held.
* More than ``timeout`` cycles after the last accepted command (the start
  counts as cycle 0), or once ``SAFE_STOP`` was accepted (it stays), the
  torque is the safe one, ``-safe_damping * dq``. ``FINAL`` ends the run.
"""

import math

#: ``shared::msg::FUTURE_TOLERANCE_NS``.
FUTURE_TOLERANCE_NS = 100_000
#: ``shared::safety::STAMP_RING``.
STAMP_RING = 64
#: Bits of ``JointCommand.flags`` the guard reads.
SAFE_STOP = 1 << 0
FINAL = 1 << 3


class CommandGuard:
    """The plant side of the safety rule; see the module documentation."""

    def __init__(self, timeout, torque_limit, safe_damping):
        self.stamps = [(None, 0)] * STAMP_RING
        self.last_applied = None
        self.tau = (0.0, 0.0)
        self.last_fresh = 0
        self.timeout = timeout
        self.limit = torque_limit
        self.damping = safe_damping
        self.safe_stop = False
        self.final = False

    @classmethod
    def for_scenario(cls, rt, torque_limit):
        return cls(rt.get("command_timeout_ticks", 20), torque_limit, rt.get("safe_damping", 2.0))

    def published(self, tick, stamp):
        self.stamps[tick % STAMP_RING] = (tick, stamp)

    def check(self, tick, tau, stamp_ns, state_stamp_ns, newest, now):
        """None if accepted, else why not (the names of shared/cases/safety.toml)."""
        if not all(math.isfinite(x) for x in tau):
            return "non-finite"
        if self.last_applied is not None and tick < self.last_applied:
            return "backwards"
        if tick > newest:
            return "ahead-of-state"
        if stamp_ns > now + FUTURE_TOLERANCE_NS:
            return "from-the-future"
        t, stamp = self.stamps[tick % STAMP_RING]
        if state_stamp_ns != 0 and t == tick and stamp != state_stamp_ns:
            return "foreign-stamp"
        return None

    def accept(self, tick, tau, flags, cycle):
        """Takes a checked command; returns how many torques were clamped."""
        clamped = sum(1 for x in tau if abs(x) > self.limit)
        self.tau = tuple(min(max(x, -self.limit), self.limit) if abs(x) > self.limit else x for x in tau)
        self.last_applied = tick
        self.last_fresh = cycle
        self.safe_stop |= bool(flags & SAFE_STOP)
        self.final |= bool(flags & FINAL)
        return clamped

    def offer(self, tick, tau, stamp_ns, state_stamp_ns, flags, newest, now, cycle):
        """(None, clamped) if accepted, else (why, 0)."""
        why = self.check(tick, tau, stamp_ns, state_stamp_ns, newest, now)
        if why is not None:
            return why, 0
        return None, self.accept(tick, tau, flags, cycle)

    def torque(self, cycle, dq):
        """(tau, safe) for ``cycle`` from joint velocities ``dq``."""
        if self.safe_stop or cycle - self.last_fresh > self.timeout:
            return self.safe_torque(dq), True
        return self.tau, False

    def safe_torque(self, dq):
        return (-dq[0] * self.damping, -dq[1] * self.damping)
