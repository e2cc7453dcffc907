import numpy as np
import pytest
from click.testing import CliRunner

from tsvpov.cli import main


@pytest.fixture
def run():
    def invoke(*args):
        return CliRunner().invoke(main, [str(a) for a in args])

    return invoke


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

    monkeypatch.setattr("tsvpov.build.build", broken)
    result = run("build", write_style(small_text), "-o", tmp_path / "hair.npz")
    assert result.exit_code == 1 and "internal error" in result.output and "--debug" in result.output
    debug = run("--debug", "build", write_style(small_text), "-o", tmp_path / "hair.npz")
    assert isinstance(debug.exception, RuntimeError)
