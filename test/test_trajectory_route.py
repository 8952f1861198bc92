"""The trajectory route: a position-controlled arm behind a joint_trajectory_controller (JTC),
learned on its reference. Three processes: the learner, the simulator in its
joint_trajectory_controller mode (a stand-in for JTC and the arm's own position servo, realtime)
and ilc_controller's trajectory_trials runner, which each trial asks for mu, resets the arm,
sends q_d + mu as one JointTrajectory and records joint_states onto the reference's grid.

On the Oh-Bien-Suh 1988 two-link arm and De Luca & Ulivi's 1992 elastic arm the error falls
(last / first rms per joint below RATIO_BOUND_1988 / _1992), and the ratio is compared with the
native route on the same arm with the same law (the effort-commanding controller, lockstep, the
memory on its position reference: for 1988 a joint PD with the servo's gains and no model, for
1992 the paper's motor PD), within RATIO_TOLERANCE. They differ because the loops do: the
stand-in servo runs every step on a setpoint sampled one period ahead and interpolated by cubics
between points 10 ms apart, damps relative to the setpoint's velocity (the paper's motor PD
damps the motor's velocity alone), has no gravity model, and each trial starts settled at
q_d(0) + mu(0) instead of at the reset state. The bags hold the JointTrajectory sent, whose
points are q_d + mu of the memory the learner served for that trial.
"""

from __future__ import annotations

import pathlib

import numpy as np
import pytest
import yaml
from rosbags.highlevel import AnyReader

from ilc_bringup.processes import Children, ProcessSpec
from ilc_core.learning import MemoryStore
from ilc_core.learning.admission import identity_of
from ilc_core.scenario import merge_parameters, scenario_from_parameters
from ilc_core.trial_bag import JOINT_TRAJECTORY, read_trial_bag, typestore
from ilc_formats.parameter_files import load_parameter_file, nest
from ilc_test_support import PARAMS, wait_until
from test_learning_over_ros import learned, run_processes

# Trials per arm, and the bound on the last / first rms error per joint after them (measured
# on the trajectory route: 1988 0.0051 and 0.026, 1992 0.030 and 0.030, both at their floor)
TRIALS_1988, RATIO_BOUND_1988 = 5, 0.1
TRIALS_1992, RATIO_BOUND_1992 = 5, 0.1
# |trajectory route's ratio - native route's| per joint, absolute (see the module's docstring;
# measured: 1988 0.005 and 0.015, 1992 0.001 and 0.010)
RATIO_TOLERANCE = 0.05
POINT_PERIOD = 0.01


def write_parameters(path: pathlib.Path, node: str, flat: dict) -> pathlib.Path:
    path.write_text(yaml.safe_dump({f"/**/{node}": {"ros__parameters": nest(flat)}}))
    return path


def trajectory_route(directory: pathlib.Path, scenario_file, robot: str, runner_file, trials,
                     env, runner_settings=None):
    """(store directory, trial directory, scenario) of a run of ``trials`` trials;
    ``runner_settings``: more of the runner's parameters (flat)."""
    params, store, bags = (directory / "params", directory / "store", directory / "trials")
    params.mkdir(parents=True)
    flat = merge_parameters([scenario_file], [])
    scenario = scenario_from_parameters(flat, str(scenario_file))
    learner = write_parameters(params / "learner.yaml", "ilc_learner", dict(
        flat, **{"store.directory": str(store), "trial.directory": str(bags),
                 "service.wait_timeout": 600.0}))
    runner = write_parameters(params / "run.yaml", "ilc_trajectory_trials", {
        "trial.count": trials, "trial.directory": str(bags), "trial.start_delay": 0.5,
        "learner.fallback": "wait", "learner.timeout": 600.0, "watchdog.state_timeout": 5.0,
        **(runner_settings or {})})
    files = lambda *paths: [a for p in paths for a in ("--params-file", str(p))]  # noqa: E731
    specs = [ProcessSpec("learner", "ilc_learner", "learner", files(learner)),
             ProcessSpec("simulator", "sim_bridge", "simulator",
                         files(PARAMS / f"sim_{robot}.yaml", PARAMS / f"sim_{robot}_jtc.yaml")),
             ProcessSpec("trajectory_trials", "ilc_controller", "trajectory_trials",
                         files(runner_file, runner))]
    with Children(directory / "logs", env) as children:
        for spec in specs:
            children.start(spec)
        wait_until(lambda: len(learned(store)) >= trials, 900, f"{trials} learned trials",
                   processes=list(children.running.values()))
    return store, bags, scenario


def ratios(store_directory, scenario) -> dict:
    reports = MemoryStore(store_directory, identity_of(scenario)).reports()
    rms = {joint: [r.rms()[joint] for r in reports] for joint in scenario.plant.joint_names}
    return {joint: values[-1] / values[0] for joint, values in rms.items()}, rms


def check_bags(store_directory, bags, scenario, trials):
    """Each trial's bag: the memory the learner served for it, and the JointTrajectory sent,
    whose points are q_d + that memory every POINT_PERIOD."""
    store = MemoryStore(store_directory, identity_of(scenario))
    reference = scenario.plant.reference.position
    step = int(round(POINT_PERIOD / scenario.plant.sample_period))
    for k in range(1, trials + 1):
        path = bags / f"trial_{k:04d}"
        record = read_trial_bag(path)
        served = store.memory(store.state.memory_for[k])
        assert record.memory.trial_index == served.trial_index
        np.testing.assert_array_equal(record.memory.values, served.values)
        with AnyReader([path], default_typestore=typestore()) as reader:
            connections = [c for c in reader.connections if c.msgtype == JOINT_TRAJECTORY]
            assert [c.topic for c in connections] == [
                "/joint_trajectory_controller/joint_trajectory"]
            (connection, _, raw), = reader.messages(connections=connections)
            sent = reader.deserialize(raw, JOINT_TRAJECTORY)
        assert list(sent.joint_names) == list(scenario.plant.joint_names)
        np.testing.assert_allclose([list(p.positions) for p in sent.points],
                                   (reference + served.values)[::step], atol=1e-12)
        start = sent.header.stamp.sec * 10**9 + sent.header.stamp.nanosec
        assert start > 0 and int(record.custom_data["ilc.n_recorded"]) == len(reference)


def native_servo_files(directory: pathlib.Path, robot: str, scenario_file) -> list:
    """The native route with the trajectory route's loop: the controller's file of ``robot`` with
    the servo's gains, no model, the memory on the position reference (a robot of its own name,
    so that ilc run's plan finds these files)."""
    directory.mkdir(parents=True)
    servo = load_parameter_file(PARAMS / f"sim_{robot}_jtc.yaml", "sim_bridge")
    controller = load_parameter_file(PARAMS / f"controller_{robot}.yaml", "ilc_controller")
    controller.update({"controller.type": "joint_pd", "controller.kp": servo["servo.kp"],
                       "controller.kd": servo["servo.kd"],
                       "controller.injection": "position_reference",
                       "controller.gravity_compensation": "none"})
    controller.pop("controller.gravity_model", None)
    write_parameters(directory / f"controller_{robot}_servo.yaml", "ilc_controller", controller)
    (directory / f"sim_{robot}_servo.yaml").write_text(
        (PARAMS / f"sim_{robot}.yaml").read_text())
    scenario = directory / pathlib.Path(scenario_file).name
    text = pathlib.Path(scenario_file).read_text()
    scenario.write_text(text.replace("    scenario:\n",
                                     f"    scenario:\n      robot: {robot}_servo\n", 1))
    return [scenario]


def compare(name, jtc, native, bound):
    print(f"{name}: last/first rms per joint, trajectory route {jtc}, native route {native}")
    for joint, ratio in jtc.items():
        assert ratio < bound, (joint, jtc)
        assert abs(ratio - native[joint]) < RATIO_TOLERANCE, (joint, jtc, native)


@pytest.mark.slow
def test_the_trajectory_route_learns_the_1988_two_link_arm(ros_env, tmp_path):
    scenario_file = PARAMS / "oh_bien_suh_1988_two_link_jtc.yaml"
    store, bags, scenario = trajectory_route(tmp_path / "jtc", scenario_file, "oh_1988",
                                             PARAMS / "trajectory_trials_oh_1988.yaml",
                                             TRIALS_1988, ros_env)
    jtc, rms = ratios(store, scenario)
    print("trajectory route rms per trial:", rms)
    check_bags(store, bags, scenario, TRIALS_1988)
    files = native_servo_files(tmp_path / "native_files", "oh_1988", scenario_file)
    plan, native_scenario = run_processes(tmp_path / "native", files, TRIALS_1988, ros_env)
    native, native_rms = ratios(plan.store_directory, native_scenario)
    print("native route rms per trial:", native_rms)
    compare("oh_1988", jtc, native, RATIO_BOUND_1988)


@pytest.mark.slow
def test_the_trajectory_route_learns_the_1992_elastic_arm(ros_env, tmp_path):
    scenario_file = PARAMS / "deluca_ulivi_1992_jtc.yaml"
    store, bags, scenario = trajectory_route(
        tmp_path / "jtc", scenario_file, "deluca_ulivi_1992_elastic",
        PARAMS / "trajectory_trials_deluca_ulivi_1992_elastic.yaml", TRIALS_1992, ros_env)
    jtc, rms = ratios(store, scenario)
    print("trajectory route rms per trial:", rms)
    check_bags(store, bags, scenario, TRIALS_1992)
    # the native route: the paper's motor PD (with its gravity terms, damping the motor's
    # velocity) from params/controller_deluca_ulivi_1992_elastic.yaml, and the same law
    native_file = tmp_path / "deluca_ulivi_1992_jtc_native.yaml"
    text = scenario_file.read_text()
    assert "      servo: position_servo" in text
    text = text.replace("      servo: position_servo", "      servo: paper")
    native_file.write_text(text.replace(
        "    scenario:\n", "    scenario:\n      robot: deluca_ulivi_1992_elastic\n", 1))
    plan, native_scenario = run_processes(tmp_path / "native", [native_file], TRIALS_1992,
                                          ros_env)
    native, native_rms = ratios(plan.store_directory, native_scenario)
    print("native route rms per trial:", native_rms)
    compare("deluca_ulivi_1992_elastic", jtc, native, RATIO_BOUND_1992)


@pytest.mark.slow
def test_a_real_arms_reset_a_move_sent_to_the_jtc_then_settled(ros_env, tmp_path):
    """reset.mode trajectory, as on an arm without a reset service: before each trial a move
    back to the start, then the wait until it settles (within 20 mrad: the stand-in's servo has
    no gravity model and sags up to about 10 mrad at joint1 while it holds)."""
    trials = 3
    store, bags, scenario = trajectory_route(
        tmp_path / "jtc", PARAMS / "oh_bien_suh_1988_two_link_jtc.yaml", "oh_1988",
        PARAMS / "trajectory_trials_oh_1988.yaml", trials, ros_env,
        {"reset.mode": "trajectory", "reset.tolerance": 0.02, "reset.move_duration": 1.0})
    jtc, rms = ratios(store, scenario)
    print("reset by a move: rms per trial:", rms)
    check_bags(store, bags, scenario, trials)
    assert all(ratio < RATIO_BOUND_1988 for ratio in jtc.values()), jtc
    log = (tmp_path / "jtc" / "logs" / "trajectory_trials.log").read_text()
    assert "reset: trajectory" in log and "aborted" not in log
