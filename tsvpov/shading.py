"""§4.3: Kajiya-Kay local illumination of hair strands, multiplied by the TSV shadow.

Each sample of a strand (docs/paper-notes.md, note 18) is shaded from its tangent ``T``, the direction ``L`` to each light
and ``E`` to the eye (Kajiya & Kay 1989, the paper's reference [4]):

* diffuse  ``kd · sin(T, L)`` — a thin cylinder lit from ``L``, integrated over its girth;
* specular ``ks · max(0, sin(T,L)·sin(T,E) − (T·L)(T·E))^p`` — the cosine of the angle
  between ``E`` and the cone of mirror directions around ``T`` (which makes
  ``T·R = −T·L`` with ``L`` pointing *to* the light).

The colour of a sample is ``shadow · (base · (ambient + Σ diffuse·light) + Σ specular·light)``
(§4.3: "the shading value is multiplied by the shadow value").
"""

from dataclasses import dataclass

import numpy as np

from .constants import TINY_LENGTH

#: ``kajiya-kay``: §4.3, computed here and baked into the colours. ``povray``: the base
#: colour darkened by the TSV shadow, lit by POV-Ray's own lights and finish.
SHADING_MODES = ("kajiya-kay", "povray")


@dataclass(frozen=True)
class Light:
    """A point light: ``position`` (3,) world units, ``color`` (3,) linear RGB."""

    position: tuple
    color: tuple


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

    rgb: np.ndarray
    baked: bool


def shade(points, base, shadow, mode, *, eye, lights, constants):
    """The shading stage: colours per strand sample in one of :data:`SHADING_MODES`.

    Parameters are those of :func:`kajiya_kay`; ``eye``, ``lights`` and ``constants`` are
    not used by ``povray``.

    Returns
    -------
    StrandColors
    """
    if mode == "kajiya-kay":
        rgb = kajiya_kay(points, base, shadow, eye=eye, lights=lights, constants=constants)
    elif mode == "povray":
        rgb = _per_sample(base) * np.asarray(shadow, dtype=np.float64)[..., None]
    else:
        raise ValueError(f"shading mode must be one of {SHADING_MODES}, not {mode!r}")
    return StrandColors(np.clip(rgb, 0.0, 1.0), baked=mode == "kajiya-kay")


def tangents(points):
    """Unit tangents along strands : (n, K, 3) → (n, K, 3), central differences inside."""
    d = np.gradient(points, axis=1) if points.shape[1] > 1 else np.zeros_like(points)
    length = np.linalg.norm(d, axis=-1, keepdims=True)
    return np.divide(d, length, out=np.zeros_like(d), where=length > 0)


def kajiya_kay(points, base, shadow, *, eye, lights, constants):
    """Shaded colour of every strand sample.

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

    Returns
    -------
    (n, K, 3) float64, linear RGB, not clipped.
    """
    points = np.asarray(points, dtype=np.float64)
    t = tangents(points)
    e = _unit(np.asarray(eye, dtype=np.float64) - points)
    te = np.einsum("nkd,nkd->nk", t, e)
    sin_te = np.sqrt(np.clip(1.0 - te * te, 0.0, 1.0))
    diffuse = np.zeros(points.shape)
    specular = np.zeros(points.shape)
    for light in lights:  # a loop over lights, not over samples
        l = _unit(np.asarray(light.position, dtype=np.float64) - points)
        tl = np.einsum("nkd,nkd->nk", t, l)
        sin_tl = np.sqrt(np.clip(1.0 - tl * tl, 0.0, 1.0))
        color = np.asarray(light.color, dtype=np.float64)
        diffuse += (constants.diffuse * sin_tl)[..., None] * color
        cone = np.maximum(sin_tl * sin_te - tl * te, 0.0)
        specular += (constants.specular * cone ** constants.exponent)[..., None] * color
    rgb = _per_sample(base) * (constants.ambient + diffuse) + specular
    rgb *= np.asarray(shadow, dtype=np.float64)[..., None]
    return rgb


def _per_sample(base):
    """Base colours broadcastable against (n, K, 3): one per strand or one per sample."""
    base = np.asarray(base, dtype=np.float64)
    return base[:, None, :] if base.ndim == 2 else base


def _unit(v):
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), TINY_LENGTH)
