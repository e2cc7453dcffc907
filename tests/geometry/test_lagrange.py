import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from tsvpov.geometry.lagrange import Curve, combine, lebesgue_constant, matrix, weights


def knots_strategy(min_size=2, max_size=12):
    return st.lists(st.floats(0.05, 1.0), min_size=min_size, max_size=max_size).map(
        lambda gaps: np.cumsum(gaps)
    )


@given(knots_strategy(), st.integers(0, 2**32 - 1))
@settings(max_examples=50, deadline=None)
def test_passes_through_every_control_point(knots, seed):
    pts = np.random.default_rng(seed).normal(size=(knots.size, 3))
    curve = Curve(knots, pts)
    np.testing.assert_allclose(curve(knots), pts, atol=1e-9)


@given(knots_strategy(min_size=3), st.integers(0, 2**32 - 1))
@settings(max_examples=50, deadline=None)
def test_reproduces_quadratics_exactly(knots, seed):
    # Lagrange tangents are exact for quadratics, so the Hermite pieces are too.
    coef = np.random.default_rng(seed).normal(size=3)
    f = np.polynomial.Polynomial(coef)
    x = np.linspace(knots[0], knots[-1], 101)
    curve = Curve(knots, f(knots)[:, None])
    np.testing.assert_allclose(curve(x)[:, 0], f(x), atol=1e-7 * (1 + np.abs(f(x)).max()))
    _, d = curve.evaluate(x)
    np.testing.assert_allclose(d[:, 0], f.deriv()(x), atol=1e-6 * (1 + np.abs(f.deriv()(x)).max()))


def test_two_points_make_a_straight_line():
    curve = Curve.uniform([[0, 0, 0], [2, 4, 6]])
    np.testing.assert_allclose(curve([0.25, 0.5]), [[0.5, 1, 1.5], [1, 2, 3]])
    _, d = curve.evaluate([0.3])
    np.testing.assert_allclose(d, [[2, 4, 6]])


def test_is_local_and_does_not_ring_like_a_global_polynomial():
    # Runge's example: one polynomial through 21 points of 1/(1+25x²) swings to about 60;
    # the local cubic stays close to the function (docs/paper-notes.md, note 8).
    x = np.linspace(-1, 1, 21)
    curve = Curve(x, (1 / (1 + 25 * x**2))[:, None])
    fine = np.linspace(-1, 1, 2001)
    assert np.abs(curve(fine)[:, 0] - 1 / (1 + 25 * fine**2)).max() < 0.05


@given(knots_strategy(min_size=3), st.integers(0, 2**32 - 1))
@settings(max_examples=50, deadline=None)
def test_tangent_is_continuous_at_every_knot(knots, seed):
    # docs/paper-notes.md, note 8: no kink at a knot, so a surface's normal does not jump.
    curve = Curve(knots, np.random.default_rng(seed).normal(size=(knots.size, 3)))
    inner = knots[1:-1]
    _, left = curve.evaluate(inner - 1e-9)
    _, right = curve.evaluate(inner + 1e-9)
    scale = 1 + np.abs(curve.points).max() / np.diff(knots).min()
    np.testing.assert_allclose(left, right, atol=1e-5 * scale)


def test_even_knots_make_catmull_rom():
    pts = np.random.default_rng(5).normal(size=(6, 2))
    curve = Curve.uniform(pts)
    t = 0.37
    x = (2 + t) / 5  # a point between knots 2 and 3
    p0, p1, p2, p3 = pts[1:5]
    catmull_rom = 0.5 * ((2 * p1) + (-p0 + p2) * t + (2 * p0 - 5 * p1 + 4 * p2 - p3) * t**2
                         + (-p0 + 3 * p1 - 3 * p2 + p3) * t**3)
    np.testing.assert_allclose(curve([x])[0], catmull_rom, atol=1e-12)


def test_derivative_matches_finite_differences():
    curve = Curve.uniform(np.random.default_rng(3).normal(size=(7, 2)))
    x = np.array([0.05, 0.31, 0.45, 0.77, 0.93])
    h = 1e-6
    _, d = curve.evaluate(x)
    np.testing.assert_allclose(d, (curve(x + h) - curve(x - h)) / (2 * h), rtol=1e-5, atol=1e-6)


def test_matrix_agrees_with_weights():
    knots = np.array([0.0, 0.1, 0.35, 0.5, 0.9, 1.0])
    x = np.linspace(0, 1, 23)
    values = np.random.default_rng(1).normal(size=(knots.size, 2))
    index, w, _ = weights(knots, x)
    np.testing.assert_allclose(matrix(knots, x) @ values, combine(values, index, w))
    np.testing.assert_allclose(matrix(knots, x).sum(axis=1), 1.0)


@pytest.mark.parametrize("knots", [[0.0], [0.0, 0.0, 1.0], [1.0, 0.5]])
def test_rejects_bad_knots(knots):
    with pytest.raises(ValueError):
        weights(np.array(knots), np.array([0.5]))


@given(knots_strategy(min_size=2, max_size=8), st.integers(0, 2**32 - 1))
@settings(max_examples=40, deadline=None)
def test_lebesgue_constant_bounds_how_far_a_perturbed_curve_moves(knots, seed):
    rng = np.random.default_rng(seed)
    lam = lebesgue_constant(knots)
    assert lam >= 1.0 - 1e-12
    x = np.linspace(knots[0], knots[-1], 257)
    worst = np.sign(rng.normal(size=(64, knots.size)))  # extreme perturbations of size 1
    moved = np.abs(matrix(knots, x) @ worst.T).max()
    assert moved <= lam + 1e-9


def test_lebesgue_constant_of_even_knots():
    assert lebesgue_constant(np.linspace(0, 1, 2)) == pytest.approx(1.0)
    assert lebesgue_constant(np.linspace(0, 1, 3)) == pytest.approx(1.25, abs=1e-3)
    assert lebesgue_constant(np.linspace(0, 1, 8)) == pytest.approx(1.25, abs=1e-3)  # Catmull-Rom's
