# What the learner made of one trial.

std_msgs/Header header
uint32 trial_index
string bag_path

# Tracking error of the trial, per joint in joint_names order (reference - measured).
string[] joint_names
float64[] rms_error
float64[] max_abs_error

uint8 ACTION_UPDATED = 0
uint8 ACTION_HELD = 1
uint8 ACTION_REJECTED = 2
uint8 ACTION_ROLLED_BACK = 3
# UPDATED: a new memory was learned; HELD: the previous memory is kept (e.g.
# the certificate said may diverge); REJECTED: the trial was unusable (aborted,
# corrupt, mismatched); ROLLED_BACK: the error grew and an earlier memory was restored.
uint8 action
string action_reason
# What else the learner noticed, one sentence each: e.g. "unverified bag: ..." for a bag without
# a digest or CRC (learned from all the same unless trial.require_digest), an identification trial.
string[] notes

# Trial index of the memory the learner will serve next.
uint32 next_memory_trial_index

ConvergenceCertificate certificate
