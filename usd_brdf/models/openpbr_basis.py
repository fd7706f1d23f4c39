"""The OpenPBR fit's colour-free columns on a set of pairs, compiled (numba): a loop over
the pairs per lobe instead of some hundred NumPy passes per evaluation.

The same formulas as :mod:`usd_brdf.models.openpbr` (``dielectric_reflection``,
``eon_terms``, ``zeltner_sheen`` and the layering of ``openpbr_f``), pair by pair; local
frame normal +Z, tangent +X, values in 1/sr without the cosine. For the shape parameters
of :mod:`usd_brdf.models.openpbr_fit`, :meth:`Lobes.columns` gives ``P`` (the fuzz lobe), ``Q``
(the specular lobe under the fuzz and coat throughputs), ``S`` and ``M`` (the EON single-
and multiple-scattering shapes under the specular, coat and fuzz, over pi) and ``C`` (the
coat lobe, white, under the fuzz), so that per channel
``f = z P + C + U(x) (s Q + x S + m(x) M)``. ``tests/models/test_openpbr.py`` checks them
against ``openpbr_f``.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from .openpbr import EPS, FUJII_1, FUJII_2, GGX_ALBEDO_FIT


@njit(cache=True)
def _fresnel(c, ior):
    g2 = ior * ior + c * c - 1.0
    if g2 < 0.0:
        return 1.0
    g = math.sqrt(g2)
    a = (g - c) / (g + c)
    b = ((g + c) * c - 1.0) / ((g - c) * c + 1.0)
    return 0.5 * a * a * (1.0 + b * b)


@njit(cache=True)
def _albedo_terms(k, x):
    """``(A, B)`` of ``mx_ggx_dir_albedo_analytic`` from its per-alpha coefficients ``k`` (3, 4)."""
    r0 = k[0, 0] + x * (k[1, 0] + x * k[2, 0])
    r1 = k[0, 1] + x * (k[1, 1] + x * k[2, 1])
    r2 = k[0, 2] + x * (k[1, 2] + x * k[2, 2])
    r3 = k[0, 3] + x * (k[1, 3] + x * k[2, 3])
    return min(max(r0 / r2, 0.0), 1.0), min(max(r1 / r3, 0.0), 1.0)


def albedo_coefficients(alpha: float) -> np.ndarray:
    """The constant, linear and quadratic coefficients in ``mu_o`` (3, 4) of the GGX albedo fit at ``alpha``."""
    c = GGX_ALBEDO_FIT
    y, y2 = alpha, alpha * alpha
    return np.array([c[0] + c[2] * y + c[5] * y2, c[1] + c[3] * y + c[7] * y2, c[4] + c[6] * y + c[8] * y2])


@njit(cache=True)
def _lam(wx, wy, wz, c, s, ax2, ay2):
    x, y = c * wx + s * wy, -s * wx + c * wy
    z2 = max(wz * wz, 1e-300)
    return 0.5 * (math.sqrt(1.0 + (ax2 * x * x + ay2 * y * y) / z2) - 1.0)


@njit(cache=True)
def _dielectric(wi, wo, h, n_l, n_v, v_h, ax, ay, c, s, ior, f0, f90, k):
    """``(f, E(wo))`` of ``dielectric_reflection`` for one pair."""
    hx, hy = c * h[0] + s * h[1], -s * h[0] + c * h[1]
    denom = hx * hx / (ax * ax) + hy * hy / (ay * ay) + h[2] * h[2]
    d = 1.0 / (math.pi * ax * ay * denom * denom)
    ax2, ay2 = ax * ax, ay * ay
    g2 = 1.0 / (1.0 + _lam(wi[0], wi[1], wi[2], c, s, ax2, ay2) + _lam(wo[0], wo[1], wo[2], c, s, ax2, ay2))
    fresnel = _fresnel(v_h, ior)
    a, b = _albedo_terms(k, n_v)
    e_ss = a + b
    comp = 1.0 + fresnel * (1.0 - e_ss) / e_ss
    f = d * fresnel * g2 * comp / (4.0 * n_v * n_l)
    comp_v = 1.0 + _fresnel(n_v, ior) * (1.0 - e_ss) / e_ss
    return f, (f0 * a + f90 * b) * comp_v


@njit(cache=True)
def _fujii_angular(cos_theta):
    """The roughness-free part ``gg`` of Fujii's directional albedo ``a (1 + roughness gg / pi)``."""
    si = math.sqrt(max(0.0, 1.0 - cos_theta * cos_theta))
    return si * (math.acos(min(max(cos_theta, -1.0), 1.0)) - si * cos_theta) \
        + 2.0 * ((si / cos_theta) * (1.0 - si * si * si) - si) / 3.0


#: Columns of the per-pair geometry (:func:`pair_geometry`).
H0, H1, H2, N_L, N_V, V_H, ST, GG_L, GG_V, LTC0, LTC1, LTC2 = range(12)


@njit(cache=True)
def pair_geometry(wi, wo):
    """The parameter-free quantities of each pair (N, 12), columns as named above: the half
    vector, the clamped cosines and ``wo . h``, EON's ``s / t``, Fujii's angular terms and
    ``wi`` in the LTC sheen's frame."""
    n = wi.shape[0]
    out = np.empty((n, 12))
    for p in range(n):
        l, v = wi[p], wo[p]
        h0, h1, h2 = l[0] + v[0], l[1] + v[1], l[2] + v[2]
        norm = max(math.sqrt(h0 * h0 + h1 * h1 + h2 * h2), 1e-300)
        h0, h1, h2 = h0 / norm, h1 / norm, h2 / norm
        n_l = min(max(l[2], EPS), 1.0)
        n_v = min(max(v[2], EPS), 1.0)
        st = l[0] * v[0] + l[1] * v[1] + l[2] * v[2] - n_l * n_v
        if st > 0.0:
            st = st / max(n_l, n_v)
        xx, xy = v[0], v[1]
        length = math.sqrt(xx * xx + xy * xy)
        if length > 0.0:
            xx, xy = xx / length, xy / length
        else:
            xx, xy = 1.0, 0.0
        out[p, H0], out[p, H1], out[p, H2] = h0, h1, h2
        out[p, N_L], out[p, N_V] = n_l, n_v
        out[p, V_H] = min(max(v[0] * h0 + v[1] * h1 + v[2] * h2, EPS), 1.0)
        out[p, ST] = st
        out[p, GG_L], out[p, GG_V] = _fujii_angular(n_l), _fujii_angular(n_v)
        out[p, LTC0], out[p, LTC1], out[p, LTC2] = l[0] * xx + l[1] * xy, -l[0] * xy + l[1] * xx, l[2]
    return out


@njit(cache=True)
def _zeltner(n_v, n_l, w0, w1, w2, y):
    """``(f, E(mu_o))`` of ``zeltner_sheen`` for one pair (``w`` the light direction in the LTC frame)."""
    x = n_v
    a_inv = (2.58126 * x + 0.813703 * y) * y / (1.0 + 0.310327 * x * x + 2.60994 * x * y)
    b_inv = math.sqrt(max(1.0 - x, 0.0)) * (y - 1.0) * y ** 3 / (0.0000254053 + 1.71228 * x - 1.71506 * x * y
                                                                  + 1.34174 * y * y)
    wx, wy = a_inv * w0 + b_inv * w2, a_inv * w1
    len2 = wx * wx + wy * wy + w2 * w2
    q = a_inv / len2
    d = max(w2, 0.0) / math.pi * q * q
    s = y * (0.0206607 + 1.58491 * y) / (0.0379424 + y * (1.32227 + y))
    m = y * (-0.193854 + y * (-1.14885 + y * (1.7932 - 0.95943 * y * y))) / (0.046391 + y)
    o = y * (0.000654023 + (-0.0207818 + 0.119681 * y) * y) / (1.26264 + y * (-1.92021 + y))
    t = (n_v - m) / s
    albedo = math.exp(-0.5 * t * t) / (s * math.sqrt(2.0 * math.pi)) + o
    return albedo * d / n_l, albedo


def _lobe(alpha_x: float, alpha_y: float, rotation: float, ior: float) -> np.ndarray:
    f0 = ((ior - 1.0) / (ior + 1.0)) ** 2
    return np.array([alpha_x, alpha_y, np.cos(rotation), np.sin(rotation), ior, f0, 0.0 if ior == 1.0 else 1.0])


@njit(cache=True)
def _dielectric_lobe(wi, wo, geo, lobe, k, out):
    """``out[:, 0]`` the lobe ``f``, ``out[:, 1]`` its throughput albedo ``E(wo)`` (:func:`_dielectric`)."""
    for p in range(wi.shape[0]):
        g = geo[p]
        out[p, 0], out[p, 1] = _dielectric(wi[p], wo[p], g[H0:H2 + 1], g[N_L], g[N_V], g[V_H], lobe[0], lobe[1],
                                           lobe[2], lobe[3], lobe[4], lobe[5], lobe[6], k)


@njit(cache=True)
def _eon_lobe(geo, rho, out):
    """``out[:, 0]`` EON's single-scattering lobe per unit albedo, ``out[:, 1]`` its multiple-scattering shape."""
    a = 1.0 / (1.0 + FUJII_1 * rho)
    e_avg = a * (1.0 + FUJII_2 * rho)
    for p in range(geo.shape[0]):
        g = geo[p]
        out[p, 0] = a * (1.0 + rho * g[ST])
        e_l, e_v = a * (1.0 + rho * g[GG_L] / math.pi), a * (1.0 + rho * g[GG_V] / math.pi)
        out[p, 1] = max(EPS, 1.0 - e_v) * max(EPS, 1.0 - e_l) / max(EPS, 1.0 - e_avg)


@njit(cache=True)
def _fuzz_lobe(geo, roughness, out):
    """``out[:, 0]`` the sheen ``f``, ``out[:, 1]`` its albedo ``E(mu_o)`` (:func:`_zeltner`)."""
    for p in range(geo.shape[0]):
        g = geo[p]
        out[p, 0], out[p, 1] = _zeltner(g[N_V], g[N_L], g[LTC0], g[LTC1], g[LTC2], roughness)


@njit(cache=True)
def _assemble(spec, eon, fuzz, fuzz_weight, coat, coat_weight, out_b, out_c):
    """The columns of :meth:`Lobes.columns` from the lobes (``fuzz``/``coat`` unused at weight 0)."""
    for p in range(spec.shape[0]):
        t_coat, f_coat = 1.0, 0.0
        if coat_weight > 0.0:
            f_coat, t_coat = coat[p, 0], 1.0 - coat_weight * coat[p, 1]
        t_fuzz, f_fuzz = 1.0, 0.0
        if fuzz_weight > 0.0:
            f_fuzz, t_fuzz = fuzz[p, 0], 1.0 - fuzz_weight * fuzz[p, 1]
        under = t_fuzz * t_coat
        spread = under * (1.0 - spec[p, 1]) / math.pi
        out_b[p, 0] = f_fuzz
        out_b[p, 1] = under * spec[p, 0]
        out_b[p, 2] = spread * eon[p, 0]
        out_b[p, 3] = spread * eon[p, 1]
        out_c[p] = t_fuzz * coat_weight * f_coat


class Lobes:
    """The columns on fixed pairs (N, 3 each, upper hemisphere), each lobe's arrays kept by its
    own parameters: a fit's finite differences in one shape parameter recompute only the lobe
    it changes (the fuzz weight and the coat colour none)."""

    LIMIT = 96

    def __init__(self, wi: np.ndarray, wo: np.ndarray):
        self.wi = np.ascontiguousarray(wi, dtype=np.float64)
        self.wo = np.ascontiguousarray(wo, dtype=np.float64)
        self.geometry = pair_geometry(self.wi, self.wo)
        self._cache: dict = {}
        self._zeros = np.zeros((len(self.wi), 2))

    def _lobe(self, key, make):
        found = self._cache.get(key)
        if found is None:
            if len(self._cache) >= self.LIMIT:
                self._cache.clear()
            found = np.empty((len(self.wi), 2))
            make(found)
            self._cache[key] = found
        return found

    def _dielectric(self, key, alpha_x, alpha_y, rotation, ior):
        lobe = _lobe(alpha_x, alpha_y, rotation, ior)
        k = albedo_coefficients(float(np.sqrt(alpha_x * alpha_y)))
        return self._lobe((key, alpha_x, alpha_y, rotation, ior),
                          lambda out: _dielectric_lobe(self.wi, self.wo, self.geometry, lobe, k, out))

    def columns(self, specular: tuple, coat: tuple | None, diffuse_roughness: float, fuzz: tuple,
                out: tuple[np.ndarray, np.ndarray]) -> tuple[np.ndarray, np.ndarray, float]:
        """``(B, C, E_avg)``: the columns ``P, Q, S, M`` (N, 4) and the coat lobe ``C`` (N,) into
        ``out``, and EON's average albedo. ``specular`` and ``coat`` are ``(alpha_x, alpha_y,
        rotation, ior)`` (the coat with its weight first; None for none), ``fuzz`` is
        ``(weight, roughness)``."""
        rho = float(diffuse_roughness)
        spec = self._dielectric("specular", *map(float, specular))
        eon = self._lobe(("eon", rho), lambda o: _eon_lobe(self.geometry, rho, o))
        fuzz_weight, fuzz_roughness = float(fuzz[0]), min(max(float(fuzz[1]), 0.01), 1.0)
        fuzz_lobe = self._zeros if fuzz_weight <= 0.0 else self._lobe(
            ("fuzz", fuzz_roughness), lambda o: _fuzz_lobe(self.geometry, fuzz_roughness, o))
        coat_weight = 0.0 if coat is None else float(coat[0])
        coat_lobe = self._zeros if coat_weight <= 0.0 else self._dielectric("coat", *map(float, coat[1:]))
        _assemble(spec, eon, fuzz_lobe, fuzz_weight, coat_lobe, coat_weight, *out)
        a = 1.0 / (1.0 + FUJII_1 * rho)
        return out[0], out[1], a * (1.0 + FUJII_2 * rho)
