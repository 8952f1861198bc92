"""The identification trial in the controller, without ROS: the excitation.* parameters (the safe
default amplitude from the effort limit, the errors naming the parameter, run-time changes) and
the trial loop, which applies memory + the excitation on the chosen trials only and records it."""

import pathlib

import numpy as np
import pytest

from ilc_controller.excitation_settings import excitation_of_trial
from ilc_controller.feedback_law import FeedbackLaw
from ilc_controller.feedforward import MemoryChoice
from ilc_controller.node_parameters import PARAMETERS, RUNTIME_SETTABLE
from ilc_controller.settings import build_controller, with_runtime_values
from ilc_controller.trial_loop import TrialLoop
from ilc_core import trajectories
from ilc_core.identification.excitation import (CUSTOM_DATA_KEY, Excitation, ExcitationKind,
                                                excitation_of_recording)
from ilc_core.trial import Memory
from ilc_formats.parameter_files import ParameterError, load_parameter_file

PARAMS = pathlib.Path(__file__).resolve().parents[3] / "params"
# effort, [60, 30] N m
OH = load_parameter_file(PARAMS / "controller_oh_1988.yaml", "ilc_controller")
ELASTIC = load_parameter_file(PARAMS / "controller_deluca_ulivi_1992_elastic.yaml",
                              "ilc_controller")
MULTISINE = {"excitation.kind": "multisine"}


def schedule(base=OH, **overrides):
    return build_controller(dict(base, **MULTISINE,
                                 **{k.replace("__", "."): v for k, v in overrides.items()})
                            ).settings.excitation


def test_by_default_no_trial_is_excited_and_every_key_has_a_value_in_force():
    built = build_controller(OH)
    assert built.settings.excitation is None
    assert built.values["excitation.kind"] == "none" \
        and built.values["excitation.band_hz"] == [0.5, 20.0]
    assert built.values["excitation.period"] == 2.0 and built.values["excitation.seed"] == 1
    assert built.values["excitation.ramp"] == 0.25 and built.values["excitation.amplitude"] == 0.0
    assert built.in_force["excitation.trials"] == [0]   # every trial, once the kind is multisine
    assert {name for name in PARAMETERS.names
            if name.startswith("excitation.")} <= set(RUNTIME_SETTABLE)


def test_the_safe_default_is_2_percent_of_the_effort_limit_or_its_reference_offset_through_kp():
    effort = schedule()
    assert effort.excitation.amplitude == pytest.approx((1.2, 0.6)) and effort.trials == ()
    assert effort.excitation.band_hz == (0.5, 20.0) and effort.excitation.period == 2.0
    # given: as given
    assert schedule(excitation__amplitude=0.5).excitation.amplitude == (0.5, 0.5)
    reference = schedule(ELASTIC, controller__effort_limit=[100.0, 50.0])
    # rad: 2 % / K_P
    assert reference.excitation.amplitude == pytest.approx((2.0 / 24000.0, 1.0 / 5300.0))
    with pytest.raises(ParameterError,
                       match="excitation.amplitude.*effort_limit.*give excitation.amplitude"):
        schedule(ELASTIC)                                 # no effort limit: no safe default
    assert schedule(ELASTIC,
                    excitation__amplitude=[1e-3, 5e-4]).excitation.amplitude == (1e-3, 5e-4)


def test_the_chosen_trials_carry_it_and_0_means_every_trial():
    chosen = schedule(excitation__trials=[3, 2])
    assert chosen.trials == (2, 3)
    assert [excitation_of_trial(chosen, k) is not None
            for k in (1, 2, 3, 4)] == [False, True, True, False]
    every = schedule(excitation__trials=[0])
    assert all(excitation_of_trial(every, k) is not None for k in (1, 2, 7))
    assert schedule(excitation__trials=[]).trials == ()  # a scenario file's [] says the same
    assert build_controller(dict(OH, **{"excitation.trials": [2]})
                            ).in_force["excitation.trials"] == [2]
    assert excitation_of_trial(None, 1) is None


@pytest.mark.parametrize("overrides, problem", [
    ({"excitation.band_hz": [0.5, 250.0]},
     "'excitation.band_hz'.*above the Nyquist frequency 200 Hz"),
    ({"excitation.band_hz": [5.0, 1.0]}, "band must be 0 <= low < high"),
    ({"excitation.band_hz": [1.0]}, "'excitation.band_hz' must be \\[low, high\\]"),
    ({"excitation.band_hz": [0.1, 0.2]},
     "'excitation.band_hz'.*holds no multiple of 1 / excitation.period"),
    ({"excitation.period": 0.0101}, "'excitation.period' 0.0101 s is not a whole number"),
    ({"excitation.amplitude": -1.0}, "'excitation.amplitude' must be >= 0"),
    ({"excitation.amplitude": [1.0, 2.0, 3.0]},
     "'excitation.amplitude' needs one value, or one per joint"),
    ({"excitation.kind": "chirp"}, "'excitation.kind' is 'chirp'"),
    ({"excitation.trials": [0, 2]}, "'excitation.trials'.*\\[0\\] means every trial"),
    ({"excitation.trials": [-1]}, "'excitation.trials' must be >= 0"),
    ({"excitation.seed": -2}, "'excitation.seed' must be >= 0"),
])
def test_bad_values_name_the_parameter(overrides, problem):
    with pytest.raises(ParameterError, match=problem):
        build_controller(dict(dict(OH, **MULTISINE), **overrides))


def test_a_bad_band_is_refused_even_while_the_kind_is_none():
    with pytest.raises(ParameterError, match="Nyquist"):
        build_controller(dict(OH, **{"excitation.band_hz": [0.5, 500.0]}))


def test_set_at_run_time_the_excitation_and_its_default_follow_the_new_values():
    built = build_controller(OH)
    excited = with_runtime_values(built, {"excitation.kind": "multisine",
                                          "excitation.trials": [2]})
    assert excited.settings.excitation.trials == (2,) \
        and excited.in_force["excitation.trials"] == [2]
    limited = with_runtime_values(excited, {"controller.effort_limit": [10.0, 5.0]})
    # 2 % of the new limit
    assert limited.settings.excitation.excitation.amplitude == pytest.approx((0.2, 0.1))
    off = with_runtime_values(limited, {"excitation.kind": "none"})
    assert off.settings.excitation is None
    with pytest.raises(ParameterError, match="no safe default"):
        with_runtime_values(build_controller(ELASTIC), {"excitation.kind": "multisine"})


# ----------------------------------------------------------------------------- the trial loop
JOINTS, PERIOD, N = ("joint1", "joint2"), 2.5e-3, 401


def loop_for(trial_index, excitation_schedule, memory_value=(0.5, -0.25)):
    reference = trajectories.quintic_point_to_point(JOINTS, [0.0, -0.8], [0.2, -0.6], 0.5,
                                                    (N - 1) * PERIOD, PERIOD)
    law = FeedbackLaw("joint_pd", JOINTS, JOINTS, JOINTS, kp=[300.0, 100.0], kd=[28.0, 6.0],
                      effort_limit=[60.0, 30.0])
    memory = Memory(JOINTS, PERIOD, np.tile(memory_value, (N, 1)), trial_index=trial_index)
    return TrialLoop(law, reference, MemoryChoice(memory, "played", "test"), trial_index,
                     excitation=excitation_of_trial(excitation_schedule, trial_index))


def play(loop):
    for n in range(loop.n_samples):
        q = loop.reference.position[n] + 1e-3
        loop.step(n * 2_500_000, list(JOINTS), q.tolist(), [0.0, 0.0])
    return loop.recording(extra_custom_data={"ilc.node": "/ilc_controller"})


def test_the_applied_feedforward_is_memory_plus_the_regenerated_excitation_on_chosen_trials():
    chosen = schedule(excitation__trials=[2], excitation__period=0.5,
                      excitation__band_hz=[2.0, 100.0],
                      excitation__seed=7)
    plain, excited = play(loop_for(1, chosen)), play(loop_for(2, chosen))
    assert CUSTOM_DATA_KEY not in plain.extra_custom_data
    np.testing.assert_array_equal(plain.feedforward, np.tile([0.5, -0.25], (N, 1)))

    recorded = excitation_of_recording(excited.extra_custom_data)
    assert recorded == chosen.excitation \
        and excited.extra_custom_data["ilc.node"] == "/ilc_controller"
    regenerated = Excitation.from_json(
        excited.extra_custom_data[CUSTOM_DATA_KEY]).signal(N, PERIOD)
    # bit for bit
    np.testing.assert_array_equal(excited.feedforward, excited.memory.values + regenerated)
    # the memory alone
    np.testing.assert_array_equal(excited.memory.values, np.tile([0.5, -0.25], (N, 1)))
    assert np.max(np.abs(regenerated), axis=0) == pytest.approx([1.2, 0.6])   # the safe peaks
    # the command is PD + memory + excitation, clipped to the effort limit as always
    np.testing.assert_allclose(excited.command,
                               np.clip(excited.feedback_effort + excited.feedforward,
                                       [-60.0, -30.0], [60.0, 30.0]), rtol=0, atol=1e-12)


def test_a_disabled_excitation_is_not_played_nor_recorded():
    template = loop_for(1, None)
    silent = Excitation(ExcitationKind.MULTISINE, (0.0, 0.0))
    recording = play(TrialLoop(template.law, template.reference, template.choice, 1,
                               excitation=silent))
    assert CUSTOM_DATA_KEY not in recording.extra_custom_data
    np.testing.assert_array_equal(recording.feedforward, np.tile([0.5, -0.25], (N, 1)))
