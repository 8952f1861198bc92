"""A number parameter refuses what is not one, and says how to write an exponent YAML took for a
string (PyYAML follows YAML 1.1: 1e-6 needs a dot, 1.0e-6)."""

import pytest

from ilc_formats.parameter_files import ParameterError, Parameters


def test_an_exponent_without_a_dot_is_refused_saying_how_to_write_it():
    parameters = Parameters({"law.relative_r": "1e-6", "law.name": "fast"}, "scenario.yaml")
    with pytest.raises(ParameterError, match=r"write 1\.0e-6"):
        parameters.number("law.relative_r")
    with pytest.raises(ParameterError, match=r"finite number, got 'fast'$"):
        parameters.number("law.name")
    assert Parameters({"law.relative_r": 1.0e-6}, "scenario.yaml").number(
        "law.relative_r") == 1.0e-6
