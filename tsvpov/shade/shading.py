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
that reaches the sample) the shadow multiplies each light's own terms instead, and §4.2's
depth shadow, which says how deep in the hair a sample lies, darkens the ambient term:
``base · ambient · shadow + Σ V_l · (base · diffuse_l + specular_l) · light_l``.

``fibre`` is a Marschner-style fibre model (:func:`fibre`), for hair that is not the
paper's: a primary reflection shifted towards the root, a secondary one tinted by the
hair's absorption, and transmission through it, plus a diffuse term for the light that
scatters among many fibres.
"""

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.util.constants import TINY_LENGTH
from tsvpov.util.progress import counter
from tsvpov.util.threads import in_parallel

#: ``kajiya-kay``: §4.3, computed here and baked into the colours. ``fibre``: the
#: Marschner-style fibre model, baked likewise. ``povray``: the base colour darkened by the
#: TSV shadow, lit by POV-Ray's own lights, shadows and finish.
SHADING_MODES = ("kajiya-kay", "fibre", "povray")
#: Modes whose colours carry the lighting.
BAKED = ("kajiya-kay", "fibre")


@dataclass(frozen=True)
class Light:
    """A point light: ``position`` (3,) world units, ``color`` (3,) linear RGB."""

    position: tuple[float, float, float]
    color: tuple[float, float, float]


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
    """

    rgb: NDArray[np.float64]
    baked: bool


def shade(points: ArrayLike, base: ArrayLike, shadow: ArrayLike, mode: str, *, eye: ArrayLike,
          lights: Sequence[Light], constants: ShadingConstants, fibre_constants: "FibreConstants | None" = None,
          visible: NDArray[np.float64] | None = None,
          progress: Callable[[int, int], object] | None = None) -> StrandColors:
    """The shading stage: colours per strand sample in one of :data:`SHADING_MODES`.

    Parameters are those of :func:`kajiya_kay` and :func:`fibre`; ``visible`` (n, K,
    lights) is the light-aware shadow, or None for §4.2's alone. ``povray`` uses only
    ``base`` and ``shadow``: POV-Ray traces its own shadows. ``progress(done, total)``, if
    given, is told the strands shaded as each block of them is.

    Returns
    -------
    StrandColors
    """
    if mode == "kajiya-kay":
        rgb = kajiya_kay(points, base, shadow, eye=eye, lights=lights, constants=constants, visible=visible,
                         progress=progress)
    elif mode == "fibre":
        rgb = fibre(points, base, shadow, eye=eye, lights=lights, constants=fibre_constants or FibreConstants(),
                    visible=visible, progress=progress)
    elif mode == "povray":
        rgb = _per_sample(base) * np.asarray(shadow, dtype=np.float64)[..., None]
    else:
        raise ValueError(f"shading mode must be one of {SHADING_MODES}, not {mode!r}")
    return StrandColors(np.clip(rgb, 0.0, 1.0), baked=mode in BAKED)


def tangents(points: NDArray[np.floating]) -> NDArray[np.floating]:
    """Unit tangents along strands : (n, K, 3) → (n, K, 3), central differences inside."""
    d = np.gradient(points, axis=1) if points.shape[1] > 1 else np.zeros_like(points)
    length = np.linalg.norm(d, axis=-1, keepdims=True)
    return np.divide(d, length, out=np.zeros_like(d), where=length > 0)


def kajiya_kay(points: ArrayLike, base: ArrayLike, shadow: ArrayLike, *, eye: ArrayLike, lights: Sequence[Light],
               constants: ShadingConstants, visible: NDArray[np.float64] | None = None,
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
                                      None if visible is None else visible[rows])
        done(len(out[rows]))

    in_parallel(block, range(0, points.shape[0], step))
    return out


#: Strand samples shaded at once by Kajiya-Kay: the block's temporaries stay in cache.
SHADING_BLOCK = 1 << 16


def _kajiya_kay_block(points, base, shadow, eye, lights, constants, visible):
    t = tangents(points)
    e = _unit(np.asarray(eye, dtype=np.float64) - points)
    te = np.einsum("nkd,nkd->nk", t, e)
    sin_te = np.sqrt(np.clip(1.0 - te * te, 0.0, 1.0))
    diffuse = np.zeros(points.shape)
    specular = np.zeros(points.shape)
    for i, light in enumerate(lights):  # a loop over lights, not over samples
        l = _unit(np.asarray(light.position, dtype=np.float64) - points)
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
        return _per_sample(base) * (constants.ambient * shadow + diffuse) + specular
    rgb = _per_sample(base) * (constants.ambient + diffuse) + specular
    rgb *= shadow
    return rgb


@dataclass(frozen=True)
class FibreConstants:
    """Constants of the fibre model (the ``[render.fibre]`` table; see :func:`fibre`).

    Attributes
    ----------
    ambient, diffuse : float
        The ambient term and the diffuse term (light scattered among many fibres), both
        times the base colour.
    specular : float
        Scale of the three lobes of light scattered once by a fibre.
    shift : float
        ``α``, degrees: the tilt of the cuticle scales. The primary reflection peaks ``α``
        towards the root, the transmission ``α/2`` and the secondary reflection ``3α/2``
        towards the tip (Marschner et al. 2003).
    roughness : float
        ``β``, degrees: the longitudinal width of the primary reflection; ``β/2`` for the
        transmission and ``2β`` for the secondary reflection.
    azimuthal : float
        ``βn`` in (0, 1]: the azimuthal roughness, which widens the transmission lobe and
        sets how a colour maps to an absorption (Chiang et al. 2016).
    ior : float
        Index of refraction of the fibre (keratin: 1.55).
    """

    ambient: float = 0.12
    diffuse: float = 0.55
    specular: float = 3.0
    shift: float = 5.0
    roughness: float = 8.0
    azimuthal: float = 0.3
    ior: float = 1.55


#: Absorption per unit of eumelanin and of pheomelanin, per fibre radius (d'Eon et al. 2011).
EUMELANIN = np.array([0.419, 0.697, 1.37])
PHEOMELANIN = np.array([0.187, 0.4, 1.05])


def _colour_scale(beta_n):
    """Chiang et al. 2016, eq. 9: the colour ``c`` of a fibre of absorption ``σa`` under
    multiple scattering is ``exp(−√σa · D(βn))``."""
    b = beta_n
    return 5.969 - 0.215 * b + 2.532 * b ** 2 - 10.73 * b ** 3 + 5.574 * b ** 4 + 0.245 * b ** 5


def absorption(color: ArrayLike, beta_n: float = FibreConstants.azimuthal) -> NDArray[np.float64]:
    """The absorption ``σa`` (per fibre radius) that gives a fibre of colour ``color``
    (linear RGB, ``(…, 3)``) : (…, 3) float64, ≥ 0."""
    c = np.clip(np.asarray(color, dtype=np.float64), 1e-4, 1.0)
    return (np.log(c) / _colour_scale(beta_n)) ** 2


def melanin_color(eumelanin: float, pheomelanin: float = 0.0,
                  beta_n: float = FibreConstants.azimuthal) -> NDArray[np.float64]:
    """The colour of hair of these melanin concentrations: one number from blonde (about
    0.3) through brown (1.3) to black (8) : (3,) linear RGB."""
    sigma = eumelanin * EUMELANIN + pheomelanin * PHEOMELANIN
    return np.exp(-np.sqrt(sigma) * _colour_scale(beta_n))


def fibre_lobes(t: NDArray[np.floating], wi: NDArray[np.floating], wo: NDArray[np.floating], sigma_a: ArrayLike,
                constants: FibreConstants) -> tuple[NDArray[np.floating], NDArray[np.floating], NDArray[np.floating]]:
    """The three single-scattering lobes of a fibre, Marschner-style : R, TT, TRT, each
    ``(…, 3)``.

    ``t`` is the unit tangent, ``wi`` the unit direction to the light, ``wo`` to the eye
    (``(…, 3)``), ``sigma_a`` the absorption (``(…, 3)``). With ``θ = asin(T·ω)`` the
    angle out of the normal plane, ``θh = (θi + θo)/2``, ``θd = (θo − θi)/2``, ``φ`` the
    angle between ``wi`` and ``wo`` about ``T``, ``g(x; s)`` the unit Gaussian of width
    ``s``, ``F`` Schlick's Fresnel and ``θt`` the refracted angle (``sin θt = sin θd / η``):

    * R   = g(θh + α; β)     · ¼ cos(φ/2) · F(√(½ + ½ wi·wo))                 / cos²θd
    * TT  = g(θh − α/2; β/2) · (1 − F(cos θd))² · e^(−2σa/cos θt) · g(π − |φ|; βn) / cos²θd
    * TRT = g(θh − 3α/2; 2β) · (1 − F(cos θd))² F(cos θd) · e^(−4σa/cos θt) · ¼ cos(φ/2) / cos²θd
    """
    alpha, beta = math.radians(constants.shift), math.radians(constants.roughness)  # Python floats: keep the dtype
    ti = np.clip(np.einsum("...d,...d->...", t, wi), -1.0, 1.0)
    to = np.clip(np.einsum("...d,...d->...", t, wo), -1.0, 1.0)
    theta_i, theta_o = np.arcsin(ti), np.arcsin(to)
    theta_h, theta_d = 0.5 * (theta_i + theta_o), 0.5 * (theta_o - theta_i)
    pi, po = wi - ti[..., None] * t, wo - to[..., None] * t
    norm = np.linalg.norm(pi, axis=-1) * np.linalg.norm(po, axis=-1)
    cos_phi = np.divide(np.einsum("...d,...d->...", pi, po), norm, out=np.ones_like(norm), where=norm > 1e-12)
    phi = np.arccos(np.clip(cos_phi, -1.0, 1.0))  # in [0, π]
    cos_d = np.maximum(np.cos(theta_d), 1e-3)
    eta = constants.ior
    f0 = ((eta - 1.0) / (eta + 1.0)) ** 2

    def fresnel(c):
        return f0 + (1.0 - f0) * (1.0 - np.clip(c, 0.0, 1.0)) ** 5

    def gauss(x, width):
        return np.exp(-0.5 * (x / width) ** 2) / (width * math.sqrt(2.0 * math.pi))

    cos_t = np.sqrt(np.maximum(1.0 - (np.sin(theta_d) / eta) ** 2, 1e-6))
    half = np.cos(0.5 * phi)
    f_d = fresnel(cos_d)
    sigma = np.asarray(sigma_a)
    through = (1.0 - f_d) ** 2
    norm2 = 1.0 / (cos_d * cos_d)
    r = gauss(theta_h + alpha, beta) * 0.25 * half * fresnel(np.sqrt(0.5 + 0.5 * np.einsum("...d,...d->...", wi, wo)))
    tt = gauss(theta_h - 0.5 * alpha, 0.5 * beta) * through * gauss(math.pi - phi, constants.azimuthal)
    trt = gauss(theta_h - 1.5 * alpha, 2.0 * beta) * through * f_d * 0.25 * half
    r = np.repeat((r * norm2)[..., None], 3, axis=-1)
    tt = (tt * norm2)[..., None] * np.exp(-2.0 * sigma / cos_t[..., None])
    trt = (trt * norm2)[..., None] * np.exp(-4.0 * sigma / cos_t[..., None])
    return r, tt, trt


def fibre(points: ArrayLike, base: ArrayLike, shadow: ArrayLike, *, eye: ArrayLike, lights: Sequence[Light],
          constants: FibreConstants, visible: NDArray[np.float64] | None = None,
          progress: Callable[[int, int], object] | None = None) -> NDArray[np.float64]:
    """Shaded colour of every strand sample under the fibre model : (n, K, 3), not clipped.

    ``base · (ambient · shadow + Σ V_l · diffuse · cos θi · light_l)
    + Σ V_l · specular · cos θi · (R + TT + TRT) · light_l``, the lobes of
    :func:`fibre_lobes` with the absorption of each sample's base colour
    (:func:`absorption`). Without ``visible`` the shadow multiplies everything, as in
    :func:`kajiya_kay`. ``progress(done, total)`` is told the strands shaded as each block is.
    """
    points = np.asarray(points, dtype=np.float64)
    base = np.broadcast_to(_per_sample(base), points.shape)
    shadow = np.asarray(shadow, dtype=np.float64)
    out = np.empty(points.shape)
    # in single precision and in blocks of strands: the lobes' transcendentals dominate, and
    # their temporaries stay small enough to be reused from cache
    step = max(1, FIBRE_BLOCK // max(points.shape[1], 1))
    done = counter(progress, points.shape[0])

    def block(a):  # blocks are independent: shaded side by side
        rows = slice(a, a + step)
        out[rows] = _fibre_block(points[rows].astype(np.float32), base[rows].astype(np.float32),
                                 shadow[rows].astype(np.float32), eye, lights, constants,
                                 None if visible is None else visible[rows].astype(np.float32))
        done(len(out[rows]))

    in_parallel(block, range(0, points.shape[0], step))
    return out


#: Strand samples shaded at once by the fibre model.
FIBRE_BLOCK = 1 << 16


def _fibre_block(points, base, shadow, eye, lights, constants, visible):
    t = tangents(points)
    wo = _unit(np.asarray(eye, dtype=np.float32) - points)
    sigma = absorption(base, constants.azimuthal).astype(np.float32)
    diffuse = np.zeros(points.shape, dtype=np.float32)
    specular = np.zeros(points.shape, dtype=np.float32)
    for i, light in enumerate(lights):  # a loop over lights, not over samples
        wi = _unit(np.asarray(light.position, dtype=np.float32) - points)
        cos_i = np.sqrt(np.clip(1.0 - np.einsum("nkd,nkd->nk", t, wi) ** 2, 0.0, 1.0))[..., None]
        color = np.asarray(light.color, dtype=np.float32) * cos_i
        if visible is not None:
            color = visible[..., i, None] * color
        r, tt, trt = fibre_lobes(t, wi, wo, sigma, constants)
        diffuse += np.float32(constants.diffuse) * color
        specular += np.float32(constants.specular) * (r + tt + trt) * color
    shadow = shadow[..., None]
    if visible is not None:
        return base * (np.float32(constants.ambient) * shadow + diffuse) + specular
    return (base * (np.float32(constants.ambient) + diffuse) + specular) * shadow


def _per_sample(base):
    """Base colours broadcastable against (n, K, 3): one per strand or one per sample."""
    base = np.asarray(base, dtype=np.float64)
    return base[:, None, :] if base.ndim == 2 else base


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), TINY_LENGTH)
