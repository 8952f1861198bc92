"""The per-step savings of the state callback path keep what it does: the joints are indexed once
per names object (and again when another comes), non-finite states still abort, and the effort
command encoder writes the very bytes of the general JointStateWriter."""

import math

import numpy as np
import pytest

from ilc_controller import trial_loop
from ilc_controller.feedback_law import FeedbackLaw
from ilc_controller.feedforward import zero_memory
from ilc_controller.trial_loop import TrialAborted, TrialLoop
from ilc_core import trajectories
from ilc_formats.joint_state_cdr import JointStateWriter
from ilc_ros.joint_states import EffortCommandEncoder

JOINTS = ("joint1", "joint2")
PERIOD, PERIOD_NS = 2.5e-3, 2_500_000


def make_loop(n=41):
    reference = trajectories.quintic_point_to_point(JOINTS, [0.0, -0.8], [0.2, -0.6], 0.08,
                                                    (n - 1) * PERIOD, PERIOD)
    law = FeedbackLaw("joint_pd", JOINTS, JOINTS, JOINTS, kp=[300.0, 100.0], kd=[28.0, 6.0])
    return TrialLoop(law, reference, zero_memory(JOINTS, PERIOD, reference.n_samples, "effort",
                                                 1, "none", "test"), 1)


def test_the_joints_are_indexed_once_per_names_object_and_again_for_another(monkeypatch):
    calls = []
    real = trial_loop.joint_indices
    monkeypatch.setattr(trial_loop, "joint_indices",
                        lambda law, names: calls.append(list(names)) or real(law, names))
    loop, names = make_loop(), ["joint1", "joint2"]  # a reader hands out one object per layout
    for n in range(3):
        loop.step(n * PERIOD_NS, names, loop.reference.position[n].tolist(), [0.0, 0.0])
    assert calls == [["joint1", "joint2"]]
    q = loop.reference.position[3] + [0.01, 0.0]
    command = loop.step(3 * PERIOD_NS, ["joint2", "joint1"], [q[1], q[0]], [0.0, 0.0])
    assert calls[-1] == ["joint2", "joint1"]
    same_order = make_loop()
    for n in range(3):
        same_order.step(n * PERIOD_NS, names, same_order.reference.position[n].tolist(),
                        [0.0, 0.0])
    # each joint found where it is now: the command of the same state in the first order
    assert command.tobytes() == same_order.step(3 * PERIOD_NS, names, q.tolist(),
                                                [0.0, 0.0]).tobytes()


@pytest.mark.parametrize("field", ["position", "velocity"])
def test_a_state_that_is_not_finite_still_aborts_and_releases(field):
    loop, names = make_loop(), list(JOINTS)
    positions, velocities = [0.0, -0.8], [0.0, 0.0]
    (positions if field == "position" else velocities)[1] = math.inf
    with pytest.raises(TrialAborted, match="non-finite") as raised:
        loop.step(0, names, positions, velocities)
    assert raised.value.release


@pytest.mark.parametrize("joints", [1, 2, 7])
def test_the_effort_command_encoder_writes_the_bytes_of_the_general_writer(joints):
    names = [f"joint{i}" for i in range(joints)]
    encoder, general = EffortCommandEncoder(names), JointStateWriter(names, (0, 0, joints))
    rng = np.random.default_rng(joints)
    for _ in range(200):
        efforts = rng.normal(size=joints) * 10.0 ** rng.integers(-6, 6)
        stamp = (int(rng.integers(0, 2 ** 31 - 1)), int(rng.integers(0, 10 ** 9)))
        assert encoder.encode(stamp, efforts) == general.write(*stamp, (), (), efforts)
    assert encoder.encode((1, 2), [-0.0] * joints) == general.write(1, 2, (), (), [-0.0] * joints)
    with pytest.raises(ValueError, match=f"expected {joints} efforts, got {joints + 1}"):
        encoder.encode((0, 0), np.zeros(joints + 1))
