"""Helpfulness (MHF1) and friendliness (MHF2) against hand-computed values."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from sbc_cli.metrics.measures import friendliness, helpfulness

TOL = 1e-9


def test_helpfulness_hand_values():
    # y along +x, target along +x: cos = 1, H = alpha.
    # y along +x, target along +y: cos = 0.
    # y = (1, 1, 0), target along +x: cos = 1/sqrt(2).
    # y opposite the target: cos = -1, H = -alpha.
    alpha = np.array([0.3, 0.9, 0.5, 0.25])
    y = np.array([[2.0, 0, 0], [0.1, 0, 0], [1.0, 1.0, 0], [0, 0, -3.0]])
    v = np.array([[0.5, 0, 0], [0, 4.0, 0], [7.0, 0, 0], [0, 0, 0.01]])
    h = helpfulness(alpha, y, v, TOL, TOL)
    np.testing.assert_allclose(h, [0.3, 0.0, 0.5 / math.sqrt(2), -0.25], atol=1e-15)


def test_helpfulness_zero_vectors_give_zero():
    alpha = np.array([0.7, 0.7, 0.7])
    y = np.array([[0.0, 0, 0], [1.0, 0, 0], [0, 0, 0]])
    v = np.array([[1.0, 0, 0], [0.0, 0, 0], [0, 0, 0]])
    np.testing.assert_array_equal(helpfulness(alpha, y, v, TOL, TOL), [0.0, 0.0, 0.0])


def test_helpfulness_tolerance_is_a_parameter():
    # |y| = 1e-6: a vector with tol 1e-9, a zero vector with tol 1e-5.
    alpha, y, v = np.array([0.4]), np.array([[1e-6, 0, 0]]), np.array([[1.0, 0, 0]])
    assert helpfulness(alpha, y, v, 1e-9, 1e-9)[0] == pytest.approx(0.4)
    assert helpfulness(alpha, y, v, 1e-5, 1e-9)[0] == 0.0
    # exactly at the tolerance counts as zero ("at or below")
    assert helpfulness(alpha, y, v, 1e-6, 1e-9)[0] == 0.0


def test_helpfulness_speed_and_distance_tolerances_are_separate():
    # y = 2 mm/s, v_cT = 0.5 mm: with the defaults (1 mm/s, 1 um) both are vectors;
    # a 1 mm distance tolerance makes v_cT zero, a 5 mm/s speed tolerance makes y zero
    alpha, y, v = np.array([0.5]), np.array([[0.002, 0, 0]]), np.array([[0.0005, 0, 0]])
    assert helpfulness(alpha, y, v, 0.001, 1e-6)[0] == pytest.approx(0.5)
    assert helpfulness(alpha, y, v, 0.001, 0.001)[0] == 0.0
    assert helpfulness(alpha, y, v, 0.005, 1e-6)[0] == 0.0


def test_a_stall_scores_minus_one_and_a_standstill_one():
    # the paper's Discussion: F = -1 while stuck (the human pushes, the command is a
    # numerical residual), 1 at a standstill (neither moves); zero speed 1 mm/s
    pushing, residual = np.array([[0.025, 0, 0]]), np.array([[1e-7, -2e-8, 0]])
    assert friendliness(pushing, residual, 0.001)[0] == -1.0
    assert friendliness(residual, residual * 0.3, 0.001)[0] == 1.0
    # with a purely numerical tolerance the residual counts as motion
    assert -1.0 < friendliness(pushing, residual, 1e-9)[0] < 1.0


def test_friendliness_hand_values():
    # same direction: 1; perpendicular: 0; 120 degrees: -0.5; (3,4,0) vs (4,3,0): 24/25.
    x = np.array([[1.0, 0, 0], [1.0, 0, 0], [1.0, 0, 0], [3.0, 4.0, 0]])
    m = np.array([[5.0, 0, 0], [0, 0, 2.0], [-0.5, math.sqrt(3) / 2, 0], [4.0, 3.0, 0]])
    np.testing.assert_allclose(friendliness(x, m, TOL), [1.0, 0.0, -0.5, 24 / 25], atol=1e-15)


def test_friendliness_zero_cases():
    # both zero -> 1; only x zero -> -1; only m zero -> -1.
    x = np.array([[0.0, 0, 0], [0.0, 0, 0], [1.0, 2.0, 3.0]])
    m = np.array([[0.0, 0, 0], [1.0, 0, 0], [0.0, 0, 0]])
    np.testing.assert_array_equal(friendliness(x, m, TOL), [1.0, -1.0, -1.0])


def test_friendliness_tolerance_is_a_parameter():
    x, m = np.array([[1e-7, 0, 0]]), np.array([[0.0, 0, 0]])
    assert friendliness(x, m, 1e-9)[0] == -1.0  # x is a vector, m is zero
    assert friendliness(x, m, 1e-6)[0] == 1.0   # both zero within tolerance


def test_single_step_shapes():
    assert float(friendliness(np.array([1.0, 0, 0]), np.array([1.0, 1.0, 0]), TOL)) == \
        pytest.approx(1 / math.sqrt(2))
    assert float(helpfulness(0.5, np.array([0, 1.0, 0]), np.array([0, 2.0, 0]), TOL, TOL)) == 0.5


def test_parallel_vectors_never_exceed_one():
    # rounding can push a cosine of parallel vectors just above 1; it is clipped.
    v = np.array([[0.1, 0.2, 0.3]]) * 3.0000000000000004
    assert friendliness(v, v * 7.1, TOL)[0] <= 1.0
    assert helpfulness(np.array([1.0]), v, -v * 1.3, TOL, TOL)[0] >= -1.0


vec3 = arrays(np.float64, (8, 3), elements=st.floats(-1e3, 1e3, allow_nan=False))
alphas = arrays(np.float64, (8,), elements=st.floats(0.0, 1.0))


@settings(max_examples=200, deadline=None)
@given(x=vec3, m=vec3)
def test_friendliness_bounded(x, m):
    f = friendliness(x, m, TOL)
    assert np.all((f >= -1.0) & (f <= 1.0))


@settings(max_examples=200, deadline=None)
@given(a=alphas, y=vec3, v=vec3)
def test_helpfulness_bounded_by_alpha(a, y, v):
    h = helpfulness(a, y, v, TOL, TOL)
    assert np.all((h >= -1.0) & (h <= 1.0))
    assert np.all(np.abs(h) <= a + 1e-12)


@settings(max_examples=100, deadline=None)
@given(x=vec3, m=vec3, s=st.floats(0.01, 100.0))
def test_friendliness_is_scale_invariant(x, m, s):
    # only directions matter away from the zero tolerance
    big = (np.linalg.norm(x, axis=1) > 1e-3) & (np.linalg.norm(m, axis=1) > 1e-3)
    np.testing.assert_allclose(friendliness(x * s, m, TOL)[big], friendliness(x, m, TOL)[big],
                               atol=1e-9)
