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

# The noise floor the learner measures (ilc_core.noise_floor): per joint in joint_names order, in
# the error's unit. Every array is empty (and floor_trials 0) while there is no estimate yet: the
# first trials after a start, a rollback or a retuned law settle first.
# floor_rms: the RMS error a trial keeps with the memory in force,
# sqrt(repeating_rms^2 + nonrepeating_rms^2).
float64[] floor_rms
# nonrepeating_rms: one trial's part that does not repeat (sensor noise, quantisation, a
# disturbance or start pose that differs in every trial), from consecutive trials' differences;
# nonrepeating_rms_low/high: its 90 % interval from the trial count and the noise's bandwidth.
float64[] nonrepeating_rms
float64[] nonrepeating_rms_low
float64[] nonrepeating_rms_high
# repeating_rms: the part that repeats (the trials' mean less the noise a mean keeps), which
# learning can still remove.
float64[] repeating_rms
# at_floor: this trial is at the floor: its RMS error within the floor's band (not above it by
# more than a trial's own spread and the estimate's, one-sided 95 %, nor below by 99.5 %) and its
# error no longer falling (the newest two trial-to-trial differences do not point the same way).
bool[] at_floor
# floor_trials: the trials the estimate rests on.
uint32 floor_trials
# floor_error_norm_spread: the standard deviation of one trial's error norm (RMS over joints and
# samples) that the non-repeating part causes: the unit of guard.growth_spreads. 0 without an
# estimate.
float64 floor_error_norm_spread

ConvergenceCertificate certificate
