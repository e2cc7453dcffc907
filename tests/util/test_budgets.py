"""Issue 20, "Budgets that miss work" and the check/stats/build papercuts of "Messages": each
reproduced (control points, free hairs and frames counted before work; one clear line for a
broken head mesh, a file of another kind or a case-only typo; no terminal escape reaching
the terminal)."""

import os
import re
import struct
import tracemalloc

import numpy as np
import pytest
from click.testing import CliRunner

from conftest import SCENES, SMALL
from tsvpov.cli import main


def curve(a, b, n):
    """TOML text of ``n`` control points evenly from ``a`` to ``b``."""
    pts = np.linspace(a, b, n)
    return "[" + ", ".join(f"[{x:.6f}, {y:.6f}, {z:.6f}]" for x, y, z in pts) + "]"


def patch_of(n):
    """SMALL with ``n`` control points on its u1 curve."""
    return re.sub(r"(?m)^u1 = .*$", "u1 = " + curve((0.0, 0.0, 0.0), (1.0, 0.0, 0.0), n), SMALL)


def animation(tmp_path, style_text, body):
    (tmp_path / "a.toml").write_text(style_text)
    path = tmp_path / "anim.toml"
    path.write_text('[[key]]\nframe = 1\nhairstyle = "a.toml"\n' + body)
    return path


# --- budgets that miss work -------------------------------------------------------------------

@pytest.mark.slow
def test_control_points_are_counted_before_any_curve_is_fitted(run, write_style, monkeypatch):
    import tsvpov.geometry.coons

    def never(*args, **kwargs):
        raise AssertionError("a curve was fitted before the budget was checked")

    path = write_style(patch_of(20_000))
    monkeypatch.setattr(tsvpov.geometry.coons.CoonsPatch, "from_points", classmethod(never))
    result = run("check", path)
    assert result.exit_code == 2, result.output
    assert f"{path}: patch[0].u1: this asks for 20,009 control points" in result.output
    assert "--limit control_points=VALUE" in result.output
    assert run("check", write_style(SMALL), "--limit", "control_points=10").exit_code == 2


def test_control_points_cost_memory_linear_in_them():
    from tsvpov.geometry.lagrange import weights

    knots = np.linspace(0.0, 1.0, 5_000)  # a dense (m, m) slope matrix would be 200 MB
    tracemalloc.start()
    weights(knots, np.linspace(0.0, 1.0, 100))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < 20 * 2**20


def test_check_reports_control_points_and_free_hairs(run, write_style, monkeypatch):
    import tsvpov.model.build

    built = []
    real = tsvpov.model.build.free_particles
    monkeypatch.setattr(tsvpov.model.build, "free_particles", lambda patch, *a: built.append(patch.free_hairs) or real(patch, *a))
    path = write_style(SMALL.replace("hairs = 300", "hairs = 300\nfree_hairs = 100000"))
    result = run("check", path)
    assert result.exit_code == 0, result.output
    assert re.search(r"cost samples +2,206,600 ", result.output)  # (300 + 100,000) × 22
    assert re.search(r"cost control_points +12 ", result.output)
    assert built and max(built) <= 300  # the inside-the-head estimate built a few, not all
    # 640,000 free hairs: refused, named, before any is built
    built.clear()
    heavy = run("check", write_style(SMALL.replace("hairs = 300", "hairs = 300\nfree_hairs = 640000")))
    assert heavy.exit_code == 2 and "patch[0].free_hairs: this asks for" in heavy.output
    assert "POV-Ray memory" in heavy.output and built == []


def test_frames_are_counted_before_any_frame(run, tmp_path, monkeypatch):
    from tsvpov.anim.interpolate import Interpolator

    monkeypatch.setattr(Interpolator, "check", lambda *a: pytest.fail("frames checked before the budget"))
    path = animation(tmp_path, SMALL, "[[pose]]\nframe = 1\n[[pose]]\nframe = 100000\nrotate = [0.0, 10.0, 0.0]\n")
    result = run("check", path)
    assert result.exit_code == 2, result.output
    assert f"{path}: pose[1].frame: this asks for" in result.output and "--limit frames=VALUE" in result.output
    build = run("build", path, "-o", tmp_path / "x.usdc")
    assert build.exit_code == 2 and "'frames'" in build.output and not (tmp_path / "x.usdc").exists()


def test_a_usd_animation_is_refused_for_its_memory_before_any_frame(run, tmp_path, monkeypatch):
    monkeypatch.setattr("tsvpov.cli.build.write_animation", lambda *a, **k: pytest.fail("frames built"))
    path = animation(tmp_path, SMALL, "[[pose]]\nframe = 2000\n")
    result = run("build", path, "-o", tmp_path / "x.usdc", "--limit", "usd_memory=100M")
    assert result.exit_code == 2, result.output
    assert f"{path}: pose[0].frame: " in result.output and "memory for the USD stage" in result.output
    assert "MiB" in result.output and "--limit usd_memory=VALUE" in result.output


def test_check_of_an_animation_reports_its_budgets_and_inward_normals(run, tmp_path):
    path = animation(tmp_path, SMALL, "[[pose]]\nframe = 12\n")  # SMALL's normals point inward
    result = run("check", path)
    assert result.exit_code == 0, result.output
    for name in ("keys", "frames", "usd_memory", "samples", "control_points", "scene_memory"):
        assert re.search(rf"cost {name} ", result.output), name
    assert "a.toml:  warning: most of sheet's normals point towards the head centre" in result.output
    assert "set flip_normal = true" in result.output


# --- messages of check, stats and build -----------------------------------------------------

@pytest.mark.slow
def test_check_says_valid_only_after_the_head_mesh_is_read(run, tmp_path):
    (tmp_path / "h.obj").write_bytes(b"v 0 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 99\n")
    style = tmp_path / "style.toml"
    style.write_text(SMALL + '\n[render]\nhead = "h.obj"\n')
    result = run("check", style)
    assert result.exit_code == 2 and ": valid;" not in result.output
    assert f"{style}: render.head: " in result.output


@pytest.mark.parametrize("center, flip, advice", [
    ("[0.5, -0.5, -5.0]", "false", "set flip_normal = true for it"),
    ("[0.5, -0.5, 5.0]", "true", "remove flip_normal = true from it"),
])
def test_the_inward_normal_warning_fits_the_patch(run, write_style, center, flip, advice):
    text = SMALL.replace("seed = 7", f"seed = 7\ncenter = {center}").replace(
        "thickness = 0.1", f"thickness = 0.1\nflip_normal = {flip}")
    result = run("check", write_style(text))
    assert result.exit_code == 0 and "normals outward 0%" in result.output
    assert advice in result.output


@pytest.mark.parametrize("name, data, words", [
    ("head.obj", b"v 0.0 0.0 0.0\n" * 400_000 + b"f 1 2 3\n", "Wavefront OBJ"),  # 5.6 MB
    ("groom.usda", b"#usda 1.0\n(\n    defaultPrim = \"tsvpov\"\n)\n", "USD text file (.usda), an output of `tsvpov build`"),
    ("groom.usdc", b"PXR-USDC" + bytes(100), "binary USD file"),
    ("scene.pov", b"#version 3.7;\n#include \"tsv_hair.inc\"\ncamera { location <0, 0, -4> }\n", "--template"),
    ("template.txt", b"#include \"colors.inc\"\nsphere { <0, 0, 0>, 1 }\n", "POV-Ray scene file"),
    ("head.ply", b"ply\nformat ascii 1.0\nend_header\n", "PLY mesh"),
])
def test_a_file_of_another_kind_is_named(run, tmp_path, name, data, words):
    path = tmp_path / name
    path.write_bytes(data)
    result = run("check", path)
    assert result.exit_code == 2 and words in result.output, result.output
    assert "kilobytes" not in result.output and "not valid TOML" not in result.output


@pytest.mark.parametrize("old, new, hint", [
    ("u1 = ", "U1 = ", "The file has 'U1': did you mean 'u1'?"),
    ("seed = 7", "Seed = 7", "Did you mean 'seed'?"),
    ("teeth = 5", "Teeth = 5", "did you mean 'teeth'?"),
])
def test_a_case_only_typo_gets_a_hint(run, write_style, old, new, hint):
    result = run("check", write_style(SMALL.replace(old, new)))
    assert result.exit_code == 2 and hint in result.output, result.output


def test_check_prints_byte_costs_in_human_sizes(run):
    result = run("check", SCENES / "plate2.toml")
    line = next(l for l in result.output.splitlines() if "cost scene_memory" in l)
    assert re.search(r"\d+(\.\d+)? MiB of at most 6 GiB", line) and "6,442,450,944" not in line


def test_stats_layers_do_not_read_as_comparisons(run, write_style):
    result = run("stats", write_style(SMALL))
    assert result.exit_code == 0 and "u-layers before" in result.output and "u-layers after" in result.output
    assert not re.search(r"\d>\d", result.output)


def test_limit_help_names_every_budget(run):
    from tsvpov.util.budget import Limits

    text = " ".join(run("check", "--help").output.split())
    for name in Limits.names():
        assert name in text, name
    assert "dynamics" in text


@pytest.mark.parametrize("name, data", [
    ("h.obj", os.urandom(3000)),  # binary garbage: trimesh asks charset_normalizer
    ("h.ply", b"ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nend_header\n1 2 3\n"),  # KeyError 'y'
    ("h.ply", b"ply\nformat ascii 1.0\nelement vertex x\nend_header\n"),
    ("h.glb", b"glTF" + os.urandom(100)),
    ("h.glb", b"glTF" + struct.pack("<III", 2, 40, 12) + b"JSON{not json!!}"),
    ("h.obj", b"v 1e39 0 0\nv 0 1 0\nv 0 0 1\nf 1 2 3\n"),  # a RuntimeWarning inside trimesh
    ("h.obj", b"v 0 0 0\nv 0 1 0\nv 0 0 1\nf -5 2 3\n"),
])
def test_a_broken_head_mesh_is_one_clear_line(run, tmp_path, name, data):
    (tmp_path / name).write_bytes(data)
    style = tmp_path / "style.toml"
    style.write_text(SMALL + f'\n[render]\nhead = "{name}"\n')
    result = run("check", style)
    assert result.exit_code == 2, result.output
    assert len(result.output.strip().splitlines()) == 1 and f"{style}: render.head: " in result.output
    for leak in ("charset_normalizer", "AssertionError", "RuntimeWarning", "KeyError", "IndexError",
                 "ModuleNotFoundError", "Traceback"):
        assert leak not in result.output, result.output


@pytest.mark.parametrize("args", [
    ("build", "{small}", "-o", "\x1b[2Jx.npz"),
    ("build", "{small}", "-o", "nowhere/\x1b[2Jx.npz"),
    ("build", "{small}", "-o", "x.\x1b[2J"),
    ("stats", "\x1b]0;x\x07.toml"),
    ("check", "\x1b]0;x\x07.toml"),
    ("stats", "\x1b]0;missing\x07.toml"),
])
def test_terminal_escapes_in_a_path_reach_no_terminal(tmp_path, args, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "small.toml").write_text(SMALL)
    (tmp_path / "\x1b]0;x\x07.toml").write_text(SMALL)
    # color=True: click strips nothing, as on a terminal
    result = CliRunner().invoke(main, [a.format(small="small.toml") for a in args], color=True)
    assert "\x1b" not in result.output and "\x07" not in result.output, repr(result.output)
    if args[0] != "stats" or "missing" in args[1]:  # stats of a file names no path
        assert "\\x1b" in result.output, repr(result.output)


def test_a_still_in_tiles_counts_the_povray_memory_of_the_tiles_traced_at_once(run):
    # the long hair at a million strands: 76 million segments, tiled by auto in 76 tiles,
    # two at a time here; whole, it is over the limit many times
    from tsvpov.render.options import RenderOptions
    from tsvpov.render.tiles import povray_share
    from tsvpov.style.hairstyle import load
    from tsvpov.util.budget import BYTES_PER_SEGMENT, Limits, render_costs

    style = load(SCENES / "long.toml", limits=Limits(samples=1e8)).with_overrides(hairs=1_000_000)
    whole = 1_000_000 * 76 * BYTES_PER_SEGMENT

    def memory(**given):
        options = RenderOptions(tile_jobs=2, **given)
        return render_costs(style, options, povray_share(style, options))[0].value

    assert memory() == pytest.approx(whole * 2 / 76)
    assert memory(tiles=8) == pytest.approx(whole / 4)
    for whole_still in ({"tiles": 1}, {"strands": "smooth"}, {"shading": "povray"}, {"shadow": "tsv"}):
        assert memory(**whole_still) >= whole * (22 / 76 if "strands" in whole_still else 1), whole_still
    # so the render is not refused for the whole scene's memory, and --tiles 1 is
    args = [SCENES / "long.toml", "--hairs", "1000000", "--limit", "samples=1e8", "--jobs", "2", "-o"]
    result = run("render", *args, "/nonexistent-folder/x.png", "--tiles", "1")
    assert result.exit_code == 2 and "scene_memory" in result.output, result.output
    result = run("render", *args, "/nonexistent-folder/x.png")  # past the budget, to the output's check
    assert "scene_memory" not in result.output and "/nonexistent-folder does not exist" in result.output, result.output
