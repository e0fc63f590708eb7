# Plant (or hardware) state at the start of one tick; fnnpid contract v2
# (shared/src/msg.rs PlantState, 128 bytes). SI units, world frame.
uint32 FORCE_CLIPPED=1
uint32 SAFE_MODE=2
uint32 APPLIED_REPORTED=4
# Tick number (0 at t = 0), +1 per control period.
uint64 tick
# CLOCK_MONOTONIC when the sample was taken (ns).
uint64 stamp_ns
# Sample time in the plant's time base (s).
float64 t
# Joint angles (rad): theta1 from +x, theta2 relative to link 1.
float64[2] q
# Joint velocities (rad/s).
float64[2] dq
# End-effector position (m).
float64[2] ee
# End-effector velocity (m/s).
float64[2] ee_vel
# Measured contact force on the end-effector (N).
float64[2] force
# Measured normal contact force (N).
float64 f_n
# True penetration (m); 0 where unknown.
float64 penetration
# Bit flags (constants above).
uint32 flags
# Periods from the command applied over the period that produced this state
# to this state; meaningful only with APPLIED_REPORTED.
uint32 applied_age
