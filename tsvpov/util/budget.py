"""Budgets: the cost of a hairstyle, an animation and a render, estimated before any work.

A small file can ask for a great deal: four patches of ten million hairs, ten thousand comb
passes, ten thousand teeth, thousands of animation keys, an image of 8192² pixels. Each
cost below is estimated from the file and the command line alone, in ``check`` and before
any work, and a cost over its limit is refused as bad input (exit status 2) naming the key
that asks for it. The limits suit a shared machine of a few cores and 16–32 GB; people with
bigger machines raise them with ``--limit NAME=VALUE``.

=================  ============================================================  ===========
name               what is counted                                                default
=================  ============================================================  ===========
``samples``        strand samples of all patches together, free hairs included   50 000 000
                   (memory of the model)
``control_points`` control points of all boundary curves (u1, u2, v1, v2),       10 000
                   counted as written, before any curve is fitted
``comb``           particles × comb passes, summed over patches (combing time)   1 000 000 000
``teeth``          particles × teeth, summed over comb passes (tooth search)     20 000 000 000
``keys``           key hairstyles of an animation (each is combed)               1 000
``frames``         frames × (strand samples of a frame + 5 000 a patch, for      1 000 000 000
                   posing and checking it): building every frame (``check``
                   poses them all, ``animate`` and ``build`` build them)
``usd_memory``     frames × 32 bytes a strand sample (+ 24 a head vertex): a     6 GiB
                   USD stage of an animation (``build -o X.usdc``) is held in
                   memory until it is written
``dynamics``       frames × substeps × ((iterations + 1) × control points of the  10 000 000 000
                   boundary curves + 3 × free hairs' points), for ``[dynamics]``
                   (simulation time)
``scene_memory``   POV-Ray's memory, 0.82 KB a segment (0.5 KB in pieces), free  6 GiB
                   hairs included; of a still in tiles, the tiles traced at once
``pixels``         width × height of one image                                   16 777 216
=================  ============================================================  ===========
"""

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, fields, replace
from typing import TYPE_CHECKING

from tsvpov.util.errors import HairstyleError

if TYPE_CHECKING:  # later stages' types, which budgets are estimated for
    from tsvpov.anim.keys import Animation
    from tsvpov.render.options import RenderOptions
    from tsvpov.style.hairstyle import Hairstyle

#: POV-Ray's memory per emitted 2-point sphere sweep, its strand's texture shared (measured:
#: 3.2 GB for the 3.9 million segments of the long hair at 100,000 strands), and per segment
#: of ``pieces`` (0.47 KB on Plate 2; bench_scale.py).
BYTES_PER_SEGMENT = 820
BYTES_PER_PIECE_SEGMENT = 500
#: A USD animation's bytes per strand sample and frame: points, colour (3 float32 each),
#: width and shadow (1 each), all time-sampled (measured: 27 MB a frame of Plate 3's
#: 847,000 samples), and per head vertex: point and normal.
USD_BYTES_PER_SAMPLE = 32
USD_BYTES_PER_HEAD_VERTEX = 24
#: Posing and checking one patch at one frame, in strand samples of building it (3.4 ms,
#: as long as building about 5,000 samples; measured on Plate 3).
FRAME_PATCH_COST = 5_000


class BudgetError(HairstyleError):
    """A cost over its limit: bad input, exit status 2."""


@dataclass(frozen=True)
class Limits:
    """The most each cost may be (see the module docstring)."""

    samples: float = 50_000_000
    control_points: float = 10_000
    comb: float = 1_000_000_000
    teeth: float = 20_000_000_000
    keys: float = 1_000
    frames: float = 1_000_000_000
    usd_memory: float = 6 * 2**30
    dynamics: float = 10_000_000_000
    scene_memory: float = 6 * 2**30
    pixels: float = 4096 * 4096

    @classmethod
    def names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))

    def with_overrides(self, pairs: Iterable[str]) -> "Limits":
        """The limits with ``NAME=VALUE`` texts applied (``--limit``). Raises ValueError."""
        out = self
        for pair in pairs:
            name, sep, value = pair.partition("=")
            name = name.strip().replace("-", "_")
            if not sep or name not in self.names():
                raise ValueError(f"{pair!r}: give NAME=VALUE with NAME one of {', '.join(self.names())}")
            try:
                number = _number(value)
            except ValueError:
                raise ValueError(f"{pair!r}: {value.strip()!r} is not a number (such as 2e9, 8G or 100000)") from None
            out = replace(out, **{name: number})
        return out


def _number(text: str) -> float:
    text = text.strip()
    scale = {"k": 2**10, "m": 2**20, "g": 2**30, "t": 2**40}.get(text[-1:].lower(), 1)
    value = float(text[:-1] if scale != 1 else text)
    if not value >= 0 or value == float("inf"):
        raise ValueError(text)
    return value * scale


@dataclass(frozen=True)
class Cost:
    """One estimated cost: its limit's ``name``, ``value``, and the ``key`` of the file
    (or option) that asks for the most of it."""

    name: str
    value: float
    key: str


def control_point_cost(counts: Iterable[tuple[str, int]]) -> Cost:
    """The ``control_points`` cost of ``counts``, (key, number of control points) of each
    boundary curve : Cost."""
    counts = list(counts) or [("patch", 0)]
    key, _ = max(counts, key=lambda c: c[1])
    return Cost("control_points", sum(n for _, n in counts), key)


def _samples_per_strand(style: "Hairstyle") -> int:
    return (style.resolution[1] - 1) * style.look.samples_per_segment + 1


def hairstyle_costs(style: "Hairstyle") -> list[Cost]:
    """The model's costs of a hairstyle : list of Cost."""
    L, M, N = style.resolution
    K = _samples_per_strand(style)
    # free hairs are strands too (§5), rebuilt and rendered as the others
    samples = [(p.hairs + p.free_hairs) * K for p in style.patches]
    comb = [p.hairs * M * len(p.combs) for p in style.patches]
    teeth = [(i, j, p.hairs * M * c.teeth) for i, p in enumerate(style.patches) for j, c in enumerate(p.combs)]
    big = max(range(len(samples)), key=samples.__getitem__)
    busy = max(range(len(comb)), key=comb.__getitem__)
    free = style.patches[big].free_hairs > style.patches[big].hairs
    costs = [Cost("samples", sum(samples), f"patch[{big}].{'free_hairs' if free else 'hairs'}"),
             control_point_cost((f"patch[{i}].{c}", len(getattr(p.shell.surface, c).points))
                                for i, p in enumerate(style.patches) for c in ("u1", "u2", "v1", "v2")),
             Cost("comb", sum(comb), f"patch[{busy}].comb")]
    if teeth:
        i, j, _ = max(teeth, key=lambda x: x[2])
        costs.append(Cost("teeth", sum(x[2] for x in teeth), f"patch[{i}].comb[{j}].teeth"))
    return costs


def render_costs(style: "Hairstyle", options: "RenderOptions", share: float = 1.0) -> list[Cost]:
    """POV-Ray's costs of rendering a hairstyle with ``options`` : list of Cost.

    ``scene_memory`` is that of the POV-Rays that run at once, holding ``share`` of the
    whole scene together (a still in tiles: :func:`tsvpov.render.tiles.povray_share`).
    """
    L, M, N = style.resolution
    K = (M - 1) * style.look.samples_per_segment + 1
    # every segment written: --simplify leaves some out, but how many is not known before
    # the strands are built, so the estimate is the most it can be
    per_strand = {"segments": (K - 1) * BYTES_PER_SEGMENT, "pieces": (K - 1) * BYTES_PER_PIECE_SEGMENT,
                  "smooth": (M + 2) * BYTES_PER_SEGMENT}[options.strands]
    hairs = [p.hairs + p.free_hairs for p in style.patches]
    big = max(range(len(hairs)), key=hairs.__getitem__)
    free = style.patches[big].free_hairs > style.patches[big].hairs
    return [Cost("scene_memory", sum(hairs) * per_strand * share, f"patch[{big}].{'free_hairs' if free else 'hairs'}"),
            Cost("pixels", options.width * options.height, "--width and --height")]


def check(source: str, costs: Iterable[Cost], limits: Limits) -> None:
    """Refuse the first cost over its limit with :class:`BudgetError`."""
    for cost in costs:
        limit = getattr(limits, cost.name)
        if cost.value > limit:
            what = WHAT[cost.name]
            if cost.name in BYTES:
                asks, most = f"{cost.value:,.0f} bytes of {what} ({human_bytes(cost.value)})", human_bytes(limit)
            else:
                asks, most = f"{cost.value:,.0f} {what}", f"{limit:,.0f}"
            raise BudgetError(source, cost.key, f"this asks for {asks}, more than the limit of "
                                                f"{most} ('{cost.name}'). Ask for less here, or, if this "
                                                f"machine can afford it, raise the limit with "
                                                f"--limit {cost.name}=VALUE.")


#: What each cost counts, for messages.
WHAT = {"samples": "strand samples", "control_points": "control points of boundary curves",
        "comb": "particle comb steps (particles × passes)", "teeth": "tooth tests (particles × teeth)",
        "keys": "key hairstyles", "frames": "strand samples built over the frames (frames × samples a frame)",
        "usd_memory": "memory for the USD stage of every frame",
        "dynamics": "simulation steps (frames × substeps × passes × points)",
        "scene_memory": "POV-Ray memory", "pixels": "pixels"}
#: The costs counted in bytes.
BYTES = ("scene_memory", "usd_memory")


def human_bytes(n: float) -> str:
    """A byte count as people read it, in the binary units of ``--limit`` (8G is 8 GiB):
    ``1.2 GiB``, ``640 KiB``, ``12 bytes``."""
    for unit, size in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if n >= size:
            return f"{n / size:.3g} {unit}"
    return f"{n:.0f} bytes"


def shown_cost(cost: Cost, limit: float) -> str:
    """One cost against its limit, for ``check``: the value, the limit and the share."""
    if cost.name in BYTES:
        value, most = human_bytes(cost.value), human_bytes(limit)
    else:
        value, most = f"{cost.value:,.0f}", f"{limit:,.0f}"
    share = cost.value / limit if limit else float("inf") if cost.value else 0.0
    return f"cost {cost.name:14s} {value:>16} of at most {most} ({share:.1%})"


def check_hairstyle(style: "Hairstyle", limits: Limits, options: "RenderOptions | None" = None,
                    share: float = 1.0) -> None:
    """The model's budget of a hairstyle and, given render ``options``, POV-Ray's (its
    POV-Rays at once holding ``share`` of the scene, as :func:`render_costs` takes it)."""
    check(style.source, hairstyle_costs(style), limits)
    if options is not None:
        check(style.source, render_costs(style, options, share), limits)


def animation_costs(animation: "Animation", *, frames: Sequence[int] | None = None, usd: bool = False,
                    head_vertices: int = 0) -> list[Cost]:
    """The costs of an animation: its keys, its frames' work for ``frames`` (a list of
    frame numbers; None: all), with ``usd`` the memory of holding them in one USD stage
    (``head_vertices`` a frame besides the strands), and its simulation : list of Cost."""
    keys, poses = animation.keys, animation.poses
    if frames is not None:
        count, key = len(frames), "--frames"
    else:
        count = animation.last - animation.first + 1
        # the key or pose that sets the last frame is the one to move
        key = (f"key[{len(keys) - 1}].frame" if keys[-1].frame == animation.last else
               f"pose[{max(range(len(poses)), key=lambda j: poses[j].frame)}].frame")
    styles = [k.hairstyle for k in keys]
    samples = max(sum(p.hairs + p.free_hairs for p in s.patches) * _samples_per_strand(s) for s in styles)
    patches = max(len(s.patches) for s in styles)
    costs = [Cost("keys", len(keys), "key"), Cost("frames", count * (samples + patches * FRAME_PATCH_COST), key)]
    if usd:
        costs.append(Cost("usd_memory", count * (samples * USD_BYTES_PER_SAMPLE
                                                 + head_vertices * USD_BYTES_PER_HEAD_VERTEX), key))
    d = animation.dynamics
    if d is not None:
        points = sum(len(getattr(p.shell.surface, c).points) for p in styles[0].patches
                     for c in ("u1", "u2", "v1", "v2"))
        # a free hair's point: a bend pass, the sweep and the head test, each substep; the
        # simulation runs from the first frame whichever frames are asked for
        free = sum(p.free_hairs for p in styles[0].patches) * d.free_points
        every = animation.last - animation.first + 1
        costs.append(Cost("dynamics", every * d.substeps * ((d.iterations + 1) * points + 3 * free),
                          "dynamics.substeps"))
    return costs


def check_animation(animation: "Animation", limits: Limits, options: "RenderOptions | None" = None, *,
                    frames: Sequence[int] | None = None, usd: bool = False, head_vertices: int = 0) -> None:
    """The animation's budget (:func:`animation_costs`) and every key hairstyle's."""
    check(animation.source, animation_costs(animation, frames=frames, usd=usd, head_vertices=head_vertices), limits)
    for key in animation.keys:
        check_hairstyle(key.hairstyle, limits, options)
