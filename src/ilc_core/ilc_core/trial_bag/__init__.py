"""Trial bags: one rosbag2 directory per trial, written and read with ``rosbags`` (no rclpy).

The controller (ilc_controller) writes one bag per trial; the learner reads it back into a
:class:`~ilc_core.trial.TrialData`. A user's own ``ros2 bag record`` of the same live
topics is read the same way: everything is found from the topics, by time stamp and joint name.

Bag layout (rosbag2 metadata version 9, MCAP by default or sqlite3; serialization cdr)

  topic (role)                          type                             per trial
      content
  /joint_states                         sensor_msgs/msg/JointState       N
      measured state, as received
  /effort_commands                      sensor_msgs/msg/JointState       N
      total command sent (name + effort, actuated joints)
  /ilc_controller/reference             sensor_msgs/msg/JointState       N
      q_d (position), qdot_d (velocity)
  /ilc_controller/feedback_effort       sensor_msgs/msg/JointState       N
      u', the feedback law's effort
  /ilc_controller/applied_feedforward   sensor_msgs/msg/JointState       N
      v_k as applied: in ``effort`` for effort injection, in ``position`` for a
      position-reference memory
  /ilc_controller/tracking_error        sensor_msgs/msg/JointState       N
      q_d - q (position), qdot_d - qdot
  /ilc_controller/memory_played         ilc_msgs/msg/FeedforwardMemory   1
      the memory played, trial index and provenance (zeros when none)

A runner that drives a joint_trajectory_controller (ilc_controller's trajectory_trials) knows no
effort: its ``feedback_effort`` and ``effort_commands`` carry empty efforts (the reader skips
them), and the trajectory it sent is one more topic, ``/<jtc>/joint_trajectory``
(trajectory_msgs/msg/JointTrajectory, logged at its header stamp: ``TrialRecording``'s
``extra_messages``, ``BagMessage``).

N is the number of reference samples (sample n at n * sample_period); every per-step message of
sample n carries the stamp of the joint state it answers (the robot's time, simulation time on
the simulator) in ``header.stamp``, and the bag's
log time is that stamp too (so ``ros2 bag play`` replays at the trial's rate). The per-step
messages of the controller are named by the trial's (tracked) joints; ``effort_commands`` by the
actuated joints, which pair with the tracked joints by position (``ilc.actuated_joint_names``);
``joint_states`` holds whatever the robot publishes (an elastic arm: links and motors). As in
ilc_core.simulation, sample n holds the state at n T and what the controller computed
from it; the TrialData's ``command`` is the total effort (effort injection) or the reference
actually played, y_d + mu (position-reference injection). QoS offered: each topic's live
profile from ilc_formats.topics -- reliable, volatile, keep last 10 for joint_states and
effort_commands, keep last 100 for the controller's per-step signals; reliable, keep last 1,
transient local for memory_played (whose header stamp is the controller's ROS clock when it
published the memory, its log time the first sample's stamp). ros_distro (metadata.yaml, the
sqlite3 schema table, the MCAP rosbag2 record) is ``jazzy``, as rosbag2 writes it.

custom_data (all strings; JSON for lists): ilc.schema, ilc.trial_index, ilc.outcome
(complete | aborted), ilc.abort_reason, ilc.joint_names, ilc.actuated_joint_names,
ilc.sample_period (s), ilc.n_samples (planned), ilc.n_recorded, ilc.injection (effort |
position_reference), ilc.memory_status (played | none | refused), ilc.memory_trial_index,
ilc.memory_reason, ilc.time_source (simulation), and from the controller ilc.controller,
ilc.reference, ilc.node, ilc.learner_fallback (what was done when the learner did not answer:
none | hold | zero | wait); last, ilc.digest, the seal: the sha256 of every data file and of the
metadata (``integrity``), which the reader checks before anything else (a rosbag2-written MCAP
without it: its CRCs; a bag with neither is read with an "unverified bag" note, or refused under
``require_digest``). An aborted trial's bag is also named ``..._aborted``; the reader refuses
it unless asked (``allow_aborted``). ``compression="zstd"`` compresses the data file as rosbag2's
file compression does (``<name>.mcap.zstd``).

Our bags in bulk: the per-sample messages are laid out with numpy (``mcap_bulk_writer``: rosbags'
Writer with an MCAP storage that takes a trial's rows at once; the file is byte for byte what
rosbags writes message by message), and a sealed, uncompressed MCAP bag of ours is read with
numpy after its seal is checked (``mcap_bulk``: the records found from the message indexes,
every byte of every chunk accounted for); anything else (another writer's bag, sqlite3, a
compressed file or chunk) is read through rosbags.

Reading a user's recording: the topics are found by their last name component (``reference``,
``joint_states``, ...; several trials in one recording are told apart by the reference stamps
restarting and by ``memory_played``, and a message belongs to the trial whose reference message
of the same stamp was logged closest to it); the sample period comes from the stamps, the
injection from which field of ``applied_feedforward`` is filled, the trial index and completeness
from ``memory_played`` and, when recorded, ``trial_finished`` (ilc_msgs/msg/TrialFinished).
Record with wall-clock log times (``ros2 bag record``'s default), not --use-sim-time: the
simulation clock restarts at every reset.

A position-controlled arm under ros2_control's joint_trajectory_controller is learned from its
own ``ros2 bag record /joint_states /<jtc>/controller_state`` (``controller_state``: read from the
bag's own message definitions, against the trajectory the arm was asked to play).
"""

from ilc_core.trial_bag.controller_state import (CONTROLLER_STATE, PlayedTrajectory,
                                                 controller_state_topic, read_controller_state)
from ilc_core.trial_bag.reader import (TrialRecord, read_trial_bag, read_trial_bags,
                                       reference_from_bag, trial_index_of)
from ilc_core.trial_bag.schema import (FEEDFORWARD_MEMORY, JOINT_STATE, JOINT_TRAJECTORY,
                                       LATCHED_QOS, OUTCOME_ABORTED, OUTCOME_COMPLETE, ROS_DISTRO,
                                       SCHEMA, SIGNAL_QOS, STORAGES, STREAM_QOS, TOPIC_QOS, TOPICS,
                                       TRIAL_FINISHED, TrialBagError, bag_name, typestore)
from ilc_core.trial_bag.integrity import BagIntegrity, Integrity, seal_bag, verify_bag
from ilc_core.trial_bag.writer import (COMPRESSIONS, BagMessage, TrialRecording, custom_data,
                                       memory_message, set_ros_distro, write_trial_bag)

__all__ = ["BagIntegrity", "BagMessage", "COMPRESSIONS", "CONTROLLER_STATE", "PlayedTrajectory",
           "controller_state_topic", "read_controller_state",
           "Integrity", "seal_bag", "verify_bag",
           "FEEDFORWARD_MEMORY", "JOINT_STATE", "JOINT_TRAJECTORY", "LATCHED_QOS",
           "OUTCOME_ABORTED", "OUTCOME_COMPLETE", "ROS_DISTRO", "SCHEMA", "SIGNAL_QOS", "STORAGES",
           "STREAM_QOS", "TOPIC_QOS", "TOPICS", "TRIAL_FINISHED", "TrialBagError", "TrialRecord",
           "TrialRecording", "bag_name", "custom_data", "memory_message", "read_trial_bag",
           "read_trial_bags", "reference_from_bag", "set_ros_distro", "trial_index_of",
           "typestore", "write_trial_bag"]
