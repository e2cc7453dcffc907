"""Guide curves in (tsvpov.style.guides): USD, OBJ and .hair read as polylines in tsvpov's
world; rows, rings and grids of guides made into patches; the round trip from `build -o`."""

import re

import numpy as np
import pytest

from conftest import SCENES
from tsvpov.exchange import formats as export
from tsvpov.model.build import build
from tsvpov.style.guides import filled, GuideError, pairs, read_guides
from tsvpov.style.hairstyle import load, loads
from tsvpov.util.errors import HairstyleError

pxr = pytest.importorskip("pxr")
from pxr import Gf, Usd, UsdGeom, Vt  # noqa: E402


def usd_curves(path, curves, *, up="Y", meters=0.1, xform=None, prim="/Hair/guides"):
    """A USD stage of one BasisCurves prim holding ``curves`` (a list of (n, 3)), under an
    Xform with the matrix ``xform`` (4×4, row vectors) if given."""
    stage = Usd.Stage.CreateNew(str(path))
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z if up == "Z" else UsdGeom.Tokens.y)
    UsdGeom.SetStageMetersPerUnit(stage, meters)
    parent = UsdGeom.Xform.Define(stage, prim.rsplit("/", 1)[0])
    if xform is not None:
        parent.AddTransformOp().Set(Gf.Matrix4d(*np.asarray(xform, float).ravel()))
    c = UsdGeom.BasisCurves.Define(stage, prim)
    c.CreateCurveVertexCountsAttr(Vt.IntArray([len(x) for x in curves]))
    c.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, p)) for x in curves for p in x]))
    stage.Save()
    return path


def fan(n=6, radius=1.0, length=1.5, points=9):
    """``n`` guides rooted round a circle over the top of a head of ``radius``, falling out
    and down : list of (points, 3)."""
    out = []
    for k in range(n):
        phi = 2 * np.pi * k / n
        out.append(np.stack([np.array([np.sin(phi) * (0.4 + 0.6 * x), radius * 1.1 - length * x ** 2,
                                       np.cos(phi) * (0.4 + 0.6 * x)]) for x in np.linspace(0, 1, points)]))
    return out


# reading ------------------------------------------------------------------------------------

def test_usd_that_build_writes_reads_back_exactly(small_groom, tmp_path):
    path = tmp_path / "groom.usda"
    export.write(small_groom, path)
    g = read_guides(path, meters_per_unit=0.1)
    n, K, _ = small_groom.points.shape
    assert len(g.counts) == n and set(g.counts.tolist()) == {K}
    np.testing.assert_allclose(g.points.reshape(n, K, 3), small_groom.points, atol=1e-6)
    name = small_groom.patch_names[0]
    assert len(g.select(name)) == int(np.sum(small_groom.patch == 0))
    assert len(g.select(f"/Groom/Hair/{name}")) == len(g.select("Hair")) == n


def test_usd_turns_z_up_scales_units_and_applies_transforms(tmp_path):
    curve = np.array([[0.0, 0.0, 0.0], [1.0, 2.0, 3.0]])
    move = np.eye(4)
    move[3, :3] = [0.5, 0.0, 0.0]  # USD's row vectors: the translation is the last row
    path = usd_curves(tmp_path / "blender.usda", [curve], up="Z", meters=1.0, xform=move)
    g = read_guides(path, meters_per_unit=0.1)
    moved = curve + [0.5, 0.0, 0.0]
    expected = np.column_stack([moved[:, 0], moved[:, 2], -moved[:, 1]]) * 10.0  # z up → y up; metres → 0.1
    np.testing.assert_allclose(g.points, expected, atol=1e-5)


def test_obj_segments_join_into_curves_in_their_groups(tmp_path):
    # a three-vertex polyline in group a; in group b, a curve of two-point segments written
    # out of order, with negative and v/vt references
    text = """\
v 0 0 0
v 0 1 0
v 0 2 0
v 1 0 0
v 1 1 0
v 1 2 1
v 1 3 1
g a
l 1 2 3
g b
l 5 6
l 4/1 5/2
l -2 -1
"""
    (tmp_path / "g.obj").write_text(text)
    g = read_guides(tmp_path / "g.obj", meters_per_unit=0.1)
    assert g.counts.tolist() == [3, 4]
    np.testing.assert_array_equal(g.points[3:], [[1, 0, 0], [1, 1, 0], [1, 2, 1], [1, 3, 1]])
    assert g.select("a").tolist() == [0] and g.select("b").tolist() == [1]


def test_obj_and_hair_that_build_writes_read_back(small_groom, tmp_path):
    n, K, _ = small_groom.points.shape
    for name in ("groom.obj", "groom.hair"):
        export.write(small_groom, tmp_path / name)
        g = read_guides(tmp_path / name, meters_per_unit=0.1)
        np.testing.assert_allclose(g.points.reshape(n, K, 3), small_groom.points, atol=1e-5)
    assert len(read_guides(tmp_path / "groom.obj", meters_per_unit=0.1).select(small_groom.patch_names[0])) == n


def test_resampling_is_by_arc_length(tmp_path):
    (tmp_path / "g.obj").write_text("v 0 0 0\nv 0 0.1 0\nv 0 3 0\nl 1 2 3\n")
    g = read_guides(tmp_path / "g.obj", meters_per_unit=0.1)
    np.testing.assert_allclose(g.resampled(np.array([0]), 4)[0, :, 1], [0.0, 1.0, 2.0, 3.0])


BAD_OBJ = {
    "v 0 0 0\nv 0 1 0\nv 0 2 0\nl 1 2\nl 1 3\n": "branch",
    "v 0 0 0\nv 0 1 0\nv 1 1 0\nl 1 2\nl 2 3\nl 3 1\n": "closes on itself",
    "v 0 0 0\nv nan 1 0\nl 1 2\n": "not a finite number",
    "v 0 0 0\nv 0 1\nl 1 2\n": "line 2: a vertex needs three numbers",
    "v 0 0 0\nv 0 1 0\nl 1 7\n": "line 3: a polyline needs two or more vertices defined above it",
    "v 0 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\n": "no polylines",
    "v 0 0 0\nv 0 0 0\nl 1 2\n": "has no length",
}


@pytest.mark.parametrize("text", list(BAD_OBJ))
def test_bad_obj_guides_are_refused_with_what_is_wrong(tmp_path, text):
    (tmp_path / "g.obj").write_text(text)
    with pytest.raises(GuideError, match=BAD_OBJ[text]) as e:
        g = read_guides(tmp_path / "g.obj", meters_per_unit=0.1)
        g.resampled(np.arange(len(g.counts)), 5)
    assert "g.obj" in str(e.value)


def test_bad_usd_guides_are_refused(tmp_path):
    one = usd_curves(tmp_path / "one.usda", [np.zeros((1, 3)), np.ones((3, 3))])
    with pytest.raises(GuideError, match="curve 0 of /Hair/guides has 1 point; a guide needs at least two"):
        read_guides(one, meters_per_unit=0.1)
    nan = usd_curves(tmp_path / "nan.usda", [np.array([[0, 0, 0], [np.nan, 1, 0]])])
    with pytest.raises(GuideError, match="curve 0 of /Hair/guides has a point that is not a finite number"):
        read_guides(nan, meters_per_unit=0.1)
    # a layer that brings in another file is refused before anything is composed
    stage = Usd.Stage.CreateNew(str(tmp_path / "refers.usda"))
    stage.DefinePrim("/Hair").GetReferences().AddReference(str(one))
    stage.Save()
    with pytest.raises(GuideError, match="brings in other files"):
        read_guides(tmp_path / "refers.usda", meters_per_unit=0.1)
    empty = Usd.Stage.CreateNew(str(tmp_path / "empty.usda"))
    empty.DefinePrim("/Nothing", "Xform")
    empty.Save()
    with pytest.raises(GuideError, match="no BasisCurves"):
        read_guides(tmp_path / "empty.usda", meters_per_unit=0.1)


def test_choosing_curves(tmp_path):
    path = usd_curves(tmp_path / "g.usda", fan(4))
    g = read_guides(path, meters_per_unit=0.1)
    assert g.select([2, 0]).tolist() == [2, 0]
    with pytest.raises(GuideError, match="no group 'crown'; its groups are '/Hair/guides'"):
        g.select("crown")
    with pytest.raises(GuideError, match="has 4 curves, numbered 0 to 3; it has no curve 4"):
        g.select([1, 4])


# layouts ------------------------------------------------------------------------------------

def test_a_ring_joins_neighbours_round_it_whatever_the_file_order():
    G = np.stack(fan(8))
    shuffled = G[[3, 0, 6, 1, 7, 2, 5, 4]]
    patches = pairs(shuffled, np.zeros(3), closed=True)
    assert len(patches) == 8
    roots = shuffled[:, 0]
    for b in patches:
        azimuth = np.degrees(np.arctan2(roots[list(b.guides), 0], roots[list(b.guides), 2]))
        assert abs((azimuth[1] - azimuth[0] + 180.0) % 360.0 - 180.0) == pytest.approx(45.0)  # neighbours round it
        np.testing.assert_array_equal(b.v1, shuffled[b.guides[0]])
        # the root curve bows round the head: its middle is as far out as its ends
        assert np.linalg.norm(b.u1[1]) == pytest.approx(np.linalg.norm(b.u1[0]), rel=1e-9)
    assert len(pairs(shuffled[:3], np.zeros(3), closed=False)) == 2


@pytest.mark.parametrize("closed, count, words", [(True, 1, "a ring needs at least 3 guides, and it has 1"),
                                                  (True, 2, 'use layout = "row" for two'),
                                                  (False, 1, "a row needs at least 2 guides")])
def test_too_few_guides_for_a_layout(closed, count, words):
    with pytest.raises(GuideError, match=re.escape(words)):
        pairs(np.stack(fan(8))[:count], np.zeros(3), closed=closed)


def test_a_grid_of_strands_filling_a_shell_gives_back_its_surface_and_thickness():
    # straight strands spread evenly through a curved shell 0.1 thick over the surface
    # y = 1 + 0.3 x², x in [-1, 1], running along z; the normal points up (away from below)
    rng = np.random.default_rng(3)
    k, T = 3000, 0.1
    s, u = rng.random(k), rng.random(k)
    x = 2 * s - 1
    n = np.stack([-0.6 * x, np.ones(k), np.zeros(k)], axis=1)
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    base = np.stack([x, 1 + 0.3 * x ** 2, np.zeros(k)], axis=1) + T * u[:, None] * n
    z = np.linspace(0.0, 2.0, 64)
    F = base[:, None, :] + z[None, :, None] * np.array([0.0, 0.0, 1.0])
    b = filled(F, np.array([0.0, -5.0, 1.0]), None, 9)
    assert b.thickness == pytest.approx(T, rel=0.05)
    for side, edge in ((b.v1, -1.0), (b.v2, 1.0)):
        if side[0, 0] * edge < 0:
            side = b.v2 if side is b.v1 else b.v1
        np.testing.assert_allclose(side[:, 0], edge, atol=0.03)  # the sides reach the edges, to 1.5% of the width
        # on the inner surface, to a third of its depth (the edges are carried on linearly from
        # the stations, half a station, over a surface curved about as much as a skull)
        np.testing.assert_allclose(side[:, 1], 1 + 0.3 * side[:, 0] ** 2, atol=0.03)
    np.testing.assert_allclose(b.u1[:, 1], 1 + 0.3 * b.u1[:, 0] ** 2, atol=0.03)


def test_a_grid_needs_enough_guides_or_a_thickness():
    G = np.stack(fan(8, points=64))
    with pytest.raises(GuideError, match="too few to measure its depth"):
        filled(G, np.zeros(3), None, 9)
    with pytest.raises(GuideError, match="at least 4 guides"):
        filled(G[:3], np.zeros(3), 0.1, 9)


# in a hairstyle -----------------------------------------------------------------------------

GUIDED = """\
[[patch]]
name = "crown"
guides = "g.usda"
layout = "ring"
hairs = 600
thickness = 0.05
{extra}
[[patch.comb]]
teeth = 3
z0 = 0.05
z1 = 0.1
"""


def guided(tmp_path, extra="", text=GUIDED):
    usd_curves(tmp_path / "g.usda", fan(6))
    (tmp_path / "s.toml").write_text(text.format(extra=extra))
    return tmp_path / "s.toml"


def test_a_ring_in_a_hairstyle_makes_patches_that_share_its_hair(tmp_path):
    style = load(guided(tmp_path))
    assert [p.name for p in style.patches] == [f"crown_{k}" for k in range(1, 7)]
    assert sum(p.hairs for p in style.patches) == 600
    assert all(not p.shell.flip for p in style.patches)  # s runs so that ds × dt points out
    from tsvpov.model.shell import outward_fraction
    assert all(outward_fraction(p.shell, style.center) == 1.0 for p in style.patches)
    groom = build(style)
    assert groom.points.shape[0] == 600


@pytest.mark.parametrize("extra, key, words", [
    ("u1 = [[0, 0, 0], [1, 0, 0]]", "patch[0].u1", "give either the guides or the four curves"),
    ("flip_normal = true", "patch[0].flip_normal", "is chosen from the guides"),
    ('curves = "nothing"', "patch[0].curves", "g.usda has no group 'nothing'"),
    ("curves = [0, 9]", "patch[0].curves", "it has no curve 9"),
    ("curves = 3", "patch[0].curves", "must be a group of the guide file"),
    ("guide_points = 2", "patch[0].guide_points", "must be >= 3"),
])
def test_guide_keys_are_checked(tmp_path, extra, key, words):
    with pytest.raises(HairstyleError, match=re.escape(words)) as e:
        load(guided(tmp_path, extra))
    assert e.value.key == key


def test_a_ring_needs_a_thickness_and_guides_need_a_file(tmp_path):
    with pytest.raises(HairstyleError, match="a ring of guides draws only its reference surface"):
        load(guided(tmp_path, text=GUIDED.replace("thickness = 0.05\n", "")))
    with pytest.raises(HairstyleError, match="needs guides"):
        loads('[[patch]]\nthickness = 0.1\nlayout = "ring"\nu1 = [[0,0,0],[1,0,0]]\nu2 = [[0,-1,0],[1,-1,0]]\n'
              'v1 = [[0,0,0],[0,-1,0]]\nv2 = [[1,0,0],[1,-1,0]]\n')
    with pytest.raises(HairstyleError, match="leaves the hairstyle's folder"):
        load(guided(tmp_path, text=GUIDED.replace('"g.usda"', '"../g.usda"')))


def test_the_bundled_guide_scene_reads_its_ring():
    style = load(SCENES / "guides.toml")
    assert [p.name for p in style.patches] == [f"crown_{k}" for k in range(1, 17)]
    assert style.hairs == 14000
    # the guides were written z up in metres; read y up at 0.1 m a unit, they sit on the
    # bundled head: every root within reach of the skull (radius about 1)
    roots = np.stack([p.shell.surface.u1.points for p in style.patches]).reshape(-1, 3)
    assert np.all((np.linalg.norm(roots, axis=1) > 0.9) & (np.linalg.norm(roots, axis=1) < 1.15)) and roots[:, 1].min() > 0.8


def test_a_failing_guide_file_writes_nothing(run, tmp_path):
    (tmp_path / "g.obj").write_text("v 0 0 0\nv 0 nan 0\nl 1 2\n")
    text = GUIDED.replace('"g.usda"', '"g.obj"').format(extra="")
    (tmp_path / "s.toml").write_text(text)
    result = run("build", tmp_path / "s.toml", "-o", tmp_path / "out.npz")
    assert result.exit_code == 2 and "g.obj" in result.output and "patch[0].guides" in result.output, result.output
    assert "Traceback" not in result.output and not (tmp_path / "out.npz").exists()


# the round trip -----------------------------------------------------------------------------

#: How near the strands of a haircut rebuilt from its own strands lie to the original's:
#: 95% of each one's samples within this of the other's (world units; the bundled skull's
#: half-width is 0.96, and 0.05 is 5 mm at the default 0.1 m a unit). Measured on
#: 2026-12-25 with a quarter of their hair, as here: bob 0.042, long 0.045 at worst (at their
#: full counts 0.032 and 0.039); the same quarter hairstyle with another seed gives 0.015.
ROUND_TRIP = 0.05


def as_guides(text, guide_file):
    """A hairstyle's text with each patch's four curves and thickness replaced by its own
    strands in ``guide_file``, as a grid."""
    out, name = [], None
    for line in text.splitlines():
        m = re.match(r'name = "(\w+)"', line)
        name = m.group(1) if m else name
        if re.match(r"(u1|u2|v1|v2|thickness) = ", line):
            if line.startswith("u1"):
                out += [f'guides = "{guide_file}"', f'curves = "{name}"', 'layout = "grid"']
            continue
        out.append(line)
    return "\n".join(out) + "\n"


def near(p, q):
    """For each point of ``p`` (a, 3), the distance to the nearest of ``q`` (b, 3)."""
    out, q2 = np.empty(len(p)), np.einsum("ij,ij->i", q, q)
    for i in range(0, len(p), 512):
        x = p[i:i + 512]
        out[i:i + 512] = np.sqrt(np.maximum((np.einsum("ij,ij->i", x, x)[:, None] - 2 * x @ q.T + q2).min(axis=1), 0))
    return out


@pytest.mark.slow
@pytest.mark.parametrize("name, suffix", [("bob", ".usda"), ("long", ".obj")])
def test_a_bundled_haircut_read_back_as_guides_lies_where_it_was(tmp_path, name, suffix):
    text = re.sub(r"(?m)^hairs = (\d+)", lambda m: f"hairs = {int(m.group(1)) // 4}", (SCENES / f"{name}.toml").read_text())
    (tmp_path / "original.toml").write_text(text)
    original = build(load(tmp_path / "original.toml"))
    export.write(original, tmp_path / f"strands{suffix}")
    (tmp_path / "again.toml").write_text(as_guides(text, f"strands{suffix}"))
    again = build(load(tmp_path / "again.toml"))
    assert again.patch_names == original.patch_names
    rng = np.random.default_rng(0)
    for k, patch in enumerate(original.patch_names):
        a = original.points[original.patch == k][:, ::2].reshape(-1, 3)
        b = again.points[again.patch == k][:, ::2].reshape(-1, 3)
        some_a, some_b = a[rng.choice(len(a), 2000, replace=False)], b[rng.choice(len(b), 2000, replace=False)]
        assert np.percentile(near(some_b, a), 95) < ROUND_TRIP, patch
        assert np.percentile(near(some_a, b), 95) < ROUND_TRIP, patch


@pytest.mark.parametrize("curves, layout, words", [
    ([np.zeros((1, 3)), np.ones((4, 3))], "grid", "has 1 point; a guide needs at least two"),
    ([np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])], "ring", "a ring needs at least 3 guides, and it has 1"),
    ([np.array([[0.0, 1.0, 0.0], [np.nan, 0.0, 1.0]])] * 3, "ring", "not a finite number"),
])
def test_bad_guides_get_one_clear_error_and_nothing_is_written(run, tmp_path, curves, layout, words):
    usd_curves(tmp_path / "g.usda", curves)
    (tmp_path / "s.toml").write_text(GUIDED.replace('"ring"', f'"{layout}"').format(extra=""))
    result = run("build", tmp_path / "s.toml", "-o", tmp_path / "out.usda")
    assert result.exit_code == 2 and words in result.output, result.output
    assert len(result.output.strip().splitlines()) == 1 and "Traceback" not in result.output
    assert sorted(p.name for p in tmp_path.iterdir()) == ["g.usda", "s.toml"]


def test_an_animation_of_a_guided_hairstyle_changes_its_digest_with_the_guides(tmp_path):
    # frames are re-rendered when what made them changes: the guide file a key reads too
    from tsvpov.anim.keys import load_animation

    style = guided(tmp_path)
    (tmp_path / "anim.toml").write_text(f'fps = 12\n[[key]]\nframe = 1\nhairstyle = "{style.name}"\n'
                                        f'[[key]]\nframe = 4\nhairstyle = "{style.name}"\n')
    before = load_animation(tmp_path / "anim.toml").digest()
    assert load_animation(tmp_path / "anim.toml").digest() == before
    usd_curves(tmp_path / "g.usda", fan(6, length=1.4))
    assert load_animation(tmp_path / "anim.toml").digest() != before


def test_a_guide_file_too_large_is_refused_before_it_is_read(tmp_path, monkeypatch):
    from tsvpov.style import guides

    (tmp_path / "g.obj").write_text("v 0 0 0\nv 0 1 0\nl 1 2\n" * 60_000)  # 1.3 MiB
    monkeypatch.setattr(guides, "MAX_GUIDE_BYTES", 1 << 20)
    with pytest.raises(GuideError, match="is 1.3 MiB, more than the 1 MiB a guide file may be"):
        read_guides(tmp_path / "g.obj", meters_per_unit=0.1)


def test_guides_that_cannot_make_a_patch_say_which_and_what_to_do(tmp_path):
    # two guides of a row that cross each other: the patch between them folds
    a = np.array([[0.0, 1.0, 0.0], [0.5, 0.0, 0.0], [1.0, -1.0, 0.0]])
    b = np.array([[1.0, 1.0, 0.0], [0.5, 0.0, 0.0], [0.0, -1.0, 0.0]])
    usd_curves(tmp_path / "g.usda", [a, b])
    (tmp_path / "s.toml").write_text(GUIDED.replace('"ring"', '"row"').format(extra=""))
    with pytest.raises(HairstyleError, match="the patch between curve 0 of /Hair/guides and curve 1 of /Hair/guides "
                                             "of g.usda cannot be a patch: .*move or drop one of these guides"):
        load(tmp_path / "s.toml")
