import os
import re
import shutil
import textwrap
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from tsvpov.cli import main
from tsvpov.geometry.coons import CoonsPatch
from tsvpov.style.hairstyle import load
from tsvpov.model.shell import Grid, Shell

#: The bundled scenes.
SCENES = Path(__file__).parent.parent / "scenes"


@pytest.fixture
def run():
    """Invoke the command line: ``run("build", path, "-o", out)`` → click's Result."""

    def invoke(*args):
        return CliRunner().invoke(main, [str(a) for a in args])

    return invoke


@pytest.fixture
def scene():
    """A bundled scene by name, with its hair count overridden: ``scene("plate2", 800)``."""

    def load_scene(name, hairs=None):
        return load(SCENES / f"{name}.toml").with_overrides(hairs=hairs)

    return load_scene


@pytest.fixture
def scenes():
    """The folder of the bundled scenes."""
    return SCENES


@pytest.fixture
def free_swing(tmp_path):
    """``make(free_hairs=12)``: the path of scenes/swing.toml in ``tmp_path``, beside a copy
    of the bob with ``free_hairs`` free hairs in every patch."""

    def make(free_hairs=12):
        text = re.sub(r"(?m)^hug = 0.04", f"hug = 0.04\nfree_hairs = {free_hairs}", (SCENES / "bob.toml").read_text())
        (tmp_path / "bob.toml").write_text(text)
        (tmp_path / "swing.toml").write_text((SCENES / "swing.toml").read_text())
        return tmp_path / "swing.toml"

    return make


#: A small hairstyle: one gently curved patch, one comb pass. Tests format it with
#: str.format-style keys or append to it.
SMALL = textwrap.dedent("""\
    seed = 7
    resolution = [10, 8, 5]

    [shadow]
    th = 0.05
    noise = 0.05

    [strands]
    samples_per_segment = 3

    [[patch]]
    name = "sheet"
    hairs = 300
    thickness = 0.1
    u1 = [[0.0, 0.0, 0.0], [0.5, 0.1, 0.0], [1.0, 0.0, 0.0]]
    u2 = [[0.0, -1.0, 0.2], [0.5, -0.9, 0.3], [1.0, -1.0, 0.2]]
    v1 = [[0.0, 0.0, 0.0], [0.0, -0.5, 0.15], [0.0, -1.0, 0.2]]
    v2 = [[1.0, 0.0, 0.0], [1.0, -0.5, 0.15], [1.0, -1.0, 0.2]]

    [[patch.comb]]
    teeth = 5
    z0 = 0.08
    z1 = 0.16
    depth = 0.6
    path = [[0.0, 0.0], [0.03, 0.5], [0.0, 1.0]]
    variation = 0.005
    """)


@pytest.fixture
def small_text():
    return SMALL


@pytest.fixture(scope="module")
def small_groom():
    """SMALL, built: 300 strands."""
    from tsvpov.model.build import build
    from tsvpov.style.hairstyle import loads

    return build(loads(SMALL))


@pytest.fixture
def write_style(tmp_path):
    """Write hairstyle text to a file and return its path."""

    def write(text, name="style.toml"):
        path = tmp_path / name
        path.write_text(text)
        return path

    return write


@pytest.fixture
def flat_shell():
    """The unit square in the xy plane, normal +z, 0.1 thick."""
    patch = CoonsPatch.from_points(
        u1=[[0, 0, 0], [1, 0, 0]], u2=[[0, 1, 0], [1, 1, 0]],
        v1=[[0, 0, 0], [0, 1, 0]], v2=[[1, 0, 0], [1, 1, 0]],
    )
    return Shell(patch, 0.1)


@pytest.fixture
def curved_patch():
    """A doubly curved patch with boundary curves of different control counts."""
    return CoonsPatch.from_points(
        u1=[[0, 0, 0], [0.3, 0.05, 0.1], [0.7, 0.05, 0.1], [1, 0, 0]],
        u2=[[0, 1, 0.2], [0.5, 1.1, 0.5], [1, 1, 0.2]],
        v1=[[0, 0, 0], [-0.1, 0.4, 0.15], [-0.05, 0.7, 0.2], [0, 1, 0.2]],
        v2=[[1, 0, 0], [1.1, 0.5, 0.2], [1, 1, 0.2]],
    )


@pytest.fixture
def grid():
    return Grid(20, 20, 10)


def rng(seed=0):
    return np.random.default_rng(seed)


# --- image comparison --------------------------------------------------------------------
# Thresholds in one place, from Blender's render tests: a pixel fails when it differs by
# more than FAIL_THRESHOLD in any channel; an image fails when more than FAIL_FRACTION of
# its pixels fail.
FAIL_THRESHOLD = 0.016
FAIL_FRACTION = 0.01
REFERENCES = Path(__file__).parent / "references"
OUTPUT = Path(__file__).parent / "output"


@pytest.fixture
def compare_image():
    """Compare an image with ``tests/references/NAME.png`` (or ``NAME.png`` in the folder
    ``references``).

    ``TSVPOV_UPDATE_REFS=1`` writes the reference instead. On failure the actual image and
    a diff (absolute difference, brightened 4×) are written to ``tests/output/``.
    """
    import OpenImageIO as oiio

    def compare(actual, name, references=REFERENCES):
        ref = references / f"{name}.png"
        if os.environ.get("TSVPOV_UPDATE_REFS") == "1":
            references.mkdir(exist_ok=True)
            shutil.copyfile(actual, ref)
            return
        assert ref.exists(), f"no reference {ref}; run the tests with TSVPOV_UPDATE_REFS=1 to make it"
        a, b = oiio.ImageBuf(str(actual)), oiio.ImageBuf(str(ref))
        assert (a.spec().width, a.spec().height) == (b.spec().width, b.spec().height), "image size differs"
        result = oiio.ImageBufAlgo.compare(a, b, FAIL_THRESHOLD, FAIL_THRESHOLD)
        fraction = result.nfail / (a.spec().width * a.spec().height)
        if fraction > FAIL_FRACTION:
            OUTPUT.mkdir(exist_ok=True)
            shutil.copyfile(actual, OUTPUT / f"{name}-actual.png")
            diff = oiio.ImageBufAlgo.absdiff(a, b)
            diff = oiio.ImageBufAlgo.mul(diff, 4.0)
            diff.write(str(OUTPUT / f"{name}-diff.png"), "uint8")
            pytest.fail(f"{name}: {fraction:.2%} of pixels differ by more than {FAIL_THRESHOLD} "
                        f"(allowed {FAIL_FRACTION:.0%}; max error {result.maxerror:.3f}); see "
                        f"{OUTPUT}/{name}-actual.png and -diff.png")

    return compare


@pytest.fixture
def animation_files(tmp_path):
    """Two hairstyles of the same patch, combed differently, and a 4-frame morph."""
    return write_animation_files(tmp_path)


def write_animation_files(tmp_path, small_text=SMALL):
    """The files of :func:`animation_files` in ``tmp_path`` : the animation's path."""
    (tmp_path / "a.toml").write_text(small_text.replace("hairs = 300", "hairs = 60"))
    b = small_text.replace("hairs = 300", "hairs = 60").replace("path = [[0.0, 0.0], [0.03, 0.5], [0.0, 1.0]]",
                                                                "path = [[0.0, 0.0], [-0.04, 0.6], [0.02, 1.0]]")
    b = b.replace("u2 = [[0.0, -1.0, 0.2], [0.5, -0.9, 0.3], [1.0, -1.0, 0.2]]",
                  "u2 = [[0.1, -1.0, 0.4], [0.6, -0.9, 0.5], [1.1, -1.0, 0.4]]")
    b = b.replace("v1 = [[0.0, 0.0, 0.0], [0.0, -0.5, 0.15], [0.0, -1.0, 0.2]]",
                  "v1 = [[0.0, 0.0, 0.0], [0.0, -0.5, 0.15], [0.1, -1.0, 0.4]]")
    b = b.replace("v2 = [[1.0, 0.0, 0.0], [1.0, -0.5, 0.15], [1.0, -1.0, 0.2]]",
                  "v2 = [[1.0, 0.0, 0.0], [1.0, -0.5, 0.15], [1.1, -1.0, 0.4]]")
    (tmp_path / "b.toml").write_text(b)
    anim = tmp_path / "anim.toml"
    anim.write_text(textwrap.dedent("""\
        seed = 5
        fps = 8

        [[key]]
        frame = 1
        hairstyle = "a.toml"

        [[key]]
        frame = 4
        hairstyle = "b.toml"
        easing = "smooth"
        """))
    return anim
