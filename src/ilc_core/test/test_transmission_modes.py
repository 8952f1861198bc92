"""Transmission modes: the loop with a mode inside it, the numpy arm with a compliant drive
against an independent integration, the parameters, and `ilc analyze --set` with them."""

import json
import pathlib

import numpy as np
import pytest
import scipy.integrate

from ilc_core import systems, trajectories
from ilc_core.cli import main
from ilc_core.models.arm_1989 import Arm1989, Arm1989Parameters
from ilc_core.models.transmission import (TransmissionChain, TransmissionMode,
                                          closed_loop_with_transmission)
from ilc_core.scenario import load_scenario
from ilc_core.simulation import Arm1989Loop, simulate_trial_record
from ilc_core.trial import ILCInputError, Memory
from ilc_formats.parameter_files import ParameterError

PARAMS = pathlib.Path(__file__).resolve().parents[3] / "params"
J, D, KP, KD = 82.5, 130.0, 22.7 * 45.7, 20.4 * 45.7   # joint 2 of Table 1, torque gains
CHAIN = TransmissionChain((TransmissionMode(30.0, 0.05), TransmissionMode(80.0, 0.2)))


def test_the_loop_with_modes_is_c_p_h_over_one_plus_c_p_h():
    num, den = closed_loop_with_transmission(J, D, KP, KD, CHAIN)
    s = 2j * np.pi * np.array([0.5, 5.0, 29.0, 31.0, 120.0])
    c, p = KD * s + KP, 1.0 / (J * s ** 2 + D * s)
    h = np.prod([(2 * np.pi * m.frequency_hz) ** 2
                 / (s ** 2 + 2 * m.damping * 2 * np.pi * m.frequency_hz * s
                    + (2 * np.pi * m.frequency_hz) ** 2) for m in CHAIN.modes], axis=0)
    np.testing.assert_allclose(
        systems.TransferFunction(num, den).frequency_response(s.imag / (2 * np.pi)),
        c * p * h / (1 + c * p * h), rtol=1e-10)
    for rigid, empty in zip(Arm1989().closed_loop_transfer(0),
                            Arm1989().closed_loop_transfer(0, transmission=TransmissionChain())):
        np.testing.assert_array_equal(rigid, empty)   # no modes: eq. (16) itself


def test_the_compliant_arm_matches_an_independent_integration():
    """0.3 s of the 1989 reference and a random memory on the arm with two modes in each drive,
    sampled PD held over each 400 us period, against solve_ivp of the continuous dynamics."""
    arm = Arm1989(Arm1989Parameters(transmission=CHAIN))
    loop = Arm1989Loop(arm)
    reference = trajectories.quintic_point_to_point(arm.joint_names, [0.0, 0.1], [0.3, -0.2], 0.25,
                                                    0.3, 4e-4)
    memory = Memory(arm.joint_names, 4e-4,
                    np.random.default_rng(1).standard_normal((reference.n_samples, 2)) * 20.0)
    record = simulate_trial_record(loop, reference, memory)
    chain_a, chain_b, chain_c = CHAIN.state_space()
    kp, kd = arm.parameters.kp, arm.parameters.kd

    def derivatives(_, state, joint, command):
        qdot, modes = state[1], state[2:]   # the position enters only through the command
        return np.r_[qdot, (chain_c @ modes - arm.damping[joint] * qdot) / arm.inertia[joint],
                     chain_a @ modes + chain_b * command]

    for joint in range(2):
        state = np.r_[reference.position[0, joint], 0.0, np.zeros(chain_a.shape[0])]
        positions = []
        for k in range(reference.n_samples):
            positions.append(state[0])
            command = (kp[joint] * (reference.position[k, joint] - state[0])
                       + kd[joint] * (reference.velocity[k, joint] - state[1])
                       + memory.values[k, joint])
            state = scipy.integrate.solve_ivp(derivatives, (0.0, 4e-4), state,
                                              args=(joint, command), rtol=1e-11, atol=1e-13,
                                              method="DOP853").y[:, -1]
        np.testing.assert_allclose(record.trial.position[:, joint], positions, atol=1e-9)


def test_a_compliant_drive_is_refused_where_it_is_not_simulated():
    with pytest.raises(ILCInputError, match="linear arm"):
        Arm1989Loop(Arm1989(Arm1989Parameters(transmission=CHAIN, coulomb_friction=(1.0, 1.0))))
    with pytest.raises(ILCInputError, match="sampled PD"):
        Arm1989Loop(Arm1989(Arm1989Parameters(transmission=CHAIN)), feedback_timing="continuous")
    with pytest.raises(ILCInputError, match="damping must be positive"):
        TransmissionMode(30.0, 0.0)


@pytest.mark.parametrize("files, overrides, message", [
    (["deluca_paesano_ulivi_1989.yaml"], ["certificate.unmodelled_modes.frequency_hz=[30.0, 40.0]",
                                          "certificate.unmodelled_modes.damping=[0.05]"],
     "2 values, damping 1"),
    (["deluca_paesano_ulivi_1989.yaml"], ["plant.unmodelled_modes.frequency_hz=[30.0]",
                                          "plant.unmodelled_modes.damping=[-0.1]"],
     "plant.unmodelled_modes"),
    (["kavli_1992.yaml"], ["certificate.unmodelled_modes.frequency_hz=[3.0]",
                           "certificate.unmodelled_modes.damping=[0.05]"],
     "kavli_ar4_servo has none"),
    (["deluca_paesano_ulivi_1989.yaml"], ["plant.unmodelled_modes.frequency_hz=[30.0]",
                                          "plant.unmodelled_modes.damping=[0.05]",
                                          "controller.effort_limit=400.0"],
     "linear arm"),
])
def test_bad_mode_parameters_are_refused_naming_them(files, overrides, message):
    with pytest.raises(ParameterError, match=message):
        load_scenario([PARAMS / name for name in files], overrides)


def test_analyze_takes_the_modes_from_the_command_line(capsys):
    status = main(["analyze", str(PARAMS / "deluca_paesano_ulivi_1989.yaml"), "--json",
                   "--set", "certificate.unmodelled_modes.frequency_hz=[30.0]",
                   "--set", "certificate.unmodelled_modes.damping=[0.05]"])
    report = json.loads(capsys.readouterr().out)
    assert status == 0
    joint3 = {entry["model"]: entry for entry in report["joints"] if entry["name"] == "joint3"}
    mode = joint3["nominal with 30 Hz mode (zeta 0.05)"]
    assert mode["verdict"] == "may_diverge" and mode["max_contraction"] > 1.0
    assert mode["refined_peaks"][-1]["frequency_hz"] == pytest.approx(30.1265, abs=1e-4)
    assert (report["grid"]["kinds"]["dft"] == 22501 // 2 + 1
            and report["grid"]["kinds"]["resonance"] > 0)
