# Per-tick controller telemetry; fnnpid contract v2
# (shared/src/msg.rs Telemetry, 200 bytes).
uint32 MISS=1
uint32 STALE=2
uint32 REJECTED=4
uint32 SAFE_STOP=8
uint32 SATURATED=16
uint32 HOLD=32
uint32 SAFE=64
uint32 FINAL=128
uint32 SKIPPED=256
uint32 DELAY_DECLARED=512
# Controller tick number.
uint64 tick
# Tick of the state used this tick.
uint64 state_tick
# Sample time of that state (s).
float64 t
# Nominal end-effector reference (m).
float64[2] x_ref
# Force-adjusted reference tracked (m).
float64[2] x_cmd
# Force set-point (N).
float64 f_ref
# Position-channel gains [kp, ki, kd].
float64[3] gains_position
# Force-channel gains [kp, ki, kd].
float64[3] gains_force
# Joint torques commanded this tick (N m).
float64[2] tau
# Release lateness (ns).
int64 lateness_ns
# Compute time of the control step (ns).
uint64 compute_ns
# Time since the previous release (ns).
uint64 cycle_ns
# Sample timestamp to command publish (ns).
uint64 state_age_ns
# Running total of deadline misses.
uint64 misses
# Running total of stale ticks.
uint64 stale
# Running total of rejected samples.
uint64 rejected
# Current run of consecutive misses.
uint32 consecutive_misses
# Bit flags (constants above).
uint32 flags
# The last loop delay measured (periods).
uint32 delay_measured
# The loop delay the law scheduled its gains on this tick (periods).
uint32 delay_used
