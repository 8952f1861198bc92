"""Reference trajectories: the papers' profiles against closed forms and numerical derivatives."""
import math

import numpy as np
import pytest

from ilc_core import trajectories as tr
from ilc_core.trial import ILCInputError

DEG = math.pi / 180.0


def central_difference(values, period):
    return (values[2:] - values[:-2]) / (2.0 * period)


def test_deluca_1989_profile_numbers_follow_from_the_text():
    ref = tr.deluca_1989_reference()
    assert ref.joint_names == ("joint2", "joint3")
    assert ref.sample_period == pytest.approx(400e-6)
    assert ref.n_samples == 22501 and ref.duration == pytest.approx(9.0)
    np.testing.assert_allclose(ref.position.min(axis=0), -80 * DEG, atol=1e-12)
    np.testing.assert_allclose(ref.position.max(axis=0), 80 * DEG, atol=1e-12)
    np.testing.assert_allclose(np.abs(ref.velocity).max(axis=0), 50 * DEG, rtol=1e-12)
    np.testing.assert_allclose(np.abs(ref.acceleration).max(axis=0), [40 * DEG, 50 * DEG],
                               rtol=1e-12)
    # stroke time = travel / v + v / a: 4.45 s (joint 2) and 4.2 s (joint 3)
    arrival = [ref.time[np.argmax(ref.position[:, j] >= 80 * DEG - 1e-12)] for j in range(2)]
    np.testing.assert_allclose(arrival, [160 / 50 + 50 / 40, 160 / 50 + 50 / 50],
                               atol=ref.sample_period)
    # both joints start back together at 4.45 s and are home by 8.9 s, then hold
    moving = np.abs(ref.velocity) > 0
    assert ref.time[np.flatnonzero(moving[:, 0])[-1]] == pytest.approx(8.9, abs=ref.sample_period)
    np.testing.assert_allclose(ref.position[-1], -80 * DEG, atol=1e-12)


def test_analytic_derivatives_agree_with_finite_differences_and_integrals():
    ref = tr.deluca_1989_reference(sample_period=1e-3)
    period = ref.sample_period
    # position is piecewise quadratic: central differences are exact except across a corner
    difference = central_difference(ref.position, period)
    mismatch = np.abs(difference - ref.velocity[1:-1])
    assert np.median(mismatch) < 1e-10
    assert mismatch.max() < 0.5 * 50 * DEG * period  # only at the few corners
    # integrating the acceleration gives the velocity back
    integrated = ref.velocity[0] + np.concatenate(
        [[np.zeros(2)], np.cumsum(0.5 * (ref.acceleration[1:] + ref.acceleration[:-1]) * period,
                                  axis=0)])
    np.testing.assert_allclose(integrated, ref.velocity, atol=0.05 * DEG)


def test_triangular_profile_when_travel_is_short():
    ref = tr.back_and_forth_trapezoid(("a",), 0.0, 0.1, max_velocity=1.0, max_acceleration=2.0,
                                      sample_period=1e-3)
    # never reaches 1 rad/s: peak = sqrt(travel * a)
    assert np.abs(ref.velocity).max() == pytest.approx(math.sqrt(0.1 * 2.0), rel=1e-3)
    apex = 2 * math.sqrt(0.1 / 2.0)
    assert float(ref.piecewise[0](apex)) == pytest.approx(0.1, abs=1e-12)
    assert float(ref.piecewise[0].derivative()(apex)) == pytest.approx(0.0, abs=1e-12)


def test_quintic_matches_eq_22_and_holds():
    ref = tr.deluca_ulivi_1992_reference()
    t = ref.time
    s = np.clip(t, 0, 1)
    expected = 6 * s ** 5 - 15 * s ** 4 + 10 * s ** 3
    np.testing.assert_allclose(ref.position, np.column_stack([expected, expected]), atol=1e-12)
    np.testing.assert_allclose(ref.velocity[:, 0], np.where(t < 1, 30 * s ** 4 - 60 * s ** 3
                                                            + 30 * s ** 2, 0), atol=1e-10)
    assert ref.n_samples == 601 and ref.joint_names == ("link1", "link2")
    np.testing.assert_allclose(ref.velocity[[0, -1]], 0.0, atol=1e-12)
    np.testing.assert_allclose(ref.acceleration[[0, -1]], 0.0, atol=1e-12)
    # higher derivatives are exact: 4th is 720 s - 360 in the move, 6th vanishes
    np.testing.assert_allclose(ref.derivative(4)[t < 1, 0], 720 * t[t < 1] - 360, atol=1e-8)
    np.testing.assert_allclose(ref.derivative(6), 0.0, atol=1e-9)


def test_kavli_polynomial_and_its_mirror():
    ref = tr.kavli_1992_reference()
    t = ref.time
    paper = -1500 + 204800 * t ** 3 - 245760 * t ** 4 + 78643.2 * t ** 5
    forward = t <= 1.25
    np.testing.assert_allclose(ref.position[forward, 0], paper[forward], rtol=0, atol=1e-7)
    end = -1500 + 204800 * 1.25 ** 3 - 245760 * 1.25 ** 4 + 78643.2 * 1.25 ** 5
    assert end == pytest.approx(38500.0)
    np.testing.assert_allclose(ref.position[(t >= 1.25) & (t <= 1.75), 0], end, atol=1e-7)
    # after the 0.5 s delay it mirrors back: d(t) = d(3 - t)
    np.testing.assert_allclose(ref.position[:, 0], ref.position[::-1, 0], atol=1e-7)
    assert ref.n_samples == 301 and ref.unit == "resolver units"
    assert ref.position[-1, 0] == pytest.approx(-1500.0)


def test_oh_1988_references():
    ref = tr.oh_1988_two_link_reference()
    t = ref.time
    np.testing.assert_allclose(ref.position[:, 0], -5 / 3 * t ** 3 + 5 / 2 * t ** 2, atol=1e-12)
    np.testing.assert_allclose(ref.position[:, 1], 5 / 3 * t ** 3 - 5 / 2 * t ** 2 - 5 / 6,
                               atol=1e-12)
    np.testing.assert_allclose(ref.acceleration[:, 0], -10 * t + 5, atol=1e-10)
    example = tr.oh_1988_example1_reference()
    t = example.time
    np.testing.assert_allclose(example.position[:, 0], t ** 3 * (4 - 3 * t), atol=1e-12)
    # x2 of (20)
    np.testing.assert_allclose(example.velocity[:, 0], 12 * t ** 2 * (1 - t), atol=1e-12)


def test_reference_from_samples_resamples_a_smooth_signal():
    time = np.linspace(0.0, 2.0, 401)
    positions = np.column_stack([np.sin(3 * time), 0.5 * time ** 2])
    ref = tr.reference_from_samples(time, positions, ("a", "b"), 1e-3)
    assert ref.n_samples == 2001
    inner = slice(50, -50)
    np.testing.assert_allclose(ref.position[:, 0], np.sin(3 * ref.time), atol=1e-6)
    np.testing.assert_allclose(ref.velocity[inner, 0], 3 * np.cos(3 * ref.time[inner]), atol=1e-4)
    np.testing.assert_allclose(ref.acceleration[inner, 1], 1.0, atol=1e-8)


def test_reference_from_csv(tmp_path):
    path = tmp_path / "trajectory.csv"
    time = np.linspace(0, 1, 11)
    np.savetxt(path, np.column_stack([time, time, 2 * time]), delimiter=",", header="time,j1,j2",
               comments="")
    ref = tr.reference_from_csv(path, 0.01, joint_names=("j2", "j1"))
    assert ref.joint_names == ("j2", "j1")
    np.testing.assert_allclose(ref.velocity, np.tile([2.0, 1.0], (ref.n_samples, 1)), atol=1e-9)
    with pytest.raises(ILCInputError, match="j3"):
        tr.reference_from_csv(path, 0.01, joint_names=("j3",))


def test_sample_and_hold_lookup_is_allocation_free_views():
    ref = tr.deluca_ulivi_1992_reference()
    position, velocity, _ = ref.at(0.5)
    assert np.shares_memory(position, ref.position)
    np.testing.assert_array_equal(position, ref.position[200])
    assert ref.index_at(-1.0) == 0 and ref.index_at(99.0) == ref.n_samples - 1
    assert ref.index_at(0.0025 * 3) == 3


@pytest.mark.parametrize("call, message", [
    (lambda: tr.quintic_point_to_point(("a",), 0, 1, 1.0, 0.5, 0.01), "duration"),
    (lambda: tr.quintic_point_to_point(("a",), 0, 1, -1.0, 2.0, 0.01), "move_time"),
    (lambda: tr.deluca_ulivi_1992_reference(sample_period=-0.001), "sample_period"),
    (lambda: tr.deluca_ulivi_1992_reference(sample_period=0.0), "sample_period"),
    (lambda: tr.kavli_1992_reference(delay=-1.0), "delay"),
    (lambda: tr.back_and_forth_trapezoid(("a",), 0, 1, 0.0, 1.0, 0.01), "max_velocity"),
    (lambda: tr.back_and_forth_trapezoid(("a",), 0, 1, 1.0, 1.0, 0.01, stroke_time=0.1),
     "stroke_time"),
    (lambda: tr.reference_from_samples([0, 1, 1], [0, 1, 2], ("a",), 0.1), "increasing"),
    (lambda: tr.reference_from_samples([0, 1, 2], [0, np.nan, 2], ("a",), 0.1), "non-finite"),
    (lambda: tr.Reference(("a",), 0.1, [0.0, np.inf], [0, 0], [0, 0]), "non-finite"),
    (lambda: tr.Reference(("a",), 0.1, [0.0, 1.0], [0, 0, 0], [0, 0]), "samples"),
    (lambda: tr.deluca_ulivi_1992_reference().derivative(-1), "order"),
])
def test_bad_input_is_refused_with_a_named_problem(call, message):
    with pytest.raises(ILCInputError, match=message):
        call()


def test_sampled_reference_without_pieces_has_only_stored_derivatives():
    ref = tr.Reference(("a",), 0.1, [0.0, 1.0], [0.0, 0.0], [0.0, 0.0])
    np.testing.assert_array_equal(ref.derivative(1), ref.velocity)
    with pytest.raises(ILCInputError, match="order 3"):
        ref.derivative(3)
