"""``tsvpov look``: the design sheet, and the parts of a patch inside the head, marked in red
and named by ``look`` and ``check`` (tsvpov.style.sinking)."""

import re

import numpy as np
import pytest

from conftest import SCENES
from tsvpov.render.image import read_linear

BOB = (SCENES / "bob.toml").read_text()


def sunk_bob():
    """The bob with heavy_front1 no longer hugging the head and two points of its side
    curve v1 drawn a fifth of the way in towards the head's centre."""
    text = BOB.replace("hug = 0.04\nthickness = 0.07\nu1 = [[0.3000, 0.6953", "hug = 0.0\nthickness = 0.07\nu1 = "
                       "[[0.3000, 0.6953", 1)
    v1 = re.search(r'name = "heavy_front1".*?\nv1 = (\[.*?\]\])\n', text, re.S).group(1)
    points = np.array(eval(v1))  # noqa: S307  (our own file's numbers)
    points[3:5] *= 0.8
    moved = "[" + ", ".join(f"[{x:.4f}, {y:.4f}, {z:.4f}]" for x, y, z in points) + "]"
    return text.replace(v1, moved, 1)


def red_pixels(path):
    rgb = read_linear(path)[..., :3]  # a PNG's own (sRGB) values
    return int(np.sum((rgb[..., 0] > 0.8) & (rgb[..., 1] < 0.15) & (rgb[..., 2] < 0.15)))


def test_look_draws_the_four_views_of_a_bundled_haircut(run, tmp_path):
    out = tmp_path / "sheet.png"
    result = run("look", SCENES / "bob.toml", "-o", out, "--size", "256")
    assert result.exit_code == 0, result.output
    assert "10 patch(es)" in result.output and "inside the head" not in result.output
    image = read_linear(out)[..., :3]
    assert image.shape == (512, 512, 3)
    assert red_pixels(out) == 0
    # each view shows the head and coloured patches on the light background
    for r in range(2):
        for c in range(2):
            view = image[r * 256:(r + 1) * 256, c * 256:(c + 1) * 256]
            drawn = np.abs(view - view[2, -3]).max(axis=-1) > 0.05  # not the background
            coloured = np.ptp(view, axis=-1) > 0.25  # the patches, not the grey head
            assert 0.2 < drawn.mean() < 0.9 and coloured.mean() > 0.01, (r, c, drawn.mean(), coloured.mean())


def test_a_patch_sunk_into_the_head_is_marked_in_red_and_named(run, write_style, tmp_path):
    style = write_style(sunk_bob())
    out = tmp_path / "sheet.png"
    result = run("look", style, "-o", out, "--size", "256")
    assert result.exit_code == 0, result.output
    assert "inside the head, in red: heavy_front1" in result.output
    assert "heavy_front1: its curve v1, the side s = 0, runs inside the head" in result.output
    assert "heavy_front1: its shell's inner surface lies inside the head" in result.output
    assert red_pixels(out) > 50
    checked = run("check", style)
    assert checked.exit_code == 0 and "inside the head: heavy_front1: its curve v1" in checked.output, checked.output
    assert "heavy_front2" not in "".join(l for l in checked.output.splitlines() if "inside the head: " in l)


@pytest.mark.parametrize("args, code, words", [
    (["-o", "{tmp}/missing/sheet.png"], 1, "does not exist"),  # as render says it
    (["-o", "{tmp}/sheet.txt"], 2, "is not one of"),
    (["-o", "{tmp}/sheet.png", "--size", "8"], 2, "8 is not in the range"),
])
def test_look_refuses_bad_output_before_any_work(run, tmp_path, args, code, words):
    result = run("look", SCENES / "plate1.toml", *[a.format(tmp=tmp_path) for a in args])
    assert result.exit_code == code and words in result.output, result.output
    assert not list(tmp_path.rglob("*.png"))
