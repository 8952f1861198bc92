"""The simulator's contract with the ROS node: names, commands, timeouts, limits, resets, files."""

import math
import os
import pathlib
import subprocess
import sys

import numpy as np
import pytest
import yaml

from sim_bridge import urdf_gen
from sim_bridge.errors import SimulatorInputError, UrdfNotFoundError
from sim_bridge.parameters import options_from_parameters, simulator_from_parameters
from sim_bridge.physics import ArmSimulator
from sim_bridge.robots import robot_names

PACKAGE_ROOT = pathlib.Path(__file__).resolve().parents[1]
PARAMS = PACKAGE_ROOT.parents[1] / "params"


def run(sim, commands):
    rows = []
    for command in commands:
        sim.set_efforts(command)
        state = sim.step()
        rows.append(np.concatenate([[state.time], state.positions, state.velocities,
                                    state.efforts]))
    return np.array(rows)


def test_joint_names_in_any_order_give_the_same_motion():
    with ArmSimulator("oh_1988") as sim:
        forward = run(sim, [{"joint1": 1.0, "joint2": -2.0}] * 20)
        sim.reset()
        backward = run(sim, [{"joint2": -2.0, "joint1": 1.0}] * 20)
        sim.reset()
        lists = []
        for _ in range(20):
            sim.set_efforts_by_name(["joint2", "joint1"], [-2.0, 1.0])
            state = sim.step()
            lists.append(np.concatenate([[state.time], state.positions, state.velocities,
                                         state.efforts]))
    assert np.array_equal(forward, backward)
    assert np.array_equal(forward, np.array(lists))
    np.testing.assert_array_equal(forward[-1, 5:7], [1.0, -2.0])  # efforts in joint_names order


@pytest.mark.parametrize("bad, message", [
    ({"joint1": 1.0, "elbow": 2.0}, "unknown joint"),
    ({"joint1": float("nan")}, "non-finite"),
    ({"joint2": float("inf")}, "non-finite"),
])
def test_bad_command_is_rejected_whole_and_the_simulator_keeps_stepping(bad, message):
    with ArmSimulator("oh_1988") as sim:
        sim.set_efforts({"joint1": 3.0, "joint2": 1.0})
        with pytest.raises(SimulatorInputError, match=message):
            sim.set_efforts(bad)
        state = sim.step()
        np.testing.assert_array_equal(state.efforts, [3.0, 1.0])  # the earlier command, untouched
        assert state.time == pytest.approx(sim.time_step)
        assert np.all(np.isfinite(state.positions))


def test_elastic_arm_refuses_torque_on_a_passive_link_joint():
    with ArmSimulator("deluca_ulivi_1992_elastic") as sim:
        with pytest.raises(SimulatorInputError, match="passive link joints"):
            sim.set_efforts({"joint1": 10.0})
        assert sim.actuated_joint_names == ("motor1", "motor2")


def test_mismatched_lists_and_duplicates_are_rejected():
    with ArmSimulator("oh_1988") as sim:
        with pytest.raises(SimulatorInputError, match="2 names but 1 values"):
            sim.set_efforts_by_name(["joint1", "joint2"], [1.0])
        with pytest.raises(SimulatorInputError, match="twice"):
            sim.set_efforts_by_name(["joint1", "joint1"], [1.0, 2.0])


def test_command_older_than_timeout_drops_to_zero_effort():
    with ArmSimulator("oh_1988", command_timeout=3 * 2.5e-3) as sim:
        sim.set_efforts({"joint1": 5.0, "joint2": 2.0})
        applied = [sim.step().efforts.copy() for _ in range(5)]
        # Ages at the start of steps 0..4 are 0, 1, 2, 3, 4 periods; 3 is still in time.
        for k in range(4):
            np.testing.assert_array_equal(applied[k], [5.0, 2.0])
        np.testing.assert_array_equal(applied[4], [0.0, 0.0])
        assert sim.state().timed_out == ("joint1", "joint2")
        sim.set_efforts({"joint2": 1.0})  # a fresh command revives only that joint
        state = sim.step()
        np.testing.assert_array_equal(state.efforts, [0.0, 1.0])
        assert state.timed_out == ("joint1",)
        # A command stamped long ago is stale on arrival.
        sim.set_efforts({"joint1": 7.0}, stamp=sim.time - 1.0)
        np.testing.assert_array_equal(sim.step().efforts, [0.0, 1.0])


def test_torque_limits_saturate_and_are_reported():
    with ArmSimulator("oh_1988", effort_limits={"joint1": 10.0, "joint2": 4.0}) as sim:
        assert sim.effort_limits == {"joint1": 10.0, "joint2": 4.0}
        sim.set_efforts({"joint1": 1e6, "joint2": -9.0})
        state = sim.step()
        np.testing.assert_array_equal(state.efforts, [10.0, -4.0])
        assert state.saturated == ("joint1", "joint2")
        sim.reset()
        clipped = run(sim, [{"joint1": 1e6, "joint2": -9.0}] * 10)
        sim.reset()
        exact = run(sim, [{"joint1": 10.0, "joint2": -4.0}] * 10)
        assert np.array_equal(clipped, exact)
    with ArmSimulator("oh_1988") as sim:  # limits from the URDF effort attribute
        assert sim.effort_limits == {"joint1": 60.0, "joint2": 30.0}


@pytest.mark.parametrize("robot",
                         ["oh_1988", "deluca_1989", "deluca_ulivi_1992_elastic", "kuka_iiwa"])
def test_reset_reproduces_trajectories_bit_for_bit(robot):
    rng = np.random.default_rng(7)
    with ArmSimulator(robot, control_period=2.5e-3, substeps=2) as sim:
        names = sim.actuated_joint_names
        limits = np.array([sim.effort_limits[n] for n in names])
        commands = [dict(zip(names, 0.05 * limits * rng.standard_normal(len(names))))
                    for _ in range(150)]
        start = {name: 0.1 for name in sim.link_joint_names}
        sim.reset(start)
        first = run(sim, commands)
        sim.reset(start, velocities={sim.joint_names[0]: 0.5})  # a different trial in between
        run(sim, commands[:50])
        sim.reset(start)
        second = run(sim, commands)
    with ArmSimulator(robot, control_period=2.5e-3, substeps=2) as other:
        other.reset(start)
        third = run(other, commands)
    assert first.tobytes() == second.tobytes()
    assert first.tobytes() == third.tobytes()
    assert np.ptp(first[:, 1]) > 1e-4  # the arm moved


def test_reset_sets_the_requested_state_exactly():
    with ArmSimulator("kuka_iiwa") as sim:
        positions = np.linspace(-0.6, 0.6, 7)
        velocities = np.linspace(0.1, 0.7, 7)
        state = sim.reset(positions, velocities)
        assert state.time == 0.0
        assert np.array_equal(state.positions, positions)
        assert np.array_equal(state.velocities, velocities)
        with pytest.raises(SimulatorInputError, match="expected 7 values"):
            sim.reset([0.0, 1.0])
        with pytest.raises(SimulatorInputError, match="unknown joint"):
            sim.reset({"wrist": 0.0})


def test_bad_urdf_path_names_the_path():
    with pytest.raises(UrdfNotFoundError, match="/no/such/arm.urdf"):
        ArmSimulator("/no/such/arm.urdf")
    with pytest.raises(SimulatorInputError, match="unknown robot 'puma'"):
        ArmSimulator("puma")


def test_unloadable_urdf_reports_the_parser_message(tmp_path):
    broken = tmp_path / "broken.urdf"
    broken.write_text('<robot name="x"><link name="a"/><joint name="j" type="revolute">'
                      '<parent link="a"/><child link="b"/></joint></robot>')
    with pytest.raises(SimulatorInputError, match="broken.urdf.*does not specify limits"):
        ArmSimulator(str(broken))


def test_bad_options_are_rejected():
    with pytest.raises(SimulatorInputError, match="control_period"):
        ArmSimulator("oh_1988", control_period=0.0)
    with pytest.raises(SimulatorInputError, match="substeps"):
        ArmSimulator("oh_1988", substeps=0)
    with pytest.raises(SimulatorInputError, match="unknown simulator option"):
        ArmSimulator("oh_1988", time_stepp=0.01)
    with pytest.raises(SimulatorInputError, match="fixed_base"):
        ArmSimulator("oh_1988", fixed_base=False)
    with pytest.raises(SimulatorInputError, match="gravity"):
        ArmSimulator("oh_1988", gravity=(0.0, float("nan"), -9.81))


def test_context_manager_disconnects_the_client_and_clients_are_separate():
    with ArmSimulator("oh_1988") as first, ArmSimulator("oh_1988") as second:
        assert first._client != second._client
        first.set_efforts({"joint1": 5.0})
        first.step()
        assert second.state().positions[0] == 0.0  # first's motion does not leak into second
    assert first.closed and second.closed
    with pytest.raises(SimulatorInputError, match="closed"):
        first.step()


def test_import_prints_nothing():
    code = ("import sim_bridge.physics as m; "
            "s = m.ArmSimulator('kuka_iiwa'); s.step(); s.close()")
    # the package from this source tree, as pytest.ini's pythonpath gives it to the tests
    path = os.pathsep.join(filter(None, [str(PACKAGE_ROOT), os.environ.get("PYTHONPATH")]))
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                            timeout=60, env=dict(os.environ, PYTHONPATH=path))
    assert result.returncode == 0, result.stderr
    assert result.stdout == ""
    assert "pybullet build time" not in result.stderr


def test_robot_info_describes_the_robot():
    with ArmSimulator("deluca_1989") as sim:
        info = sim.robot_info()
    assert info["robot"] == "deluca_1989"
    assert info["joint_names"] == ["joint2", "joint3"]
    assert info["control_period"] == 400e-6
    assert info["viscous_damping"] == {"joint2": 130.0, "joint3": 100.0}
    assert info["gravity_compensation_fraction"] == 0.9
    assert pathlib.Path(info["urdf"]).is_file()


def test_shipped_urdf_files_are_what_the_generator_writes():
    for filename, builder in urdf_gen.GENERATED_FILES.items():
        assert (PACKAGE_ROOT / "urdf" / filename).read_text() == builder(), filename


@pytest.mark.parametrize("robot", robot_names())
def test_parameter_file_builds_its_robot(robot):
    document = yaml.safe_load((PARAMS / f"sim_{robot}.yaml").read_text())
    parameters = document["/**/sim_bridge"]["ros__parameters"]
    simulator, node = simulator_from_parameters(document)
    with simulator:
        assert simulator.spec.name == robot
        assert list(simulator.joint_names) == parameters["joint_names"]
        assert list(simulator.effort_limits.values()) == parameters["effort_limits"]
        assert simulator.time_step == parameters["control_period"]
        assert node["stepping_mode"] in ("lockstep", "realtime")
        assert not any(simulator.robot_info()["disturbances"].values())
        simulator.step()
    # The flat dotted names a node gets from rclpy work the same way.
    flat = {"robot": robot, "disturbances.friction.enabled": True,
            "disturbances.friction.coulomb": 1.0}
    options, _ = options_from_parameters(flat)
    assert options.disturbances.friction.enabled and options.disturbances.friction.coulomb == 1.0


def test_parameters_with_typos_or_wrong_joint_lists_fail_loudly():
    with pytest.raises(SimulatorInputError, match="unknown sim_bridge parameter"):
        options_from_parameters({"robot": "oh_1988", "controll_period": 0.01})
    with pytest.raises(SimulatorInputError, match="does not match"):
        simulator_from_parameters({"robot": "oh_1988", "joint_names": ["joint2", "joint1"]})
    with pytest.raises(SimulatorInputError, match="stepping_mode"):
        options_from_parameters({"robot": "oh_1988", "stepping_mode": "fast"})
    options, _ = options_from_parameters({"robot": "oh_1988", "command_timeout": 0.0})
    assert math.isinf(options.command_timeout)
