"""The registry of references keyed by reference.type: each type's keys, the same builders for the
scenario files and the controller, clear refusals, and a new type in one registration."""

import math

import numpy as np
import pytest

from ilc_core import trajectories
from ilc_core.scenario import plant_spec
from ilc_core.scenario.reference_spec import (
    COMMON_PARAMETERS,
    REFERENCES,
    ReferenceType,
    build_reference,
    reference_type,
    register,
)
from ilc_formats.parameter_files import ParameterError, Parameters

FIG5 = {
    "reference.type": "back_and_forth_trapezoid",
    "reference.unit": "deg",
    "reference.start": -80.0,
    "reference.travel": 160.0,
    "reference.max_velocity": 50.0,
    "reference.max_acceleration": [40.0, 50.0],
    "reference.final_hold": 0.1,
}


def build(flat, joints=("joint2", "joint3"), period=0.0004):
    return build_reference(Parameters(flat, "test").section("reference"), joints, period)


def test_every_type_names_the_keys_it_reads_and_the_scenarios_accept_every_registered_type():
    assert REFERENCES["back_and_forth_trapezoid"].keys == (
        "reference.unit",
        "reference.start",
        "reference.travel",
        "reference.max_velocity",
        "reference.max_acceleration",
        "reference.dwell",
        "reference.final_hold",
    )
    assert REFERENCES["kavli_1992"].keys == ("reference.delay", "reference.final_hold")
    assert REFERENCES["oh_1988_eq28"].keys == () and REFERENCES["bag"].keys == (
        "reference.path",
        "reference.topic",
    )
    assert [spec.name for spec in COMMON_PARAMETERS] == ["reference.scale", "reference.offset"]
    assert plant_spec.REFERENCE_TYPES == tuple(REFERENCES)
    assert {"deluca_1989_fig5", "quintic", "csv", "oh_1988_eq20"} <= set(REFERENCES)


def test_the_fig5_trapezoid_is_the_papers_reference_and_a_type_for_other_joints_is_refused():
    np.testing.assert_array_equal(
        build(FIG5).position, trajectories.deluca_1989_reference(0.0004).position
    )
    np.testing.assert_array_equal(
        build({"reference.type": "deluca_1989_fig5"}).position, build(FIG5).position
    )
    with pytest.raises(ParameterError, match="deluca_1989_fig5 is for joints"):
        build({"reference.type": "deluca_1989_fig5"}, joints=("joint1", "joint2"))


def test_scale_and_offset_apply_to_every_type():
    kavli = build(
        {
            "reference.type": "kavli_1992",
            "reference.scale": [1e-5, 0.0],
            "reference.offset": [0.1, 0.2],
        },
        joints=("a", "b"),
        period=0.01,
    )
    np.testing.assert_allclose(
        kavli.position[[0, 125, 300]], [[0.085, 0.2], [0.485, 0.2], [0.085, 0.2]]
    )
    shifted = build(
        {"reference.type": "oh_1988_eq28", "reference.offset": 0.5}, ("joint1", "joint2"), 0.0025
    )
    np.testing.assert_allclose(shifted.position[-1], [5 / 6 + 0.5, -5 / 3 + 0.5])


def test_refusals_name_the_parameter():
    with pytest.raises(ParameterError, match="'reference.type' is 'spline'; expected one of"):
        reference_type("spline")
    with pytest.raises(
        ParameterError, match="'reference.path' is required with reference.type 'csv'"
    ):
        build({"reference.type": "csv"})
    with pytest.raises(ParameterError, match="'reference.move_time' is required"):
        build(
            {
                "reference.type": "quintic",
                "reference.start": 0.0,
                "reference.final": 1.0,
                "reference.duration": 1.0,
            }
        )


def test_a_new_type_is_one_registration():
    def hold(section, joints, period):
        return trajectories.quintic_point_to_point(
            joints,
            [0.0] * len(joints),
            [0.0] * len(joints),
            period,
            section.number("duration"),
            period,
        )

    kind = register(ReferenceType("test_hold", "hold still", hold))
    try:
        with pytest.raises(ValueError, match="registered already"):
            register(kind)
        held = build({"reference.type": "test_hold", "reference.duration": 0.01}, period=0.001)
        assert (
            held.n_samples == 11
            and not np.any(held.position)
            and math.isclose(held.sample_period, 0.001)
        )
    finally:
        del REFERENCES[kind.name]
