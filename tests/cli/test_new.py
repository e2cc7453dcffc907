"""``tsvpov new``: a starting hairstyle on the bundled head, on it scaled and turned z up, and
on a head made here; and the meshes it refuses (tsvpov.style.generate)."""

import numpy as np
import pytest

from conftest import SCENES
from tsvpov.geometry.head import Mesh, default_head, inside, load_head, vertex_normals, write_obj
from tsvpov.model.build import build
from tsvpov.style.generate import skull_of
from tsvpov.style.hairstyle import load


def write_mesh(path, vertices, faces):
    with open(path, "wb") as f:
        write_obj(Mesh(vertices, vertex_normals(vertices, faces), faces), f)
    return path


def sphere(subdivisions=3):
    from tsvpov.geometry.head import _icosphere

    v = _icosphere(subdivisions)
    return v, _icosphere.faces[subdivisions]


def made_head(path):
    """A head of other proportions than the bundled one: a longer, narrower skull off the
    origin, on a neck, no shoulders."""
    sv, sf = sphere(4)
    skull = sv * [0.75, 0.95, 0.85] + [0.4, 1.5, -0.2]
    neck = sv * [0.3, 0.6, 0.3] + [0.4, 0.6, -0.25]
    return write_mesh(path, np.concatenate([skull, neck]), np.concatenate([sf, sf + len(sv)]))


def scalp_cover(run, style_path):
    """The scalp cover `stats` reports for a hairstyle, as a share."""
    result = run("stats", style_path)
    assert result.exit_code == 0, result.output
    line = next(l for l in result.output.splitlines() if l.startswith("scalp cover: "))
    return float(line.split()[2].rstrip("%")) / 100.0


def roots_on_the_scalp_and_nothing_inside(style_path, hairs=1200):
    """Build the hairstyle (fewer hairs) and check its roots and samples against its head."""
    style = load(style_path).with_overrides(hairs=hairs)
    from tsvpov.geometry.head import head_mesh

    head = head_mesh(style.render.head, source=style.source)
    groom = build(style, head=head)
    assert not inside(head, groom.points).any()
    # each root's height over the skin: its distance to the nearest of the planes of the
    # eight triangles whose centres are nearest it (the head is smooth at that scale)
    root = groom.points[:, 0]
    tri = head.vertices[head.faces]
    centres = tri.mean(axis=1)
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    d2 = (root ** 2).sum(1)[:, None] - 2.0 * root @ centres.T + (centres ** 2).sum(1)[None, :]
    near = np.argpartition(d2, 8, axis=1)[:, :8]
    height = np.abs(np.einsum("rkj,rkj->rk", root[:, None, :] - tri[near, 0], normals[near])).min(axis=1)
    assert np.all(height < 0.015), np.percentile(height, [50, 99, 100])
    return style, groom


def test_new_on_the_bundled_head_writes_a_hairstyle_check_accepts(run, tmp_path):
    out = tmp_path / "mine.toml"
    result = run("new", "-o", out)
    assert result.exit_code == 0, result.output
    assert "10 patches, 12,000 hairs on the bundled head" in result.output and "tsvpov look" in result.output
    checked = run("check", out)
    assert checked.exit_code == 0 and "normals outward 100%" in checked.output, checked.output
    assert "inside the head:" not in checked.output and "warning" not in checked.output
    style, groom = roots_on_the_scalp_and_nothing_inside(out)
    assert style.render.head == "default" and len(style.patches) == 10
    # the tips fall to about the shoulders, below the chin, all round
    assert np.percentile(groom.points[:, -1, 1], 90) < -1.0
    # the roots cover the scalp, not only the parting (the bundled long hair's cover 3%)
    assert scalp_cover(run, out) >= 0.9
    assert scalp_cover(run, SCENES / "long.toml") < 0.1


def test_new_on_a_head_ten_times_larger_and_z_up_turns_it_into_tsvpovs_frame(run, tmp_path):
    head = default_head()
    v = head.vertices * 10.0
    zup = write_mesh(tmp_path / "zup.obj", np.stack([v[:, 0], -v[:, 2], v[:, 1]], axis=1), head.faces)
    out = tmp_path / "zup.toml"
    result = run("new", zup, "--up", "+z", "--front", "-y", "-o", out, "--parting", "centre", "--fringe")
    assert result.exit_code == 0, result.output
    assert "zup-head.obj" in result.output and "scaled by 0.1" in result.output
    turned = load_head(tmp_path / "zup-head.obj")
    # back in the bundled head's frame, and at its size (its skull's half-width 0.96)
    size = turned.vertices[:, 1].max() / head.vertices[:, 1].max()
    assert 0.99 < size < 1.02 and np.allclose(turned.vertices, head.vertices * size, atol=1e-5)
    style, _ = roots_on_the_scalp_and_nothing_inside(out)
    assert {"left_fringe", "right_fringe"} <= {p.name for p in style.patches}
    assert run("check", out).exit_code == 0
    assert scalp_cover(run, out) >= 0.9
    # without --up the mesh lies on its back: refused, and nothing written
    refused = run("new", zup, "-o", tmp_path / "wrong.toml")
    assert refused.exit_code == 2 and "--up" in refused.output, refused.output
    assert not (tmp_path / "wrong.toml").exists() and not (tmp_path / "wrong-head.obj").exists()


def test_new_on_a_head_made_here(run, tmp_path):
    head = made_head(tmp_path / "head.obj")
    out = tmp_path / "style.toml"
    result = run("new", head, "-o", out, "--parting", "right", "--length", "1.2")
    assert result.exit_code == 0, result.output
    style, groom = roots_on_the_scalp_and_nothing_inside(out)
    assert style.render.head == (tmp_path / "head.obj").resolve()  # its own mesh, named beside it
    skull = skull_of(load_head(head))
    assert skull.radius == pytest.approx(0.85, rel=0.05) and skull.centre[1] == pytest.approx(1.5, abs=0.06)
    assert scalp_cover(run, out) >= 0.9
    # fewer sections: fewer patches, the same rules
    assert run("new", head, "-o", tmp_path / "six.toml", "--sections", "6", "-q").exit_code == 0
    style, _ = roots_on_the_scalp_and_nothing_inside(tmp_path / "six.toml")
    assert len(style.patches) == 6


@pytest.mark.slow
def test_a_new_hairstyle_renders(run, tmp_path):
    out = tmp_path / "mine.toml"
    assert run("new", "-o", out, "--hairs", "600", "-q").exit_code == 0
    image = tmp_path / "mine.png"
    result = run("render", out, "-o", image, "--width", "64", "--height", "64", "-q")
    assert result.exit_code == 0 and image.stat().st_size > 1000, result.output


def cube():
    v = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], dtype=float)
    f = np.array([[0, 1, 3], [0, 3, 2], [4, 6, 7], [4, 7, 5], [0, 4, 5], [0, 5, 1], [2, 3, 7], [2, 7, 6],
                  [0, 2, 6], [0, 6, 4], [1, 5, 7], [1, 7, 3]])
    return v, f


@pytest.mark.parametrize("make, words", [
    (lambda p: p.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\n"), "no triangles"),
    (lambda p: write_mesh(p, sphere()[0], sphere()[1][:-30]), "is not closed"),
    (lambda p: write_mesh(p, sphere()[0] * 1e-5, sphere()[1]), "outside what tsvpov draws hair for"),
    (lambda p: write_mesh(p, *cube()), "no rounded top"),
    (lambda p: p.write_text(write_mesh(p, *sphere()).read_text().replace("\nv ", "\nv nan ", 1)), "not finite"),
])
def test_new_refuses_a_mesh_that_is_not_a_head(run, tmp_path, make, words):
    mesh = tmp_path / "thing.obj"
    make(mesh)
    result = run("new", mesh, "-o", tmp_path / "s.toml")
    assert result.exit_code == 2 and words in result.output and "thing.obj" in result.output, result.output
    assert "Traceback" not in result.output and len(result.output.strip().splitlines()) == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["thing.obj"]


@pytest.mark.parametrize("args, words", [
    (["--sections", "7"], "is odd"),
    (["--up", "+y", "--front", "+y"], "the same axis"),
    (["-o", "{tmp}/s.txt"], "is not one of"),
])
def test_new_refuses_bad_options(run, tmp_path, args, words):
    argv = [a.format(tmp=tmp_path) for a in args]
    if "-o" not in argv:
        argv += ["-o", str(tmp_path / "s.toml")]
    if "--up" in argv:
        argv = [str(made_head(tmp_path / "h.obj"))] + argv
    result = run("new", *argv)
    assert result.exit_code == 2 and words in result.output, result.output
    assert not list(tmp_path.glob("*.toml"))


@pytest.mark.parametrize("parting", ["left", "centre", "right"])
@pytest.mark.parametrize("fringe", [False, True])
@pytest.mark.parametrize("sections", [4, 10, 16])
def test_every_parting_fringe_and_section_count_makes_patches_that_read_back(parting, fringe, sections, tmp_path):
    from tsvpov.geometry.head import inside
    from tsvpov.model.shell import outward_fraction
    from tsvpov.style.generate import Design, hairstyle_text, patch_curves
    from tsvpov.style.hairstyle import loads

    head = default_head()
    skull = skull_of(head)
    design = Design(parting, fringe=fringe, sections=sections)
    patches = patch_curves(head, skull, design)
    assert len(patches) == sections + (fringe and (2 if parting == "centre" else 1))
    style = loads(hairstyle_text(patches, skull, design, "default", "the bundled head"), source=str(tmp_path / "s.toml"))
    for patch in style.patches:
        assert outward_fraction(patch.shell, style.center) == 1.0, patch.name
        for curve in ("u1", "u2", "v1", "v2"):
            points = getattr(patch.shell.surface, curve)(np.linspace(0.0, 1.0, 65))
            assert not inside(head, points).any(), (patch.name, curve)


def test_new_replaces_a_hairstyle_only_when_told(run, tmp_path):
    out = tmp_path / "mine.toml"
    out.write_text("# my own edits\n")
    refused = run("new", "-o", out)
    assert refused.exit_code == 2 and "--force" in refused.output and out.read_text() == "# my own edits\n"
    assert run("new", "-o", out, "--force", "-q").exit_code == 0 and out.read_text().startswith("# A starting")


def test_a_head_or_hairstyle_name_a_hairstyle_may_not_write_gets_a_plain_head_copy(run, tmp_path):
    # a space or a quote cannot be in a hairstyle's path to its head: the head is written
    # beside it under a plain name, and the quote reaches no TOML
    folder = tmp_path / "my heads"
    folder.mkdir()
    head = made_head(folder / 'odd "head".obj')
    out = folder / "my style.toml"
    result = run("new", head, "-o", out)
    assert result.exit_code == 0, result.output
    assert (folder / "my_style-head.obj").is_file()
    style = load(out)
    assert style.render.head == (folder / "my_style-head.obj").resolve()
