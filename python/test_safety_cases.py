#!/usr/bin/env python3
"""Replays the command-guard cases of shared/cases/safety.toml through
python/command_guard.py (the Rust side: shared/tests/safety_cases.rs).

    python3 python/test_safety_cases.py [shared/cases/safety.toml]

Prints ``safety cases: N guard cases, M steps, all passed`` and exits 0, or
names the first case and step that differ and exits 1.
"""

import os
import struct
import sys
import tomllib

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import command_guard as cg  # noqa: E402

FLAGS = {"SAFE_STOP": 1 << 0, "SATURATED": 1 << 1, "SAFE": 1 << 2, "FINAL": 1 << 3}


def bits(x):
    return struct.pack("<d", x)


def main(argv):
    here = os.path.dirname(os.path.abspath(__file__))
    path = argv[1] if len(argv) > 1 else os.path.join(here, "..", "shared", "cases", "safety.toml")
    with open(path, "rb") as f:
        table = tomllib.load(f)
    steps = 0
    for case in table["guard"]:
        g = cg.CommandGuard(case["timeout"], case["torque_limit"], case["safe_damping"],
                            case.get("force_limit", 0.0))
        for i, s in enumerate(case["steps"]):
            at = f"case `{case['name']}`, step {i + 1}"
            op = s["op"]
            if op == "publish":
                g.published(s["tick"], s["stamp"])
            elif op == "offer":
                flags = 0
                for name in s.get("flags", []):
                    flags |= FLAGS[name]
                why, clamped = g.offer(s["tick"], tuple(s["tau"]), s.get("stamp", 0),
                                       s.get("state_stamp", 0), flags, s["newest"], s["now"],
                                       s["cycle"])
                got = "accepted" if why is None else why
                if got != s["expect"]:
                    print(f"{at}: {got}, table says {s['expect']}")
                    return 1
                if why is None and clamped != s["clamped"]:
                    print(f"{at}: {clamped} clamped, table says {s['clamped']}")
                    return 1
            elif op == "torque":
                tau, safe, tick = g.torque(s["cycle"], tuple(s["dq"]), s.get("f_n", 0.0))
                want = None if s["command_tick"] < 0 else s["command_tick"]
                if ([bits(x) for x in tau] != [bits(x) for x in s["tau"]] or safe != s["safe"]
                        or tick != want):
                    print(f"{at}: torque {tau} safe {safe} command {tick}, table says "
                          f"{s['tau']} safe {s['safe']} command {want}")
                    return 1
            elif op == "trip":
                want = (s["tick"], bits(s["f_n"]), case.get("force_limit", 0.0))
                got = g.force_trip and (g.force_trip[0], bits(g.force_trip[1]), g.force_trip[2])
                if got != want:
                    print(f"{at}: force trip {g.force_trip}, table says {want}")
                    return 1
            elif op == "no-trip":
                if g.force_trip is not None:
                    print(f"{at}: force trip {g.force_trip}, table says none")
                    return 1
            else:
                print(f"{at}: unknown op `{op}`")
                return 1
            steps += 1
    trip = cg.CommandGuard(20, 20.0, 2.0, 150.0)
    trip.torque(1234, (0.0, 0.0), 163.25)
    print(f"constants: FUTURE_TOLERANCE_NS={cg.FUTURE_TOLERANCE_NS} STAMP_RING={cg.STAMP_RING} "
          f"SAFE_STOP={cg.SAFE_STOP} FINAL={cg.FINAL} "
          f"DEVICE_FORCE_LIMIT_N={cg._num(cg.DEVICE_FORCE_LIMIT_N)}")
    print(f"trip: {trip.describe_trip()}")
    print(f"safety cases: {len(table['guard'])} guard cases, {steps} steps, all passed")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv))
