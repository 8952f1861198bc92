"""Trial bags (ilc_core.trial_bag): what the controller writes reads back into the same TrialData,
with rosbags and with the independent mcap / sqlite3 readers; a user's own recording of the live
topics reads the same way; damaged or unusable bags are refused naming the problem."""

import json
import math
import pathlib
import sqlite3

import numpy as np
import pytest
import yaml

from ilc_core.trial import Memory, MemoryProvenance
from ilc_core.trial_bag.mutations import unseal_bag as unseal
from ilc_formats.joint_state_cdr import serialize_joint_states
from ilc_core.trial_bag import (STREAM_QOS, TrialBagError, TrialRecording, read_trial_bag,
                                read_trial_bags, reference_from_bag, typestore, write_trial_bag)

JOINTS, PERIOD, N = ("joint2", "joint3"), 4e-4, 200
ILC_MSGS = pathlib.Path(__file__).resolve().parents[2] / "ilc_msgs"


def recording(n=N, injection="effort", outcome="complete", n_recorded=None, trial_index=5, seed=0):
    rng = np.random.default_rng(seed)
    series = lambda: rng.standard_normal((n, 2))  # noqa: E731
    memory = Memory(JOINTS, PERIOD, series(), trial_index=trial_index, injection=injection,
                    provenance=MemoryProvenance(law="de_luca_paesano_ulivi",
                                                source_trial_index=trial_index - 1,
                                                source_bags=("/bags/trial_0004",), learner="test",
                                                details={"alpha": "0.25"}))
    return TrialRecording(trial_index, JOINTS, JOINTS, PERIOD, n, np.arange(n) * 400_000, series(),
                          series(), series(), series(), series(), memory.values, series(), memory,
                          injection, n if n_recorded is None else n_recorded, outcome=outcome,
                          abort_reason="" if outcome == "complete" else "watchdog: test")


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_a_written_trial_reads_back_exactly_with_its_metadata(tmp_path, storage):
    written = recording()
    path = write_trial_bag(tmp_path / "trial", written, storage)
    record = read_trial_bag(path)
    trial = record.trial
    assert trial.joint_names == JOINTS and trial.trial_index == 5 and trial.sample_period == PERIOD
    for field, expected in (("reference", written.reference_position),
                            ("position", written.position), ("velocity", written.velocity),
                            ("feedforward", written.feedforward),
                            ("feedback_effort", written.feedback_effort),
                            ("command", written.command),
                            ("reference_velocity", written.reference_velocity)):
        np.testing.assert_array_equal(getattr(trial, field), expected, err_msg=field)
    assert record.outcome == "complete" and record.memory.provenance == written.memory.provenance
    np.testing.assert_array_equal(record.memory.values, written.memory.values)
    swapped = read_trial_bag(path, joint_names=["joint3", "joint2"]).trial
    np.testing.assert_array_equal(swapped.position, written.position[:, ::-1])

    metadata = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert metadata["version"] == 9 and metadata["storage_identifier"] == storage
    topics = {t["topic_metadata"]["name"]: t for t in metadata["topics_with_message_count"]}
    assert {name: t["message_count"] for name, t in topics.items()} == {
        "/joint_states": N, "/effort_commands": N, "/ilc_controller/reference": N,
        "/ilc_controller/feedback_effort": N, "/ilc_controller/applied_feedforward": N,
        "/ilc_controller/tracking_error": N, "/ilc_controller/memory_played": 1}
    memory_topic = topics["/ilc_controller/memory_played"]["topic_metadata"]
    assert memory_topic["type"] == "ilc_msgs/msg/FeedforwardMemory"
    assert memory_topic["offered_qos_profiles"][0]["durability"] == "transient_local"
    assert (topics["/joint_states"]["topic_metadata"]["offered_qos_profiles"][0]["reliability"]
            == "reliable")
    # the hash ros2 bag checks is the one rosidl generated for our message
    generated = json.loads((pathlib.Path(typestore.__globals__["_ilc_msgs_directory"]()) /
                            "FeedforwardMemory.json").read_text())["type_hashes"][0]["hash_string"]
    assert memory_topic["type_description_hash"] == generated
    assert (metadata["custom_data"]["ilc.outcome"] == "complete"
            and metadata["custom_data"]["ilc.trial_index"] == "5")
    assert metadata["duration"]["nanoseconds"] == (N - 1) * 400_000


def test_mcap_bags_read_with_the_independent_mcap_readers(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    written = recording()
    path = write_trial_bag(tmp_path / "trial", written, "mcap")
    with open(next(path.glob("*.mcap")), "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        assert {schema.encoding for schema in summary.schemas.values()} == {"ros2msg"}
        assert summary.header if hasattr(summary, "header") else True
        assert sorted(summary.statistics.channel_message_counts.values()) == [1] + [N] * 6
        assert [m.name for m in reader.iter_metadata()] == ["rosbag2"]
        positions, memory = [], None
        for _, channel, message, decoded in reader.iter_decoded_messages():
            if channel.topic == "/joint_states":
                positions.append(list(decoded.position))
                assert list(decoded.name) == list(JOINTS)
                assert (decoded.header.stamp.sec * 10 ** 9
                        + decoded.header.stamp.nanosec == message.log_time)
            elif channel.topic == "/ilc_controller/memory_played":
                memory = decoded
        assert "offered_qos_profiles" in channel.metadata
    np.testing.assert_array_equal(positions, written.position)
    assert memory.trial_index == 5 and memory.provenance.law == "de_luca_paesano_ulivi"
    assert [d.label for d in memory.values.layout.dim] == ["joint", "sample"]
    np.testing.assert_array_equal(np.reshape(memory.values.data, (2, N)).T, written.memory.values)


def test_sqlite3_bags_have_jazzys_schema_and_message_definitions(tmp_path):
    path = write_trial_bag(tmp_path / "trial", recording(), "sqlite3")
    with sqlite3.connect(next(path.glob("*.db3"))) as database:
        tables = {row[0] for row in database.execute("select name from sqlite_master where "
                                                     "type='table'")}
        assert {"schema", "metadata", "topics", "messages", "message_definitions"} <= tables
        assert database.execute("select schema_version from schema").fetchone()[0] == 4
        definitions = dict(database.execute("select topic_type, encoded_message_definition from "
                                            "message_definitions"))
        assert "MemoryProvenance provenance" in definitions["ilc_msgs/msg/FeedforwardMemory"]
        assert database.execute("select count(*) from messages").fetchone()[0] == 6 * N + 1


def test_aborted_trials_are_refused_unless_asked_for_and_marked_in_the_metadata(tmp_path):
    path = write_trial_bag(tmp_path / "trial_0005_aborted",
                           recording(outcome="aborted", n_recorded=80))
    with pytest.raises(TrialBagError, match=r"trial 5 was aborted \(watchdog: test\): not to be "
                       r"learned from"):
        read_trial_bag(path)
    record = read_trial_bag(path, allow_aborted=True)
    assert (record.outcome == "aborted" and record.trial.n_samples == 80
            and record.n_samples_planned == N)


def test_damaged_bags_and_missing_data_are_refused_naming_the_problem(tmp_path):
    with pytest.raises(TrialBagError, match="no metadata.yaml"):
        read_trial_bag(tmp_path)
    good = write_trial_bag(tmp_path / "good", recording(), "mcap")
    data = next(good.glob("*.mcap"))
    data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    with pytest.raises(TrialBagError, match="good.mcap does not match its sha256 digest"):
        read_trial_bag(good)
    # as a user's recording
    unsealed = unseal(write_trial_bag(tmp_path / "unsealed", recording(), "mcap"))
    data = next(unsealed.glob("*.mcap"))
    data.write_bytes(data.read_bytes()[: data.stat().st_size // 2])
    # walked to its end
    with pytest.raises(TrialBagError, match=r"unsealed.mcap fails its MCAP check \(EndOfFile"):
        read_trial_bag(unsealed)

    nan = recording()
    nan.position[17, 1] = math.nan
    with pytest.raises(TrialBagError, match="joint_states position has a non-finite value at "
                       "sample 17, joint joint3"):
        read_trial_bag(write_trial_bag(tmp_path / "nan", nan))

    store = typestore()
    from rosbags.rosbag2 import Writer
    with Writer(tmp_path / "states_only", version=9) as writer:
        connection = writer.add_connection("/joint_states", "sensor_msgs/msg/JointState",
                                           typestore=store)
        for stamp, raw in zip(range(0, 10 * 400_000, 400_000),
                              serialize_joint_states(JOINTS, range(0, 4_000_000, 400_000),
                                                     np.zeros((10, 2)))):
            writer.write(connection, stamp, raw)
    with pytest.raises(TrialBagError, match="no reference topic"):
        read_trial_bag(tmp_path / "states_only")


def user_recording(path, trials, namespace="/robot", drop=None):
    """What `ros2 bag record` of the live topics gives: wall-clock log times, a namespace, the
    reset states between trials, the trial_finished announcements, no custom_data."""
    from rosbags.rosbag2 import Writer
    store = typestore()
    roles = ("joint_states", "effort_commands", "ilc_controller/reference",
             "ilc_controller/feedback_effort", "ilc_controller/applied_feedforward",
             "ilc_controller/tracking_error")
    log = 1_700_000_000_000_000_000
    with Writer(path, version=9) as writer:
        streams = {role: writer.add_connection(f"{namespace}/{role}", "sensor_msgs/msg/JointState",
                                               typestore=store, offered_qos_profiles=[STREAM_QOS])
                   for role in roles}
        memory_topic = writer.add_connection(f"{namespace}/ilc_controller/memory_played",
                                             "ilc_msgs/msg/FeedforwardMemory", typestore=store)
        finished_topic = writer.add_connection(f"{namespace}/trial_finished",
                                               "ilc_msgs/msg/TrialFinished", typestore=store)
        from ilc_core.trial_bag import memory_message
        for written in trials:
            stamps = written.stamps_ns[:written.n_recorded]
            reset_state = serialize_joint_states(JOINTS, [0], written.position[:1],
                                                 written.velocity[:1])[0]
            # before memory_played, as in a real run
            writer.write(streams["joint_states"], log, reset_state)
            log += 1_000_000
            writer.write(memory_topic, log,
                         bytes(store.serialize_cdr(memory_message(store, written.memory),
                                                   "ilc_msgs/msg/FeedforwardMemory")))
            k = written.n_recorded
            feedforward_field = ({"position": written.feedforward[:k]}
                                 if written.injection == "position_reference"
                                 else {"effort": written.feedforward[:k]})
            messages = {
                "joint_states": serialize_joint_states(JOINTS, stamps, written.position[:k],
                                                       written.velocity[:k]),
                "ilc_controller/reference": serialize_joint_states(JOINTS, stamps,
                                                                   written.reference_position[:k],
                                                                   written.reference_velocity[:k]),
                "ilc_controller/feedback_effort": serialize_joint_states(
                    JOINTS, stamps, effort=written.feedback_effort[:k]),
                "ilc_controller/applied_feedforward": serialize_joint_states(JOINTS, stamps,
                                                                             **feedforward_field),
                "effort_commands": serialize_joint_states(JOINTS, stamps,
                                                          effort=written.command[:k])}
            for i in range(written.n_recorded):
                for role, items in messages.items():
                    if drop is not None and (role, i) == drop:
                        continue
                    writer.write(streams[role], log + 1000 * i, items[i])
            log += 1000 * written.n_recorded + 10_000
            after = serialize_joint_states(JOINTS, [stamps[-1] + 400_000], written.position[-1:],
                                           written.velocity[-1:])[0]
            writer.write(streams["joint_states"], log, after)  # the state after the last command
            finished = store.types["ilc_msgs/msg/TrialFinished"](
                header=store.types["std_msgs/msg/Header"](
                    stamp=store.types["builtin_interfaces/msg/Time"](sec=0, nanosec=0),
                    frame_id=""), trial_index=written.trial_index,
                outcome=0 if written.outcome == "complete" else 1,
                abort_reason=written.abort_reason,
                bag_path="", memory_trial_index=written.trial_index, joint_names=list(JOINTS),
                duration=store.types["builtin_interfaces/msg/Duration"](sec=0, nanosec=0))
            writer.write(finished_topic, log + 5_000_000,
                         bytes(store.serialize_cdr(finished, "ilc_msgs/msg/TrialFinished")))
            log += 100_000_000
    return path


def test_a_users_recording_of_several_trials_reads_trial_by_trial_from_the_topics_alone(tmp_path):
    first, second = recording(trial_index=3, seed=1), recording(trial_index=4, seed=2,
                                                                injection="effort")
    aborted = recording(trial_index=5, seed=3, outcome="aborted", n_recorded=60)
    path = user_recording(tmp_path / "user", [first, second, aborted])
    records = read_trial_bags(path, allow_aborted=True)
    assert [r.trial.trial_index for r in records] == [3, 4, 5]
    assert [r.outcome for r in records] == ["complete", "complete", "aborted"]
    for record, written in zip(records, (first, second)):
        assert record.trial.sample_period == pytest.approx(PERIOD, abs=1e-15)
        np.testing.assert_array_equal(record.trial.position, written.position)
        np.testing.assert_array_equal(record.trial.feedforward, written.feedforward)
        np.testing.assert_array_equal(record.trial.command, written.command)
    with pytest.raises(TrialBagError, match="holds 3 trials"):
        read_trial_bag(path)
    assert read_trial_bag(path, trial_index=4).trial.trial_index == 4
    with pytest.raises(TrialBagError, match="was aborted"):
        read_trial_bag(path, trial_index=5)


def test_a_recording_that_lost_a_message_is_refused_naming_the_sample(tmp_path):
    path = user_recording(tmp_path / "user", [recording(trial_index=2)], drop=("joint_states", 42))
    with pytest.raises(TrialBagError, match=r"joint_states position is missing 1 of 200 samples "
                       r"\(first: sample 42"):
        read_trial_bag(path)


def test_position_reference_trials_take_the_memory_from_the_position_field(tmp_path):
    written = recording(injection="position_reference")
    path = user_recording(tmp_path / "user", [written], namespace="")
    trial = read_trial_bag(path).trial
    assert trial.injection == "position_reference"
    np.testing.assert_array_equal(trial.feedforward, written.feedforward)
    np.testing.assert_array_equal(trial.command, written.reference_position + written.feedforward)


def test_a_joint_trajectory_in_a_bag_becomes_a_reference(tmp_path):
    from rosbags.rosbag2 import Writer
    store = typestore()
    types = store.types
    times = [0.0, 0.5, 1.0]
    points = [types["trajectory_msgs/msg/JointTrajectoryPoint"](
        positions=np.array([0.1 * k, -0.2 * k]), velocities=np.zeros(0), accelerations=np.zeros(0),
        effort=np.zeros(0), time_from_start=types["builtin_interfaces/msg/Duration"](
            sec=int(t), nanosec=int(round((t % 1) * 1e9)))) for k, t in enumerate(times)]
    trajectory = types["trajectory_msgs/msg/JointTrajectory"](
        header=types["std_msgs/msg/Header"](
            stamp=types["builtin_interfaces/msg/Time"](sec=0, nanosec=0), frame_id=""),
        joint_names=["joint3", "joint2"], points=points)
    with Writer(tmp_path / "task", version=9) as writer:
        connection = writer.add_connection("/task", "trajectory_msgs/msg/JointTrajectory",
                                           typestore=store)
        writer.write(connection, 1,
                     bytes(store.serialize_cdr(trajectory, "trajectory_msgs/msg/JointTrajectory")))
    reference = reference_from_bag(tmp_path / "task", 0.01, ["joint2", "joint3"])
    assert reference.joint_names == ("joint2", "joint3") and reference.n_samples == 101
    np.testing.assert_allclose(reference.position[[0, 50, 100]],
                               [[0.0, 0.0], [-0.2, 0.1], [-0.4, 0.2]], atol=1e-12)
    with pytest.raises(TrialBagError, match=r"no joint\(s\) \['joint9'\]"):
        reference_from_bag(tmp_path / "task", 0.01, ["joint9"])


@pytest.mark.parametrize("storage", ["mcap", "sqlite3"])
def test_bags_say_jazzy_as_rosbag2_does_and_offer_each_topics_live_qos(tmp_path, storage):
    path = write_trial_bag(tmp_path / "trial", recording(), storage)
    metadata = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert metadata["ros_distro"] == "jazzy"
    depths = {t["topic_metadata"]["name"]: t["topic_metadata"]["offered_qos_profiles"][0]["depth"]
              for t in metadata["topics_with_message_count"]}
    assert depths["/joint_states"] == depths["/effort_commands"] == 10
    assert depths["/ilc_controller/reference"] == depths["/ilc_controller/tracking_error"] == 100
    assert depths["/ilc_controller/memory_played"] == 1
    if storage == "sqlite3":
        with sqlite3.connect(next(path.glob("*.db3"))) as database:
            assert database.execute("select ros_distro from schema").fetchone()[0] == "jazzy"
            assert "ros_distro: jazzy" in database.execute(
                "select metadata from metadata").fetchone()[0]
    else:  # rosbag2's MCAP plugin reads ROS_DISTRO from its 'rosbag2' metadata record
        from mcap.reader import make_reader
        with open(next(path.glob("*.mcap")), "rb") as stream:
            reader = make_reader(stream)
            (record,) = list(reader.iter_metadata())
            assert record.name == "rosbag2" and record.metadata["ROS_DISTRO"] == "jazzy"
            assert "ros_distro: jazzy" in record.metadata["serialized_metadata"]
            assert reader.get_summary().statistics.message_count == 6 * N + 1
    assert read_trial_bag(path).trial.n_samples == N  # rewritten in place, still whole


def test_a_trial_aborted_before_its_first_sample_still_gets_its_bag(tmp_path):
    path = write_trial_bag(tmp_path / "trial_aborted", recording(outcome="aborted", n_recorded=0))
    metadata = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    # memory_played
    assert metadata["custom_data"]["ilc.n_recorded"] == "0" and metadata["message_count"] == 1
    with pytest.raises(TrialBagError, match="no messages"):
        read_trial_bag(path, allow_aborted=True)
