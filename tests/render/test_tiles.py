"""A still in tiles: the strips, the hair each holds, and the same picture as untiled."""

import threading
from pathlib import Path

import numpy as np
import pytest

from tsvpov.render.pov.scene import View, camera_vectors
from tsvpov.render.pov.template import Template, resolve_template
from tsvpov.render.tiles import (MIN_TILE_WIDTH, MIN_TILE_SEGMENTS, TILE_MARGIN, Tile, in_tiles, segment_columns,
                                 tile_count, tile_layout, tile_reach, untileable)
from tsvpov.shade.shading import StrandColors
from tsvpov.shade.skin import SkinShadow
from tsvpov.style.hairstyle import Camera

SCENES = Path(__file__).resolve().parents[2] / "scenes"
CAMERA = Camera((0.0, 0.0, 10.0), (0.0, 0.0, 0.0), 40.0)


def test_a_point_projects_to_the_column_povray_draws_it_in():
    view = View(200, 100)
    frame = camera_vectors(CAMERA, view)
    half_width = 10.0 * np.tan(np.radians(20.0))  # the image's half width at the look-at point
    points = np.array([[[0.0, 0.0, 0.0], [half_width, 0.0, 0.0]], [[-half_width / 2, 1.0, 0.0], [0.0, 0.0, 12.0]]])
    lo, hi = segment_columns(points, np.zeros(2), frame, view)
    assert lo[0, 0] == pytest.approx(100 - TILE_MARGIN) and hi[0, 0] == pytest.approx(200 + TILE_MARGIN)
    assert lo[1, 0] == -np.inf and hi[1, 0] == np.inf  # an end behind the camera: every tile keeps it
    # the radius widens a segment by its width in pixels at its depth
    lo, hi = segment_columns(points[:1], np.full(2, 0.1), frame, view)
    assert hi[0, 0] - 200 - TILE_MARGIN == pytest.approx(0.1 / half_width * 100, rel=1e-5)


def test_strips_cover_the_image_and_share_out_the_segments():
    rng = np.random.default_rng(3)
    mid = np.concatenate([rng.normal(100, 40, 3000), rng.uniform(0, 400, 1000)])  # crowded on the left
    lo, hi = (mid - 1)[:, None], (mid + 1)[:, None]
    tiles = tile_layout(lo, hi, 400, 4)
    assert [t.number for t in tiles] == [1, 2, 3, 4]
    assert tiles[0].x0 == 0 and tiles[-1].x1 == 400 and all(a.x1 == b.x0 for a, b in zip(tiles, tiles[1:]))
    assert all(t.x1 - t.x0 >= MIN_TILE_WIDTH for t in tiles)
    shares = [np.mean((mid >= t.x0) & (mid < t.x1)) for t in tiles]
    assert np.allclose(shares, 0.25, atol=0.02)
    assert len(tile_layout(lo, hi, 40, 4)) == 2  # no strip narrower than MIN_TILE_WIDTH
    assert tile_layout(lo, hi, 400, 1) == [Tile(1, 0, 400)]


def test_a_tile_keeps_every_segment_that_reaches_it_and_no_other():
    lo = np.array([[0.0, 50.0, 99.0, 200.0]])
    hi = lo + 10.0
    assert tile_reach(lo, hi, Tile(1, 100, 150)).tolist() == [[False, False, True, False]]  # from 99 to 109


def test_auto_gives_every_job_a_tile_none_of_too_few_segments_or_too_many():
    assert tile_count(0, 2 * MIN_TILE_SEGMENTS - 1, 2) == 1
    assert tile_count(0, 2 * MIN_TILE_SEGMENTS, 2) == 2
    assert tile_count(0, 3 * MIN_TILE_SEGMENTS, 8) == 3  # many cores, a small groom
    assert tile_count(0, 1_180_000, 2) == 2  # the bob
    assert tile_count(0, 7_600_000, 2) == 8  # the long hair at 100,000 strands
    assert tile_count(0, 7_600_000, 3) == 9
    assert tile_count(0, 10**12, 2) == 256
    assert tile_count(3, 10, 2) == 3


def test_a_still_is_traced_whole_where_povray_may_need_hair_a_tile_does_not_see():
    baked, lit = StrandColors(np.zeros((1, 2, 3)), True), StrandColors(np.zeros((1, 2, 3)), False)
    skin = SkinShadow(np.zeros(3), 0.1, np.ones((3, 3, 3, 3), dtype=np.float32))
    shadowed = StrandColors(np.zeros((1, 2, 3)), True, on_skin=skin)
    default, studio = resolve_template("default"), resolve_template("studio")
    head = object()
    assert untileable(shadowed, default, head, "segments") == ""
    assert untileable(baked, default, None, "pieces") == ""  # no head: the hair's shadow falls on nothing
    assert "povray" in untileable(lit, default, None, "segments")
    assert "smooth" in untileable(shadowed, default, head, "smooth")
    assert "studio" in untileable(shadowed, studio, head, "segments")
    assert "shadows the head" in untileable(baked, default, head, "segments")
    plain = Template("mine.pov", "mine.pov", default.text.replace("texture { TSV_HairShadow }", ""))
    assert "shadows the head" in untileable(shadowed, plain, head, "segments")


def test_a_failing_tile_stops_the_others_and_its_error_is_raised():
    stopped, running = [], threading.Event()

    def one(tile, cancel):
        if tile.number == 1:
            running.wait(timeout=60)  # fails once the other is under way
            raise RuntimeError("tile 1 failed")
        running.set()
        stopped.append(cancel.wait(timeout=60))  # released by the failure, not by time
        raise RuntimeError("cancelled")

    with pytest.raises(RuntimeError, match="tile 1 failed"):
        in_tiles([Tile(1, 0, 10), Tile(2, 10, 20)], 2, one, 4, 20)
    assert stopped == [True]


def test_strips_are_put_side_by_side():
    image = in_tiles([Tile(1, 0, 3), Tile(2, 3, 5)], 1, lambda tile, cancel: np.full((2, tile.x1 - tile.x0, 1),
                     float(tile.number)), 2, 5)
    assert image[..., 0].tolist() == [[1, 1, 1, 2, 2], [1, 1, 1, 2, 2]]


@pytest.mark.povray
def test_a_tiled_still_is_the_untiled_one(tmp_path, run):
    import OpenImageIO as oiio

    images = {}
    for tiles in ("1", "4"):
        out = tmp_path / f"tiles-{tiles}.png"
        result = run("render", SCENES / "long.toml", "-o", out, "--hairs", "2200", "--width", "96", "--height", "96",
                     "--tiles", tiles, "--jobs", "2")
        assert result.exit_code == 0, result.output
        images[tiles] = oiio.ImageBuf(str(out))
        if tiles == "4":
            assert "4 tiles, 2 at a time" in result.output
    # the same sweeps and textures, traced with the same camera: the same pixels
    compared = oiio.ImageBufAlgo.compare(images["1"], images["4"], 0.0, 0.0)
    assert compared.nfail == 0, (compared.nfail, compared.maxerror)


def test_tiles_on_the_command_line(run, tmp_path):
    result = run("render", SCENES / "long.toml", "-o", tmp_path / "x.png", "--tiles", "many")
    assert result.exit_code == 2 and "neither 'auto' nor a number of tiles" in result.output
    result = run("render", SCENES / "long.toml", "-o", tmp_path / "x.png", "--tiles", "0")
    assert result.exit_code == 2


@pytest.mark.povray
def test_a_killed_tiled_render_traces_only_the_missing_tiles_when_run_again(tmp_path):
    import os
    import subprocess
    import sys

    def render(out, **env):
        return subprocess.run([sys.executable, "-m", "tsvpov", "render", str(SCENES / "long.toml"), "-o", str(out),
                               "--hairs", "2200", "--width", "96", "--height", "96", "--tiles", "4", "--jobs", "1"],
                              env={**os.environ, **env}, capture_output=True, text=True)

    out = tmp_path / "still.png"
    killed = render(out, TSVPOV_CRASH_AT="tile-recorded:2")  # killed once two tiles are kept
    assert killed.returncode == -9, killed.stderr
    assert not out.exists()
    kept = tmp_path / ".still.png.tiles"
    assert sorted(p.name for p in kept.iterdir()) == ["manifest.json", "tile_0001.npy", "tile_0002.npy"]
    again = render(out)
    assert again.returncode == 0, again.stderr
    assert "4 tiles, 1 at a time; 2 traced already" in again.stderr
    traced = sorted({line.split(":")[0].split()[-1] for line in again.stderr.splitlines() if "POV-Ray: 96x96" in line})
    assert traced == ["3/4", "4/4"]
    assert not kept.exists()  # the image is whole: its tiles are gone
    whole = render(tmp_path / "fresh.png")
    assert whole.returncode == 0 and out.read_bytes() == (tmp_path / "fresh.png").read_bytes()


def test_kept_tiles_of_another_run_or_not_as_recorded_are_traced_again(tmp_path):
    from tsvpov.render.tiles import TileStore

    out = tmp_path / "x.png"
    store = TileStore(out, "a" * 64)
    tile = Tile(1, 0, 4)
    pixels = np.arange(2 * 4 * 3, dtype=np.float64).reshape(2, 4, 3)
    store.record(tile, pixels)
    assert np.array_equal(TileStore(out, "a" * 64).finished(tile, (2, 4)), pixels)
    assert TileStore(out, "b" * 64).finished(tile, (2, 4)) is None  # another run's
    assert TileStore(out, "a" * 64).finished(tile, (3, 4)) is None  # another size
    (tmp_path / ".x.png.tiles" / "tile_0001.npy").write_bytes(b"not the file recorded")
    assert TileStore(out, "a" * 64).finished(tile, (2, 4)) is None
    store.remove()
    assert not (tmp_path / ".x.png.tiles").exists()
    (tmp_path / ".x.png.tiles").symlink_to(tmp_path)
    with pytest.raises(Exception, match="is not a folder"):
        TileStore(out, "a" * 64)


@pytest.mark.povray
def test_tiles_traced_on_dask_are_the_tiles_traced_here(tmp_path, run):
    images = {}
    for where in ("here", "dask"):
        out = tmp_path / f"{where}.png"
        args = ["render", SCENES / "long.toml", "-o", out, "--hairs", "2200", "--width", "96", "--height", "96",
                "--tiles", "4", "--jobs", "2"] + (["--scheduler", "local"] if where == "dask" else [])
        result = run(*args)
        assert result.exit_code == 0, result.output
        images[where] = out.read_bytes()
        if where == "dask":  # each worker's POV-Ray heard, per tile
            assert all(f"tile {n}/4: POV-Ray: 96x96" in result.output for n in range(1, 5))
    assert images["here"] == images["dask"]
    assert not (tmp_path / ".dask.png.tiles").exists()


@pytest.mark.povray
def test_why_a_still_is_traced_whole_is_said_where_tiles_were_asked_for(tmp_path, run):
    # Plate 1's hair shadows the head in POV-Ray: no tiles, whatever --tiles says
    args = ["render", SCENES / "plate1.toml", "-o", tmp_path / "x.png", "--hairs", "1400", "--width", "64",
            "--height", "64", "--jobs", "2"]
    asked = run(*args, "--tiles", "2")
    assert asked.exit_code == 0 and "traced whole, not in tiles: the hair shadows the head" in asked.output
    chosen = run(*args)  # auto would give each job a tile of its 106,400 segments
    assert chosen.exit_code == 0 and "tiles" not in chosen.output
