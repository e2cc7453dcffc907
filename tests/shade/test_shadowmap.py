"""Light-aware self-shadow (tsvpov.shade.shadowmap): hair and head between each sample and each light."""

from dataclasses import replace

import numpy as np
import pytest

from conftest import SCENES
from tsvpov.model.build import build
from tsvpov.style.hairstyle import load
from tsvpov.geometry.head import default_head
from tsvpov.render.still import shade_groom
from tsvpov.shade.lights import Light
from tsvpov.shade.shadowmap import light_paths

WHITE = (1.0, 1.0, 1.0)


def transmittance(points, radius, lights, *, opacity, head=None):
    """The share of each light that reaches each sample when one hair crossed has optical
    thickness ``opacity``, as Kajiya-Kay takes it : (n, K, lights)."""
    return light_paths(points, radius, lights, head=head, hair=opacity > 0.0).through(opacity)


def sheets(layers=4, spacing=0.004, gap=0.1, n=300):
    """``layers`` sheets of parallel strands along x, ``spacing`` apart in y on average (placed at random),
    one behind the other along -z, ``gap`` apart: (layers · n, K, 3)."""
    x = np.linspace(-0.6, 0.6, 25)
    rng = np.random.default_rng(5)
    rows = []
    for m in range(layers):
        for j in range(n):
            y = rng.uniform(-0.5, 0.5) * n * spacing  # anywhere: no sheet lined up behind another
            rows.append(np.stack([x, np.full_like(x, y), np.full_like(x, -m * gap)], axis=1))
    return np.array(rows)


def test_each_sheet_of_hair_in_front_dims_the_light_by_its_crossings():
    points = sheets()
    radius = np.full(points.shape[1], 0.0004)
    light = Light((0.0, 0.0, 500.0), WHITE)  # far in front: rays along -z
    opacity = 0.01  # small: the mean transmittance is then that of the mean crossings
    v = transmittance(points, radius, [light], opacity=opacity)[..., 0]
    crossings_per_sheet = 2 * 0.0004 / 0.004  # a ray meets a strand where it falls within its width
    inner = (np.abs(points[..., 0]) < 0.3) & (np.abs(points[..., 1]) < 0.3)  # away from the edges
    for m in range(4):
        sheet = np.zeros(points.shape[:2], dtype=bool)
        sheet[m * 300:(m + 1) * 300] = True
        crossings = -np.log(v[sheet & inner].mean()) / opacity
        # within 5%, and a sheet hardly shadows itself (it is a little curved as the light sees it)
        assert crossings == pytest.approx(m * crossings_per_sheet, rel=0.05, abs=0.03), m
    # no opacity, no head: every sample sees the light
    assert np.all(transmittance(points, radius, [light], opacity=0.0) == 1.0)


def test_a_finer_hair_stops_less_light():
    points = sheets(layers=2)
    radius = np.full(points.shape[1], 0.0004)
    light = [Light((0.0, 0.0, 500.0), WHITE)]
    front = np.arange(len(points)) < 300
    behind = ~front[:, None] & (np.abs(points[..., 0]) < 0.3) & (np.abs(points[..., 1]) < 0.3)
    whole = light_paths(points, radius, light).crossings[..., 0][behind].mean()
    # the front sheet's hairs at half their radius: half the crossings behind them
    fine = light_paths(points, radius, light, thickness=np.where(front, 0.5, 1.0)).crossings[..., 0][behind].mean()
    assert fine == pytest.approx(0.5 * whole, rel=0.02)


@pytest.mark.slow
def test_the_head_shadows_what_it_hides_from_the_light():
    head = default_head()
    # samples in a ring around the head at its equator, the light far off along +z
    angle = np.linspace(0.0, 2 * np.pi, 73)[:-1]
    ring = np.stack([1.2 * np.sin(angle), np.zeros_like(angle), 1.2 * np.cos(angle)], axis=1)
    points = np.stack([ring, ring + [0.0, 0.01, 0.0]], axis=1)  # two-sample "strands"
    v = transmittance(points, np.full(2, 1e-4), [Light((0.0, 0.0, 30.0), WHITE)], opacity=0.0, head=head)[:, 0, 0]
    front = np.cos(angle) > 0.3
    hidden = (np.cos(angle) < -0.3) & (np.abs(1.2 * np.sin(angle)) < 0.8)  # behind the skull, seen from the light
    assert np.all(v[front] == 1.0)
    assert np.all(v[hidden] == 0.0)


@pytest.fixture(scope="module")
def long_hair():
    style = load(SCENES / "long.toml").with_overrides(hairs=3000)
    head = default_head()
    return style, build(style, head=head), head


@pytest.mark.slow
@pytest.mark.parametrize("model", ["kajiya-kay", "fibre"])
def test_light_moved_behind_the_head_lights_the_hair_that_faces_it(long_hair, model):
    # One light, first behind the camera (in front of the face), then behind the head: the
    # hair that faces the light is brighter than the hair that faces away, and the head
    # darkens the hair it hides from the light.
    style, groom, head = long_hair
    outward = groom.points[..., [0, 2]]  # horizontal direction from the head's axis
    outward = outward / np.linalg.norm(outward, axis=-1, keepdims=True)
    front, back = outward[..., 1] > 0.5, outward[..., 1] < -0.5
    for z, facing, away in ((8.0, front, back), (-8.0, back, front)):
        settings = replace(style.render, lights=(Light((0.0, 0.5, z), WHITE),), shadow="lights", model=model)
        lum = shade_groom(groom, settings, head=head).rgb.mean(axis=-1)
        assert lum[facing].mean() > 2.0 * lum[away].mean(), z
        without_head = shade_groom(groom, settings, head=None).rgb.mean(axis=-1)
        assert lum[away].mean() < 0.8 * without_head[away].mean(), z  # the head's shadow
    # the paper's shadow, for comparison, ignores where the light is: the hair behind the
    # head keeps more than half its brightness when the light moves behind the face
    paper = replace(style.render, lights=(Light((0.0, 0.5, 8.0), WHITE),), shadow="tsv", model=model)
    lum = shade_groom(groom, paper, head=head).rgb.mean(axis=-1)
    assert lum[back].mean() > 0.5 * lum[front].mean()


@pytest.mark.slow
def test_light_shadow_is_seeded_and_costs_nothing_in_the_paper_mode(long_hair):
    style, groom, head = long_hair
    settings = replace(style.render, shadow="lights")
    a, b = shade_groom(groom, settings, head=head), shade_groom(groom, settings, head=head)
    assert np.array_equal(a.rgb, b.rgb)
    plain = shade_groom(groom, replace(style.render, shadow="tsv"), head=head)  # §4.2 alone
    assert not np.array_equal(a.rgb, plain.rgb)


def test_a_light_inside_the_hair_gives_finite_shares():
    points = sheets(layers=2, n=20)
    centre = tuple(points.reshape(-1, 3).mean(axis=0))
    v = transmittance(points, np.full(points.shape[1], 0.0004), [Light(centre, WHITE)], opacity=0.3)
    assert np.all(np.isfinite(v)) and np.all((v >= 0.0) & (v <= 1.0))


def probes(x, y=0.0, z=-1.0, samples=25):
    """Strands of no length at ``x`` (one each), ``y``, ``z``: they read the maps and add
    nothing to them."""
    x = np.asarray(x, dtype=np.float64)
    one = np.stack([x, np.full_like(x, y), np.full_like(x, z)], axis=-1)
    return np.repeat(one[:, None, :], samples, axis=1)


def steps(values):
    """The largest change between neighbours, over the whole change."""
    return np.abs(np.diff(values)).max() / max(np.ptp(values), 1e-12)


def test_a_sample_moved_across_the_hair_maps_cells_changes_its_shadow_continuously():
    # a sheet of strands along x, thinning out along y, and behind it a row of probes across
    # them, 25 to a cell of the map
    front = sheets(layers=1, n=600)
    y = front[:, 0, 1]
    hair = front[np.random.default_rng(1).uniform(size=len(front)) < np.clip(0.5 + y, 0.0, 1.0)]
    cell = 1.2 / 256  # about the map's extent over its cells
    y = np.linspace(-0.02, -0.02 + 8 * cell, 200)
    line = probes(np.zeros_like(y), z=-0.2, samples=hair.shape[1])
    line[..., 1] = y[:, None]
    points = np.concatenate([hair, line])
    light = Light((0.0, 0.0, 500.0), WHITE)
    v = transmittance(points, np.full(points.shape[1], 0.0004), [light], opacity=3.0)[len(hair):, 0, 0]
    assert np.ptp(v) > 0.02  # the shadow does change over these cells
    assert steps(v) < 0.05  # and does so without a jump at any cell's edge


@pytest.mark.slow
def test_a_sample_moved_across_the_heads_shadow_edge_changes_its_shadow_continuously():
    head = default_head()
    # probes behind the skull on a line through its shadow's edge, the light far off along +z
    x = np.linspace(0.75, 1.0, 400)
    # and two far apart, so that the map spans a head of hair: 2.6 across, about 0.01 a cell
    points = probes(np.concatenate([x, [-1.3, 1.3]]), y=0.2, z=-1.4, samples=2)
    v = transmittance(points, np.full(2, 1e-4), [Light((0.0, 0.2, 30.0), WHITE)], opacity=0.0, head=head)[:-2, 0, 0]
    assert v[0] == 0.0 and v[-1] == 1.0  # from inside the shadow to outside it
    assert steps(v) < 0.1  # the edge is a ramp, not a step from one map cell to the next
