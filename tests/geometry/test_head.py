import numpy as np
import pytest

from conftest import SCENES
from tsvpov.util.errors import HairstyleError, TsvpovError
from tsvpov.style.hairstyle import loads
from tsvpov.geometry.head import default_head, load_head, vertex_normals
from tsvpov.render.pov.scene import write_head


def test_default_head_fits_under_the_bundled_hairstyles():
    head = default_head()
    assert head.faces.max() < len(head.vertices)
    np.testing.assert_allclose(np.linalg.norm(head.normals, axis=1), 1.0)
    skull = head.vertices[head.vertices[:, 1] > 0.0]
    # the scenes' hair surfaces stay at least 1.017 from the centre (scenes/plate1.toml)
    assert np.linalg.norm(skull, axis=1).max() <= 1.0


def test_vertex_normals_of_a_tetrahedron_point_outward():
    v = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float)
    f = np.array([[0, 2, 1], [0, 1, 3], [0, 3, 2], [1, 2, 3]])
    n = vertex_normals(v, f)
    centre = v.mean(axis=0)
    assert np.all(np.einsum("ij,ij->i", n, v - centre) > 0)


@pytest.mark.parametrize("ext", [".obj", ".ply", ".stl", ".glb"])
def test_head_meshes_load_from_files(tmp_path, ext):
    import trimesh

    path = tmp_path / f"head{ext}"
    trimesh.creation.box(extents=(1, 2, 1)).export(path)
    head = load_head(path)
    assert len(head.faces) == 12
    write_head(tmp_path / "head.inc", head)
    text = (tmp_path / "head.inc").read_text()
    assert "mesh2" in text and f"face_indices {{ {len(head.faces)}," in text


def test_unreadable_head_is_a_clear_error(tmp_path):
    bad = tmp_path / "head.obj"
    bad.write_text("this is not a mesh\n")
    with pytest.raises(TsvpovError, match="head.obj"):
        load_head(bad)


def test_hairstyle_names_a_head_beside_it(tmp_path, small_text):
    import trimesh

    trimesh.creation.icosphere().export(tmp_path / "bust.obj")
    style = tmp_path / "style.toml"
    style.write_text(small_text + '\n[render]\nhead = "bust.obj"\n')
    from tsvpov.style.hairstyle import load

    assert load(style).render.head == tmp_path / "bust.obj"


@pytest.mark.parametrize("head, words", [
    ('"../outside.obj"', "leaves the hairstyle's folder"),
    ('"/etc/passwd"', "not allowed"),
    ('"head.txt"', "not a mesh file"),
    ('"missing.obj"', "does not exist"),
    ('"a\\"b.obj"', "not allowed"),
])
def test_head_paths_stay_beside_the_hairstyle(small_text, head, words):
    with pytest.raises(HairstyleError, match=words) as info:
        loads(small_text + f"\n[render]\nhead = {head}\n")
    assert info.value.key == "render.head"


@pytest.mark.parametrize("text, key, words", [
    ("camera_angle = 0", "render.camera_angle", "> 0"),
    ("camera_location = [0, 0, 0]\ncamera_look_at = [0, 0, 0]", "render.camera_look_at", "where the camera is"),
    ("[[render.light]]\ncolor = [1, 1, 1]", "render.light[0].position", "is required"),
    ("[[render.light]]\nposition = [1, 1, 1]\nintensity = 2", "render.light[0].intensity", "not a known key"),
    ("[render.shading]\nexponent = 0.5", "render.shading.exponent", ">= 1.0"),
    ("background = [2, 0, 0]", "render.background[0]", "<= 1.0"),
])
def test_bad_render_settings(small_text, text, key, words):
    with pytest.raises(HairstyleError, match=words) as info:
        loads(small_text + "\n[render]\n" + text + "\n")
    assert info.value.key == key


def test_inside_agrees_with_the_default_heads_skull():
    from tsvpov.geometry.head import inside

    head = default_head()
    p = np.random.default_rng(0).uniform(-1.2, 1.2, size=(20000, 3))
    p = p[p[:, 1] > -0.2]  # above the neck: the skull alone
    skull = ((p[:, 0] / 0.9) ** 2 + (p[:, 1] / 0.99) ** 2 + (p[:, 2] / 0.96) ** 2) < 1
    assert np.mean(inside(head, p) == skull) > 0.995  # the mesh is an icosphere, not the ellipsoid
    # inside the overlap of skull and neck still counts as inside (a winding number, not parity)
    assert inside(head, np.array([[0.0, -0.8, -0.05], [0.0, -1.2, -0.05], [3.0, 0.0, 0.0]])).tolist() == \
        [True, True, False]


@pytest.mark.slow
def test_inside_takes_the_sides_grid_only_where_it_is_certain():
    from tsvpov.geometry.head import Mesh, Sides, _winding_inside, inside, vertex_normals

    head = default_head()
    rng = np.random.default_rng(3)
    p = rng.uniform([-1.8, -2.8, -1.3], [1.8, 1.4, 1.3], size=(200_000, 3))
    # and points near the surface, where the grid is unsure
    near = head.vertices[rng.integers(0, len(head.vertices), 50_000)] + rng.normal(0.0, 0.01, (50_000, 3))
    p = np.concatenate([p, near])
    side = head.sides.of(p.T)
    assert {Sides.OUTSIDE, Sides.INSIDE, Sides.UNSURE} <= set(np.unique(side).tolist())
    assert np.mean(side == Sides.UNSURE) < 0.4
    counted = _winding_inside(head, p)
    assert np.array_equal(inside(head, p), counted)
    # a sure cell's answer is the count's
    sure = side != Sides.UNSURE
    assert np.array_equal(side[sure] == Sides.INSIDE, counted[sure])
    # an open mesh (the skull's lower half removed): under its rim the count changes, and
    # the grid must not claim to know it there
    keep = head.vertices[head.faces[:, :]][:, :, 1].min(axis=1) > 0.0
    faces = head.faces[keep & (head.faces.max(axis=1) < 2562)]
    bowl = Mesh(head.vertices, vertex_normals(head.vertices, faces), faces)
    q = rng.uniform([-1.0, -0.5, -1.2], [1.0, 1.1, 1.2], size=(100_000, 3))
    assert np.array_equal(inside(bowl, q), _winding_inside(bowl, q))
    # under the rim (seen from +z, a line across at the rim's y): unsure for the bowl, sure
    # (inside) for the skull
    rim_y = head.vertices[np.unique(faces)][:, 1].min()
    rim = np.stack([rng.uniform(-0.4, 0.4, 1000), np.full(1000, rim_y), rng.uniform(-0.4, 0.4, 1000)], axis=1)
    assert np.all(bowl.sides.of(rim.T) == Sides.UNSURE)
    assert np.all(head.sides.of(rim.T) == Sides.INSIDE)


def full_count(mesh, points):
    """The +z winding number of every point against every triangle (no grid, no shortcut),
    as :func:`tsvpov.geometry.head.inside` counts a crossing : (p,) bool."""
    tri = mesh.vertices[mesh.faces]
    a, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    det = e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0]
    ok = np.abs(det) > 1e-300
    a, e1, e2, det = a[ok], e1[ok], e2[ok], det[ok]
    out = []
    for p in np.array_split(points, max(1, len(points) // 500)):
        dx, dy = p[:, None, 0] - a[None, :, 0], p[:, None, 1] - a[None, :, 1]
        v = (dx * e2[:, 1] - dy * e2[:, 0]) / det
        w = (e1[:, 0] * dy - e1[:, 1] * dx) / det
        z = a[:, 2] + v * e1[:, 2] + w * e2[:, 2]
        hit = (v >= 0) & (w >= 0) & (v + w < 1) & (z > p[:, None, 2])
        out.append(np.sum(np.where(hit, np.sign(det), 0.0), axis=1) > 0.5)
    return np.concatenate(out)


@pytest.mark.slow
def test_an_open_mesh_over_the_points_is_counted_as_a_full_count_would():
    from tsvpov.geometry.head import Mesh, inside, vertex_normals

    head = default_head()
    # the skull's front half: a dome the +z rays of the points behind it meet once, however
    # far behind (even off the grid) they are
    skull = head.faces[head.faces.max(axis=1) < 2562]
    faces = skull[head.vertices[skull][:, :, 2].min(axis=1) >= 0.0]
    dome = Mesh(head.vertices, vertex_normals(head.vertices, faces), faces)
    rng = np.random.default_rng(8)
    p = rng.uniform([-1.2, -1.0, -2.0], [1.2, 1.2, 1.2], size=(12_000, 3))
    counted = full_count(dome, p)
    assert 0.2 < counted.mean() < 0.8
    assert np.array_equal(inside(dome, p), counted)


def sheet_through_head(write_style, small_text):
    """A hairstyle of one sheet through the middle of the default head (nearly all its hair
    inside) : its path."""
    text = small_text
    curves = {"u1": "[[-0.5, 0.4, 0.0], [0.5, 0.4, 0.0]]", "u2": "[[-0.5, -0.4, 0.0], [0.5, -0.4, 0.0]]",
              "v1": "[[-0.5, 0.4, 0.0], [-0.5, -0.4, 0.0]]", "v2": "[[0.5, 0.4, 0.0], [0.5, -0.4, 0.0]]"}
    for name, pts in curves.items():
        start = text.index(f"{name} = ")
        text = text[:start] + f"{name} = {pts}" + text[text.index("\n", start):]
    return write_style(text.replace("seed = 7", "seed = 7\ncenter = [0.0, 0.0, -5.0]"))


def test_hair_inside_the_head_is_reported_and_warned_about(run, write_style, small_text):
    path = sheet_through_head(write_style, small_text)
    checked = run("check", path)
    assert checked.exit_code == 0 and "inside the head (uncombed estimate): sheet 100.0%" in checked.output
    assert "warning: 100.0% of sheet's strand samples lie inside the head" in checked.output
    built = run("build", path, "-o", path.with_suffix(".npz"))
    assert built.exit_code == 0 and "inside the head: sheet" in built.output and "warning" in built.output
    bundled = run("check", SCENES / "plate1.toml")
    assert "inside the head (uncombed estimate): fringe 0.0%, right 0.0%, back 0.0%, left 0.0%" in bundled.output


@pytest.mark.povray
def test_render_warns_of_the_built_hair_inside_the_head(run, write_style, small_text, tmp_path):
    path = sheet_through_head(write_style, small_text)
    rendered = run("render", path, "-o", tmp_path / "in.png", "--width", 16, "--height", 16, "--preview")
    assert rendered.exit_code == 0, rendered.output
    assert "warning: 100.0% of sheet's strand samples lie inside the head" in rendered.output
    quiet = run("render", path, "-o", tmp_path / "quiet.png", "--width", 16, "--height", 16, "--preview", "-q")
    assert quiet.exit_code == 0 and "warning" not in quiet.output


def test_the_estimate_of_hair_inside_the_head_reads_every_kth_strand(small_groom):
    from dataclasses import replace

    from tsvpov.model.metrics import inside_head

    head = default_head()
    # the sheet lowered through the head: about half its samples inside
    groom = replace(small_groom, points=small_groom.points + np.array([0.0, 0.5, 0.0]))
    full = inside_head(groom, head)
    few = inside_head(groom, head, strands=100)
    assert 0.05 < full[0] < 0.95
    assert few == pytest.approx(full, abs=0.05)
    assert few != full  # it did read fewer
    # a patch of a single strand, among many, is still read
    one = replace(groom, patch=np.where(np.arange(groom.n_strands) == 7, 1, 0).astype(groom.patch.dtype),
                  patch_names=("sheet", "one"))
    alone = inside_head(one, head, strands=10)
    assert alone[1] > 0 and alone[1] == inside_head(replace(one, points=one.points[7:8], patch=one.patch[7:8]), head)[1]


def test_a_posed_head_answers_inside_as_the_head_it_was_posed_from():
    from tsvpov.geometry.head import _winding_inside, inside
    from tsvpov.geometry.pose import Pose

    head = default_head()
    pose = Pose.from_angles([10.0, 35.0, -5.0], center=[0.0, -0.5, 0.0], translate=[0.2, 0.1, -0.3])
    turned = head.posed(pose).posed(pose)
    assert turned.rest[0] is head and len(turned.rest[1]) == 2
    p = np.random.default_rng(4).uniform(-2.0, 2.0, size=(50_000, 3))
    moved = pose.points(pose.points(p))
    np.testing.assert_allclose(pose.unposed(pose.points(p)), p, atol=1e-12)
    np.testing.assert_allclose(pose.unposed_coordinates(pose.points(p).T), p.T, atol=1e-12)
    assert np.array_equal(inside(turned, moved), inside(head, p))
    # and that is the posed mesh's own count, away from the rare rays that graze an edge
    assert np.mean(inside(turned, moved) == _winding_inside(turned, moved)) > 0.9999


@pytest.mark.parametrize("ahead", [False, True])
def test_rays_tried_near_first_find_what_every_triangle_tried_finds(ahead):
    # lines from near the skin (most meet it within reach, some only across the head, some
    # never), in an order that spreads each block over the head, and lines from a camera
    from tsvpov.geometry.head import _Triangles, ray_mesh

    head = default_head()
    rng = np.random.default_rng(7)
    near = head.vertices[rng.integers(0, len(head.vertices), 3000)] + rng.normal(0.0, 0.08, (3000, 3))
    camera = np.broadcast_to([2.3, 1.7, 3.7], (1000, 3))
    origins = np.concatenate([near, camera])
    directions = rng.normal(size=(4000, 3))
    directions[3000:] = head.vertices[rng.integers(0, len(head.vertices), 1000)] - camera
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    every = _Triangles(head.vertices[head.faces]).nearest(origins, directions, None, ahead)
    found = ray_mesh(head, origins, directions, ahead=ahead)
    assert np.array_equal(found, every)
    near_hits = np.abs(every[:3000]) < 0.1
    assert 0.2 < near_hits.mean() < 0.95 and np.isfinite(every[:3000][~near_hits]).any()  # both ways tried
