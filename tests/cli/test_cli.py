import numpy as np
import pytest


def test_help_is_complete(run):
    top = run("--help")
    assert top.exit_code == 0 and "build" in top.output and "check" in top.output and "Exit status" in top.output
    build = run("build", "--help")
    for option in ("--output", "--seed", "--hairs", "--quiet", ".npz", ".hair", ".obj"):
        assert option in build.output
    assert run("--version").output.startswith("tsvpov, version")


def test_build_writes_strands_and_a_summary(run, write_style, small_text, tmp_path):
    style = write_style(small_text)
    out = tmp_path / "hair.npz"
    result = run("build", style, "-o", out)
    assert result.exit_code == 0, result.output
    assert "300 strands" in result.output and "sheet" in result.output and "normals outward" in result.output
    # the mean depth of moved and unmoved hair (§3.4 swaps keep the mean over all of it)
    line = next(l for l in result.output.splitlines() if "mean depth u" in l)
    moved, unmoved = (float(x) for x in line.split("mean depth u ")[1].split(" not moved")[0].split(" moved / "))
    assert moved > unmoved + 0.2
    with np.load(out) as d:
        assert d["points"].shape[0] == 300


def test_quiet_prints_nothing(run, write_style, small_text, tmp_path):
    result = run("build", write_style(small_text), "-o", tmp_path / "hair.obj", "--quiet")
    assert result.exit_code == 0 and result.output == ""
    assert (tmp_path / "hair.obj").exists()


def test_seed_and_hair_overrides(run, write_style, small_text, tmp_path):
    style = write_style(small_text)
    run("build", style, "-o", tmp_path / "a.npz", "-q")
    run("build", style, "-o", tmp_path / "b.npz", "-q", "--seed", "8")
    run("build", style, "-o", tmp_path / "c.npz", "-q", "--hairs", "120")
    with np.load(tmp_path / "a.npz") as a, np.load(tmp_path / "b.npz") as b, np.load(tmp_path / "c.npz") as c:
        assert not np.array_equal(a["stu"], b["stu"]) and int(b["seed"]) == 8
        assert c["stu"].shape[0] == 120


@pytest.mark.parametrize("change, key", [
    (("teeth = 5", "teeth = 50"), "patch[0].comb[0].teeth"),
    (("seed = 7", "seed = [7"), ""),
    (("thickness = 0.1", "thickness = -0.1"), "patch[0].thickness"),
    (("u2 = [[0.0, -1.0, 0.2]", "u2 = [[0.0, -1.2, 0.2]"), "patch[0].u2 and v1"),
])
def test_bad_hairstyles_exit_2_with_one_clear_message(run, write_style, small_text, tmp_path, change, key):
    style = write_style(small_text.replace(*change))
    out = tmp_path / "hair.npz"
    result = run("build", style, "-o", out)
    assert result.exit_code == 2
    assert f"Error: {style}: {key}" in result.output
    assert "Traceback" not in result.output
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == [style.name]


def test_bad_command_lines_exit_2(run, write_style, small_text, tmp_path):
    style = write_style(small_text)
    assert run("build", style, "-o", tmp_path / "hair.ply").exit_code == 2
    assert run("build", style, "-o", tmp_path / "hair.npz", "--hairs", "0").exit_code == 2
    assert run("build", style, "-o", tmp_path / "hair.npz", "--seed", "-1").exit_code == 2
    assert run("build", tmp_path / "missing.toml", "-o", tmp_path / "hair.npz").exit_code == 2
    assert run("build", style).exit_code == 2


def test_unwritable_output_fails_cleanly(run, write_style, small_text, tmp_path):
    result = run("build", write_style(small_text), "-o", tmp_path / "no" / "hair.npz")
    assert result.exit_code == 1 and "does not exist" in result.output and "Traceback" not in result.output


def test_check_describes_and_warns_about_inward_normals(run, write_style, small_text):
    ok = run("check", write_style(small_text))
    assert ok.exit_code == 0 and "valid" in ok.output and "300 hairs" in ok.output
    # the sheet's normal points towards -z: a centre behind it makes them inward
    inward = small_text.replace("seed = 7", "seed = 7\ncenter = [0.5, -0.5, -5.0]")
    flipped = run("check", write_style(inward, "inward.toml"))
    assert flipped.exit_code == 0 and "flip_normal" in flipped.output


def test_internal_errors_are_reported_without_traceback(run, write_style, small_text, tmp_path, monkeypatch):
    def broken(*args, **kwargs):
        raise RuntimeError("boom")

    monkeypatch.setattr("tsvpov.cli.build.build_groom", broken)
    result = run("build", write_style(small_text), "-o", tmp_path / "hair.npz")
    assert result.exit_code == 1 and "internal error" in result.output and "--debug" in result.output
    debug = run("--debug", "build", write_style(small_text), "-o", tmp_path / "hair.npz")
    assert isinstance(debug.exception, RuntimeError)


def test_help_lists_the_choices_of_each_option(run):
    from tsvpov.render.pov.scene import STRAND_FORMS
    from tsvpov.render.options import AA_MODES
    from tsvpov.shade.shading import SHADING_MODES

    text = run("render", "--help").output + run("animate", "--help").output
    for choices in (SHADING_MODES, STRAND_FORMS, AA_MODES):
        assert "|".join(choices) in text.replace("\n", "").replace(" ", "")


@pytest.fixture
def other_files(tmp_path, small_text, run, write_style):
    """A built .npz, .hair and .obj, an image, and an animation file."""
    style = write_style(small_text)
    for ext in (".npz", ".hair", ".obj"):
        assert run("build", style, "-o", tmp_path / f"x{ext}", "-q").exit_code == 0
    (tmp_path / "x.png").write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(20))
    (tmp_path / "anim.toml").write_text(f'[[key]]\nframe = 1\nhairstyle = "{style.name}"\n')
    return tmp_path


@pytest.mark.parametrize("command, name, words", [
    ("stats", "x.hair", "is a .hair file of strands"),
    ("render", "x.npz", "is a NumPy .npz archive (strands written by `tsvpov build`); `tsvpov stats` reads it"),
    ("check", "x.obj", "is a Wavefront OBJ file"),
    ("render", "anim.toml", "is an animation file (it has [[key]] tables and no [[patch]]), not a hairstyle file; "
                            "`tsvpov animate` renders it"),
    ("build", "x.png", "is a PNG image, not a hairstyle file"),
    ("animate", "style.toml", "is a hairstyle file (it has [[patch]] tables and no [[key]]), not an animation "
                              "file; `tsvpov render`"),
])
def test_the_wrong_kind_of_file_is_named(run, other_files, command, name, words):
    out = ["-o", other_files / "out.png"] if command in ("render", "build") else []
    out = ["-o", other_files / "frames"] if command == "animate" else out
    out = ["-o", other_files / "out.npz"] if command == "build" else out
    result = run(command, other_files / name, *out)
    assert result.exit_code == 2, result.output
    assert f"{other_files / name}: {words}" in result.output and "Traceback" not in result.output


def test_render_warns_about_inward_normals(run, write_style, small_text, tmp_path, monkeypatch):
    monkeypatch.setenv("TSVPOV_POVRAY", str(tmp_path / "no-povray"))  # stop before any rendering
    inward = write_style(small_text.replace("seed = 7", "seed = 7\ncenter = [0.5, -0.5, -5.0]"))
    result = run("render", inward, "-o", tmp_path / "out.png")
    assert "set flip_normal = true" in result.output and result.exit_code == 1
    quiet = run("render", inward, "-o", tmp_path / "out.png", "-q")
    assert "flip_normal" not in quiet.output


def test_animate_warns_about_inward_normals(run, write_style, small_text, tmp_path, monkeypatch):
    monkeypatch.setenv("TSVPOV_POVRAY", str(tmp_path / "no-povray"))
    inward = write_style(small_text.replace("seed = 7", "seed = 7\ncenter = [0.5, -0.5, -5.0]"))
    anim = tmp_path / "anim.toml"
    anim.write_text(f'[[key]]\nframe = 1\nhairstyle = "{inward.name}"\n[[key]]\nframe = 3\nhairstyle = "{inward.name}"\n')
    result = run("animate", anim, "-o", tmp_path / "frames")
    assert result.output.count("set flip_normal = true") == 1 and result.exit_code == 1


def test_the_command_ends_with_its_status_its_output_flushed_and_the_exit_handlers_run(run, tmp_path):
    # `tsvpov` ends its process without Python's teardown (tsvpov.cli.run): nothing it
    # printed may be lost on the way, through a pipe, and the exit handlers still run
    import os
    import subprocess
    import sys

    # the handler prints to the pipe without flushing it: only the last flush sends that on
    command = ("import atexit; atexit.register(lambda: print('handler ran')); "
               "import sys; from tsvpov.cli import run; sys.argv = ['tsvpov'] + sys.argv[1:]; run()")
    buffered = {k: v for k, v in os.environ.items() if k != "PYTHONUNBUFFERED"}
    listed = subprocess.run([sys.executable, "-c", command, "templates"], capture_output=True, text=True, env=buffered)
    assert listed.returncode == 0 and listed.stdout == run("templates").output + "handler ran\n"
    missing = subprocess.run([sys.executable, "-m", "tsvpov", "check", str(tmp_path / "none.toml")],
                             capture_output=True, text=True)
    assert missing.returncode == 2 and "does not exist" in missing.stderr and not missing.stdout
