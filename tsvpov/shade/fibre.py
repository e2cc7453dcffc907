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

from tsvpov.shade.kernels import kernels
from tsvpov.shade.lights import Light, per_sample, tangents, towards
from tsvpov.shade.shadowmap import LightPaths
from tsvpov.shade.sky import Sky
from tsvpov.util.constants import STREAM_LIGHT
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
    shift_spread : float
        Degrees: how much the shift differs from strand to strand (a standard deviation),
        so that the primary reflection breaks into streaks.
    roughness_spread, strength_spread : float
        Likewise for the roughness and the strength of the light scattered once, as
        fractions of them.
    lock : float
        World units: the size of the locks that strands differ by together; half of each
        strand's difference is its lock's, half its own (:func:`strand_variation`).
    """

    ambient: float = 0.12
    diffuse: float = 0.6
    specular: float = 1.0
    shift: float = 5.0
    roughness: float = 8.0
    azimuthal: float = 0.3
    ior: float = 1.55
    shift_spread: float = 1.5
    roughness_spread: float = 0.2
    strength_spread: float = 0.3
    lock: float = 0.04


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


def longitudinal_variance(beta_m: ArrayLike) -> NDArray[np.float64]:
    """``v0``, the variance of the R lobe, for a longitudinal roughness ``βm`` (a number, or
    one per strand)."""
    b = np.asarray(beta_m, dtype=np.float64)
    return (0.726 * b + 0.812 * b ** 2 + 3.7 * b ** 20) ** 2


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


def longitudinal(sin_a: ArrayLike, cos_a: ArrayLike, sin_o: ArrayLike, cos_o: ArrayLike,
                 v: ArrayLike) -> NDArray[np.floating]:
    """``M(a, θo)`` of variance ``v`` (a number, or an array that broadcasts; see the
    module), normalised so that ``∫ M cos θo dθo = 1`` over [−π/2, π/2] for every ``a``."""
    sa, ca, so, co = (np.asarray(x) for x in (sin_a, cos_a, sin_o, cos_o))
    dtype = np.result_type(sa, so, np.float32)
    var = np.asarray(v, dtype=np.float64)
    # log(1 / (2v sinh(1/v))), kept finite for narrow lobes
    scale = (-(np.log(2.0 * var) + 1.0 / var + np.log(0.5 * -np.expm1(-2.0 / var)))).astype(dtype)
    var = var.astype(dtype)
    a = np.asarray(ca * co / var, dtype=dtype)
    return np.exp(_log_i0(a) - sa * so / var + scale)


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
    c, s = np.cos(tilt).astype(sin_i.dtype), np.sin(tilt).astype(sin_i.dtype)
    return sin_i * c + cos_i * s, np.abs(cos_i * c - sin_i * s)


def _longitudinal_lobes(sin_i, sin_o, alpha, v0):
    """``M_0..M_3`` at ``θi``, ``θo`` (see the module), for the shift ``alpha`` (radians)
    and the R lobe's variance ``v0``: numbers, or arrays that broadcast."""
    cos_i = np.sqrt(np.maximum(1.0 - sin_i * sin_i, 0.0))
    cos_o = np.sqrt(np.maximum(1.0 - sin_o * sin_o, 0.0))
    alpha, v0 = np.asarray(alpha, dtype=np.float64), np.asarray(v0, dtype=np.float64)
    out = []
    for tilt, v in ((2.0 * alpha, v0), (-alpha, 0.25 * v0), (-4.0 * alpha, 4.0 * v0), (0.0 * alpha, 4.0 * v0)):
        sin_a, cos_a = _tilted(sin_i, cos_i, tilt)
        out.append(longitudinal(sin_a, cos_a, sin_o, cos_o, v))
    return out


def _shape(constants, variation=None):
    """The shift (radians) and the R lobe's variance: the constants', or per strand with a
    :func:`strand_variation` (n, 3), as (n, 1) arrays."""
    alpha = math.radians(constants.shift)
    beta_m = longitudinal_roughness(constants.roughness)
    if variation is None:
        return alpha, longitudinal_variance(beta_m)
    alpha = alpha + math.radians(constants.shift_spread) * variation[:, 0:1]
    beta_m = np.clip(beta_m * np.exp(constants.roughness_spread * variation[:, 1:2]), 0.02, 1.0)
    return alpha, longitudinal_variance(beta_m)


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
    m = _longitudinal_lobes(sin_i, sin_o, *_shape(constants))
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
    #: light across the fibre (θi = 0) that TT sends on, without absorption, and its mean path
    forward: float
    forward_path: float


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
    # TT across the fibre, over every azimuth (the table's half-turn twice, trapezoids)
    weights = np.full(TABLE_PHI, 2.0 * math.pi / (TABLE_PHI - 1))
    weights[[0, -1]] *= 0.5
    forward = float(q[1, 0] @ weights)
    forward_path = float((q[1, 0] * mean_path[0, 0]) @ weights) / forward
    return _Tables(np.concatenate([q, mean_path]).transpose(1, 2, 0).astype(np.float32), rest.astype(np.float32),
                   forward, forward_path)


def _bilinear(table, gx, gy):
    """``table`` (X, Y) or (X, Y, C) at fractional node coordinates ``gx``, ``gy`` (≥ 0, of
    one shape; beyond the last node, the last cell's slope) : ``gx.shape`` (+ (C,)), in
    ``gx``'s precision."""
    rows = table if table.ndim == 3 else table[..., None]
    x = np.ascontiguousarray(gx).reshape(-1)
    out = np.empty((len(x), rows.shape[2]), dtype=x.dtype)
    kernels().table(np.ascontiguousarray(rows, dtype=np.float32), x, np.ascontiguousarray(gy, dtype=x.dtype).reshape(-1),
                    out)
    return out.reshape(gx.shape + rows.shape[2:]) if table.ndim == 3 else out.reshape(gx.shape)


def lobes(t: ArrayLike, wi: ArrayLike, wo: ArrayLike, sigma_a: ArrayLike, constants: FibreConstants,
          shape: tuple[ArrayLike, ArrayLike] | None = None) -> tuple[NDArray[np.floating], ...]:
    """:func:`scattering` read from the tables: ``(R, TT, TRT, rest)``, each ``(…, 3)``,
    in the precision of ``t`` (float32 or float64). ``shape``, if given, is the shift
    (radians) and R's variance ``v0`` in place of the constants', arrays that broadcast
    against the directions' leading axes (one per strand)."""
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
    m = _longitudinal_lobes(sin_i, sin_o, *(shape or _shape(constants)))
    r = np.broadcast_to((m[0] * az[..., 0])[..., None], sigma.shape)
    tt = (m[1] * az[..., 1])[..., None] * np.exp(-sigma * az[..., 3, None])
    trt = (m[2] * az[..., 2])[..., None] * np.exp(-sigma * az[..., 4, None])
    return r, tt, trt, (m[3] / dtype.type(2.0 * math.pi))[..., None] * rest.astype(dtype, copy=False)


# --- shading ------------------------------------------------------------------------------------

#: Plane waves that make the locks' noise.
LOCK_WAVES = 24


def strand_variation(roots: ArrayLike, seed: int, lock: float) -> NDArray[np.float64]:
    """Three numbers per strand, each of mean 0 and variance 1, that make its shift,
    roughness and strength differ from its neighbours' : (n, 3).

    Each is ``(f(root) + g) / √2``: ``g`` the strand's own normal deviate, ``f`` a smooth
    random field over the roots' world positions — a sum of :data:`LOCK_WAVES` plane waves
    of random direction and phase, wavelengths about ``2π · lock`` — so that strands
    rooted near each other (a lock) vary together, whichever patch they are in. Seeded by
    the hairstyle's ``seed``.
    """
    roots = np.asarray(roots, dtype=np.float64).reshape(-1, 3)
    rng = np.random.default_rng(np.random.SeedSequence(seed, spawn_key=(STREAM_LIGHT,)))
    k = rng.normal(size=(3, LOCK_WAVES, 3)) / max(lock, 1e-6)
    phase = rng.uniform(0.0, 2.0 * math.pi, size=(3, LOCK_WAVES))
    field = np.sqrt(2.0 / LOCK_WAVES) * np.cos(np.einsum("nd,cwd->ncw", roots, k) + phase).sum(axis=-1)
    own = rng.normal(size=(len(roots), 3))
    return (field + own) / math.sqrt(2.0)


def forward_loss(sigma_a: ArrayLike, constants: FibreConstants) -> NDArray[np.float64]:
    """The share of the light a fibre of absorption ``sigma_a`` (…, 3) stops when a ray
    from a light crosses it: all but what it sends on through itself (TT, across the
    fibre, every direction out) : (…, 3)."""
    tables = _tables(float(constants.azimuthal), float(constants.ior))
    return 1.0 - tables.forward * np.exp(-np.asarray(sigma_a, dtype=np.float64) * tables.forward_path)


def fibre(points: ArrayLike, base: ArrayLike, shadow: ArrayLike, *, eye: ArrayLike, lights: Sequence[Light],
          constants: FibreConstants, paths: LightPaths | None = None, sky: Sky | None = None,
          skin: ArrayLike = (0.0, 0.0, 0.0), seed: int = 0,
          progress: Callable[[int, int], object] | None = None) -> NDArray[np.float64]:
    """Shaded colour of every strand sample under the fibre model : (n, K, 3), not clipped.

    Each light, of colour ``E`` (irradiance ``π E``, see :class:`~tsvpov.shade.lights.Light`),
    reaches a sample through the hair and past the head in ``paths``: ``V = head ·
    exp(−crossings · loss)`` per channel, ``loss`` being :func:`forward_loss` of the
    sample's own colour. It gives

    * ``π · specular · V · E · Σ_p S_p`` — scattered once (:func:`lobes`, with the
      absorption of the sample's base colour, :func:`absorption`);
    * ``diffuse · base · V' · E · wrap`` — scattered among many fibres, whose colour the
      base colour is (:func:`absorption`): ``V'`` loses :data:`SPREAD_LOSS` of what ``V``
      loses per hair, and ``wrap = (o·l + WRAP) / (1 + WRAP)``, ``o`` the direction the
      sample's sky is most open in (``sky.towards``), ``l`` the light's;

    and the surroundings add ``base · (ambient · sky.seen + skin · sky.head)``: the sky the
    sample sees and the head beside it, as bright as ``skin``. Without ``paths`` (§4.2's
    shadow alone) ``V = V' = 1``, ``wrap`` is the fibre's own ``cos θi``, only the ambient
    term is added and the shadow multiplies everything, as in
    :func:`~tsvpov.shade.shading.kajiya_kay`. Strands differ in light by
    :func:`strand_variation` of the ``seed``. ``progress(done, total)`` is told the strands
    shaded as each block is.
    """
    points = np.asarray(points, dtype=np.float64)
    base = np.broadcast_to(per_sample(base), points.shape)
    shadow = np.asarray(shadow, dtype=np.float64)
    out = np.empty(points.shape)
    # in single precision and in blocks of strands: the lobes' transcendentals dominate, and
    # their temporaries stay small enough to be reused from cache
    step = max(1, FIBRE_BLOCK // max(points.shape[1], 1))
    done = counter(progress, points.shape[0])
    varies = constants.shift_spread > 0 or constants.roughness_spread > 0 or constants.strength_spread > 0
    variation = strand_variation(points[:, 0], seed, constants.lock) if varies and points.shape[1] else None

    def block(a):  # blocks are independent: shaded side by side
        rows = slice(a, a + step)
        light_paths = None if paths is None else LightPaths(paths.crossings[rows], paths.head[rows])
        out[rows] = _fibre_block(points[rows].astype(np.float32), base[rows].astype(np.float32),
                                 shadow[rows].astype(np.float32), eye, lights, constants, light_paths,
                                 None if sky is None else Sky(sky.seen[rows], sky.towards[rows], sky.head[rows]),
                                 skin, None if variation is None else variation[rows])
        done(len(out[rows]))

    in_parallel(block, range(0, points.shape[0], step))
    return out


#: Strand samples shaded at once by the fibre model.
FIBRE_BLOCK = 1 << 15
#: The multiply scattered light loses this share of what the direct light loses per hair
#: crossed: it goes round the hairs as well as through them.
SPREAD_LOSS = 0.5
#: How far round the hair's volume the multiply scattered light wraps: it reaches
#: ``(n·l + WRAP) / (1 + WRAP)`` of the way (``n`` the open side, ``l`` the light).
WRAP = 0.5


def _fibre_block(points, base, shadow, eye, lights, constants, paths, sky, skin, variation):
    t = tangents(points)
    wo = towards(eye, points)
    sigma = absorption(base, constants.azimuthal).astype(np.float32)
    loss = forward_loss(sigma, constants).astype(np.float32)
    shape = _shape(constants, variation)
    strength = np.float32(math.pi * constants.specular)
    if variation is not None:
        strength = strength * np.maximum(1.0 + constants.strength_spread * variation[:, 2], 0.0)[:, None, None]
    single = np.zeros(points.shape, dtype=np.float32)
    multiple = np.zeros(points.shape, dtype=np.float32)
    for i, light in enumerate(lights):  # a loop over lights, not over samples
        wi = towards(light.position, points)
        color = np.asarray(light.color, dtype=np.float32)
        spread = color
        if paths is not None:
            color = paths.head[..., i, None] * np.exp(-paths.crossings[..., i, None] * loss) * color
            spread = paths.head[..., i, None] * np.exp(-paths.crossings[..., i, None] * loss * np.float32(SPREAD_LOSS)) * spread
        single += sum(lobes(t, wi, wo, sigma, constants, shape)) * color
        if sky is None:  # no volume to wrap round: a fibre's own cosine
            wraps = np.sqrt(np.clip(1.0 - np.einsum("nkd,nkd->nk", t, wi) ** 2, 0.0, 1.0))
        else:
            wraps = np.maximum((np.einsum("nkd,nkd->nk", sky.towards, wi) + np.float32(WRAP)) / np.float32(1 + WRAP), 0)
        multiple += wraps[..., None] * spread
    lit = (strength * single).astype(np.float32) + np.float32(constants.diffuse) * base * multiple
    if paths is None:
        return (base * np.float32(constants.ambient) + lit) * shadow[..., None]
    if sky is None:
        return base * np.float32(constants.ambient) + lit
    around = np.float32(constants.ambient) * sky.seen + np.asarray(skin, dtype=np.float32) * sky.head
    return base * around + lit
