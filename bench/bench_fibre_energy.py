"""How much light each lobe of the fibre model returns: its directional albedo.

Run by hand (`make bench`); prints a Markdown table for docs/benchmarks.md. For a light at
``θi`` out of the fibre's normal plane, of irradiance ``π E``, the shaded radiance towards
``ωo`` is ``π · specular · lobe(ωi, ωo) · E`` (:func:`tsvpov.shade.fibre.fibre`), so a lobe
returns the fraction

    a(θi) = specular · ∫ lobe(ωi, ωo) dωo      (dωo = cos θo dθo dφ)

of the light arriving. A model that conserves energy has ``a ≤ 1`` for every lobe and
their sum, at every ``θi``. The integral is a midpoint rule on a 720 × 720 grid of
``(θo, φ)`` over the renderer's own tables (:func:`tsvpov.shade.fibre.lobes`); the fibre
colour is ``scenes/long.toml``'s, and a last column has no absorption at all.
"""

import math

import numpy as np

from tsvpov.shade.fibre import FibreConstants, absorption, lobes

COLOR = (0.28, 0.17, 0.075)  # scenes/long.toml, strands.color
ANGLES = (0, 15, 30, 45, 60, 75)
GRID = 720


def albedo(theta_i_deg, constants, sigma, grid=GRID):
    """``(R, TT, TRT, rest)``, each ``(3,)``: the fraction of light each lobe returns, times
    ``specular`` as the renderer applies it."""
    t = np.array([0.0, 1.0, 0.0])  # the fibre along y; its normal plane is x-z
    ti = math.radians(theta_i_deg)
    wi = np.array([math.cos(ti), math.sin(ti), 0.0])
    theta = (np.arange(grid) + 0.5) / grid * math.pi - math.pi / 2
    phi = (np.arange(grid) + 0.5) / grid * 2 * math.pi - math.pi
    th, ph = np.meshgrid(theta, phi, indexing="ij")
    wo = np.stack([np.cos(th) * np.cos(ph), np.sin(th), np.cos(th) * np.sin(ph)], axis=-1)
    d_omega = np.cos(th) * (math.pi / grid) * (2 * math.pi / grid)
    shape = wo.shape
    each = lobes(np.broadcast_to(t, shape), np.broadcast_to(wi, shape), wo, np.broadcast_to(sigma, shape), constants)
    return [constants.specular * np.einsum("ijc,ij->c", lobe, d_omega) for lobe in each]


def main():
    constants = FibreConstants()
    sigma = absorption(COLOR, constants.azimuthal)
    print(f"Fibre lobes' directional albedo (specular {constants.specular:g}, shift {constants.shift:g}°, "
          f"roughness {constants.roughness:g}°, βn {constants.azimuthal:g}; colour {COLOR}); "
          "each cell the mean over RGB, max channel in brackets\n")
    print("| θi | R | TT | TRT | rest | sum | sum, no absorption |")
    print("|---:|---:|---:|---:|---:|---:|---:|")
    for angle in ANGLES:
        each = albedo(angle, constants, sigma)
        clear = sum(albedo(angle, constants, np.zeros(3)))
        cells = " | ".join(f"{a.mean():.3f} ({a.max():.3f})" for a in (*each, sum(each)))
        print(f"| {angle}° | {cells} | {clear.mean():.4f} |")


if __name__ == "__main__":
    main()
