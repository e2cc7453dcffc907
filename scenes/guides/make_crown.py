"""Make scenes/guides/crown.usda: guide curves on the bundled head, as Blender writes USD.

Sixteen guides rooted in a ring round the crown whorl. Each runs over the skull, 0.06 above
it, away from the crown towards its own side of the head, then falls with gravity: the ones
at the face stop at the brows (a fringe), the ones at the sides at the chin, the back ones
at the shoulders (a layered cut). The file is z up and in metres (``metersPerUnit`` 1), as
Blender exports it; tsvpov turns it to y up and scales it to the hairstyle's
``meters_per_unit`` (0.1) when it reads it.

    .venv/bin/python scenes/guides/make_crown.py    # rewrites crown.usda beside this file
"""

from pathlib import Path

import numpy as np
from pxr import Gf, Usd, UsdGeom, Vt

from tsvpov.geometry.head import default_head, inside, ray_mesh

GUIDES = 16
LIFT = 0.06  # above the skull, tsvpov units
CROWN = np.radians(68.0)  # the whorl's elevation, towards the back
WHORL = np.radians(5.0)  # the ring's angular radius round it
OVER = 9  # points over the skull
FALL = 6  # points of the fall
METERS = 0.1  # a tsvpov unit of the bundled head, in metres


def on_skull(mesh, directions):
    d = directions / np.linalg.norm(directions, axis=1, keepdims=True)
    t = ray_mesh(mesh, np.zeros_like(d), d, ahead=True)
    return (t + LIFT)[:, None] * d


def slerp(a, b, n):
    omega = np.arccos(np.clip(np.dot(a, b), -1.0, 1.0))
    x = np.linspace(0.0, 1.0, n)[:, None]
    return (np.sin((1 - x) * omega) * a + np.sin(x * omega) * b) / np.sin(omega)


def clear(mesh, path, push):
    """Move points (not the root) out along ``push`` until 0.03 clear of the head, later
    points at least as far as earlier ones."""
    probes = 0.03 * np.array([[0, 0, 0], [1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]])
    moved = np.zeros(len(path))
    for _ in range(200):
        at = path + moved[:, None] * push
        bad = inside(mesh, (at[:, None] + probes[None]).reshape(-1, 3)).reshape(len(path), -1).any(axis=1)
        bad[0] = False
        if not bad.any():
            break
        moved = np.maximum.accumulate(moved + 0.01 * bad)
    return path + moved[:, None] * push


def guide(mesh, phi):
    """The guide at azimuth ``phi`` (radians from the face, positive towards +x) : (n, 3)."""
    crown = np.array([0.0, np.sin(CROWN), -np.cos(CROWN)])
    east = np.array([1.0, 0.0, 0.0])
    north = np.cross(east, crown)  # towards the face, along the skull
    root = np.cos(WHORL) * crown + np.sin(WHORL) * (np.cos(phi) * north + np.sin(phi) * east)
    front = abs(np.degrees(phi)) < 35.0
    # the end over the skull: the brows at the face, the widest line elsewhere
    elevation = np.radians(np.interp(abs(np.degrees(phi)), [0.0, 35.0], [14.0, 2.0]))
    end = np.array([np.sin(phi) * np.cos(elevation), np.sin(elevation), np.cos(phi) * np.cos(elevation)])
    over = on_skull(mesh, slerp(root, end, OVER))
    out = np.array([np.sin(phi), 0.0, np.cos(phi)])
    if front:  # a fringe: it ends at the brows, tipped a little forward
        path = np.concatenate([over, over[-1:] + [[0.0, -0.12, 0.05]]])
    else:
        tip = np.interp(abs(np.degrees(phi)), [35.0, 70.0, 110.0, 180.0], [-0.35, -0.85, -1.1, -1.3])
        fall = np.linspace(over[-1], [over[-1][0], tip, over[-1][2]], FALL + 1)[1:]
        path = np.concatenate([over, fall])
    return clear(mesh, path, out)


def main():
    mesh = default_head()
    phis = np.radians(np.linspace(-180.0, 180.0, GUIDES, endpoint=False) + 180.0 / GUIDES)
    curves = [guide(mesh, phi) for phi in phis]
    stage = Usd.Stage.CreateInMemory()
    UsdGeom.SetStageUpAxis(stage, UsdGeom.Tokens.z)
    UsdGeom.SetStageMetersPerUnit(stage, 1.0)
    root = UsdGeom.Xform.Define(stage, "/Head_hair")
    stage.SetDefaultPrim(root.GetPrim())
    prim = UsdGeom.BasisCurves.Define(stage, "/Head_hair/crown")
    prim.CreateTypeAttr(UsdGeom.Tokens.linear)
    prim.CreateCurveVertexCountsAttr(Vt.IntArray([len(c) for c in curves]))
    points = np.concatenate(curves) * METERS
    points = np.column_stack([points[:, 0], -points[:, 2], points[:, 1]])  # y up → z up, as Blender
    prim.CreatePointsAttr(Vt.Vec3fArray([Gf.Vec3f(*map(float, p)) for p in points]))
    prim.CreateWidthsAttr(Vt.FloatArray([0.0005] * len(points)))
    out = Path(__file__).with_name("crown.usda")
    stage.GetRootLayer().Export(str(out))
    print(f"wrote {out}: {len(curves)} guides, {len(points)} points")


if __name__ == "__main__":
    main()
