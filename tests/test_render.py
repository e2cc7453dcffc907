"""Rendering through POV-Ray: images against references, errors, antialiasing, sandbox.

These need POV-Ray and bubblewrap, which `make test` installs.
"""

import subprocess
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from tsvpov.cli import main
from tsvpov.hairstyle import load
from tsvpov.image import read_linear
from tsvpov.render import RenderOptions, bundled_templates, render, subpixel_offsets

SCENES = Path(__file__).parent.parent / "scenes"
SIZE = 96


def run(*args):
    return CliRunner().invoke(main, [str(a) for a in args])


def small(name, hairs):
    return load(SCENES / f"{name}.toml").with_overrides(hairs=hairs)


def rendered(tmp_path, name, hairs, filename="out.png", **options):
    out = tmp_path / filename
    render(small(name, hairs), out, RenderOptions(width=SIZE, height=SIZE, **options))
    return out


# --- images against references ----------------------------------------------------------------

@pytest.mark.parametrize("name, hairs", [("plate2", 800), ("plate1", 1200)])
def test_kajiya_kay_render_matches_reference(tmp_path, compare_image, name, hairs):
    compare_image(rendered(tmp_path, name, hairs), f"{name}-kajiya-kay-{SIZE}")


def test_povray_shading_in_the_studio_matches_reference(tmp_path, compare_image):
    out = rendered(tmp_path, "plate2", 800, shading="povray", template="studio")
    compare_image(out, f"plate2-povray-studio-{SIZE}")


def test_smooth_strands_match_reference(tmp_path, compare_image):
    # POV-Ray traces b_spline sweeps slowly (the README's benchmark): few strands, small image.
    out = tmp_path / "out.png"
    render(small("plate2", 60), out, RenderOptions(width=64, height=64, strands="smooth"))
    compare_image(out, "plate2-smooth-64")


def test_shading_modes_differ(tmp_path):
    kk = read_linear(rendered(tmp_path, "plate2", 600, "a.png", aa="off"))
    pr = read_linear(rendered(tmp_path, "plate2", 600, "b.png", aa="off", shading="povray"))
    assert np.abs(kk - pr).mean() > 0.01


# --- determinism and antialiasing -------------------------------------------------------------

def test_same_seed_same_bytes(tmp_path):
    a = rendered(tmp_path, "plate2", 600, "a.png")
    b = rendered(tmp_path, "plate2", 600, "b.png")
    assert a.read_bytes() == b.read_bytes()


def test_accumulate_with_one_sample_equals_a_plain_render(tmp_path):
    plain = read_linear(rendered(tmp_path, "plate2", 600, "plain.png", aa="off"))
    one = read_linear(rendered(tmp_path, "plate2", 600, "one.png", aa="accumulate", samples=1))
    np.testing.assert_array_equal(one, plain)


def test_accumulate_with_several_samples_smooths(tmp_path):
    plain = read_linear(rendered(tmp_path, "plate2", 600, "plain.png", aa="off"))
    four = read_linear(rendered(tmp_path, "plate2", 600, "four.png", aa="accumulate", samples=4))
    assert not np.array_equal(four, plain)
    # averaging shifted renders blurs edges: neighbouring pixels differ less
    def roughness(img):
        return np.abs(np.diff(img, axis=1)).mean()
    assert roughness(four) < roughness(plain)
    assert abs(four.mean() - plain.mean()) < 0.05  # the same picture, smoothed (means of sRGB values)


def test_subpixel_offsets_are_spread_within_a_pixel():
    np.testing.assert_array_equal(subpixel_offsets(1), [[0.0, 0.0]])
    off = subpixel_offsets(16)
    assert off.shape == (16, 2) and np.all(np.abs(off) <= 0.5)
    assert len(np.unique(np.round(off, 9), axis=0)) == 16


@pytest.mark.parametrize("ext, fmt", [(".exr", "half"), (".tif", "uint16"), (".png", "uint8")])
def test_output_formats(tmp_path, ext, fmt):
    import OpenImageIO as oiio

    out = rendered(tmp_path, "plate2", 300, f"out{ext}", aa="off", preview=True)
    spec = oiio.ImageBuf(str(out)).spec()
    assert (spec.width, spec.height, str(spec.format)) == (SIZE, SIZE, fmt)
    assert [p.name for p in tmp_path.iterdir()] == [out.name]  # no temporary files left


# --- every bundled scene with every bundled template parses ---------------------------------

@pytest.mark.parametrize("template", sorted(bundled_templates()))
@pytest.mark.parametrize("scene", ["plate1", "plate2"])
def test_bundled_scenes_and_templates_render(tmp_path, scene, template):
    for shading in ("kajiya-kay", "povray"):
        out = tmp_path / f"{shading}.png"
        render(small(scene, 200), out, RenderOptions(width=24, height=24, preview=True, template=template,
                                                     shading=shading))
        assert read_linear(out).shape == (24, 24, 3)


# --- the scene command and rendering by hand ------------------------------------------------

def test_scene_folder_renders_by_hand_from_anywhere(tmp_path):
    folder = tmp_path / "scene"
    result = run("scene", SCENES / "plate2.toml", "-o", folder, "--hairs", "200", "--width", "32",
                 "--height", "32", "-q")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in folder.iterdir()) == ["scene.pov", "tsv_hair.inc", "tsv_head.inc",
                                                        "tsv_setup.inc"]
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = subprocess.run(["povray", "+W32", "+H32", "-D", f"+O{elsewhere / 'hand.png'}", str(folder / "scene.pov")],
                         cwd=elsewhere, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert (elsewhere / "hand.png").is_file()


def test_hair_include_has_one_sweep_per_segment_with_tapering_radius(tmp_path):
    folder = tmp_path / "scene"
    assert run("scene", SCENES / "plate2.toml", "-o", folder, "--hairs", "10", "-q").exit_code == 0
    sweeps = [l for l in (folder / "tsv_hair.inc").read_text().splitlines() if l.startswith("sphere_sweep")]
    assert len(sweeps) == 10 * 76
    radii = [float(s.split(">,")[1].split(",")[0]) for s in sweeps[:76]]
    assert radii[0] == pytest.approx(0.004, rel=1e-3) and radii[-1] < radii[0]
    assert all(a >= b for a, b in zip(radii, radii[1:]))


# --- errors ---------------------------------------------------------------------------------

def test_broken_template_reports_povray_message_with_file_and_line(tmp_path):
    broken = tmp_path / "broken.pov"
    text = bundled_templates()["default"].read_text().replace("camera { TSV_Camera }", "camera { TSV_Camera")
    broken.write_text(text)
    line = text.splitlines().index("camera { TSV_Camera") + 1
    out = tmp_path / "out.png"
    result = run("render", SCENES / "plate2.toml", "-o", out, "--hairs", "50", "--width", "16", "--height", "16",
                 "--template", broken, "-q")
    assert result.exit_code == 1
    assert f"File '{broken}' line" in result.output and "Parse Error" in result.output
    assert "Traceback" not in result.output
    assert not out.exists()
    reported = int(result.output.split(f"File '{broken}' line ")[1].split(":")[0])
    assert line <= reported <= line + 2  # POV-Ray notices the missing brace at the next token


def test_missing_povray(tmp_path, monkeypatch):
    monkeypatch.setenv("TSVPOV_POVRAY", str(tmp_path / "no-povray"))
    result = run("render", SCENES / "plate2.toml", "-o", tmp_path / "out.png", "--hairs", "10", "-q")
    assert result.exit_code == 1 and "TSVPOV_POVRAY" in result.output and "Traceback" not in result.output
    monkeypatch.delenv("TSVPOV_POVRAY")
    monkeypatch.setenv("PATH", str(tmp_path))
    result = run("render", SCENES / "plate2.toml", "-o", tmp_path / "out.png", "--hairs", "10", "-q")
    assert result.exit_code == 1 and "POV-Ray was not found" in result.output
    assert not (tmp_path / "out.png").exists()


def test_too_old_povray(tmp_path, monkeypatch):
    fake = tmp_path / "povray"
    fake.write_text("#!/bin/sh\necho 'POV-Ray 3.6.1' >&2\n")
    fake.chmod(0o755)
    monkeypatch.setenv("TSVPOV_POVRAY", str(fake))
    result = run("render", SCENES / "plate2.toml", "-o", tmp_path / "out.png", "--hairs", "10", "-q")
    assert result.exit_code == 1 and "3.6.1" in result.output and "3.7 or newer" in result.output


def test_bad_output_extension_is_a_usage_error(tmp_path):
    assert run("render", SCENES / "plate2.toml", "-o", tmp_path / "out.gif").exit_code == 2


# --- the sandbox --------------------------------------------------------------------------------

def test_povray_cannot_write_outside_its_render_folder(tmp_path):
    target = tmp_path / "escaped.txt"
    evil = tmp_path / "evil.pov"
    evil.write_text(bundled_templates()["hair-only"].read_text() +
                    f'\n#fopen F "{target}" write\n#write (F, "x")\n#fclose F\n')
    result = run("render", SCENES / "plate2.toml", "-o", tmp_path / "out.png", "--hairs", "10",
                 "--width", "16", "--height", "16", "--template", evil, "-q")
    assert result.exit_code == 1 and "POV-Ray failed" in result.output
    assert not target.exists()


# --- templates command --------------------------------------------------------------------------

def test_templates_lists_and_copies(tmp_path):
    listing = run("templates")
    assert listing.exit_code == 0
    for name in bundled_templates():
        assert name in listing.output
    out = tmp_path / "mine.pov"
    assert run("templates", "studio", "-o", out).exit_code == 0
    assert out.read_text() == bundled_templates()["studio"].read_text()
    assert run("templates", "studio", "-o", out).exit_code == 1  # never overwrites
    assert run("templates", "nope").exit_code == 2
