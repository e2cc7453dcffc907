"""Hair rooted on the scalp (tsvpov.model.rooting), and no hair inside the head."""

import numpy as np
import pytest

from conftest import SCENES
from tsvpov.model.build import build
from tsvpov.util.errors import HairstyleError
from tsvpov.model.hug import patch_shell
from tsvpov.style.hairstyle import load, loads
from tsvpov.geometry.head import default_head, inside
from tsvpov.geometry.head import ray_mesh
from tsvpov.model.rooting import scalp_under_roots
from tsvpov.util.tomlfile import kind_of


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


@pytest.mark.slow
def test_bundled_scenes_root_on_the_scalp_with_no_hair_inside_the_head(head):
    for path in sorted(SCENES.glob("*.toml")):
        if kind_of(path) != "hairstyle":
            continue
        style = load(path)
        groom = build(style, head=head)
        assert not inside(head, groom.points).any(), path.name
        for i, patch in enumerate(style.patches):
            assert patch.root == "scalp", (path.name, patch.name)
            s, scalp, _, missed = scalp_under_roots(patch_shell(patch, head), head)
            assert not missed.any()
            rows = groom.patch == i
            under = np.stack([np.interp(groom.stu[rows, 0, 0], s, scalp[:, k]) for k in range(3)], axis=1)
            # within a hair's breadth of the scalp under the root curve, or of where root_gap
            # and root_spread moved it
            assert np.linalg.norm(groom.points[rows, 0] - under, axis=1).max() < 0.01 + patch.root_gap + patch.root_spread, (
                path.name, patch.name)
            if style.variation.any:  # the tips spread along the hair by 5% of its length at least
                ends = groom.length[rows]
                assert np.percentile(ends, 95) - np.percentile(ends, 5) >= 0.05, (path.name, patch.name)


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


def sunk_plate2(extra_strands="", extra_patch="", hairs=400):
    """Plate 2 with every control point pulled to 0.85 of its distance from the head's
    centre: its reference surface sinks into the head (about a quarter of the samples)."""
    import re

    def pull(m):
        return "[" + ", ".join(f"{0.85 * float(v):.4f}" for v in m.groups()) + "]"

    text = re.sub(r"\[(-?\d+\.\d+), (-?\d+\.\d+), (-?\d+\.\d+)\]", pull, (SCENES / "plate2.toml").read_text())
    text = text.replace("samples_per_segment = 4", "samples_per_segment = 4\n" + extra_strands + "\n")
    text = text.replace('root = "scalp"\n', 'root = "scalp"\n' + extra_patch + "\n")
    return loads(text).with_overrides(hairs=hairs)


def test_push_out_moves_every_sample_out_of_the_head_and_keeps_lengths(head):
    plain, pushed = build(sunk_plate2(), head=head), build(sunk_plate2("push_out = true"), head=head)
    sunk = inside(head, plain.points)
    assert sunk.mean() > 0.1  # the case this is for
    assert not inside(head, pushed.points).any()
    # each strand keeps its length (a last push may stretch a segment a little)
    length = [np.linalg.norm(np.diff(g.points, axis=1), axis=-1).sum(axis=1) for g in (plain, pushed)]
    np.testing.assert_allclose(length[1], length[0], rtol=0.01)
    # strands that were outside are untouched; the roots stay on the scalp
    clean = ~sunk.any(axis=1)
    assert clean.any()
    np.testing.assert_array_equal(pushed.points[clean], plain.points[clean])
    np.testing.assert_allclose(pushed.points[:, 0], plain.points[:, 0], atol=0.01)
    # pushed samples sit just outside: near the surface they crossed, not flung away
    moved = np.linalg.norm(pushed.points - plain.points, axis=-1)
    assert moved.max() < 0.3


def test_out_of_leaves_a_convex_solid_by_the_clearance(head):
    from tsvpov.geometry.head import out_of

    rng = np.random.default_rng(3)
    d = rng.normal(size=(500, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    d[:, 1] = 0.2 + np.abs(d[:, 1])  # the upper skull, away from the neck
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    pts = d * rng.uniform(0.6, 0.88, (500, 1))  # as deep as a sunk strand's samples
    assert inside(head, pts).all()
    out = out_of(head, pts, 0.01)
    assert not inside(head, out).any()
    # to just outside the skull (an ellipsoid of half-axes 0.9, 0.99, 0.96), about radially
    q = np.linalg.norm(out / [0.9, 0.99, 0.96], axis=1)
    assert np.all((q > 1.0) & (q < 1.03))
    cos = np.einsum("pk,pk->p", out / np.linalg.norm(out, axis=1)[:, None], d)
    assert cos.min() > 0.95


def test_push_out_and_hug_need_a_head(small_text):
    text = small_text.replace("samples_per_segment = 3", "samples_per_segment = 3\npush_out = true")
    with pytest.raises(HairstyleError, match='render.head is "none"') as info:
        build(loads(text + '\n[render]\nhead = "none"\n'))
    assert info.value.key == "strands.push_out"
    text = small_text.replace("thickness = 0.1", "hug = 0.05\nthickness = 0.1")
    with pytest.raises(HairstyleError, match='render.head is "none"') as info:
        build(loads(text + '\n[render]\nhead = "none"\n'))
    assert info.value.key == "patch[0].hug"


def _arc(points):
    """Arc length from the root at every sample : (n, K)."""
    seg = np.linalg.norm(np.diff(points, axis=1), axis=-1)
    return np.concatenate([np.zeros((len(points), 1)), np.cumsum(seg, axis=1)], axis=1)


@pytest.fixture(scope="module")
def long_hair(head):
    style = load(SCENES / "long.toml").with_overrides(hairs=2200)
    return style, build(style, head=head)


@pytest.fixture(scope="module")
def bob(head):
    style = load(SCENES / "bob.toml").with_overrides(hairs=2000)
    return style, build(style, head=head)


@pytest.mark.slow
@pytest.mark.parametrize("haircut, within", [("long_hair", 0.03), ("bob", 0.04)])
def test_hair_lies_on_the_skin_over_its_first_centimetre(head, haircut, within, request):
    style, groom = request.getfixturevalue(haircut)
    lie = {p.lie for p in style.patches}
    assert lie == {0.3}  # every patch of the bundled haircuts lays its strands on the skin
    # over the first 40% of lie (0.12: a centimetre on a head 19 across) every sample of the
    # top layer's strands is within 0.03 of the skull (the bob's, whose roots spread along
    # their strands and so press paths that had risen farther, 0.04), measured along the
    # ray to its centre
    top = np.isin(groom.patch, [i for i, p in enumerate(style.patches) if p.name != "under"]) & ~groom.free
    near = (_arc(groom.points) <= 0.4 * 0.3) & top[:, None]
    p = groom.points[near]
    towards = -p / np.linalg.norm(p, axis=1, keepdims=True)
    height = ray_mesh(head, p, towards, ahead=True)
    assert np.all(np.isfinite(height))
    assert np.all(height < within), np.percentile(height, [50, 99, 100])
    assert not inside(head, p).any()


@pytest.mark.slow
def test_a_parting_shows_scalp_and_a_hairline_thins_out(long_hair):
    style, groom = long_hair
    parted = [i for i, p in enumerate(style.patches) if p.root_gap]
    assert len(parted) == 8
    roots = groom.points[np.isin(groom.patch, parted) & ~groom.free, 0]
    # the roots stand back from the parting line (x = 0), most by nearly the whole gap (a
    # strand that leaves the parting slantwise moves less across it)
    assert np.abs(roots[:, 0]).min() > 0.4 * 0.012 and np.percentile(np.abs(roots[:, 0]), 5) > 0.5 * 0.012
    # towards the front hairline (s = 0 of left_front1) roots thin out and strands shorten
    # and grow finer, the short ones the fine ones; elsewhere every strand is whole
    i = [p.name for p in style.patches].index("left_front1")
    mine = (groom.patch == i) & ~groom.free
    s = groom.stu[mine, 0, 0]
    edge, inner = s < 0.03, (s > 0.3) & (s < 0.33)
    assert edge.sum() < 0.6 * inner.sum()
    assert groom.length[mine][edge].mean() < 0.85 * groom.length[mine][inner].mean()
    thick = groom.thickness[mine]
    assert thick[edge].mean() < 0.9 and thick[edge].min() >= 0.5 and np.all(thick[inner] == 1.0)
    assert np.corrcoef(thick[edge], groom.length[mine][edge])[0, 1] > 0.9
    hairless = [i for i, p in enumerate(style.patches) if p.hairline == "none"]
    assert np.all(groom.thickness[np.isin(groom.patch, hairless) | groom.free] == 1.0)


def test_lie_and_root_gap_need_scalp_roots(small_text):
    with pytest.raises(HairstyleError, match=r'patch\[0\]\.lie: .*root = "scalp"'):
        loads(small_text.replace("[[patch]]", "[[patch]]\nlie = 0.2", 1))
    with pytest.raises(HairstyleError, match=r"patch\[0\]\.hairline: .*none, s0, s1, both"):
        loads(small_text.replace("[[patch]]", '[[patch]]\nhairline = "front"', 1))


def plate2(extra_patch, hairs=400):
    text = (SCENES / "plate2.toml").read_text().replace('root = "scalp"\n', 'root = "scalp"\n' + extra_patch + "\n")
    return loads(text).with_overrides(hairs=hairs)


def test_spread_roots_cover_a_band_the_deepest_strands_farthest_from_the_root_curve(head):
    gapped = build(plate2("lie = 0.3\nroot_gap = 0.01"), head=head)
    spread = build(plate2("lie = 0.3\nroot_gap = 0.01\nroot_spread = 0.2"), head=head)
    patch = plate2("").patches[0]
    s, scalp, _, _ = scalp_under_roots(patch_shell(patch, head), head)
    rows = ~spread.free
    under = np.stack([np.interp(spread.stu[rows, 0, 0], s, scalp[:, k]) for k in range(3)], axis=1)
    away = {name: np.linalg.norm(g.points[rows, 0] - under, axis=1) for name, g in (("gap", gapped), ("spread", spread))}
    # the gap alone leaves every root near the curve; spread, they cover a band 0.2 wide
    assert away["gap"].max() < 0.03
    assert np.percentile(away["spread"], 95) > 0.15 and away["spread"].min() < 0.03
    # evenly over it (so the hair thins out towards the curve), the deepest strands farthest
    assert 0.3 < np.mean(away["spread"] < 0.11) < 0.7
    assert np.corrcoef(spread.stu[rows, 0, 2], away["spread"])[0, 1] < -0.9
    # every root on the skin, none inside the head
    root = spread.points[rows, 0]
    height = ray_mesh(head, root, -root / np.linalg.norm(root, axis=1, keepdims=True), ahead=True)
    assert np.all(height < 0.012), np.percentile(height, [50, 99, 100])
    assert not inside(head, spread.points).any()
    # each strand starts farther along its own path; its tip stays where it was
    np.testing.assert_allclose(spread.points[rows, -1], gapped.points[rows, -1], atol=1e-9)


def test_root_spread_needs_scalp_roots_that_lie_on_the_skin(small_text):
    with pytest.raises(HairstyleError, match=r'patch\[0\]\.root_spread: .*root = "scalp"'):
        loads(small_text.replace("[[patch]]", "[[patch]]\nroot_spread = 0.1", 1))
    with pytest.raises(HairstyleError, match=r"patch\[0\]\.root_spread: .*needs lie"):
        plate2("root_spread = 0.1")
