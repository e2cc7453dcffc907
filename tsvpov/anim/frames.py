"""Many frames of an animation, rendered in parallel, resumable, nothing lost.

* Each frame renders in a temporary folder of its own; the image travels back to the
  client as bytes (no shared file system needed) and is renamed into place whole.
* ``DIR/manifest.json`` records, per frame, a hash of everything that determines it (the
  animation and hairstyle files, the render options, the template, the head mesh, the
  versions of tsvpov and POV-Ray), and the size and SHA-256 of the frame file written. A
  re-run renders only frames that are missing, whose inputs changed, or whose file is not
  the one written (truncated, replaced, emptied). An interrupted run leaves finished
  frames and no partial one.
* One run at a time renders into a folder: it holds a lock on ``DIR/.lock`` (opened
  without following a link, removed when the run ends), and a second run refuses with a
  message. A folder holds the frames of one animation: another animation's run into it
  is refused unless ``--overwrite``, which replaces them.
* A manifest is checked before it is believed (frame numbers, hashes, sizes, the frame
  rate); one that is not what ``animate`` writes is bad input. Frame files are read
  without following links, and only as far as the manifest says they reach.
* Interrupted (Ctrl-C, SIGTERM), a run stops its workers, which stop POV-Ray and remove
  their temporaries, and exits; killed (``kill -9``), its workers die with it, and the
  next run removes what they left.
* Rendering goes through a ``concurrent.futures`` executor: a local process pool, or
  Dask distributed (``client.get_executor()``), so that the same loop drives both
  (:mod:`tsvpov.render.workers`, which the tiles of a still share).
* A failing frame is reported with POV-Ray's message; the others still render.
* Workers send POV-Ray's progress (parsing, tracing) back through a queue (a
  ``multiprocessing`` queue each local pool worker is handed as it starts, a
  ``distributed.Queue`` for Dask), so that the client reports it per frame while it waits.
"""

import concurrent.futures as cf
import contextlib
import errno
import fcntl
import hashlib
import json
import os
import re
import stat
import warnings
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any, TypedDict, cast

import numpy as np

from tsvpov import __version__
from tsvpov.anim.interpolate import Frame, Interpolator
from tsvpov.anim.keys import Animation
from tsvpov.anim.video import FRAME_LIMIT
from tsvpov.geometry.head import Mesh, head_mesh
from tsvpov.render.image import require_images
from tsvpov.render.options import RenderOptions
from tsvpov.render.pov.povray import find_povray
from tsvpov.render.pov.template import Template
from tsvpov.render import workers
from tsvpov.render.still import render_frame
from tsvpov.util import interrupts
from tsvpov.util.errors import shown, TsvpovError
from tsvpov.util.extras import require
from tsvpov.util.files import (atomic_output, describe_os_error, OutputError, read_regular, sweep_temporaries,
                               temporary_folder, UnreadableInput)


MANIFEST = "manifest.json"
LOCK = ".lock"
FRAME_NAME = "frame_{:04d}.png"
FRAME_PATTERN = re.compile(r"frame_(\d{4,})\.png")
#: A manifest larger than this was not written by tsvpov (100,000 frames take about 20 MB).
MAX_MANIFEST = 64 * 2**20
#: The largest frame file tsvpov reads, as ``encode`` does.
MAX_FRAME = FRAME_LIMIT
#: The frame rates a manifest may hold, as ``--fps`` takes them.
FPS_RANGE = (0.1, 1000.0)
_HEX64 = re.compile(r"[0-9a-f]{64}")
_FRAME_KEY = re.compile(r"[1-9][0-9]{0,6}")


class FramesError(TsvpovError):
    """A frames folder that is not what ``animate`` leaves there (another animation's, a
    damaged or foreign frame): bad input, exit status 2."""

    exit_code = 2


class ManifestError(FramesError):
    """A frames folder's manifest that ``animate`` did not write."""


class FrameRangeError(ValueError):
    pass


def parse_frames(text: str, first: int, last: int) -> list[int]:
    """Frame numbers from ``"1-48"`` or ``"1,5,10-20"`` : sorted list of int.

    Raises :class:`FrameRangeError` with what is wrong.
    """
    frames: set[int] = set()
    for part in text.split(","):
        part = part.strip()
        m = re.fullmatch(r"(\d+)(?:-(\d+))?", part)
        if not m:
            raise FrameRangeError(f"{part!r} is not a frame number or a range like 10-20")
        a = int(m.group(1))
        b = int(m.group(2)) if m.group(2) else a
        if a < 1 or b < 1:
            raise FrameRangeError(f"{part!r}: frames count from 1")
        if b < a:
            raise FrameRangeError(f"{part!r} runs backwards; write {b}-{a}")
        if a < first or b > last:
            raise FrameRangeError(f"{part!r} is outside the animation's frames {first}-{last}")
        frames.update(range(a, b + 1))
    if not frames:
        raise FrameRangeError("no frames given")
    return sorted(frames)


@dataclass(frozen=True)
class FrameJob:
    """What a worker needs to render one frame: picklable, no file paths to read."""

    frame: Frame
    options: RenderOptions
    head: Mesh | None  # posed
    template: Template  # its text, and the user's file for messages
    channel: Any = None  # Dask's queue for POV-Ray's progress (no types); None: the local worker's own, if any


def render_job(job: FrameJob) -> bytes:
    """Render one frame on whichever process runs this; returns the PNG's bytes."""
    channel, number = job.channel if job.channel is not None else workers.channel(), job.frame.number
    progress = (lambda message: channel.put((number, message))) if channel is not None else None
    with workers.working():
        return render_frame(job.frame, job.options, template=job.template, head=job.head, progress=progress)


def frame_hash(animation: Animation, number: int, options: RenderOptions, template_text: str, head_digest: str,
               povray_version: Iterable[int]) -> str:
    """A hash of everything that determines one frame's image."""
    fields = dict(tsvpov=__version__, povray=list(povray_version), animation=animation.digest(), frame=number,
                  options={k: v for k, v in asdict(options).items() if k not in options.RUN_ONLY},
                  template=hashlib.sha256(template_text.encode()).hexdigest(), head=head_digest)
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()


@dataclass
class Outcome:
    rendered: list[int]
    skipped: list[int]
    failed: dict[int, str]  # frame → message


def animate(animation: Animation, directory: str | os.PathLike[str], *, template: Template,
            frames: Sequence[int] | None = None, options: RenderOptions = RenderOptions(), jobs: int = 1,
            scheduler: str | None = None, overwrite: bool = False, progress: Callable[[int, int], object] | None = None,
            report: Callable[[int, str], object] | None = None) -> Outcome:
    """Render frames of ``animation`` into ``directory``.

    Parameters
    ----------
    template : Template
    frames : list of int or None
        Which frames (default: all).
    jobs : int
        Frames rendered at once; POV-Ray's threads are split so that the total matches the
        cores.
    scheduler : None, "local" or "tcp://HOST:PORT"
        None: a local process pool. "local": a Dask ``LocalCluster`` of ``jobs`` workers.
        An address: the Dask scheduler of a running cluster.
    progress : callable(done, total) or None
        Called as frames finish; frames already up to date count as done from the start.
    report : callable(frame, message) or None
        Called with POV-Ray's progress on each frame as it renders.

    Returns
    -------
    Outcome
    """

    require_images()
    povray = find_povray()
    frames = frames or list(range(animation.first, animation.last + 1))
    interpolator = Interpolator(animation, checkpoints=directory)
    interpolator.check(frames)  # every frame's poses, before anything is written or rendered
    directory = Path(directory)
    try:
        directory.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(describe_os_error(e, directory)) from None
    with _locked(directory):
        return _animate(animation, directory, interpolator, povray, template=template, frames=frames,
                        options=options, jobs=jobs, scheduler=scheduler, overwrite=overwrite, progress=progress,
                        report=report)


def animation_id(animation: Animation) -> str:
    """What names an animation in its frames folder's manifest: its file's absolute path."""
    return str(Path(animation.source).resolve())


def _claim(directory, animation, overwrite):
    """The manifest's frame records to resume from, after making the folder this
    animation's. Another animation's frames are refused, or with ``overwrite`` removed
    with its manifest (a manifest that is not one too); frames of this animation that it
    no longer has are removed with their records. Returns frame number (str) → record."""
    me = animation_id(animation)
    try:
        document = read_manifest(directory)
    except (ManifestError, UnreadableInput):
        if not overwrite:
            raise
        document = {"animation": None}
    owner = document.get("animation", me)
    if owner != me and not overwrite:
        raise FramesError(f"{shown(directory, 200)}: holds the frames of another animation ({shown(owner, 200)}); "
                          "render into another folder, or pass --overwrite to replace them.")
    anew = owner != me
    records = {} if anew else document.get("frames", {})
    stale = [(n, p) for n, p in existing_frames(directory)
             if anew or (str(n) in records and not animation.first <= n <= animation.last)]
    for number, path in stale:
        with contextlib.suppress(FileNotFoundError):
            path.unlink()
        records.pop(str(number), None)
    if anew:
        with contextlib.suppress(FileNotFoundError):
            (directory / MANIFEST).unlink()
    return records


@contextlib.contextmanager
def _locked(directory):
    """Hold ``DIR/.lock`` for the run; refuse when another run holds it. The lock file is
    opened without following a link and must be a plain file of its own (no hard link to
    another); it is removed when the run ends."""
    path = directory / LOCK
    while True:
        try:
            fd = os.open(path, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_NONBLOCK | os.O_CLOEXEC, 0o644)
        except OSError as e:
            if e.errno == errno.ELOOP:
                raise UnreadableInput(f"{shown(path, 200)}: is a symbolic link, not a lock tsvpov made; remove it "
                                      "and run again.") from None
            raise OutputError(describe_os_error(e, path)) from None
        st = os.fstat(fd)
        if not stat.S_ISREG(st.st_mode) or st.st_nlink != 1:
            os.close(fd)
            raise UnreadableInput(f"{shown(path, 200)}: is not a plain file of its own (a FIFO, a device or a hard "
                                  "link to another file), not a lock tsvpov made; remove it and run again.")
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            owner = os.pread(fd, 100, 0).decode("ascii", "replace").strip() or "another process"
            os.close(fd)
            raise TsvpovError(f"{shown(directory, 200)}: another `tsvpov animate` ({shown(owner)}) is rendering into "
                              "this folder; wait for it to finish, or render into another folder.") from None
        try:
            same = os.stat(path, follow_symlinks=False).st_ino == st.st_ino
        except FileNotFoundError:
            same = False
        if same:
            break
        os.close(fd)  # the run before removed it as we opened it: take the new one
    try:
        os.ftruncate(fd, 0)
        os.pwrite(fd, f"process {os.getpid()}\n".encode(), 0)
        yield
    finally:
        with contextlib.suppress(OSError):
            os.unlink(path)  # while still held: a run that opened it before sees it gone, and retries
        os.close(fd)


def _animate(animation, directory, interpolator, povray, *, template, frames, options, jobs, scheduler, overwrite,
             progress, report):
    for stale in directory.glob(".frame_*"):  # left by a run that was killed mid-write
        stale.unlink()
    sweep_temporaries()  # those of this folder's last run, if it was killed
    base = animation.keys[0].hairstyle
    mesh = head_mesh(base.render.head, source=base.source)
    head_digest = hashlib.sha256(np.ascontiguousarray(mesh.vertices).tobytes()).hexdigest() if mesh else "none"
    manifest = _claim(directory, animation, overwrite)
    hashes = {f: frame_hash(animation, f, options, template.text, head_digest, povray.version) for f in frames}
    todo = [f for f in frames if overwrite or manifest.get(str(f), {}).get("inputs") != hashes[f]
            or not _intact(directory / FRAME_NAME.format(f), manifest[str(f)])]
    outcome = Outcome([], [f for f in frames if f not in todo], {})
    if progress:
        progress(len(outcome.skipped), len(frames))
    if not todo:
        return outcome
    cores = os.cpu_count() or 1
    threads = options.threads or (max(1, cores // jobs) if scheduler is None or scheduler == "local" else 0)
    run_options = replace(options, threads=threads)

    executor = workers.Executor(jobs, scheduler, report=report is not None)
    with warnings.catch_warnings(), executor as pool:
        channel, drain = executor.channel() if report else (None, lambda: [])

        def job(number):
            frame = interpolator.frame(number)
            return FrameJob(frame, run_options, mesh.posed(frame.pose) if mesh else None, template, channel)

        # Dask warns of task arguments over a few MB. A frame's particles are that large, and
        # each is used once: scattering them first would move the same bytes.
        warnings.filterwarnings("ignore", message="(Sending large graph|Large object of size)",
                                category=UserWarning)
        pending = {}
        waiting = list(todo)
        done = len(outcome.skipped)
        try:
            while waiting or pending:
                while waiting and len(pending) < 2 * jobs:  # bounded: frames are megabytes each
                    number = waiting.pop(0)
                    frame_job = job(number)
                    with interrupts.deferred():  # a worker may start here: it begins with them held
                        pending[pool.submit(render_job, frame_job)] = number
                finished, _ = cf.wait(list(pending), timeout=workers.REPORT_EVERY if report else None,
                                      return_when=cf.FIRST_COMPLETED)
                for number, message in drain():
                    report(number, message)
                for future in finished:
                    number = pending.pop(future)
                    try:
                        data = future.result()
                    except TsvpovError as e:
                        outcome.failed[number] = str(e)
                    except SystemExit as e:  # a worker stopped by a signal of its own
                        outcome.failed[number] = f"its worker was stopped (exit status {e.code})"
                    except Exception as e:  # a worker that died, a lost connection
                        outcome.failed[number] = f"{type(e).__name__}: {e}"
                    else:
                        with atomic_output(directory / FRAME_NAME.format(number)) as f:
                            f.write(data)
                        interrupts.point("frame-renamed")
                        manifest[str(number)] = {"inputs": hashes[number], "size": len(data),
                                                 "sha256": hashlib.sha256(data).hexdigest()}
                        _write_manifest(directory, manifest, animation)
                        interrupts.point("frame-recorded")
                        outcome.rendered.append(number)
                    done += 1
                    if progress:
                        progress(done, len(frames))
        except BaseException:
            executor.stopping()
            for future in pending:
                future.cancel()
            raise
    return outcome


class FrameRecord(TypedDict):
    """A frame's record in a manifest: the hash of its inputs, and its file's size and SHA-256."""

    inputs: str
    size: int
    sha256: str


class Manifest(TypedDict, total=False):
    """A frames folder's manifest, as :func:`read_manifest` checks it."""

    frames: dict[str, FrameRecord]  # by frame number
    fps: float
    animation: str


def read_manifest(directory: str | os.PathLike[str]) -> Manifest:
    """The manifest of a frames folder, checked : dict with ``frames`` (frame number as str →
    record: ``inputs`` hash, file ``size`` and ``sha256``) and, where it says them, ``fps``
    and ``animation``; empty where there is none.

    Raises :class:`ManifestError` for one that ``animate`` did not write (not JSON, keys
    that are not frame numbers, hashes that are not hashes, sizes or rates out of range),
    and :class:`UnreadableInput` for a link, a FIFO or a device.
    """
    path = Path(directory) / MANIFEST
    if not os.path.lexists(path):
        return {}
    data = read_regular(path, limit=MAX_MANIFEST, what="manifest")

    def bad(problem):
        return ManifestError(f"{shown(path, 200)}: {problem}; it is not a manifest `tsvpov animate` writes. Remove it "
                             "(the frames will be rendered again) or render into another folder.")

    try:
        document = json.loads(data)
    except (ValueError, RecursionError):
        raise bad("is not valid JSON") from None
    if not isinstance(document, dict) or not isinstance(document.get("frames", {}), dict):
        raise bad("has no table of frames")
    frames: dict[str, FrameRecord] = {}
    for key, record in document.get("frames", {}).items():
        if not _FRAME_KEY.fullmatch(key):
            raise bad(f"names a frame {shown(key, 40)!r}, not a frame number")
        if (not isinstance(record, dict) or set(record) != {"inputs", "size", "sha256"}
                or not all(isinstance(record[k], str) and _HEX64.fullmatch(record[k]) for k in ("inputs", "sha256"))
                or type(record["size"]) is not int or not 0 < record["size"] <= MAX_FRAME):
            raise bad(f"frame {key}'s record is not two SHA-256 hashes and a size up to {MAX_FRAME:,} bytes")
        frames[key] = cast(FrameRecord, record)  # as checked above
    out: Manifest = {"frames": frames}
    fps = document.get("fps")
    if fps is not None:
        if type(fps) not in (int, float) or not FPS_RANGE[0] <= fps <= FPS_RANGE[1]:
            raise bad(f"its frame rate {shown(fps, 40)} is not a number from {FPS_RANGE[0]:g} to {FPS_RANGE[1]:g}")
        out["fps"] = float(fps)
    owner = document.get("animation")
    if owner is not None:
        if not isinstance(owner, str) or len(owner) > 4096:
            raise bad("its animation is not a file name")
        out["animation"] = owner
    return out


def _intact(path, record):
    """Whether the frame file is the one written: the size and SHA-256 the manifest holds
    (read without following a link, no further than that size)."""
    try:
        data = read_regular(path, limit=record["size"], what="frame")
    except UnreadableInput:
        return False
    return len(data) == record["size"] and hashlib.sha256(data).hexdigest() == record["sha256"]


def check_frames(directory: str | os.PathLike[str], frames: Iterable[tuple[int, Path]]) -> None:
    """Refuse to assemble frames that are not the ones ``animate`` wrote, that its manifest
    does not list, or that do not read as images where no manifest says what they should
    be."""
    directory = Path(directory)
    manifest = read_manifest(directory)
    records = manifest.get("frames", {})
    bad, foreign = [], []
    for number, path in frames:
        record = records.get(str(number))
        if record is not None:
            ok = _intact(path, record)
        elif manifest:
            foreign.append(path.name)
            continue
        else:
            ok = _decodes(path)
        if not ok:
            bad.append(path.name)
    if foreign:
        raise FramesError(f"{shown(directory, 200)}: {len(foreign)} frame(s) are not in its manifest, so not of the "
                          f"animation rendered there: {_names(foreign)}. Remove them, or render the animation "
                          "again with `tsvpov animate --overwrite`.")
    if bad:
        raise FramesError(f"{shown(directory, 200)}: {len(bad)} frame(s) are damaged (truncated, emptied, links or not "
                          f"the image that was rendered): {_names(bad)}. Run `tsvpov animate` into this folder again "
                          "to render them anew.")


def _names(names):
    return ", ".join(shown(n, 60) for n in names[:10]) + (" …" if len(names) > 10 else "")


def _decodes(path):
    """Whether a frame without a record reads as an image: a plain file (no link followed)
    that OpenImageIO decodes, from a private copy."""
    oiio = require("OpenImageIO")
    try:
        data = read_regular(path, limit=MAX_FRAME, what="frame")
    except UnreadableInput:
        return False
    with temporary_folder("check") as folder:
        copy = folder / "frame.png"
        copy.write_bytes(data)
        buf = oiio.ImageBuf(str(copy))
        return not buf.has_error and buf.get_pixels(oiio.UINT8) is not None and not buf.has_error


def _write_manifest(directory, manifest, animation):
    with atomic_output(directory / MANIFEST, "w") as f:
        json.dump({"tsvpov": __version__, "animation": animation_id(animation), "fps": animation.fps,
                   "frames": dict(sorted(manifest.items(), key=lambda kv: int(kv[0])))}, f, indent=1)
        f.write("\n")


def frames_fps(directory: str | os.PathLike[str]) -> float | None:
    """The frame rate of the animation whose frames are in ``directory``, from its
    manifest : float, or None where there is no manifest saying it."""
    return read_manifest(directory).get("fps")


def existing_frames(directory: str | os.PathLike[str]) -> list[tuple[int, Path]]:
    """Frame files in ``directory``, by number : sorted list of (number, Path)."""
    found = []
    for p in sorted(Path(directory).iterdir()):
        m = FRAME_PATTERN.fullmatch(p.name)
        if m:
            found.append((int(m.group(1)), p))
    return sorted(found)
