# Joint torque command answering one state; fnnpid contract v2
# (shared/src/msg.rs JointCommand, 48 bytes).
uint32 SAFE_STOP=1
uint32 SATURATED=2
uint32 SAFE=4
uint32 FINAL=8
# Tick of the state this command answers.
uint64 tick
# CLOCK_MONOTONIC when the command was published (ns).
uint64 stamp_ns
# Joint torques (N m).
float64[2] tau
# stamp_ns of the state this command answers (0 if none).
uint64 state_stamp_ns
# Bit flags (constants above).
uint32 flags
# Padding, always 0.
uint32 reserved
