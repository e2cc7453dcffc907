"""The fibre model: light scattered by hair fibres, for hair that is not the paper's.

A hair is a rough dielectric cylinder (Marschner et al. 2003). Its scattering is written,
after d'Eon et al. 2011 and Chiang et al. 2016, as a sum of lobes ``p`` — 0 ``R``:
reflected at the surface; 1 ``TT``: through the fibre; 2 ``TRT``: reflected once inside;
3 the rest: every longer path —

    S(ωi → ωo) = Σ_p M_p(θi + τ_p, θo) · N̄A_p(θi, φ)

with ``θ = asin(T·ω)`` a direction's angle out of the fibre's normal plane (``T`` the
tangent, root to tip) and ``φ`` the angle between ``ωi`` and ``ωo`` about the fibre:

* ``M_p(a, θo) = exp(−sin a sin θo / v) I0(cos a cos θo / v) / (2v sinh(1/v))``, d'Eon's
  longitudinal lobe, of variance ``v0`` for R (``v0 = (0.726βm + 0.812βm² + 3.7βm²⁰)²``,
  ``βm`` from :attr:`FibreConstants.roughness`), ``v0/4`` for TT and ``4v0`` for the rest;
  the cuticle's scales tilt it by ``τ = +2α, −α, −4α, 0`` (``α`` the
  :attr:`~FibreConstants.shift`), so that R peaks ``α`` towards the root in
  ``θh = (θi + θo)/2``, TT ``α/2`` and TRT ``2α`` towards the tip.
* ``N̄A_p`` is the azimuthal lobe times the attenuation, averaged over the fibre's width,
  since a shading point stands for all of it: with ``h`` the offset across the fibre in
  [−1, 1], ``γi = asin h``, ``γt = asin(h / η')`` (``η' = √(η² − sin²θi) / cos θi``),
  ``N̄A_p = ½ ∫ N_p(φ − Φ_p(h)) A_p(h) dh``, ``Φ_p = 2pγt − 2γi + pπ``, ``N_p`` a
  logistic of scale ``s(βn)`` trimmed to [−π, π] (``1/2π`` for the rest), and
  ``A_0 = f``, ``A_1 = (1 − f)² T``, ``A_2 = (1 − f)² f T²``,
  ``A_3 = (1 − f)² f² T³ / (1 − f T)``; ``f`` is the exact Fresnel reflectance at
  ``cos θi cos γi`` and ``T = exp(−σa · 2 cos γt / cos θt)`` the absorption along the
  chord (``sin θt = sin θi / η``), ``σa`` per fibre radius from the hair's colour
  (:func:`absorption`).

The model is written from the light's side — the tilt and the attenuation follow ``θi``,
where pbrt and Cycles write them from the eye's — so that for every light direction each
lobe returns, over all directions out, exactly its attenuation:
``∫ S_p dωo = ⟨A_p⟩ ≤ 1``, and their sum is 1 when nothing is absorbed. No lobe returns
more light than arrives (``tests/shade/test_fibre.py`` integrates them).

The width average is a quadrature (:func:`scattering`, the definition); the renderer reads
it from tables over ``(|θi|, φ)`` instead (:func:`lobes`), made once per ``(βn, η)``:
``N̄A_p`` without absorption and the mean absorbed path ``ℓ_p`` of its light, so that
``N̄A_p(σa) ≈ N̄A_p(0) · exp(−σa ℓ_p)`` (exact to first order in ``σa``; the
rest's attenuation is tabulated against ``√σa`` itself).
"""

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import lru_cache

import numpy as np
from numpy.typing import ArrayLike, NDArray

from tsvpov.shade.lights import Light, per_sample, tangents, towards
from tsvpov.util.progress import counter
from tsvpov.util.threads import in_parallel


@dataclass(frozen=True)
class FibreConstants:
    """Constants of the fibre model (the ``[render.fibre]`` table).

    Attributes
    ----------
    ambient : float
        Light from the open sky all round, as the radiance of a white sky.
    diffuse : float
        Scale of the light that reaches a sample after scattering through other fibres
        (:func:`fibre`); 1 is the estimate, 0 leaves single scattering alone.
    specular : float
        Scale of the light scattered once by a fibre; 1 conserves energy.
    shift : float
        ``α``, degrees: the tilt of the cuticle's scales (see the module).
    roughness : float
        ``β``, degrees: the width of the primary reflection in ``θh``, so ``2β`` in the
        eye's angle, from which ``βm`` follows (``√v0 = 2β``).
    azimuthal : float
        ``βn`` in (0, 1]: the azimuthal roughness, which widens the lobes around the fibre
        and sets how a colour maps to an absorption (Chiang et al. 2016).
    ior : float
        Index of refraction of the fibre (keratin: 1.55).
    """

    ambient: float = 0.12
    diffuse: float = 1.0
    specular: float = 1.0
    shift: float = 5.0
    roughness: float = 8.0
    azimuthal: float = 0.3
    ior: float = 1.55


# --- colour and absorption ----------------------------------------------------------------------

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


# --- the lobes' parts ---------------------------------------------------------------------------

def longitudinal_roughness(roughness: float) -> float:
    """``βm`` for a primary reflection ``roughness`` degrees wide in ``θh``: the root of
    ``0.726 βm + 0.812 βm² = 2β`` (``√v0 = 2β``; the ``βm²⁰`` term is negligible here)."""
    width = 2.0 * math.radians(roughness)
    return (-0.726 + math.sqrt(0.726 ** 2 + 4.0 * 0.812 * width)) / (2.0 * 0.812)


def longitudinal_variance(beta_m: float) -> float:
    """``v0``, the variance of the R lobe, for a longitudinal roughness ``βm``."""
    return (0.726 * beta_m + 0.812 * beta_m ** 2 + 3.7 * beta_m ** 20) ** 2


def azimuthal_scale(beta_n: float) -> float:
    """The logistic's scale ``s`` for an azimuthal roughness ``βn``."""
    return math.sqrt(math.pi / 8.0) * (0.265 * beta_n + 1.194 * beta_n ** 2 + 5.372 * beta_n ** 22)


#: Abramowitz & Stegun 9.8.1 and 9.8.2: I0 to 2e-7.
_I0_SMALL = (1.0, 3.5156229, 3.0899424, 1.2067492, 0.2659732, 0.0360768, 0.0045813)
_I0_LARGE = (0.39894228, 0.01328592, 0.00225319, -0.00157565, 0.00916281, -0.02057706, 0.02635537,
             -0.01647633, 0.00392377)


def _log_i0(x):
    """``log I0(x)`` for ``x ≥ 0``, in the precision of ``x``."""
    small = x <= 3.75
    t = np.where(small, x / 3.75, 0.0)
    t2 = t * t
    p = np.zeros_like(x)
    for c in reversed(_I0_SMALL):
        p = p * t2 + x.dtype.type(c)
    r = np.where(small, 1.0, 3.75 / np.maximum(x, 3.75))
    q = np.zeros_like(x)
    for c in reversed(_I0_LARGE):
        q = q * r + x.dtype.type(c)
    large = x - 0.5 * np.log(np.maximum(x, 3.75)) + np.log(q)
    return np.where(small, np.log(p), large)


def longitudinal(sin_a: ArrayLike, cos_a: ArrayLike, sin_o: ArrayLike, cos_o: ArrayLike, v: float) -> NDArray[np.floating]:
    """``M(a, θo)`` of variance ``v`` (see the module), normalised so that
    ``∫ M cos θo dθo = 1`` over [−π/2, π/2] for every ``a``."""
    sa, ca, so, co = (np.asarray(x) for x in (sin_a, cos_a, sin_o, cos_o))
    dtype = np.result_type(sa, so, np.float32)
    # log(1 / (2v sinh(1/v))), kept finite for narrow lobes
    scale = -(math.log(2.0 * v) + 1.0 / v + math.log(0.5 * -math.expm1(-2.0 / v)))
    a = np.asarray(ca * co / v, dtype=dtype)
    return np.exp(_log_i0(a) - sa * so / v + dtype.type(scale))


def fresnel(cos_t: ArrayLike, eta: float) -> NDArray[np.floating]:
    """Unpolarised Fresnel reflectance of a dielectric of index ``eta`` seen from outside,
    at ``cos_t`` to its normal."""
    c = np.clip(np.asarray(cos_t), 0.0, 1.0)
    sin2_r = (1.0 - c * c) / (eta * eta)
    cos_r = np.sqrt(np.maximum(1.0 - sin2_r, 0.0))
    r_par = (eta * c - cos_r) / (eta * c + cos_r)
    r_perp = (c - eta * cos_r) / (c + eta * cos_r)
    return 0.5 * (r_par * r_par + r_perp * r_perp)


def _trimmed_logistic(x, s):
    """The logistic of scale ``s`` at ``x`` in [−π, π], normalised over that interval."""
    e = np.exp(-np.abs(x) / s)
    return e / (s * (1.0 + e) ** 2) / math.tanh(math.pi / (2.0 * s))


#: Gauss-Legendre nodes over the fibre's width in :func:`scattering` and the tables.
WIDTH_NODES = 128


def _across(sin_i, phi, eta, s, nodes):
    """For each node ``h`` across the fibre, its weight (½ of Gauss-Legendre's), the
    Fresnel reflectance ``f``, the absorbed path ``ℓ`` per ``σa`` of one pass and the
    azimuthal lobes ``N_0..N_2`` at ``φ``, for arrays ``sin_i``, ``phi``."""
    sin2 = sin_i * sin_i
    cos_i = np.sqrt(np.maximum(1.0 - sin2, 1e-12))
    eta_p = np.sqrt(eta * eta - sin2) / cos_i
    cos_t = np.sqrt(1.0 - sin2 / (eta * eta))
    for h, w in zip(*np.polynomial.legendre.leggauss(nodes)):
        gamma_i = math.asin(h)
        gamma_t = np.arcsin(h / eta_p)
        f = fresnel(cos_i * math.cos(gamma_i), eta)
        path = 2.0 * np.cos(gamma_t) / cos_t
        n = []
        for p in range(3):
            d = phi - (2.0 * p * gamma_t - 2.0 * gamma_i + p * math.pi)
            n.append(_trimmed_logistic((d + math.pi) % (2.0 * math.pi) - math.pi, s))
        yield 0.5 * w, f, path, n


def _attenuations(f, transmitted):
    """``A_0..A_3`` from the Fresnel reflectance and the transmittance of one pass."""
    through = (1.0 - f) ** 2 * transmitted
    return f, through, through * f * transmitted, through * f * f * transmitted ** 2 / (1.0 - f * transmitted)


def _tilted(sin_i, cos_i, tilt):
    return sin_i * math.cos(tilt) + cos_i * math.sin(tilt), np.abs(cos_i * math.cos(tilt) - sin_i * math.sin(tilt))


def _longitudinal_lobes(sin_i, sin_o, constants):
    """``M_0..M_3`` at ``θi``, ``θo`` (see the module)."""
    cos_i = np.sqrt(np.maximum(1.0 - sin_i * sin_i, 0.0))
    cos_o = np.sqrt(np.maximum(1.0 - sin_o * sin_o, 0.0))
    v0 = longitudinal_variance(longitudinal_roughness(constants.roughness))
    alpha = math.radians(constants.shift)
    out = []
    for tilt, v in ((2.0 * alpha, v0), (-alpha, 0.25 * v0), (-4.0 * alpha, 4.0 * v0), (0.0, 4.0 * v0)):
        sin_a, cos_a = _tilted(sin_i, cos_i, tilt)
        out.append(longitudinal(sin_a, cos_a, sin_o, cos_o, v))
    return out


def _angles(t, wi, wo):
    """``sin θi``, ``sin θo`` and ``φ`` in [0, π] of unit tangents and directions."""
    sin_i = np.clip(np.einsum("...d,...d->...", t, wi), -1.0, 1.0)
    sin_o = np.clip(np.einsum("...d,...d->...", t, wo), -1.0, 1.0)
    across = np.sqrt(np.maximum(1.0 - sin_i * sin_i, 0.0) * np.maximum(1.0 - sin_o * sin_o, 0.0))
    cos_phi = np.divide(np.einsum("...d,...d->...", wi, wo) - sin_i * sin_o, across,
                        out=np.ones_like(across), where=across > 1e-6)
    return sin_i, sin_o, np.arccos(np.clip(cos_phi, -1.0, 1.0))


def scattering(t: ArrayLike, wi: ArrayLike, wo: ArrayLike, sigma_a: ArrayLike, constants: FibreConstants,
               *, nodes: int = WIDTH_NODES) -> tuple[NDArray[np.float64], ...]:
    """``S_p(ωi → ωo)`` of each lobe ``p`` (R, TT, TRT, the rest), each ``(…, 3)``, with the
    width average as a quadrature of ``nodes`` points: the model's definition.

    ``t`` are unit tangents, ``wi`` unit directions to the light, ``wo`` to the eye
    (``(…, 3)``), ``sigma_a`` the absorption per fibre radius (``(…, 3)``).
    """
    t, wi, wo = (np.asarray(a, dtype=np.float64) for a in (t, wi, wo))
    sin_i, sin_o, phi = _angles(t, wi, wo)
    sigma = np.asarray(sigma_a, dtype=np.float64)
    m = _longitudinal_lobes(sin_i, sin_o, constants)
    s = azimuthal_scale(constants.azimuthal)
    out = [np.zeros(sin_i.shape + (3,)) for _ in range(4)]
    for w, f, path, n in _across(sin_i, phi, constants.ior, s, nodes):
        a = _attenuations(f[..., None], np.exp(-sigma * path[..., None]))
        for p in range(3):
            out[p] += w * n[p][..., None] * a[p]
        out[3] += w / (2.0 * math.pi) * a[3]
    return tuple(m_p[..., None] * o for m_p, o in zip(m, out))


# --- the tables the renderer reads ----------------------------------------------------------------

#: Nodes of the tables over ``|θi|`` (0 to 90°), ``φ`` (0 to 180°) and ``√σa``, and the
#: largest ``√σa``.
TABLE_THETA, TABLE_PHI, TABLE_SIGMA = 91, 181, 49
TABLE_MAX_ROOT_SIGMA = 3.0


@dataclass(frozen=True)
class _Tables:
    #: (θi, φ, 5): N̄A_0..2 without absorption, then the mean absorbed path ℓ_1, ℓ_2
    azimuthal: NDArray[np.float32]
    #: (θi, √σa): the rest's width-averaged attenuation
    rest: NDArray[np.float32]


@lru_cache(maxsize=8)
def _tables(beta_n: float, eta: float) -> _Tables:
    sin_i = np.sin(np.linspace(0.0, 0.5 * math.pi, TABLE_THETA))[:, None]
    phi = np.linspace(0.0, math.pi, TABLE_PHI)[None, :]
    root = np.linspace(0.0, TABLE_MAX_ROOT_SIGMA, TABLE_SIGMA)[None, :]
    s = azimuthal_scale(beta_n)
    q = np.zeros((3, TABLE_THETA, TABLE_PHI))
    moment = np.zeros((2, TABLE_THETA, TABLE_PHI))
    rest = np.zeros((TABLE_THETA, TABLE_SIGMA))
    for w, f, path, n in _across(np.broadcast_to(sin_i, (TABLE_THETA, TABLE_PHI)), phi, eta, s, WIDTH_NODES):
        a = _attenuations(f, 1.0)
        for p in range(3):
            q[p] += w * n[p] * a[p]
        moment[0] += w * n[1] * a[1] * path
        moment[1] += w * n[2] * a[2] * 2.0 * path
        # the rest has no azimuthal lobe: its attenuation against the absorption
        rest += w * _attenuations(f[:, :1], np.exp(-root * root * path[:, :1]))[3]
    mean_path = np.divide(moment, q[1:], out=np.zeros_like(moment), where=q[1:] > 0)
    return _Tables(np.concatenate([q, mean_path]).transpose(1, 2, 0).astype(np.float32), rest.astype(np.float32))


def _bilinear(table, gx, gy):
    """``table`` (X, Y, …) at fractional node coordinates ``gx``, ``gy``."""
    x0 = np.minimum(gx.astype(np.intp), table.shape[0] - 2)
    y0 = np.minimum(gy.astype(np.intp), table.shape[1] - 2)
    fx, fy = (gx - x0), (gy - y0)
    if table.ndim == 3:
        fx, fy = fx[..., None], fy[..., None]
    a, b = table[x0, y0], table[x0 + 1, y0]
    c, d = table[x0, y0 + 1], table[x0 + 1, y0 + 1]
    return (a + fx * (b - a)) * (1 - fy) + (c + fx * (d - c)) * fy


def lobes(t: ArrayLike, wi: ArrayLike, wo: ArrayLike, sigma_a: ArrayLike,
          constants: FibreConstants) -> tuple[NDArray[np.floating], ...]:
    """:func:`scattering` read from the tables: ``(R, TT, TRT, rest)``, each ``(…, 3)``,
    in the precision of ``t`` (float32 or float64)."""
    t = np.asarray(t)
    dtype = t.dtype if t.dtype in (np.float32, np.float64) else np.dtype(np.float64)
    t, wi, wo = (np.asarray(a, dtype=dtype) for a in (t, wi, wo))
    sigma = np.asarray(sigma_a, dtype=dtype)
    sin_i, sin_o, phi = _angles(t, wi, wo)
    tables = _tables(float(constants.azimuthal), float(constants.ior))
    gx = np.arcsin(np.abs(sin_i)) * dtype.type((TABLE_THETA - 1) / (0.5 * math.pi))
    gy = phi * dtype.type((TABLE_PHI - 1) / math.pi)
    az = _bilinear(tables.azimuthal, gx, gy).astype(dtype, copy=False)
    root = np.sqrt(sigma) * dtype.type((TABLE_SIGMA - 1) / TABLE_MAX_ROOT_SIGMA)
    rest = _bilinear(tables.rest, np.broadcast_to(gx[..., None], root.shape),
                     np.minimum(root, dtype.type(TABLE_SIGMA - 1)))
    m = _longitudinal_lobes(sin_i, sin_o, constants)
    r = np.broadcast_to((m[0] * az[..., 0])[..., None], sigma.shape)
    tt = (m[1] * az[..., 1])[..., None] * np.exp(-sigma * az[..., 3, None])
    trt = (m[2] * az[..., 2])[..., None] * np.exp(-sigma * az[..., 4, None])
    return r, tt, trt, (m[3] / dtype.type(2.0 * math.pi))[..., None] * rest.astype(dtype, copy=False)


# --- shading ------------------------------------------------------------------------------------

def fibre(points: ArrayLike, base: ArrayLike, shadow: ArrayLike, *, eye: ArrayLike, lights: Sequence[Light],
          constants: FibreConstants, visible: NDArray[np.float64] | None = None,
          progress: Callable[[int, int], object] | None = None) -> NDArray[np.float64]:
    """Shaded colour of every strand sample under the fibre model : (n, K, 3), not clipped.

    A light of colour ``E`` (irradiance ``π E``, see :class:`~tsvpov.shade.lights.Light`)
    seen through ``V`` gives ``π · specular · V · E · Σ_p S_p`` (:func:`lobes`, with the
    absorption of each sample's base colour, :func:`absorption`); the sky adds
    ``ambient · shadow · base``. Without ``visible`` the shadow multiplies everything, as
    in :func:`~tsvpov.shade.shading.kajiya_kay`. ``progress(done, total)`` is told the
    strands shaded as each block is.
    """
    points = np.asarray(points, dtype=np.float64)
    base = np.broadcast_to(per_sample(base), points.shape)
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
FIBRE_BLOCK = 1 << 15


def _fibre_block(points, base, shadow, eye, lights, constants, visible):
    t = tangents(points)
    wo = towards(eye, points)
    sigma = absorption(base, constants.azimuthal).astype(np.float32)
    single = np.zeros(points.shape, dtype=np.float32)
    for i, light in enumerate(lights):  # a loop over lights, not over samples
        wi = towards(light.position, points)
        color = np.asarray(light.color, dtype=np.float32)
        if visible is not None:
            color = visible[..., i, None] * color
        single += sum(lobes(t, wi, wo, sigma, constants)) * color
    single *= np.float32(math.pi * constants.specular)
    shadow = shadow[..., None]
    if visible is not None:
        return base * (np.float32(constants.ambient) * shadow) + single
    return (base * np.float32(constants.ambient) + single) * shadow
