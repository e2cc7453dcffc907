"""Groom metrics: numbers, from the particles, that say what combing did.

All are per patch, from the normalised particles before (``stu_initial``) and after
(``stu``) combing; docs/cli.md ("stats") defines each:

``density``
    Particles across s in ``bins`` columns at a few t layers, relative to the mean column
    (1 = average).
``partings``, ``parting_width``
    In the outer half of the shell (``u ≥ ½``, the hair one sees), a parting is a run of
    adjacent near-empty columns (fewer than ``empty`` × the mean) across s; their number per
    t layer and mean width in s, averaged over the layers.
``clumpiness``
    The coefficient of variation (standard deviation / mean) of the TSV's cell counts:
    0 for perfectly even hair, growing as combing gathers hair into locks.
``moved``
    The fraction of particles the comb moved (changed in s or u).
``u_moved``, ``u_unmoved``
    Mean depth u of moved and of unmoved particles: combed hair should lie on top.
``layers_initial``, ``layers``
    The share of particles in each u-layer of cells, innermost first, before and after
    combing: §3.4's swaps keep them.
``inside_head``
    The fraction of strand samples inside the head mesh (hairstyles only, not a ``.npz``).
``root_to_scalp``
    The largest distance from a strand's root to the head under it, along the shell's
    normal (hairstyles only): about 0.15 for the paper's roots on ``U1``, under 0.01 for
    ``root = "scalp"``.
``tip_spread``
    How far apart the strands' tips lie along the hair: the 95th minus the 5th percentile
    of where strands end, as a fraction of the shell's length (0: a blunt cut on ``U2``).

:func:`patch_summaries` is the shorter account ``tsvpov build`` prints after a build.
"""

from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass, replace
from typing import Any, TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.geometry.head import inside, Mesh
from tsvpov.model.build import build, Groom
from tsvpov.model.hug import patch_shell
from tsvpov.model.rooting import scalp_under_roots
from tsvpov.model.shell import Grid, outward_fraction

if TYPE_CHECKING:
    from tsvpov.style.hairstyle import Hairstyle, Patch  # a later stage: named in annotations only

#: Columns across s per cell of the grid, for the density profile and partings.
COLUMNS_PER_CELL = 16
#: A column with fewer than this fraction of the mean is near-empty (part of a parting).
EMPTY = 0.25
#: t layers at which the density profile is reported.
PROFILE_LAYERS = 4


@dataclass(frozen=True)
class PatchMetrics:
    name: str
    hairs: int
    partings: float
    parting_width: float
    clumpiness: float
    clumpiness_initial: float
    moved: float
    u_moved: float
    u_unmoved: float
    profile_t: tuple[float, ...]
    density: tuple[tuple[float, ...], ...]  # per profile layer, a tuple of column densities
    tip_spread: float = 0.0
    layers_initial: tuple[float, ...] = ()
    layers: tuple[float, ...] = ()
    inside_head: float | None = None
    root_to_scalp: float | None = None

    def as_dict(self) -> dict[str, Any]:
        """The metrics by name, for JSON: a distance not measured (inf, the shell's normals
        missing the head) is None, as JSON has no infinity."""
        out = asdict(self)
        if out["root_to_scalp"] is not None and not np.isfinite(out["root_to_scalp"]):
            out["root_to_scalp"] = None
        return out

    def density_per_cell(self) -> tuple[tuple[float, ...], ...]:
        """The density profile with one value per grid column of s (the mean of its
        :data:`COLUMNS_PER_CELL` sub-columns) : tuple of tuples, per profile layer."""
        return tuple(tuple(float(x) for x in np.asarray(row).reshape(-1, COLUMNS_PER_CELL).mean(axis=1))
                     for row in self.density)


def column_counts(stu: NDArray[np.float64], bins: int, *, outer: bool = False) -> NDArray[np.float64]:
    """Particles per s column in each t layer : (M, bins) float64.

    ``stu`` : (n, M, 3); with ``outer``, only particles with ``u ≥ ½``.
    """
    n, M, _ = stu.shape
    s = np.minimum((stu[..., 0] * bins).astype(np.intp), bins - 1)
    weight = (stu[..., 2] >= 0.5).astype(np.float64) if outer else np.ones((n, M))
    layer = np.broadcast_to(np.arange(M), (n, M))
    counts = np.zeros((M, bins))
    np.add.at(counts, (layer.ravel(), s.ravel()), weight.ravel())
    return counts


def partings(counts: NDArray[np.float64], empty: float = EMPTY) -> tuple[float, float]:
    """Mean number of partings per layer and their mean width (in columns).

    ``counts`` : (layers, bins). A parting is a maximal run of columns below ``empty`` × the
    layer's mean column.
    """
    low = counts < empty * counts.mean(axis=1, keepdims=True)
    # Runs of True along each row: starts where a low column follows a high one.
    padded = np.pad(low, ((0, 0), (1, 1)))
    edges = np.diff(padded.astype(np.int8), axis=1)
    runs = (edges == 1).sum()
    if runs == 0:
        return 0.0, 0.0
    width = low.sum() / runs
    return runs / counts.shape[0], float(width)


def patch_metrics(name: str, initial: NDArray[np.float64], stu: NDArray[np.float64], resolution: Sequence[int],
                  length: NDArray[np.float64] | None = None) -> PatchMetrics:
    """Metrics of one patch; ``initial`` and ``stu`` : (n, M, 3); ``length`` (n,) where
    each strand ends (:attr:`Groom.length`), all 1 when None."""
    grid = Grid(*resolution)
    bins = COLUMNS_PER_CELL * grid.L
    outer = column_counts(stu, bins, outer=True)
    count, width = partings(outer)
    cells = grid.counts(stu).astype(np.float64)
    cells0 = grid.counts(initial).astype(np.float64)
    moved, u_moved, u_unmoved = moved_depths(initial, stu)
    all_counts = column_counts(stu, bins)
    layers = np.unique(np.linspace(0, stu.shape[1] - 1, PROFILE_LAYERS).round().astype(int))
    density = all_counts[layers] / all_counts[layers].mean(axis=1, keepdims=True)
    return PatchMetrics(
        name=name,
        hairs=stu.shape[0],
        partings=float(count),
        parting_width=float(width / bins),
        clumpiness=float(cells.std() / cells.mean()),
        clumpiness_initial=float(cells0.std() / cells0.mean()),
        moved=float(moved.mean()),
        u_moved=u_moved,
        u_unmoved=u_unmoved,
        profile_t=tuple(float(t) for t in stu[0, layers, 1]),
        density=tuple(tuple(float(x) for x in row) for row in density),
        tip_spread=0.0 if length is None else float(np.percentile(length, 95) - np.percentile(length, 5)),
        layers_initial=_layer_shares(grid, initial),
        layers=_layer_shares(grid, stu),
    )


def _layer_shares(grid, stu):
    counts = np.bincount(grid.cells(stu)[..., 2].ravel(), minlength=grid.N)
    return tuple(float(x) for x in counts / max(1, counts.sum()))


def moved_depths(initial: NDArray[np.float64], stu: NDArray[np.float64]) -> tuple[NDArray[np.bool_], float, float]:
    """Which particles the comb moved (in s or u), and the mean u of moved and unmoved ones.

    Returns
    -------
    moved : (n, M) bool
    u_moved, u_unmoved : float
        NaN where there is no such particle.
    """
    moved = np.any(stu[..., [0, 2]] != initial[..., [0, 2]], axis=-1)
    u = stu[..., 2]
    return (moved, float(u[moved].mean()) if moved.any() else float("nan"),
            float(u[~moved].mean()) if (~moved).any() else float("nan"))


@dataclass(frozen=True)
class PatchSummary:
    """What ``tsvpov build`` reports of one patch.

    Attributes
    ----------
    name : str
    hairs, passes : int
        Strands, and comb passes in the file.
    combed : float
        Fraction of strands that at least one pass moved.
    u_moved, u_unmoved : float
        Mean depth u of moved and unmoved particles (§3.4: moved hair lies on top).
    shadow : (float, float, float)
        Minimum, maximum and mean attenuation of the patch's strand samples.
    outward : float
        Fraction of the patch's normals that point away from the hairstyle's centre.
    """

    name: str
    hairs: int
    passes: int
    combed: float
    u_moved: float
    u_unmoved: float
    shadow: tuple[float, float, float]
    outward: float


#: A patch with more of its strand samples inside the head than this is warned about.
INSIDE_WARNING = 0.005


def inside_head(groom: Groom, mesh: Mesh, strands: int | None = None) -> list[float]:
    """The fraction of each patch's strand samples inside the head mesh : list of float.

    With ``strands``, an estimate from about that many of them: every k-th strand of each
    patch, its first included, so that no patch goes unread.
    """
    rows = np.arange(groom.n_strands)
    if strands is not None:
        k = max(1, groom.n_strands // max(strands, 1))
        # each strand's place among its patch's (a patch's strands need not be together)
        order = np.argsort(groom.patch, kind="stable")
        sorted_patch = groom.patch[order]
        starts = np.searchsorted(sorted_patch, sorted_patch, side="left")
        rows = np.sort(order[(np.arange(len(order)) - starts) % k == 0])
    hit, patch = inside(mesh, groom.points[rows]), groom.patch[rows]
    return [float(hit[patch == i].mean()) if np.any(patch == i) else 0.0 for i in range(len(groom.patch_names))]


def root_to_scalp(groom: Groom, patches: Sequence["Patch"], mesh: Mesh) -> list[float]:
    """:attr:`PatchMetrics.root_to_scalp` of every patch : list of float (inf where the
    shell's normal lines miss the head)."""

    out = []
    for i, patch in enumerate(patches):
        rows = groom.patch == i
        s, scalp, _, missed = scalp_under_roots(patch_shell(patch, mesh), mesh)
        if missed.any() or not rows.any():
            out.append(float("inf") if missed.any() else 0.0)
            continue
        under = np.stack([np.interp(groom.stu[rows, 0, 0], s, scalp[:, k]) for k in range(3)], axis=1)
        out.append(float(np.linalg.norm(groom.points[rows, 0] - under, axis=1).max()))
    return out


def quick_inside_head(style: "Hairstyle", mesh: Mesh, hairs: int = 300) -> list[float]:
    """:func:`inside_head` of ``style``'s uncombed strands, ``hairs`` a patch: an estimate
    before any work (for ``check`` and ``build``), which builds those strands: about a
    second for the bundled haircuts, their shells hugging the head."""
    few = style.with_overrides(hairs=min(style.hairs, hairs * len(style.patches)))
    # as few free hairs too: 640,000 of them would otherwise all be built for an estimate
    few = replace(few, patches=tuple(replace(p, combs=(), free_hairs=min(p.free_hairs, hairs)) for p in few.patches))
    return inside_head(build(few, head=mesh), mesh)


def patch_summaries(groom: Groom, patches: Sequence["Patch"], center: ArrayLike) -> list[PatchSummary]:
    """A :class:`PatchSummary` per patch of a built groom and its hairstyle's patches."""
    out = []
    for i, p in enumerate(patches):
        rows = groom.patch == i
        _, u_moved, u_unmoved = moved_depths(groom.stu_initial[rows], groom.stu[rows])
        lit = groom.shadow[rows]
        out.append(PatchSummary(p.name, int(rows.sum()), len(p.combs), float(np.mean(groom.combed[rows] > 0)),
                                u_moved, u_unmoved, (float(lit.min()), float(lit.max()), float(lit.mean())),
                                outward_fraction(p.shell, center)))
    return out


def groom_metrics(stu_initial: NDArray[np.float64], stu: NDArray[np.float64], patch: NDArray[np.integer],
                  patch_names: Sequence[str], resolution: Iterable[int],
                  length: NDArray[np.float64] | None = None) -> list[PatchMetrics]:
    """Metrics of every patch of a groom (the arrays of a ``.npz`` from ``tsvpov build``)."""
    return [patch_metrics(name, stu_initial[patch == i], stu[patch == i], tuple(int(r) for r in resolution),
                          None if length is None else length[patch == i])
            for i, name in enumerate(patch_names)]
