"""The whole learning loop over the interfaces of an arm that runs ros2_control, on the 1989 arm:
the controller commands through a forward_command_controller's topic (std_msgs/Float64MultiArray
on effort_controller/commands, in that controller's joints order, here the reverse of the
actuated joints'), the simulator takes it as such a controller does, and publishes joint_states
as a joint_state_broadcaster might. The learner in its own process, the simulator and the
controller composed, as test_learning_over_ros runs the native route (its helpers, reused).

Three 9 s trials of Fig. 5 with alpha = 0.5, per route: the native one (effort_commands), the
forward one with the velocities measured, and the forward one with joint_states in another order
and without velocities (derived by the controller). The error ratio last/first trial, per joint,
is compared with the native route's:

* measured velocities: the same loop bit for bit (a Float64MultiArray carries the same doubles;
  a command counts as sent on arrival, and in lockstep that is the stamp the native command
  carries), so the same ratios and the same memories exactly;
* derived velocities: the PD's damping acts on the backward difference of the positions instead
  of the measured velocity. On this simulator the two are the same but for rounding: one physics
  step per control period, semi-implicit Euler (q_n = q_{n-1} + T qdot_n), so
  (q_n - q_{n-1}) / T is qdot_n to within a few ulps of q over T (about 1e-12 rad/s). The feedback
  effort u' the law learns from differs by that times K_D (about 1e-9 N m), not by zero (the
  velocities were derived), and the ratios agree within RATIO_TOLERANCE. A real arm's velocity
  is another signal (a tachometer, a filtered encoder difference): there the difference is the
  half sample of lag of the backward difference (0.2 ms), which the PD's margins absorb.
"""

import json
import shutil

import numpy as np
import pytest
import yaml

from ilc_core.learning import Action, MemoryStore
from ilc_core.learning.admission import identity_of
from ilc_core.trial_bag import read_trial_bag
from ilc_test_support import PARAMS
from test_learning_over_ros import run_processes

SCENARIO = PARAMS / "deluca_paesano_ulivi_1989.yaml"
TRIALS = 3
OVERRIDES = ["law.alpha.value=0.5"]  # as the native route's test learns
REVERSED = ["joint3", "joint2"]      # the forward controller's joints: not the actuated order
FORWARD = {"command": {"interface": "forward_command_controller",
                       "controller": "effort_controller", "joints": REVERSED}}
BROADCASTER = {"joint_states": {"order": REVERSED, "publish_velocity": False}}
# |ratio / native ratio - 1| per joint with derived velocities: rounding only, on this simulator
# (see the module's docstring), amplified by three trials of learning
RATIO_TOLERANCE = 1e-6
# N m: the largest |u' - native u'| of trial 1, where both play the zero memory: K_D (932 N m s/rad
# for joint2) x the rounding of the difference (1e-12 rad/s)
FEEDBACK_TOLERANCE = 1e-6
_NATIVE = {}  # the native route's figures, measured once for the module


def route_files(directory, simulator=None, controller=None):
    """The scenario file beside the robot's two files with ``simulator`` / ``controller`` added
    to their parameters (ilc run takes the robot's files from the scenario's directory first)."""
    directory.mkdir(parents=True)
    scenario = directory / SCENARIO.name
    shutil.copyfile(SCENARIO, scenario)
    for name, section, extra in (("sim_deluca_1989.yaml", "/**/sim_bridge", simulator),
                                 ("controller_deluca_1989.yaml", "/**/ilc_controller",
                                  controller)):
        document = yaml.safe_load((PARAMS / name).read_text())
        document[section]["ros__parameters"].update(extra or {})
        # through JSON: no object twice in the document, which YAML would write as an alias (rcl
        # refuses those)
        (directory / name).write_text(yaml.safe_dump(json.loads(json.dumps(document))))
    return scenario


def learn(directory, env, simulator=None, controller=None):
    """(ratio last/first trial's rms error per joint, the store, the plan) of a learning run of
    TRIALS trials on the route the files say."""
    scenario_file = route_files(directory / "params", simulator, controller)
    plan, scenario = run_processes(directory / "run", scenario_file, TRIALS, env,
                                   overrides=OVERRIDES)
    store = MemoryStore(plan.store_directory, identity_of(scenario))
    reports = store.reports()
    assert [r.action for r in reports] == [Action.UPDATED] * TRIALS  # every bag admitted
    ratios = {joint: reports[-1].rms()[joint] / reports[0].rms()[joint]
              for joint in scenario.plant.joint_names}
    print(f"{directory.name}: rms per trial "
          f"{[{j: round(v, 6) for j, v in r.rms().items()} for r in reports]}, ratio last/first "
          f"{ {j: round(v, 4) for j, v in ratios.items()} } (exactly {ratios})")
    return ratios, store, plan


def native_figures(tmp_path_factory, env):
    if not _NATIVE:
        ratios, store, plan = learn(tmp_path_factory.mktemp("native"), env)
        record = read_trial_bag(plan.trial_directory / "trial_0001")
        assert record.custom_data["ilc.velocity_source"] == "measured"
        _NATIVE.update(ratios=ratios, memories=[store.memory(store.state.memory_for[k]).values
                                                for k in range(2, TRIALS + 1)],
                       first_trial=record.trial)
    return _NATIVE


@pytest.mark.slow
def test_forward_commands_with_measured_velocities_learn_exactly_as_the_native_route(
        ros_env, tmp_path, tmp_path_factory):
    native = native_figures(tmp_path_factory, ros_env)
    ratios, store, plan = learn(tmp_path / "forward", ros_env, FORWARD, FORWARD)
    assert ratios == native["ratios"]
    for k, values in zip(range(2, TRIALS + 1), native["memories"]):
        np.testing.assert_array_equal(store.memory(store.state.memory_for[k]).values, values)
    assert all(ratio < 0.6 for ratio in ratios.values()), ratios  # and it does learn
    record = read_trial_bag(plan.trial_directory / "trial_0001")
    assert record.custom_data["ilc.velocity_source"] == "measured"
    assert record.trial.velocity is not None


@pytest.mark.slow
def test_a_broadcasters_shuffled_states_without_velocities_learn_as_the_native_route(
        ros_env, tmp_path, tmp_path_factory):
    native = native_figures(tmp_path_factory, ros_env)
    ratios, store, plan = learn(tmp_path / "broadcaster", ros_env, {**FORWARD, **BROADCASTER},
                                FORWARD)
    for joint, ratio in ratios.items():
        assert abs(ratio / native["ratios"][joint] - 1.0) <= RATIO_TOLERANCE, (ratios, native)
        assert ratio < 0.6, ratios
    first = read_trial_bag(plan.trial_directory / "trial_0001").trial
    difference = np.max(np.abs(first.feedback_effort - native["first_trial"].feedback_effort))
    print(f"trial 1: largest |u' - native u'| {difference!r} N m")
    assert 0.0 < difference < FEEDBACK_TOLERANCE  # derived, and equal but for rounding
    for k in range(1, TRIALS + 1):
        record = read_trial_bag(plan.trial_directory / f"trial_{k:04d}")
        # the bag keeps the states as the robot sent them: its order, no velocities, and says
        # the PD's were derived
        assert record.custom_data["ilc.velocity_source"] == "derived"
        assert "backward difference" in record.custom_data["ilc.velocity_derivation"]
        assert record.trial.velocity is None and record.trial.joint_names == ("joint2", "joint3")
        assert np.max(np.abs(record.trial.error)) < 0.35  # the watchdog's bound: never near it
