#!/usr/bin/env python3
"""The deadline misses of a run, grouped into the stalls that caused them:
reads the controller's telemetry.csv (columns `tick`, `misses`,
`lateness_ns`) and prints each group of misses no more than GAP ticks apart,
with its first tick, its miss count and the lateness of its first ticks.

  python3 tools/scripts/miss_clusters.py RUN/telemetry.csv [GAP]
"""
import csv, signal, sys

signal.signal(signal.SIGPIPE, signal.SIG_DFL)  # `| head` ends it quietly

if len(sys.argv) not in (2, 3):
    print(__doc__)
    sys.exit(2)
gap = int(sys.argv[2]) if len(sys.argv) == 3 else 3
events, prev = [], 0
for row in csv.DictReader(open(sys.argv[1])):
    m = int(row["misses"])
    if m > prev:
        events.append((int(row["tick"]), m - prev, int(row["lateness_ns"]) // 1000))
    prev = m
groups = []
for e in events:
    if groups and e[0] - groups[-1][-1][0] <= gap:
        groups[-1].append(e)
    else:
        groups.append([e])
print(f"{sum(e[1] for e in events)} misses in {len(groups)} group(s)")
for g in groups:
    late = ", ".join(str(e[2]) for e in g[:6])
    print(f"tick {g[0][0]}: {sum(e[1] for e in g)} miss(es), lateness µs {late}")
