"""Guides inside a patch (tsvpov.model.hug): a reference surface whose interior hugs the head."""

import numpy as np
import pytest

from test_rooting import sunk_plate2
from tsvpov.model.build import build
from tsvpov.model.hug import HUG_NODES, LiftedSurface, hugged
from tsvpov.geometry.head import default_head, inside, ray_mesh


@pytest.fixture(scope="module")
def head():
    return default_head()


@pytest.fixture(scope="module")
def sunk():
    return sunk_plate2().patches[0].shell


def test_hug_lifts_the_interior_off_the_head_and_keeps_the_border(head, sunk):
    lifted = hugged(sunk, head, 0.05)
    assert isinstance(lifted.surface, LiftedSurface)
    g = np.linspace(0.0, 1.0, 41)
    s = np.repeat(g[:, None], g.size, axis=1)
    before = sunk.to_world(s, g, np.zeros_like(s))
    after = lifted.to_world(s, g, np.zeros_like(s))
    assert inside(head, before).mean() > 0.1
    assert not inside(head, after[1:-1, 1:-1]).any()
    # the four boundary curves are as drawn
    for edge in (np.s_[0], np.s_[-1], np.s_[:, 0], np.s_[:, -1]):
        np.testing.assert_allclose(after[edge], before[edge], atol=1e-12)
    # at the nodes inside the border, the head is at least the hug distance behind
    knots = np.linspace(0.0, 1.0, HUG_NODES)
    ks = np.repeat(knots[1:-1, None], HUG_NODES - 2, axis=1)
    p = lifted.to_world(ks, knots[1:-1], np.zeros_like(ks)).reshape(-1, 3)
    n = lifted.normal(ks, knots[1:-1]).reshape(-1, 3)
    behind = ray_mesh(head, p, -n, ahead=True)
    assert np.all(behind[np.isfinite(behind)] > 0.05 * 0.9)


def test_the_lifted_surface_has_the_derivatives_it_reports(head, sunk):
    surface = hugged(sunk, head, 0.05).surface
    s = np.array([[0.13, 0.5, 0.77]])
    t = np.array([0.21, 0.5, 0.9])
    p, ds, dt = surface.evaluate(s, t)
    h = 1e-6
    ps, _, _ = surface.evaluate(s + h, t)
    pt, _, _ = surface.evaluate(s, t + h)
    np.testing.assert_allclose((ps - p) / h, ds, atol=1e-4)
    np.testing.assert_allclose((pt - p) / h, dt, atol=1e-4)


def test_the_hugged_shell_does_not_step_at_its_nodes(head, sunk):
    # C¹ in both directions: the outer shell moves smoothly across node lines
    shell = hugged(sunk, head, 0.05)
    x = np.linspace(0.0, 1.0, 801)
    for t in (0.3, 0.62):
        outer = shell.to_world(x[:, None], np.array([t]), np.ones((x.size, 1)))[:, 0]
        step = np.linalg.norm(np.diff(outer, axis=0), axis=1)
        assert step.max() < 3.0 * np.median(step)  # no jump where the interpolation changes piece


def test_a_patch_clear_of_the_head_is_left_alone(head):
    from conftest import SCENES
    from tsvpov.style.hairstyle import load

    shell = load(SCENES / "plate2.toml").patches[0].shell
    assert hugged(shell, head, 0.05) is shell


def test_hug_in_a_hairstyle_keeps_strands_out_of_the_head(head):
    plain, hugging = build(sunk_plate2(), head=head), build(sunk_plate2(extra_patch="hug = 0.05"), head=head)
    assert inside(head, plain.points).mean() > 0.1
    assert not inside(head, hugging.points).any()
    # the comb is untouched: the same particles, other world positions
    np.testing.assert_array_equal(hugging.stu, plain.stu)


@pytest.mark.slow
def test_row_cubics_give_the_surfaces_own_points_and_derivatives(head, sunk):
    from tsvpov.model.shell import ROW_TABLE_MIN, RowCubics

    rng = np.random.default_rng(5)
    t = np.linspace(0.0, 1.0, 21)
    s = np.concatenate([rng.random((ROW_TABLE_MIN, 21)), np.broadcast_to(np.linspace(0, 1, 21), (1, 21))])
    for surface in (sunk.surface, hugged(sunk, head, 0.04).surface):  # a Coons patch, and one lifted
        exact = surface.evaluate(s, t)
        for got, want in zip(RowCubics(surface, t).evaluate(s, t), exact):
            np.testing.assert_allclose(got, want, atol=1e-11)
    assert isinstance(hugged(sunk, head, 0.04).surface, LiftedSurface)
    # and to_world, which uses them from ROW_TABLE_MIN strands on, agrees with one strand at a time
    shell = hugged(sunk, head, 0.04)
    u = rng.random(s.shape)
    rows = shell.to_world(s, t, u)
    one = np.stack([shell.to_world(s[i], t, u[i]) for i in range(len(s))])
    np.testing.assert_allclose(rows, one, atol=1e-11)
