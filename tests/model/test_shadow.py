import numpy as np
import pytest
from hypothesis import given, settings, strategies as st
from hypothesis.extra import numpy as hnp

from tsvpov.model.particles import initial_strands
from tsvpov.model.shadow import attenuation, cell_shadow, particle_shadow
from tsvpov.model.shell import Grid


def reference(density, th):
    """§4.2 written as the recurrence, one layer at a time (docs/paper-notes.md, note 7: base k = N)."""
    N = density.shape[2]
    phi = np.zeros_like(density)
    for k in range(N - 2, -1, -1):
        phi[..., k] = phi[..., k + 1] + th * density[..., k + 1]
    return phi


densities = hnp.arrays(np.float64, hnp.array_shapes(min_dims=3, max_dims=3, max_side=6),
                       elements=st.floats(0, 10))


@given(densities, st.floats(0, 2))
@settings(max_examples=50, deadline=None)
def test_matches_the_recurrence_and_never_decreases_with_depth(density, th):
    phi = cell_shadow(density, th)
    np.testing.assert_allclose(phi, reference(density, th), rtol=1e-12, atol=1e-12)
    assert np.all(phi[..., -1] == 0)  # the outermost layer is lit
    assert np.all(np.diff(phi, axis=2) <= 1e-12)  # Φ grows inward


def test_particle_shadow_and_attenuation():
    grid = Grid(4, 5, 5)
    stu = initial_strands(400, 5, rng=np.random.default_rng(0))
    rho = grid.density(stu)
    quiet = particle_shadow(stu, grid, rho, th=0.5, noise=0.0, rng=np.random.default_rng(1))
    i, j, k = np.moveaxis(grid.cells(stu), -1, 0)
    np.testing.assert_allclose(quiet, cell_shadow(rho, 0.5)[i, j, k])
    noisy = particle_shadow(stu, grid, rho, th=0.5, noise=0.1, rng=np.random.default_rng(1))
    assert np.all(noisy >= 0) and np.abs(noisy - quiet).max() <= 0.1 and not np.allclose(noisy, quiet)
    lit = attenuation(noisy)
    assert np.all((lit > 0) & (lit <= 1))
    # deeper particles are darker on average
    deep, top = lit[k == 0].mean(), lit[k == grid.N - 1].mean()
    assert deep < top


def test_twice_the_hair_casts_twice_the_shadow():
    # §4.2 (docs/paper-notes.md, note 11): ρ is proportional to the particle count, Th the
    # optical thickness of each hair, so Φ at the innermost layer doubles with the hairs.
    from conftest import SCENES
    from tsvpov.style.hairstyle import load

    style = load(SCENES / "plate2.toml")
    grid = Grid(*style.resolution)

    def inner_phi(hairs):
        stu = initial_strands(hairs, grid.M, rng=np.random.default_rng(hairs))
        phi = particle_shadow(stu, grid, grid.density(stu), th=style.shadow_th, noise=0.0,
                              rng=np.random.default_rng(0))
        return phi[grid.cells(stu)[..., 2] == 0].mean()

    assert inner_phi(8000) / inner_phi(4000) == pytest.approx(2.0, rel=0.1)
