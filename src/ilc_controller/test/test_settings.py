"""The controller's parameters: one table with no paper in its defaults, every reference type of
the papers and a user's own file, the gains of Table 1 from the parameter file, the values in
force of every entry, the entries of the configured model and reference only, and clear errors."""

import math
import pathlib

import numpy as np
import pytest

from ilc_controller.feedback_law import ControllerType
from ilc_controller.node_parameters import (PARAMETERS, LearnerFallback, ResetMode,
                                            configuration_table, ignored_message)
from ilc_controller.settings import build_controller, controller_table
from ilc_core.models import terms
from ilc_formats.parameter_files import ParameterError, load_parameter_file
from ilc_formats.parameter_table import FROM_NODE

PARAMS = pathlib.Path(__file__).resolve().parents[3] / "params"
ROBOTS = ("deluca_1989", "oh_1988", "deluca_ulivi_1992_elastic", "kuka_iiwa")
BASE = {"joints": ["joint2", "joint3"], "sample_period": 0.0004,
        "reference.type": "deluca_1989_fig5",
        "controller.kp": [100.0, 50.0], "controller.kd": [10.0, 5.0]}


def robot_file(robot):
    return load_parameter_file(PARAMS / f"controller_{robot}.yaml", "ilc_controller")


def build(**overrides):
    return build_controller(dict(BASE, **{key.replace("__", "."): value
                                          for key, value in overrides.items()}))


@pytest.mark.parametrize("missing", ["joints", "sample_period", "reference.type"])
def test_a_controller_without_its_robot_stops_naming_what_is_missing(missing):
    given = {key: value for key, value in BASE.items() if key != missing}
    with pytest.raises(ParameterError, match=f"parameter '{missing}' is required"):
        build_controller(given)


def test_a_controller_without_gains_names_both_ways_to_give_them():
    given = {key: value for key, value in BASE.items() if not key.startswith("controller.k")}
    with pytest.raises(ParameterError,
                       match="give controller.kp and controller.kd .* or controller.kp_amp"):
        build_controller(given)
    with pytest.raises(ParameterError, match="'controller.kd' is required with 'controller.kp'"):
        build_controller(dict(given, **{"controller.kp": 1.0}))


def test_the_1989_file_gives_table_1_gains_in_force_in_n_m_per_rad_and_the_fig5_trial():
    built = build_controller(robot_file("deluca_1989"))
    np.testing.assert_allclose(built.law._pd.kp, [22.7 * 45.7, 47.2 * 27.5])
    np.testing.assert_allclose(built.law._pd.kd, [20.4 * 45.7, 12.3 * 27.5])
    assert built.in_force["controller.kp"] == [22.7 * 45.7, 47.2 * 27.5]
    fig5 = built.reference
    assert fig5.n_samples == 22501 and fig5.position[0] == pytest.approx([-80 * math.pi / 180] * 2)
    np.testing.assert_array_equal(fig5.position,
                                  build(reference__type="deluca_1989_fig5").reference.position)


@pytest.mark.parametrize("robot", ROBOTS)
def test_every_robot_file_gives_everything_and_every_from_node_entry_gets_a_value_in_force(robot):
    built = build_controller(robot_file(robot))
    # the table of its configuration: PARAMETERS and the entries of its model and reference
    from_node = {spec.name for spec in built.table if spec.default is FROM_NODE}
    assert set(built.in_force) == from_node
    for name, value in built.in_force.items():
        built.table[name].check(value)  # a concrete value of the entry's type, never None or []
    assert pathlib.Path(built.in_force["trial.directory"]).is_absolute()


@pytest.mark.parametrize("robot", ROBOTS)
def test_the_values_in_force_given_back_build_the_same_controller(robot):
    first = build_controller(robot_file(robot))
    again = build_controller(dict(first.values, **first.in_force))
    assert again.in_force == first.in_force and again.settings.kp == first.settings.kp
    np.testing.assert_array_equal(again.reference.position, first.reference.position)
    np.testing.assert_array_equal(again.reference.velocity, first.reference.velocity)
    assert again.reference.description == first.reference.description
    import dataclasses
    # (an array: compared apart)
    same = lambda s: dataclasses.replace(s, max_position_error=None)  # noqa: E731
    assert same(again.settings) == same(first.settings)
    np.testing.assert_array_equal(again.settings.max_position_error,
                                  first.settings.max_position_error)


def test_reference_keys_the_type_does_not_use_are_not_the_nodes_and_used_defaults_are_resolved():
    kavli = build(joints=["a", "b"], sample_period=0.01, reference__type="kavli_1992",
                  reference__scale=[1e-5, 0.0], reference__offset=0.1, controller__kp=1.0,
                  controller__kd=0.1)
    assert kavli.in_force["reference.delay"] == 0.5 \
        and kavli.in_force["reference.final_hold"] == 0.0
    assert kavli.in_force["reference.offset"] == [0.1, 0.1]
    assert "reference.start" not in kavli.table
    trapezoid = build(reference__type="back_and_forth_trapezoid", reference__unit="deg",
                      reference__start=-80.0,
                      reference__travel=[160.0, 160.0], reference__max_velocity=[50.0, 50.0],
                      reference__max_acceleration=[40.0, 50.0], reference__final_hold=0.1)
    assert trapezoid.in_force["reference.start"] == [-80.0, -80.0] \
        and trapezoid.in_force["reference.dwell"] == 0.0
    assert "reference.move_time" not in trapezoid.table
    assert trapezoid.in_force["reference.scale"] == [1.0, 1.0]
    # the same Fig. 5
    np.testing.assert_array_equal(trapezoid.reference.position, build().reference.position)


def test_each_papers_reference_and_the_generic_builders():
    quintic = build(joints=["joint1", "joint2"], sample_period=0.0025, reference__type="quintic",
                    reference__start=[0.0, 0.0], reference__final=[1.0, 1.0],
                    reference__move_time=1.0,
                    reference__duration=1.5).reference
    assert quintic.n_samples == 601 and quintic.position[400] == pytest.approx([1.0, 1.0])
    cubic = build(joints=["joint1", "joint2"], sample_period=0.0025,
                  reference__type="oh_1988_eq28").reference
    assert cubic.position[-1] == pytest.approx([5 / 6, -5 / 3])
    kavli = build(joints=["a", "b"], sample_period=0.01, reference__type="kavli_1992",
                  reference__delay=0.5,
                  reference__scale=[1e-5, 0.0], reference__offset=[0.1, 0.2]).reference
    assert kavli.n_samples == 301
    np.testing.assert_allclose(kavli.position[[0, 125, 300]],
                               [[0.085, 0.2], [0.485, 0.2], [0.085, 0.2]])
    np.testing.assert_allclose(kavli.velocity[:, 0],
                               1e-5 * np.gradient(kavli.position[:, 0] / 1e-5, 0.01),
                               atol=2e-3)


def test_a_users_csv_trajectory_is_resampled_on_the_control_period(tmp_path):
    path = tmp_path / "task.csv"
    path.write_text("time,joint3,joint2\n0,0,0\n0.5,0.1,-0.1\n1.0,0.2,-0.2\n")
    user = build(reference__type="csv", reference__path=str(path)).reference
    assert user.joint_names == ("joint2", "joint3") and user.n_samples == 2501
    np.testing.assert_allclose(user.position[-1], [-0.2, 0.2])
    with pytest.raises(ParameterError,
                       match="'reference.path' is required with reference.type 'csv'"):
        build(reference__type="csv")


def test_no_limit_is_inf_and_limits_are_per_joint():
    unlimited = build()
    assert unlimited.settings.effort_limit_or_none is None \
        and unlimited.settings.max_position_error is None
    limited = build(controller__effort_limit=[457.0, math.inf], watchdog__max_position_error=0.35)
    assert limited.law.effort_limit.tolist() == [457.0, math.inf]
    np.testing.assert_array_equal(limited.settings.max_position_error, [0.35, 0.35])


def test_bad_settings_name_the_parameter():
    with pytest.raises(ParameterError, match="deluca_1989_fig5 is for joints"):
        build(joints=["joint1", "joint2"])
    with pytest.raises(ParameterError, match="watchdog.max_position_error"):
        build(watchdog__max_position_error=[-1.0])
    with pytest.raises(ParameterError, match="watchdog.max_position_error"):
        build(watchdog__max_position_error=0.0)
    with pytest.raises(ParameterError, match="controller.kp.*one per joint"):
        build(controller__kp=[1.0, 2.0, 3.0])
    with pytest.raises(ParameterError, match="learner.fallback"):
        build(learner__fallback="guess")
    with pytest.raises(ParameterError, match="motor_pd"):
        build(controller__type="motor_pd", joints=["a", "b", "c"], controller__kp=1.0,
              controller__kd=1.0,
              reference__type="oh_1988_eq28", plant__a=[1.0] * 8, plant__stiffness=[1.0, 1.0])
    with pytest.raises(ParameterError, match="plant.a"):
        build(controller__type="motor_pd", joints=["joint1", "joint2"],
              reference__type="oh_1988_eq28",
              sample_period=0.0025)
    with pytest.raises(ParameterError, match="gravity_model.mass1"):
        build(controller__gravity_compensation="two_link_1988", joints=["joint1", "joint2"],
              reference__type="oh_1988_eq28", sample_period=0.0025)


def test_the_table_holds_no_paper_every_model_and_reference_key_comes_with_its_configuration():
    assert not [
        name
        for name in PARAMETERS.names
        if name.startswith(("plant.", "controller.gravity_model."))
    ]
    assert (
        set(PARAMETERS.names) & {"reference.start", "reference.delay", "reference.path"} == set()
    )
    oh, elastic = (
        build_controller(robot_file("oh_1988")),
        build_controller(robot_file("deluca_ulivi_1992_elastic")),
    )
    assert {"controller.gravity_model.mass1", "controller.gravity_model.gravity"} <= set(
        oh.table.names
    )
    assert not [name for name in oh.table.names if name.startswith(("plant.", "reference.start"))]
    assert {"plant.a", "plant.stiffness", "plant.gravity_scale", "reference.final"} <= set(
        elastic.table.names
    )
    assert "controller.gravity_model.mass1" not in elastic.table
    own = configuration_table({"reference.type": "csv", "controller.gravity_compensation": "none"})
    assert own.names == ("reference.path",)


def test_a_key_of_another_configuration_is_left_out_and_named_with_the_configuration_using_it():
    given = dict(
        BASE, **{"plant.a": [1.0] * 8, "reference.move_time": 1.0, "controller.gravty": 1.0}
    )
    built = build_controller(given)
    assert "plant.a" not in built.values and "reference.move_time" not in built.values
    message = ignored_message(built.table.unknown(given), built.values)
    assert "plant.a (of controller.gravity_compensation elastic_arm_1992)" in message
    assert "reference.move_time (of reference.type quintic)" in message
    assert "not ilc_controller's: ['controller.gravty']" in message


def test_the_motor_pd_needs_an_elastic_model_and_a_model_refuses_another_robot_by_name():
    elastic = robot_file("deluca_ulivi_1992_elastic")
    without = {
        key: value for key, value in elastic.items() if key != "controller.gravity_compensation"
    }
    with pytest.raises(
        ParameterError, match="motor_pd needs .* elastic_arm_1992 .plant.a, plant.stiffness"
    ):
        build_controller(without)
    with pytest.raises(ParameterError, match="elastic_arm_1992 is a two-link arm"):
        build_controller(
            dict(
                elastic,
                joints=["a", "b", "c"],
                actuated_joints=["m1", "m2", "m3"],
                **{
                    "controller.fed_back_joints": ["m1", "m2", "m3"],
                    "reference.start": 0.0,
                    "reference.final": 1.0,
                    "controller.kp": 1.0,
                    "controller.kd": 1.0,
                },
            )
        )
    with pytest.raises(
        ParameterError, match="'controller.gravity_compensation' is 'two_link_1989'"
    ):
        build(controller__gravity_compensation="two_link_1989")


def test_a_new_robots_model_is_a_registered_term_and_a_parameter_file():
    def spring(values, joints):
        return terms.ModelTerms(lambda q: -values["robot.spring"] * np.asarray(q))

    term = terms.register(
        terms.ModelTerm(
            "test_spring",
            "a spring per joint",
            (
                terms.ParameterSpec(
                    "robot.spring", terms.REQUIRED, "N m/rad", type=terms.ParameterType.DOUBLE
                ),
            ),
            spring,
        )
    )
    try:
        built = build(controller__gravity_compensation="test_spring", robot__spring=2.0)
        assert "robot.spring" in built.table and built.values["robot.spring"] == 2.0
        np.testing.assert_allclose(built.law._pd.gravity(np.array([0.1, -0.2])), [-0.2, 0.4])
        with pytest.raises(ParameterError, match="'robot.spring' is required"):
            build(controller__gravity_compensation="test_spring")
    finally:
        del terms.MODEL_TERMS[term.name]


def test_the_modes_are_enums_equal_to_their_strings():
    s = build(reset__mode="move", learner__fallback="zero").settings
    assert s.controller_type is ControllerType.JOINT_PD and s.controller_type == "joint_pd"
    assert (
        s.reset_mode is ResetMode.MOVE and s.reset_mode == "move" and f"{s.reset_mode}" == "move"
    )
    assert s.learner_fallback is LearnerFallback.ZERO and str(s.learner_fallback) == "zero"
    assert controller_table(build().values).names == build().table.names
