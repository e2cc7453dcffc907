"""§4.3: local illumination of hair strands — the paper's Kajiya-Kay, or a fibre model —
multiplied by the shadow.

Each sample of a strand (docs/paper-notes.md, note 18) is shaded from its tangent ``T``, the direction ``L`` to each light
and ``E`` to the eye (Kajiya & Kay 1989, the paper's reference [4]):

* diffuse  ``kd · sin(T, L)`` — a thin cylinder lit from ``L``, integrated over its girth;
* specular ``ks · max(0, sin(T,L)·sin(T,E) − (T·L)(T·E))^p`` — the cosine of the angle
  between ``E`` and the cone of mirror directions around ``T`` (which makes
  ``T·R = −T·L`` with ``L`` pointing *to* the light).

The colour of a sample is ``shadow · (base · (ambient + Σ diffuse·light) + Σ specular·light)``
(§4.3: "the shading value is multiplied by the shadow value").

With a light-aware shadow (:mod:`tsvpov.shade.shadowmap`: the fraction ``V_l`` of each light
that reaches the sample) the shadow multiplies each light's own terms instead, and the share
of the sky the sample sees (:mod:`tsvpov.shade.sky`) darkens the ambient term:
``base · ambient · sky + Σ V_l · (base · diffuse_l + specular_l) · light_l``.

``fibre`` is an energy-conserving fibre model (:mod:`tsvpov.shade.fibre`), for hair that
is not the paper's: a primary reflection shifted towards the root, transmission through
the fibre and a secondary reflection tinted by the hair's absorption, and the light that
scatters among many fibres.
"""

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.shade.fibre import FibreConstants, fibre
from tsvpov.shade.lights import Light, per_sample, tangents, towards
from tsvpov.shade.shadowmap import LightPaths
from tsvpov.shade.sky import Sky
from tsvpov.shade.skin import SkinShadow
from tsvpov.util.progress import counter
from tsvpov.util.threads import in_parallel

#: ``kajiya-kay``: §4.3, computed here and baked into the colours. ``fibre``: the
#: fibre model, baked likewise. ``povray``: the base colour darkened by the
#: TSV shadow, lit by POV-Ray's own lights, shadows and finish.
SHADING_MODES = ("kajiya-kay", "fibre", "povray")
#: Modes whose colours carry the lighting.
BAKED = ("kajiya-kay", "fibre")


@dataclass(frozen=True)
class ShadingConstants:
    """Kajiya-Kay constants."""

    ambient: float = 0.12
    diffuse: float = 0.8
    specular: float = 0.35
    exponent: float = 40.0


@dataclass(frozen=True)
class StrandColors:
    """The colour of every strand sample, as the scene writer needs it.

    Attributes
    ----------
    rgb : (n, K, 3) float64
        Linear RGB in ``[0, 1]``.
    baked : bool
        True when the lighting is in ``rgb`` (POV-Ray must add nothing: an emission-only
        finish); False when POV-Ray's lights and finish are to light it.
    on_skin : SkinShadow or None
        The hair's shadow on the head, from the light maps (:mod:`tsvpov.shade.skin`); None
        when POV-Ray is to shadow the head with the hair.
    """

    rgb: NDArray[np.float64]
    baked: bool
    on_skin: SkinShadow | None = None


def shade(points: ArrayLike, base: ArrayLike, shadow: ArrayLike, mode: str, *, eye: ArrayLike,
          lights: Sequence[Light], constants: ShadingConstants, fibre_constants: FibreConstants | None = None,
          paths: LightPaths | None = None, sky: Sky | None = None, hair_opacity: float = 0.05,
          skin: ArrayLike = (0.0, 0.0, 0.0), seed: int = 0, tone: str = "clip",
          progress: Callable[[int, int], object] | None = None) -> StrandColors:
    """The shading stage: colours per strand sample in one of :data:`SHADING_MODES`.

    Parameters are those of :func:`kajiya_kay` and :func:`~tsvpov.shade.fibre.fibre`;
    ``paths`` (the hair and head towards each light) and ``sky`` (n, K, C) are the
    light-aware shadow, or None for §4.2's alone; Kajiya-Kay's hairs each stop
    ``hair_opacity`` of the light that crosses them. ``povray`` uses only ``base`` and
    ``shadow``: POV-Ray traces its own shadows. ``tone`` (:data:`TONES`) says how colours
    brighter than 1 are brought into range. ``progress(done, total)``, if given, is told
    the strands shaded as each block of them is.

    Returns
    -------
    StrandColors
    """
    if mode == "kajiya-kay":
        visible = None if paths is None else paths.through(hair_opacity)
        rgb = kajiya_kay(points, base, shadow, eye=eye, lights=lights, constants=constants, visible=visible,
                         sky=None if sky is None else sky.seen, progress=progress)
    elif mode == "fibre":
        rgb = fibre(points, base, shadow, eye=eye, lights=lights, constants=fibre_constants or FibreConstants(),
                    paths=paths, sky=sky, skin=skin, seed=seed, progress=progress)
    elif mode == "povray":
        rgb = per_sample(base) * np.asarray(shadow, dtype=np.float64)[..., None]
    else:
        raise ValueError(f"shading mode must be one of {SHADING_MODES}, not {mode!r}")
    return StrandColors(tone_map(rgb, tone), baked=mode in BAKED)


#: ``clip``: each channel above 1 is cut to 1 (the paper's look, and the default). ``soft``:
#: colours whose brightest channel passes :data:`KNEE` are rolled off smoothly towards
#: :data:`SHOULDER`, keeping their hue, so that a highlight stays the hair's colour instead
#: of a flat white.
TONES = ("clip", "soft")
#: Where ``soft`` starts to compress, and what it approaches and never reaches.
KNEE = 0.8
SHOULDER = 0.98


def tone_map(rgb: ArrayLike, tone: str = "clip") -> NDArray[np.float64]:
    """Colours brought into [0, 1] by a tone curve of :data:`TONES` : same shape, float64.

    ``soft`` maps the brightest channel ``m`` above the knee ``k`` to
    ``k + (w − k) · (1 − exp(−(m − k) / (w − k)))``, ``w`` the :data:`SHOULDER` — the same
    slope at the knee, never reaching ``w`` — and scales the colour by the same factor.
    """
    rgb = np.maximum(np.asarray(rgb, dtype=np.float64), 0.0)
    if tone == "clip":
        return np.minimum(rgb, 1.0)
    if tone != "soft":
        raise ValueError(f"tone must be one of {TONES}, not {tone!r}")
    m = rgb.max(axis=-1, keepdims=True)
    over = m > KNEE
    rolled = KNEE + (SHOULDER - KNEE) * -np.expm1(-(m - KNEE) / (SHOULDER - KNEE))
    scale = np.divide(rolled, m, out=np.ones_like(m), where=over)
    return np.minimum(rgb * scale, 1.0)


def kajiya_kay(points: ArrayLike, base: ArrayLike, shadow: ArrayLike, *, eye: ArrayLike, lights: Sequence[Light],
               constants: ShadingConstants, visible: NDArray[np.float64] | None = None,
               sky: NDArray[np.float32] | None = None,
               progress: Callable[[int, int], object] | None = None) -> NDArray[np.float64]:
    """Shaded colour of every strand sample, in blocks of strands shaded side by side (each
    sample's colour depends only on its own strand: the blocks give the same bytes as one).

    Parameters
    ----------
    points : (n, K, 3) float64
        World-space strand samples.
    base : (n, 3) or (n, K, 3) float64
        Base colour per strand, or per sample (a root-to-tip gradient).
    shadow : (n, K) float64
        §4.2 attenuation per sample, in [0, 1].
    eye : (3,) float
        Camera position.
    lights : sequence of Light
    constants : ShadingConstants
    visible : (n, K, lights) float64 or None
        The light-aware shadow; None: ``shadow`` multiplies everything (the paper).
    sky : (n, K, 1 or 3) or None
        With ``visible``: the share of the sky each sample sees, which darkens the ambient
        term in place of ``shadow``.
    progress : callable(done, total) or None
        Told the strands shaded as each block is.

    Returns
    -------
    (n, K, 3) float64, linear RGB, not clipped.
    """
    points = np.asarray(points, dtype=np.float64)
    base = np.asarray(base, dtype=np.float64)
    shadow = np.asarray(shadow, dtype=np.float64)
    out = np.empty(points.shape)
    step = max(1, SHADING_BLOCK // max(points.shape[1], 1))
    done = counter(progress, points.shape[0])

    def block(a):
        rows = slice(a, a + step)
        out[rows] = _kajiya_kay_block(points[rows], base[rows], shadow[rows], eye, lights, constants,
                                      None if visible is None else visible[rows], None if sky is None else sky[rows])
        done(len(out[rows]))

    in_parallel(block, range(0, points.shape[0], step))
    return out


#: Strand samples shaded at once by Kajiya-Kay: the block's temporaries stay in cache.
SHADING_BLOCK = 1 << 16


def _kajiya_kay_block(points, base, shadow, eye, lights, constants, visible, sky):
    t = tangents(points)
    e = towards(eye, points)
    te = np.einsum("nkd,nkd->nk", t, e)
    sin_te = np.sqrt(np.clip(1.0 - te * te, 0.0, 1.0))
    diffuse = np.zeros(points.shape)
    specular = np.zeros(points.shape)
    for i, light in enumerate(lights):  # a loop over lights, not over samples
        l = towards(light.position, points)
        tl = np.einsum("nkd,nkd->nk", t, l)
        sin_tl = np.sqrt(np.clip(1.0 - tl * tl, 0.0, 1.0))
        color = np.asarray(light.color, dtype=np.float64)
        if visible is not None:
            color = visible[..., i, None] * color
        diffuse += (constants.diffuse * sin_tl)[..., None] * color
        cone = np.maximum(sin_tl * sin_te - tl * te, 0.0)
        specular += (constants.specular * cone ** constants.exponent)[..., None] * color
    shadow = np.asarray(shadow, dtype=np.float64)[..., None]
    if visible is not None:
        hidden = shadow if sky is None else sky.astype(np.float64)
        return per_sample(base) * (constants.ambient * hidden + diffuse) + specular
    rgb = per_sample(base) * (constants.ambient + diffuse) + specular
    rgb *= shadow
    return rgb
