"""The controller's parameters: every reference type of the papers and a user's own file, the gains
of Table 1, and clear errors."""

import math

import numpy as np
import pytest

from ilc_controller.settings import (PARAMETERS, UNSET_TYPES, feedback_law_from_parameters,
                                     reference_from_parameters, settings_from_parameters)
from ilc_formats.parameter_files import ParameterError


def flat(**overrides):
    values = {k: v for k, (v, _) in PARAMETERS.items() if not (isinstance(v, str) and v in UNSET_TYPES)}
    values.update({key.replace("__", "."): value for key, value in overrides.items()})
    return values


def reference(**overrides):
    parameters = flat(**overrides)
    return reference_from_parameters(parameters, settings_from_parameters(parameters))


def test_the_defaults_are_the_1989_arm_with_table_1_gains_and_the_fig5_trial():
    parameters = flat()
    settings = settings_from_parameters(parameters)
    law = feedback_law_from_parameters(parameters, settings)
    np.testing.assert_allclose(law._pd.kp, [22.7 * 45.7, 47.2 * 27.5])
    np.testing.assert_allclose(law._pd.kd, [20.4 * 45.7, 12.3 * 27.5])
    fig5 = reference_from_parameters(parameters, settings)
    assert fig5.n_samples == 22501 and fig5.position[0] == pytest.approx([-80 * math.pi / 180] * 2)


def test_each_papers_reference_and_the_generic_builders():
    trapezoid = reference(reference__type="back_and_forth_trapezoid", reference__unit="deg",
                          reference__start=[-80.0, -80.0], reference__travel=[160.0, 160.0],
                          reference__max_velocity=[50.0, 50.0], reference__max_acceleration=[40.0, 50.0],
                          reference__final_hold=0.1)
    np.testing.assert_array_equal(trapezoid.position, reference().position)  # the same Fig. 5
    quintic = reference(joints=["joint1", "joint2"], sample_period=0.0025, reference__type="quintic",
                        reference__start=[0.0, 0.0], reference__final=[1.0, 1.0], reference__move_time=1.0,
                        reference__duration=1.5)
    assert quintic.n_samples == 601 and quintic.position[400] == pytest.approx([1.0, 1.0])
    cubic = reference(joints=["joint1", "joint2"], sample_period=0.0025, reference__type="oh_1988_eq28")
    assert cubic.position[-1] == pytest.approx([5 / 6, -5 / 3])
    kavli = reference(joints=["a", "b"], sample_period=0.01, reference__type="kavli_1992", reference__delay=0.5,
                      reference__scale=[1e-5, 0.0], reference__offset=[0.1, 0.2])
    assert kavli.n_samples == 301
    np.testing.assert_allclose(kavli.position[[0, 125, 300]], [[0.085, 0.2], [0.485, 0.2], [0.085, 0.2]])
    np.testing.assert_allclose(kavli.velocity[:, 0], 1e-5 * np.gradient(kavli.position[:, 0] / 1e-5, 0.01),
                               atol=2e-3)


def test_a_users_csv_trajectory_is_resampled_on_the_control_period(tmp_path):
    path = tmp_path / "task.csv"
    path.write_text("time,joint3,joint2\n0,0,0\n0.5,0.1,-0.1\n1.0,0.2,-0.2\n")
    user = reference(reference__type="csv", reference__path=str(path))
    assert user.joint_names == ("joint2", "joint3") and user.n_samples == 2501
    np.testing.assert_allclose(user.position[-1], [-0.2, 0.2])


def test_bad_settings_name_the_parameter():
    with pytest.raises(ParameterError, match="deluca_1989_fig5 is for joints"):
        reference(joints=["joint1", "joint2"])
    with pytest.raises(ParameterError, match="watchdog.max_position_error"):
        settings_from_parameters(flat(watchdog__max_position_error=[-1.0]))
    with pytest.raises(ParameterError, match="motor_pd"):
        parameters = flat(controller__type="motor_pd", joints=["a", "b", "c"], controller__kp=1.0,
                          controller__kd=1.0, plant__a=[1.0] * 8, plant__stiffness=[1.0, 1.0])
        feedback_law_from_parameters(parameters, settings_from_parameters(parameters))
