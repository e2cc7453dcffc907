"""Frames folders from someone else (a shared disk, a Dask worker's, a colleague's):
tampered manifests, frames and locks that are links, FIFOs or devices, a folder that
holds another animation. Each is one line and exit 2, read no further than it should, and
writes nothing; and the clusters tsvpov starts take no stranger as a client."""

import hashlib
import json
import os
import random
import shutil
import socket
import ssl

import pytest
from click.testing import CliRunner

from conftest import write_animation_files
from tsvpov.cli import main
from tsvpov.render.workers import check_scheduler

ANIMATE = ("--width", "16", "--height", "16", "--preview", "--template", "hair-only")


@pytest.fixture(scope="module")
def rendered_once(tmp_path_factory):
    folder = tmp_path_factory.mktemp("animation")
    anim = write_animation_files(folder)
    result = CliRunner().invoke(main, ["animate", str(anim), "-o", str(folder / "frames"), *ANIMATE, "-q"])
    assert result.exit_code == 0, result.output
    return anim, folder / "frames"


@pytest.fixture
def rendered(rendered_once, tmp_path):
    """A copy of a frames folder as `animate` leaves it (4 frames), and the command that
    made it."""
    anim, frames = rendered_once
    out = tmp_path / "frames"
    shutil.copytree(frames, out)
    return out, ("animate", anim, "-o", out, *ANIMATE, "-q")


def _one_line_exit_2(result):
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output and "internal error" not in result.output
    assert len(result.output.strip().splitlines()) == 1, result.output


def _record(data):
    return {"inputs": "0" * 64, "size": len(data), "sha256": hashlib.sha256(data).hexdigest()}


TAMPERED = {
    "not a frame number": lambda m: m["frames"].update(abc=m["frames"]["1"]),
    "a path": lambda m: m["frames"].update({"../../etc/passwd": m["frames"]["1"]}),
    "a huge frame number": lambda m: m["frames"].update({"9" * 400: m["frames"]["1"]}),
    "a hash of nothing": lambda m: m["frames"]["1"].update(sha256=""),
    "a size of 1e30": lambda m: m["frames"]["1"].update(size=10**30),
    "a negative size": lambda m: m["frames"]["1"].update(size=-1),
    "a size that is text": lambda m: m["frames"]["1"].update(size="100"),
    "an extra field": lambda m: m["frames"]["1"].update(path="/etc/shadow"),
    "fps 1e-300": lambda m: m.update(fps=1e-300),
    "fps NaN": lambda m: m.update(fps=float("nan")),
    "fps true": lambda m: m.update(fps=True),
    "frames a list": lambda m: m.update(frames=[1, 2]),
    "an animation that is a number": lambda m: m.update(animation=7),
}


@pytest.mark.povray
@pytest.mark.parametrize("how", list(TAMPERED))
def test_a_tampered_manifest_is_bad_input_to_animate_and_encode(run, rendered, tmp_path, how):
    out, args = rendered
    manifest = json.loads((out / "manifest.json").read_text())
    TAMPERED[how](manifest)
    (out / "manifest.json").write_text(json.dumps(manifest))
    before = sorted(p.name for p in out.iterdir())
    _one_line_exit_2(run(*args))
    _one_line_exit_2(run("encode", out, "-o", tmp_path / "video.gif"))
    assert sorted(p.name for p in out.iterdir()) == before and not (tmp_path / "video.gif").exists()


@pytest.mark.parametrize("content", ["", "{", "[]", '{"frames": 5}', "[" * 100_000 + "]" * 100_000,
                                     '{"frames": {"1": {"inputs": "%s", "size": 1e999, "sha256": "%s"}}}'
                                     % ("0" * 64, "0" * 64)])
def test_a_manifest_that_is_not_one_is_bad_input(run, tmp_path, content):
    (tmp_path / "manifest.json").write_text(content)
    _one_line_exit_2(run("encode", tmp_path, "-o", tmp_path / "video.gif"))


@pytest.mark.parametrize("special", ["fifo", "/dev/zero", "/etc/shadow", "huge"])
def test_a_manifest_or_frame_that_is_not_a_plain_file_is_not_read(run, tmp_path, special):
    """A FIFO would hang, /dev/zero never end, /etc/shadow is someone else's, a sparse
    file of 100 GB would fill memory: none is read."""
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(oiio.ImageSpec(8, 8, 3, "uint8"))
    buf.write(str(tmp_path / "frame_0001.png"))
    data = (tmp_path / "frame_0001.png").read_bytes()
    for name in ("manifest.json", "frame_0002.png"):
        folder = tmp_path / name.split(".")[0]
        folder.mkdir()
        (folder / "frame_0001.png").write_bytes(data)
        records = {"1": _record(data)}
        if name == "frame_0002.png":
            records["2"] = _record(data)
            (folder / "manifest.json").write_text(json.dumps({"fps": 8, "frames": records}))
        target = folder / name
        if special == "fifo":
            os.mkfifo(target)
        elif special == "huge":
            with open(target, "wb") as f:
                f.truncate(100 * 2**30)
        else:
            target.symlink_to(special)
        result = run("encode", folder, "-o", tmp_path / "video.gif")
        _one_line_exit_2(result)
        assert not (tmp_path / "video.gif").exists()


def test_seeded_damage_to_a_manifest_is_refused_or_harmless(run, tmp_path):
    """Random edits of a genuine manifest: each is refused in one line (exit 2) or, where
    it still reads as a manifest, makes the frames it names damaged; nothing else."""
    import OpenImageIO as oiio

    buf = oiio.ImageBuf(oiio.ImageSpec(8, 8, 3, "uint8"))
    buf.write(str(tmp_path / "frame_0001.png"))
    data = (tmp_path / "frame_0001.png").read_bytes()
    text = json.dumps({"tsvpov": "0.1.0", "animation": "/x/anim.toml", "fps": 8, "frames": {"1": _record(data)}})
    rng = random.Random(20)
    for _ in range(60):
        chars = list(text)
        for _ in range(rng.randint(1, 4)):
            chars[rng.randrange(len(chars))] = rng.choice('0123456789"{}[],:-.eE abc\\\x00\x1b')
        (tmp_path / "manifest.json").write_text("".join(chars))
        result = run("encode", tmp_path, "-o", tmp_path / "video.gif")
        assert result.exit_code in (0, 2), result.output
        assert "Traceback" not in result.output and "internal error" not in result.output
        if result.exit_code == 2:
            assert len(result.output.strip().splitlines()) == 1, result.output
            assert not (tmp_path / "video.gif").exists()
        else:
            (tmp_path / "video.gif").unlink()


@pytest.mark.povray
def test_frames_that_are_links_are_rendered_anew_not_read(run, rendered, tmp_path):
    out, args = rendered
    secret = tmp_path / "secret.png"
    secret.write_bytes((out / "frame_0002.png").read_bytes())  # the very bytes the manifest holds
    (out / "frame_0002.png").unlink()
    (out / "frame_0002.png").symlink_to(secret)
    (out / "frame_0003.png").unlink()
    (out / "frame_0003.png").symlink_to("/dev/zero")
    refused = run("encode", out, "-o", tmp_path / "video.gif")
    _one_line_exit_2(refused)
    again = run(*args[:-1])
    assert again.exit_code == 0 and "2 frame(s) rendered" in again.output
    assert not (out / "frame_0002.png").is_symlink() and not (out / "frame_0003.png").is_symlink()
    assert secret.exists()  # the link's target is left as it was


@pytest.mark.povray
def test_another_animation_into_a_used_folder_is_refused_unless_overwrite(run, rendered, rendered_once, tmp_path):
    out, args = rendered
    anim = rendered_once[0]
    other = anim.with_name("other.toml")
    other.write_text(anim.read_text().replace("frame = 4", "frame = 2"))
    refused = run("animate", other, "-o", out, *ANIMATE, "-q")
    _one_line_exit_2(refused)
    assert "another animation" in refused.output and "--overwrite" in refused.output
    replaced = run("animate", other, "-o", out, *ANIMATE, "--overwrite", "-q")
    assert replaced.exit_code == 0
    assert sorted(p.name for p in out.glob("frame_*")) == ["frame_0001.png", "frame_0002.png"]
    assert sorted(json.loads((out / "manifest.json").read_text())["frames"]) == ["1", "2"]
    assert run("encode", out, "-o", tmp_path / "video.gif").exit_code == 0
    assert not (out / ".lock").exists()


@pytest.mark.povray
def test_frames_the_animation_no_longer_has_are_dropped(run, animation_files, tmp_path):
    out = tmp_path / "frames"
    args = ("animate", animation_files, "-o", out, *ANIMATE, "-q")
    assert run(*args).exit_code == 0
    animation_files.write_text(animation_files.read_text().replace("frame = 4", "frame = 3"))
    assert run(*args).exit_code == 0
    assert sorted(p.name for p in out.glob("frame_*")) == ["frame_0001.png", "frame_0002.png", "frame_0003.png"]
    assert sorted(json.loads((out / "manifest.json").read_text())["frames"]) == ["1", "2", "3"]


@pytest.mark.parametrize("kind", ["symlink", "hardlink", "fifo"])
def test_a_lock_that_is_a_link_or_fifo_is_refused_and_its_target_untouched(run, animation_files, tmp_path, kind):
    out = tmp_path / "frames"
    out.mkdir()
    target = tmp_path / "precious.txt"
    target.write_text("keep me\n")
    if kind == "symlink":
        (out / ".lock").symlink_to(target)
    elif kind == "hardlink":
        os.link(target, out / ".lock")
    else:
        os.mkfifo(out / ".lock")
    result = run("animate", animation_files, "-o", out, *ANIMATE, "-q")
    _one_line_exit_2(result)
    assert target.read_text() == "keep me\n"
    assert not list(out.glob("frame_*")) and not (out / "manifest.json").exists()


@pytest.mark.parametrize("address", ["foo", "", "tls://…", "inproc://x", "tcp://host", "tcp://host:0",
                                     "tcp://host:65536", "tcp://a b:8786", "http://host:8786"])
def test_a_malformed_scheduler_is_bad_input(run, animation_files, tmp_path, address):
    result = run("animate", animation_files, "-o", tmp_path / "f", "--scheduler", address)
    assert result.exit_code == 2 and "--scheduler" in result.output and "internal error" not in result.output
    assert not (tmp_path / "f").exists()
    assert check_scheduler("tls://render-01.example:8786") == "tls://render-01.example:8786"


@pytest.mark.slow
def test_the_local_cluster_takes_no_client_without_its_certificate():
    """`--scheduler local` listens on TLS and asks every client for the certificate made for
    this run: a local user who reaches the port gets a refused handshake, not a worker."""
    pytest.importorskip("distributed")
    from tsvpov.render.workers import Executor

    executor = Executor(1, "local")
    with executor:
        address = executor.cluster.scheduler_address
        assert address.startswith("tls://127.0.0.1:")
        host, port = address[len("tls://"):].rsplit(":", 1)
        # plain TCP, as a client without security would speak: no Dask comm comes back
        with socket.create_connection((host, int(port))) as raw:
            raw.sendall(b"\x00" * 64)
            raw.settimeout(60)
            try:
                assert raw.recv(1024)[:1] in (b"\x15", b"")  # a TLS alert, or closed
            except ConnectionResetError:
                pass
        # TLS without the run's client certificate: refused
        context = ssl.SSLContext(ssl.PROTOCOL_TLS_CLIENT)
        context.check_hostname = False
        context.verify_mode = ssl.CERT_NONE
        with socket.create_connection((host, int(port))) as raw:
            raw.settimeout(60)
            with pytest.raises((ssl.SSLError, ConnectionError)):
                with context.wrap_socket(raw) as tls:
                    tls.sendall(b"\x00" * 64)
                    if not tls.recv(1024):
                        raise ConnectionError("closed")
        # and the run's own client, which holds it, works
        assert executor.client.submit(sum, [1, 2]).result() == 3


@pytest.mark.povray
def test_overwrite_renders_again_and_keeps_the_animations_other_frames(run, rendered):
    out, args = rendered
    kept = (out / "frame_0004.png").read_bytes()
    (out / "frame_0001.png").write_bytes(b"not the frame")
    again = run(*args[:-1], "--frames", "1-2", "--overwrite")
    assert again.exit_code == 0 and "2 frame(s) rendered" in again.output
    assert (out / "frame_0004.png").read_bytes() == kept
    assert sorted(json.loads((out / "manifest.json").read_text())["frames"]) == ["1", "2", "3", "4"]


@pytest.mark.povray
def test_overwrite_replaces_a_manifest_that_is_not_one(run, rendered):
    out, args = rendered
    (out / "manifest.json").write_text('{"frames": {"abc": 1}}')
    assert run(*args).exit_code == 2
    replaced = run(*args[:-1], "--overwrite")
    assert replaced.exit_code == 0 and "4 frame(s) rendered" in replaced.output
    assert sorted(json.loads((out / "manifest.json").read_text())["frames"]) == ["1", "2", "3", "4"]


@pytest.mark.slow
def test_two_local_clusters_run_side_by_side():
    """Two runs with `--scheduler local` at once (two `make test`s, two users): no port is
    fixed, so neither warns that 8787 is taken (warnings are errors here)."""
    pytest.importorskip("distributed")
    from tsvpov.render.workers import Executor

    first, second = Executor(1, "local"), Executor(1, "local")
    with first, second:
        ports = {first.cluster.scheduler.http_server.port, second.cluster.scheduler.http_server.port}
        assert len(ports) == 2 and 8787 not in ports
