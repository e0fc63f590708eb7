#!/usr/bin/env python3
"""Reads /proc of the loop's processes the way `fnnpid bench` samples its
children, for an A/B of what that sampling costs the loop (tools/scripts/ab.py
`beside=`). Every EVERY_MS it reads `stat` and `status` of each process named
plant_sim, controller, logger or fnnpid, and `smaps_rollup` (a walk of the
process's page tables) every SMAPS_MS (0: at every sample), for SECONDS.

  python3 tools/scripts/proc_sampler.py SECONDS EVERY_MS SMAPS_MS
"""
import os, sys, time

if len(sys.argv) != 4:
    print(__doc__)
    sys.exit(2)
seconds, every, smaps_every = float(sys.argv[1]), float(sys.argv[2]) / 1e3, float(sys.argv[3]) / 1e3
names = {"plant_sim", "controller", "logger", "fnnpid"}
end = time.time() + seconds
last_smaps = 0.0
while time.time() < end:
    now = time.time()
    smaps = now - last_smaps >= smaps_every
    if smaps:
        last_smaps = now
    for p in os.listdir("/proc"):
        if not p.isdigit():
            continue
        try:
            if open(f"/proc/{p}/comm").read().strip() not in names:
                continue
            open(f"/proc/{p}/stat").read()
            open(f"/proc/{p}/status").read()
            if smaps:
                open(f"/proc/{p}/smaps_rollup").read()
        except OSError:
            pass
    time.sleep(every)
