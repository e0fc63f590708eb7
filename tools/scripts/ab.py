#!/usr/bin/env python3
"""Interleaved A/B of loop runs started by hand (logger, plant_sim, controller, as in
the README's "Run each process alone"), so that each process can be wrapped
(taskset, chrt, nice) and [runtime] keys of scenarios/paper.toml edited. Each
repetition runs every variant once, in order; the medians close the output.

  python3 tools/scripts/ab.py OUT REPS DURATION_S PERIOD_S MODE VARIANT...

VARIANT = name|rt=key:val;key:val|logger=WRAP|logargs=ARGS|plant=WRAP|ctrl=WRAP|bin=DIR|nolog|beside=CMD
  rt      [runtime] keys (values in TOML: 0, 25000, "off")
  WRAP    a command prefix, e.g. 'taskset -c 0' or 'chrt -i 0'
  bin     another build's target/release (an A/B of two builds)
  logargs arguments added to the logger's command line, e.g. '--no-mcap'
  nolog   no logger (the plant waits for one subscriber)
  beside  a command started before the plant and killed when the controller
          ends, e.g. 'python3 tools/scripts/proc_sampler.py 30 20 0' (the
          bench's /proc sampling) or 'chrt -i 0 taskset -c 1 sh -c "while :; do :; done"'
          (split on spaces, so quote nothing but that last argument's shell text);
          {prefix} is replaced by the run's prefix, e.g.
          'target/release/fnnpid bridge --prefix {prefix} --ros2'
Each row also gives the logger's CPU time (logger_cpu_s, user + system).
Binaries: $BIN or target/release of this checkout. Runs with
runtime.max_consecutive_misses = 0 (count misses, never stop)."""
import json, os, subprocess, sys, re, statistics, time, signal, threading
if len(sys.argv) < 7:
    print(__doc__)
    sys.exit(2)
out, reps, dur, period, mode = sys.argv[1], int(sys.argv[2]), float(sys.argv[3]), float(sys.argv[4]), sys.argv[5]
ROOT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..")
B = os.environ.get("BIN", os.path.join(ROOT, "target", "release"))
variants = []
for v in sys.argv[6:]:
    parts = v.split("|")
    d = {"name": parts[0], "rt": {}, "logger": [], "logargs": [], "plant": [], "ctrl": [], "nolog": False, "bin": B, "beside": None}
    for p in parts[1:]:
        k, _, val = p.partition("=")
        if k == "rt":
            for kv in filter(None, val.split(";")):
                a, _, b = kv.partition(":"); d["rt"][a] = b
        elif k == "bin":
            d["bin"] = val
        elif k == "nolog":
            d["nolog"] = True
        elif k == "beside":
            import shlex
            d["beside"] = shlex.split(val)
        else:
            d[k] = val.split()
    variants.append(d)
base = open(os.path.join(ROOT, "scenarios", "paper.toml")).read()
rows = {v["name"]: [] for v in variants}
def wait_line(proc, needle, timeout=30):
    t0 = time.time()
    while time.time() - t0 < timeout:
        line = proc.stdout.readline()
        if not line: return False
        if needle in line: return True
    return False
# The scenario is edited as text here, not through bench::variant::Variant::apply
# (which parses, overrides and re-validates a scenario): Variant is a library type
# of `fnnpid bench` with no command line of its own, and giving it one would add a
# subcommand to `fnnpid` for a script whose point is to start and wrap each process
# by hand, which the bench does not. The edits are the three [timing] keys
# (paper.toml holds each once) and a [runtime] table appended (paper.toml has
# none); every process validates the scenario it loads, so a wrong edit fails the
# first run loudly ("FAILED" below) rather than measuring something else.
for r in range(reps):
    for v in variants:
        name = v["name"]
        text = re.sub(r"^duration_s = .*$", f"duration_s = {dur}", base, flags=re.M)
        text = re.sub(r"^period_s = .*$", f"period_s = {period}", text, flags=re.M)
        if period < 1e-3:
            text = re.sub(r"^substeps = .*$", "substeps = 4", text, flags=re.M)
        rt = "\n".join(f"{k} = {x}" for k, x in v["rt"].items())
        text += f"\n[runtime]\nmax_consecutive_misses = 0\n{rt}\n"
        d = f"{out}/{name}-{r}"
        subprocess.run(["rm", "-rf", d]); os.makedirs(d)
        open(f"{d}/s.toml", "w").write(text)
        prefix = f"ab{os.getpid()}{name.replace('-','')}{r}"
        common = ["--scenario", f"{d}/s.toml", "--prefix", prefix, "--mode", mode]
        procs = []
        if not v["nolog"]:
            os.makedirs(f"{d}/run", exist_ok=True)
            lg = subprocess.Popen(v["logger"] + [f"{v['bin']}/logger"] + common + ["--out", f"{d}/run"] + v["logargs"],
                                  stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
            if not wait_line(lg, "logger: ready"):
                print("logger not ready"); lg.kill(); continue
            procs.append(lg)
        beside = None
        if v["beside"]:
            beside = subprocess.Popen([a.replace("{prefix}", prefix) for a in v["beside"]], cwd=ROOT, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, start_new_session=True)
        nsub = "1" if v["nolog"] else "2"
        pl = subprocess.Popen(v["plant"] + [f"{v['bin']}/plant_sim"] + common + ["--wait-subscribers", nsub],
                              stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        ct = subprocess.run(v["ctrl"] + [f"{v['bin']}/controller"] + common + ["--out", f"{d}/run"],
                            capture_output=True, text=True)
        pl.wait(timeout=60)
        if beside:
            os.killpg(beside.pid, signal.SIGKILL); beside.wait()
        logger_cpu = None
        for p in procs:
            # The logger's own CPU time (user + system), from its rusage.
            fired = threading.Event()
            def kill(p=p):
                fired.set(); p.kill()
            watchdog = threading.Timer(30, kill); watchdog.start()
            try:
                p.stdout.read()
                _, _, ru = os.wait4(p.pid, 0)
                logger_cpu = round(ru.ru_utime + ru.ru_stime, 3)
            except Exception: p.kill()
            watchdog.cancel()
            if fired.is_set():
                logger_cpu = None  # killed: its CPU time is not a run's
        try:
            t = json.load(open(f"{d}/run/timing.json"))
        except Exception as e:
            print(name, r, "FAILED", ct.returncode, ct.stderr[-400:]); continue
        tt = t["timing"]; ph = tt.get("phases", {})
        row = dict(misses=tt["misses"], ticks=tt["ticks"], tps=round(tt["ticks_per_s"]),
                   p50=tt["lateness_ns"]["p50"], p99=tt["lateness_ns"]["p99"],
                   p999=tt["lateness_ns"]["p999"], mx=tt["lateness_ns"]["max"],
                   cyc50=tt["cycle_ns"]["p50"],
                   send99=ph.get("send", {}).get("p99"), drain99=ph.get("drain", {}).get("p99"),
                   conn99=ph.get("connect", {}).get("p99"), comp99=tt["compute_ns"]["p99"],
                   logger_cpu_s=logger_cpu)
        rows[name].append(row)
        print(name, r, row, flush=True)
print("== medians")
for name, rs in rows.items():
    if not rs: continue
    med = {k: statistics.median([x[k] for x in rs if x[k] is not None] or [0]) for k in rs[0]}
    print(name, "runs", len(rs), med, "miss_ratio %.2e" % (med["misses"]/max(1,med["ticks"])))
