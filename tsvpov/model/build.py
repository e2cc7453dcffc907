"""The model, end to end: hairstyle → initial hair → comb passes → strands → shadow.

Needs only NumPy: this is what ``tsvpov build`` runs.
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.geometry.head import head_mesh, Mesh
from tsvpov.model.comb import comb_particles
from tsvpov.model.hug import patch_shell
from tsvpov.model.particles import initial_strands
from tsvpov.model.reconstruct import along_strands, particle_knots, reconstruct
from tsvpov.model.rooting import (hairline_density, hairline_hairs, hairline_lie, push_out, ROOT_CLEARANCE,
                                  root_on_scalp, spread_roots)
from tsvpov.model.shadow import attenuation, particle_shadow
from tsvpov.model.shell import Grid, Shell
from tsvpov.model.variation import cut_strands, strand_ends, vary_colors, wander
from tsvpov.util.constants import (STREAM_COMB, STREAM_FREE, STREAM_HAIRLINE, STREAM_INITIAL, STREAM_SHADOW,
                                   STREAM_VARIATION)
from tsvpov.util.errors import HairstyleError
from tsvpov.util.threads import in_parallel

if TYPE_CHECKING:
    from tsvpov.style.hairstyle import Hairstyle, Patch  # a later stage: named in annotations only


@dataclass(frozen=True)
class Groom:
    """Built hair, all patches together, strands in patch order.

    Attributes
    ----------
    stu_initial, stu : (n_strands, M, 3) float64
        Normalised particles before and after combing.
    patch : (n_strands,) int32
        Index of each strand's patch.
    t : (K,) float64
        Sample parameters shared by all strands.
    points : (n_strands, K, 3) float64
        World-space strand samples, root first.
    shadow : (n_strands, K) float64
        §4.2 attenuation per sample, 1 = fully lit.
    radius : (K,) float64
        Strand radius per sample, root to tip.
    color : (n_strands, 3) float64
        Base colour per strand, at the root.
    resolution : (3,) int64
        ``(L, M, N)``.
    patch_names : tuple of str
    combed : (n_strands,) int32
        Number of comb passes that moved each strand.
    seed : int
        The seed it was built with.
    length : (n_strands,) float64
        Where each strand ends, as a fraction of its shell's length (1: on ``U2``).
    tip_color : (n_strands, 3) float64
        The colour each strand turns to towards its tip (``color`` when there is no gradient).
    tip_blend : (K,) float64
        How much of ``tip_color`` each sample has, 0 at the root.
    free : (n_strands,) bool
        The free hairs (§5; ``patch.free_hairs``): each patch's come after its TSV strands.
    thickness : (n_strands,) float64
        Each strand's radius as a share of ``radius``: below 1 for the fine hairs at a
        hairline edge, 1 elsewhere (:meth:`radii` has both together).
    """

    stu_initial: NDArray[np.float64]
    stu: NDArray[np.float64]
    patch: NDArray[np.int32]
    t: NDArray[np.float64]
    points: NDArray[np.float64]
    shadow: NDArray[np.float64]
    radius: NDArray[np.float64]
    color: NDArray[np.float64]
    resolution: NDArray[np.int64]
    patch_names: tuple[str, ...]
    combed: NDArray[np.int32]
    seed: int
    # None for the defaults below, filled in by __post_init__: a built Groom always has them
    length: NDArray[np.float64] | None = None
    tip_color: NDArray[np.float64] | None = None
    tip_blend: NDArray[np.float64] | None = None
    free: NDArray[np.bool_] | None = None
    thickness: NDArray[np.float64] | None = None

    def __post_init__(self) -> None:
        if self.length is None:
            object.__setattr__(self, "length", np.ones(self.points.shape[0]))
        if self.tip_color is None:
            object.__setattr__(self, "tip_color", self.color)
        if self.tip_blend is None:
            object.__setattr__(self, "tip_blend", np.zeros(self.t.shape))
        if self.free is None:
            object.__setattr__(self, "free", np.zeros(self.points.shape[0], dtype=bool))
        if self.thickness is None:
            object.__setattr__(self, "thickness", np.ones(self.points.shape[0]))

    def radii(self) -> NDArray[np.float64]:
        """The radius of every sample, ``thickness`` times ``radius`` : (n, K) float64 (a
        read-only broadcast of ``radius`` when every strand has its full thickness)."""
        assert self.thickness is not None  # __post_init__ filled it in
        n, K = self.points.shape[:2]
        if np.all(self.thickness == 1.0):
            return np.broadcast_to(self.radius, (n, K))
        return self.thickness[:, None] * self.radius[None, :]

    def base_colors(self) -> NDArray[np.float64]:
        """The base colour of every sample, root colour to tip colour : (n, K, 3) float64."""
        assert self.tip_color is not None and self.tip_blend is not None  # __post_init__ filled them in
        root = self.color[:, None, :]
        return root + self.tip_blend[None, :, None] * (self.tip_color - self.color)[:, None, :]

    @property
    def n_strands(self) -> int:
        return self.points.shape[0]

    def without_strands(self) -> "Groom":
        """The same groom with no strands (for figures of the surfaces alone)."""
        assert self.length is not None and self.tip_color is not None and self.free is not None  # __post_init__
        assert self.thickness is not None
        return replace(self, stu_initial=self.stu_initial[:0], stu=self.stu[:0], patch=self.patch[:0],
                       points=self.points[:0], shadow=self.shadow[:0], color=self.color[:0],
                       combed=self.combed[:0], length=self.length[:0], tip_color=self.tip_color[:0],
                       free=self.free[:0], thickness=self.thickness[:0])


def stage_rng(seed: int, *key: int) -> np.random.Generator:
    """The generator of one stage of one patch: independent of every other stage's draws."""
    return np.random.default_rng(np.random.SeedSequence(seed, spawn_key=key))


@dataclass(frozen=True)
class Combed:
    """One patch's particles: ``initial`` and ``stu`` (n, M, 3), ``combed`` (n,) passes per strand."""

    initial: NDArray[np.float64]
    stu: NDArray[np.float64]
    combed: NDArray[np.int32]


def comb_patch(patch: "Patch", index: int, hairstyle: "Hairstyle", *,
               progress: Callable[[str], object] | None = None) -> Combed:
    """§3 for one patch: the initial hair and every comb pass, in order : Combed."""
    grid = Grid(*hairstyle.resolution)
    seed = hairstyle.seed
    initial = initial_strands(patch.hairs, grid.M, rng=stage_rng(seed, index, STREAM_INITIAL),
                              form=hairstyle.look.initial)
    if patch.hairline != "none":  # fewer roots towards a hairline edge
        initial[..., 0] = hairline_density(initial[..., 0], patch.hairline, patch.hairline_band)
    stu = initial
    combed = np.zeros(patch.hairs, dtype=np.int32)
    for c, pass_ in enumerate(patch.combs):
        if progress:
            progress(f"{patch.name}: comb pass {c + 1}/{len(patch.combs)} ({pass_.teeth} teeth)")
        result = comb_particles(stu, pass_, grid, rng=stage_rng(seed, index, STREAM_COMB, c))
        stu = result.stu
        combed += result.combed.any(axis=1)
    return Combed(initial, stu, combed)


def patch_strands(shell: Shell, index: int, hairstyle: "Hairstyle",
                  stu: NDArray[np.float64]) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
    """§4.1–4.2 for one patch (its ``shell``): strands through the particles and their shadow.

    Returns
    -------
    t : (K,) float64
    points : (n, K, 3) float64
    shadow : (n, K) float64
    """
    grid = Grid(*hairstyle.resolution)
    t, points = reconstruct(stu, shell, hairstyle.look.samples_per_segment)
    phi = particle_shadow(
        stu, grid, grid.density(stu), th=hairstyle.shadow_th, noise=hairstyle.shadow_noise,
        rng=stage_rng(hairstyle.seed, index, STREAM_SHADOW),
    )
    lit = np.clip(along_strands(attenuation(phi), particle_knots(stu), t), 0.0, 1.0)
    return t, points, lit


def free_particles(patch: "Patch", index: int, hairstyle: "Hairstyle",
                   knots: NDArray[np.float64]) -> NDArray[np.float64]:
    """The particles of a patch's free hairs (docs/paper-notes.md, note 24) : (free_hairs, M, 3) float64.

    Each is at a random s (its own stream), on the outermost layer (u = 1), at the knots'
    t: the strand rebuilt through them runs along the outside of the patch's hair.
    """
    rng = stage_rng(hairstyle.seed, index, STREAM_FREE)
    s = rng.random(patch.free_hairs)
    stu = np.empty((patch.free_hairs, knots.size, 3))
    stu[..., 0] = s[:, None]
    stu[..., 1] = knots[None, :]
    stu[..., 2] = 1.0
    return stu


def _needed_head(hairstyle):
    """The head the strands need, or None: patches rooted on the scalp or hugging the head
    and ``strands.push_out`` must have one (``render.head``), and frizz and flyaways are
    kept out of it when there is one."""

    needs = [(f"patch[{i}].root", "\"scalp\" roots the hair on the head", "use root = \"surface\"")
             for i, p in enumerate(hairstyle.patches) if p.root == "scalp"]
    needs += [(f"patch[{i}].hug", "hug keeps the surface off the head", "use hug = 0")
              for i, p in enumerate(hairstyle.patches) if p.hug]
    if hairstyle.look.push_out:
        needs.append(("strands.push_out", "push_out moves hair out of the head", "use push_out = false"))
    if needs and hairstyle.render.head is None:
        key, what, instead = needs[0]
        raise HairstyleError(hairstyle.source, key, f"{what}, but render.head is \"none\"; name a head, or {instead}.")
    wanders = hairstyle.variation.frizz or hairstyle.variation.strays
    if not (needs or wanders) or hairstyle.render.head is None:
        return None
    return head_mesh(hairstyle.render.head, source=hairstyle.source)


def comb_all(hairstyle: "Hairstyle", *, progress: Callable[[str], object] | None = None) -> list[Combed]:
    """§3 for every patch : list of Combed, in patch order."""
    return in_parallel(lambda i: comb_patch(hairstyle.patches[i], i, hairstyle, progress=progress),
                       range(len(hairstyle.patches)))


def build(hairstyle: "Hairstyle", *, head: Mesh | None = None,
          progress: Callable[[str], object] | None = None) -> Groom:
    """Build every patch of a hairstyle: comb it (§3), then rebuild the strands (§4.1–4.2).

    Parameters
    ----------
    hairstyle : Hairstyle
    head : Mesh or None
        The head, for patches rooted on the scalp and to keep frizz out of; read from
        ``render.head`` when needed and none is given (a mesh file needs trimesh).
    progress : callable(str) or None
        Called with a short message as each stage starts.

    Returns
    -------
    Groom
    """
    return build_from_particles(hairstyle, comb_all(hairstyle, progress=progress), head=head, progress=progress)


def build_from_particles(hairstyle: "Hairstyle", particles: Sequence[Combed], *, head: Mesh | None = None,
                         progress: Callable[[str], object] | None = None,
                         free: Sequence[ArrayLike | None] | None = None) -> Groom:
    """§4.1–4.2 through given particles, one :class:`Combed` per patch (an animation
    frame interpolates them; Plate 2 shows the hair before combing) : Groom.

    ``head`` as for :func:`build`. ``free``: per patch, the world-space samples of its free
    hairs, (free_hairs, K, 3), as an animation's dynamics moved them (None: rebuilt through
    their particles, at rest).
    """
    if len(particles) != len(hairstyle.patches):
        raise ValueError(f"{len(particles)} sets of particles for {len(hairstyle.patches)} patches")
    if head is None:
        head = _needed_head(hairstyle)
    variation, look = hairstyle.variation, hairstyle.look

    def one(i):
        patch, c = hairstyle.patches[i], particles[i]
        if progress:
            progress(f"{patch.name}: reconstruction and shadow")
        shell = patch_shell(patch, head)
        t, points, lit = patch_strands(shell, i, hairstyle, c.stu)
        points = _rooted(patch, points, t, c.stu, shell, head)
        color = _base_colors(patch, patch.hairs)
        ends, thickness = np.ones(patch.hairs), np.ones(patch.hairs)
        if patch.hairline != "none":  # shorter, finer hairs towards a hairline edge
            ends, thickness = hairline_hairs(c.stu[:, 0, 0], patch.hairline, patch.hairline_band,
                                             stage_rng(hairstyle.seed, i, STREAM_HAIRLINE))
            points = cut_strands(points, t, ends)
        if variation.any:  # the paper's hair draws nothing here: its bytes stay the same
            rng = stage_rng(hairstyle.seed, i, STREAM_VARIATION)
            cut = strand_ends(c.stu[:, 0, 0], variation, rng)
            points = cut_strands(points, t, cut)
            ends = np.minimum(ends, cut)
            color = vary_colors(color, variation, rng)
            if variation.frizz or variation.strays:
                points = wander(points, t, variation, rng, head=head)
        free_stu = np.zeros((0,) + c.stu.shape[1:])
        if patch.free_hairs:
            free_stu = free_particles(patch, i, hairstyle, particle_knots(c.stu))
            if free is not None and free[i] is not None:
                loose = np.array(free[i], dtype=np.float64)
                if head is not None:  # the dynamics kept its chains' points out; now every sample
                    loose, _ = push_out(loose, head, ROOT_CLEARANCE + look.root_radius)
            else:
                loose = rest_free_strands(patch, shell, free_stu, head, look.samples_per_segment)
            loose_color = _base_colors(patch, patch.free_hairs)
            if variation.color or variation.hue:
                loose_color = vary_colors(loose_color, variation, stage_rng(hairstyle.seed, i, STREAM_FREE, 1))
            points = np.concatenate([points, loose])
            lit = np.concatenate([lit, np.ones(loose.shape[:2])])  # local illumination: no TSV shadow
            color = np.concatenate([color, loose_color])
            ends = np.concatenate([ends, np.ones(patch.free_hairs)])
            thickness = np.concatenate([thickness, np.ones(patch.free_hairs)])
        if look.push_out:
            points, _ = push_out(points, head, ROOT_CLEARANCE + look.root_radius)
        return (t, points, lit), color, ends, free_stu, thickness

    # patches are independent (each draws from its own streams): built side by side, kept in order
    done = in_parallel(one, range(len(hairstyle.patches)))
    parts, colors, lengths, free_stu, thickness = ([d[j] for d in done] for j in range(5))
    t = parts[0][0]
    frac = (t - t[0]) / (t[-1] - t[0]) if t.size > 1 else np.zeros_like(t)
    x = np.clip((frac - look.tip_start) / (1.0 - look.tip_start), 0.0, 1.0)
    root_tip = np.concatenate(colors)  # (n, 2, 3)
    counts = [p.hairs + p.free_hairs for p in hairstyle.patches]
    free_flag = [np.repeat([False, True], [p.hairs, p.free_hairs]) for p in hairstyle.patches]
    return Groom(
        stu_initial=np.concatenate([x for c, f in zip(particles, free_stu) for x in (c.initial, f)]),
        stu=np.concatenate([x for c, f in zip(particles, free_stu) for x in (c.stu, f)]),
        patch=np.repeat(np.arange(len(parts), dtype=np.int32), counts),
        t=t,
        points=np.concatenate([p[1] for p in parts]),
        shadow=np.concatenate([p[2] for p in parts]),
        radius=look.root_radius + frac * (look.tip_radius - look.root_radius),
        color=root_tip[:, 0],
        resolution=np.array(hairstyle.resolution, dtype=np.int64),
        patch_names=tuple(p.name for p in hairstyle.patches),
        combed=np.concatenate([x for c, f in zip(particles, free_stu)
                               for x in (c.combed, np.zeros(len(f), dtype=c.combed.dtype))]),
        seed=hairstyle.seed,
        length=np.concatenate(lengths),
        tip_color=root_tip[:, 1],
        tip_blend=x * x * (3.0 - 2.0 * x),
        free=np.concatenate(free_flag),
        thickness=np.concatenate(thickness),
    )


def rest_free_strands(patch: "Patch", shell: Shell, stu: NDArray[np.float64], head: Mesh | None,
                      samples_per_segment: int) -> NDArray[np.float64]:
    """The free hairs of a patch at rest, rebuilt through their particles ``stu`` and, for
    a patch rooted on the scalp, rooted there : (free_hairs, K, 3)."""
    t, points = reconstruct(stu, shell, samples_per_segment)
    return _rooted(patch, points, t, stu, shell, head)


def _rooted(patch, points, t, stu, shell, head):
    """A patch's strands (through particles ``stu``) moved to start on the scalp if the
    patch is rooted there (:mod:`.rooting`), else as they are : (n, K, 3)."""
    if patch.root != "scalp":
        return points
    lie = hairline_lie(stu[:, 0, 0], patch.hairline, patch.hairline_band, patch.lie)
    gap = spread_roots(stu[:, 0, 2], patch.root_gap, patch.root_spread)
    return root_on_scalp(points, t, stu[:, 0, ::2], shell, head, grow=patch.root_grow, lie=lie, gap=gap)[0]


def _base_colors(patch, count):
    """Root and tip colour of ``count`` strands of a patch : (count, 2, 3) float64."""
    return np.repeat(np.array([[patch.color, patch.tips]], dtype=np.float64), count, axis=0)
