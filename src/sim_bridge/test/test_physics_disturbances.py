"""Disturbances do what was configured: noise statistics, converter steps, torques, friction."""

import math

import numpy as np
import pytest

from sim_bridge.disturbances import (Disturbances, ExternalTorque, JointFriction, MeasurementNoise,
                                     Quantisation)
from sim_bridge.errors import SimulatorInputError
from sim_bridge.physics import ArmSimulator

NO_GRAVITY = (0.0, 0.0, 0.0)


def noisy_sim(seed=3, **noise):
    config = MeasurementNoise(enabled=True, position_std=noise.get("position_std", (1e-3, 2e-3)),
                              velocity_std=noise.get("velocity_std", (0.01, 0.02)), seed=seed)
    return ArmSimulator("oh_1988", gravity=NO_GRAVITY,
                        disturbances=Disturbances(measurement_noise=config))


def collect(sim, steps, command=None):
    measured, true = [], []
    for _ in range(steps):
        if command:
            sim.set_efforts(command)
        state = sim.step()
        measured.append(np.concatenate([state.positions, state.velocities]))
        exact = sim.state(measured=False)
        true.append(np.concatenate([exact.positions, exact.velocities]))
    return np.array(measured), np.array(true)


def test_measurement_noise_has_the_configured_statistics_and_leaves_the_true_state_alone():
    steps = 4000
    with noisy_sim() as sim:
        measured, true = collect(sim, steps)
    assert np.all(true == true[0])  # an arm at rest without gravity stays exactly at rest
    noise = measured - true
    std = np.array([1e-3, 2e-3, 0.01, 0.02])
    assert np.all(np.abs(noise.mean(axis=0)) < 4 * std / math.sqrt(steps))
    np.testing.assert_allclose(noise.std(axis=0), std, rtol=0.05)  # sampling error ~1.1 %
    correlation = np.corrcoef(noise.T)
    assert np.max(np.abs(correlation - np.eye(4))) < 4 / math.sqrt(steps)


def test_noise_repeats_after_reset_and_follows_the_seed():
    with noisy_sim(seed=11) as sim:
        first, _ = collect(sim, 50, {"joint1": 1.0})
        sim.reset()
        second, _ = collect(sim, 50, {"joint1": 1.0})
        sim.reset(seed=12)
        reseeded, _ = collect(sim, 50, {"joint1": 1.0})
    with noisy_sim(seed=12) as other:
        other_seed, _ = collect(other, 50, {"joint1": 1.0})
    assert first.tobytes() == second.tobytes()
    assert reseeded.tobytes() == other_seed.tobytes()
    assert not np.array_equal(first, reseeded)


def test_quantisation_matches_the_1989_resolver_and_tachometer():
    quantisation = Quantisation(enabled=True)
    assert quantisation.position_step == 2 * math.pi / 65536
    assert quantisation.velocity_step == 1.0 / 2048
    with ArmSimulator("deluca_1989", disturbances=Disturbances(quantisation=quantisation)) as sim:
        states = [sim.reset({"joint2": 0.123456789, "joint3": -0.3},
                            {"joint2": 0.4, "joint3": 2.5})]
        trues = [sim.state(measured=False)]
        for _ in range(20):
            sim.set_efforts({"joint2": 30.0, "joint3": -10.0})
            states.append(sim.step())
            trues.append(sim.state(measured=False))
    for state, true in zip(states, trues):
        counts = state.positions / quantisation.position_step
        np.testing.assert_allclose(counts, np.round(counts), atol=1e-6)
        assert np.all(np.abs(state.positions - true.positions)
                      <= quantisation.position_step / 2 + 1e-15)
        ticks = state.velocities / quantisation.velocity_step
        np.testing.assert_allclose(ticks, np.round(ticks), atol=1e-6)
        inside = np.abs(true.velocities) < 1.0
        assert np.all(np.abs(state.velocities - true.velocities)[inside]
                      <= quantisation.velocity_step / 2 + 1e-15)
        # converter full scale
        assert np.all(state.velocities[~inside] == np.sign(true.velocities[~inside]) * 1.0)
    assert trues[0].velocities[1] == 2.5 and states[0].velocities[1] == 1.0


@pytest.mark.parametrize("use_function", [False, True])
def test_external_torque_acts_like_the_same_joint_torque_at_the_same_time(use_function):
    offset, amplitude, frequency, phase = 0.5, 1.0, 2.0, 0.3

    def torque(t):
        return offset + amplitude * math.sin(2 * math.pi * frequency * t + phase)

    config = (ExternalTorque(enabled=True, function=lambda t: {"joint1": torque(t)})
              if use_function else
              ExternalTorque(enabled=True, offset={"joint1": offset},
                             amplitude={"joint1": amplitude},
                             frequency={"joint1": frequency}, phase={"joint1": phase}))
    with ArmSimulator("oh_1988", gravity=NO_GRAVITY,
                      disturbances=Disturbances(external_torque=config)) as sim:
        disturbed, _ = collect(sim, 200)
    with ArmSimulator("oh_1988", gravity=NO_GRAVITY) as sim:
        commanded = []
        for _ in range(200):
            sim.set_efforts({"joint1": torque(sim.time)})
            state = sim.step()
            commanded.append(np.concatenate([state.positions, state.velocities]))
    np.testing.assert_allclose(disturbed, np.array(commanded), rtol=1e-12, atol=1e-15)
    assert np.ptp(disturbed[:, 0]) > 0.1


def friction_sim(model, **extra):
    friction = JointFriction(enabled=True, model=model, coulomb={"joint2": 20.0},
                             static={"joint2": 25.0}, **extra)
    return ArmSimulator("deluca_1989", gravity=NO_GRAVITY, control_period=2.5e-3,
                        disturbances=Disturbances(friction=friction))


def run_joint2(sim, torque, steps):
    velocities, positions = [], []
    for _ in range(steps):
        sim.set_efforts({"joint2": torque})
        state = sim.step()
        velocities.append(state.value("velocities", "joint2"))
        positions.append(state.value("positions", "joint2"))
    return np.array(positions), np.array(velocities)


def test_stick_slip_friction_holds_below_breakaway_slides_at_coulomb_and_stops_in_finite_time():
    inertia, damping, coulomb = 82.5, 130.0, 20.0
    with friction_sim("stick_slip") as sim:
        positions, velocities = run_joint2(sim, 24.0, 200)  # below the 25 N m static level
        # Sticking is exact up to rounding in the joint-space solve (|v| ~ 1e-18 rad/s).
        assert np.all(np.abs(positions) < 1e-14) and np.all(np.abs(velocities) < 1e-12)
        _, velocities = run_joint2(sim, 60.0, 1600)  # 4 s, > 6 time constants J/D
        assert velocities[-1] == pytest.approx((60.0 - coulomb) / damping, rel=5e-3)
        # Released: J v' = -D v - Fc, so v reaches 0 at t = (J/D) ln(1 + v0 D / Fc), then sticks.
        start = velocities[-1]
        _, coasting = run_joint2(sim, 0.0, 600)
    stopped = np.abs(coasting) < 1e-12
    stop_time = (np.argmax(stopped) + 1) * 2.5e-3
    assert stop_time == pytest.approx(inertia / damping * math.log(1 + start * damping / coulomb),
                                      rel=0.02)
    assert np.all(stopped[np.argmax(stopped):])


def test_smooth_friction_is_stable_with_a_steep_tanh_and_creeps_below_coulomb():
    smoothing = 1e-4  # Fc / v_eps = 2e5 N m s/rad: explicit integration would blow up at 2.5 ms
    with friction_sim("smooth", smoothing_velocity=smoothing, stribeck_velocity=1e-3) as sim:
        _, velocities = run_joint2(sim, 10.0, 400)
        assert np.all(np.abs(velocities) < 2 * smoothing)
        _, velocities = run_joint2(sim, 60.0, 1600)
        assert velocities[-1] == pytest.approx((60.0 - 20.0) / 130.0, rel=5e-3)


def test_everything_on_still_repeats_bit_for_bit_after_reset():
    disturbances = Disturbances(
        measurement_noise=MeasurementNoise(enabled=True, position_std=1e-4, velocity_std=1e-3,
                                           seed=5),
        quantisation=Quantisation(enabled=True),
        external_torque=ExternalTorque(enabled=True, amplitude=(5.0, 2.0), frequency=(1.0, 3.0)),
        friction=JointFriction(enabled=True, model="stick_slip", viscous=1.0, coulomb=(8.0, 4.0),
                               static=(10.0, 5.0)))
    rng = np.random.default_rng(1)
    commands = [{"joint2": 40 * rng.standard_normal(), "joint3": 15 * rng.standard_normal()}
                for _ in range(300)]
    with ArmSimulator("deluca_1989", disturbances=disturbances) as sim:
        runs = []
        for _ in range(2):
            sim.reset({"joint2": 0.2, "joint3": -0.1})
            rows = []
            for command in commands:
                sim.set_efforts(command)
                state = sim.step()
                rows.append(np.concatenate([state.positions, state.velocities, state.efforts]))
            runs.append(np.array(rows))
    assert runs[0].tobytes() == runs[1].tobytes()


def test_bad_disturbance_settings_are_rejected():
    with pytest.raises(SimulatorInputError, match="friction.static must be >= friction.coulomb"):
        ArmSimulator("oh_1988", disturbances=Disturbances(
            friction=JointFriction(enabled=True, coulomb=2.0, static=1.0)))
    with pytest.raises(SimulatorInputError, match="friction.model"):
        ArmSimulator("oh_1988", disturbances=Disturbances(
            friction=JointFriction(enabled=True, model="lugre")))
    with pytest.raises(SimulatorInputError, match="position_std: expected a scalar or 2 values"):
        ArmSimulator("oh_1988", disturbances=Disturbances(
            measurement_noise=MeasurementNoise(enabled=True, position_std=(1.0, 2.0, 3.0))))
    with pytest.raises(SimulatorInputError, match="unknown joint"):
        ArmSimulator("oh_1988", disturbances=Disturbances(
            external_torque=ExternalTorque(enabled=True, offset={"joint9": 1.0})))
