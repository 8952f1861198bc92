"""The registry of model terms a feedback law compensates with: the papers' models, their own
parameters, the controller's joint order, and a new robot's term."""

import numpy as np
import pytest

from ilc_core.models.elastic_1992 import ElasticArm1992
from ilc_core.models.terms import (
    MODEL_TERMS,
    ModelTerm,
    ModelTerms,
    in_joint_order,
    model_term,
    register,
)
from ilc_core.models.two_link_1988 import MODELED_PARAMETERS, TwoLinkArm1988
from ilc_formats.parameter_files import ParameterError
from ilc_formats.parameter_table import REQUIRED, ParameterSpec, ParameterType

TABLE_I = {
    "controller.gravity_model.mass1": 1.8,
    "controller.gravity_model.mass2": 2.2,
    "controller.gravity_model.length": 0.45,
}
ELASTIC = {
    "plant.a": [11.743, 2.7, 2.4817, 70.656, 23.296, 0.1456, 189.17, 52.928],
    "plant.stiffness": [29800.0, 14210.0],
}


def test_the_papers_terms_are_registered_with_the_parameters_they_read():
    assert {"two_link_1988", "elastic_arm_1992"} <= set(MODEL_TERMS)
    assert model_term("two_link_1988").keys == (
        "controller.gravity_model.mass1",
        "controller.gravity_model.mass2",
        "controller.gravity_model.length",
        "controller.gravity_model.gravity",
    )
    assert model_term("elastic_arm_1992").keys == (
        "plant.a",
        "plant.stiffness",
        "plant.gravity_scale",
    )
    assert (
        model_term("elastic_arm_1992").gives_stiffness
        and not model_term("two_link_1988").gives_stiffness
    )
    with pytest.raises(
        ParameterError, match="no model term 'two_link_1989'; registered: .*two_link_1988"
    ):
        model_term("two_link_1989")


def test_two_link_1988_is_g_of_eq_27_in_the_controllers_joint_order():
    arm = TwoLinkArm1988(MODELED_PARAMETERS)
    q = np.array([0.3, -0.7])
    terms = model_term("two_link_1988").build(TABLE_I, ("joint1", "joint2"))
    np.testing.assert_allclose(terms.gravity(q), arm.gravity(q), rtol=1e-12)
    assert terms.stiffness is None
    swapped = model_term("two_link_1988").build(TABLE_I, ("joint2", "joint1"))
    np.testing.assert_allclose(swapped.gravity(q[::-1]), arm.gravity(q)[::-1], rtol=1e-12)
    renamed = model_term("two_link_1988").build(TABLE_I, ("shoulder", "elbow"))  # by position
    np.testing.assert_allclose(renamed.gravity(q), arm.gravity(q), rtol=1e-12)


def test_elastic_arm_1992_gives_e1_and_the_stiffness_and_its_defaults_fill_in():
    terms = model_term("elastic_arm_1992").build(ELASTIC, ("joint1", "joint2"))
    arm = ElasticArm1992()
    q = np.array([0.4, 0.1])
    np.testing.assert_allclose(
        terms.gravity(q), arm.gravity(q), rtol=1e-12
    )  # gravity_scale 1 by default
    np.testing.assert_array_equal(terms.stiffness, [29800.0, 14210.0])
    half = model_term("elastic_arm_1992").build(
        dict(ELASTIC, **{"plant.gravity_scale": 0.5}), ("a", "b")
    )
    np.testing.assert_allclose(half.gravity(q), 0.5 * arm.gravity(q), rtol=1e-12)


def test_a_term_refuses_what_does_not_fit_naming_the_model_and_the_parameter():
    with pytest.raises(
        ParameterError, match="parameter 'controller.gravity_model.mass1' is required"
    ):
        model_term("two_link_1988").build({}, ("joint1", "joint2"))
    with pytest.raises(ParameterError, match="model two_link_1988 .*two-link arm; the joints are"):
        model_term("two_link_1988").build(TABLE_I, ("a", "b", "c"))
    with pytest.raises(
        ParameterError, match="model two_link_1988 .*masses and length must be positive"
    ):
        model_term("two_link_1988").build(
            dict(TABLE_I, **{"controller.gravity_model.length": 0.0}), ("a", "b")
        )
    with pytest.raises(ParameterError, match="'plant.a' needs 8 values"):
        model_term("elastic_arm_1992").build(dict(ELASTIC, **{"plant.a": [1.0, 2.0]}), ("a", "b"))
    with pytest.raises(ParameterError, match="'plant.stiffness' is required"):
        model_term("elastic_arm_1992").build({"plant.a": ELASTIC["plant.a"]}, ("a", "b"))


def test_a_new_robots_model_is_one_registration():
    term = register(
        ModelTerm(
            "test_pendulum",
            "m g l sin q per joint",
            (ParameterSpec("robot.mgl", REQUIRED, "N m", type=ParameterType.DOUBLE),),
            lambda values, joints: ModelTerms(lambda q: values["robot.mgl"] * np.sin(q)),
        )
    )
    try:
        with pytest.raises(ValueError, match="registered already"):
            register(term)
        built = model_term("test_pendulum").build({"robot.mgl": 3.0}, ("j",))
        np.testing.assert_allclose(built.gravity(np.array([np.pi / 2])), [3.0])
    finally:
        del MODEL_TERMS[term.name]


def test_in_joint_order_leaves_the_same_order_alone():
    function = lambda q: np.asarray(q) * [1.0, 2.0]  # noqa: E731
    assert in_joint_order(function, ("a", "b"), ("a", "b")) is function
    np.testing.assert_allclose(
        in_joint_order(function, ("a", "b"), ("b", "a"))([5.0, 7.0]), [10.0, 7.0]
    )
