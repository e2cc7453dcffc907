"""The strands' include (tsvpov.render.pov.hair), its text (tsvpov.render.pov.text) and what the camera
sees of the hair (tsvpov.render.pov.visibility), on numbers; POV-Ray renders are in test_render."""

import re
from types import SimpleNamespace

import numpy as np
import pytest

from tsvpov.render.pov import hair, text
from tsvpov.render.pov.hair import COLOR_TOLERANCE, MAX_KEYS, PIECE_SEGMENTS, kept_samples, write_hair

_SWEEP = re.compile(r"sphere_sweep\{linear_spline (\d+)(.*)")
_POINT = re.compile(r"<\s*([-\d.]+),\s*([-\d.]+),\s*([-\d.]+)>\s*([-\d.]+)")
_TEXTURE = re.compile(r"texture\{pigment\{gradient<([^>]*)>color_map\{(.*)\}scale\s*([-\d.]+) translate<([^>]*)>\}")
_ENTRY = re.compile(r"\[\s*([\d.]+) rgb<([^>]*)>\]")


def objects(path):
    """The include's objects: [(sweeps [(q, (q, 4) points+radius)], texture dict)]."""
    out, sweeps, opened = [], [], 0
    for line in path.read_text().splitlines():
        if line.startswith("union{"):
            opened += 1
        elif line.startswith("sphere_sweep"):
            q, rest = _SWEEP.match(line).groups()
            pts = np.array([[float(v) for v in m] for m in _POINT.findall(rest)])
            assert len(pts) == int(q)
            sweeps.append(pts)
        elif line.startswith("texture"):
            axis, entries, scale, origin = _TEXTURE.match(line).groups()
            keys = np.array([[float(k), *map(float, c.split(","))] for k, c in _ENTRY.findall(entries)])
            out.append((sweeps, dict(axis=np.array([float(v) for v in axis.split(",")]), keys=keys,
                                     scale=float(scale), origin=np.array([float(v) for v in origin.split(",")]))))
            sweeps = []
    assert not sweeps and opened == sum(len(s) > 1 for s, _ in out)
    return out


def colour_at(texture, p):
    """What POV-Ray's gradient and color_map give at point p."""
    x = ((p - texture["origin"]) / texture["scale"]) @ texture["axis"]
    x = x % 1.0
    k = texture["keys"]
    return np.array([np.interp(x, k[:, 0], k[:, c]) for c in (1, 2, 3)])


def strands(K=41):
    t = np.linspace(0.0, 1.0, K)
    straight = np.stack([0.1 * np.sin(3 * t), -t, 0.05 * t], axis=1)
    curl = np.stack([0.1 * np.cos(9 * t), -0.3 * t + 0.08 * np.sin(9 * t), 0.02 * t], axis=1)  # turns back
    cut = straight + [0.0, 0.0, 0.2]
    cut[25:] = cut[25]  # cut short after 25 segments (tsvpov.model.variation)
    points = np.stack([straight, straight + [0.3, 0, 0], cut, curl + [0.6, 0, 0]])
    rng = np.random.default_rng(1)
    colors = 0.2 + 0.6 * np.cumsum(rng.uniform(0, 1, (4, K, 3)), axis=1) / K
    return points, np.linspace(0.004, 0.001, K), colors


@pytest.mark.parametrize("form", ["segments", "pieces"])
def test_every_written_point_gets_its_own_colour_from_the_strand_texture(tmp_path, form):
    points, radius, colors = strands()
    path = tmp_path / "hair.inc"
    write_hair(path, points, radius, colors, baked=True, strands=form)
    found = 0
    for sweeps, texture in objects(path):
        assert texture["keys"][:, 0].min() >= 0.1 - 1e-9 and texture["keys"][:, 0].max() <= 0.9 + 1e-9
        assert np.all(np.diff(texture["keys"][:, 0]) >= 0)
        for pts in sweeps:
            for p in pts:
                s, k = np.argwhere(np.all(np.abs(points - p[:3]) < 2e-5, axis=-1))[0]
                np.testing.assert_allclose(colour_at(texture, points[s, k]), colors[s, k], atol=2e-4)
                found += 1
    assert found > 0


def test_a_strand_that_turns_back_is_cut_into_runs_each_going_one_way(tmp_path):
    points, radius, colors = strands()
    path = tmp_path / "hair.inc"
    write_hair(path, points[3:], radius, colors[3:], baked=True, strands="segments")
    runs = objects(path)
    along = (points[3] - points[3, 0]) @ ((points[3, -1] - points[3, 0]) / np.linalg.norm(points[3, -1] - points[3, 0]))
    reversals = np.sum(np.diff(np.sign(np.diff(along))) != 0)
    assert len(runs) == reversals + 1 > 2
    for sweeps, texture in runs:  # within a run the points move one way along its axis
        pts = np.concatenate([s[:, :3] for s in sweeps])
        x = pts @ texture["axis"]
        assert np.all(np.diff(np.sort(x)) >= 0) and x.max() - x.min() > 0
    # a reversal shorter than the slack stays in its run
    axis, _, turns = hair.strand_runs(points[3:], np.ones((1, len(along)), dtype=bool), np.full((1, len(along)), 1.0))
    assert not turns.any()


def test_pieces_join_up_to_four_segments_and_a_cut_strand_ends_at_its_cut(tmp_path):
    points, radius, colors = strands()
    path = tmp_path / "hair.inc"
    write_hair(path, points[:3], radius, colors[:3], baked=True, strands="pieces")
    assert PIECE_SEGMENTS == 4
    runs = objects(path)
    assert len(runs) == 3  # one union per straight strand, each with one texture
    counts = [sorted(len(s) for s in sweeps) for sweeps, _ in runs]
    assert counts[0] == counts[1] == [5] * 10  # 40 segments
    assert counts[2] == [2] + [5] * 6  # 25: six pieces of four, one of one
    np.testing.assert_allclose(runs[2][0][-1][-1, :3], points[2, 25], atol=1e-5)  # it ends at its cut
    segments = tmp_path / "segments.inc"
    write_hair(segments, points[:3], radius, colors[:3], baked=True, strands="segments")
    assert sum(len(s) for s, _ in objects(segments)) == 40 + 40 + 25


@pytest.mark.parametrize("form", ["segments", "pieces"])
def test_a_tile_writes_the_whole_images_sweeps_over_the_segments_it_reaches_with_their_textures(tmp_path, form):
    points, radius, colors = strands()
    tolerance = np.full(points.shape[:2], 2e-3)  # simplified: the samples written are the whole strand's
    reach = np.zeros((4, points.shape[1] - 1), dtype=bool)
    reach[:, 13:19] = True  # a band across every strand, cutting runs and sweeps
    reach[3, :] = False  # a strand the tile does not reach
    paths = {name: tmp_path / f"{name}.inc" for name in ("whole", "tile")}
    write_hair(paths["whole"], points, radius, colors, baked=True, strands=form, tolerance=tolerance)
    write_hair(paths["tile"], points, radius, colors, baked=True, strands=form, tolerance=tolerance, reach=reach)
    whole, tile = objects(paths["whole"]), objects(paths["tile"])  # a union for every run of two sweeps or more

    def where(sweep):  # the strand and the samples a sweep runs between
        ends = [np.argwhere(np.all(np.abs(points - p[:3]) < 2e-5, axis=-1))[0] for p in (sweep[0], sweep[-1])]
        return ends[0][0], ends[0][1], ends[1][1]

    def same(a, b):
        return all(np.array_equal(a[key], b[key]) for key in ("axis", "keys", "scale", "origin"))

    expected = []
    for sweeps, texture in whole:
        over = [s for s in sweeps if reach[where(s)[0], where(s)[1]:where(s)[2]].any()]
        if over:
            expected.append((over, texture))
    assert len(tile) == len(expected) and 0 < len(tile) < len(whole)
    for (sweeps, texture), (want, want_texture) in zip(tile, expected):
        assert same(texture, want_texture)
        assert len(sweeps) == len(want) and all(np.array_equal(a, b) for a, b in zip(sweeps, want))


def test_long_strands_split_their_colour_maps_at_povrays_limit(tmp_path):
    K = 3 * MAX_KEYS
    t = np.linspace(0.0, 1.0, K)
    points = np.stack([np.zeros(K), -t, np.zeros(K)], axis=1)[None]
    colors = np.repeat(np.linspace(0.1, 0.9, K)[None, :, None], 3, axis=2)
    path = tmp_path / "hair.inc"
    write_hair(path, points, np.full(K, 0.002), colors, baked=True, strands="segments")
    runs = objects(path)
    assert len(runs) == 4 and all(len(tex["keys"]) <= MAX_KEYS for _, tex in runs)


def test_simplifying_leaves_out_only_samples_on_the_line_between_their_neighbours():
    K = 33
    t = np.linspace(0.0, 1.0, K)
    straight = np.stack([t, np.zeros(K), np.zeros(K)], axis=1)
    bent = straight.copy()
    bent[20:, 1] = 0.5 * (t[20:] - t[20])  # a kink at sample 20
    wavy = np.stack([t, 0.05 * np.sin(20 * t), np.zeros(K)], axis=1)
    points = np.stack([straight, bent, wavy, straight])
    forced = np.zeros((4, K), dtype=bool)
    forced[3, 9] = True
    keep = kept_samples(points, np.full((4, K), 1e-3), forced)
    assert keep[:, 0].all() and keep[:, -1].all()  # roots and tips
    assert keep[0].sum() == 2  # straight: one segment
    assert keep[1, 20] and keep[1].sum() < 8  # the kink stays
    assert keep[2].sum() > 20  # a wave at a tolerance far below its size keeps its samples
    assert keep[3, 9] and keep[3].sum() < 12  # a forced sample stays
    for s in range(4):  # every left-out sample is within the tolerance of its kept neighbours' segment
        kept = np.flatnonzero(keep[s])
        for a, b in zip(kept[:-1], kept[1:]):
            u = (points[s, b] - points[s, a]) / np.linalg.norm(points[s, b] - points[s, a])
            for k in range(a + 1, b):
                p = points[s, k] - points[s, a]
                assert np.linalg.norm(p - (p @ u) * u) <= 1e-3 + 1e-12


def test_simplified_colour_maps_keep_every_colour_within_the_tolerance(tmp_path):
    points, radius, colors = strands()
    colors[:, 10:20] = colors[:, 10:11]  # a flat stretch: its entries can go
    path = tmp_path / "hair.inc"
    write_hair(path, points, radius, colors, baked=True, strands="segments", tolerance=np.full(points.shape[:2], 1e-4))
    runs = objects(path)
    entries = sum(len(tex["keys"]) for _, tex in runs)
    assert entries < points.shape[0] * points.shape[1] * 0.9
    for sweeps, texture in runs:
        for pts in sweeps:
            for p in pts:
                s, k = np.argwhere(np.all(np.abs(points - p[:3]) < 2e-5, axis=-1))[0]
                np.testing.assert_allclose(colour_at(texture, points[s, k]), colors[s, k], atol=COLOR_TOLERANCE + 2e-4)


def test_fixed_width_numbers_read_back_as_the_numbers_rounded():
    rng = np.random.default_rng(3)
    values = np.concatenate([rng.uniform(-9.99, 9.99, 2000), [0.0, -0.0, -0.000004, 0.000005, 9.999994]])
    out = text.fixed(values, 1, 5)
    assert out.shape == (values.size, 8)
    back = np.array([float(bytes(row).decode()) for row in out])
    np.testing.assert_allclose(back, np.round(values, 5), atol=1e-12)
    assert bytes(out[-3]).decode() == " 0.00000"  # no "-0"
    assert text.integer_digits(values, 5) == 1 and text.integer_digits([99.999996], 5) == 3
    with pytest.raises(ValueError):
        text.fixed([10.0], 1, 5)


def test_assemble_puts_lines_of_every_layout_in_key_order():
    a = text.Layout("a", (1, 2), "\n")
    b = text.Layout("bb", (2, 1), ";")
    assert a.width % text.ALIGN == 0 and b.width % text.ALIGN == 0
    got = text.assemble([(a.fill([[1.5], [2.25]]), [2, 0]), (b.fill([[-3.0]]), [1])])
    assert got.decode().split() == ["a", "2.25", "bb-03.0;a", "1.50"]


@pytest.mark.slow
def test_hair_behind_the_head_is_left_out_and_hair_it_may_shadow_on_the_seen_head_stays():
    from tsvpov.geometry.head import Mesh
    from tsvpov.render.pov.scene import View, camera_vectors
    from tsvpov.render.pov.visibility import visible_samples

    import trimesh

    sphere = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    # the head: a ball, and a board behind it that the camera sees around the ball
    board = np.array([[-6.0, -6.0, -3.0], [6.0, -6.0, -3.0], [6.0, 6.0, -3.0], [-6.0, 6.0, -3.0]])
    vertices = np.concatenate([sphere.vertices, board])
    normals = np.concatenate([sphere.vertex_normals, np.tile([0.0, 0.0, 1.0], (4, 1))])
    v = len(sphere.vertices)
    faces = np.concatenate([sphere.faces, [[v, v + 1, v + 2], [v, v + 2, v + 3]]])
    head = Mesh(np.asarray(vertices, dtype=np.float64), np.asarray(normals, dtype=np.float64), np.asarray(faces))
    camera = SimpleNamespace(location=(0.0, 0.0, 5.0), look_at=(0.0, 0.0, 0.0), angle=40.0)
    frame = camera_vectors(camera, View(128, 128))
    K = 11
    t = np.linspace(0.0, 1.0, K)[:, None]
    behind = np.array([0.2, 0.3, -1.5]) + t * [0.0, -0.3, 0.0]  # wholly behind the ball
    front = np.array([0.1, 0.3, 1.3]) + t * [0.0, -0.3, 0.0]  # in front of it
    around = np.array([0.0, 0.0, -1.5]) + t * [2.0, 0.0, 0.0]  # comes out past its outline
    points = np.stack([behind, front, around])
    radius = np.full(K, 0.002)
    shown = visible_samples(points, radius, frame, View(128, 128), head)
    assert not shown[0].any()  # none of it
    assert shown[1].all()
    assert not shown[2, 0] and shown[2, -1] and np.all(np.diff(shown[2].astype(int)) >= 0)
    # lit from the camera's side, the hair behind the ball casts its shadow on the ball's back
    # and on the board behind the ball, which the camera does not see: still left out
    ahead = visible_samples(points, radius, frame, View(128, 128), head, [SimpleNamespace(position=(0.0, 0.0, 8.0))])
    assert not ahead[0].any() and np.all(ahead[2] >= shown[2])  # never less than without lights
    # lit from the side, it casts its shadow on the board where the camera sees it: it stays
    lit = visible_samples(points, radius, frame, View(128, 128), head, [SimpleNamespace(position=(4.0, 0.0, 1.5))])
    assert lit[0].all()


@pytest.mark.parametrize("form, sweeps", [("segments", [9, 20]), ("pieces", [3, 5])])
def test_a_strand_hidden_in_its_middle_is_written_as_two_pieces(tmp_path, form, sweeps):
    points, radius, colors = strands()
    shown = np.ones(points.shape[:2], dtype=bool)
    shown[0, 10:20] = False
    path = tmp_path / "hair.inc"
    write_hair(path, points[:1], radius, colors[:1], baked=True, strands=form, shown=shown[:1])
    runs = objects(path)
    assert [len(s) for s, _ in runs] == sweeps  # samples 0-9 and 20-40, 9 and 20 segments
    for sweeps, texture in runs:
        for pts in sweeps:
            for p in pts:
                s, k = np.argwhere(np.all(np.abs(points - p[:3]) < 2e-5, axis=-1))[0]
                assert shown[s, k]
                np.testing.assert_allclose(colour_at(texture, points[s, k]), colors[s, k], atol=2e-4)


def test_templates_say_whether_they_keep_hidden_hair():
    from tsvpov.render.pov.template import resolve_template

    assert resolve_template("studio").keeps_hidden_hair
    assert not resolve_template("default").keeps_hidden_hair


@pytest.mark.parametrize("form", ["segments", "pieces", "smooth"])
def test_each_strand_is_written_with_its_own_radius(tmp_path, form):
    points, radius, colors = strands()
    thickness = np.array([1.0, 0.5, 0.8, 1.0])
    path = tmp_path / "hair.inc"
    write_hair(path, points, thickness[:, None] * radius, colors, baked=True, strands=form)
    text = path.read_text()
    if form == "smooth":  # one b_spline a strand, its ends repeated: radii in strand order
        written = [np.array([float(r) for r in re.findall(r">,([-\d.e]+)", line)])
                   for line in text.split("sphere_sweep")[1:]]
        for s, r in enumerate(written):
            np.testing.assert_allclose(r[1:-1], thickness[s] * radius, rtol=1e-3)
        return
    for sweeps, _ in objects(path):
        for pts in sweeps:
            for p in pts:
                s, k = np.argwhere(np.all(np.abs(points - p[:3]) < 2e-5, axis=-1))[0]
                assert p[3] == pytest.approx(thickness[s] * radius[k], abs=5.1e-6)  # 5 decimals
