"""The stable non-causal inverse of an ARX model (Kavli's P^-1 for any b): it undoes the model on
a trial away from the edges, its response is 1 / P on the unit circle, its transpose is exact (so
the lifted test takes it matrix-free), and a zero on the unit circle is refused."""

import numpy as np
import pytest
import scipy.signal

from ilc_core import lifted_operator
from ilc_core.inverse_filter import StableInverse
from ilc_core.scenario.filter_spec import build_filter
from ilc_core.trial import ILCInputError
from ilc_formats.parameter_files import ParameterError, Parameters

PERIOD = 0.0004
A = [1.0, -1.93, 0.867, 0.0645]
CASES = {"zeros inside": [0.00348, -0.00325, -0.000225],
         "a zero outside": [0.00348, -0.0035, -0.000225]}


@pytest.mark.parametrize("case", CASES)
def test_the_inverse_undoes_the_model_and_answers_one_over_p(case):
    b = CASES[case]
    inverse = StableInverse(A, b, delay=1)
    assert np.any(np.abs(np.roots(b)) > 1.0) == (case == "a zero outside")
    series = np.random.default_rng(0).standard_normal(6000)
    output = scipy.signal.lfilter(np.r_[0.0, b], A, series)
    assert np.max(np.abs(inverse.apply(output, PERIOD) - series)[:-3000]) < 1e-9
    freqs = np.array([0.5, 5.0, 50.0, 500.0])
    _, model = scipy.signal.freqz(np.r_[0.0, b], A, worN=freqs, fs=1.0 / PERIOD)
    assert np.allclose(inverse.frequency_response(freqs, PERIOD) * model, 1.0, atol=1e-9)


def test_its_transpose_is_the_transpose_of_its_trial_map():
    inverse = StableInverse(A, CASES["a zero outside"], delay=1)
    matrix = np.column_stack([inverse.apply(column, PERIOD) for column in np.eye(200)])
    probe = np.random.default_rng(1).standard_normal(200)
    assert np.allclose(inverse.apply_transpose(probe, PERIOD), matrix.T @ probe, atol=1e-9)
    operator = lifted_operator.filter_operator(inverse, 200, PERIOD)
    assert np.allclose(operator.transpose(probe), matrix.T @ probe, atol=1e-9)


def test_a_zero_on_the_unit_circle_is_refused_and_the_parameter_named():
    with pytest.raises(ILCInputError, match="unit circle"):
        StableInverse(A, [1.0, -1.0], delay=1)
    section = Parameters({"f.type": "arx_inverse", "f.a": A, "f.b": [1.0, -1.0], "f.delay": 1},
                         source="file.yaml")
    with pytest.raises(ParameterError, match="file.yaml: f: model inverse"):
        build_filter(section.section("f"), PERIOD)
    built = build_filter(Parameters({"f.type": "arx_inverse", "f.a": A,
                                     "f.b": CASES["zeros inside"], "f.delay": 1}).section("f"),
                         PERIOD)
    assert isinstance(built, StableInverse)
