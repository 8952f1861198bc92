"""The per-step paths the node runs on: serialized JointState bytes (against rclpy's own
serialization) and the physics core's fast paths (against its full checks and LAPACK)."""

import math
import struct

import numpy as np
import pytest
from rclpy.serialization import deserialize_message, serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from ilc_formats.joint_state_cdr import CdrFormatError, JointStateReader, JointStateWriter
from ilc_formats.stamps import serialized_clock, split_seconds
from ilc_ros.joint_states import EffortCommandEncoder
from sim_bridge.dynamics import solve
from sim_bridge.errors import SimulatorInputError
from sim_bridge.physics import ArmSimulator


@pytest.mark.parametrize("names, sizes", [
    (["joint1", "joint2"], (2, 2, 2)),
    (["joint1", "joint2", "motor1", "motor2"], (4, 4, 4)),
    (["a", "bb", "ccc", "dddd", "eeeee", "lbr_iiwa_joint_7"], (6, 0, 6)),  # every string padding
    (["motor1"], (0, 0, 1)),
])
def test_written_bytes_are_the_joint_state_rclpy_reads(names, sizes):
    writer = JointStateWriter(names, sizes)
    rng = np.random.default_rng(len(names))
    arrays = [rng.standard_normal(size) for size in sizes]
    for stamp in ((0, 0), (12, 999_999_999), (-3, 5)):
        message = deserialize_message(writer.write(*stamp, *arrays), JointState)
        assert (message.header.stamp.sec, message.header.stamp.nanosec) == stamp
        assert message.header.frame_id == "" and list(message.name) == names
        for field, values in zip(("position", "velocity", "effort"), arrays):
            assert list(getattr(message, field)) == values.tolist()
    with pytest.raises(ValueError, match=f"expected {sizes[0]} values"):
        writer.write(0, 0, np.zeros(sizes[0] + 1), *arrays[1:])


@pytest.mark.parametrize("frame_id", ["", "b", "base_link", "abc"])
def test_read_gives_what_rclpy_serialized_with_any_frame_id_and_array_sizes(frame_id):
    reader = JointStateReader()
    for names, position, velocity, effort in ((["joint2", "joint1"], [], [], [1.5, -2.0]),
                                              (["joint2", "joint1"], [0.1], [], [1.5, -2.0]),
                                              (["j"], [0.1], [0.2], [0.3]),
                                              ([], [], [], [])):
        message = JointState(name=names, position=position, velocity=velocity, effort=effort)
        message.header.frame_id = frame_id
        message.header.stamp.sec, message.header.stamp.nanosec = 7, 123
        for _ in range(2):  # the second time from the kept layout
            stamp, read_names, arrays = reader.read(serialize_message(message))
            assert stamp == (7, 123) and read_names == names
            assert [list(a) for a in arrays] == [position, velocity, effort]


def test_read_handles_big_endian_and_rejects_bytes_that_are_no_joint_state():
    # Big endian by hand: stamp 1 s 2 ns, frame "", names ["j1"], position [], velocity [],
    # effort [4.0].
    data = (b"\x00\x00\x00\x00" + struct.pack(">iI", 1, 2) + struct.pack(">I", 1) + b"\x00"
            + b"\x00" * 3
            + struct.pack(">I", 1) + struct.pack(">I", 3) + b"j1\x00" + b"\x00"
            # effort at 40: 8-aligned
            + struct.pack(">I", 0) + struct.pack(">I", 0) + struct.pack(">I", 1)
            + struct.pack(">d", 4.0))
    assert JointStateReader().read(data) == ((1, 2), ["j1"], [(), (), (4.0,)])
    # the double at bytes 52-59
    good = serialize_message(JointState(name=["joint1"], effort=[1.0]))
    for bad in (good[:56], good[:30], b"\x07\x01\x00\x00" + good[4:], b"\x00\x01\x00\x00"):
        with pytest.raises(CdrFormatError):
            JointStateReader().read(bad)


def test_clock_and_command_bytes_deserialize_to_the_values_given():
    assert split_seconds(0.1 + 0.2) == (0, 300_000_000) and split_seconds(2.9999999999) == (3, 0)
    clock = deserialize_message(serialized_clock(12.0004), Clock).clock
    assert (clock.sec, clock.nanosec) == (12, 400_000)
    command = deserialize_message(
        EffortCommandEncoder(["joint2", "joint1"]).encode((3, 4), [1.0, -2.5]), JointState)
    assert list(command.name) == ["joint2", "joint1"] and list(command.effort) == [1.0, -2.5]
    assert list(command.position) == [] and (command.header.stamp.sec,
                                             command.header.stamp.nanosec) == (3, 4)


def test_known_names_fast_path_still_rejects_bad_values_whole():
    with ArmSimulator("oh_1988") as sim:
        sim.set_efforts_by_name(["joint2", "joint1"], [1.0, 2.0])  # validated once, then kept
        for efforts, problem in (([math.nan, 0.0], "non-finite"), ([1.0], "2 names but 1 values"),
                                 (["x", 1.0], "numbers")):
            with pytest.raises(SimulatorInputError, match=problem):
                sim.set_efforts_by_name(["joint2", "joint1"], efforts)
        with pytest.raises(SimulatorInputError, match="finite time"):
            sim.set_efforts_by_name(("joint2", "joint1"), [5.0, 5.0], stamp=math.inf)
        state = sim.step()
        assert state.efforts.tolist() == [2.0, 1.0]  # nothing of the rejected calls applied
        sim.set_efforts_by_name(("joint2", "joint1"), [3.0, 4.0])  # a tuple hits the same entry
        assert sim.step().efforts.tolist() == [4.0, 3.0]


def test_samples_stay_as_they_were_after_later_steps_and_cannot_be_edited():
    with ArmSimulator("oh_1988") as sim:
        sim.set_efforts_by_name(["joint1", "joint2"], [5.0, -5.0])
        first = sim.step()
        kept = [first.positions.copy(), first.velocities.copy(), first.efforts.copy()]
        for _ in range(5):
            sim.set_efforts_by_name(["joint1", "joint2"], [-5.0, 5.0])
            sim.step()
        for array, copy in zip((first.positions, first.velocities, first.efforts), kept):
            np.testing.assert_array_equal(array, copy)
            with pytest.raises(ValueError):
                array[0] = 1.0


def test_two_by_two_solve_matches_lapack():
    rng = np.random.default_rng(3)
    for _ in range(200):
        factor = rng.standard_normal((2, 2))
        matrix = factor @ factor.T + np.diag(rng.uniform(0.1, 100.0, 2))  # like M(q) + armature
        vector = rng.standard_normal(2) * 100
        np.testing.assert_allclose(solve(matrix, vector), np.linalg.solve(matrix, vector),
                                   rtol=1e-12, atol=1e-12 * np.abs(vector).max())
    matrix3 = np.diag([1.0, 2.0, 4.0])
    np.testing.assert_array_equal(solve(matrix3, np.array([1.0, 1.0, 1.0])), [1.0, 0.5, 0.25])
