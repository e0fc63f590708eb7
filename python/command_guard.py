"""The plant's command guard, as ``shared::safety::CommandGuard`` in Rust
(shared/src/safety/command_guard.rs): accept or refuse, clamp, hold, time out.
No I/O, no clock (the caller passes the time), no iceoryx2: the case table
``shared/cases/safety.toml`` checks it (``python/test_safety_cases.py``).

Per cycle: ``published(tick, stamp)`` for each state published, ``offer(...)``
for each command received, then ``torque(cycle, dq, f_n)``, which says whose
command's torque it returns (what the next state reports as ``applied_age``).

* A command is refused when a torque is not finite, its tick is older than
  the last accepted one or beyond the newest state published, its stamp is
  more than FUTURE_TOLERANCE_NS ahead of the clock, or its ``state_stamp_ns``
  is not 0 and not the stamp published for its tick (of the last STAMP_RING).
* Accepted torques beyond ``torque_limit`` are clamped; the last accepted
  torque is held.
* More than ``timeout`` cycles after the last accepted command (the start
  counts as cycle 0), or once ``SAFE_STOP`` was accepted (it stays), the
  torque is the safe one, ``-safe_damping * dq``. ``FINAL`` ends the run.
* The device force limit (``safety.device_force_limit_n``, 0: off): from the
  first cycle whose measured normal force is above it (or not a number), the
  torque is the safe one for the rest of the run (``force_trip`` says when).
"""

import math

#: ``shared::msg::FUTURE_TOLERANCE_NS``.
FUTURE_TOLERANCE_NS = 100_000
#: ``shared::safety::STAMP_RING``.
STAMP_RING = 64
#: Bits of ``JointCommand.flags`` the guard reads.
SAFE_STOP = 1 << 0
FINAL = 1 << 3
#: ``safety.device_force_limit_n`` default (``shared::scenario::SafetySpec``).
DEVICE_FORCE_LIMIT_N = 150.0


def _num(x):
    """A limit as Rust's ``{}`` prints an f64: ``150``, ``150.5``."""
    return str(int(x)) if float(x).is_integer() else repr(float(x))


class CommandGuard:
    """The plant side of the safety rule; see the module documentation."""

    def __init__(self, timeout, torque_limit, safe_damping, force_limit=0.0):
        self.stamps = [(None, 0)] * STAMP_RING
        self.last_applied = None
        self.tau = (0.0, 0.0)
        self.last_fresh = 0
        self.timeout = timeout
        self.limit = torque_limit
        self.damping = safe_damping
        self.force_limit = force_limit
        #: (tick, f_n, limit) of the first cycle past the force limit, or None.
        self.force_trip = None
        self.safe_stop = False
        self.final = False

    @classmethod
    def for_scenario(cls, sc):
        """The guard of a scenario (the parsed TOML): ``runtime.command_timeout_ticks``,
        ``controller.torque_limit``, ``runtime.safe_damping``, ``safety.device_force_limit_n``
        (the Rust defaults where the file has none)."""
        rt = sc.get("runtime", {})
        return cls(rt.get("command_timeout_ticks", 20),
                   sc.get("controller", {}).get("torque_limit", 20.0),
                   rt.get("safe_damping", 2.0),
                   sc.get("safety", {}).get("device_force_limit_n", DEVICE_FORCE_LIMIT_N))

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

    def torque(self, cycle, dq, f_n=0.0):
        """(tau, safe, command_tick) for ``cycle`` from the joint velocities
        ``dq`` and the measured normal force ``f_n`` of the state it starts
        from; ``command_tick`` is the tick of the command whose torque it is,
        None for the safe torque and before the first command."""
        # A force that is not a number is not within the limit either.
        beyond = f_n > self.force_limit or math.isnan(f_n)
        if self.force_limit > 0.0 and self.force_trip is None and beyond:
            self.force_trip = (cycle, f_n, self.force_limit)
        if self.safe_stop or self.force_trip is not None or cycle - self.last_fresh > self.timeout:
            return self.safe_torque(dq), True, None
        return self.tau, False, self.last_applied

    def describe_trip(self):
        """The force trip as the Rust guard words it (``ForceTrip``'s Display)."""
        tick, f_n, limit = self.force_trip
        return (f"device force limit: f_n {f_n:.1f} N > {_num(limit)} N at tick {tick}, "
                "safe torque from here on")

    def safe_torque(self, dq):
        return (-dq[0] * self.damping, -dq[1] * self.damping)
