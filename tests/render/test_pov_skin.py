"""The hair's shadow on the skin in the scene: the grids POV-Ray reads, the layer the
templates lay on the head, and hair that then casts no POV-Ray shadow."""

from pathlib import Path

import numpy as np
import pytest

from tsvpov.geometry.head import default_head
from tsvpov.render.pov.scene import HAIR, HEAD, SETUP, SKIN_FILES, Setup, View, write_df3, write_scene
from tsvpov.render.pov.template import Template, resolve_template
from tsvpov.shade.shading import StrandColors
from tsvpov.shade.skin import SkinShadow
from tsvpov.style.hairstyle import loads

SIZE = 96
SCENES = Path(__file__).resolve().parents[2] / "scenes"


def left_half_shadow(share=0.25):
    """A grid over the default head that leaves ``share`` of the light for x < 0."""
    cell = 0.05
    lo = np.array([-1.6, -2.6, -1.2])
    shape = (65, 80, 49)
    x = lo[0] + cell * np.arange(shape[0])
    grid = np.ones(shape + (3,), dtype=np.float32)
    grid[x < 0.0] = share
    grid[[0, -1]], grid[:, [0, -1]], grid[:, :, [0, -1]] = 1.0, 1.0, 1.0
    return SkinShadow(lo, cell, grid)


def test_a_df3_file_has_its_size_then_a_byte_a_node_x_fastest(tmp_path):
    values = np.zeros((3, 2, 300))
    values[2, 1, 0] = 1.0
    values[1, 0, 299] = 0.5
    write_df3(tmp_path / "a.df3", values)
    data = (tmp_path / "a.df3").read_bytes()
    assert data[:6] == bytes([0, 3, 0, 2, 1, 44]) and len(data) == 6 + values.size
    nodes = np.frombuffer(data[6:], dtype=np.uint8).reshape(300, 2, 3)  # z, y, x
    assert nodes[0, 1, 2] == 255 and nodes[299, 0, 1] == 128 and nodes.astype(int).sum() == 255 + 128


def test_templates_say_whether_they_lay_the_hair_shadow_on_the_head():
    assert resolve_template("default").shadows_skin
    assert not resolve_template("studio").shadows_skin  # its floor needs POV-Ray's shadow of the hair
    assert not Template("x", "x.pov", "// texture { TSV_HairShadow }\n").shadows_skin


@pytest.fixture
def written(tmp_path, small_groom, small_text):
    return lambda template, on_skin: write(tmp_path, small_groom, loads(small_text), template, on_skin)


def write(tmp_path, small_groom, style, template, on_skin):
    setup = Setup(style.render.camera, style.render.lights, style.render.background, style.render.head_color)
    colors = StrandColors(np.full(small_groom.points.shape, 0.3), baked=True, on_skin=on_skin)
    folder = tmp_path / template.name
    folder.mkdir()
    write_scene(folder, small_groom, colors, setup, template=template, view=View(SIZE, SIZE), head=default_head())
    return folder


def test_with_the_layer_the_grids_are_written_and_the_hair_casts_no_povray_shadow(written, small_groom):
    folder = written(resolve_template("default"), left_half_shadow())
    assert all((folder / name).is_file() for name in SKIN_FILES)
    head = (folder / HEAD).read_text()
    assert "#declare TSV_HairShadow = texture" in head
    assert f'#declare TSV_Folder = "{folder.resolve()}";' in (folder / "scene.pov").read_text()
    for name in SKIN_FILES:  # in the scene's folder, which trace points at its copy
        assert f'concat(TSV_Folder, "/{name}")' in head
    assert "#declare TSV_HasHairShadow = true;" in (folder / SETUP).read_text()
    hair = (folder / HAIR).read_text()
    # every strand's object (a run of sweeps, or one sweep), each ending in its texture
    assert hair.count("}no_shadow}") == hair.count("finish{TSV_HairFinish}") >= len(small_groom.points)


@pytest.mark.parametrize("template, on_skin", [("studio", True), ("default", False)])
def test_without_the_layer_or_a_grid_povray_shadows_the_head_with_the_hair(written, template, on_skin):
    folder = written(resolve_template(template), left_half_shadow() if on_skin else None)
    assert not any((folder / name).exists() for name in SKIN_FILES)
    assert "TSV_HairShadow" not in (folder / HEAD).read_text()
    assert "#declare TSV_HasHairShadow = false;" in (folder / SETUP).read_text()
    assert "no_shadow" not in (folder / HAIR).read_text()


@pytest.mark.povray
def test_povray_filters_the_head_by_the_grid_where_it_lies(written, run, tmp_path):
    """The layer's placement, its channels and its outer nodes, through POV-Ray: the head's
    left half (x < 0) at a quarter of its light, the right half as it was."""
    import OpenImageIO as oiio

    shadowed = written(resolve_template("default"), left_half_shadow())
    coloured = left_half_shadow()
    coloured.share[..., 2] = np.where(coloured.share[..., 0] < 1.0, 0.5, 1.0)  # blue kept half, not a quarter
    tinted = written(Template("tinted", "tinted.pov", resolve_template("default").text), coloured)
    plain = written(Template("plain", "plain.pov", resolve_template("default").text), None)
    images = {}
    for folder in (shadowed, tinted, plain):
        (folder / HAIR).write_text("// no hair: the head alone\n")
        out = tmp_path / f"{folder.name}.exr"  # linear
        result = run("trace", folder, "-o", out, "--aa", "off", "--alpha", "-q")
        assert result.exit_code == 0, result.output
        images[folder.name] = oiio.ImageBuf(str(out)).get_pixels(oiio.FLOAT)
    face = images["plain"][..., 3] > 0.999  # the head's pixels
    images = {name: image[..., :3] for name, image in images.items()}
    base = images["plain"]
    # the camera looks at the face from +z, x to the right: the head's x < 0 is the image's left
    columns = np.arange(SIZE)[None, :].repeat(SIZE, axis=0)
    left, right = face & (columns < SIZE // 2 - 4), face & (columns > SIZE // 2 + 4)
    ratio = images["default"] / np.maximum(base, 1e-6)
    assert np.allclose(ratio[left], 0.25, atol=0.01)
    assert np.allclose(ratio[right], 1.0, atol=0.01)
    tint = images["tinted"] / np.maximum(base, 1e-6)
    assert np.allclose(tint[left][:, 0], 0.25, atol=0.01) and np.allclose(tint[left][:, 2], 0.5, atol=0.01)
    # a folder moved elsewhere reads its grids where it now is
    moved = tmp_path / "moved"
    shadowed.rename(moved)
    assert run("trace", moved, "-o", tmp_path / "moved.exr", "--aa", "off", "--alpha", "-q").exit_code == 0
    again = oiio.ImageBuf(str(tmp_path / "moved.exr")).get_pixels(oiio.FLOAT)[..., :3]
    assert np.array_equal(again, images["default"])


def test_the_shadow_on_the_skin_is_worked_out_only_for_a_template_that_lays_it_on_the_head():
    from tsvpov.geometry.head import head_mesh
    from tsvpov.model.build import build
    from tsvpov.render.still import shade_groom
    from tsvpov.style.hairstyle import load

    style = load(SCENES / "bob.toml").with_overrides(hairs=300)
    head = head_mesh(style.render.head, source=style.source)
    groom = build(style, head=head)
    laid = shade_groom(groom, style.render, head=head, on_skin=True)
    assert laid.on_skin is not None and laid.on_skin.share.min() < 0.9
    assert shade_groom(groom, style.render, head=head, on_skin=False).on_skin is None
    assert shade_groom(groom, style.render, shadow="tsv", head=head).on_skin is None  # no light maps
    assert np.array_equal(laid.rgb, shade_groom(groom, style.render, head=head, on_skin=False).rgb)
