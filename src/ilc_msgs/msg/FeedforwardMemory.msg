# A learned feedforward for one trial: one series per joint, sampled at a fixed
# period from the start of the trial (sample n at n * sample_period).

# stamp: when the memory was computed.
std_msgs/Header header

# The trial this memory is to be played on (1-based).
uint32 trial_index

# Where the controller adds it.
uint8 INJECTION_EFFORT = 0
uint8 INJECTION_POSITION_REFERENCE = 1
uint8 injection

builtin_interfaces/Duration sample_period
string[] joint_names

# Values in joint-major order: layout.dim[0] is "joint" (size = number of
# joints), layout.dim[1] is "sample" (size = samples per joint), so joint j,
# sample n is data[j * n_samples + n].
# Units: N m (or N) for effort, rad (or m) for a position reference.
std_msgs/Float64MultiArray values

MemoryProvenance provenance
