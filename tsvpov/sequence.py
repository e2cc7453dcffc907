"""Sequences: many frames of an animation, rendered in parallel, resumable, nothing lost.

* Each frame renders in a temporary folder of its own; the image travels back to the
  client as bytes (no shared file system needed) and is renamed into place whole.
* ``DIR/manifest.json`` records, per frame, a hash of everything that determines it (the
  animation and hairstyle files, the render options, the template, the head mesh, the
  versions of tsvpov and POV-Ray), and the size and SHA-256 of the frame file written. A
  re-run renders only frames that are missing, whose inputs changed, or whose file is not
  the one written (truncated, replaced, emptied). An interrupted run leaves finished
  frames and no partial one.
* One run at a time renders into a folder: it holds a lock on ``DIR/.lock``, and a
  second run refuses with a message. Pool workers die with the run that started them.
* Rendering goes through a ``concurrent.futures`` executor: a local process pool, or
  Dask distributed (``client.get_executor()``), so that the same loop drives both.
* A failing frame is reported with POV-Ray's message; the others still render.
* Workers send POV-Ray's progress (parsing, tracing) back through a queue (a
  ``multiprocessing`` manager's for the local pool, a ``distributed.Queue`` for Dask), so
  that the client reports it per frame while it waits.
"""

import concurrent.futures as cf
import contextlib
import ctypes
import fcntl
import hashlib
import json
import multiprocessing
import os
import queue
import re
import signal
import warnings
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from . import __version__
from .errors import TsvpovError
from .extras import require
from .files import OutputError, atomic_output, describe_os_error
from .head import head_mesh
from .image import require_images
from .pipeline import render_frame as render_one
from .render import RenderOptions

MANIFEST = "manifest.json"
LOCK = ".lock"
PR_SET_PDEATHSIG = 1  # linux/prctl.h
FRAME_NAME = "frame_{:04d}.png"
FRAME_PATTERN = re.compile(r"frame_(\d{4,})\.png")


class FrameRangeError(ValueError):
    pass


def parse_frames(text, first, last):
    """Frame numbers from ``"1-48"`` or ``"1,5,10-20"`` : sorted list of int.

    Raises :class:`FrameRangeError` with what is wrong.
    """
    frames = set()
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

    frame: object  # animation.Frame
    options: RenderOptions
    head: object  # Mesh or None, posed
    template: object  # Template: its text, and the user's file for messages
    channel: object = None  # a queue for POV-Ray's progress, or None


def render_frame(job):
    """Render one frame on whichever process runs this; returns the PNG's bytes."""
    channel, number = job.channel, job.frame.number
    progress = (lambda message: channel.put((number, message))) if channel is not None else None
    return render_one(job.frame, job.options, template=job.template, head=job.head, progress=progress)


def frame_hash(animation, number, options, template_text, head_digest, povray_version):
    """A hash of everything that determines one frame's image."""
    fields = dict(tsvpov=__version__, povray=list(povray_version), animation=animation.digest(), frame=number,
                  options={k: v for k, v in asdict(options).items() if k not in options.RUN_ONLY},
                  template=hashlib.sha256(template_text.encode()).hexdigest(), head=head_digest)
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()


@dataclass
class Outcome:
    rendered: list
    skipped: list
    failed: dict  # frame → message


def animate(animation, directory, *, template, frames=None, options=RenderOptions(), jobs=1, scheduler=None,
            overwrite=False, progress=None, report=None):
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
    from .animation import Interpolator
    from .pov.povray import find_povray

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


@contextlib.contextmanager
def _locked(directory):
    """Hold ``DIR/.lock`` for the run; refuse when another run holds it."""
    path = directory / LOCK
    try:
        f = open(path, "a+")
    except OSError as e:
        raise OutputError(describe_os_error(e, path)) from None
    with f:
        try:
            fcntl.flock(f, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            f.seek(0)
            owner = f.read().strip() or "another process"
            raise TsvpovError(f"{directory}: another `tsvpov animate` ({owner}) is rendering into this folder; "
                              "wait for it to finish, or render into another folder.") from None
        f.seek(0)
        f.truncate()
        f.write(f"process {os.getpid()}\n")
        f.flush()
        try:
            yield
        finally:
            fcntl.flock(f, fcntl.LOCK_UN)


def _animate(animation, directory, interpolator, povray, *, template, frames, options, jobs, scheduler, overwrite,
             progress, report):
    for stale in directory.glob(".frame_*"):  # left by a run that was killed mid-write
        stale.unlink()
    base = animation.keys[0].hairstyle
    mesh = head_mesh(base.render.head, source=base.source)
    head_digest = hashlib.sha256(np.ascontiguousarray(mesh.vertices).tobytes()).hexdigest() if mesh else "none"
    manifest = _read_manifest(directory)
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

    executor = _executor(jobs, scheduler)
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
                    pending[pool.submit(render_frame, job(number))] = number
                finished, _ = cf.wait(list(pending), timeout=REPORT_EVERY if report else None,
                                      return_when=cf.FIRST_COMPLETED)
                for number, message in drain():
                    report(number, message)
                for future in finished:
                    number = pending.pop(future)
                    try:
                        data = future.result()
                    except TsvpovError as e:
                        outcome.failed[number] = str(e)
                    except Exception as e:  # a worker that died, a lost connection
                        outcome.failed[number] = f"{type(e).__name__}: {e}"
                    else:
                        with atomic_output(directory / FRAME_NAME.format(number)) as f:
                            f.write(data)
                        manifest[str(number)] = {"inputs": hashes[number], "size": len(data),
                                                 "sha256": hashlib.sha256(data).hexdigest()}
                        _write_manifest(directory, manifest, animation.fps)
                        outcome.rendered.append(number)
                    done += 1
                    if progress:
                        progress(done, len(frames))
        except BaseException:
            for future in pending:
                future.cancel()
            raise
    return outcome


class _executor:
    """A context manager around the executor that ``scheduler`` names."""

    def __init__(self, jobs, scheduler):
        self.jobs, self.scheduler = jobs, scheduler
        self.client = self.cluster = self.manager = None

    def __enter__(self):
        if self.scheduler is None:
            self.pool = cf.ProcessPoolExecutor(max_workers=self.jobs, mp_context=multiprocessing.get_context("spawn"),
                                               initializer=_die_with, initargs=(os.getpid(),))
            return self.pool
        distributed = require("distributed")
        Client, LocalCluster = distributed.Client, distributed.LocalCluster
        if self.scheduler == "local":
            import logging

            self.cluster = LocalCluster(n_workers=self.jobs, threads_per_worker=1, processes=True,
                                        dashboard_address=None, silence_logs=logging.ERROR)
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(self.scheduler, timeout=30)
            except (OSError, TimeoutError) as e:
                raise TsvpovError(f"cannot reach the Dask scheduler at {self.scheduler} ({e}); start it with "
                                  "`dask scheduler` and workers with `dask worker ADDRESS`.") from None
        self.pool = self.client.get_executor(pure=False)
        return self.pool

    def channel(self):
        """A queue the workers can put messages on, and a function that takes every message
        waiting : (queue, drain)."""
        if self.client is not None:
            q = require("distributed").Queue(client=self.client)
            return q, lambda: q.get(batch=True)
        self.manager = multiprocessing.get_context("spawn").Manager()
        q = self.manager.Queue()

        def drain():
            out = []
            with contextlib.suppress(queue.Empty):
                while True:
                    out.append(q.get_nowait())
            return out

        return q, drain

    def __exit__(self, kind, value, tb):
        if self.client is None:
            self.pool.shutdown(wait=kind is None, cancel_futures=True)
        else:
            self.client.close()
            if self.cluster is not None:
                self.cluster.close()
        if self.manager is not None:
            self.manager.shutdown()
        return False


#: Seconds between looks at the workers' progress.
REPORT_EVERY = 0.5




def _die_with(parent):
    """A pool worker's first act: die when the run that started it dies (even by
    ``kill -9``, which leaves no chance to shut the pool down)."""
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # it died before the line above
        os._exit(1)


def _read_manifest(directory):
    """Frame number (str) → its record: ``inputs`` hash, file ``size`` and ``sha256``.
    Records of an older or unreadable manifest are dropped: those frames render again."""
    frames = _manifest(directory).get("frames", {})
    if not isinstance(frames, dict):
        return {}
    return {str(k): v for k, v in frames.items()
            if isinstance(v, dict) and isinstance(v.get("inputs"), str) and isinstance(v.get("size"), int)
            and isinstance(v.get("sha256"), str)}


def _intact(path, record):
    """Whether the frame file is the one written: the size and SHA-256 the manifest holds."""
    try:
        if path.stat().st_size != record["size"]:
            return False
        return hashlib.sha256(path.read_bytes()).hexdigest() == record["sha256"]
    except OSError:
        return False


def check_frames(directory, frames):
    """Refuse to assemble frames that are not the ones ``animate`` wrote, or that do not
    read as images where no manifest says what they should be."""
    directory = Path(directory)
    manifest = _read_manifest(directory)
    bad = []
    for number, path in frames:
        record = manifest.get(str(number))
        if record is not None:
            ok = _intact(path, record)
        else:
            ok = _decodes(path)
        if not ok:
            bad.append(path.name)
    if bad:
        raise TsvpovError(f"{directory}: {len(bad)} frame(s) are damaged (truncated, emptied or not the image "
                          f"that was rendered): {', '.join(bad[:10])}{' …' if len(bad) > 10 else ''}. Run "
                          "`tsvpov animate` into this folder again to render them anew.")


def _decodes(path):
    oiio = require("OpenImageIO")
    buf = oiio.ImageBuf(str(path))
    return not buf.has_error and buf.get_pixels(oiio.UINT8) is not None and not buf.has_error


def _manifest(directory):
    path = Path(directory) / MANIFEST
    if not path.is_file():
        return {}
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def _write_manifest(directory, manifest, fps):
    with atomic_output(directory / MANIFEST, "w") as f:
        json.dump({"tsvpov": __version__, "fps": fps,
                   "frames": dict(sorted(manifest.items(), key=lambda kv: int(kv[0])))}, f, indent=1)
        f.write("\n")


def frames_fps(directory):
    """The frame rate of the animation whose frames are in ``directory``, from its
    manifest : float, or None where there is no manifest saying it."""
    fps = _manifest(directory).get("fps")
    return float(fps) if isinstance(fps, (int, float)) and not isinstance(fps, bool) and fps > 0 else None


def existing_frames(directory):
    """Frame files in ``directory``, by number : sorted list of (number, Path)."""
    found = []
    for p in Path(directory).iterdir():
        m = FRAME_PATTERN.fullmatch(p.name)
        if m:
            found.append((int(m.group(1)), p))
    return sorted(found)
