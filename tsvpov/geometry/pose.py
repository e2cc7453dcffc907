"""Rigid poses: a rotation about a centre, then a translation (§5: "deforming the
reference surface" as a whole, a head turn). One pose moves the boundary curves' control
points and the head mesh alike, so the hair stays on the head."""

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import Self

import numpy as np
from numpy.typing import ArrayLike, NDArray


@dataclass(frozen=True)
class Pose:
    """``p ↦ R (p - center) + center + translate``.

    Attributes
    ----------
    rotation : (3, 3) float64
    center : (3,) float64
    translate : (3,) float64
    """

    rotation: NDArray[np.float64]
    center: NDArray[np.float64]
    translate: NDArray[np.float64]

    @classmethod
    def identity(cls, center: ArrayLike = (0.0, 0.0, 0.0)) -> Self:
        return cls(np.eye(3), np.asarray(center, dtype=np.float64), np.zeros(3))

    @classmethod
    def from_angles(cls, degrees: ArrayLike, *, center: ArrayLike, translate: ArrayLike = (0.0, 0.0, 0.0)) -> Self:
        """Rotation by ``degrees`` about x, then y, then z (through ``center``)."""
        return cls(rotation_matrix(np.radians(degrees)), np.asarray(center, dtype=np.float64),
                   np.asarray(translate, dtype=np.float64))

    def points(self, p: ArrayLike) -> NDArray[np.float64]:
        """Posed positions : (..., 3) → (..., 3)."""
        return (np.asarray(p, dtype=np.float64) - self.center) @ self.rotation.T + self.center + self.translate

    def unposed(self, p: ArrayLike) -> NDArray[np.float64]:
        """Positions before the pose (the inverse of :meth:`points`) : (..., 3) → (..., 3)."""
        return (np.asarray(p, dtype=np.float64) - self.center - self.translate) @ self.rotation + self.center

    def unposed_coordinates(self, c: ArrayLike) -> NDArray[np.float64]:
        """:meth:`unposed` for points given coordinates first : (3, n) → (3, n)."""
        shift = (self.center + self.translate)[:, None]
        return self.rotation.T @ (np.asarray(c, dtype=np.float64) - shift) + self.center[:, None]

    def vectors(self, v: ArrayLike) -> NDArray[np.float64]:
        """Posed directions (normals, tangents): rotated only : (..., 3) → (..., 3)."""
        return np.asarray(v, dtype=np.float64) @ self.rotation.T


def rotation_matrix(radians: Iterable[float]) -> NDArray[np.float64]:
    """``Rz · Ry · Rx`` for angles (x, y, z) in radians : (3, 3)."""
    x, y, z = radians
    rx = np.array([[1, 0, 0], [0, math.cos(x), -math.sin(x)], [0, math.sin(x), math.cos(x)]])
    ry = np.array([[math.cos(y), 0, math.sin(y)], [0, 1, 0], [-math.sin(y), 0, math.cos(y)]])
    rz = np.array([[math.cos(z), -math.sin(z), 0], [math.sin(z), math.cos(z), 0], [0, 0, 1]])
    return rz @ ry @ rx
