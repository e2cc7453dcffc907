"""Hair rooted on the scalp (tsvpov.rooting), and no hair inside the head."""

import numpy as np
import pytest

from conftest import SCENES
from tsvpov.build import build
from tsvpov.errors import HairstyleError
from tsvpov.hairstyle import load, loads
from tsvpov.head import default_head, inside
from tsvpov.rooting import ray_mesh, scalp_under_roots
from tsvpov.tomlfile import kind_of


@pytest.fixture(scope="module")
def head():
    return default_head()


def test_rays_find_the_nearest_surface_either_way(head):
    origins = np.array([[0.0, 0.0, 3.0], [0.0, 0.0, 0.5], [5.0, 5.0, 5.0]])
    down = np.array([[0.0, 0.0, -1.0]] * 3)
    d = ray_mesh(head, origins, down)
    assert d[0] == pytest.approx(3.0 - 0.96, abs=0.01)  # the skull's front, 0.96 out
    assert d[1] == pytest.approx(-(0.96 - 0.5), abs=0.01)  # from inside: the nearer hit, behind
    assert d[2] == np.inf


def test_bundled_scenes_root_on_the_scalp_with_no_hair_inside_the_head(head):
    for path in sorted(SCENES.glob("*.toml")):
        if kind_of(path) != "hairstyle":
            continue
        style = load(path)
        groom = build(style, head=head)
        assert not inside(head, groom.points).any(), path.name
        for i, patch in enumerate(style.patches):
            assert patch.root == "scalp", (path.name, patch.name)
            s, scalp, _, missed = scalp_under_roots(patch.shell, head)
            assert not missed.any()
            rows = groom.patch == i
            under = np.stack([np.interp(groom.stu[rows, 0, 0], s, scalp[:, k]) for k in range(3)], axis=1)
            assert np.linalg.norm(groom.points[rows, 0] - under, axis=1).max() < 0.01, (path.name, patch.name)


def test_surface_roots_are_the_papers(small_text):
    # root = "surface" (the default): every strand starts on the shell at U1, at its depth u
    style = loads(small_text)
    patch = style.patches[0]
    assert patch.root == "surface"
    g = build(style)
    on_shell = patch.shell.to_world(g.stu[:, 0, 0], np.zeros(1), g.stu[:, 0, 2])
    np.testing.assert_allclose(g.points[:, 0], on_shell, atol=1e-12)


def test_scalp_roots_need_a_head(small_text):
    text = small_text.replace("thickness = 0.1", 'root = "scalp"\nthickness = 0.1') + '\n[render]\nhead = "none"\n'
    with pytest.raises(HairstyleError, match='render.head is "none"') as info:
        build(loads(text))
    assert info.value.key == "patch[0].root"
