# Where a learned memory came from, so that any feedforward can be traced back
# to the trials and the settings that produced it.

# Update law, e.g. "deluca_paesano_ulivi", "kavli", "oh_bien_suh".
string law
# The trial whose recording produced this memory (0 for an initial memory).
uint32 source_trial_index
# Trial bags (rosbag2 directories) the memory was learned from.
string[] source_bags
# Node or tool that computed it, and when.
string learner
builtin_interfaces/Time learned_at
# Digest of the learner parameters in effect, to tell runs apart.
string parameters_digest
# Anything else worth keeping (filter settings, guard decisions).
diagnostic_msgs/KeyValue[] details
