"""Rendering through POV-Ray: images against references, errors, antialiasing, sandbox.

The tests marked ``povray`` need POV-Ray and bubblewrap, which `make test` installs.
"""

import shlex
import subprocess

import numpy as np
import pytest

from conftest import SCENES
from tsvpov.style.hairstyle import load
from tsvpov.render.image import read_linear
from tsvpov.render.still import render_still
from tsvpov.render.pov.template import bundled_templates, resolve_template
from tsvpov.render.trace import subpixel_offsets
from tsvpov.render.options import RenderOptions

SIZE = 96


def rendered(tmp_path, name, hairs, filename="out.png", template="default", **options):
    out = tmp_path / filename
    render_still(load(SCENES / f"{name}.toml").with_overrides(hairs=hairs), out,
                 RenderOptions(width=SIZE, height=SIZE, **options), template=resolve_template(template))
    return out


# --- images against references ----------------------------------------------------------------

@pytest.mark.povray
@pytest.mark.parametrize("name, hairs", [("plate2", 800), ("plate1", 1200)])
def test_kajiya_kay_render_matches_reference(tmp_path, compare_image, name, hairs):
    compare_image(rendered(tmp_path, name, hairs), f"{name}-kajiya-kay-{SIZE}")


@pytest.mark.povray
@pytest.mark.parametrize("name, hairs", [("long", 2200), ("bob", 2000)])
def test_haircut_render_matches_reference(tmp_path, compare_image, name, hairs):
    # as the files say: the fibre model, shadowed from the lights
    assert load(SCENES / f"{name}.toml").render.model == "fibre"
    compare_image(rendered(tmp_path, name, hairs), f"{name}-fibre-lights-{SIZE}")


@pytest.mark.povray
def test_povray_shading_in_the_studio_matches_reference(tmp_path, compare_image):
    out = rendered(tmp_path, "plate2", 800, shading="povray", template="studio")
    compare_image(out, f"plate2-povray-studio-{SIZE}")


@pytest.mark.povray
def test_smooth_strands_match_reference(tmp_path, compare_image):
    # POV-Ray traces b_spline sweeps slowly (the README's benchmark): few strands, small image.
    out = tmp_path / "out.png"
    render_still(load(SCENES / "plate2.toml").with_overrides(hairs=60), out,
                 RenderOptions(width=64, height=64, strands="smooth"), template=resolve_template("default"))
    compare_image(out, "plate2-smooth-64")


@pytest.mark.povray
def test_shading_modes_differ(tmp_path):
    kk = read_linear(rendered(tmp_path, "plate2", 600, "a.png", aa="off"))
    pr = read_linear(rendered(tmp_path, "plate2", 600, "b.png", aa="off", shading="povray"))
    assert np.abs(kk - pr).mean() > 0.01


# --- determinism and antialiasing -------------------------------------------------------------

@pytest.mark.povray
def test_same_seed_same_bytes(tmp_path):
    a = rendered(tmp_path, "plate2", 600, "a.png")
    b = rendered(tmp_path, "plate2", 600, "b.png")
    assert a.read_bytes() == b.read_bytes()


@pytest.mark.povray
def test_accumulate_with_one_sample_equals_a_plain_render(tmp_path):
    plain = read_linear(rendered(tmp_path, "plate2", 600, "plain.png", aa="off"))
    one = read_linear(rendered(tmp_path, "plate2", 600, "one.png", aa="accumulate", samples=1))
    np.testing.assert_array_equal(one, plain)


@pytest.mark.povray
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


@pytest.mark.povray
@pytest.mark.parametrize("ext, fmt", [(".exr", "half"), (".tif", "uint16"), (".png", "uint8")])
def test_output_formats(tmp_path, ext, fmt):
    import OpenImageIO as oiio

    out = rendered(tmp_path, "plate2", 300, f"out{ext}", aa="off", preview=True)
    spec = oiio.ImageBuf(str(out)).spec()
    assert (spec.width, spec.height, str(spec.format)) == (SIZE, SIZE, fmt)
    assert [p.name for p in tmp_path.iterdir()] == [out.name]  # no temporary files left


# --- every bundled scene with every bundled template parses ---------------------------------

@pytest.mark.povray
@pytest.mark.parametrize("template", sorted(bundled_templates()))
@pytest.mark.parametrize("name", ["plate1", "plate2"])
def test_bundled_scenes_and_templates_render(tmp_path, scene, name, template):
    for shading in ("kajiya-kay", "povray"):
        out = tmp_path / f"{shading}.png"
        render_still(scene(name, 200), out, RenderOptions(width=24, height=24, preview=True, shading=shading),
                     template=resolve_template(template))
        assert read_linear(out).shape == (24, 24, 3)


# --- the scene command and rendering by hand ------------------------------------------------

@pytest.mark.povray
def test_scene_folder_renders_by_hand_from_anywhere_without_warnings(run, tmp_path):
    folder = tmp_path / "scene"
    result = run("scene", SCENES / "plate2.toml", "-o", folder, "--hairs", "200", "--width", "32",
                 "--height", "32")
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in folder.iterdir()) == ["scene.pov", "tsv_hair.inc", "tsv_head.inc",
                                                        "tsv_setup.inc"]
    # the printed command is render's: no preview window (-D), the same antialiasing
    command = shlex.split(result.output.split("templates you trust): ")[1])
    assert command[:3] == ["povray", "+W32", "+H32"] and "-D" in command
    assert set(RenderOptions().antialias) <= set(command) and command[-1] == str(folder / "scene.pov")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    out = subprocess.run([*command[:-1], f"+O{elsewhere / 'hand.png'}", command[-1]],
                         cwd=elsewhere, capture_output=True, text=True)
    assert out.returncode == 0, out.stderr[-2000:]
    assert (elsewhere / "hand.png").is_file()
    assert "Parse Warning" not in out.stderr, out.stderr  # "camera vectors are not perpendicular", "#version"


@pytest.mark.povray
def test_accumulation_passes_parse_without_warnings(tmp_path, run):
    folder = tmp_path / "scene"
    assert run("scene", SCENES / "plate2.toml", "-o", folder, "--hairs", "20", "--width", "32", "--height", "32",
               "-q").exit_code == 0
    for dx, dy in subpixel_offsets(3):
        out = subprocess.run(["povray", "+W32", "+H32", "-D", "-A", f"Declare=TSV_ShiftX={float(dx)!r}",
                              f"Declare=TSV_ShiftY={float(dy)!r}", f"+O{tmp_path / 'pass.png'}",
                              str(folder / "scene.pov")], cwd=tmp_path, capture_output=True, text=True)
        assert out.returncode == 0 and "Parse Warning" not in out.stderr, out.stderr


@pytest.mark.povray
def test_hair_include_has_one_sweep_per_segment_with_tapering_radius(run, tmp_path):
    folder = tmp_path / "scene"
    assert run("scene", SCENES / "plate2.toml", "-o", folder, "--hairs", "10", "--simplify", "0", "-q").exit_code == 0
    sweeps = [l for l in (folder / "tsv_hair.inc").read_text().splitlines() if l.startswith("sphere_sweep")]
    assert len(sweeps) == 10 * 76
    radii = [float(s.split(">")[1].split("<")[0]) for s in sweeps[:76]]
    # 10 of the file's 4000 hairs: the radius scales by sqrt(4000 / 10) to keep the coverage
    assert radii[0] == pytest.approx(0.004 * 20, rel=1e-3) and radii[-1] < radii[0]
    assert all(a >= b for a, b in zip(radii, radii[1:]))


# --- errors ---------------------------------------------------------------------------------

@pytest.mark.povray
def test_broken_template_reports_povray_message_with_file_and_line(run, tmp_path):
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


def test_missing_povray(run, tmp_path, monkeypatch):
    monkeypatch.setenv("TSVPOV_POVRAY", str(tmp_path / "no-povray"))
    result = run("render", SCENES / "plate2.toml", "-o", tmp_path / "out.png", "--hairs", "10", "-q")
    assert result.exit_code == 1 and "TSVPOV_POVRAY" in result.output and "Traceback" not in result.output
    monkeypatch.delenv("TSVPOV_POVRAY")
    monkeypatch.setenv("PATH", str(tmp_path))
    result = run("render", SCENES / "plate2.toml", "-o", tmp_path / "out.png", "--hairs", "10", "-q")
    assert result.exit_code == 1 and "POV-Ray was not found" in result.output
    assert not (tmp_path / "out.png").exists()


@pytest.mark.povray
def test_too_old_povray(run, tmp_path, monkeypatch):
    fake = tmp_path / "povray"
    fake.write_text("#!/bin/sh\necho 'POV-Ray 3.6.1' >&2\n")
    fake.chmod(0o755)
    monkeypatch.setenv("TSVPOV_POVRAY", str(fake))
    result = run("render", SCENES / "plate2.toml", "-o", tmp_path / "out.png", "--hairs", "10", "-q")
    assert result.exit_code == 1 and "3.6.1" in result.output and "3.7 or newer" in result.output


def test_bad_output_extension_is_a_usage_error(run, tmp_path):
    assert run("render", SCENES / "plate2.toml", "-o", tmp_path / "out.gif").exit_code == 2


def test_missing_template_file_is_a_usage_error(run, tmp_path):
    result = run("render", SCENES / "plate2.toml", "-o", tmp_path / "out.png", "--template", tmp_path / "no.pov")
    assert result.exit_code == 2 and "neither a bundled template" in result.output
    assert not (tmp_path / "out.png").exists()


def test_render_options_are_checked_when_made():
    with pytest.raises(ValueError, match="aa must be one of supersample, adaptive, accumulate, off"):
        RenderOptions(aa="jittered")
    with pytest.raises(ValueError, match="shadow must be one of tsv, lights"):
        RenderOptions(shadow="light")
    with pytest.raises(ValueError, match="shading"):
        RenderOptions(shading="phong")
    with pytest.raises(ValueError, match="width"):
        RenderOptions(width=0)


# --- the sandbox --------------------------------------------------------------------------------

@pytest.mark.povray
def test_povray_cannot_write_outside_its_render_folder(run, tmp_path):
    target = tmp_path / "escaped.txt"
    evil = tmp_path / "evil.pov"
    evil.write_text(bundled_templates()["hair-only"].read_text() +
                    f'\n#fopen F "{target}" write\n#write (F, "x")\n#fclose F\n')
    result = run("render", SCENES / "plate2.toml", "-o", tmp_path / "out.png", "--hairs", "10",
                 "--width", "16", "--height", "16", "--template", evil, "-q")
    assert result.exit_code == 1 and "POV-Ray failed" in result.output
    assert not target.exists()


# --- templates command --------------------------------------------------------------------------

def test_templates_lists_and_copies(run, tmp_path):
    listing = run("templates")
    assert listing.exit_code == 0
    for name in bundled_templates():
        assert name in listing.output
    # whole descriptions, not their first lines; and the studio promises no light from its sky
    assert "all the light comes from the scene's lights" in listing.output
    assert "See templates/default.pov" not in listing.output
    out = tmp_path / "mine.pov"
    assert run("templates", "studio", "-o", out).exit_code == 0
    assert out.read_text() == bundled_templates()["studio"].read_text()
    assert run("templates", "studio", "-o", out).exit_code == 1  # never overwrites
    assert run("templates", "nope").exit_code == 2


def test_supersampling_asks_povray_for_a_square_of_rays_in_every_pixel():
    assert RenderOptions().antialias == ("+A0.0", "+AM1", "+R3", "-J")  # 8 samples: 3 x 3
    assert RenderOptions(samples=16).antialias[2] == "+R4"
    assert RenderOptions(samples=10).antialias[2] == "+R4"  # rounded up to a square
    assert RenderOptions(preview=True).antialias == ("-A",)
    assert RenderOptions(aa="accumulate").antialias == ("-A",)  # its passes shift the image instead
    assert RenderOptions(aa="adaptive").antialias[:2] == ("+A0.3", "+AM2")


@pytest.mark.povray
def test_default_quality_traces_at_least_eight_rays_per_pixel_in_one_parse(tmp_path):
    style = load(SCENES / "plate2.toml").with_overrides(hairs=300)
    times = render_still(style, tmp_path / "out.png", RenderOptions(width=48, height=48),
                         template=resolve_template("default"))
    assert times["rays_per_pixel"] >= 8.0
    off = render_still(style, tmp_path / "off.png", RenderOptions(width=48, height=48, aa="off"),
                       template=resolve_template("default"))
    assert off["rays_per_pixel"] == pytest.approx(1.0)


@pytest.mark.povray
def test_render_reports_trace_progress_as_povray_works(tmp_path, monkeypatch):
    monkeypatch.setattr("tsvpov.render.pov.povray._REPORT_EVERY", 0.0)  # every change, not every 2 s
    said = []
    style = load(SCENES / "plate2.toml").with_overrides(hairs=300)
    render_still(style, tmp_path / "out.png", RenderOptions(width=256, height=256),
                 template=resolve_template("default"), progress=said.append)
    shares = [int(m.split(": ")[1].split("%")[0]) for m in said if m.startswith("POV-Ray tracing: ")]
    assert len(shares) >= 2 and shares == sorted(shares) and shares[-1] <= 100
    assert all(m.endswith("of 65,536 pixels") for m in said if m.startswith("POV-Ray tracing: "))


@pytest.mark.povray
def test_alpha_output_makes_the_background_transparent_in_png_and_exr(tmp_path):
    from tsvpov.render.image import srgb_encode

    style = load(SCENES / "plate2.toml").with_overrides(hairs=300)
    for name in ("a.png", "a.exr"):
        render_still(style, tmp_path / name, RenderOptions(width=48, height=48, alpha=True),
                     template=resolve_template("default"))
    png, exr = read_linear(tmp_path / "a.png"), read_linear(tmp_path / "a.exr")  # both read premultiplied
    assert png.shape == exr.shape == (48, 48, 4)
    alpha = exr[..., 3]
    assert alpha[0, 0] == 0.0 and np.all(exr[0, 0, :3] == 0.0)  # a corner: background
    assert alpha.max() == 1.0 and 0.2 < (alpha > 0.99).mean() < 0.9  # the head and hair are opaque
    edge = (alpha > 0.2) & (alpha < 0.8)
    assert edge.any()
    # the same colour in both: EXR premultiplied linear, PNG straight sRGB
    straight = exr[edge][:, :3] / alpha[edge][:, None]
    np.testing.assert_allclose(png[edge][:, 3], alpha[edge], atol=2 / 255)
    np.testing.assert_allclose(png[edge][:, :3] / png[edge][:, 3:], srgb_encode(straight), atol=0.02)
    plain = tmp_path / "plain.png"
    render_still(style, plain, RenderOptions(width=48, height=48), template=resolve_template("default"))
    assert read_linear(plain).shape[-1] == 3


@pytest.mark.povray
def test_pieces_render_about_like_segments(tmp_path):
    import OpenImageIO as oiio

    a = rendered(tmp_path, "plate2", 800, "segments.png", simplify=0.0)  # every sample
    b = rendered(tmp_path, "plate2", 800, "pieces.png", strands="pieces")
    result = oiio.ImageBufAlgo.compare(oiio.ImageBuf(str(a)), oiio.ImageBuf(str(b)), 0.05, 0.05)
    assert result.meanerror < 0.01 and result.nfail / SIZE ** 2 < 0.05


@pytest.mark.povray
def test_default_scene_writes_fewer_sweeps_than_samples_but_looks_the_same(run, tmp_path):
    import OpenImageIO as oiio

    counts = []
    for simplify in ("0", "0.25"):
        folder = tmp_path / f"scene{simplify}"
        assert run("scene", SCENES / "plate2.toml", "-o", folder, "--hairs", "800", "--width", "96", "--height", "96",
                   "--simplify", simplify, "-q").exit_code == 0
        counts.append(sum(l.startswith("sphere_sweep") for l in (folder / "tsv_hair.inc").read_text().splitlines()))
    assert counts[0] == 800 * 76 and counts[1] < 0.6 * counts[0]

    exact = rendered(tmp_path, "plate2", 800, "exact.png", simplify=0.0)
    simple = rendered(tmp_path, "plate2", 800, "simple.png")
    result = oiio.ImageBufAlgo.compare(oiio.ImageBuf(str(exact)), oiio.ImageBuf(str(simple)), 0.05, 0.05)
    assert result.meanerror < 0.005 and result.nfail / SIZE ** 2 < 0.02


@pytest.mark.povray
def test_leaving_out_the_hair_the_head_hides_changes_nothing_the_camera_sees(tmp_path, run):
    import OpenImageIO as oiio

    culled = rendered(tmp_path, "long", 2200, "culled.png")
    whole = rendered(tmp_path, "long", 2200, "whole.png", cull=False)
    result = oiio.ImageBufAlgo.compare(oiio.ImageBuf(str(culled)), oiio.ImageBuf(str(whole)), 0.02, 0.02)
    assert result.maxerror < 0.02, (result.maxerror, result.nfail)
    sizes = []
    for flag in ("--cull", "--no-cull"):
        folder = tmp_path / flag
        assert run("scene", SCENES / "long.toml", "-o", folder, "--hairs", "2200", "--width", "512", "--height", "512",
                   flag, "-q").exit_code == 0
        sizes.append(sum(l.startswith("sphere_sweep") for l in (folder / "tsv_hair.inc").read_text().splitlines()))
    assert sizes[0] < 0.95 * sizes[1]


def test_trace_progress_never_goes_back_when_povray_s_threads_report_out_of_order(monkeypatch):
    from tsvpov.render.pov import povray

    monkeypatch.setattr(povray, "_REPORT_EVERY", 0.0)
    said, told = None, []
    for line in (b"Rendered 6554 of 65536 pixels (10%)\r", b"Rendered 5900 of 65536 pixels (9%)\r",
                 b"Rendered 13108 of 65536 pixels (20%)\r"):
        said, _ = povray._tell(told.append, [line], said, 0.0)
    assert told == ["POV-Ray tracing: 10% of 65,536 pixels", "POV-Ray tracing: 20% of 65,536 pixels"]
