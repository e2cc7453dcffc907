import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from tsvpov.model.particles import initial_strands, particle_t
from tsvpov.model.shell import Grid


@given(st.integers(1, 3000), st.integers(1, 30), st.integers(0, 2**32 - 1))
@settings(max_examples=40, deadline=None)
def test_straight_strands_inside_the_unit_cube(n, M, seed):
    stu = initial_strands(n, M, rng=np.random.default_rng(seed))
    assert stu.shape == (n, M, 3)
    assert np.all((stu >= 0) & (stu <= 1)) and np.all(stu[..., [0, 2]] < 1)
    if M > 1:  # roots on the root edge, tips on the tip edge
        assert np.all(stu[:, 0, 1] == 0) and np.all(stu[:, -1, 1] == 1)
    # straight along t: s and u constant per strand, t the shared particle parameters
    assert np.all(stu[:, :, [0, 2]] == stu[:, :1, [0, 2]])
    np.testing.assert_array_equal(stu[:, :, 1], np.broadcast_to(particle_t(M), (n, M)))


def test_one_particle_per_strand_in_each_t_layer():
    grid = Grid(20, 20, 10)
    stu = initial_strands(500, 20, rng=np.random.default_rng(0))
    per_layer = grid.counts(stu).sum(axis=(0, 2))
    np.testing.assert_array_equal(per_layer, 500)


@pytest.mark.slow
@given(st.integers(0, 2**32 - 1))
@settings(max_examples=8, deadline=None)
def test_stratified_roots_are_evenly_spread_over_s_and_u(seed):
    # §3: "roughly n/(L×N) particles in each cell". Stratified roots keep every cell of
    # the 20×10 cross-section within a few of the mean (4000 hairs: 20 per cell), where
    # independent uniform draws would scatter counts like Poisson(20), from about 8 to 35.
    n, L, N = 4000, 20, 10
    stu = initial_strands(n, 1, rng=np.random.default_rng(seed), form="stratified")
    counts = Grid(L, 1, N).counts(stu)[:, 0, :]
    mean = n / (L * N)
    assert np.abs(counts - mean).max() <= 4
    # and no clumps below the cell scale: for uniform draws 1% of the roots have a
    # neighbour within 0.057/sqrt(n); stratified roots keep them several times farther.
    assert np.quantile(_nearest_neighbour(stu[:, 0, [0, 2]]), 0.01) > 0.3 / np.sqrt(n)


def test_uniform_roots_are_uniform_and_independent():
    # §3: "n uniformly distributed straight hairs" (docs/paper-notes.md, note 12): by
    # default s and u are independent uniform draws, strand by strand.
    n = 20000
    stu = initial_strands(n, 2, rng=np.random.default_rng(7))
    s, u = stu[:, 0, 0], stu[:, 0, 2]
    for x in (s, u):  # chi-square over 20 bins: 30.1 is the 95th percentile for 19 degrees
        counts = np.bincount(np.minimum((x * 20).astype(int), 19), minlength=20)
        assert ((counts - n / 20) ** 2 / (n / 20)).sum() < 36.2  # the 99th percentile
    # consecutive strands are independent: no correlation, and no fixed step in u
    for x in (s, u):
        assert abs(np.corrcoef(x[:-1], x[1:])[0, 1]) < 0.03
    steps = np.round((u[1:] - u[:-1]) % 1.0, 6)
    assert np.unique(steps).size > 0.99 * (n - 1)
    assert abs(np.corrcoef(s, u)[0, 1]) < 0.03
    stratified = initial_strands(n, 2, rng=np.random.default_rng(7), form="stratified")[:, 0, 2]
    assert np.unique(np.round((stratified[1:] - stratified[:-1]) % 1.0, 6)).size < 5  # the lattice


def _nearest_neighbour(pts):
    out = np.empty(len(pts))
    for i in range(0, len(pts), 500):
        d = np.linalg.norm(pts[i:i + 500, None, :] - pts[None, :, :], axis=2)
        d[np.arange(d.shape[0]), np.arange(i, i + d.shape[0])] = np.inf
        out[i:i + 500] = d.min(axis=1)
    return out


def test_same_seed_same_strands_different_seed_different():
    a = initial_strands(100, 5, rng=np.random.default_rng(1))
    b = initial_strands(100, 5, rng=np.random.default_rng(1))
    c = initial_strands(100, 5, rng=np.random.default_rng(2))
    assert np.array_equal(a, b) and not np.array_equal(a, c)
