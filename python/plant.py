#!/usr/bin/env python3
"""A plant process in Python that stands in for ``plant_sim``: it speaks the
fnnpid contract (docs/CONTRACT.md) through the ``iceoryx2`` package and runs a
small plant model of its own, so the real ``controller`` and ``logger`` close
the loop with it unchanged.

Model: the scenario's two-link arm (``[arm]``, ``[initial]``) pressing on its
surface (``[surface]``: a line with outward normal n, Kelvin-Voigt contact
``f_n = max(0, k·δ + d·δ̇)`` for penetration δ > 0, frictionless), integrated
with semi-implicit Euler in ``timing.substeps`` substeps per period. It reports
q, dq, end-effector position and velocity, the contact force vector and f_n.

    python3 python/plant.py --scenario FILE --prefix PREFIX [--clock lockstep|device] [--wait-subscribers N]
    python/plant.py --scenario FILE --prefix PREFIX --mode lockstep|realtime|triggered [--wait-subscribers N]

* ``--mode`` is what ``fnnpid run --plant python/plant.py`` passes: ``lockstep``
  means ``--clock lockstep``, ``realtime`` and ``triggered`` mean ``--clock device``.
* ``--clock lockstep`` (default): publish state k, wait for command k (up to
  ``runtime.lockstep_timeout_ms``), step. Controller ``--mode lockstep``.
* ``--clock device``: this process owns the clock, one cycle per period on
  CLOCK_MONOTONIC: publish the state, wait for the command answering it for up
  to 3/4 of the period, apply it (or hold the last one), step. Controller
  ``--mode triggered`` (it releases on each new state) or ``--mode realtime``.
* ``--causal`` (device clock): a device that, at tick k, reads its commands,
  samples and publishes state k, then applies over the next period the newest
  command read, the answer to state k − 1 (loop delay 2; ``run_causal``). ``--stall-at S --stall-ms MS``
  blocks its loop once, MS ms at S s; the arm moves under the torque held and
  the ticks jump by the periods missed (``Stall``).

Safety is ``command_guard.CommandGuard``, the Python twin of
``shared::safety::CommandGuard`` (both replay ``shared/cases/safety.toml``):
bad commands are rejected; torques are clamped to ``controller.torque_limit``;
after ``runtime.command_timeout_ticks`` cycles without a fresh command, after
``SAFE_STOP``, or for good once the normal force passes
``safety.device_force_limit_n`` (``plant.py: device force limit: …``), the safe
torque (``-runtime.safe_damping·dq``) is applied and states carry SAFE_MODE;
``FINAL`` ends the run; SIGTERM/SIGINT stop it cleanly. Every state reports the
command applied over the period that produced it (``applied_age`` with
``APPLIED_REPORTED``): this plant applies the command answering state k from
k to k + 1, a loop delay of 1. It prints
``plant.py: ready: …`` once the controller is there and ``plant.py: stopping: …``
at the end. Exit codes: 0 done, 1 failure, 2 bad arguments, 128+signal when stopped.
"""

import argparse
import ctypes
import math
import os
import signal
import struct
import sys
import time
import tomllib

import iceoryx2 as iox

import fnnpid_contract as c
from command_guard import CommandGuard

STOP = {"signal": 0}


def on_signal(sig, _frame):
    STOP["signal"] = sig


class Arm:
    """Two-link planar arm (θ1 from +x, θ2 relative to link 1, gravity −y) on a surface."""

    def __init__(self, sc):
        a = sc.get("arm", {})
        self.l1, self.l2 = a.get("l1", 0.8), a.get("l2", 0.4)
        m1, m2 = a.get("m1", 0.1), a.get("m2", 0.1)
        p1, p2 = a.get("p1", 0.4), a.get("p2", 0.2)
        i1, i2 = a.get("i1", 0.064), a.get("i2", 0.016)
        g = a.get("g", 9.81)
        self.b = list(a.get("joint_damping", [0.0, 0.0]))
        self.A = i1 + m1 * p1 * p1 + m2 * self.l1 * self.l1
        self.B = i2 + m2 * p2 * p2
        self.C = m2 * self.l1 * p2
        self.ga = (m1 * p1 + m2 * self.l1) * g
        self.gb = m2 * p2 * g
        s = sc.get("surface", {})
        self.enabled = s.get("enabled", True)
        nx, ny = s.get("normal", [0.0, 1.0])
        norm = math.hypot(nx, ny)
        self.n = (nx / norm, ny / norm)
        self.offset = s.get("offset", 0.4)
        self.k = s.get("stiffness", 1e4)
        self.d = s.get("damping", 10.0)
        init = sc.get("initial", {})
        self.q = list(init.get("q", [0.0, 0.0]))
        self.dq = list(init.get("dq", [0.0, 0.0]))

    def kinematics(self, q, dq):
        """End-effector position, velocity and the Jacobian rows."""
        s1, c1 = math.sin(q[0]), math.cos(q[0])
        s12, c12 = math.sin(q[0] + q[1]), math.cos(q[0] + q[1])
        j11, j12 = -self.l1 * s1 - self.l2 * s12, -self.l2 * s12
        j21, j22 = self.l1 * c1 + self.l2 * c12, self.l2 * c12
        x = (self.l1 * c1 + self.l2 * c12, self.l1 * s1 + self.l2 * s12)
        v = (j11 * dq[0] + j12 * dq[1], j21 * dq[0] + j22 * dq[1])
        return x, v, (j11, j12, j21, j22)

    def contact(self, x, v):
        """(force vector on the arm, f_n, penetration)."""
        if not self.enabled:
            return (0.0, 0.0), 0.0, 0.0
        n = self.n
        delta = self.offset - (n[0] * x[0] + n[1] * x[1])
        if delta <= 0.0:
            return (0.0, 0.0), 0.0, delta
        f_n = max(0.0, self.k * delta - self.d * (n[0] * v[0] + n[1] * v[1]))
        return (f_n * n[0], f_n * n[1]), f_n, delta

    def step(self, tau, dt, substeps):
        q, dq = self.q, self.dq
        for _ in range(substeps):
            x, v, (j11, j12, j21, j22) = self.kinematics(q, dq)
            f, _, _ = self.contact(x, v)
            # generalised forces: τ + Jᵀ f − C − G − B q̇
            c2 = math.cos(q[1])
            h = self.C * math.sin(q[1])
            cor = (-h * (2.0 * dq[0] * dq[1] + dq[1] * dq[1]), h * dq[0] * dq[0])
            c1, c12 = math.cos(q[0]), math.cos(q[0] + q[1])
            grav = (self.ga * c1 + self.gb * c12, self.gb * c12)
            r0 = tau[0] + j11 * f[0] + j21 * f[1] - cor[0] - grav[0] - self.b[0] * dq[0]
            r1 = tau[1] + j12 * f[0] + j22 * f[1] - cor[1] - grav[1] - self.b[1] * dq[1]
            m11 = self.A + self.B + 2.0 * self.C * c2
            m12 = self.B + self.C * c2
            m22 = self.B
            det = m11 * m22 - m12 * m12
            dd0 = (m22 * r0 - m12 * r1) / det
            dd1 = (m11 * r1 - m12 * r0) / det
            dq = [dq[0] + dd0 * dt, dq[1] + dd1 * dt]
            q = [q[0] + dq[0] * dt, q[1] + dq[1] * dt]
        self.q, self.dq = q, dq

    def f_n(self):
        """The normal force now."""
        x, v, _ = self.kinematics(self.q, self.dq)
        return self.contact(x, v)[1]

    def sample(self, tick, t, flags, applied=None):
        """The state of ``tick``; ``applied`` is the tick of the command applied
        over the period that produced it (None: none, or the safe torque)."""
        x, v, _ = self.kinematics(self.q, self.dq)
        f, f_n, delta = self.contact(x, v)
        s = c.PlantState()
        s.tick, s.stamp_ns, s.t = tick, c.now_ns(), t
        s.q[0], s.q[1] = self.q
        s.dq[0], s.dq[1] = self.dq
        s.ee[0], s.ee[1] = x
        s.ee_vel[0], s.ee_vel[1] = v
        s.force[0], s.force[1] = f
        s.f_n = f_n
        s.penetration = max(delta, 0.0)
        s.flags = flags
        if applied is not None:
            s.flags |= c.StateFlags.APPLIED_REPORTED
            s.applied_age = min(tick - applied, 2**32 - 1)
        return s


def realtime_settings(rt):
    """Device clock: SCHED_FIFO at runtime.priority, mlockall and the CPU-latency
    request; returns (what was refused, the open request file or None). Keep the
    file open for as long as the loop runs: closing it ends the request."""
    degraded = []
    latency = None
    us = c.cpu_latency_for(rt, False)
    if us is not None:
        try:
            latency = open(c.CPU_DMA_LATENCY, "wb", buffering=0)
            latency.write(struct.pack("=i", us))
        except OSError as e:
            degraded.append(f"cpu latency request refused: cannot open {c.CPU_DMA_LATENCY} "
                            f"for writing: {e} (run as root or give this user write access)")
            latency = None
    prio = rt.get("priority", 80)
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(prio))
    except (OSError, AttributeError) as e:
        degraded.append(f"SCHED_FIFO priority {prio} refused: {e}")
    if rt.get("lock_memory", True):
        try:
            libc = ctypes.CDLL(None, use_errno=True)
            if libc.mlockall(1 | 2) != 0:  # MCL_CURRENT | MCL_FUTURE
                degraded.append(f"mlockall refused: {os.strerror(ctypes.get_errno())}")
        except OSError as e:
            degraded.append(f"mlockall refused: {e}")
    return degraded, latency


def waited_for(wanted):
    """Who the `wanted` state subscribers are, as shared::ports words it: the
    plant knows their number (--wait-subscribers), not whether a logger is
    among them."""
    others = max(wanted - 1, 0)
    if others == 0:
        return "the controller"
    return (f"the controller plus {others} other(s): the logger and the observers of fnnpid "
            "run --wait-observers, or what the plant's --wait-subscribers counts beyond the "
            "controller")


class Stall:
    """``--stall-at S --stall-ms MS`` (with ``--causal``): the device's loop
    blocks once, for MS ms, at the first tick at or after S s (before it reads
    its commands and samples). The arm meanwhile: a real device's arm keeps
    moving under the torque last written to its drive, so on resuming the model
    integrates the periods missed with that torque held (the guard does not run
    while the loop is blocked), and the tick numbering jumps by those periods,
    as a device clock does; the first state after the stall reports the held
    command's age."""

    def __init__(self, at_s, ms, period_s):
        self.tick = max(0, round(at_s / period_s))
        self.ms = ms
        self.done = False

    def block_if_due(self, k):
        """Blocks at the stall's tick; True if it did."""
        if self.done or k < self.tick:
            return False
        self.done = True
        time.sleep(self.ms / 1000.0)
        return True


def causal_args_error(args):
    """Why ``--causal``/``--stall-*`` do not go with the other arguments, or None."""
    if args.causal and args.clock != "device":
        return "--causal needs the device clock (--clock device, or --mode realtime/triggered)"
    if (args.stall_at is None) != (args.stall_ms is None):
        return "--stall-at and --stall-ms go together"
    if args.stall_at is not None:
        if not args.causal:
            return "--stall-at needs --causal"
        if not (args.stall_at >= 0.0 and args.stall_ms > 0.0):
            return "--stall-at must be >= 0 s and --stall-ms > 0 ms"
    return None


def take_commands(command, guard, newest, k):
    """Offers ``guard`` every command received since the last call (``newest``:
    the newest state published; ``k``: the tick it would apply from). Returns
    how many it took, how many it refused, and whether one taken answers ``k``."""
    taken = refused = 0
    answers = False
    while True:
        sample = command.receive()
        if sample is None:
            return taken, refused, answers
        cmd = sample.payload().contents
        why, _ = guard.offer(cmd.tick, (cmd.tau[0], cmd.tau[1]), cmd.stamp_ns,
                             cmd.state_stamp_ns, cmd.flags, newest, c.now_ns(), k)
        if why is None:
            taken += 1
            answers |= cmd.tick == k
        else:
            refused += 1


def run_causal(arm, guard, state, command, period, period_s, substeps, cycles, lead, stall):
    """``--causal`` (device clock): a device on its own clock that, per tick k,
    reads the commands that came since its last tick, samples and publishes
    state k, then applies over the next period the newest command it read: the
    answer to state k − 1, one period late (the answer to state k is read at
    tick k + 1). Its loop delay is 2: every state reports a command at least 2
    periods old. Waking a period or more late (a stall, ``late cycles``) skips
    the ticks missed, the arm moving meanwhile under the torque held (``Stall``).
    ``FINAL`` is applied over one period, then the loop ends. Returns the exit
    code; prints what the plain loop prints."""
    dt = period_s / substeps
    start = c.now_ns() + period
    published = applied = held = safe_cycles = rejected = late = 0
    tau, was_safe, applied_tick = (0.0, 0.0), False, None
    newest = -1  # the newest state published
    trip_told = False
    k = 0
    while k < cycles:
        release = start + k * period
        if lead > 0 and c.sleep_until(release - lead):
            state.update_connections()
        c.sleep_until(release)
        stalled = stall is not None and stall.block_if_due(k)
        behind = max(0, (c.now_ns() - release) // period)
        if behind:
            late += behind
            for _ in range(behind):
                arm.step(tau, dt, substeps)
        if stalled:
            print(f"plant.py: stalled {stall.ms:g} ms at tick {k}: {behind} periods missed, "
                  "the arm moved under the torque held", flush=True)
        k += behind
        if STOP["signal"]:
            break
        taken, refused, _ = take_commands(command, guard, newest, k)
        applied += taken
        rejected += refused
        fresh = taken > 0
        if guard.final:
            arm.step(guard.torque(k, arm.dq, arm.f_n())[0], dt, substeps)
            break
        msg = arm.sample(k, k * period_s, c.StateFlags.SAFE_MODE if was_safe else 0, applied_tick)
        state.send_copy(msg)
        state.update_connections()
        guard.published(k, msg.stamp_ns)
        newest = k
        published += 1
        tau, was_safe, applied_tick = guard.torque(k, arm.dq, msg.f_n)
        if guard.force_trip is not None and not trip_told:
            trip_told = True
            print(f"plant.py: {guard.describe_trip()}", file=sys.stderr, flush=True)
        safe_cycles += was_safe
        held += not (fresh or was_safe)
        arm.step(tau, dt, substeps)
        k += 1
    why, code = "run ended", 0
    if STOP["signal"]:
        why, code = f"signal {STOP['signal']}", 128 + STOP["signal"]
    print(f"plant.py: stopping: {why}")
    print(f"plant.py: {published} states published, {applied} commands applied, {held} cycles held, "
          f"{safe_cycles} cycles safe, {rejected} rejected, {late} late cycles", flush=True)
    return code


def main(argv=None):
    ap = argparse.ArgumentParser(prog="plant.py", description=__doc__.split("\n\n")[0])
    ap.add_argument("--scenario", required=True)
    ap.add_argument("--prefix", required=True)
    ap.add_argument("--clock", choices=["lockstep", "device"], default="lockstep")
    ap.add_argument("--mode", choices=["lockstep", "realtime", "triggered"],
                    help="as fnnpid run --plant passes it: lockstep = --clock lockstep, else device")
    ap.add_argument("--wait-subscribers", type=int, default=1)
    ap.add_argument("--causal", action="store_true",
                    help="device clock: apply the command read at the next tick (loop delay 2)")
    ap.add_argument("--stall-at", type=float, metavar="SECONDS",
                    help="with --causal: block the loop once, at this time ...")
    ap.add_argument("--stall-ms", type=float, metavar="MS", help="... for this long")
    args = ap.parse_args(argv)
    if args.mode is not None:
        args.clock = "lockstep" if args.mode == "lockstep" else "device"
    if causal_args_error(args):
        print(f"plant.py: error: {causal_args_error(args)}", file=sys.stderr)
        return 2
    try:
        c.validate_prefix(args.prefix)
        with open(args.scenario, "rb") as f:
            sc = tomllib.load(f)
    except (ValueError, OSError, tomllib.TOMLDecodeError) as e:
        print(f"plant.py: error: {e}", file=sys.stderr)
        return 2
    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    iox.set_log_level_from_env_or(iox.LogLevel.Error)

    timing = sc.get("timing", {})
    rt = sc.get("runtime", {})
    period_s = timing.get("period_s", 0.001)
    period = round(period_s * 1e9)
    ticks = round(timing.get("duration_s", 10.0) / period_s)
    substeps = max(1, timing.get("substeps", 10))
    buffer = c.logger_buffer_for(rt, args.clock == "lockstep")
    lockstep_timeout = rt.get("lockstep_timeout_ms", 5000) * 1_000_000
    startup_timeout = rt.get("startup_timeout_ms", 30000) * 1_000_000
    arm = Arm(sc)
    guard = CommandGuard.for_scenario(sc)
    applied = rejected = 0

    # Ports in handshake order: command subscriber first, then the state publisher.
    try:
        node = c.create_node("plant_py")
    except c.NamespaceError as e:
        print(f"plant.py: error: {e}", file=sys.stderr)
        return 1
    try:
        state_service = c.open_service(node, args.prefix, "state", buffer)
        command_service = c.open_service(node, args.prefix, "command", buffer)
    except c.ContractError as e:
        print(f"plant.py: error: {e}", file=sys.stderr)
        return 1
    command = command_service.subscriber_builder().buffer_size(c.LOOP_BUFFER).create()
    try:
        state = state_service.publisher_builder().create()
    except iox.PublisherCreateError as e:
        print(f"plant.py: error: a plant is already running under prefix `{args.prefix}` ({e})",
              file=sys.stderr)
        return 1

    deadline = c.now_ns() + startup_timeout
    while True:
        pubs, _ = c.peers(command_service)
        _, subs = c.peers(state_service)
        if pubs >= 1 and subs >= args.wait_subscribers:
            break
        if STOP["signal"]:
            print("plant.py: stopping: signal before start")
            return 128 + STOP["signal"]
        if c.now_ns() >= deadline and pubs >= 1:
            print(f"plant.py: error: the controller is on `{args.prefix}/command`, but "
                  f"`{args.prefix}/state` has {subs} of the {args.wait_subscribers} subscribers "
                  f"waited for: {waited_for(args.wait_subscribers)}; start the missing ones, "
                  "or wait for fewer",
                  file=sys.stderr)
            return 1
        if c.now_ns() >= deadline:
            g = node.config.global_cfg
            print(f"plant.py: error: no controller on `{args.prefix}/command` in the iceoryx2 "
                  f"root `{g.root_path.to_string()}`, shm prefix `{g.prefix.to_string()}`: every "
                  'process of a run must use the same (docs/CONTRACT.md, "The iceoryx2 namespace")',
                  file=sys.stderr)
            return 1
        time.sleep(0.001)
    print(f"plant.py: ready: prefix {args.prefix} clock {args.clock} period {period_s} s ticks {ticks}",
          flush=True)

    device = args.clock == "device"
    lead = c.connection_lead_ns(rt, period)
    latency = None  # the CPU-latency request, held until the loop ends
    if device:
        degraded, latency = realtime_settings(rt)
        for d in degraded:
            print(f"plant.py: degraded: {d}", file=sys.stderr)
    cycles = ticks + (guard.timeout if device else 0)
    if args.causal:
        stall = None if args.stall_at is None else Stall(args.stall_at, args.stall_ms, period_s)
        return run_causal(arm, guard, state, command, period, period_s, substeps, cycles, lead,
                          stall)
    start = c.now_ns() + period
    published = held = safe_cycles = late = 0
    was_safe = False
    applied_tick = None  # the command applied over the last period
    trip_told = False
    k = 0
    why = "run ended"
    code = 0
    while k < cycles:
        release = start + k * period
        if device:
            # Map or release the connections of peers that joined or left (a
            # logger restarting) before the cycle, not inside its send.
            if lead > 0 and c.sleep_until(release - lead):
                state.update_connections()
            c.sleep_until(release)
            woke = c.now_ns()
            if woke >= release + period:
                behind = (woke - release) // period
                late += behind
                k += behind
                release = start + k * period
                # the model still runs in simulated steps: catch up with the held torque
                for _ in range(behind):
                    tau, was_safe, applied_tick = guard.torque(k, arm.dq, arm.f_n())
                    arm.step(tau, period_s / substeps, substeps)
        if STOP["signal"]:
            break
        msg = arm.sample(k, k * period_s, c.StateFlags.SAFE_MODE if was_safe else 0, applied_tick)
        state.send_copy(msg)
        if device:
            # After the sample is out, as the Rust plant does.
            state.update_connections()
        guard.published(k, msg.stamp_ns)
        published += 1
        wait_until = c.now_ns() + lockstep_timeout if not device else release + (3 * period) // 4
        answered = False
        spin_start = c.now_ns()
        while True:
            taken, refused, answers = take_commands(command, guard, k, k)
            applied += taken
            rejected += refused
            answered |= answers
            if answered or guard.safe_stop or STOP["signal"]:
                break
            now = c.now_ns()
            if now >= wait_until:
                break
            if now - spin_start > 50_000:
                time.sleep(20e-6)
        if STOP["signal"]:
            break
        if not device and not answered and not guard.safe_stop:
            why = f"error: no valid command for tick {k} within {lockstep_timeout // 1_000_000} ms"
            code = 1
            break
        tau, safe, applied_tick = guard.torque(k, arm.dq, msg.f_n)
        if guard.force_trip is not None and not trip_told:
            trip_told = True
            print(f"plant.py: {guard.describe_trip()}", file=sys.stderr, flush=True)
        safe_cycles += safe
        held += (not answered) and not safe
        was_safe = safe
        arm.step(tau, period_s / substeps, substeps)
        if guard.final:
            break
        k += 1
    if STOP["signal"]:
        why = f"signal {STOP['signal']}"
        code = 128 + STOP["signal"]
    print(f"plant.py: stopping: {why}")
    print(
        f"plant.py: {published} states published, {applied} commands applied, {held} cycles held, "
        f"{safe_cycles} cycles safe, {rejected} rejected, {late} late cycles",
        flush=True,
    )
    if code == 1:
        print(f"plant.py: {why}", file=sys.stderr)
    return code


if __name__ == "__main__":
    sys.exit(main())
