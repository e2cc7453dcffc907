"""The strands' include, ``tsv_hair.inc``: sphere sweeps with one texture per strand.

POV-Ray pays for every object it holds: a 2-point ``sphere_sweep`` with a pigment of its
own is about 1.4 KB and 6 µs of parse, and half of that is the texture. Here each strand
is a ``union`` of short linear sweeps sharing one texture, whose colour varies along the
strand: a ``gradient`` pattern along the strand's axis with a ``color_map`` entry at each
sample (docs/paper-notes.md, note 22). The union gives its texture to its sweeps by
reference, and POV-Ray bounds each sweep by itself, so tracing is as fast as for loose
sweeps.

A gradient gives the right colour where the strand runs one way along its axis. A strand
that turns back (a curl, hair that rises from the crown before it falls) is cut at each
turn into *runs*, each with its axis pointing the way that run goes; reversals shorter
than the simplification tolerance stay in their run (:func:`strand_runs`).

Forms (:data:`STRAND_FORMS`): ``segments`` writes one 2-point sweep per segment, the
fastest to trace; ``pieces`` joins up to :data:`PIECE_SEGMENTS` segments into one sweep,
which takes less memory and parse and traces slower (POV-Ray tests every part of a sweep
its bounding box lets a ray reach); ``smooth`` writes one ``b_spline`` sweep per strand
through its particles, for close-ups, far slower to trace.

Simplification (``tolerance``) leaves out samples that lie within a fraction of a pixel
of the straight line between their neighbours (:func:`kept_samples`), and colour-map
entries within :data:`COLOR_TOLERANCE` of the blend of theirs (:func:`kept_colors`).
Samples not ``shown`` (the hair the head hides, :mod:`.visibility`) are left out: a
strand hidden in its middle is written as two.

Every line is fixed-width text formatted with NumPy (:mod:`.text`); the blocks of strands
are formatted on threads and written in order, so the same strands give the same bytes.
"""

import os
from typing import BinaryIO

import numpy as np
from numpy.typing import ArrayLike

from tsvpov.util.constants import MIN_STRAND_AXIS
from tsvpov.util.threads import in_parallel
from tsvpov.render.pov.text import ALIGN, Layout, assemble, integer_digits

#: ``segments``: 2-point sweeps. ``pieces``: sweeps of up to :data:`PIECE_SEGMENTS`
#: segments. ``smooth``: one b_spline sweep per strand.
STRAND_FORMS = ("segments", "pieces", "smooth")
#: Segments joined into one sweep by ``pieces``.
PIECE_SEGMENTS = 4
#: Colour-map entries within this (linear RGB, each channel) of the blend of their
#: neighbours are left out when simplifying.
COLOR_TOLERANCE = 0.004
#: POV-Ray's longest ``color_map``.
MAX_KEYS = 256
#: A run's colour map fills this part of its gradient pattern; the margins, at least twice
#: the thickest radius, keep the end caps from wrapping round to the other end's colour.
RAMP = (0.1, 0.9)
#: Strands formatted at once.
STRANDS_PER_BLOCK = 4096
#: Decimals of colours and of the colour-map keys.
COLOR_DECIMALS = 4
#: Decimals of the run axes.
AXIS_DECIMALS = 6
#: Line-order key: a run's lines are ``run * _STRIDE + rank``.
_STRIDE = 1 << 20
_HEAD, _TAIL = _STRIDE // 2, _STRIDE - 1
_UNION = Layout("union{\n")


def write_hair(path: str | os.PathLike[str], points: np.ndarray, radius: np.ndarray, colors: np.ndarray, *, baked: bool,
               strands: str, every: int = 1, tolerance: np.ndarray | None = None,
               shown: np.ndarray | None = None, reach: np.ndarray | None = None, shadow: bool = True) -> None:
    """The strands' include, streamed a block of strands at a time.

    Parameters
    ----------
    points : (n, K, 3) float64
    radius : (K,) or (n, K) float64
        The radius at each sample, the same along every strand or each strand's own.
    colors : (n, K, 3) float64
    baked : bool
        The lighting is in ``colors``: an emission-only finish, so POV-Ray adds nothing.
    strands : one of :data:`STRAND_FORMS`
    every : int
        For ``smooth``: take every ``every``-th sample as a b_spline control point (the
        samples that fall on particles, given ``samples_per_segment``).
    tolerance : (n, K) float64 or None
        World units at each sample: simplify to it (``segments`` and ``pieces``); None
        writes every sample and colour.
    shown : (n, K) bool or None
        The samples to write (``segments`` and ``pieces``): a strand's segments between two
        shown samples are written, and a stretch of samples not shown cuts it in two; None:
        all of them.
    reach : (n, K − 1) bool or None
        With ``segments`` and ``pieces``: write only the sweeps over these segments, and
        the textures of their runs (one tile's share of the hair, :mod:`tsvpov.render.tiles`).
        Which samples are written, the runs and their colours are worked out on the whole
        strands first, so that every sweep a tile writes is one the whole image writes.
        None: every sweep.
    shadow : bool
        False: the strands cast no shadow in POV-Ray (``no_shadow``): their shadow on the
        head comes from the light maps (:mod:`tsvpov.shade.skin`).
    """
    n, K, _ = points.shape
    radius = np.broadcast_to(radius, (n, K))
    with open(path, "wb") as f:
        f.write(f"// Generated by tsvpov: {n} strands of {K} samples ({strands}, "
                f"{'baked' if baked else 'POV-Ray'} shading).\n".encode())
        if baked:
            # §4.3: shading is baked into the pigments; POV-Ray must add nothing on top.
            f.write(b"#declare TSV_HairFinish = finish { ambient 0 diffuse 0 specular 0 emission 1 }\n")
        else:
            f.write(b"#ifndef (TSV_HairFinish)\n"
                    b"  #declare TSV_HairFinish = finish { diffuse 0.7 specular 0.25 roughness 0.02 }\n"
                    b"#end\n")
        if strands == "smooth":
            _smooth(f, points[:, ::every], radius[:, ::every], colors[:, ::every], shadow)
        else:
            write_strands(f, points, radius, colors, per=1 if strands == "segments" else PIECE_SEGMENTS,
                          tolerance=tolerance, shown=shown, reach=reach, shadow=shadow)


def write_strands(f: BinaryIO, points: np.ndarray, radius: np.ndarray, colors: np.ndarray, *, per: int = 1,
                  tolerance: np.ndarray | None = None, shown: np.ndarray | None = None,
                  reach: np.ndarray | None = None, finish: str = "TSV_HairFinish", shadow: bool = True) -> None:
    """Strands as unions of linear sweeps of up to ``per`` segments, one textured run each
    (see the module docstring), written to the binary file ``f``; ``tolerance``, ``shown``,
    ``reach`` and ``shadow`` as for :func:`write_hair`; ``radius`` (K,) or (n, K)."""
    n, K, _ = points.shape
    if K < 2 or n == 0:
        return
    radius = np.broadcast_to(radius, (n, K))
    # the numbers' widths and the colour ramps' margins from every strand, so that a tile's
    # lines are the whole image's
    decimals = coordinate_decimals(radius)
    digits = integer_digits(points, decimals)
    widest = float(np.max(radius))
    rows = None  # every strand; or those with a sweep the tile may write
    if reach is not None:
        reached = reach if shown is None else reach & shown[:, 1:] & shown[:, :-1]
        rows = np.flatnonzero(reached.any(axis=1))

    def block(i):
        r = slice(i, i + STRANDS_PER_BLOCK) if rows is None else rows[i:i + STRANDS_PER_BLOCK]
        return _block(points[r], radius[r], colors[r], None if tolerance is None else tolerance[r],
                      None if shown is None else shown[r], None if reach is None else reach[r], per, finish, shadow,
                      digits, decimals, widest)

    # blocks are formatted side by side, a few at a time, and written in order
    starts = list(range(0, n if rows is None else len(rows), STRANDS_PER_BLOCK))
    group = 2 * (os.cpu_count() or 1)
    for g in range(0, len(starts), group):
        for text in in_parallel(block, starts[g:g + group]):
            f.write(text)


def coordinate_decimals(radius: ArrayLike) -> int:
    """Decimals of the coordinates and radii: a tenth of the thinnest radius or finer, and
    never fewer than 5 : int."""
    radius = np.asarray(radius)
    thinnest = float(np.min(radius[radius > 0])) if np.any(radius > 0) else 1.0
    return max(5, int(np.ceil(-np.log10(thinnest / 10.0))))


def live_ends(points: np.ndarray) -> np.ndarray:
    """The last sample of each strand that is not a copy of the one before : (n,) intp.

    A strand cut short (:mod:`tsvpov.model.variation`) repeats its cut point to the end; 0 for
    a strand of zero length.
    """
    moved = np.any(points[:, 1:] != points[:, :-1], axis=-1)
    K = points.shape[1]
    last = K - 1 - np.argmax(moved[:, ::-1], axis=1)
    return np.where(moved.any(axis=1), last, 0)


def strand_runs(points: np.ndarray, alive: np.ndarray,
                slack: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Where each strand turns back along its axis by more than ``slack``.

    Parameters
    ----------
    points : (n, K, 3)
    alive : (n, K) bool
        The samples written: stretches of them, each begun afresh.
    slack : (n, K) float64 or None
        World units: a reversal this short stays in its run. None: 0.

    Returns
    -------
    axis : (n, 3) float64
        Each strand's unit axis, first sample written to last.
    along : (n, K) float64
        Each sample's distance along it from the first.
    turns : (n, K) bool
        Samples where one run ends and the next begins: the extreme before a reversal,
        and every ``MAX_KEYS - 1`` samples of one run.
    """
    n, K, _ = points.shape
    rows = np.arange(n)
    begin = np.argmax(alive, axis=1)
    ends = K - 1 - np.argmax(alive[:, ::-1], axis=1)
    starts, stops = stretches(alive)
    axis = points[rows, ends] - points[rows, begin]
    length = np.linalg.norm(axis, axis=1, keepdims=True)
    axis = np.where(length > MIN_STRAND_AXIS, axis / np.maximum(length, MIN_STRAND_AXIS), [0.0, -1.0, 0.0])
    along = np.einsum("nkd,nd->nk", points - points[rows, begin][:, None], axis)
    slack = np.zeros((n, K)) if slack is None else slack
    turns = np.zeros((n, K), dtype=bool)
    way = np.zeros(n)  # +1 or -1 once the run has moved by more than the slack, 0 before
    start_along = np.zeros(n)
    start = begin.copy()
    extreme = np.zeros(n)
    extreme_at = begin.copy()
    for k in range(1, K):  # a loop over samples, vectorised over strands
        x = along[:, k]
        fresh = starts[:, k]  # a stretch begins: so does a run
        start[fresh], start_along[fresh], way[fresh] = k, x[fresh], 0.0
        extreme[fresh], extreme_at[fresh] = x[fresh], k
        live = alive[:, k] & ~fresh & ~stops[:, k]  # a stretch's last sample ends it, not a run
        decided = live & (way == 0) & (np.abs(x - start_along) > slack[:, k])
        way[decided] = np.sign(x - start_along)[decided]
        progress = way * (x - extreme)
        ahead = live & ((progress > 0) | decided)
        back = live & ~ahead & (way != 0) & (-progress > slack[:, k])
        extreme[ahead], extreme_at[ahead] = x[ahead], k
        # a reversal: the run ends at its extreme, the next one starts there going back
        turns[rows[back], extreme_at[back]] = True
        start[back], start_along[back] = extreme_at[back], extreme[back]
        way[back] *= -1
        extreme[back], extreme_at[back] = x[back], k
        # a run as long as a colour map allows: the next one starts here
        full = live & (k - start >= MAX_KEYS - 1)
        turns[full, k] = True
        start[full], start_along[full] = k, x[full]
        extreme[full], extreme_at[full] = x[full], k
    return axis, along, turns


def _dyadic(shape, forced, mergeable):
    """Samples kept when intervals of 2, 4, 8, … segments from the root are merged into one
    wherever both halves were and ``mergeable`` allows : (n, K) bool.

    ``mergeable(rows, starts, step)`` answers for candidate intervals ``[start, start + step]``
    of strands ``rows`` (c,): may the samples strictly inside go. Intervals with a
    ``forced`` sample strictly inside never merge. The first and last samples stay.
    """
    n, K = shape
    keep = np.ones((n, K), dtype=bool)
    flat = np.ones((n, K - 1), dtype=bool)  # per interval of the previous level, by its start
    step = 2
    while step <= K - 1:
        starts = np.arange(0, K - step, step)
        half = step // 2
        # the halves merged, so only the middle sample can still be forced
        rows, j = np.nonzero(flat[:, starts] & flat[:, starts + half] & ~forced[:, starts + half])
        ok = mergeable(rows, starts[j], step) if rows.size else np.zeros(0, dtype=bool)
        level = np.zeros((n, K - 1), dtype=bool)
        level[rows[ok], starts[j[ok]]] = True
        keep[rows[ok], starts[j[ok]] + half] = False
        flat = level
        step *= 2
    return keep


def kept_samples(points: np.ndarray, tolerance: np.ndarray, forced: np.ndarray | None = None) -> np.ndarray:
    """The samples each strand needs, the others lying within ``tolerance`` (n, K) of the
    straight segment between two kept ones : (n, K) bool.

    Dyadic (:func:`_dyadic`): intervals of 2, 4, 8, … segments from the root. Roots, tips
    and ``forced`` samples are kept.
    """
    n, K, _ = points.shape
    forced = np.zeros((n, K), dtype=bool) if forced is None else forced

    def straight(rows, starts, step):
        inside = starts[:, None] + np.arange(1, step)
        a = points[rows, starts]
        chord = points[rows, starts + step] - a
        length = np.linalg.norm(chord, axis=-1, keepdims=True)
        unit = np.divide(chord, length, out=np.zeros_like(chord), where=length > 0)
        p = points[rows[:, None], inside] - a[:, None]
        off = p - np.einsum("cjd,cd->cj", p, unit)[..., None] * unit[:, None]
        return np.all(np.einsum("cjd,cjd->cj", off, off) <= tolerance[rows[:, None], inside] ** 2, axis=-1)

    return _dyadic((n, K), forced, straight)


def kept_colors(colors: np.ndarray, key_in: np.ndarray, key_end: np.ndarray, forced: np.ndarray) -> np.ndarray:
    """The colour-map entries each strand needs : (n, K) bool.

    An entry goes when its colour is within :data:`COLOR_TOLERANCE` of the blend, by key,
    of two kept neighbours in its run. ``key_in`` is each sample's key in the run it
    starts or lies in, ``key_end`` its key as the end of the run before (they differ only
    at the runs' ends, which are ``forced``).
    """
    def alike(rows, starts, step):
        inside = starts[:, None] + np.arange(1, step)
        k0 = key_in[rows, starts][:, None]
        span = key_end[rows, starts + step][:, None] - k0
        frac = np.divide(key_in[rows[:, None], inside] - k0, span, out=np.zeros((len(rows), step - 1)),
                         where=span > 0)[..., None]
        c0, c1 = colors[rows, starts][:, None], colors[rows, starts + step][:, None]
        blend = c0 + frac * (c1 - c0)
        return np.all(np.abs(colors[rows[:, None], inside] - blend) <= COLOR_TOLERANCE, axis=(-1, -2))

    return _dyadic(key_in.shape, forced, alike)


def stretches(alive: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The first and the last sample of every stretch of ``alive`` samples : two (n, K) bool."""
    before = np.zeros_like(alive)
    before[:, 1:] = alive[:, :-1]
    after = np.zeros_like(alive)
    after[:, :-1] = alive[:, 1:]
    return alive & ~before, alive & ~after


def _block(points, radius, colors, tolerance, shown, reach, per, finish, shadow, digits, decimals, widest):
    """One block of strands, the samples ``shown`` of each (all if None), the sweeps over
    the segments they ``reach`` (all if None), as text : bytes."""
    n, K, _ = points.shape
    k = np.arange(K)
    alive = k[None, :] <= live_ends(points)[:, None]
    if shown is not None:
        alive &= shown
    starts, stops = stretches(alive)
    alive &= ~(starts & stops)  # a lone sample draws nothing
    starts, stops = stretches(alive)
    axis, along, turns = strand_runs(points, alive, tolerance)
    forced = turns | starts | stops
    # the runs: each stretch begins one, and so does each turn, whose sample also ends the run
    # before it; run 0 of each strand holds no sample
    run_of = np.cumsum(turns | starts, axis=1)
    per_strand = run_of[:, -1] + 1
    first_run = np.cumsum(per_strand) - per_strand
    run = first_run[:, None] + run_of
    strand = np.repeat(np.arange(n), per_strand)
    first = np.zeros(len(strand), dtype=np.intp)
    last = np.zeros(len(strand), dtype=np.intp)
    ss, sk = np.nonzero(starts | turns)
    first[run[ss, sk]] = sk
    ts, tk = np.nonzero(turns)
    last[run[ts, tk] - 1] = tk
    es, ek = np.nonzero(stops)
    last[run[es, ek]] = ek
    used = last > first
    way = np.sign(along[strand, last] - along[strand, first])
    way[way == 0] = 1.0
    # keys: distance along the run's own way from its start, never decreasing
    start_along = along[strand, first]
    key_in = _running_max(way[run] * (along - start_along[run]), run_of)
    key_end = key_in.copy()
    before = run[ts, tk] - 1
    key_end[ts, tk] = np.maximum(key_in[ts, tk - 1], way[before] * (along[ts, tk] - start_along[before]))
    if tolerance is None:
        keep, entry = alive.copy(), alive.copy()
    else:
        keep = kept_samples(points, tolerance, forced) & alive
        entry = kept_colors(colors, key_in, key_end, forced) & alive
    keep[:, 1:] &= np.any(points[:, 1:] != points[:, :-1], axis=-1) | forced[:, 1:]  # no zero-length sweeps
    keep &= alive
    lines, swept = _sweeps(points, radius, keep, turns, run, len(strand), per, digits, decimals, reach)
    lines += _textures(colors, entry, turns, run, strand, first, used & swept, way, axis, points, key_in, key_end,
                       widest, finish, shadow, decimals)
    return assemble(lines)


def _running_max(values, group):
    """Running maximum along each row, restarting where ``group`` (non-decreasing along
    each row) steps : same shape as ``values``."""
    if not values.size:
        return values
    low = values.min()
    spread = values.max() - low + 1.0
    shifted = (values - low) + group * spread
    return np.maximum.accumulate(shifted, axis=1) - group * spread + low


def _in_runs(mask, turns, run):
    """The samples of ``mask`` with their run, sorted by run and sample; a turn sample is
    also the last of the run before : strands, samples, runs, place in run (c,) each."""
    s, k = np.nonzero(mask)
    g = run[s, k]
    t = turns[s, k]
    s, k, g = np.concatenate([s, s[t]]), np.concatenate([k, k[t]]), np.concatenate([g, g[t] - 1])
    order = np.lexsort((k, g))
    s, k, g = s[order], k[order], g[order]
    starts = np.flatnonzero(np.concatenate([[True], g[1:] != g[:-1]])) if len(g) else np.zeros(0, dtype=np.intp)
    j = np.arange(len(g)) - np.repeat(starts, np.diff(np.append(starts, len(g))))
    return s, k, g, j


def _sweeps(points, radius, keep, turns, run, n_runs, per, digits, decimals, reach=None):
    """Every run's sweeps of up to ``per`` segments (those over a segment ``reach``es, if
    given), and ``union{`` for runs of more than one : [(lines, keys)], and which runs have
    a sweep, (n_runs,) bool."""
    s, k, g, j = _in_runs(keep, turns, run)
    count = np.bincount(g, minlength=n_runs)  # points per run
    pieces = -(-np.maximum(count - 1, 0) // per)
    # piece p holds the run's points p·per … (p + 1)·per, so a point between two is in both
    piece = np.minimum(j // per, np.maximum(pieces[g] - 1, 0))
    shared = (j % per == 0) & (j > 0) & (j < count[g] - 1)
    s, k, g, j = (np.concatenate([a, a[shared]]) for a in (s, k, g, j))
    piece = np.concatenate([piece, piece[shared] - 1])
    order = np.lexsort((j, piece, g))
    s, k, g, piece = s[order], k[order], g[order], piece[order]
    ids, start, size = np.unique(g * _STRIDE + piece, return_index=True, return_counts=True)
    if reach is not None:  # the sweeps over a segment that reaches the tile
        strand, k0, k1 = s[start], k[start], k[start + size - 1]
        before = np.zeros((reach.shape[0], reach.shape[1] + 1), dtype=np.intp)  # reaching segments before a sample
        np.cumsum(reach, axis=1, out=before[:, 1:])
        chosen = before[strand, k1] > before[strand, k0]
        ids, start, size = ids[chosen], start[chosen], size[chosen]
    owner = ids // _STRIDE
    written = np.bincount(owner[size >= 2], minlength=n_runs)  # sweeps per run
    alone = written[owner] == 1  # a run of one sweep: no union, its texture inside the sweep
    # each kept point's text once, even where two sweeps share it
    K = points.shape[1]
    kept, slot = np.unique(s * K + k, return_inverse=True)
    c, rad = (digits, decimals), (1, decimals)
    text = Layout("<", c, ",", c, ",", c, ">", rad, align=False).fill(
        np.concatenate([points.reshape(-1, 3)[kept], radius.reshape(-1)[kept][:, None]], axis=1))
    w = text.shape[1]
    lines = []
    for q in range(2, per + 2):
        for single in (False, True):
            which = np.flatnonzero((size == q) & (alone == single))
            if not which.size:
                continue
            # POV-Ray's commas between control points are optional: 2 fewer tokens each
            head = f"sphere_sweep{{linear_spline {q}".encode()
            tail = b"" if single else b"}"
            tail += b" " * (-(len(head) + q * w + len(tail) + 1) % ALIGN) + b"\n"
            line = np.empty((which.size, len(head) + q * w + len(tail)), dtype=np.uint8)
            line[:, :len(head)] = np.frombuffer(head, dtype=np.uint8)
            for i in range(q):
                line[:, len(head) + i * w:len(head) + (i + 1) * w] = text[slot[start[which] + i]]
            line[:, -len(tail):] = np.frombuffer(tail, dtype=np.uint8)
            lines.append((line, ids[which] + 1))
    opened = np.flatnonzero(written > 1)
    lines.append((_UNION.fill(count=len(opened)), opened * _STRIDE))
    return lines, written > 0


def _textures(colors, entry, turns, run, strand, first, used, way, axis, points, key_in, key_end, widest, finish,
              shadow, decimals):
    """Every used run's texture: a head, its colour-map entries and a tail : [(lines, keys)];
    ``widest``, the thickest radius of all the strands."""
    lo, hi = RAMP
    g = np.flatnonzero(used)
    st = strand[g]
    s, k, gi, j = _in_runs(entry, turns, run)
    s, k, gi, j = (a[used[gi]] for a in (s, k, gi, j))
    last_key = np.zeros(len(strand))
    ends = np.flatnonzero(np.append(gi[1:] != gi[:-1], True)) if len(gi) else np.zeros(0, dtype=np.intp)
    is_end = np.zeros(len(gi), dtype=bool)
    is_end[ends] = True
    key = np.where(is_end & turns[s, k], key_end[s, k], key_in[s, k])
    last_key[gi[ends]] = key[ends]
    span = np.maximum(last_key / (hi - lo), 2.0 * widest / lo)
    run_axis = axis[st] * way[g][:, None]
    origin = points[st, first[g]] - (lo * span[g])[:, None] * run_axis
    cdig = integer_digits(colors[s, k], COLOR_DECIMALS)
    c = (cdig, COLOR_DECIMALS)
    a = (1, AXIS_DECIMALS)
    head = Layout("texture{pigment{gradient<", a, ",", a, ",", a, ">color_map{")
    item = Layout("[", (1, COLOR_DECIMALS), " rgb<", c, ",", c, ",", c, ">]")
    p = (integer_digits(origin, decimals), decimals)
    tail = Layout("}scale", (integer_digits(span[g], decimals), decimals), " translate<", p, ",", p, ",", p,
                  f">}}finish{{{finish}}}}}{'' if shadow else 'no_shadow'}}}\n")
    return [
        (head.fill(run_axis), g * _STRIDE + _HEAD),
        (item.fill(np.column_stack([lo + key / span[gi], colors[s, k]])), gi * _STRIDE + _HEAD + 1 + j),
        (tail.fill(np.column_stack([span[g], origin])), g * _STRIDE + _TAIL),
    ]


def _smooth(f, points, radius, colors, shadow):
    """One b_spline sweep per strand, its colour varying along it.

    A sweep has one pigment, so the colour is a ``gradient`` along the strand's root-to-tip
    axis with one ``color_map`` entry per control point, at that point's position along the
    axis: the shadow and shading vary along the strand as in the segment form (exactly
    where the strand runs monotonically along its axis, as hanging hair does).
    """
    n, K, _ = points.shape
    # b_spline passes near, not through, its control points; repeating the ends pins them.
    idx = np.concatenate([[0], np.arange(K), [K - 1]])
    root, tip = points[:, 0], points[:, -1]
    axis = tip - root
    length = np.maximum(np.linalg.norm(axis, axis=1), MIN_STRAND_AXIS)
    unit = axis / length[:, None]
    along = np.einsum("nkd,nd->nk", points - root[:, None], unit) / length[:, None]
    along = np.maximum.accumulate(np.clip(along, 0.0, 1.0), axis=1)  # color_map keys must not decrease
    fmt = (f"sphere_sweep{{b_spline {len(idx)},\n" + "<%.5g,%.5g,%.5g>,%.4g\n" * len(idx)
           + "pigment{gradient<%.5g,%.5g,%.5g> color_map{" + "[%.4f rgb<%.3f,%.3f,%.3f>]" * K
           + "} scale %.5g translate<%.5g,%.5g,%.5g>}finish{TSV_HairFinish}" + ("" if shadow else "no_shadow") + "}\n")
    rows = np.concatenate([
        np.concatenate([points[:, idx], radius[:, idx, None]], axis=2).reshape(n, -1),
        unit,
        np.concatenate([along[..., None], colors], axis=2).reshape(n, -1),
        length[:, None],
        root,
    ], axis=1)
    step = max(1, 8192 * 11 // rows.shape[1])
    for i in range(0, len(rows), step):
        block = rows[i:i + step]
        f.write(((fmt * len(block)) % tuple(block.ravel().tolist())).encode())
