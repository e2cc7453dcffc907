"""Dynamics checkpoints from someone else (a frames folder that travelled, a shared disk):
each one tsvpov did not write is refused before anything renders, in one line with exit
status 2, in bounded memory and without reading or writing outside the output folder; a
checkpoint tsvpov wrote for another animation is passed over, as before."""

import io
import os
import pickle
import shutil
import textwrap
import tracemalloc
import zipfile

import numpy as np
import pytest

from conftest import SMALL
from tsvpov.anim.interpolate import CHECKPOINT_NAME, Interpolator
from tsvpov.anim.keys import load_animation

#: The frame the hostile runs ask for: the run resumes from its checkpoint.
FRAME = 3


@pytest.fixture(scope="module")
def genuine(tmp_path_factory):
    """A tiny animation with ``[dynamics]`` (12 hairs, 2 substeps) and the checkpoints
    tsvpov wrote for it, frames 2 to 4: its folder."""
    folder = tmp_path_factory.mktemp("genuine")
    (folder / "a.toml").write_text(SMALL.replace("hairs = 300", "hairs = 12"))
    (folder / "anim.toml").write_text(textwrap.dedent("""\
        seed = 5
        fps = 8
        [[key]]
        frame = 1
        hairstyle = "a.toml"
        [[key]]
        frame = 4
        hairstyle = "a.toml"
        [[pose]]
        frame = 1
        [[pose]]
        frame = 4
        rotate = [0.0, 25.0, 0.0]
        [dynamics]
        substeps = 2
        iterations = 1
        """))
    Interpolator(load_animation(folder / "anim.toml"), checkpoints=folder / "out").simulated(4)
    return folder


@pytest.fixture
def scene(genuine, tmp_path, monkeypatch):
    """A copy of ``genuine`` in ``tmp_path``, and a POV-Ray that fails every frame at once
    (a run that gets as far as rendering exits 1, quickly)."""
    for name in ("a.toml", "anim.toml"):
        shutil.copy(genuine / name, tmp_path / name)
    shutil.copytree(genuine / "out", tmp_path / "out")
    tools = tmp_path / "tools"
    tools.mkdir()
    fake = tools / "povray"
    fake.write_text("#!/bin/sh\ncase \"$1\" in --version) echo 'POV-Ray 3.7.0.10' >&2; exit 0;; esac\nexit 1\n")
    fake.chmod(0o755)
    monkeypatch.setenv("TSVPOV_POVRAY", str(fake))
    return tmp_path


def checkpoint(folder, frame=FRAME):
    return folder / "out" / CHECKPOINT_NAME.format(frame)


def animate(run, folder):
    return run("animate", folder / "anim.toml", "-o", folder / "out", "--frames", str(FRAME), "--width", "8",
               "--height", "8", "-q")


def refused(result, *words):
    """Exit status 2, one line that names the checkpoint's problem, no traceback."""
    assert result.exit_code == 2, result.output
    lines = result.output.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("Error: "), result.output
    assert "Traceback" not in result.output and "internal error" not in result.output, result.output
    for w in words:
        assert w in result.output, result.output
    return lines[0]


def members(path):
    """The arrays of a genuine checkpoint, by name, in its order."""
    with zipfile.ZipFile(path) as z:
        names = [i.filename.removesuffix(".npy") for i in z.infolist()]
    with np.load(path, allow_pickle=False) as d:
        return {n: d[n] for n in names}


def npy(array, *, pickled=False):
    f = io.BytesIO()
    np.lib.format.write_array(f, array, allow_pickle=pickled)
    return f.getvalue()


def write_zip(path, entries, *, compression=zipfile.ZIP_STORED):
    """A zip of ``entries`` (member name → bytes) at ``path``."""
    with zipfile.ZipFile(path, "w", compression) as z:
        for name, data in entries.items():
            z.writestr(name, data)


# --- the hostile checkpoints of the issue -----------------------------------------------------

@pytest.mark.parametrize("kind", ["pickle", "pickled member"])
def test_a_pickle_is_refused_and_never_unpickled(run, scene, kind):
    path = checkpoint(scene)
    marker = scene / "unpickled"
    if kind == "pickle":
        # np.load(..., allow_pickle=True) would run os.system and leave the marker
        path.write_bytes(pickle.dumps(_Exploit(str(marker))))
    else:
        arrays = members(path)
        entries = {f"{n}.npy": npy(a) for n, a in arrays.items()}
        entries["x.npy"] = npy(np.array([_Exploit(str(marker))], dtype=object), pickled=True)
        write_zip(path, entries)
    refused(animate(run, scene), str(path), "dynamics checkpoint")
    assert not marker.exists()


class _Exploit:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return os.system, (f"touch {self.marker}",)


def test_a_corrupt_deflate_stream_is_refused(run, scene):
    path = checkpoint(scene)
    entries = {f"{n}.npy": npy(a) for n, a in members(path).items()}
    write_zip(path, entries, compression=zipfile.ZIP_DEFLATED)
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as z:
        info = z.getinfo("x.npy")
    start = info.header_offset + 30 + len(info.filename) + len(info.extra)
    data[start + 4:start + 12] = b"\xff" * 8  # inside x.npy's deflate stream
    path.write_bytes(bytes(data))
    refused(animate(run, scene), str(path), "compressed")


@pytest.mark.slow
def test_a_zip_bomb_is_refused_without_inflating_it(run, scene):
    # 200 MB of zeros in 0.2 MB as the digest, the first member the old reader inflated
    path = checkpoint(scene)
    size = 200_000_000
    arrays = members(path)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as z:
        for n, a in arrays.items():
            if n != "digest":
                z.writestr(f"{n}.npy", npy(a))
        with z.open("digest.npy", "w", force_zip64=True) as m:
            header = io.BytesIO()
            np.lib.format.write_array_header_1_0(header, {"descr": "|u1", "fortran_order": False, "shape": (size,)})
            m.write(header.getvalue())
            chunk = bytes(1 << 24)
            for done in range(0, size, len(chunk)):
                m.write(chunk[:size - done])
    assert path.stat().st_size < 1_000_000
    tracemalloc.start()
    try:
        result = animate(run, scene)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    refused(result, str(path))
    assert peak < 50_000_000, peak  # the bomb's 200 MB never allocated


def test_a_fifo_is_refused_without_blocking(run, scene):
    path = checkpoint(scene)
    path.unlink()
    os.mkfifo(path)
    # A writer holds the FIFO open with bytes waiting, so that a reader that opens it
    # (the old one did) gets them and goes on instead of hanging this test.
    writer = os.open(path, os.O_RDWR | os.O_NONBLOCK)
    try:
        os.write(writer, b"PK\x03\x04" + bytes(4000))
        refused(animate(run, scene), str(path), "FIFO")
    finally:
        os.close(writer)


def test_a_checkpoint_linked_to_another_file_is_not_followed(run, scene, genuine):
    # a link to this very animation's genuine checkpoint, outside the folder: not read
    path = checkpoint(scene)
    outside = scene / "elsewhere.npz"
    shutil.copy(checkpoint(genuine), outside)
    path.unlink()
    path.symlink_to(outside)
    refused(animate(run, scene), str(path), "symbolic link")


@pytest.mark.parametrize("kind", ["link", "link to nothing", "file"])
def test_a_dynamics_folder_that_is_a_link_or_a_file_is_refused_and_nothing_written(run, scene, kind):
    folder = scene / "out" / "dynamics"
    outside = scene / "outside"
    shutil.rmtree(folder)
    if kind == "file":
        folder.write_text("not a folder")
    else:
        if kind == "link":
            outside.mkdir()
        folder.symlink_to(outside, target_is_directory=True)
    line = refused(animate(run, scene), str(folder))
    assert ("symbolic link" if kind != "file" else "not a folder") in line
    assert not outside.exists() or list(outside.iterdir()) == []
    assert sorted(p.name for p in (scene / "out").iterdir()) == ["dynamics"]  # no frame, no manifest, no lock


@pytest.mark.skipif(os.geteuid() != 0, reason="giving the folder to another user needs root")
def test_a_dynamics_folder_of_another_user_is_refused(run, scene):
    folder = scene / "out" / "dynamics"
    os.chown(folder, 65534, 65534)
    refused(animate(run, scene), str(folder), "another user")


# --- generated corruptions ---------------------------------------------------------------------

@pytest.mark.parametrize("keep", [0, 1, 100, 0.5, -22, -1])
def test_a_truncated_checkpoint_is_refused(run, scene, keep):
    path = checkpoint(scene)
    data = path.read_bytes()
    path.write_bytes(data[:int(keep * len(data)) if isinstance(keep, float) else keep])
    refused(animate(run, scene), str(path))


def _member_offsets(path):
    """Per member: where its .npy header starts and where its data starts."""
    data = path.read_bytes()
    out = {}
    with zipfile.ZipFile(path) as z:
        for info in z.infolist():
            local = info.header_offset
            start = local + 30 + int.from_bytes(data[local + 26:local + 28], "little") \
                + int.from_bytes(data[local + 28:local + 30], "little")
            out[info.filename] = start
    return out


@pytest.mark.parametrize("member, at", [("x.npy", 8), ("x.npy", 20), ("x.npy", 200), ("v.npy", 130),
                                        ("target.npy", 300), ("digest.npy", 140), ("digest.npy", 40)])
def test_a_flipped_byte_is_refused(run, scene, member, at):
    path = checkpoint(scene)
    data = bytearray(path.read_bytes())
    data[_member_offsets(path)[member] + at] ^= 0x20
    path.write_bytes(bytes(data))
    refused(animate(run, scene), str(path))


def _central(data, info):
    """Where ``info``'s record in the central directory starts."""
    at = data.find(b"PK\x01\x02")
    while data[at + 42:at + 46] != info.header_offset.to_bytes(4, "little"):  # the record's local header
        at = data.find(b"PK\x01\x02", at + 1)
    return at


def test_a_flipped_compression_method_is_refused(run, scene):
    # the method zipfile goes by is the central directory's: stored made deflated
    path = checkpoint(scene)
    data = bytearray(path.read_bytes())
    with zipfile.ZipFile(path) as z:
        info = z.getinfo("x.npy")
    data[_central(data, info) + 10] = zipfile.ZIP_DEFLATED
    path.write_bytes(bytes(data))
    refused(animate(run, scene), str(path))


@pytest.mark.parametrize("change", [
    "one more point", "one coordinate less", "flat", "float32", "int64", "big-endian", "fortran",
    "extra member", "member missing", "member twice", "digest as text",
])
def test_arrays_not_as_tsvpov_wrote_them_are_refused(run, scene, change):
    path = checkpoint(scene)
    arrays = members(path)
    x = arrays["x"]
    entries = {f"{n}.npy": npy(a) for n, a in arrays.items()}
    altered = {"one more point": lambda: np.vstack([x, x[:1]]), "one coordinate less": lambda: x[:, :2],
               "flat": lambda: x.ravel(), "float32": lambda: x.astype(np.float32),
               "int64": lambda: x.astype(np.int64), "big-endian": lambda: x.astype(">f8"),
               "fortran": lambda: np.asfortranarray(x)}
    if change in altered:
        entries["x.npy"] = npy(altered[change]())
        if change == "fortran":
            assert b"'fortran_order': True" in entries["x.npy"]
    elif change == "extra member":
        entries["notes.npy"] = npy(np.zeros(3))
    elif change == "member missing":
        del entries["v.npy"]
    elif change == "digest as text":
        entries["digest.npy"] = npy(np.array(bytes(arrays["digest"]).decode()))
    write_zip(path, entries)
    if change == "member twice":
        with pytest.warns(UserWarning, match="Duplicate name"), zipfile.ZipFile(path, "a") as z:
            z.writestr("x.npy", entries["x.npy"])
    refused(animate(run, scene), str(path), "not one tsvpov wrote")


@pytest.mark.parametrize("field", ["file size", "compressed size", "npy shape"])
def test_a_huge_declared_size_is_refused_before_it_is_read(run, scene, field):
    path = checkpoint(scene)
    if field == "npy shape":
        # the digest is right, x claims 10¹² points: refused before any allocation
        arrays = members(path)
        entries = {f"{n}.npy": npy(a) for n, a in arrays.items()}
        header = io.BytesIO()
        np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False,
                                                      "shape": (10**12, 3)})
        entries["x.npy"] = header.getvalue() + arrays["x"].tobytes()
        write_zip(path, entries)
    else:
        data = bytearray(path.read_bytes())
        with zipfile.ZipFile(path) as z:
            info = z.getinfo("x.npy")
        # the central directory's record of x.npy, whose sizes zipfile goes by
        at = _central(data, info) + (24 if field == "file size" else 20)
        data[at:at + 4] = (2**32 - 2).to_bytes(4, "little")
        path.write_bytes(bytes(data))
    refused(animate(run, scene), str(path))


def test_a_checkpoint_far_too_large_is_not_read(run, scene):
    path = checkpoint(scene)
    with open(path, "ab") as f:
        f.truncate(1 << 30)  # sparse: a gigabyte on the disk's books, nothing on it
    refused(animate(run, scene), str(path), "bytes")


# --- what tsvpov wrote for another animation is passed over, as before -------------------------

@pytest.mark.parametrize("other", ["another animation", "with free hairs"])
def test_a_checkpoint_of_another_animation_is_passed_over(scene, monkeypatch, other):
    from tsvpov.anim.dynamics import Simulation

    path = checkpoint(scene)
    if other == "with free hairs":
        # of another animation, with the arrays free hairs add and other shapes
        arrays = members(path)
        arrays["digest"] = np.frombuffer(b"0" * 64, np.uint8)
        write_zip(path, {f"{n}.npy": npy(a) for n, a in {
            **arrays, "x": np.zeros((20, 3)), "hair_x": np.zeros((3, 5, 2)), "hair_v": np.zeros((3, 5, 2)),
            "hair_target": np.zeros((3, 5, 2))}.items()})
    else:
        (scene / "anim.toml").write_text((scene / "anim.toml").read_text() + "# changed\n")
    steps = []
    real = Simulation.step
    monkeypatch.setattr(Simulation, "step", lambda self, *a, **k: (steps.append(1), real(self, *a, **k)))
    Interpolator(load_animation(scene / "anim.toml"), checkpoints=scene / "out").simulated(FRAME)
    assert len(steps) == (FRAME - 1 if other == "another animation" else 1)  # from the start, or from frame 2


# --- the fuzz test -------------------------------------------------------------------------------

@pytest.mark.slow
def test_fuzzed_checkpoints_resume_as_the_genuine_one_or_are_refused(genuine, tmp_path):
    """400 generated damages (seeded) to a genuine checkpoint: bits flipped, bytes
    overwritten, inserted or cut off. Each is either harmless (a byte zipfile ignores: the
    simulation resumes from it exactly as from the genuine one) or refused as a checkpoint
    tsvpov did not write; never another exception, never a different simulation."""
    from hypothesis import HealthCheck, given, seed, settings
    from hypothesis import strategies as st

    from tsvpov.anim.interpolate import UntrustedCheckpoint

    anim = load_animation(genuine / "anim.toml")
    original = checkpoint(genuine).read_bytes()
    expected = Interpolator(anim, checkpoints=genuine / "out").simulated(FRAME + 1)
    (tmp_path / "out" / "dynamics").mkdir(parents=True)
    path = checkpoint(tmp_path)
    refusals = []

    damages = st.one_of(
        st.tuples(st.just("flip"), st.integers(0, len(original) - 1), st.integers(0, 7)),
        st.tuples(st.just("overwrite"), st.integers(0, len(original) - 1), st.binary(min_size=1, max_size=16)),
        st.tuples(st.just("insert"), st.integers(0, len(original)), st.binary(min_size=1, max_size=16)),
        st.tuples(st.just("cut"), st.integers(0, len(original) - 1), st.integers(1, 64)))

    @seed(2028)
    @settings(max_examples=400, deadline=None, database=None, derandomize=True,
              suppress_health_check=list(HealthCheck))
    @given(st.lists(damages, min_size=1, max_size=3))
    def fuzz(changes):
        data = bytearray(original)
        for kind, at, what in changes:
            at = min(at, len(data) - 1) if kind != "insert" else min(at, len(data))
            if kind == "flip" and data:
                data[at] ^= 1 << what
            elif kind == "overwrite":
                data[at:at + len(what)] = what
            elif kind == "insert":
                data[at:at] = what
            else:
                del data[at:at + what]
        path.write_bytes(bytes(data))
        try:
            got = Interpolator(anim, checkpoints=tmp_path / "out").simulated(FRAME + 1)
        except UntrustedCheckpoint as e:
            assert str(e).startswith(f"{path}: the dynamics checkpoint is not one tsvpov wrote"), e
            refusals.append(1)
            return
        finally:
            checkpoint(tmp_path, FRAME + 1).unlink(missing_ok=True)  # a resumed run wrote it
        for a, b in zip(got, expected):
            for c in a:
                np.testing.assert_array_equal(a[c], b[c])

    fuzz()
    assert len(refusals) > 300  # most damages are found, not only harmless ones generated
