"""The true arm differs from Table 1: inertia and damping factors on the 1989 arm (issue 13).

The simulated joints must behave as J' q'' + D' q' = u with J' = s_J J, D' = s_D D, which is
checked the way test_physics_dynamics.py checks the nominal arm (first-step acceleration,
least-squares identification from a torque step) and against the engine's numpy model
(ilc_core.models.arm_1989) with the scaled J and D.
"""

import pathlib

import numpy as np
import pytest
import yaml

from sim_bridge.errors import SimulatorInputError
from sim_bridge.parameters import options_from_parameters, simulator_from_parameters
from sim_bridge.perturbation import Perturbation
from sim_bridge.physics import ArmSimulator

TABLE1_J = np.array([82.5, 26.0])     # kg m^2, joints 2 and 3
TABLE1_D = np.array([130.0, 100.0])   # N m s/rad
INERTIA_SCALE, DAMPING_SCALE = 1.3, 0.8
PERTURBED = Perturbation(inertia_scale=INERTIA_SCALE, damping_scale=DAMPING_SCALE)
STEP_TORQUE = np.array([26.0, 20.0])  # N m on joint2, joint3: well inside the effort limits
PARAMS = pathlib.Path(__file__).resolve().parents[3] / "params"


def arm_1989_model(inertia, damping):
    """The engine's per-joint model J q'' + D q' = u (exact zero-order hold over 400 us)."""
    arm_1989 = pytest.importorskip("ilc_core.models.arm_1989")
    return arm_1989.Arm1989(arm_1989.Arm1989Parameters(inertia=tuple(inertia),
                                                       damping=tuple(damping)))


def model_response(model, torque, steps):
    state = np.zeros(4)
    states = [state]
    for _ in range(steps):
        state = model.step(state, torque)
        states.append(state)
    states = np.array(states)
    return states[:, :2], states[:, 2:]


def simulated_response(sim, torque, steps):
    efforts = dict(zip(sim.joint_names, torque))
    positions, velocities = ([sim.state(measured=False).positions],
                             [sim.state(measured=False).velocities])
    for _ in range(steps):
        sim.set_efforts(efforts)
        state = sim.step()
        positions.append(state.positions)
        velocities.append(state.velocities)
    return np.array(positions), np.array(velocities)


def relative_error(actual, expected):
    """Per joint: the largest deviation over the run relative to the largest value of
    ``expected``."""
    return np.max(np.abs(actual - expected), axis=0) / np.max(np.abs(expected), axis=0)


@pytest.mark.parametrize("joint, index", [("joint2", 0), ("joint3", 1)])
def test_first_step_acceleration_is_torque_over_the_scaled_J(joint, index):
    with ArmSimulator("deluca_1989", gravity=(0.0, 0.0, 0.0), perturbation=PERTURBED) as sim:
        sim.set_efforts({joint: 40.0})
        acceleration = sim.step().value("velocities", joint) / sim.time_step
    # the same tolerance as the nominal arm's check in test_physics_dynamics.py
    assert acceleration == pytest.approx(40.0 / (INERTIA_SCALE * TABLE1_J[index]), rel=2e-3)
    assert acceleration != pytest.approx(40.0 / TABLE1_J[index], rel=0.1)


@pytest.mark.parametrize("joint, index, seconds", [("joint2", 0, 1.3), ("joint3", 1, 0.8)])
def test_step_response_identifies_the_scaled_J_and_D(joint, index, seconds):
    """Least squares on qdd = u / J - (D / J) qd, gravity and its 90 % compensation on, as for
    Table 1."""
    with ArmSimulator("deluca_1989", perturbation=PERTURBED) as sim:
        steps = int(round(seconds / sim.time_step))
        torque = np.where(np.arange(2) == index, STEP_TORQUE, 0.0)
        _, velocities = simulated_response(sim, torque, steps)
        period = sim.time_step
    rate = velocities[:, index]
    regressors = np.column_stack([np.ones(steps), rate[:-1]])
    (intercept, slope), *_ = np.linalg.lstsq(regressors, np.diff(rate) / period, rcond=None)
    inertia = STEP_TORQUE[index] / intercept
    damping = -slope * inertia
    assert inertia == pytest.approx(INERTIA_SCALE * TABLE1_J[index], rel=0.03)
    assert damping == pytest.approx(DAMPING_SCALE * TABLE1_D[index], rel=0.03)
    assert inertia / TABLE1_J[index] > 1.2 and damping / TABLE1_D[index] < 0.85  # not Table 1


@pytest.mark.parametrize("gravity", [(0.0, 0.0, 0.0), (0.0, 0.0, -9.81)],
                         ids=["no_gravity", "gravity"])
def test_open_loop_torque_step_follows_the_arm_1989_model_with_scaled_J_and_D(gravity):
    # 0.8 s at 400 us: the joints reach 75 % (joint2) and 85 % (joint3) of their final speed
    steps = 2000
    perturbed = arm_1989_model(INERTIA_SCALE * TABLE1_J, DAMPING_SCALE * TABLE1_D)
    nominal = arm_1989_model(TABLE1_J, TABLE1_D)
    with ArmSimulator("deluca_1989", gravity=gravity, perturbation=PERTURBED) as sim:
        positions, velocities = simulated_response(sim, STEP_TORQUE, steps)
    model_q, model_qd = model_response(perturbed, STEP_TORQUE, steps)
    nominal_q, nominal_qd = model_response(nominal, STEP_TORQUE, steps)
    # 3 %: the tolerance of the J and D identification of the nominal arm (the link coupling and,
    # with gravity, the 10 % residual gravity the decoupled model leaves out; seen: < 0.6 %)
    assert np.all(relative_error(velocities, model_qd) < 0.03)
    assert np.all(relative_error(positions, model_q) < 0.03)
    # ... and the Table 1 model is clearly not this arm
    assert np.all(relative_error(velocities, nominal_qd) > 0.08)
    assert np.all(relative_error(velocities, nominal_qd)
                  > 10 * relative_error(velocities, model_qd))


def test_the_perturbed_parameter_file_makes_each_joint_its_own_J_and_D():
    """params/sim_deluca_1989.yaml then params/sim_deluca_1989_perturbed.yaml, as given to the
    node."""
    nominal = yaml.safe_load(
        (PARAMS / "sim_deluca_1989.yaml").read_text())["/**/sim_bridge"]["ros__parameters"]
    variant = yaml.safe_load((PARAMS / "sim_deluca_1989_perturbed.yaml").read_text())
    change = variant["/**/sim_bridge"]["ros__parameters"]
    assert set(change) == {"perturbation"}
    assert nominal["perturbation"] == {"inertia_scale": 1.0, "damping_scale": 1.0}
    inertia_scale, damping_scale = (change["perturbation"]["inertia_scale"],
                                    change["perturbation"]["damping_scale"])
    assert (inertia_scale, damping_scale) == ([1.3, 0.75], [0.8, 1.25])
    simulator, _ = simulator_from_parameters({**nominal, **change})
    steps = 1500
    with simulator as sim:
        info = sim.robot_info()
        positions, velocities = simulated_response(sim, STEP_TORQUE, steps)
    expected_j, expected_d = TABLE1_J * inertia_scale, TABLE1_D * damping_scale
    assert list(info["joint_inertia"].values()) == pytest.approx(expected_j.tolist(), rel=1e-12)
    assert list(info["viscous_damping"].values()) == pytest.approx(expected_d.tolist(), rel=1e-12)
    assert info["perturbation"] == {"inertia_scale": {"joint2": 1.3, "joint3": 0.75},
                                    "damping_scale": {"joint2": 0.8, "joint3": 1.25}}
    model_q, model_qd = model_response(arm_1989_model(expected_j, expected_d), STEP_TORQUE, steps)
    assert np.all(relative_error(velocities, model_qd) < 0.03)
    assert np.all(relative_error(positions, model_q) < 0.03)


def test_default_factors_are_the_nominal_arm_bit_for_bit():
    with ArmSimulator("deluca_1989") as plain, \
            ArmSimulator("deluca_1989", perturbation=Perturbation(1.0, [1.0, 1.0])) as unit:
        assert not plain.perturbation.active and not unit.perturbation.active
        assert plain.robot_info()["joint_inertia"] == {"joint2": 82.5, "joint3": 26.0}
        for sim in (plain, unit):
            sim.reset()
        a = simulated_response(plain, STEP_TORQUE, 200)
        b = simulated_response(unit, STEP_TORQUE, 200)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])


def test_a_mapping_names_joints_and_the_others_stay_nominal():
    with ArmSimulator("deluca_1989",
                      perturbation=Perturbation(inertia_scale={"joint3": 2.0})) as sim:
        info = sim.robot_info()
    assert info["joint_inertia"] == pytest.approx({"joint2": 82.5, "joint3": 52.0})
    assert info["viscous_damping"] == {"joint2": 130.0, "joint3": 100.0}


@pytest.mark.parametrize("field", ["inertia_scale", "damping_scale"])
@pytest.mark.parametrize("value, problem", [
    (0.0, "must be > 0"), (-1.3, "must be > 0"), ([1.3, -0.5], "must be > 0"),
    (float("nan"), "must be > 0"),
    ([1.3, 0.8, 1.0], "expected one number or 2 numbers"),
    ([1.3], "expected one number or 2 numbers"),
    ("big", "must be a number"), (True, "not a number"), ({"joint4": 1.1}, "unknown joint"),
])
def test_bad_factors_are_refused_naming_the_parameter(field, value, problem):
    with pytest.raises(SimulatorInputError, match=problem) as caught:
        ArmSimulator("deluca_1989", perturbation=Perturbation(**{field: value}))
    assert f"perturbation.{field}" in str(caught.value)


@pytest.mark.parametrize("key, value", [("perturbation.inertia_scale", 0.0),
                                        ("perturbation.damping_scale", [0.8, 1.0, 1.0])])
def test_bad_factors_in_ros_parameters_are_refused_naming_the_parameter(key, value):
    # the keys are known ...
    options, _ = options_from_parameters({"robot": "deluca_1989", key: value})
    with pytest.raises(SimulatorInputError, match=key.replace(".", r"\.")):
        # ... the values are checked
        simulator_from_parameters({"robot": "deluca_1989", key: value})
    assert options.perturbation == Perturbation(**{key.split(".")[1]: value
                                                   if not isinstance(value, list)
                                                   else tuple(value)})


def test_an_inertia_factor_too_small_for_the_links_own_inertia_is_refused():
    # joint2's links alone have ~1.5 kg m^2 about its axis: 1 % of Table 1's 82.5 is below that
    with pytest.raises(SimulatorInputError,
                       match=r"perturbation\.inertia_scale 0\.01 is too small"):
        ArmSimulator("deluca_1989", perturbation=Perturbation(inertia_scale=0.01))


def test_robots_without_a_stated_J_take_a_damping_factor_but_refuse_an_inertia_factor():
    with pytest.raises(SimulatorInputError,
                       match=r"perturbation\.inertia_scale: robot oh_1988 states no"):
        ArmSimulator("oh_1988", perturbation=Perturbation(inertia_scale=1.1))
    with ArmSimulator("kuka_iiwa", perturbation=Perturbation(damping_scale=2.0)) as sim:
        damping = sim.robot_info()["viscous_damping"]
    assert set(damping.values()) == {1.0}  # the URDF's 0.5 N m s/rad, doubled
