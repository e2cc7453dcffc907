"""A light, and the directions at strand samples that every shading model works from: the
strand's tangent and the unit direction from a sample to a point (a light, the eye)."""

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.util.constants import TINY_LENGTH


@dataclass(frozen=True)
class Light:
    """A point light: ``position`` (3,) world units, ``color`` (3,) linear RGB.

    As in POV-Ray, a light of colour ``c`` makes a white diffuse surface that faces it ``c``
    bright, at any distance: its irradiance there is ``π c``.
    """

    position: tuple[float, float, float]
    color: tuple[float, float, float]


def tangents(points: NDArray[np.floating]) -> NDArray[np.floating]:
    """Unit tangents along strands, root to tip : (n, K, 3) → (n, K, 3), central
    differences inside."""
    d = np.gradient(points, axis=1) if points.shape[1] > 1 else np.zeros_like(points)
    length = np.linalg.norm(d, axis=-1, keepdims=True)
    return np.divide(d, length, out=np.zeros_like(d), where=length > 0)


def towards(target: ArrayLike, points: NDArray[np.floating]) -> NDArray[np.floating]:
    """Unit directions from each of ``points`` (…, 3) to the point ``target`` (3,), in the
    points' precision."""
    v = np.asarray(target, dtype=points.dtype) - points
    return v / np.maximum(np.linalg.norm(v, axis=-1, keepdims=True), TINY_LENGTH)


def per_sample(base: ArrayLike) -> NDArray[np.float64]:
    """Base colours broadcastable against (n, K, 3): one per strand (n, 3) or one per
    sample (n, K, 3)."""
    base = np.asarray(base, dtype=np.float64)
    return base[:, None, :] if base.ndim == 2 else base
