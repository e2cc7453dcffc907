import numpy as np
import pytest

from tsvpov.geometry.coons import CoonsPatch, PatchError

g = np.linspace(0, 1, 11)


def test_interpolates_its_four_boundary_curves(curved_patch):
    p = curved_patch
    for fixed, curve, along in ((0.0, p.u1, "s"), (1.0, p.u2, "s"), (0.0, p.v1, "t"), (1.0, p.v2, "t")):
        s, t = (g, np.full_like(g, fixed)) if along == "s" else (np.full_like(g, fixed), g)
        pts, _, _ = p.evaluate(s, t)
        np.testing.assert_allclose(pts, curve(g), atol=1e-12)


def test_straight_edges_give_the_bilinear_patch():
    c = np.array([[0, 0, 0], [2, 0, 1], [0, 1, 0], [3, 2, 0]], dtype=float)  # P00 P10 P01 P11
    p = CoonsPatch.from_points(u1=c[[0, 1]], u2=c[[2, 3]], v1=c[[0, 2]], v2=c[[1, 3]])
    s, t = np.meshgrid(g, g, indexing="ij")
    s, t = s.ravel(), t.ravel()
    expect = ((1 - s) * (1 - t))[:, None] * c[0] + (s * (1 - t))[:, None] * c[1] \
        + ((1 - s) * t)[:, None] * c[2] + (s * t)[:, None] * c[3]
    np.testing.assert_allclose(p.evaluate(s, t)[0], expect, atol=1e-12)


def test_partial_derivatives_match_finite_differences(curved_patch):
    rng = np.random.default_rng(0)
    s, t = rng.uniform(0.05, 0.95, 50), rng.uniform(0.05, 0.95, 50)
    h = 1e-6
    _, ds, dt = curved_patch.evaluate(s, t)
    fd_s = (curved_patch.evaluate(s + h, t)[0] - curved_patch.evaluate(s - h, t)[0]) / (2 * h)
    fd_t = (curved_patch.evaluate(s, t + h)[0] - curved_patch.evaluate(s, t - h)[0]) / (2 * h)
    # The local cubics are C0 at their knots; keep samples that straddle none.
    np.testing.assert_allclose(ds, fd_s, atol=1e-4)
    np.testing.assert_allclose(dt, fd_t, atol=1e-4)


def test_strand_grid_broadcasts_like_pointwise(curved_patch):
    s = np.random.default_rng(1).random((6, 9))
    t = np.linspace(0, 1, 9)
    grid = curved_patch.evaluate(s, t)
    point = curved_patch.evaluate(s.ravel(), np.tile(t, 6))
    for a, b in zip(grid, point):
        np.testing.assert_allclose(a.reshape(-1, 3), b, atol=1e-12)


@pytest.mark.parametrize("which, rule", [("u1", "U1(0) = V1(0)"), ("v2", "U1(1) = V2(0)")])
def test_corners_that_do_not_meet_are_an_error(which, rule):
    curves = dict(u1=[[0, 0, 0], [1, 0, 0]], u2=[[0, 1, 0], [1, 1, 0]],
                  v1=[[0, 0, 0], [0, 1, 0]], v2=[[1, 0, 0], [1, 1, 0]])
    curves[which] = [[0.0, 0.0, 0.1], curves[which][1]] if which == "u1" else [[1.0, 0.2, 0.0], [1, 1, 0]]
    with pytest.raises(PatchError, match=rule.replace("(", r"\(").replace(")", r"\)")):
        CoonsPatch.from_points(**curves)


def test_zero_area_patch_is_an_error():
    line = [[0, 0, 0], [1, 0, 0]]
    with pytest.raises(PatchError, match="zero area"):
        CoonsPatch.from_points(u1=line, u2=line, v1=[[0, 0, 0], [0, 0, 0]], v2=[[1, 0, 0], [1, 0, 0]])


def test_collapsed_edge_is_an_error():
    # U1 shrunk to a point: the normal vanishes along t = 0.
    with pytest.raises(PatchError, match="normal vanishes"):
        CoonsPatch.from_points(u1=[[0, 0, 0], [0, 0, 0]], u2=[[-1, 1, 0], [1, 1, 0]],
                               v1=[[0, 0, 0], [-1, 1, 0]], v2=[[0, 0, 0], [1, 1, 0]])
