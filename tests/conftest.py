import textwrap

import numpy as np
import pytest

from tsvpov.coons import CoonsPatch
from tsvpov.shell import Grid, Shell

#: A small hairstyle: one gently curved patch, one comb pass. Tests format it with
#: str.format-style keys or append to it.
SMALL = textwrap.dedent("""\
    seed = 7
    resolution = [10, 8, 5]

    [shadow]
    th = 0.3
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
    from tsvpov.build import build
    from tsvpov.hairstyle import loads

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
