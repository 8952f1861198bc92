# Announced by the trial runner when a trial ends, for the learner.

# stamp: when the trial ended.
std_msgs/Header header
uint32 trial_index

uint8 OUTCOME_COMPLETE = 0
uint8 OUTCOME_ABORTED = 1
uint8 outcome
# Why it was aborted (watchdog, error bound, operator); empty when complete.
string abort_reason

# Path of the rosbag2 directory that holds the trial's recording.
string bag_path
# The memory that was played (its trial_index), or 0 when none was available.
uint32 memory_trial_index

string[] joint_names
builtin_interfaces/Duration duration
