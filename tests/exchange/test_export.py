import errno
import shutil
import subprocess
from dataclasses import replace

import numpy as np
import pytest

from tsvpov.exchange import formats as export
from tsvpov.style import guides
from tsvpov.model.build import build
from tsvpov.util.errors import TsvpovError
from tsvpov.util.files import OutputError
from tsvpov.style.hairstyle import loads


@pytest.fixture
def groom(small_groom):
    return small_groom


def test_npz_holds_the_documented_arrays(groom, tmp_path):
    path = tmp_path / "hair.npz"
    export.write(groom, path)
    with np.load(path) as d:
        n, M, K = 300, 8, 7 * 3 + 1
        assert d["stu_initial"].shape == d["stu"].shape == (n, M, 3)
        assert d["stu"].dtype == np.float64
        assert d["patch"].shape == (n,) and d["patch"].dtype.kind == "i"
        assert d["points"].shape == (n, K, 3)
        assert d["shadow"].shape == (n, K) and d["shadow"].min() > 0 and d["shadow"].max() <= 1
        np.testing.assert_array_equal(d["resolution"], [10, 8, 5])
        assert d["patch_names"].tolist() == ["sheet"] and int(d["seed"]) == 7
        np.testing.assert_array_equal(d["points"], groom.points)
        assert d["thickness"].shape == (n,) and np.all(d["thickness"] == 1.0)  # no hairline in this groom


def test_npz_carries_each_strands_thickness_and_an_older_file_reads_as_whole(groom, tmp_path):
    from tsvpov.exchange.npz import npz_arrays, read_npz
    from tsvpov.util.arrays import write_arrays

    fine = replace(groom, thickness=np.linspace(0.5, 1.0, groom.n_strands))
    export.write(fine, tmp_path / "fine.npz")
    back = read_npz(tmp_path / "fine.npz")
    np.testing.assert_array_equal(back.thickness, fine.thickness)
    np.testing.assert_array_equal(back.radii(), fine.thickness[:, None] * fine.radius)
    older = {k: v for k, v in npz_arrays(fine).items() if k != "thickness"}  # before hairlines were fine
    write_arrays(tmp_path / "older.npz", older)
    assert np.all(read_npz(tmp_path / "older.npz").thickness == 1.0)


@pytest.mark.parametrize("ext", export.FORMATS)
def test_same_seed_same_bytes(ext, tmp_path, small_text):
    paths = []
    for i, seed in enumerate((7, 7, 8)):
        g = build(loads(small_text).with_overrides(seed=seed))
        paths.append(tmp_path / f"{i}{ext}")
        export.write(g, paths[-1])
    a, b, c = (p.read_bytes() for p in paths)
    assert a == b
    assert a != c


def test_hair_file_round_trip(groom, tmp_path):
    # some strands finer, as at a hairline: their own thickness in the file
    groom = replace(groom, thickness=np.linspace(0.5, 1.0, groom.n_strands))
    path = tmp_path / "hair.hair"
    export.write(groom, path)
    data = path.read_bytes()
    n, K, _ = groom.points.shape
    assert data[:4] == b"HAIR" and len(data) == 128 + n * K * 4 * (3 + 1 + 3)  # points, thickness, colour
    back = guides.read_hair(path)
    n, K, _ = groom.points.shape
    np.testing.assert_array_equal(back.segments, K - 1)
    strands = back.strands()
    assert len(strands) == n
    np.testing.assert_array_equal(np.stack(strands), groom.points.astype(np.float32))
    np.testing.assert_array_equal(back.thickness.reshape(n, K),
                                  (2 * groom.thickness[:, None] * groom.radius).astype(np.float32))
    np.testing.assert_allclose(back.color.reshape(n, K, 3), groom.color[:, None] * groom.shadow[..., None], rtol=1e-6)
    assert back.transparency is None and back.info.startswith("tsvpov")


def test_hair_reader_handles_a_segments_array(tmp_path):
    # Files from other tools carry per-strand segment counts; read them as such.
    header = guides.HAIR_HEADER.pack(b"HAIR", 2, 5, guides.HAIR_SEGMENTS | guides.HAIR_POINTS,
                                      0, 1.0, 0.0, 1.0, 1.0, 1.0, b"other tool")
    pts = np.arange(15, dtype="<f4")
    (tmp_path / "x.hair").write_bytes(header + np.array([1, 2], "<u2").tobytes() + pts.tobytes())
    back = guides.read_hair(tmp_path / "x.hair")
    assert [len(s) for s in back.strands()] == [2, 3]
    (tmp_path / "y.hair").write_bytes(header + np.array([1, 2], "<u2").tobytes())
    with pytest.raises(TsvpovError, match="truncated"):
        guides.read_hair(tmp_path / "y.hair")


@pytest.mark.slow
def test_obj_has_one_line_per_segment_in_a_group_per_patch(scene, tmp_path):
    groom = build(scene("plate1", 400))
    path = tmp_path / "hair.obj"
    export.write(groom, path)
    lines = path.read_text().splitlines()
    n, K, _ = groom.points.shape
    v = np.array([x.split()[1:] for x in lines if x.startswith("v ")], float)
    np.testing.assert_allclose(v, groom.points.reshape(-1, 3), atol=1e-6)
    groups, group = {}, None
    for x in lines:
        if x.startswith("g "):
            group = x[2:]
            groups[group] = []
        elif x.startswith("l "):
            groups[group].append(np.array(x.split()[1:], int) - 1)  # OBJ counts from 1
    assert list(groups) == list(groom.patch_names) == ["fringe", "right", "back", "left"]
    for p, name in enumerate(groom.patch_names):
        strands = np.flatnonzero(groom.patch == p)
        # two points an element (Blender 3.4 keeps only the first segment of a longer
        # one): the segments of each strand in turn, root to tip, sharing their samples
        segments = np.stack(groups[name])
        assert segments.shape == (strands.size * (K - 1), 2)
        start = (strands[:, None] * K + np.arange(K - 1)).ravel()
        np.testing.assert_array_equal(segments, np.column_stack([start, start + 1]))
    export.write(groom, tmp_path / "again.obj")
    assert (tmp_path / "again.obj").read_bytes() == path.read_bytes()


BLENDER_COUNT = """
import bpy, sys
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.obj_import(filepath=sys.argv[-1])
meshes = [o.data for o in bpy.context.scene.objects if o.type == "MESH"]
print("tsvpov-count", sum(len(m.vertices) for m in meshes), sum(len(m.edges) for m in meshes))
"""


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("blender") is None, reason="Blender is not installed (apt-get install blender)")
def test_blender_imports_every_segment_of_every_strand(small_groom, tmp_path):
    # Blender's own OBJ importer (Debian's 3.4 kept 1 edge a strand of the one-`l` form)
    path = tmp_path / "hair.obj"
    export.write(small_groom, path)
    (tmp_path / "count.py").write_text(BLENDER_COUNT)
    done = subprocess.run(["blender", "-b", "--factory-startup", "--python", tmp_path / "count.py", "--", path],
                          capture_output=True, text=True, timeout=600)
    counts = [line.split()[1:] for line in done.stdout.splitlines() if line.startswith("tsvpov-count ")]
    n, K, _ = small_groom.points.shape
    assert counts == [[str(n * K), str(n * (K - 1))]], done.stdout + done.stderr


def test_a_failed_write_leaves_nothing(groom, tmp_path, monkeypatch):
    path = tmp_path / "hair.npz"

    def explode(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(np.lib.format, "write_array", explode)
    with pytest.raises(OutputError, match=f"cannot write {path}: the disk is full"):
        export.write(groom, path)
    assert list(tmp_path.iterdir()) == []


def test_an_existing_file_survives_a_failed_write(groom, tmp_path, monkeypatch):
    path = tmp_path / "hair.obj"
    path.write_text("old")
    monkeypatch.setattr(np, "savetxt", lambda *a, **k: (_ for _ in ()).throw(OSError("disk full")))
    with pytest.raises(OutputError, match="cannot write"):
        export.write(groom, path)
    assert path.read_text() == "old" and len(list(tmp_path.iterdir())) == 1


def test_unknown_format_and_missing_folder(groom, tmp_path):
    with pytest.raises(TsvpovError, match="unknown output format"):
        export.write(groom, tmp_path / "hair.ply")
    with pytest.raises(TsvpovError, match="does not exist"):
        export.write(groom, tmp_path / "no" / "hair.npz")
