import numpy as np
import pytest

from tsvpov.model.shell import Grid, Shell, outward_fraction


def test_u0_is_the_reference_surface_and_u1_is_thickness_away(curved_patch):
    shell = Shell(curved_patch, 0.25)
    s = np.random.default_rng(0).random(200)
    t = np.random.default_rng(1).random(200)
    inner = shell.to_world(s, t, np.zeros(200))
    outer = shell.to_world(s, t, np.ones(200))
    np.testing.assert_allclose(inner, curved_patch.evaluate(s, t)[0], atol=1e-12)
    # docs/paper-notes.md, note 9: with a unit normal the shell is T thick whatever the parameterisation.
    np.testing.assert_allclose(np.linalg.norm(outer - inner, axis=1), 0.25, rtol=1e-12)


def test_offset_is_along_the_normal_and_flip_reverses_it(flat_shell):
    p = flat_shell.to_world(np.array([0.3]), np.array([0.6]), np.array([0.5]))
    np.testing.assert_allclose(p, [[0.3, 0.6, 0.05]])
    flipped = Shell(flat_shell.surface, 0.1, flip=True)
    np.testing.assert_allclose(flipped.to_world(np.array([0.3]), np.array([0.6]), np.array([0.5])),
                               [[0.3, 0.6, -0.05]])


def test_chunked_strands_equal_pointwise(curved_patch, monkeypatch):
    shell = Shell(curved_patch, 0.1)
    rng = np.random.default_rng(2)
    s, u = rng.random((50, 13)), rng.random((50, 13))
    t = np.linspace(0.02, 0.98, 13)
    monkeypatch.setattr("tsvpov.model.shell.WORLD_CHUNK", 40)  # several chunks, one ragged
    chunked = shell.to_world(s, t, u)
    pointwise = shell.to_world(s.ravel(), np.tile(t, 50), u.ravel())
    np.testing.assert_allclose(chunked.reshape(-1, 3), pointwise, atol=1e-12)


def test_cells_quantise_with_the_closed_upper_face_in_the_last_cell():
    grid = Grid(4, 5, 2)
    ijk = grid.cells(np.array([[0.0, 0.0, 0.0], [0.2499, 0.2, 0.5], [1.0, 1.0, 1.0], [0.25, 0.999, 0.49]]))
    np.testing.assert_array_equal(ijk, [[0, 0, 0], [0, 1, 1], [3, 4, 1], [1, 4, 0]])


def test_counts_and_relative_density():
    grid = Grid(2, 1, 2)
    stu = np.array([[0.1, 0.5, 0.1], [0.1, 0.5, 0.2], [0.9, 0.5, 0.9], [0.6, 0.5, 0.7]])
    np.testing.assert_array_equal(grid.counts(stu)[:, 0, :], [[2, 0], [0, 2]])
    rho = grid.density(stu)
    assert rho.mean() == 1.0
    np.testing.assert_array_equal(rho[:, 0, :], [[2, 0], [0, 2]])


def test_outward_fraction_tells_the_orientation(flat_shell):
    below = (0.5, 0.5, -1.0)
    assert outward_fraction(flat_shell, below) == 1.0
    assert outward_fraction(Shell(flat_shell.surface, 0.1, flip=True), below) == 0.0


@pytest.mark.slow
def test_the_outer_shell_does_not_step_at_knot_lines():
    # §4.1 / App. A (docs/paper-notes.md, note 8): across every knot line of the bundled
    # patches, the outer shell moves by less than 0.1% of its thickness.
    from conftest import SCENES
    from tsvpov.style.hairstyle import load
    from tsvpov.util.tomlfile import kind_of

    eps = 1e-7
    along = np.linspace(0.0, 1.0, 41)
    for path in sorted(SCENES.glob("*.toml")):
        if kind_of(path) != "hairstyle":
            continue
        for patch in load(path).patches:
            shell, surface = patch.shell, patch.shell.surface
            for knots, in_s in ((surface.u1.knots, True), (surface.u2.knots, True),
                                (surface.v1.knots, False), (surface.v2.knots, False)):
                for k in knots[1:-1]:
                    if in_s:
                        a = shell.to_world(np.full(41, k - eps), along, np.ones(41))
                        b = shell.to_world(np.full(41, k + eps), along, np.ones(41))
                    else:
                        a = shell.to_world(along[:, None], np.array([k - eps]), np.ones((41, 1)))
                        b = shell.to_world(along[:, None], np.array([k + eps]), np.ones((41, 1)))
                    step = np.linalg.norm(a - b, axis=-1).max()
                    assert step < 1e-3 * shell.thickness, (path.name, patch.name, k, step / shell.thickness)
