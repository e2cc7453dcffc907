"""How much light each lobe of the fibre model returns: its directional albedo.

Run by hand (`make bench`); prints a Markdown table for docs/benchmarks.md. For a light at
``θi`` out of the fibre's normal plane, the shaded radiance towards ``ωo`` is
``specular · cos θi · lobe(ωi, ωo) · E`` (:func:`tsvpov.shade.shading.fibre`), so a lobe
returns the fraction

    a(θi) = specular · cos θi · ∫ lobe(ωi, ωo) dωo      (dωo = cos θo dθo dφ)

of the light arriving. A model that conserves energy has ``a ≤ 1`` for every lobe and
their sum, at every ``θi``. The integral is a midpoint rule on a 720 × 720 grid of
``(θo, φ)``; the fibre colour is ``scenes/long.toml``'s.
"""

import math

import numpy as np

from tsvpov.shade.shading import FibreConstants, absorption, fibre_lobes

COLOR = (0.28, 0.17, 0.075)  # scenes/long.toml, strands.color
ANGLES = (0, 15, 30, 45, 60, 75)
GRID = 720


def albedo(theta_i_deg, constants, sigma, grid=GRID):
    """``(R, TT, TRT)``, each ``(3,)``: the fraction of light each lobe returns, times
    ``specular · cos θi`` as the renderer applies it."""
    t = np.array([0.0, 1.0, 0.0])  # the fibre along y; its normal plane is x-z
    ti = math.radians(theta_i_deg)
    wi = np.array([math.cos(ti), math.sin(ti), 0.0])
    theta = (np.arange(grid) + 0.5) / grid * math.pi - math.pi / 2
    phi = (np.arange(grid) + 0.5) / grid * 2 * math.pi - math.pi
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    wo = np.stack([np.cos(th) * np.cos(ph), np.sin(th), np.cos(th) * np.sin(ph)], axis=-1)
    d_omega = np.cos(th) * (math.pi / grid) * (2 * math.pi / grid)
    shape = wo.shape
    lobes = fibre_lobes(np.broadcast_to(t, shape), np.broadcast_to(wi, shape), wo,
                        np.broadcast_to(sigma, shape), constants)
    scale = constants.specular * math.cos(ti)
    return [scale * np.einsum("ijc,ij->c", lobe, d_omega) for lobe in lobes]


def main():
    constants = FibreConstants()
    sigma = absorption(COLOR, constants.azimuthal)
    print(f"Fibre lobes' directional albedo (specular {constants.specular:g}, shift {constants.shift:g}°, "
          f"roughness {constants.roughness:g}°, βn {constants.azimuthal:g}; colour {COLOR}); "
          "each cell the mean over RGB, max channel in brackets\n")
    print("| θi | R | TT | TRT | sum |")
    print("|---:|---:|---:|---:|---:|")
    for angle in ANGLES:
        r, tt, trt = albedo(angle, constants, sigma)
        total = r + tt + trt
        cells = " | ".join(f"{a.mean():.3f} ({a.max():.3f})" for a in (r, tt, trt, total))
        print(f"| {angle}° | {cells} |")


if __name__ == "__main__":
    main()
