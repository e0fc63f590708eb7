#!/usr/bin/env python3
"""Interleaved A/B: does an observer attached mid-run move the loop's figures?

Each round runs `fnnpid run` (realtime, scenarios/paper.toml shortened to
DURATION_S, no miss limit) once per variant, in order; an observer is started
ATTACH_S seconds into the run and stopped after it ends. The loop's lateness
p50/p99/max and its misses come from the run's summary.json; the medians over
the rounds close the output, and the JSON of every run goes to OUT/ab.json.

  python3 tools/scripts/observers_ab.py OUT ROUNDS DURATION_S ATTACH_S VARIANT...

VARIANT is one of
  none      nothing attached
  monitor   `fnnpid monitor --prefix P` in a detached 120x40 tmux session
  bridge    `fnnpid bridge --prefix P --listen tcp/127.0.0.1:PORT` and, in tmux,
            `fnnpid monitor --zenoh tcp/127.0.0.1:PORT --prefix P` (loopback only)
  both      monitor and bridge together
Binaries: $BIN or target/release of this checkout."""
import json, os, shutil, signal, socket, statistics, subprocess, sys, time

if len(sys.argv) < 6:
    print(__doc__)
    sys.exit(2)
out, rounds, dur, attach = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4])
variants = sys.argv[5:]
for v in variants:
    if v not in ("none", "monitor", "bridge", "both"):
        sys.exit(f"unknown variant `{v}` (allowed: none, monitor, bridge, both)")
ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
B = os.environ.get("BIN", os.path.join(ROOT, "target", "release"))
if any(v != "none" for v in variants) and shutil.which("tmux") is None:
    sys.exit("tmux is needed for the monitor variants (apt-get install tmux)")
os.makedirs(out, exist_ok=True)
base = open(os.path.join(ROOT, "scenarios", "paper.toml")).read()
lines = []
for line in base.splitlines():
    if line.startswith("duration_s ="):
        line = f"duration_s = {dur}"
    lines.append(line)
scenario = os.path.join(out, "scenario.toml")
open(scenario, "w").write("\n".join(lines) + "\n\n[runtime]\nmax_consecutive_misses = 0\n")


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def attach_observers(variant, prefix):
    """Starts the variant's observers; returns (processes, tmux sessions)."""
    procs, sessions = [], []
    if variant in ("monitor", "both"):
        name = f"obs-{prefix}-m"
        subprocess.run(["tmux", "new-session", "-d", "-s", name, "-x", "120", "-y", "40",
                        f"{B}/fnnpid monitor --prefix {prefix}"], check=True)
        sessions.append(name)
    if variant in ("bridge", "both"):
        port = free_port()
        ep = f"tcp/127.0.0.1:{port}"
        procs.append(subprocess.Popen([f"{B}/fnnpid", "bridge", "--prefix", prefix, "--listen", ep],
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        name = f"obs-{prefix}-z"
        subprocess.run(["tmux", "new-session", "-d", "-s", name, "-x", "120", "-y", "40",
                        f"{B}/fnnpid monitor --zenoh {ep} --prefix {prefix}"], check=True)
        sessions.append(name)
    return procs, sessions


def detach(procs, sessions):
    for s in sessions:
        subprocess.run(["tmux", "kill-session", "-t", s], stderr=subprocess.DEVNULL)
    for p in procs:
        p.send_signal(signal.SIGTERM)
        try:
            p.wait(timeout=5)
        except subprocess.TimeoutExpired:
            p.kill()
            p.wait()


results = {v: [] for v in variants}
for r in range(rounds):
    for v in variants:
        prefix = f"oab{os.getpid()}{v}{r}"
        d = os.path.join(out, f"{v}-{r}")
        shutil.rmtree(d, ignore_errors=True)
        run = subprocess.Popen([f"{B}/fnnpid", "run", "--scenario", scenario, "--mode", "realtime",
                                "--prefix", prefix, "--out", d, "--no-report"],
                               stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
        procs, sessions = [], []
        try:
            if v != "none":
                time.sleep(attach)
                procs, sessions = attach_observers(v, prefix)
            _, err = run.communicate(timeout=dur + 60)
        finally:
            detach(procs, sessions)
        if run.returncode != 0:
            sys.exit(f"{v} round {r}: fnnpid run exited {run.returncode}: {err[-2000:]}")
        s = json.load(open(os.path.join(d, "summary.json")))
        t = s["timing"]
        row = {"p50": t["lateness_ns"]["p50"], "p99": t["lateness_ns"]["p99"],
               "max": t["lateness_ns"]["max"], "misses": t["misses"],
               "logged": s["log"]["ticks_logged"], "ticks": s["ticks"]}
        results[v].append(row)
        print(f"round {r} {v:8s} p50 {row['p50']/1e3:7.1f} µs  p99 {row['p99']/1e3:7.1f} µs  "
              f"max {row['max']/1e3:8.1f} µs  misses {row['misses']:3d}  "
              f"logged {row['logged']}/{row['ticks']}", flush=True)
json.dump(results, open(os.path.join(out, "ab.json"), "w"), indent=1)
print("medians over", rounds, "rounds:")
for v, rows in results.items():
    med = {k: statistics.median(x[k] for x in rows) for k in ("p50", "p99", "max", "misses")}
    spread = (min(x["p99"] for x in rows) / 1e3, max(x["p99"] for x in rows) / 1e3)
    print(f"  {v:8s} p50 {med['p50']/1e3:7.1f} µs  p99 {med['p99']/1e3:7.1f} µs "
          f"(range {spread[0]:.1f}-{spread[1]:.1f})  max {med['max']/1e3:8.1f} µs  misses {med['misses']}")
