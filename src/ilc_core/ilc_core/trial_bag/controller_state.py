"""A user's ros2_control recording: ``ros2 bag record /joint_states /<jtc>/controller_state`` while
a position-controlled arm under joint_trajectory_controller (JTC) plays the trial's trajectory,
the scenario's reference plus the memory the learner served, q_d + mu_k.

The message, control_msgs/msg/JointTrajectoryControllerState, is read from the definition the
bag itself carries (an MCAP file's schema, a rosbag2 sqlite3 bag's message_definitions table):
no control_msgs package is needed. Its layout, as control_msgs publishes it (github
ros-controls/control_msgs, control_msgs/msg/JointTrajectoryControllerState.msg, read at the
``jazzy`` branch, 5.8.0, and the tags 5.4.1 and 6.8.0): header; joint_names; reference,
feedback, error, output (each a trajectory_msgs/JointTrajectoryPoint); multi_dof_joint_names and
multi_dof_reference/feedback/error/output (MultiDOFJointTrajectoryPoint); speed_scaling_factor
(float64, added in 5.3.0, so a Jazzy bag of control_msgs 5.0-5.2 lacks it). Humble's control_msgs
4.x (branch ``humble``) has the deprecated desired and actual (and multi_dof_desired/actual)
besides, and no speed_scaling_factor; a message whose reference is empty is read from
desired/actual. JTC (ros2_controllers, branch jazzy, joint_trajectory_controller 4.42,
``publish_state``) publishes it on every controller update, with a realtime publisher that skips
an update when busy (no state_publish_rate any more): header.stamp is the update time; reference
is the trajectory sampled at the trajectory time traj_time, with reference.time_from_start =
traj_time - the trajectory's start; feedback is the state interfaces read in the same update
(velocities only when the controller has a velocity state interface). Humble's JTC (2.x) fills
reference and feedback too, at state_publish_rate (50 Hz by default): the resampling below.

The mapping onto the scenario's trial (sample n at n T, T the scenario's sample period):

- time: reference.time_from_start, the trajectory's own clock, not header.stamp. Sample n is the
  trajectory time n T whatever the controller's update rate and phase, the time the controller
  received the trajectory, or a speed scaling (traj_time advances by period * scaling). Where it
  goes back a new trajectory starts (a move to the start, another trial): each is a candidate, and
  the trial is the one whose reference matches (below). Messages whose time does not advance
  (published while no trajectory is active) are dropped. The messages are resampled linearly onto
  the grid; the ends are extrapolated by at most one message interval (JTC's first update after
  the trajectory arrives lies up to one update period after its start); a gap wider than
  max(3 message intervals, 2 T) is refused.
- tracked position q: feedback.positions, not /joint_states. The feedback is the measurement of
  the same update whose reference it is published with, on the same clock, so q and q_d + mu_k
  need no pairing across topics; joint_states comes from joint_state_broadcaster at its own rate
  and phase and is not read.
- velocity: feedback.velocities when every message of the trial has them, else derived from q
  (central differences) and a note says so.
- the reference the arm was asked to track, reference.positions, is q_d + mu_k: q_d the
  scenario's reference, mu_k the memory the learner served for trial k (:class:`PlayedTrajectory`,
  from the store). reference - mu_k must match q_d on every sample within a tolerance (1e-6 in
  the joint unit plus the linear resampling's error bound, max(h, T)^2 / 4 times the largest
  second derivative of q_d + mu_k, h the longest message interval), else the bag is refused
  naming the largest mismatch (joint, sample). The TrialData then holds q_d itself as its
  reference, mu_k as its feedforward (injection position_reference), and the recorded
  reference as its command, so the learner's error is e = q_d - q.
- joints: controller_state.joint_names, in any order, mapped by name onto the scenario's; a
  missing joint is refused naming it, extra joints (a gripper) are ignored.
"""

from __future__ import annotations

import dataclasses
import pathlib
from typing import List, Mapping, Optional, Sequence, Tuple

import numpy as np
from rosbags.interfaces import MessageDefinitionFormat
from rosbags.rosbag2 import Reader
from rosbags.typesys import Stores, get_types_from_idl, get_types_from_msg, get_typestore

from ilc_core.trial import INJECTION_POSITION_REFERENCE, Memory, TrialData
from ilc_core.trial_bag.schema import JOINT_STATE, TrialBagError

CONTROLLER_STATE = "control_msgs/msg/JointTrajectoryControllerState"
REFERENCE_FLOOR = 1e-6  # in the joint unit: what reference - mu_k may differ from q_d besides


@dataclasses.dataclass(frozen=True)
class PlayedTrajectory:
    """What trial ``trial_index`` asked the arm to play: the scenario's reference q_d (n, joints)
    on its grid, plus ``memory`` mu_k (any joint order), the memory served for the trial."""

    joint_names: Tuple[str, ...]
    sample_period: float
    reference: np.ndarray
    memory: Memory
    trial_index: int
    reference_velocity: Optional[np.ndarray] = None

    def memory_values(self) -> np.ndarray:
        """mu_k in the order of ``joint_names``."""
        missing = [name for name in self.joint_names if name not in self.memory.joint_names]
        if missing or self.memory.n_samples != self.reference.shape[0]:
            raise TrialBagError(f"the memory served for trial {self.trial_index} does not fit "
                                f"the scenario (joints {list(self.memory.joint_names)}, "
                                f"{self.memory.n_samples} samples)")
        return self.memory.values[:, [self.memory.joint_names.index(n) for n in self.joint_names]]


@dataclasses.dataclass(frozen=True)
class ControllerStateTrial:
    """A trial read from a controller_state recording, and how (``notes``)."""

    trial: TrialData
    topic: str
    notes: List[str]


def controller_state_topic(bag, information: Mapping,
                           topic: Optional[str] = None) -> Optional[str]:
    """The controller_state topic to read when the bag is a ros2_control recording, else None (a
    bag of our topics: it has a JointState ``.../reference``). ``topic`` names it when several."""
    # damaged metadata lists what it can; the bag's reader says what is wrong with the rest
    entries = (information.get("topics_with_message_count")
               if isinstance(information, dict) else None)
    listed = {str(meta["name"]): str(meta["type"])
              for meta in (entry.get("topic_metadata") for entry in entries or []
                           if isinstance(entry, dict))
              if isinstance(meta, dict) and "name" in meta and "type" in meta}
    if topic is not None:
        if listed.get(topic) != CONTROLLER_STATE:
            raise TrialBagError(f"{bag}: no {CONTROLLER_STATE} topic {topic!r} (the bag has "
                                f"{sorted(listed.items())})")
        return topic
    ours = [name for name, kind in listed.items()
            if kind == JOINT_STATE and name.rstrip("/").rsplit("/", 1)[-1] == "reference"]
    found = sorted(name for name, kind in listed.items() if kind == CONTROLLER_STATE)
    if ours or not found:
        return None
    if len(found) > 1:
        raise TrialBagError(f"{bag}: several {CONTROLLER_STATE} topics {found}: name the one "
                            "of the arm that played the trial (ilc learn --controller-state "
                            "TOPIC)")
    return found[0]


def _typestore_of(bag, connection):
    """A type store of the bag's own definition of the connection's type and its dependencies."""
    definition = connection.msgdef
    if definition.format == MessageDefinitionFormat.NONE or not definition.data:
        raise TrialBagError(f"{bag}: the bag carries no message definition of "
                            f"{connection.msgtype} for {connection.topic} (recorded by a rosbag2 "
                            "that writes none, e.g. Humble's sqlite3): record it with Jazzy's "
                            "rosbag2, whose MCAP and sqlite3 bags carry them")
    try:
        if definition.format == MessageDefinitionFormat.MSG:
            types = get_types_from_msg(definition.data, connection.msgtype)
        else:
            separator = "=" * 80 + "\n"
            types = {}
            for part in definition.data.split(separator)[1:] or [definition.data]:
                types.update(get_types_from_idl(part.split("\n", 1)[1]
                                                if part.startswith("IDL: ") else part))
        store = get_typestore(Stores.EMPTY)
        store.register(types)
    except Exception as error:  # rosbags' parsers raise several kinds for a bad definition
        raise TrialBagError(f"{bag}: the bag's definition of {connection.msgtype} cannot be "
                            f"parsed ({type(error).__name__}: {error})") from error
    return store


@dataclasses.dataclass
class _States:
    """The messages of one topic, in the order logged: trajectory time, reference, feedback."""

    time: np.ndarray          # (m,) s, reference.time_from_start
    stamp: np.ndarray         # (m,) s, header.stamp
    reference: np.ndarray     # (m, joints)
    feedback: np.ndarray      # (m, joints)
    velocity: np.ndarray      # (m, joints), NaN where a message has no feedback velocities
    has_velocity: np.ndarray  # (m,) the message has feedback velocities
    legacy: bool              # read from Humble's desired/actual


def _point_positions(point, names, columns, what, stamp, bag):
    values = np.asarray(point.positions, dtype=float)
    if values.size != len(names):
        raise TrialBagError(f"{bag}: controller_state at stamp {stamp:.6f} s has {values.size} "
                            f"{what} positions for {len(names)} joints")
    return values[columns]


def _read_states(bag, reader, connection, joints: Sequence[str]) -> _States:
    store = _typestore_of(bag, connection)
    rows = {key: [] for key in ("time", "stamp", "reference", "feedback", "velocity",
                                "has_velocity")}
    columns_of = {}
    legacy = False
    for _, _, raw in reader.messages(connections=[connection]):
        message = store.deserialize_cdr(raw, connection.msgtype)
        stamp = message.header.stamp.sec + message.header.stamp.nanosec * 1e-9
        names = tuple(message.joint_names)
        if names not in columns_of:
            missing = [joint for joint in joints if joint not in names]
            if missing:
                raise TrialBagError(f"{bag}: controller_state on {connection.topic} has no "
                                    f"joint(s) {missing} (it names {list(names)})")
            columns_of[names] = [names.index(joint) for joint in joints]
        columns = columns_of[names]
        reference, feedback = message.reference, message.feedback
        if not len(reference.positions) and len(getattr(message, "desired", reference).positions):
            reference, feedback, legacy = message.desired, message.actual, True
        rows["time"].append(reference.time_from_start.sec
                            + reference.time_from_start.nanosec * 1e-9)
        rows["stamp"].append(stamp)
        rows["reference"].append(_point_positions(reference, names, columns, "reference", stamp,
                                                  bag))
        rows["feedback"].append(_point_positions(feedback, names, columns, "feedback", stamp,
                                                 bag))
        velocity = np.asarray(feedback.velocities, dtype=float)
        rows["has_velocity"].append(velocity.size == len(names))
        rows["velocity"].append(velocity[columns] if velocity.size == len(names)
                                else np.full(len(joints), np.nan))
    if not rows["time"]:
        raise TrialBagError(f"{bag}: {connection.topic} has no messages")
    states = _States(np.array(rows["time"]), np.array(rows["stamp"]),
                     np.array(rows["reference"]), np.array(rows["feedback"]),
                     np.array(rows["velocity"]), np.array(rows["has_velocity"]), legacy)
    for what in ("reference", "feedback", "velocity"):
        values = getattr(states, what)[states.has_velocity if what == "velocity" else slice(None)]
        if not np.all(np.isfinite(values)):
            message, joint = np.argwhere(~np.isfinite(values))[0]
            message = (np.flatnonzero(states.has_velocity)[message] if what == "velocity"
                       else message)
            raise TrialBagError(f"{bag}: controller_state {what} of joint {joints[joint]} is "
                                f"{getattr(states, what)[message, joint]} at stamp "
                                f"{states.stamp[message]:.6f} s (message {message})")
    return states


def _trajectories(time: np.ndarray) -> List[np.ndarray]:
    """Message indices of each trajectory: time goes back where one starts; runs of messages of
    one time (no trajectory active) are dropped."""
    held = np.zeros(time.size, dtype=bool)
    same = np.flatnonzero(np.diff(time) == 0.0)
    held[same], held[same + 1] = True, True
    kept = np.flatnonzero(~held)
    if kept.size == 0:
        return []
    starts = np.flatnonzero(np.diff(time[kept]) < 0.0) + 1
    return [part for part in np.split(kept, starts) if part.size >= 2]


@dataclasses.dataclass
class _Candidate:
    indices: np.ndarray
    reference: np.ndarray     # on the grid
    feedback: np.ndarray
    velocity: Optional[np.ndarray]
    interval: float           # median message interval, s
    longest: float            # longest message interval over the trial, s
    excess: float             # max |reference - mu - q_d| / tolerance
    worst: Tuple[int, int]    # (sample, joint) of it
    tolerance: np.ndarray     # per joint


def _resampled(grid, time, values):
    """Linear interpolation of (m, joints) ``values`` at ``grid``, extrapolated at the ends."""
    slope_start = (values[1] - values[0]) / (time[1] - time[0])
    slope_end = (values[-1] - values[-2]) / (time[-1] - time[-2])
    out = np.column_stack([np.interp(grid, time, values[:, j]) for j in range(values.shape[1])])
    before, after = grid < time[0], grid > time[-1]
    out[before] = values[0] + np.outer(grid[before] - time[0], slope_start)
    out[after] = values[-1] + np.outer(grid[after] - time[-1], slope_end)
    return out


def _candidate(states: _States, indices, played: PlayedTrajectory, commanded) -> _Candidate:
    time = states.time[indices]
    period = played.sample_period
    grid = np.arange(played.reference.shape[0]) * period
    intervals = np.diff(time)
    interval = float(np.median(intervals))
    inside = (time[1:] > grid[0]) & (time[:-1] < grid[-1])
    longest = float(intervals[inside].max()) if inside.any() else np.inf
    velocity = (_resampled(grid, time, states.velocity[indices])
                if states.has_velocity[indices].all() else None)
    candidate = _Candidate(indices, _resampled(grid, time, states.reference[indices]),
                           _resampled(grid, time, states.feedback[indices]), velocity,
                           interval, longest, np.inf, (0, 0), np.zeros(grid.size))
    curvature = (np.max(np.abs(np.diff(commanded, 2, axis=0)), axis=0) / period ** 2
                 if commanded.shape[0] > 2 else np.zeros(commanded.shape[1]))
    candidate.tolerance = REFERENCE_FLOOR + max(longest, period) ** 2 / 4.0 * curvature
    ratio = np.abs(candidate.reference - commanded) / candidate.tolerance
    worst = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
    candidate.excess, candidate.worst = float(ratio[worst]), (int(worst[0]), int(worst[1]))
    return candidate


def _covers(bag, topic, states: _States, indices, played: PlayedTrajectory) -> str:
    """Why trajectory ``indices`` cannot be the trial ("" when it can)."""
    time = states.time[indices]
    period = played.sample_period
    end = (played.reference.shape[0] - 1) * period
    interval = float(np.median(np.diff(time)))
    if time[0] > interval + 1e-9 or time[-1] < end - interval - 1e-9:
        return (f"the trajectory from stamp {states.stamp[indices[0]]:.6f} s spans "
                f"{time[0]:.6f} to {time[-1]:.6f} s of trajectory time, the trial 0 to "
                f"{end:.6f} s")
    allowed = max(3.0 * interval, 2.0 * period)
    intervals = np.diff(time)
    gaps = np.flatnonzero((intervals > allowed + 1e-9) & (time[1:] > 0.0) & (time[:-1] < end))
    if gaps.size:
        at = int(gaps[0])
        return (f"{topic} has no message from {time[at]:.6f} to {time[at + 1]:.6f} s of "
                f"trajectory time ({intervals[at] * 1e3:.3f} ms, messages every "
                f"{interval * 1e3:.3f} ms otherwise): samples missing")
    return ""


def read_controller_state(path, played: PlayedTrajectory, topic: str) -> ControllerStateTrial:
    """The trial ``played`` asked for, read from ``topic`` of the ros2_control recording ``path``
    (see the module's docstring); TrialBagError naming the problem when it cannot be."""
    bag = pathlib.Path(path)
    joints = tuple(played.joint_names)
    commanded = played.reference + played.memory_values()
    try:
        with Reader(bag) as reader:
            connections = [c for c in reader.connections if c.topic == topic]
            if not connections:
                raise TrialBagError(f"{bag}: no topic {topic}")
            states = _read_states(bag, reader, connections[0], joints)
    except TrialBagError:
        raise
    except Exception as error:  # rosbags raises several kinds for damaged files
        raise TrialBagError(f"{bag}: cannot read the bag ({type(error).__name__}: "
                            f"{error})") from error
    trajectories = _trajectories(states.time)
    if not trajectories:
        raise TrialBagError(f"{bag}: reference.time_from_start on {topic} never advances: no "
                            "trajectory was being played (JTC sets it to the trajectory time of "
                            "the set point it sampled)")
    problems = [_covers(bag, topic, states, indices, played) for indices in trajectories]
    candidates = [_candidate(states, indices, played, commanded)
                  for indices, problem in zip(trajectories, problems) if not problem]
    if not candidates:
        raise TrialBagError(f"{bag}: no trajectory on {topic} covers trial "
                            f"{played.trial_index}: {'; '.join(problems)}")
    best = min(candidates, key=lambda candidate: candidate.excess)
    sample, joint = best.worst
    if best.excess > 1.0:
        difference = best.reference[sample, joint] - commanded[sample, joint]
        raise TrialBagError(
            f"{bag}: the reference on {topic} is not the scenario's reference plus the memory "
            f"served for trial {played.trial_index} (another trajectory or another memory was "
            f"played): reference - memory - q_d is {difference:.6g} at joint "
            f"{joints[joint]}, sample {sample} (t = {sample * played.sample_period:.6f} s), "
            f"tolerance {best.tolerance[joint]:.3g}")
    notes = [f"a ros2_control recording: {topic} ({CONTROLLER_STATE}, the bag's own "
             f"definition), {best.indices.size} messages every {best.interval * 1e3:.4g} ms "
             f"resampled onto the {played.sample_period * 1e3:g} ms grid by trajectory time; "
             f"q from feedback.positions; reference - memory matches the scenario's reference "
             f"to {best.excess * 100:.3g}% of the tolerance"]
    if len(trajectories) > 1:
        notes.append(f"{len(trajectories)} trajectories on {topic}: the trial is the one from "
                     f"stamp {states.stamp[best.indices[0]]:.6f} s")
    if states.legacy:
        notes.append("read from the deprecated desired/actual fields (reference was empty)")
    velocity = best.velocity
    if velocity is None:
        velocity = np.gradient(best.feedback, played.sample_period, axis=0)
        notes.append("velocity derived from the feedback positions: controller_state has no "
                     "feedback velocities (no velocity state interface)")
    try:
        trial = TrialData(joints, played.sample_period, played.reference, best.feedback,
                          played.memory_values(), velocity=velocity,
                          reference_velocity=played.reference_velocity, command=best.reference,
                          trial_index=played.trial_index, injection=INJECTION_POSITION_REFERENCE)
    except TrialBagError:
        raise
    except Exception as error:  # ILCInputError: a series the TrialData refuses
        raise TrialBagError(f"{bag}: {error}") from error
    return ControllerStateTrial(trial, topic, notes)
