"""Where a hairstyle's patches lie inside the head, before anything is built.

A patch is drawn by its four boundary curves (Appendix A); its shell (§2) is the
reference surface they span, offset along its normal by up to its thickness. Over a
convex head a curve drawn near the scalp can dip into it between its control points, and
the surface between curves that lie on the scalp is a chord that sinks into it
(docs/paper-notes.md, note 20). Strands rebuilt there start inside the head.

:func:`sinking` finds both, per patch: each boundary curve's samples inside the head (how
much of the curve, between which parameters, how deep), and the samples of the shell's
inner surface (``u = 0``, the one nearest the head: the surface itself, lifted where the
patch hugs the head, :mod:`tsvpov.model.hug`) inside it. ``tsvpov check`` says them in
words and ``tsvpov look`` marks them in red.
"""

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from tsvpov.geometry.head import Mesh, inside, out_of
from tsvpov.model.hug import patch_shell
from tsvpov.model.shell import Shell
from tsvpov.style.hairstyle import Hairstyle

#: Samples along each boundary curve, and across each side of a shell's surface.
CURVE_SAMPLES = 129
SURFACE_SAMPLES = 49
#: A curve or surface counts as sinking when it is deeper than this in the head (world
#: units): a root curve drawn on the scalp touches it.
SINK_TOLERANCE = 0.005
#: The boundary curves, and which side of the patch each is.
CURVES = {"u1": "the root curve (t = 0)", "u2": "the tip curve (t = 1)", "v1": "the side s = 0",
          "v2": "the side s = 1"}


@dataclass(frozen=True)
class Sunk:
    """One part of a patch inside the head.

    Attributes
    ----------
    patch : str
        The patch's name.
    part : str
        ``"u1"``, ``"u2"``, ``"v1"``, ``"v2"`` (a boundary curve) or ``"surface"`` (the
        shell's inner surface).
    share : float
        How much of it is inside: of the curve's length in its parameter, of the surface's
        (s, t) square.
    span : (float, float)
        For a curve, the first and last parameter inside; for the surface, the smallest
        and largest t.
    depth : float
        About how deep the deepest sample is (world units: how far it must move to leave).
    points : (m, 3) float64
        The samples inside, to draw.
    """

    patch: str
    part: str
    share: float
    span: tuple[float, float]
    depth: float
    points: NDArray[np.float64]

    def words(self) -> str:
        """What it is and what to do, in one sentence."""
        a, b = self.span
        if self.part == "surface":
            return (f"{self.patch}: its shell's inner surface lies inside the head over {self.share:.0%} of it "
                    f"(t {a:.2f} to {b:.2f}), up to {self.depth:.3f} deep; move the curves out, or let the "
                    "patch hug the head (hug = 0.02)")
        return (f"{self.patch}: its curve {self.part}, {CURVES[self.part]}, runs inside the head over "
                f"{self.share:.0%} of it (from {a:.2f} to {b:.2f} along it), up to {self.depth:.3f} deep; "
                "move its control points there out of the head")


def sinking(style: Hairstyle, head: Mesh, shells: Sequence[Shell] | None = None) -> list[Sunk]:
    """Every boundary curve and shell surface of ``style``'s patches that lies deeper than
    :data:`SINK_TOLERANCE` inside ``head`` : list of Sunk, patch by patch. ``shells``: the
    patches' shells as built (:func:`~tsvpov.model.hug.patch_shell`), if made already."""
    found = []
    for i, patch in enumerate(style.patches):
        surface = patch.shell.surface
        for name in CURVES:
            x = np.linspace(0.0, 1.0, CURVE_SAMPLES)
            points = getattr(surface, name)(x)
            sunk = _deeper(head, points)
            if sunk is not None:
                mask, depth = sunk
                found.append(Sunk(patch.name, name, float(mask.mean()), (float(x[mask][0]), float(x[mask][-1])),
                                  depth, points[mask]))
        shell = patch_shell(patch, head) if shells is None else shells[i]
        g = np.linspace(0.0, 1.0, SURFACE_SAMPLES)
        s = np.repeat(g[:, None], len(g), axis=1)
        points = shell.to_world(s, g, np.zeros_like(s)).reshape(-1, 3)
        sunk = _deeper(head, points)
        if sunk is not None:
            mask, depth = sunk
            t = np.broadcast_to(g, s.shape).ravel()[mask]
            found.append(Sunk(patch.name, "surface", float(mask.mean()), (float(t.min()), float(t.max())), depth,
                              points[mask]))
    return found


def _deeper(head: Mesh, points: NDArray[np.float64]) -> tuple[NDArray[np.bool_], float] | None:
    """Which ``points`` are deeper than :data:`SINK_TOLERANCE` in the head, and the deepest
    one's depth; None when none is."""
    within = inside(head, points)
    if not within.any():
        return None
    depth = np.zeros(len(points))
    depth[within] = np.linalg.norm(out_of(head, points[within], 0.0) - points[within], axis=1)
    deep = depth > SINK_TOLERANCE
    if not deep.any():
        return None
    return deep, float(depth.max())
