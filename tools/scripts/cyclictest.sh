#!/bin/bash
# tools/scripts/cyclictest.sh SECONDS INTERVAL_US [cyclictest flags, e.g. --laptop]
# cyclictest on CPU 1 at SCHED_FIFO 80 (the controller's defaults in the bench);
# prints p50, p99, p99.9, max (µs), the share of wake-ups later than one interval
# (late_wakeup_share) and the bench's late-slot share (late_slot_share: the release
# slots those wake-ups covered, floor(L / interval) each, over the slots of the run;
# `fnnpid bench`'s cyclictest_late_share).
s=$1; i=$2; shift 2
out=$(cyclictest -q -m -p 80 -a 1 -t 1 -i $i -D $s -h 20000 "$@" 2>/dev/null)
echo "$out" | python3 -c "
import sys
h={}
for l in sys.stdin:
    if l.startswith('#') or not l.strip(): continue
    p=l.split()
    try: h[int(p[0])]=int(p[1])
    except: pass
n=sum(h.values()); 
def q(f):
    c=0
    for k in sorted(h):
        c+=h[k]
        if c>=f*n: return k
late=sum(v for k,v in h.items() if k>$i)
slots=sum(v*(k//$i) for k,v in h.items() if k>$i)
print('cyclictest', '$*', 'n',n,'p50',q(.5),'p99',q(.99),'p999',q(.999),'max',max([k for k in h if h[k]>0] or [0]),
      'late_wakeup_share %.2e'%(late/max(1,n)),'late_slot_share %.2e'%(slots/max(1,n+slots-late)))
"
