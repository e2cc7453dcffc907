"""The head the hair grows on: a mesh file read with trimesh, or the bundled default."""

from dataclasses import dataclass

import numpy as np

from .errors import TsvpovError
from .extras import require


@dataclass(frozen=True)
class Mesh:
    """A triangle mesh: ``vertices`` (v, 3) float64, ``normals`` (v, 3), ``faces`` (f, 3) int64."""

    vertices: np.ndarray
    normals: np.ndarray
    faces: np.ndarray

    def posed(self, pose):
        """The mesh moved by a :class:`~tsvpov.pose.Pose`."""
        return Mesh(pose.points(self.vertices), pose.vectors(self.normals), self.faces)


def head_mesh(setting):
    """The head a hairstyle's ``render.head`` names: None (no head), "default" (the bust
    below) or a mesh file's path : Mesh or None."""
    if setting is None:
        return None
    return default_head() if setting == "default" else load_head(setting)


def default_head():
    """A plain bust matching the bundled hairstyles: head of radius about 1 at the origin
    (slightly narrower than deep), neck and shoulders, face towards +z. Made here rather than
    shipped, so it costs no file and has no licence."""
    trimesh = require("trimesh")
    skull = trimesh.creation.icosphere(subdivisions=4, radius=1.0)
    skull.apply_scale([0.9, 0.99, 0.96])
    neck = trimesh.creation.cylinder(radius=0.42, height=1.3, sections=48)
    neck.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    neck.apply_translation([0.0, -1.2, -0.05])
    shoulders = trimesh.creation.icosphere(subdivisions=3, radius=1.0)
    shoulders.apply_scale([1.45, 0.42, 0.7])
    shoulders.apply_translation([0.0, -1.95, -0.05])
    return _mesh(trimesh.util.concatenate([skull, neck, shoulders]))


def load_head(path):
    """Read a mesh file (OBJ, PLY, STL, GLB); a clear error when it cannot be read."""
    trimesh = require("trimesh")
    try:
        mesh = trimesh.load(str(path), force="mesh")
    except Exception as e:  # trimesh raises many kinds for bad files
        raise TsvpovError(f"{path}: cannot read the head mesh ({type(e).__name__}: {e}).") from None
    if not hasattr(mesh, "faces") or len(mesh.faces) == 0:
        raise TsvpovError(f"{path}: the head mesh has no triangles.")
    return _mesh(mesh)


def _mesh(mesh):
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    faces = np.asarray(mesh.faces, dtype=np.int64)
    return Mesh(vertices, vertex_normals(vertices, faces), faces)


def vertex_normals(vertices, faces):
    """Area-weighted vertex normals (trimesh's own want SciPy, which we do not need)."""
    a, b, c = (vertices[faces[:, i]] for i in range(3))
    face = np.cross(b - a, c - a)  # length is twice the area: the weight
    normals = np.zeros_like(vertices)
    for i in range(3):
        np.add.at(normals, faces[:, i], face)
    length = np.linalg.norm(normals, axis=1, keepdims=True)
    return np.divide(normals, length, out=np.zeros_like(normals), where=length > 0)
