"""Groom metrics, and the paper's claims about combing checked with them on the bundled scenes."""

import json
from dataclasses import replace

import numpy as np
import pytest

from conftest import SCENES
from tsvpov.model.build import build
from tsvpov.style.hairstyle import load
from tsvpov.model.metrics import column_counts, groom_metrics, partings, patch_metrics


def metrics_of(name):
    g = build(load(SCENES / f"{name}.toml"))
    return groom_metrics(g.stu_initial, g.stu, g.patch, g.patch_names, g.resolution), g


def test_partings_are_runs_of_near_empty_columns():
    counts = np.array([[10, 10, 1, 0, 10, 10, 1, 10], [10, 10, 10, 10, 10, 10, 10, 10]], dtype=float)
    n, width = partings(counts, empty=0.25)  # layer means 6.5 and 10: thresholds 1.625 and 2.5
    assert n == pytest.approx(1.0)  # two runs in the first layer, none in the second: 1 per layer
    assert width == pytest.approx(1.5)  # runs of 2 and 1 columns


def test_column_counts_of_the_outer_half():
    stu = np.array([[[0.1, 0.0, 0.9], [0.6, 1.0, 0.2]], [[0.6, 0.0, 0.7], [0.6, 1.0, 0.6]]])
    np.testing.assert_array_equal(column_counts(stu, 2), [[1, 1], [0, 2]])
    np.testing.assert_array_equal(column_counts(stu, 2, outer=True), [[1, 1], [0, 1]])


@pytest.fixture(scope="module")
def plate2():
    return metrics_of("plate2")


@pytest.mark.slow
def test_combing_thins_the_hair_at_tooth_centres(plate2):
    # Figure 5, on Plate 2: at each tooth's path, the outer hair is thinner after combing.
    (m,), g = plate2
    style = load(SCENES / "plate2.toml")
    comb = style.patches[0].combs[0]
    bins = 320
    before = column_counts(g.stu_initial, bins, outer=True)
    after = column_counts(g.stu, bins, outer=True)
    t = g.stu[0, :, 1]
    centre = np.stack([p(t)[:, 0] for p in comb.paths])  # (teeth, M), nominal paths
    inside = (centre > 0.02) & (centre < 0.98)
    cols = np.minimum((centre * bins).astype(int), bins - 1)
    layer = np.broadcast_to(np.arange(len(t)), centre.shape)
    assert after[layer[inside], cols[inside]].mean() < 0.6 * before[layer[inside], cols[inside]].mean()


def _stratified(style):
    return replace(style, look=replace(style.look, initial="stratified"))


@pytest.mark.slow
def test_combed_hair_lies_on_top_and_clumps(plate2):
    (m,), _ = plate2
    assert m.u_moved > m.u_unmoved + 0.2
    assert m.clumpiness > 1.2 * m.clumpiness_initial  # uniform hair is already Poisson-clumpy
    assert 0.2 < m.moved < 0.9
    # from evenly spread (stratified) hair, combing at least triples clumpiness
    g = build(_stratified(load(SCENES / "plate2.toml")))
    (s,) = groom_metrics(g.stu_initial, g.stu, g.patch, g.patch_names, g.resolution)
    assert s.clumpiness > 3 * s.clumpiness_initial


@pytest.mark.slow
def test_uncombed_hair_has_no_partings(plate2):
    # Stratified hair has none at all; uniform hair has chance gaps, far fewer than combing makes.
    g = build(_stratified(load(SCENES / "plate2.toml")))
    m = patch_metrics("x", g.stu_initial, g.stu_initial, tuple(g.resolution))
    assert m.partings == 0 and m.moved == 0
    (combed,), g = plate2
    uniform = patch_metrics("x", g.stu_initial, g.stu_initial, tuple(g.resolution))
    assert uniform.partings < combed.partings / 5 and uniform.moved == 0


@pytest.mark.slow
@pytest.mark.parametrize("variant", ["a", "b"])
def test_more_teeth_give_more_narrower_partings(variant):
    # Plate 4: 12, 20 and 40 teeth, tooth width scaled to the spacing.
    rows = [metrics_of(f"plate4-{teeth}{variant}")[0][0] for teeth in (12, 20, 40)]
    counts = [m.partings for m in rows]
    widths = [m.parting_width for m in rows]
    assert counts[0] < counts[1] < counts[2]
    assert widths[0] > widths[1] > widths[2]


@pytest.mark.slow
def test_stats_command_reads_hairstyles_and_npz(run, tmp_path):
    text = run("stats", SCENES / "plate2.toml")
    assert text.exit_code == 0 and "partings" in text.output and "clumpiness" in text.output
    npz = tmp_path / "p.npz"
    assert run("build", SCENES / "plate2.toml", "-o", npz, "-q").exit_code == 0
    from_npz = json.loads(run("stats", npz, "--json").output)
    from_toml = json.loads(run("stats", SCENES / "plate2.toml", "--json").output)
    # the scalp cover: of the groom on its head; a .npz has none
    assert from_npz.pop("scalp_cover") is None and 0.0 < from_toml.pop("scalp_cover") < 0.5
    from_npz, from_toml = from_npz.pop("patches"), from_toml.pop("patches")
    # a .npz does not know its head; the hairstyle does, and none of Plate 2 is inside it
    assert [m.pop("inside_head") for m in from_npz] == [None]
    assert [m.pop("inside_head") for m in from_toml] == [0.0]
    assert [m.pop("root_to_scalp") for m in from_npz] == [None]
    assert from_toml[0].pop("root_to_scalp") < 0.01  # Plate 2 is rooted on the scalp
    assert from_npz == from_toml
    layers = from_toml[0]
    assert np.abs(np.subtract(layers["layers"], layers["layers_initial"])).max() < 0.002  # §3.4 keeps them
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a zip")
    result = run("stats", bad)
    assert result.exit_code == 1 and "not a .npz" in result.output


def test_density_per_cell_averages_the_sub_columns(plate2):
    (m,), g = plate2
    per_cell = m.density_per_cell()
    assert len(per_cell) == len(m.density) and all(len(row) == 20 for row in per_cell)
    for fine, coarse in zip(m.density, per_cell):
        np.testing.assert_allclose(coarse, np.asarray(fine).reshape(20, -1).mean(axis=1))


def test_stats_says_when_the_root_distance_cannot_be_measured(run, write_style, small_text):
    # the small test patch's normal lines miss the head: no distance, said in words, and
    # JSON that every reader takes (no Infinity)
    path = write_style(small_text)
    text = run("stats", path)
    assert text.exit_code == 0 and "root to scalp     not measured" in text.output and "inf" not in text.output
    metrics = json.loads(run("stats", path, "--json").output, parse_constant=lambda c: pytest.fail(c))
    assert [m["root_to_scalp"] for m in metrics["patches"]] == [None]
