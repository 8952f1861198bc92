"""A user's ros2_control recording (ilc_core.trial_bag.controller_state): ``ros2 bag record
/joint_states /arm_controller/controller_state`` of an arm playing q_d + mu_k under
joint_trajectory_controller is learned from as the same trial in our own bag format is, read from
the bag's own message definitions; bags of another trajectory, without a joint, with NaNs, without
controller_state, or damaged are refused naming the problem, and the store keeps what it had."""

import dataclasses
import pathlib
import re

import numpy as np
import pytest
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from learning_cases import PARAMS, simulated, write_bag
from ilc_core.cli import main
from ilc_core.learning import Action, LearningSession
from ilc_core.learning.admission import played_trajectory
from ilc_core.scenario import load_scenario
from ilc_core.trial_bag import TrialBagError, read_trial_bag

# control_msgs/msg/JointTrajectoryControllerState as control_msgs publishes it for Jazzy: the field
# lines (comments left out) of control_msgs/msg/JointTrajectoryControllerState.msg of
# github.com/ros-controls/control_msgs, branch jazzy (5.8.0; the same at 5.4.1; 5.3.0 added
# speed_scaling_factor). Data for the test's type store: no control_msgs package is installed.
CONTROLLER_STATE_MSG = """\
std_msgs/Header header
string[] joint_names
trajectory_msgs/JointTrajectoryPoint reference
trajectory_msgs/JointTrajectoryPoint feedback
trajectory_msgs/JointTrajectoryPoint error
trajectory_msgs/JointTrajectoryPoint output
string[] multi_dof_joint_names
trajectory_msgs/MultiDOFJointTrajectoryPoint multi_dof_reference
trajectory_msgs/MultiDOFJointTrajectoryPoint multi_dof_feedback
trajectory_msgs/MultiDOFJointTrajectoryPoint multi_dof_error
trajectory_msgs/MultiDOFJointTrajectoryPoint multi_dof_output
float64 speed_scaling_factor
"""
# control_msgs 5.0.0-5.2.0 (the first Jazzy releases): the same without speed_scaling_factor.
CONTROLLER_STATE_MSG_5_0 = CONTROLLER_STATE_MSG.replace("float64 speed_scaling_factor\n", "")
# control_msgs 4.x (branch humble): the deprecated desired and actual besides (no
# speed_scaling_factor).
CONTROLLER_STATE_MSG_HUMBLE = CONTROLLER_STATE_MSG_5_0.replace(
    "trajectory_msgs/JointTrajectoryPoint output\n",
    "trajectory_msgs/JointTrajectoryPoint output\n"
    "trajectory_msgs/JointTrajectoryPoint desired\n"
    "trajectory_msgs/JointTrajectoryPoint actual\n") + (
    "trajectory_msgs/MultiDOFJointTrajectoryPoint multi_dof_desired\n"
    "trajectory_msgs/MultiDOFJointTrajectoryPoint multi_dof_actual\n")
CONTROLLER_STATE = "control_msgs/msg/JointTrajectoryControllerState"
TOPIC = "/arm_controller/controller_state"
SCENARIO = PARAMS / "deluca_ulivi_1992.yaml"   # position-reference injection, T = 2.5 ms
ORDER = ("joint2", "gripper_joint", "joint1")  # as the arm's controller names them
WALL = 1_766_000_000.0                          # the recording's wall-clock start, s
# The lifted (time-domain) certificate of the 601-sample trial takes seconds a session: off, the
# frequency-domain certificate stays (the same for our bags and the user's).
FAST = ["certificate.max_lifted_samples=0"]
LEARN = ["--params", str(SCENARIO), "--set", FAST[0]]


def user_typestore(definition=CONTROLLER_STATE_MSG):
    store = get_typestore(Stores.ROS2_JAZZY)
    store.register(get_types_from_msg(definition, CONTROLLER_STATE))
    return store


@dataclasses.dataclass
class Played:
    """What the arm did: a trial simulated on the scenario's numpy plant with memory mu_k."""

    trial: object
    memory: object


@dataclasses.dataclass
class Recording:
    """How the user's controller published: every ``every``-th sample, ``dropped`` samples lost,
    the joints of ``order``; ``commanded`` overrides q_d + mu (another trajectory)."""

    every: int = 1
    dropped: tuple = ()
    order: tuple = ORDER
    commanded: np.ndarray = None
    nan_at: int = None
    storage: str = "mcap"
    velocities: bool = True            # the controller has a velocity state interface
    only_joint_states: bool = False    # the user forgot controller_state
    second_topic: str = None           # another JTC's controller_state recorded too
    definition: str = CONTROLLER_STATE_MSG


def _time(store, seconds):
    nanoseconds = int(round(seconds * 1e9))
    return store.types["builtin_interfaces/msg/Time"](sec=nanoseconds // 1_000_000_000,
                                                      nanosec=nanoseconds % 1_000_000_000)


def _duration(store, seconds):
    nanoseconds = int(round(seconds * 1e9))
    return store.types["builtin_interfaces/msg/Duration"](
        sec=nanoseconds // 1_000_000_000, nanosec=nanoseconds % 1_000_000_000)


def _point(store, positions, velocities=(), since=0.0):
    return store.types["trajectory_msgs/msg/JointTrajectoryPoint"](
        positions=np.asarray(positions, dtype=float), velocities=np.asarray(velocities, float),
        accelerations=np.zeros(0), effort=np.zeros(0), time_from_start=_duration(store, since))


def _state(store, stamp, names, reference, feedback, velocity, since):
    """A JointTrajectoryControllerState of the store's layout; of Humble's, with only the
    deprecated desired/actual filled (as an older JTC would)."""
    types = store.types
    kind = types[CONTROLLER_STATE]
    fields = {field.name for field in dataclasses.fields(kind)}
    empty = types["trajectory_msgs/msg/MultiDOFJointTrajectoryPoint"](
        transforms=[], velocities=[], accelerations=[], time_from_start=_duration(store, 0.0))
    points = dict(reference=_point(store, reference, since=since),
                  feedback=_point(store, feedback, velocity, since=since))
    extra = {"speed_scaling_factor": 1.0} if "speed_scaling_factor" in fields else {}
    if "desired" in fields:
        extra = dict(desired=points["reference"], actual=points["feedback"],
                     multi_dof_desired=empty, multi_dof_actual=empty)
        points = dict(reference=_point(store, []), feedback=_point(store, []))
    return kind(
        header=types["std_msgs/msg/Header"](stamp=_time(store, stamp), frame_id=""),
        joint_names=list(names), **points,
        error=_point(store, np.asarray(reference) - np.asarray(feedback), since=since),
        output=_point(store, reference, since=since), multi_dof_joint_names=[],
        multi_dof_reference=empty, multi_dof_feedback=empty, multi_dof_error=empty,
        multi_dof_output=empty, **extra)


def write_user_bag(path, scenario, played: Played, how: Recording = Recording()):
    """The user's bag: /joint_states (joint_state_broadcaster, 100 Hz, the gripper too) and JTC's
    controller_state: held at the start, a 0.2 s move to the trial's start, then the trial's
    trajectory (trajectory time n T), then the last point held."""
    store = user_typestore(how.definition)
    plant = scenario.plant
    period, joints = plant.sample_period, list(plant.joint_names)
    trial = played.trial
    commanded = (plant.reference.position + played.memory.values if how.commanded is None
                 else how.commanded)
    columns = [joints.index(name) if name in joints else None for name in how.order]

    def arranged(row, gripper=0.02):
        return [gripper if column is None else row[column] for column in columns]

    messages = []  # (log time s, topic, message)
    start = commanded[0]
    for i in range(10):  # activated, no trajectory yet: the set point held, time_from_start 0
        stamp = WALL + i * period
        messages.append((stamp, TOPIC, _state(store, stamp, how.order, arranged(start - 0.1),
                                              arranged(start - 0.1), arranged(0 * start), 0.0)))
    move_start = WALL + 10 * period
    for i in range(81):  # the move to the trial's start, 0.2 s
        stamp, fraction = move_start + i * period, i / 80
        position = start - 0.1 * (1 - fraction)
        messages.append((stamp, TOPIC, _state(store, stamp, how.order, arranged(position),
                                              arranged(position), arranged(0 * start),
                                              i * period)))
    trial_start = move_start + 0.3 + 0.0004  # JTC's first update comes after the goal arrives
    n = trial.n_samples
    for k in range(0, n, how.every):
        if k in how.dropped:
            continue
        stamp = trial_start + k * period
        feedback = trial.position[k].copy()
        if how.nan_at == k:
            feedback[0] = np.nan
        messages.append((stamp, TOPIC, _state(store, stamp, how.order, arranged(commanded[k]),
                                              arranged(feedback), arranged(trial.velocity[k]),
                                              k * period)))
    for i in range(1, 20):  # the goal reached: the last point held as the trajectory time runs
        k = n - 1 + i
        stamp = trial_start + k * period
        messages.append((stamp, TOPIC, _state(store, stamp, how.order, arranged(commanded[-1]),
                                              arranged(trial.position[-1]), arranged(0 * start),
                                              k * period)))
    joint_state = store.types["sensor_msgs/msg/JointState"]
    for k in range(0, n, 4):  # joint_state_broadcaster at 100 Hz, its own order
        stamp = trial_start + k * period + 0.0011
        messages.append((stamp, "/joint_states", joint_state(
            header=store.types["std_msgs/msg/Header"](stamp=_time(store, stamp), frame_id=""),
            name=["gripper_joint", *reversed(joints)],
            position=np.array([0.02, *trial.position[k][::-1]]),
            velocity=np.array([0.0, *trial.velocity[k][::-1]]), effort=np.zeros(3))))
    if not how.velocities:
        for _, topic, message in messages:
            if topic == TOPIC:
                message.feedback.velocities = np.zeros(0)
    if how.second_topic:
        messages += [(stamp, how.second_topic, message) for stamp, topic, message in messages
                     if topic == TOPIC]
    if how.only_joint_states:
        messages = [item for item in messages if item[1] == "/joint_states"]
    messages.sort(key=lambda item: item[0])
    plugin = StoragePlugin.MCAP if how.storage == "mcap" else StoragePlugin.SQLITE3
    types = {TOPIC: CONTROLLER_STATE, how.second_topic: CONTROLLER_STATE,
             "/joint_states": "sensor_msgs/msg/JointState"}
    with Writer(path, version=9, storage_plugin=plugin) as writer:
        connections = {topic: writer.add_connection(topic, types[topic], typestore=store)
                       for topic in sorted({topic for _, topic, _ in messages})}
        for stamp, topic, message in messages:
            msgtype = types[topic]
            writer.write(connections[topic], int(round(stamp * 1e9)),
                         store.serialize_cdr(message, msgtype))
    return pathlib.Path(path)


def scenario():
    return load_scenario([SCENARIO], FAST)


def learn_two_trials(tmp_path, name, via_user_bags, storage="mcap"):
    """Trials 1 and 2 played with the memories the store serves, learned from our bags or from the
    user's recordings (through ``ilc learn``); the session, the reports, what was played."""
    bags, store = tmp_path / f"{name}_bags", tmp_path / f"{name}_store"
    bags.mkdir()
    plays = []
    for k in (1, 2):
        session = LearningSession(scenario(), store)
        memory = session.memory_for(k).memory
        played = Played(simulated(scenario(), memory, k), memory)
        plays.append(played)
        if via_user_bags:
            bag = write_user_bag(bags / f"user_trial_{k}", scenario(), played,
                                 Recording(storage=storage))
            assert main(["learn", str(bag), *LEARN, "--store", str(store)]) == 0
        else:
            session.learn_bag(write_bag(bags, played.trial, memory))
    session = LearningSession(scenario(), store)
    return session, session.store.reports(), plays


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_users_recording_learns_the_memory_our_bags_learn(tmp_path, storage):
    ours, our_reports, _ = learn_two_trials(tmp_path, "ours", via_user_bags=False)
    user, user_reports, _ = learn_two_trials(tmp_path, "user", via_user_bags=True,
                                             storage=storage)
    assert [r.action for r in user_reports] == [Action.UPDATED, Action.UPDATED]
    assert ([r.certificate.verdict for r in user_reports]
            == [r.certificate.verdict for r in our_reports])
    assert user_reports[0].certificate.verdict.startswith("converges")
    # The trajectory times are whole nanoseconds (time_from_start), the grid n T is not: the
    # resampling moves each sample by under 1 ns of trajectory time, |dq| < 1e-9 s * |qdot|.
    for mine, theirs in zip(user_reports, our_reports):
        np.testing.assert_allclose(mine.rms_error, theirs.rms_error, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(mine.max_abs_error, theirs.max_abs_error, rtol=1e-9,
                                   atol=1e-12)
    assert user_reports[1].rms()["joint1"] < user_reports[0].rms()["joint1"]  # learning works
    learned, reference = user.memory_for(3).memory, ours.memory_for(3).memory
    assert learned.joint_names == reference.joint_names
    np.testing.assert_allclose(learned.values, reference.values, rtol=0, atol=1e-9)
    assert np.max(np.abs(learned.values)) > 1e-3  # a memory worth comparing
    assert any("ros2_control recording" in note for note in user_reports[1].notes)
    # read from the bag's own definition: rosbags' Jazzy type store has no control_msgs
    assert CONTROLLER_STATE not in get_typestore(Stores.ROS2_JAZZY).types


def test_a_lower_publish_rate_with_a_lost_message_differs_by_the_resampling_only(tmp_path):
    """controller_state every 2nd sample and one message lost: q is interpolated linearly between
    the messages, within the bound h^2/8 max|q''| (h = 4 T at the lost message), and the memory
    differs from our bag's by exactly what the (linear) law makes of that position error."""
    plant = scenario().plant
    session = LearningSession(scenario(), tmp_path / "store")
    memory = session.memory_for(1).memory
    played = Played(simulated(scenario(), memory, 1), memory)
    bag = write_user_bag(tmp_path / "user", scenario(), played, Recording(every=2, dropped=(300,)))
    record = read_trial_bag(bag, played=played_trajectory(session.scenario, session.store),
                            controller_state_topic_name=TOPIC)
    resampling_error = record.trial.position - played.trial.position
    second_difference = np.max(np.abs(np.diff(played.trial.position, 2, axis=0)))  # |q''| T^2
    assert 0 < np.max(np.abs(resampling_error)) <= 4 ** 2 / 8 * second_difference
    assert np.max(np.abs(resampling_error[0:300:2])) < 1e-9  # the samples recorded
    report = session.learn_trial(record.trial, record.memory, str(bag))
    assert report.action is Action.UPDATED
    ours = LearningSession(scenario(), tmp_path / "ours")
    assert ours.learn_trial(played.trial, memory).action is Action.UPDATED
    difference = session.memory_for(2).memory.values - ours.memory_for(2).memory.values
    # mu_2 = alpha(q_d - q) + beta(mu_1): the difference is alpha(-resampling_error), beta(0) = 0
    error_only = dataclasses.replace(played.trial,
                                     position=plant.reference.position + resampling_error)
    law = session.law(session.store.state.narrowings)  # as certified (narrowed) for trial 1
    expected = law.update(error_only, memory).memory.values
    assert np.max(np.abs(difference)) > 0
    np.testing.assert_allclose(difference, expected, rtol=0, atol=1e-9)


def test_without_feedback_velocities_they_are_derived_and_a_note_says_so(tmp_path):
    session = LearningSession(scenario(), tmp_path / "store")
    memory = session.memory_for(1).memory
    played = Played(simulated(scenario(), memory, 1), memory)
    bag = write_user_bag(tmp_path / "user", scenario(), played, Recording(velocities=False))
    record = read_trial_bag(bag, played=played_trajectory(session.scenario, session.store),
                            controller_state_topic_name=TOPIC)
    np.testing.assert_allclose(record.trial.velocity,
                               np.gradient(played.trial.position, 0.0025, axis=0), atol=1e-9)
    assert any("velocity derived" in note for note in record.notes)
    np.testing.assert_allclose(record.trial.position, played.trial.position, atol=1e-9)
    np.testing.assert_array_equal(record.trial.reference, scenario().plant.reference.position)
    assert record.trial.trial_index == 1 and record.trial.injection == "position_reference"


@pytest.mark.parametrize("definition, legacy", [(CONTROLLER_STATE_MSG_5_0, False),
                                                (CONTROLLER_STATE_MSG_HUMBLE, True)])
def test_older_layouts_read_from_the_bags_definition(tmp_path, definition, legacy):
    """A Jazzy bag of control_msgs 5.0-5.2 (no speed_scaling_factor), and a Humble layout whose
    reference and feedback are empty and desired/actual filled, read as the 5.8 layout does."""
    session = LearningSession(scenario(), tmp_path / "store")
    memory = session.memory_for(1).memory
    played = Played(simulated(scenario(), memory, 1), memory)
    records = [read_trial_bag(write_user_bag(tmp_path / name, scenario(), played,
                                             Recording(definition=text)),
                              played=played_trajectory(session.scenario, session.store),
                              controller_state_topic_name=TOPIC)
               for name, text in (("older", definition), ("current", CONTROLLER_STATE_MSG))]
    np.testing.assert_array_equal(records[0].trial.position, records[1].trial.position)
    np.testing.assert_array_equal(records[0].trial.velocity, records[1].trial.velocity)
    assert any("desired/actual" in note for note in records[0].notes) == legacy


def store_files(store):
    return {path.relative_to(store): path.read_bytes() for path in sorted(store.rglob("*"))
            if path.is_file()}


@pytest.fixture
def learned_once(tmp_path):
    """A store that learned trial 1 from our bag, and trial 2 played with its memory."""
    store = tmp_path / "store"
    session = LearningSession(scenario(), store)
    memory = session.memory_for(1).memory
    session.learn_bag(write_bag(tmp_path, simulated(scenario(), memory, 1), memory))
    memory = LearningSession(scenario(), store).memory_for(2).memory
    return store, Played(simulated(scenario(), memory, 2), memory)


def refused(tmp_path, capsys, store, bag, *words, options=(), expected_status=2):
    """``ilc learn`` on ``bag`` fails (status 2: stopped on bad input) naming the problem; the
    store is unchanged."""
    before = store_files(store)
    status = main(["learn", str(bag), *LEARN, "--store", str(store), *options])
    output = capsys.readouterr()
    error = output.err + output.out
    assert status == expected_status if expected_status else status != 0, error
    for word in words:
        assert word in error, error
    assert store_files(store) == before
    assert LearningSession(scenario(), store).store.state.next_trial_index == 2
    return error


def test_another_trajectory_is_refused_naming_the_largest_mismatch(tmp_path, capsys,
                                                                   learned_once):
    store, played = learned_once
    # the arm played the memory of trial 1 (zero) instead of the one served for trial 2
    bag = write_user_bag(tmp_path / "user", scenario(), played,
                         Recording(commanded=scenario().plant.reference.position))
    error = refused(tmp_path, capsys, store, bag, "not the scenario's reference plus the memory",
                    "trial 2", "is still the next")
    found = re.search(r"is (\S+) at joint (\w+), sample (\d+)", error)
    value, joint, sample = float(found[1]), found[2], int(found[3])
    mu = played.memory.values[sample, played.memory.joint_names.index(joint)]
    assert value == pytest.approx(-mu, rel=1e-5) and abs(mu) > 1e-4


def test_a_missing_joint_is_refused_naming_it(tmp_path, capsys, learned_once):
    store, played = learned_once
    bag = write_user_bag(tmp_path / "user", scenario(), played,
                         Recording(order=("gripper_joint", "joint1")))
    refused(tmp_path, capsys, store, bag, "no joint(s) ['joint2']")


def test_nans_are_refused_naming_the_joint_and_time(tmp_path, capsys, learned_once):
    store, played = learned_once
    bag = write_user_bag(tmp_path / "user", scenario(), played, Recording(nan_at=200))
    refused(tmp_path, capsys, store, bag, "feedback of joint joint1 is nan", "stamp")


def test_a_bag_without_controller_state_is_refused(tmp_path, capsys, learned_once):
    store, played = learned_once
    bag = write_user_bag(tmp_path / "user", scenario(), played, Recording(only_joint_states=True))
    # not a ros2_control recording: the learner's own path rejects it (a bag of no known trial,
    # so nothing is committed), and the command's status says nothing was learned
    refused(tmp_path, capsys, store, bag, "no ros2_control controller_state", "/joint_states",
            expected_status=None)


def test_a_truncated_bag_file_is_refused(tmp_path, capsys, learned_once):
    store, played = learned_once
    bag = write_user_bag(tmp_path / "user", scenario(), played)
    (data,) = bag.glob("*.mcap")
    data.write_bytes(data.read_bytes()[:data.stat().st_size // 2])
    refused(tmp_path, capsys, store, bag, str(bag), "fails its MCAP check")


def test_several_controller_states_need_one_named(tmp_path, capsys, learned_once):
    store, played = learned_once
    bag = write_user_bag(tmp_path / "user", scenario(), played,
                         Recording(second_topic="/gripper_controller/controller_state"))
    refused(tmp_path, capsys, store, bag, "several", "--controller-state TOPIC")
    assert main(["learn", str(bag), *LEARN, "--store", str(store), "--controller-state",
                 TOPIC]) == 0
    assert LearningSession(scenario(), store).store.state.next_trial_index == 3


def test_the_learner_without_the_played_trajectory_says_what_it_needs(tmp_path, learned_once):
    store, played = learned_once
    bag = write_user_bag(tmp_path / "user", scenario(), played)
    with pytest.raises(TrialBagError, match="needs the trajectory the arm played"):
        read_trial_bag(bag)


def test_the_learner_nodes_path_learns_a_users_recording(tmp_path):
    """``LearningSession.learn_bag``, what the learner node's learn_from_bag service runs, checks
    the recording against the trajectory the store served for that trial and learns it."""
    store = tmp_path / "store"
    session = LearningSession(scenario(), store)
    memory = session.memory_for(1).memory
    played = Played(simulated(scenario(), memory, 1), memory)
    report = session.learn_bag(write_user_bag(tmp_path / "user_trial_1", scenario(), played),
                               trial_index=1)
    assert report.action == Action.UPDATED, report.reason
    assert LearningSession(scenario(), store).store.state.next_trial_index == 2
    assert np.max(np.abs(session.memory_for(2).memory.values)) > 1e-3
