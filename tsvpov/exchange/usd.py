"""Built hair as USD, for Blender, Houdini, Karma and Omniverse: ``tsvpov build … -o FILE.usda``.

The stage holds one root prim, ``/Groom`` (its default prim), with a ``UsdGeomBasisCurves``
per patch under ``/Groom/Hair`` (named after the patch) and, when the hairstyle has a head,
a ``UsdGeomMesh`` at ``/Groom/Head``. Its ``upAxis`` is Y, as tsvpov's world, and its
``metersPerUnit`` the hairstyle's ``meters_per_unit``.

Each curve is ``linear`` through the strand's samples, the curve the default
``--strands segments`` renders: straight sweeps from sample to sample. (The ``smooth`` form
is a B-spline through the samples as control points, which passes near them, not through
them; linear is exact for every form's samples.) Per vertex: ``points``, ``widths`` (the
diameter, twice tsvpov's radius) and ``displayColor`` (the base colour, root to tip, with
each strand's variation; the baked shading is left to the renderer). tsvpov's own data are
primvars in the ``tsv`` namespace:

``tsv:shadow`` (float, vertex)
    The §4.2 attenuation at each sample, 1 fully lit.
``tsv:patch`` (string, constant)
    The patch's name.
``tsv:combed`` (int, uniform)
    How many comb passes moved each strand.
``tsv:stu`` (float3[], uniform, ``elementSize`` M)
    The (s, t, u) of each strand's M particles, after combing.
``tsv:length`` (float, uniform)
    Where each strand ends, as a fraction of its shell's length.
``tsv:free`` (int, uniform)
    1 for a free hair (§5), 0 for a strand of the thin shell volume.

Every strand keeps all its samples, so every frame of an animation has the same topology:
a strand cut short (``[variation]``) ends in samples at its end point.

An animation is written by :class:`UsdAnimation`: the same prims, with ``points``,
``widths``, ``displayColor``, ``tsv:shadow`` and the head's points as time samples, one a
frame, at the animation's frame rate.

``usd-core`` (import ``pxr``) is the optional extra ``usd``. The stage is exported to a
temporary file beside the target and renamed into place.
"""

import contextlib
import os
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any, Self

import numpy as np
from numpy.typing import NDArray

from tsvpov.anim.interpolate import Interpolator
from tsvpov.geometry.head import head_mesh, Mesh
from tsvpov.model.build import build_from_particles, Groom
from tsvpov.style.guides import usd_message
from tsvpov.style.hairstyle import DEFAULT_HEAD_COLOR, DEFAULT_METERS_PER_UNIT
from tsvpov.util.extras import require
from tsvpov.util.files import atomic_path, OutputError

if TYPE_CHECKING:
    from tsvpov.anim.keys import Animation

#: The suffixes written as USD; ``.usd`` is binary (USD's own default).
FORMATS = (".usda", ".usdc", ".usd")

ROOT = "/Groom"
HAIR = ROOT + "/Hair"
HEAD = ROOT + "/Head"


def _pxr():
    require("pxr")
    from pxr import Gf, Sdf, Usd, UsdGeom, Vt

    return Gf, Sdf, Usd, UsdGeom, Vt


def write_usd(groom: Groom, path: str | os.PathLike[str], *, head: Mesh | None = None,
              meters_per_unit: float = DEFAULT_METERS_PER_UNIT,
              head_color: Sequence[float] = DEFAULT_HEAD_COLOR) -> None:
    """Write ``groom`` (and ``head``, a Mesh or None, in ``head_color``) as a USD stage at ``path``."""
    with UsdAnimation(path, groom, head=head, meters_per_unit=meters_per_unit, head_color=head_color) as out:
        out.add(groom, head=head)


def write_animation(animation: "Animation", path: str | os.PathLike[str], frames: Iterable[int] | None = None, *,
                    progress: Callable[[int, int], object] | None = None) -> None:
    """Build the frames of an :class:`~tsvpov.anim.keys.Animation` (all, or the numbers in
    ``frames``, in order) and write them as one USD stage at ``path``, a time sample a frame.

    The frames are built here, one after the other (each is a model build; nothing is
    rendered). ``progress(done, total)`` is called as each is added.
    """

    require("pxr")
    numbers = list(frames) if frames is not None else list(range(animation.first, animation.last + 1))
    interpolator = Interpolator(animation)
    base = animation.keys[0].hairstyle
    mesh = head_mesh(base.render.head, source=base.source)
    with contextlib.ExitStack() as stack:
        out = None
        for done, number in enumerate(numbers, 1):
            frame = interpolator.frame(number)
            head = mesh.posed(frame.pose) if mesh is not None else None
            groom = build_from_particles(frame.style, list(frame.particles), head=head, free=frame.free)
            if out is None:  # the first frame fixes the prims
                out = stack.enter_context(UsdAnimation(path, groom, head=mesh, meters_per_unit=base.meters_per_unit,
                                                       head_color=frame.style.render.head_color,
                                                       frames=(numbers[0], numbers[-1], animation.fps)))
            out.add(groom, head=head, frame=number)
            if progress:
                progress(done, len(numbers))


class UsdAnimation:
    """A USD stage of one groom's prims, written frame by frame; a context manager.

    ``frames``: ``(first, last, fps)`` for an animation, whose frames are then added in
    order with :meth:`add` (``frame`` their numbers); None for a still, added once.
    ``groom`` fixes the topology: every frame must have its strands, patches and samples.
    ``head_color``: the head's ``displayColor`` (the hairstyle's ``render.head_color``).
    """

    def __init__(self, path: str | os.PathLike[str], groom: Groom, *, head: Mesh | None = None,
                 meters_per_unit: float = DEFAULT_METERS_PER_UNIT, head_color: Sequence[float] = DEFAULT_HEAD_COLOR,
                 frames: tuple[int, int, float] | None = None) -> None:
        self.path, self.frames = path, frames
        self._atomic = atomic_path(path)
        self._tmp: Path | None = None
        self._groom_shape = (groom.points.shape, tuple(groom.patch_names), groom.stu.shape)
        Gf, Sdf, Usd, UsdGeom, Vt = self._pxr = _pxr()
        self.stage = Usd.Stage.CreateInMemory()
        stage = self.stage
        UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.y)
        UsdGeom.SetStageMetersPerUnit(stage, float(meters_per_unit))
        root = UsdGeom.Xform.Define(stage, ROOT)
        stage.SetDefaultPrim(root.GetPrim())
        Usd.ModelAPI(root).SetKind("component")
        UsdGeom.Scope.Define(stage, HAIR)
        if frames is not None:
            first, last, fps = frames
            stage.SetStartTimeCode(first)
            stage.SetEndTimeCode(last)
            stage.SetTimeCodesPerSecond(fps)
            stage.SetFramesPerSecond(fps)
        K, M = groom.points.shape[1], groom.stu.shape[1]
        self._curves: list[tuple[Any, NDArray[np.intp]]] = []  # (UsdGeom.BasisCurves, its strands)
        assert groom.length is not None and groom.free is not None  # Groom.__post_init__ has filled them in
        for p, name in enumerate(groom.patch_names):
            rows = np.flatnonzero(groom.patch == p)
            curves = UsdGeom.BasisCurves.Define(stage, f"{HAIR}/{name}")
            curves.CreateTypeAttr(UsdGeom.Tokens.linear)
            curves.CreateWrapAttr(UsdGeom.Tokens.nonperiodic)
            curves.CreateCurveVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(rows.size, K, dtype=np.int32)))
            curves.CreateWidthsAttr()
            curves.SetWidthsInterpolation(UsdGeom.Tokens.vertex)
            api = UsdGeom.PrimvarsAPI(curves)
            api.CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray, UsdGeom.Tokens.vertex)
            api.CreatePrimvar("tsv:shadow", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.vertex)
            api.CreatePrimvar("tsv:patch", Sdf.ValueTypeNames.String, UsdGeom.Tokens.constant).Set(name)
            api.CreatePrimvar("tsv:combed", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.uniform).Set(
                Vt.IntArray.FromNumpy(groom.combed[rows].astype(np.int32)))
            stu = api.CreatePrimvar("tsv:stu", Sdf.ValueTypeNames.Float3Array, UsdGeom.Tokens.uniform, M)
            stu.Set(Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(groom.stu[rows].reshape(-1, 3), dtype=np.float32)))
            api.CreatePrimvar("tsv:length", Sdf.ValueTypeNames.FloatArray, UsdGeom.Tokens.uniform).Set(
                Vt.FloatArray.FromNumpy(groom.length[rows].astype(np.float32)))
            api.CreatePrimvar("tsv:free", Sdf.ValueTypeNames.IntArray, UsdGeom.Tokens.uniform).Set(
                Vt.IntArray.FromNumpy(groom.free[rows].astype(np.int32)))
            self._curves.append((curves, rows))
        self._head: Any = None  # the UsdGeom.Mesh, if there is a head
        if head is not None:
            mesh = UsdGeom.Mesh.Define(stage, HEAD)
            mesh.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(head.faces), 3, dtype=np.int32)))
            mesh.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(head.faces.astype(np.int32).ravel()))
            mesh.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
            mesh.CreateOrientationAttr(UsdGeom.Tokens.rightHanded)  # faces wind counter-clockwise, outwards
            mesh.CreateNormalsAttr()
            mesh.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
            UsdGeom.PrimvarsAPI(mesh).CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray,
                                                    UsdGeom.Tokens.constant).Set(
                Vt.Vec3fArray([Gf.Vec3f(*map(float, head_color))]))
            self._head = mesh

    def __enter__(self) -> Self:
        self._tmp = self._atomic.__enter__()
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 tb: TracebackType | None) -> bool | None:
        if kind is None:
            try:
                if not self.stage.GetRootLayer().Export(str(self._tmp)):
                    raise OutputError(f"cannot write {self.path}: USD did not export the stage.")
            except BaseException as e:
                if not isinstance(e, OutputError) and type(e).__module__.startswith("pxr"):
                    e = OutputError(f"cannot write {self.path}: {usd_message(e)}; check the folder and the free "
                                    "space.")
                self._atomic.__exit__(type(e), e, e.__traceback__)
                raise e from None
        return self._atomic.__exit__(kind, value, tb)

    def add(self, groom: Groom, *, head: Mesh | None = None, frame: int | None = None) -> None:
        """Write one groom (and the head, posed): at ``frame`` for an animation."""
        Gf, Sdf, Usd, UsdGeom, Vt = self._pxr
        if (groom.points.shape, tuple(groom.patch_names), groom.stu.shape) != self._groom_shape:
            raise ValueError("every frame of a USD animation must have the same strands, patches and samples")
        time = Usd.TimeCode.Default() if frame is None else Usd.TimeCode(frame)
        widths = (2.0 * groom.radii()).astype(np.float32)  # USD's widths are diameters
        colors = groom.base_colors()
        for curves, rows in self._curves:
            points = np.ascontiguousarray(groom.points[rows].reshape(-1, 3), dtype=np.float32)
            curves.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(points), time)
            curves.GetWidthsAttr().Set(Vt.FloatArray.FromNumpy(np.ascontiguousarray(widths[rows].ravel())), time)
            api = UsdGeom.PrimvarsAPI(curves)
            api.GetPrimvar("displayColor").Set(
                Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(colors[rows].reshape(-1, 3), dtype=np.float32)), time)
            api.GetPrimvar("tsv:shadow").Set(
                Vt.FloatArray.FromNumpy(np.ascontiguousarray(groom.shadow[rows].ravel(), dtype=np.float32)), time)
            curves.GetExtentAttr().Set(_extent(Vt, points, float(widths.max(initial=0.0)) / 2.0), time)
        if self._head is not None and head is not None:
            vertices = np.ascontiguousarray(head.vertices, dtype=np.float32)
            self._head.GetPointsAttr().Set(Vt.Vec3fArray.FromNumpy(vertices), time)
            self._head.GetNormalsAttr().Set(
                Vt.Vec3fArray.FromNumpy(np.ascontiguousarray(head.normals, dtype=np.float32)), time)
            self._head.GetExtentAttr().Set(_extent(Vt, vertices, 0.0), time)


def _extent(Vt, points, pad):
    """The bounding box of (p, 3) points grown by ``pad`` : Vt.Vec3fArray of its two corners."""
    if len(points) == 0:
        return Vt.Vec3fArray.FromNumpy(np.zeros((2, 3), dtype=np.float32))
    return Vt.Vec3fArray.FromNumpy(np.stack([points.min(axis=0) - pad, points.max(axis=0) + pad]).astype(np.float32))
