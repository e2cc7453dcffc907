"""A still in tiles: each POV-Ray parses and holds only the hair its pixels can see.

POV-Ray 3.7 parses a scene in one thread, and every segment it parses costs memory in that
one process; an untiled still is one scene, so a second core idles through the parse and
the memory grows with the groom. Here the image is cut into vertical strips, *tiles*:

1. Every segment's columns are found: its two ends projected through the camera, widened
   by the strand's radius there and by :data:`TILE_MARGIN` pixels for the antialiasing
   footprint (supersampling stays inside a pixel; the accumulation buffer shifts it by up to
   half a pixel).
2. The strips are cut where they share out the segments evenly (:func:`tile_layout`), as
   they will be written, simplified (:func:`written_segments`), so that each POV-Ray
   parses about as much.
3. Each tile's scene holds the head and only the sweeps over segments that reach its
   columns (:func:`tile_reach`), with their textures. They are the whole image's sweeps
   and textures: which samples are written, the runs and their colours are worked out on
   the whole strands first (``write_scene``'s ``reach``). POV-Ray traces those columns
   alone with the whole image's camera (``+SC``/``+EC``), so its pixels are the whole
   image's; the strips are put side by side.

Leaving hair out of a tile changes nothing its pixels show only if POV-Ray needs that hair
for nothing but the rays that meet it: the hair's lighting is baked (POV-Ray adds none) and
the hair casts no POV-Ray shadow (its shadow on the head comes from the light maps,
:mod:`tsvpov.shade.skin`, or there is no head). :func:`tileable` says so; otherwise the still
is traced whole.

The tiles run side by side on threads, each POV-Ray with every core (one parses on one
thread while the others trace, and the last traces on all); a failure or Ctrl-C in one
stops the others' POV-Ray. Each finished tile is kept beside the image
(:class:`TileStore`) until the image is whole, so that a run stopped for any reason traces
only what it had not finished when it is run again.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import json
import os
import re
import stat
import threading
import time
import warnings
from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, FIRST_EXCEPTION, ThreadPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from tsvpov import __version__
from tsvpov.geometry.head import Mesh
from tsvpov.render import workers
from tsvpov.render.folder import point_at_copy
from tsvpov.render.image import write_image
from tsvpov.render.options import MAX_TILES, RenderOptions
from tsvpov.render.pov.povray import PovRayCancelled, find_povray
from tsvpov.render.pov.hair import kept_samples
from tsvpov.render.pov.scene import (HEADER_LINES, SCENE, Setup, View, camera_vectors, sample_tolerance, seen_samples,
                                    write_scene)
from tsvpov.render.pov.template import Template
from tsvpov.render.trace import trace
from tsvpov.shade.shading import BAKED, StrandColors
from tsvpov.util import interrupts
from tsvpov.util.errors import shown
from tsvpov.util.files import OutputError, UnreadableInput, atomic_output, describe_os_error, read_regular, temporary_folder

if TYPE_CHECKING:  # built by the model stage, which this one does not import; read by the style stage
    from tsvpov.model.build import Groom
    from tsvpov.style.hairstyle import Hairstyle

#: Pixels beyond its columns a segment's bounds are widened by.
TILE_MARGIN = 2.0
#: The narrowest tile, in pixels.
MIN_TILE_WIDTH = 16
#: The fewest segments ``auto`` gives a tile: with fewer, a tile's own cost (its POV-Ray's
#: start, the head, the hair at its edges) is about what its share of the parse saves.
MIN_TILE_SEGMENTS = 50_000
#: Strands whose simplification places the cuts between tiles, at most: enough for their
#: quantiles, at a small part of the cost of simplifying every strand.
LAYOUT_STRANDS = 2000
#: About the segments ``auto`` gives a tile (before the hidden hair is left out and the
#: strands simplified): a POV-Ray of well under 1 GB, and tiles enough that none is left
#: running alone for long at the end.
SEGMENTS_PER_TILE = 1_000_000


@dataclass(frozen=True)
class Tile:
    """One strip of the image: columns ``x0 ≤ x < x1``, every row; ``number`` from 1."""

    number: int
    x0: int
    x1: int

    def region(self, height: int) -> tuple[int, int, int, int]:
        """(x0, y0, x1, y1) of its pixels in an image ``height`` rows high."""
        return self.x0, 0, self.x1, height


def tileable(colors: StrandColors, template: Template, head: Mesh | None, strands: str) -> bool:
    """Whether a tile may leave out the hair its pixels do not see (see the module
    docstring): baked shading, ``segments`` or ``pieces``, a template that keeps no hidden
    hair, and hair that casts no POV-Ray shadow."""
    return not untileable(colors, template, head, strands)


def untileable(colors: StrandColors, template: Template, head: Mesh | None, strands: str) -> str:
    """Why a still cannot be cut into tiles, in words, or "" when it can."""
    if not colors.baked:
        return "POV-Ray lights the hair (--shading povray), so every hair may shadow any pixel"
    if strands == "smooth":
        return "--strands smooth is written whole"
    if template.keeps_hidden_hair:
        return f"the template {template.name} keeps the hidden hair (its floor or mirror shows it)"
    if head is not None and not (colors.on_skin is not None and template.shadows_skin):
        return ("the hair shadows the head in POV-Ray (shadow \"lights\" and a template that lays TSV_HairShadow "
                "on the head shadow it from the light maps instead)")
    return ""


def tile_count(requested: int, segments: int, jobs: int) -> int:
    """How many tiles : ``requested`` if given (> 0), else (``auto``) one per job, or more,
    a multiple of the jobs, so that none has over :data:`SEGMENTS_PER_TILE` segments, but
    none with under :data:`MIN_TILE_SEGMENTS`."""
    if requested > 0:
        return min(requested, MAX_TILES)
    rounds = -(-segments // (SEGMENTS_PER_TILE * jobs))
    return int(max(1, min(MAX_TILES, jobs * rounds, segments // MIN_TILE_SEGMENTS)))


def povray_share(style: "Hairstyle", options: RenderOptions) -> float:
    """The share of a still's whole scene its POV-Rays hold at once : 1 traced whole, or the
    tiles traced at once over the tiles (for the ``scene_memory`` budget, before any work).

    As :func:`~tsvpov.render.still.render_groom` chooses, from what the file and the command
    line say: tiles need baked shading, strands that are not ``smooth``, and, with a head,
    the hair's shadow on it from the light maps. A template of the user's that keeps the
    hidden hair is traced whole all the same; its POV-Ray is then held by ``--memory-limit``.
    """
    mode = options.shading or style.render.model
    shadow = options.shadow or style.render.shadow
    if (options.tiles == 1 or options.strands == "smooth" or mode not in BAKED
            or (style.render.head is not None and shadow != "lights")):
        return 1.0
    L, M, N = style.resolution
    segments = sum(p.hairs + p.free_hairs for p in style.patches) * (M - 1) * style.look.samples_per_segment
    jobs = options.tile_jobs or os.cpu_count() or 1
    tiles = tile_count(options.tiles, segments, jobs)
    return min(jobs, tiles) / tiles


def segment_columns(points: np.ndarray, radius: np.ndarray, frame: tuple[np.ndarray, ...],
                    view: View) -> tuple[np.ndarray, np.ndarray]:
    """The leftmost and rightmost image column (in pixels, fractional) each segment may
    touch, its radius and :data:`TILE_MARGIN` included : two (n, K − 1) float32 arrays;
    −inf/+inf for a segment with an end behind the camera (every tile keeps it)."""
    loc, direction, right, _ = frame
    d = float(np.linalg.norm(direction))
    forward = direction / d
    r2 = float(np.dot(right, right))
    rel = np.asarray(points, dtype=np.float64) - loc
    z = rel @ forward
    safe = np.where(z > 1e-9, z, 1e-9)
    x = ((rel @ right) / r2 * d / safe + 0.5) * view.width
    # a world length at depth z is this many pixels: the image's width spans |right| / d · z
    reach = np.asarray(radius, dtype=np.float64)[None, :] * view.width * d / (np.sqrt(r2) * safe) + TILE_MARGIN
    lo = np.minimum(x[:, :-1] - reach[:, :-1], x[:, 1:] - reach[:, 1:])
    hi = np.maximum(x[:, :-1] + reach[:, :-1], x[:, 1:] + reach[:, 1:])
    behind = (z[:, :-1] <= 1e-9) | (z[:, 1:] <= 1e-9)
    return (np.where(behind, -np.inf, lo).astype(np.float32), np.where(behind, np.inf, hi).astype(np.float32))


def tile_layout(lo: np.ndarray, hi: np.ndarray, width: int, count: int,
                counted: np.ndarray | None = None) -> list[Tile]:
    """``count`` strips across an image ``width`` wide, cut where they share out the
    segments (between columns ``lo`` and ``hi``; those ``counted``, if given) evenly, none
    narrower than :data:`MIN_TILE_WIDTH` : list of Tile (fewer when the image is too
    narrow)."""
    count = max(1, min(count, width // MIN_TILE_WIDTH))
    mid = 0.5 * (lo + hi)
    if counted is not None:
        mid = mid[counted]
    mid = mid[np.isfinite(mid) & (mid >= 0) & (mid < width)]
    if count == 1 or not mid.size:
        cuts = np.linspace(0, width, count + 1)
    else:
        cuts = np.concatenate([[0], np.quantile(mid, np.arange(1, count) / count), [width]])
    edges = [0]
    for c in np.rint(cuts[1:-1]).astype(int):  # each at least MIN_TILE_WIDTH past the last
        edges.append(int(min(max(c, edges[-1] + MIN_TILE_WIDTH), width - MIN_TILE_WIDTH * (count - len(edges)))))
    edges.append(width)
    return [Tile(i + 1, a, b) for i, (a, b) in enumerate(zip(edges[:-1], edges[1:]))]


def written_segments(points: np.ndarray, tolerance: np.ndarray | None,
                     seen: np.ndarray | None) -> tuple[np.ndarray, np.ndarray]:
    """Where the sweeps POV-Ray will parse begin, on a sample of the strands: the rows of
    every k-th strand (at most :data:`LAYOUT_STRANDS`) and, for each of their segments,
    whether one begins there once the strands are simplified to ``tolerance``
    (:func:`~tsvpov.render.pov.hair.kept_samples`) and the samples not ``seen`` left out :
    (m,) intp and (m, K − 1) bool.

    Simplification leaves fewer samples where strands run straight in the picture, so
    cutting the tiles on the segments before it would give one POV-Ray more to parse.
    """
    n, K, _ = points.shape
    rows = np.arange(0, n, max(1, -(-n // LAYOUT_STRANDS)))
    if tolerance is None:
        begins = np.ones((len(rows), max(K - 1, 0)), dtype=bool)
    else:
        begins = kept_samples(points[rows], tolerance[rows])[:, :-1]
    if seen is not None:
        begins &= seen[rows, :-1] & seen[rows, 1:]
    return rows, begins


def tile_reach(lo: np.ndarray, hi: np.ndarray, tile: Tile) -> np.ndarray:
    """The segments whose columns reach a tile : (n, K − 1) bool; it writes the sweeps over
    them."""
    return (hi >= tile.x0) & (lo <= tile.x1)


def in_tiles(tiles: list[Tile], jobs: int, one: Callable[[Tile, threading.Event], np.ndarray],
             height: int, width: int) -> np.ndarray:
    """Run ``one(tile, cancel)`` for every tile, ``jobs`` at a time on threads, and put the
    strips it returns ((height, x1 − x0, c) each) side by side : (height, width, c).

    When one fails, or the wait is interrupted (Ctrl-C), ``cancel`` is set, so that the
    others stop their POV-Ray, and the error is raised once all have stopped.
    """
    cancel = threading.Event()
    with ThreadPoolExecutor(max_workers=max(1, min(jobs, len(tiles)))) as pool:
        futures = {pool.submit(one, tile, cancel): tile for tile in tiles}
        try:
            done, _ = wait(futures, return_when=FIRST_EXCEPTION)
            for future in done:
                future.result()  # the first failure, if any
            wait(futures)
        except BaseException:
            cancel.set()
            for future in futures:
                future.cancel()
            raise
    return side_by_side(tiles, {tile.number: future.result() for future, tile in futures.items()}, height, width)


def side_by_side(tiles: list[Tile], strips: dict[int, np.ndarray], height: int, width: int) -> np.ndarray:
    """Each tile's strip ((height, x1 − x0, c), by its number) in its place : (height, width, c)."""
    channels = next(iter(strips.values())).shape[2]
    image = np.zeros((height, width, channels), dtype=next(iter(strips.values())).dtype)
    for tile in tiles:
        image[:, tile.x0:tile.x1] = strips[tile.number]
    return image


def _traced(spent: dict[str, float], seconds: float, rays: float | None, pixels: np.ndarray) -> None:
    """Add a tile's POV-Ray seconds and camera rays (per pixel, or None: unknown) to ``spent``."""
    spent["povray"] += seconds
    spent["rays"] += float("nan") if rays is None else rays * pixels.shape[0] * pixels.shape[1]


#: The finished tiles of a still wait beside it, in ``.NAME.tiles``, until the image is
#: whole: each tile's pixels (``tile_0001.npy``, float64) and a manifest naming the run they
#: belong to and each file's size and SHA-256.
TILE_FILE = "tile_{:04d}.npy"
MANIFEST = "manifest.json"
#: The largest manifest read (a few hundred bytes a tile).
MAX_MANIFEST = 2**20


def run_key(groom: Groom, colors: StrandColors, setup: Setup, options: RenderOptions, template: Template,
            head: Mesh | None, tiles: list[Tile], povray: tuple[int, ...]) -> str:
    """A SHA-256 of everything that decides a tiled still's pixels: the strands and their
    colours, the hair's shadow on the skin, the camera and lights, the options that change
    the image, the template, the head, the tiles, and the versions of tsvpov and POV-Ray."""
    h = hashlib.sha256()
    assert groom.thickness is not None  # Groom.__post_init__ filled it in
    arrays: list[np.ndarray] = [groom.points, groom.radius, groom.thickness, colors.rgb]
    if colors.on_skin is not None:
        arrays += [colors.on_skin.share, colors.on_skin.lo, np.asarray(colors.on_skin.cell)]
    if head is not None:
        arrays += [head.vertices, head.normals, head.faces]
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.data)
    image = {k: v for k, v in asdict(options).items() if k not in RenderOptions.RUN_ONLY}
    h.update(repr((setup, sorted(image.items()), template.text, [(t.x0, t.x1) for t in tiles], colors.baked,
                   __version__, povray)).encode())
    return h.hexdigest()


class TileStore:
    """The finished tiles of one still, kept beside its image until it is whole, so that a
    run that was stopped (Ctrl-C, a failing tile, ``kill -9``) traces only the tiles it had
    not finished when it is run again.

    The folder is made without following a link and its files are read as plain files
    within bounds (:func:`~tsvpov.util.files.read_regular`); what is not a manifest of this
    run, or a file that is not the one recorded, is ignored and traced again.
    """

    def __init__(self, output: str | os.PathLike[str], key: str) -> None:
        output = Path(output)
        self.folder = output.parent / f".{output.name}.tiles"
        self.key = key
        self.lock = threading.Lock()
        try:
            self.folder.mkdir(mode=0o700, exist_ok=True)
            if not stat.S_ISDIR(os.lstat(self.folder).st_mode):
                raise OutputError(f"{shown(self.folder, 200)}: is not a folder; tsvpov keeps a tiled image's finished "
                                  "tiles there. Remove it, or write the image elsewhere.")
        except OSError as e:
            raise OutputError(describe_os_error(e, self.folder, "create")) from None
        self.records: dict[str, dict[str, int | str]] = {}
        try:
            manifest = json.loads(read_regular(self.folder / MANIFEST, limit=MAX_MANIFEST, what="tile manifest"))
        except (UnreadableInput, ValueError):
            manifest = None
        if isinstance(manifest, dict) and manifest.get("key") == key and isinstance(manifest.get("tiles"), dict):
            self.records = {k: v for k, v in manifest["tiles"].items()
                            if isinstance(v, dict) and isinstance(v.get("size"), int) and isinstance(v.get("sha256"), str)}

    def finished(self, tile: Tile, shape: tuple[int, int]) -> np.ndarray | None:
        """The pixels of ``tile`` ((rows, columns) ``shape``) from an earlier run, or None."""
        record = self.records.get(str(tile.number))
        if record is None:
            return None
        try:
            data = read_regular(self.folder / TILE_FILE.format(tile.number), limit=int(record["size"]), what="tile")
        except UnreadableInput:
            return None
        if len(data) != record["size"] or hashlib.sha256(data).hexdigest() != record["sha256"]:
            return None
        pixels = np.load(io.BytesIO(data), allow_pickle=False)
        return pixels if pixels.shape[:2] == shape and pixels.dtype == np.float64 else None

    def record(self, tile: Tile, pixels: np.ndarray) -> None:
        """Keep ``tile``'s pixels, then say so in the manifest."""
        buffer = io.BytesIO()
        np.save(buffer, pixels, allow_pickle=False)
        data = buffer.getvalue()
        with atomic_output(self.folder / TILE_FILE.format(tile.number)) as f:
            f.write(data)
        with self.lock:
            self.records[str(tile.number)] = {"size": len(data), "sha256": hashlib.sha256(data).hexdigest()}
            text = json.dumps({"key": self.key, "tiles": self.records}, indent=1, sort_keys=True)
            with atomic_output(self.folder / MANIFEST, "w") as f:
                f.write(text)
        interrupts.point("tile-recorded")

    def remove(self) -> None:
        """The image is whole: its tiles go."""
        for entry in os.scandir(self.folder):
            if entry.name == MANIFEST or re.fullmatch(r"tile_\d{4,}\.npy", entry.name):
                with contextlib.suppress(FileNotFoundError):
                    os.unlink(entry.path)
        with contextlib.suppress(OSError):
            self.folder.rmdir()


@dataclass(frozen=True)
class TileJob:
    """What a worker elsewhere needs to trace one tile: its scene's files as bytes (no path
    to read), where they were written (``scene.pov`` names its includes by absolute path),
    and how to trace it."""

    number: int
    files: dict[str, bytes]
    written_in: str
    options: RenderOptions
    region: tuple[int, int, int, int]
    threads: int
    source: str  # the template's file, for POV-Ray's messages
    channel: Any = None  # Dask's queue for POV-Ray's progress; None: none


def trace_tile(job: TileJob) -> tuple[np.ndarray, float | None, float]:
    """Trace one tile on whichever process runs this : its pixels, the camera rays traced
    per pixel, and the seconds POV-Ray took."""
    progress = None if job.channel is None else (lambda message: job.channel.put((job.number, message)))
    with workers.working(), temporary_folder("tile") as work:
        for name, data in job.files.items():
            if name == SCENE:  # its includes named where it is now
                data = point_at_copy(data, job.written_in, work, source=job.source)
            (work / Path(name).name).write_bytes(data)
        t0 = time.perf_counter()
        pixels, rays = trace(find_povray(), work / SCENE, job.options, source=job.source, line_offset=HEADER_LINES,
                             progress=progress, region=job.region, threads=job.threads)
        return pixels, rays, time.perf_counter() - t0


def render_tiles(groom: Groom, colors: StrandColors, setup: Setup, output: str | os.PathLike[str],
                 options: RenderOptions, *, template: Template, head: Mesh | None, count: int,
                 scheduler: str | None = None,
                 progress: Callable[[str], object] | None = None) -> dict[str, float | None]:
    """Trace a shaded groom in ``count`` tiles (at most) side by side and write the image
    ``output`` : the seconds spent writing scenes (``emit``) and in POV-Ray (``povray``),
    each summed over the tiles, and ``tiles``, how many.

    With ``scheduler`` (``local`` or a Dask scheduler's address, as ``animate`` takes it)
    the tiles are traced on Dask's workers: each is sent its tile's scene files, written
    here, and sends back the tile's pixels. Otherwise they are traced here, on threads.

    The caller has checked that the hair may be cut into tiles (:func:`tileable`).
    """
    say = progress or (lambda message: None)
    view = View(options.width, options.height)
    frame = camera_vectors(setup.camera, view)
    seen = seen_samples(groom, colors, setup, view, template=template, head=head,
                        strands=options.strands) if options.cull else None
    lo, hi = segment_columns(groom.points, groom.radius, frame, view)
    rows, begins = written_segments(groom.points, sample_tolerance(groom.points, setup.camera, view, options.simplify),
                                    seen)
    tiles = tile_layout(lo[rows], hi[rows], view.width, count, begins)
    jobs = min(options.tile_jobs or os.cpu_count() or 1, len(tiles))
    cores = options.threads or os.cpu_count() or 1
    # here every POV-Ray gets every core: while one parses, on one thread, the others trace
    # on the rest, and the last one left traces on all; a worker elsewhere gets a share
    threads = cores if scheduler is None else max(1, cores // jobs)
    povray = find_povray()
    spent = {"emit": 0.0, "povray": 0.0, "rays": 0.0}
    lock, writing = threading.Lock(), threading.Lock()
    store = TileStore(output, run_key(groom, colors, setup, options, template, head, tiles, povray.version))
    kept = {t.number: p for t in tiles if (p := store.finished(t, (view.height, t.x1 - t.x0))) is not None}
    say(f"{len(tiles)} tiles, {jobs} at a time" + (f"; {len(kept)} traced already" if kept else ""))

    def write(work: Path, tile: Tile) -> None:
        write_scene(work, groom, colors, setup, template=template, view=view, strands=options.strands,
                    head=head, simplify=options.simplify, shown=seen, reach=tile_reach(lo, hi, tile))

    def one(tile: Tile, cancel: threading.Event) -> np.ndarray:
        if tile.number in kept:
            return kept.pop(tile.number)
        told = None if progress is None else (lambda message: progress(f"tile {tile.number}/{len(tiles)}: {message}"))
        with temporary_folder("tile") as work:
            with writing:  # one scene at a time: the first POV-Ray parses while the next is written
                t0 = time.perf_counter()
                write(work, tile)
                t1 = time.perf_counter()
            if cancel.is_set():
                raise PovRayCancelled("POV-Ray was not started: the render was cancelled.")
            pixels, rays = trace(povray, work / SCENE, options, source=template.path, line_offset=HEADER_LINES,
                                 progress=told, region=tile.region(view.height), threads=threads, cancel=cancel)
            t2 = time.perf_counter()
        with lock:
            spent["emit"] += t1 - t0
            _traced(spent, t2 - t1, rays, pixels)
        store.record(tile, pixels)
        return pixels

    if scheduler is None:
        image = in_tiles(tiles, jobs, one, view.height, view.width)
    else:
        image = side_by_side(tiles, _on_cluster(tiles, kept, write, store, spent, options, template, threads, jobs,
                                                scheduler, view.height, progress), view.height, view.width)
    write_image(output, image)
    store.remove()
    rays = spent["rays"] / (view.width * view.height)
    return {"emit": spent["emit"], "povray": spent["povray"], "rays_per_pixel": None if np.isnan(rays) else rays,
            "tiles": float(len(tiles))}


def _on_cluster(tiles, kept, write, store, spent, options, template, threads, jobs, scheduler, height, progress):
    """The tiles not ``kept`` traced on Dask, a few more sent than there are workers, each
    kept in ``store`` as it comes back : {number: pixels} of every tile."""
    say = progress or (lambda message: None)
    strips = dict(kept)
    executor = workers.Executor(jobs, scheduler, report=progress is not None)
    with warnings.catch_warnings(), executor as pool:
        # Dask warns of task arguments over a few MB; a tile's scene is that, and sent once
        warnings.filterwarnings("ignore", message="(Sending large graph|Large object of size)", category=UserWarning)
        channel, drain = executor.channel() if progress is not None else (None, lambda: [])
        waiting = [t for t in tiles if t.number not in kept]
        pending: dict[Any, Tile] = {}
        try:
            while waiting or pending:
                while waiting and len(pending) < 2 * jobs:  # bounded: a tile's scene is many megabytes
                    tile = waiting.pop(0)
                    with temporary_folder("tile") as work:
                        t0 = time.perf_counter()
                        write(work, tile)
                        files = {f.name: f.read_bytes() for f in sorted(work.iterdir()) if f.is_file()}
                        spent["emit"] += time.perf_counter() - t0
                        job = TileJob(tile.number, files, str(work), options, tile.region(height), threads,
                                      template.path, channel)
                    with interrupts.deferred():  # a worker may start here: it begins with them held
                        pending[pool.submit(trace_tile, job)] = tile
                    del files, job
                finished, _ = wait(list(pending), timeout=workers.REPORT_EVERY if progress else None,
                                   return_when=FIRST_COMPLETED)
                for number, message in drain():
                    say(f"tile {number}/{len(tiles)}: {message}")
                for future in finished:
                    tile = pending.pop(future)
                    pixels, rays, seconds = future.result()
                    _traced(spent, seconds, rays, pixels)
                    store.record(tile, pixels)
                    strips[tile.number] = pixels
        except BaseException:
            executor.stopping()
            for future in pending:
                future.cancel()
            raise
    return strips
