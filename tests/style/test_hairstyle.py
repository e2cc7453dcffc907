import numpy as np
import pytest

from conftest import SCENES
from tsvpov.util.errors import HairstyleError
from tsvpov.style.hairstyle import DEFAULT_RESOLUTION, load, loads


def test_bundled_scenes_load():
    plate2 = load(SCENES / "plate2.toml")
    assert len(plate2.patches) == 1 and plate2.hairs == 4000
    assert plate2.patches[0].combs[0].teeth == 20
    assert plate2.resolution == (20, 20, 10)
    plate1 = load(SCENES / "plate1.toml")
    assert len(plate1.patches) == 4


def test_defaults(small_text):
    text = small_text.replace("resolution = [10, 8, 5]\n", "")
    style = loads(text)
    assert style.resolution == DEFAULT_RESOLUTION
    comb = style.patches[0].combs[0]
    assert comb.t_range == (0.0, 1.0)
    assert style.patches[0].color == style.look.color


def test_explicit_tooth_paths_are_sorted_by_s(small_text):
    text = small_text.split("[[patch.comb]]")[0] + """
[[patch.comb]]
z0 = 0.05
z1 = 0.1
paths = [[[0.7, 0.0], [0.8, 1.0]], [[0.2, 0.1], [0.25, 0.5], [0.2, 0.9]]]
"""
    comb = loads(text).patches[0].combs[0]
    assert comb.teeth == 2
    assert comb.paths[0].points[0, 0] == 0.2
    assert comb.t_range == (0.1, 0.9)  # the t range all paths cover


def test_hair_override_within_budget(small_text):
    with pytest.raises(HairstyleError, match=r"patch\[0\]: .* strand samples"):
        loads(small_text).with_overrides(hairs=5_000_000)


def test_hair_override_is_shared_in_proportion(small_text):
    two = small_text + small_text[small_text.index("[[patch]]"):].replace('"sheet"', '"other"').replace(
        "hairs = 300", "hairs = 100")
    style = loads(two).with_overrides(hairs=1000, seed=3)
    assert [p.hairs for p in style.patches] == [750, 250] and style.seed == 3


BAD = [
    # (what to change: old -> new, expected key path, words of the message)
    (("seed = 7", "seed = 7 ="), "", "not valid TOML"),
    (("seed = 7", "seed = 7\ncolour = 1"), "colour", "not a known key"),
    (("teeth = 5", "teeth = 5\ntooth = 3"), "patch[0].comb[0].tooth", "Did you mean 'teeth'"),
    (("teeth = 5", "teeths = 5"), "patch[0].comb[0].teeth", "is required: give an integer. The file has 'teeths': "
                                                            "did you mean 'teeth'?"),
    (("thickness = 0.1", "thicknes = 0.1"), "patch[0].thickness", "did you mean 'thickness'?"),
    (("teeth = 5", 'teeth = "five"'), "patch[0].comb[0].teeth", "must be an integer"),
    (("teeth = 5", "teeth = true"), "patch[0].comb[0].teeth", "must be an integer"),
    (("teeth = 5", "teeth = 0"), "patch[0].comb[0].teeth", ">= 1"),
    (("teeth = 5", "teeth = 9"), "patch[0].comb[0].teeth", "overlap"),
    (("variation = 0.005", "variation = 0.03"), "patch[0].comb[0].teeth", "overlap"),
    (("resolution = [10, 8, 5]", "resolution = [10, 0, 5]"), "resolution[1]", ">= 1"),
    (("resolution = [10, 8, 5]", "resolution = [10, 8]"), "resolution", "list of 3"),
    (("resolution = [10, 8, 5]", "resolution = [10, 1, 5]"), "resolution", "M >= 2"),
    (("resolution = [10, 8, 5]", "resolution = [1000, 1000, 20]"), "resolution", "cells"),
    (("hairs = 300", "hairs = 9000000"), "patch[0].hairs", "strand samples"),
    (("thickness = 0.1", "thickness = 0"), "patch[0].thickness", "> 0"),
    (("thickness = 0.1", "thickness = -1.0"), "patch[0].thickness", "> 0"),
    (("thickness = 0.1\n", ""), "patch[0].thickness", "is required"),
    (("th = 0.05", "th = -0.1"), "shadow.th", ">= 0"),
    (("th = 0.05", "th = nan"), "shadow.th", "finite"),
    (("samples_per_segment = 3", "samples_per_segment = 3.5"), "strands.samples_per_segment", "integer"),
    (("hairs = 300", "hairs = 0"), "patch[0].hairs", ">= 1"),
    (('name = "sheet"', 'name = "a b; #declare"'), "patch[0].name", "not allowed"),
    (("u2 = [[0.0, -1.0, 0.2]", "u2 = [[0.0, -1.1, 0.2]"), "patch[0].u2 and v1", "do not meet"),
    (("v2 = [[1.0, 0.0, 0.0]", "v2 = [[1.0, 0.0, 0.5]"), "patch[0].u1 and v2", "U1(1) = V2(0)"),
    (("u1 = [[0.0, 0.0, 0.0], [0.5, 0.1, 0.0], [1.0, 0.0, 0.0]]", "u1 = [[0.0, 0.0, 0.0], [0.5, 0.1]]"),
     "patch[0].u1[1]", "3 finite numbers"),
    (("u1 = [[0.0, 0.0, 0.0], [0.5, 0.1, 0.0], [1.0, 0.0, 0.0]]", "u1 = [[0.0, 0.0, 0.0]]"),
     "patch[0].u1", "at least 2 points"),
    (("path = [[0.0, 0.0], [0.03, 0.5], [0.0, 1.0]]", "path = [[0.0, 0.0], [0.03, 1.5]]"),
     "patch[0].comb[0].path", "t in [0, 1]"),
    (("path = [[0.0, 0.0], [0.03, 0.5], [0.0, 1.0]]", "path = [[0.0, 0.0], [0.03, 0.6], [0.0, 0.5]]"),
     "patch[0].comb[0].path", "increase strictly"),
    (("path = [[0.0, 0.0], [0.03, 0.5], [0.0, 1.0]]", "paths = [[[0.2, 0.0], [1.2, 1.0]]]"),
     "patch[0].comb[0].paths[0]", "lie in [0, 1]"),
    (("variation = 0.005", "variation = 0.005\nt_range = [0.5, 0.2]"), "patch[0].comb[0].t_range", "t0 < t1"),
    (("path = [[0.0, 0.0], [0.03, 0.5], [0.0, 1.0]]", "path = [[0.0, 0.3], [0.0, 1.0]]\nt_range = [0.0, 1.0]"),
     "patch[0].comb[0].t_range", "beyond the tooth paths"),
    (("[[patch.comb]]", "[patch.comb]"), "patch[0].comb", "array of tables"),
    (("seed = 7", 'seed = 7\n[render]\nmodel = "marschner"'), "render.model", "not one of"),
    (("seed = 7", 'seed = 7\n[render]\nshadow = "light"'), "render.shadow", "tsv, lights"),
    (("seed = 7", "seed = 7\n[render]\nhair_opacity = -1.0"), "render.hair_opacity", ">= 0"),
    (("seed = 7", "seed = 7\n[render.fibre]\nior = 0.5"), "render.fibre.ior", ">= 1"),
    (("seed = 7", "seed = 7\n[render.fibre]\nshine = 2.0"), "render.fibre.shine", "not a known key"),
    (("samples_per_segment = 3", "samples_per_segment = 3\nmelanin = -1.0"), "strands.melanin", ">= 0"),
    (("samples_per_segment = 3", "samples_per_segment = 3\nmelanin = 1.0\ncolor = [0.1, 0.1, 0.1]"),
     "strands.melanin", "keep one of them"),
]


@pytest.mark.parametrize("change, key, words", BAD, ids=[b[1] or "file" for b in BAD])
def test_bad_input_names_the_file_and_key(small_text, change, key, words):
    old, new = change
    assert old in small_text
    with pytest.raises(HairstyleError) as info:
        loads(small_text.replace(old, new, 1), source="my.toml")
    e = info.value
    assert e.source == "my.toml" and e.key == key
    assert words in str(e)
    assert str(e).startswith(f"my.toml: {key}" if key else "my.toml")


def _with_curves(text, **curves):
    for k, points in curves.items():
        start = text.index(f"{k} = ")
        end = text.index("\n", start)
        text = text[:start] + f"{k} = {points}" + text[end:]
    return text


def test_degenerate_patch(small_text):
    # Corners that meet, on a patch that is a line: U1 = U2 along x, V1 and V2 points.
    line = _with_curves(small_text, u1="[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]", u2="[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]",
                        v1="[[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]", v2="[[1.0, 0.0, 0.0], [1.0, 0.0, 0.0]]")
    with pytest.raises(HairstyleError, match="the patch is degenerate: it has zero area") as info:
        loads(line)
    assert info.value.key == "patch[0]"
    # A triangle: the edge V1 collapsed to a point, so the normal vanishes along it.
    triangle = _with_curves(small_text, u1="[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]", u2="[[0.0, 0.0, 0.0], [1.0, 1.0, 0.0]]",
                            v1="[[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]", v2="[[1.0, 0.0, 0.0], [1.0, 1.0, 0.0]]")
    with pytest.raises(HairstyleError, match="normal vanishes at .s, t. = .0, "):
        loads(triangle)


def test_missing_and_non_utf8_files(tmp_path):
    with pytest.raises(HairstyleError, match="cannot read"):
        load(tmp_path / "nope.toml")
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b"# caf\xe9\nseed = 1\n")
    with pytest.raises(HairstyleError, match="UTF-8"):
        load(bad)


def test_patches_need_at_least_one(small_text):
    with pytest.raises(HairstyleError, match=r"patch: is required"):
        loads("seed = 1\n")


def test_comb_values_reach_the_model(small_text):
    c = loads(small_text).patches[0].combs[0]
    assert (c.teeth, c.z0, c.z1, c.depth, c.variation) == (5, 0.08, 0.16, 0.6, 0.005)
    np.testing.assert_allclose([p(np.array([0.5]))[0, 0] for p in c.paths], np.arange(5) * 0.2 + 0.1 + 0.03)


def test_the_documented_example_is_the_plate2_scene():
    from tsvpov.model.build import build

    doc = (SCENES.parent / "docs" / "hairstyle.md").read_text()
    example = loads(doc.split("## An example", 1)[1].split("```toml\n", 1)[1].split("```", 1)[0])
    scene = load(SCENES / "plate2.toml")
    a, b = build(example.with_overrides(hairs=50)), build(scene.with_overrides(hairs=50))
    assert np.array_equal(a.points, b.points) and np.array_equal(a.shadow, b.shadow)
    assert example.render == scene.render


def test_render_model_shadow_and_melanin_are_read(small_text):
    from tsvpov.shade.fibre import melanin_color

    text = small_text.replace("samples_per_segment = 3", "samples_per_segment = 3\nmelanin = 1.3")
    style = loads(text + '\n[render]\nmodel = "fibre"\nshadow = "lights"\nhair_opacity = 0.1\n'
                         '[render.fibre]\nshift = 7.0\n')
    assert (style.render.model, style.render.shadow, style.render.hair_opacity) == ("fibre", "lights", 0.1)
    assert style.render.fibre.shift == 7.0 and style.render.fibre.ior == 1.55
    np.testing.assert_allclose(style.look.color, melanin_color(1.3))
    plain = loads(small_text)
    assert (plain.render.model, plain.render.shadow) == ("kajiya-kay", "tsv")  # the paper's
