import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from tsvpov.model.comb import Comb, comb_particles, influence, reflect, repeated_paths, tooth_gaps, tooth_halfwidth, vertical_motion
from tsvpov.util.constants import TOOTH_EPSILON
from tsvpov.geometry.lagrange import Curve
from tsvpov.model.particles import initial_strands
from tsvpov.model.shell import Grid

GRID = Grid(20, 20, 10)


def make_comb(teeth=20, z0=0.02, z1=0.04, depth=0.5, path=((0.0, 0.0), (0.0, 1.0)), t_range=(0.0, 1.0),
              variation=0.0):
    path = np.array(path, dtype=float)
    return Comb(repeated_paths(path[:, 1], path[:, 0], teeth), z0, z1, depth, t_range, variation)


def hair(n=4000, seed=0):
    return initial_strands(n, GRID.M, rng=np.random.default_rng(seed))


# --- §3.1 formulas ------------------------------------------------------------------------

def test_trapezoid_halfwidth():
    z0, z1, l = 0.02, 0.06, 0.4
    np.testing.assert_allclose(tooth_halfwidth([1.0, 0.6, 0.8], z0, z1, l), [0.03, 0.01, 0.02])
    assert tooth_halfwidth(0.59, z0, z1, l) == TOOTH_EPSILON  # below the tip (docs/paper-notes.md, note 2)


def test_influence_is_one_at_the_centre_and_zero_at_and_beyond_the_edge():
    z = 0.1
    np.testing.assert_allclose(influence([0.0, 0.05, -0.05], z), [1.0, np.cos(np.pi / 4), -np.cos(np.pi / 4)])
    # docs/paper-notes.md, note 1: as printed, clamp(x) = 0 for |x| > 1 gives certainty outside the tooth
    np.testing.assert_allclose(influence([0.1, 0.2, -0.3, 5.0], z), 0.0, atol=1e-15)
    assert influence(0.2, z) >= 0 and influence(-0.2, z) <= 0


def test_reflect_folds_into_the_unit_interval():
    np.testing.assert_allclose(reflect(np.array([-0.25, 0.3, 1.2, 2.5, -1.5, 1.0, 0.0])),
                               [0.25, 0.3, 0.8, 0.5, 0.5, 1.0, 0.0])


def test_repeated_paths_spread_teeth_evenly_and_gaps_are_measured():
    paths = repeated_paths([0.0, 0.5, 1.0], [0.0, 0.1, 0.0], 4, (0.2, 0.6))
    np.testing.assert_allclose([p(np.array([0.0]))[0, 0] for p in paths], [0.25, 0.35, 0.45, 0.55])
    np.testing.assert_allclose([p(np.array([0.5]))[0, 0] for p in paths], [0.35, 0.45, 0.55, 0.65])
    gap, _ = tooth_gaps(paths, (0.0, 1.0))
    assert gap == pytest.approx(0.1)


# --- properties of a whole pass -------------------------------------------------------------

comb_params = st.fixed_dictionaries(dict(
    teeth=st.integers(1, 40),
    depth=st.floats(0.1, 1.0),
    wave=st.floats(-0.05, 0.05),
    t0=st.floats(0.0, 0.5),
    seed=st.integers(0, 2**32 - 1),
))


def comb_from(p):
    spacing = 1.0 / p["teeth"]
    return make_comb(p["teeth"], 0.4 * spacing, 0.8 * spacing, p["depth"],
                     ((0.0, 0.0), (p["wave"], 0.5), (0.0, 1.0)), (p["t0"], 1.0), variation=0.05 * spacing)


@pytest.mark.slow
@given(comb_params)
@settings(max_examples=30, deadline=None)
def test_pass_keeps_particles_in_the_cube_and_never_changes_t(p):
    stu = hair(600, p["seed"])
    out = comb_particles(stu, comb_from(p), GRID, rng=np.random.default_rng(p["seed"]))
    assert out.stu.shape == stu.shape
    assert np.all((out.stu >= 0) & (out.stu <= 1))
    np.testing.assert_array_equal(out.stu[..., 1], stu[..., 1])


@pytest.mark.slow
@given(comb_params)
@settings(max_examples=30, deadline=None)
def test_only_particles_under_a_tooth_and_in_the_stroke_are_picked(p):
    c = comb_from(p)
    stu = hair(600, p["seed"])
    out = comb_particles(stu, c, GRID, rng=np.random.default_rng(p["seed"]))
    s, t, u = np.moveaxis(stu, -1, 0)
    centres = np.stack([path(t.ravel())[:, 0] for path in out.paths])
    r = np.abs(s.ravel() - centres).min(axis=0).reshape(s.shape)
    hit = r < tooth_halfwidth(u, c.z0, c.z1, c.depth)
    assert not np.any(out.picked & ~hit)
    assert not np.any(out.picked & (t < c.t_range[0]))
    # particles neither combed nor swapped keep their place
    untouched = ~out.combed & (out.stu[..., 2] == stu[..., 2])
    np.testing.assert_array_equal(out.stu[untouched], stu[untouched])


@pytest.mark.slow
def test_teeth_spaced_as_in_section_6_do_not_interfere():
    # Each first pick lands inside its own tooth's zone, on the side it started on, and
    # the tooth that moved it is the nearest one.
    c = make_comb(20, 0.02, 0.045, 0.5, ((0.0, 0.0), (0.02, 0.5), (0.0, 1.0)))
    stu = hair(4000, 3)
    out = comb_particles(stu, c, GRID, rng=np.random.default_rng(3))
    rows = np.flatnonzero(out.first >= 0)
    j = out.first[rows]
    t = stu[rows, j, 1]
    centre = np.array([out.paths[k](t[i:i + 1])[0, 0] for i, k in enumerate(out.tooth[rows])])
    before = stu[rows, j, 0] - centre
    after = out.stu[rows, j, 0] - centre
    inner = (centre > 0.05) & (centre < 0.95)  # away from the reflecting faces
    assert np.all(np.abs(after[inner]) <= 0.045 / 2 + 1e-12)
    assert np.all(np.abs(after[inner]) >= np.abs(before[inner]))  # moved away from the centre
    assert np.all(np.sign(after[inner]) == np.where(before[inner] >= 0, 1, -1))


def test_density_dips_at_the_tooth_centre():
    # Figure 5: one wide tooth, straight down the middle, combed through every layer.
    c = make_comb(1, 0.3, 0.3, 1.0)
    stu = hair(4000, 5)
    out = comb_particles(stu, c, GRID, rng=np.random.default_rng(5))
    s = out.stu[..., 0].ravel()
    centre = np.mean(np.abs(s - 0.5) < 0.03)
    shoulder = np.mean((np.abs(s - 0.5) > 0.09) & (np.abs(s - 0.5) < 0.15)) / 2
    before = np.mean(np.abs(stu[..., 0].ravel() - 0.5) < 0.03)
    assert centre < 0.5 * before
    assert centre < 0.5 * shoulder


@pytest.mark.slow
@given(st.integers(0, 2**32 - 1), st.floats(-0.03, 0.03), st.floats(0.0, 0.4))
@settings(max_examples=25, deadline=None)
def test_swept_strand_keeps_a_constant_signed_offset_from_the_comb_path(seed, wave, t0):
    # §3.3 with docs/paper-notes.md, note 5. Teeth rest away from the faces so no reflection interferes.
    path = ((0.0, 0.0), (wave, 0.4), (-wave, 0.8), (0.0, 1.0))
    c = Comb(repeated_paths([p[1] for p in path], [p[0] for p in path], 10, (0.1, 0.9)),
             0.02, 0.06, 0.5, (t0, 1.0), 0.002)
    stu = hair(800, seed)
    out = comb_particles(stu, c, GRID, rng=np.random.default_rng(seed))
    t = stu[0, :, 1]
    for i in np.flatnonzero(out.first >= 0)[:200]:
        k, j = out.tooth[i], out.first[i]
        stroke = np.flatnonzero((np.arange(GRID.M) >= j) & (t >= t0))
        offset = out.stu[i, stroke, 0] - out.paths[k](t[stroke])[:, 0]
        np.testing.assert_allclose(offset, offset[0], atol=1e-12)
        # before the first pick the strand is where it was
        np.testing.assert_array_equal(out.stu[i, :j, 0], stu[i, :j, 0])


@given(st.integers(0, 2**32 - 1), st.integers(2, 30))
@settings(max_examples=25, deadline=None)
def test_combed_particles_end_higher(seed, teeth):
    spacing = 1.0 / teeth
    c = make_comb(teeth, 0.3 * spacing, 0.9 * spacing, 0.7)
    stu = hair(1000, seed)
    out = comb_particles(stu, c, GRID, rng=np.random.default_rng(seed))
    moved = out.combed
    assert moved.any()
    assert out.stu[..., 2][moved].mean() > stu[..., 2][moved].mean()


def test_vertical_motion_swaps_with_uncombed_particles_of_the_cell_above():
    # docs/paper-notes.md, note 6, on a hand-made column of one cell per layer.
    grid = Grid(1, 1, 4)
    u = np.array([0.1, 0.12, 0.3, 0.6, 0.9])
    stu = np.stack([np.full(5, 0.5), np.full(5, 0.5), u], axis=-1)[:, None, :]
    combed = np.array([True, True, False, False, True])[:, None]
    motion = vertical_motion(stu, combed, grid, np.random.default_rng(0))
    new = motion.u.ravel()
    # one partner (0.3) in the cell above the two combed particles of layer 0: one swaps;
    # the other stays, since the cell above is not empty (the paper lifts only into an
    # empty cell); the combed particle in the top layer is lifted
    options = (np.sort([0.3, 0.12]), np.sort([0.1, 0.3]))
    assert any(np.allclose(np.sort(new[:2]), o) for o in options)
    assert new[2] in (0.1, 0.12)
    assert new[3] == 0.6
    assert new[4] == pytest.approx(1.15)  # reflected by comb_particles() into [0, 1]
    assert motion.lifted.ravel().tolist() == [False, False, False, False, True]


def test_vertical_motion_lifts_only_into_an_empty_cell():
    grid = Grid(1, 1, 4)
    u = np.array([0.1, 0.6])  # layers 0 and 2: the cell above the combed particle is empty
    stu = np.stack([np.full(2, 0.5), np.full(2, 0.5), u], axis=-1)[:, None, :]
    motion = vertical_motion(stu, np.array([True, False])[:, None], grid, np.random.default_rng(0))
    assert motion.u.ravel().tolist() == pytest.approx([0.35, 0.6]) and motion.lifted.ravel().tolist() == [True, False]


@pytest.mark.slow
def test_plate2_passes_keep_every_layer_and_lift_only_into_empty_cells():
    # Acceptance of §3.4 (docs/paper-notes.md, note 6): six passes of Plate 2's comb keep
    # every u-layer's count within 2%; below the top layer nothing is lifted while the cell
    # above holds a particle; no combed particle ends below where it started.
    from tsvpov.style.hairstyle import load

    from conftest import SCENES

    style = load(SCENES / "plate2.toml")
    patch, grid = style.patches[0], Grid(*style.resolution)
    stu = initial_strands(patch.hairs, grid.M, rng=np.random.default_rng(0))
    before = np.bincount(grid.cells(stu)[..., 2].ravel(), minlength=grid.N)
    rng = np.random.default_rng(1)
    for _ in range(6):
        out = comb_particles(stu, patch.combs[0], grid, rng=rng)
        layer0, after = grid.cells(stu)[..., 2], grid.cells(out.stu)[..., 2]
        assert np.all(after[out.combed] >= layer0[out.combed])
        stu = out.stu
    now = np.bincount(grid.cells(stu)[..., 2].ravel(), minlength=grid.N)
    assert np.all(np.abs(now / before - 1) < 0.02), now / before


def test_repeated_passes_do_not_crowd_the_outer_layer():
    # §3.4: "simply moving all the particles upward may generate a crowding problem after
    # repeated iterations". Five passes keep the outer layer near its 1/N share.
    stu = hair(4000, 1)
    rng = np.random.default_rng(1)
    for teeth in (20, 12, 40, 20, 12):
        spacing = 1.0 / teeth
        c = make_comb(teeth, 0.4 * spacing, 0.8 * spacing, 0.5, ((0.0, 0.0), (0.02, 0.5), (0.0, 1.0)))
        out = comb_particles(stu, c, GRID, rng=rng)
        assert out.stu[..., 2][out.combed].mean() > stu[..., 2][out.combed].mean()
        stu = out.stu
    top = np.mean(GRID.cells(stu)[..., 2] == GRID.N - 1)
    assert top < 1.0 / GRID.N + 0.02


def test_no_lift_while_the_cell_above_has_a_partner():
    grid = Grid(5, 4, 5)
    stu = initial_strands(4000, 4, rng=np.random.default_rng(3))  # ~200 particles a cell
    combed = np.random.default_rng(4).random(stu.shape[:2]) < 0.3
    motion = vertical_motion(stu, combed, grid, np.random.default_rng(5))
    below_top = grid.cells(stu)[..., 2] < grid.N - 1
    assert not (motion.lifted & below_top).any()
    assert (motion.swapped & combed).sum() == (combed & below_top).sum()  # every one swapped


def test_swaps_conserve_the_depth_distribution():
    # With partners everywhere, vertical motion permutes u: no crowding at the top (§3.4).
    grid = Grid(5, 4, 5)
    stu = initial_strands(2000, 4, rng=np.random.default_rng(0))
    combed = np.random.default_rng(1).random(stu.shape[:2]) < 0.2
    combed &= grid.cells(stu)[..., 2] < grid.N - 1
    new = vertical_motion(stu, combed, grid, np.random.default_rng(2)).u
    np.testing.assert_array_equal(np.sort(new.ravel()), np.sort(stu[..., 2].ravel()))


def test_repeated_passes_with_different_combs():
    stu = hair(2000, 9)
    combs = [make_comb(12, 0.03, 0.07, 0.5, ((0.0, 0.0), (0.02, 0.5), (0.0, 1.0)), variation=0.003),
             make_comb(20, 0.02, 0.04, 0.3, t_range=(0.3, 1.0)),
             make_comb(40, 0.01, 0.02, 0.6)]
    rng = np.random.default_rng(9)
    for c in combs:
        out = comb_particles(stu, c, GRID, rng=rng)
        assert out.combed.any()
        assert np.all((out.stu >= 0) & (out.stu <= 1))
        np.testing.assert_array_equal(out.stu[..., 1], stu[..., 1])
        stu = out.stu


def test_same_generator_state_same_result():
    c = make_comb(20, 0.02, 0.04, 0.5, variation=0.003)
    a = comb_particles(hair(500), c, GRID, rng=np.random.default_rng(4)).stu
    b = comb_particles(hair(500), c, GRID, rng=np.random.default_rng(4)).stu
    assert a.tobytes() == b.tobytes()


def test_explicit_paths_of_different_shapes():
    paths = (Curve(np.array([0.0, 1.0]), np.array([[0.2], [0.3]])),
             Curve(np.array([0.0, 0.5, 1.0]), np.array([[0.6], [0.7], [0.6]])))
    c = Comb(paths, 0.05, 0.1, 0.5, (0.0, 1.0))
    out = comb_particles(hair(1000), c, GRID, rng=np.random.default_rng(0))
    assert set(np.unique(out.tooth[out.tooth >= 0])) == {0, 1}
