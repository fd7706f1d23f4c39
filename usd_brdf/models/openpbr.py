"""OpenPBR Surface 1.1 reflection, as MaterialX's reference implementation computes it.

The lobes a fabric fit needs, opaque and non-metallic (transmission, subsurface,
metalness, thin film and emission at 0), evaluated as the MaterialX 1.39 node graph
``NG_open_pbr_surface_surfaceshader`` (``libraries/bxdf/open_pbr_surface.mtlx``) with
its GLSL closures (``libraries/pbrlib/genglsl``) compute them, in 1/sr without the
cosine, local frame normal +Z, tangent +X, ``wo`` the view direction V, ``wi`` the
light direction L. Layering is MaterialX's albedo scaling: a layer's base is weighted
by the top's throughput ``1 - weight E_top(wo)`` (E the top's directional albedo at
the view direction)::

    f = fuzz + (1 - w_f E_fuzz(wo)) [ coat + (1 - w_c E_coat(wo)) T_c K_c
                                       (specular + (1 - E_spec(wo)) diffuse) ]

* diffuse (``oren_nayar_diffuse_bsdf``, energy compensated): the OpenPBR spec's EON
  (Portsmouth et al. 2025, Fujii's improved Oren-Nayar plus a multiple-scattering
  lobe), ``base_weight base_color`` ... / pi; Lambert at ``base_diffuse_roughness`` 0.
* specular (``dielectric_bsdf``, R): anisotropic GGX ``D`` with OpenPBR's roughness
  mapping (``open_pbr_anisotropy``: ``alpha_t = r^2 sqrt(2 / (1 + (1 - a)^2))``,
  ``alpha_b = (1 - a) alpha_t``; the larger alpha is along the tangent), exact
  dielectric Fresnel at ``specular_ior`` (``specular_weight`` scales F0 through the
  modulated IOR of the graph), height-correlated Smith G2 (see below),
  Turquin's multiple-scattering compensation, tinted by
  ``specular_color``. The tangent is the mesh tangent rotated by ``specular_rotation``
  (radians, counter-clockwise about the normal), the graph's ``geometry_tangent``.
* coat (``dielectric_bsdf``, R, ``coat_weight``), untinted, at ``coat_ior`` and
  ``coat_roughness``/``coat_roughness_anisotropy`` about ``coat_rotation``; under it the
  base is multiplied by ``mix(1, coat_color, coat_weight)`` and by the darkening
  ``mix(1, (1 - K) / (1 - base_color K), coat_weight coat_darkening)``,
  ``K = 1 - (1 - F0_coat) / coat_ior^2``; the coat roughens the specular
  (``mix(r, min(1, 2 r_c^4 + r^4)^(1/4), coat_weight)``) and the specular IOR becomes
  the ratio to the coat's.
* fuzz (``sheen_bsdf`` mode ``zeltner``): Zeltner, Burley & Chiang, "Practical
  Multiple-Scattering Sheen Using Linearly Transformed Cosines" (2022), the rational
  fits of MaterialX's ``mx_microfacet_sheen.glsl``: ``f = w_f fuzz_color E(mu_o, r)
  D_ltc(wi) / cos(theta_i)``.

Differences from the GLSL, all deliberate: the layers' throughput uses the energy
compensation at ``F(wo . n)`` (the GLSL's indirect path, and the spec's
albedo-scaling); the GLSL's direct-light path uses ``F(wo . h)`` for it, which makes
the throughput depend on the light. The masking G2 is the anisotropic
height-correlated Smith term (Heitz 2014), as the spec, MDL's ``microfacet_ggx_smith_bsdf``
and OSL renderers have it; the GLSL uses the isotropic G2 at the mean alpha, which gains
up to ~35% energy at grazing along the rough direction. At IOR exactly 1 (no specular,
``specular_weight`` 0) the throughput albedo's F90 is 0, not the GLSL's 1 (which darkens
the base at grazing under a specular that reflects nothing). The EON diffuse uses the true
``wi . wo``, as the spec's EON does; the GLSL clamps it to [1e-8, 1], which gains up to
16% energy at grazing (measured: directional albedo 1.16 at 89 degrees for a white
base at roughness 1; 1.000 without the clamp). Nothing else differs (the GLSL's clamps
of the cosines to 1e-8 are kept).
"""

from __future__ import annotations

from dataclasses import dataclass, field, fields

import numpy as np

from .base import BrdfModel, as_rgb

EPS = 1e-8                       # MaterialX's M_FLOAT_EPS
FUJII_1 = 0.5 - 2.0 / (3.0 * np.pi)
FUJII_2 = 2.0 / 3.0 - 28.0 / (15.0 * np.pi)
SPECULAR_F0_MAX = 0.99999        # the graph's clamp of the weighted specular F0


@dataclass(frozen=True)
class OpenPbrSurface(BrdfModel):
    """OpenPBR Surface reflection (see the module docstring); input names are the spec's.

    Colours linear in :attr:`color_space`; ``specular_rotation`` and ``coat_rotation``
    in radians, counter-clockwise about the normal from the tangent +X.
    """

    base_weight: float = 1.0
    base_color: np.ndarray = field(default_factory=lambda: as_rgb(0.8))
    base_diffuse_roughness: float = 0.0
    specular_weight: float = 1.0
    specular_color: np.ndarray = field(default_factory=lambda: as_rgb(1.0))
    specular_roughness: float = 0.3
    specular_roughness_anisotropy: float = 0.0
    specular_ior: float = 1.5
    specular_rotation: float = 0.0
    fuzz_weight: float = 0.0
    fuzz_color: np.ndarray = field(default_factory=lambda: as_rgb(1.0))
    fuzz_roughness: float = 0.5
    coat_weight: float = 0.0
    coat_color: np.ndarray = field(default_factory=lambda: as_rgb(1.0))
    coat_roughness: float = 0.0
    coat_roughness_anisotropy: float = 0.0
    coat_ior: float = 1.6
    coat_darkening: float = 1.0
    coat_rotation: float = 0.0
    name: str = "open_pbr_surface"

    def __post_init__(self):
        for key in ("base_color", "specular_color", "fuzz_color", "coat_color"):
            object.__setattr__(self, key, as_rgb(getattr(self, key)))

    def inputs(self) -> dict[str, object]:
        """The OpenPBR inputs by spec name (colours as 3-tuples; rotations excluded)."""
        out = {}
        for f in fields(self):
            if f.name in ("name", "specular_rotation", "coat_rotation"):
                continue
            v = getattr(self, f.name)
            out[f.name] = tuple(float(c) for c in v) if isinstance(v, np.ndarray) else float(v)
        return out

    def _eval_upper(self, wi, wo):
        return openpbr_f(Geometry.of(wi, wo), self)


@dataclass(frozen=True)
class Geometry:
    """The parameter-free quantities of direction pairs (computed once per fit)."""

    wi: np.ndarray
    wo: np.ndarray
    h: np.ndarray          # half vector
    n_l: np.ndarray        # cos(theta_i), clamped to [EPS, 1]
    n_v: np.ndarray        # cos(theta_o), clamped to [EPS, 1]
    v_h: np.ndarray        # wo . h, clamped to [EPS, 1]
    l_v: np.ndarray        # wi . wo (not clamped: see the module docstring)
    ltc_w: np.ndarray      # wi in the frame (X in the plane of wo and n, Y, n) of the LTC sheen

    @staticmethod
    def of(wi: np.ndarray, wo: np.ndarray) -> "Geometry":
        h = wi + wo
        h = h / np.maximum(np.linalg.norm(h, axis=1, keepdims=True), 1e-300)
        n_l = np.clip(wi[:, 2], EPS, 1.0)
        n_v = np.clip(wo[:, 2], EPS, 1.0)
        x = np.stack([wo[:, 0], wo[:, 1], np.zeros(len(wo))], axis=1)
        length = np.linalg.norm(x, axis=1, keepdims=True)
        x = np.where(length > 0.0, x / np.maximum(length, 1e-300), np.array([1.0, 0.0, 0.0]))
        y = np.stack([-x[:, 1], x[:, 0], np.zeros(len(wo))], axis=1)
        ltc_w = np.stack([np.sum(wi * x, axis=1), np.sum(wi * y, axis=1), wi[:, 2]], axis=1)
        return Geometry(wi, wo, h, n_l, n_v, np.clip(np.sum(wo * h, axis=1), EPS, 1.0),
                        np.sum(wi * wo, axis=1), ltc_w)


def openpbr_f(g: Geometry, s: OpenPbrSurface, cache: dict | None = None) -> np.ndarray:
    """``f(wi, wo)`` (N, 3), 1/sr, no cosine, of ``s`` on the pairs of ``g`` (all upper hemisphere).

    ``cache`` (a dict kept by the caller for one ``g``) memoises each lobe's colour-free
    terms by its own parameters, so a fit's finite differences in one parameter recompute
    only the lobe it changes."""
    def lobe(key, fn, *args):
        if cache is None:
            return fn(g, *args)
        k = (key,) + args
        if k not in cache:
            if len(cache) > 64:
                cache.clear()
            cache[k] = fn(g, *args)
        return cache[k]

    spec_r = s.specular_roughness
    eta = s.specular_ior
    if s.coat_weight > 0.0:
        coated_r = min(1.0, 2.0 * s.coat_roughness**4 + spec_r**4) ** 0.25
        spec_r = spec_r + s.coat_weight * (coated_r - spec_r)
        ratio = s.specular_ior / s.coat_ior
        ratio = ratio if ratio > 1.0 else s.coat_ior / s.specular_ior
        eta = eta + s.coat_weight * (ratio - eta)
    eta = modulated_ior(eta, s.specular_weight)
    ax, ay = openpbr_anisotropy(spec_r, s.specular_roughness_anisotropy)
    f_spec, e_spec = lobe("specular", dielectric_reflection, ax, ay, s.specular_rotation, eta)
    diffuse = s.base_weight * eon_combine(lobe("diffuse", eon_terms, s.base_diffuse_roughness),
                                          np.maximum(s.base_color, 0.0)) / np.pi
    f = f_spec[:, None] * np.maximum(s.specular_color, 0.0)[None, :] + (1.0 - e_spec)[:, None] * diffuse
    if s.coat_weight > 0.0:
        cx, cy = openpbr_anisotropy(s.coat_roughness, s.coat_roughness_anisotropy)
        f_coat, e_coat = lobe("coat", dielectric_reflection, cx, cy, s.coat_rotation, s.coat_ior)
        under = coat_attenuation(s)[None, :] * (1.0 - s.coat_weight * e_coat)[:, None]
        f = s.coat_weight * f_coat[:, None] + under * f
    if s.fuzz_weight > 0.0:
        f_fuzz, e_fuzz = lobe("fuzz", zeltner_sheen, s.fuzz_roughness)
        f = s.fuzz_weight * f_fuzz[:, None] * s.fuzz_color[None, :] + (1.0 - s.fuzz_weight * e_fuzz)[:, None] * f
    return f


def coat_attenuation(s: OpenPbrSurface) -> np.ndarray:
    """What the coat does to the base below it: ``mix(1, coat_color, w_c)`` times the darkening."""
    f0 = ior_to_f0(s.coat_ior)
    k = 1.0 - (1.0 - f0) / (s.coat_ior * s.coat_ior)
    darkening = (1.0 - k) / (1.0 - s.base_color * k)
    mix = s.coat_weight * s.coat_darkening
    return (1.0 + s.coat_weight * (s.coat_color - 1.0)) * (1.0 + mix * (darkening - 1.0))


def openpbr_anisotropy(roughness: float, anisotropy: float) -> tuple[float, float]:
    """``(alpha_t, alpha_b)`` of the graph's ``open_pbr_anisotropy`` node, each clamped to [EPS, 1]."""
    inv = 1.0 - anisotropy
    alpha_t = roughness * roughness * np.sqrt(2.0 / (1.0 + inv * inv))
    return float(np.clip(alpha_t, EPS, 1.0)), float(np.clip(inv * alpha_t, EPS, 1.0))


def ior_to_f0(ior: float) -> float:
    return ((ior - 1.0) / (ior + 1.0)) ** 2


def f0_to_ior(f0: float) -> float:
    """The IOR (> 1) whose normal-incidence reflectance is ``f0``."""
    r = np.sqrt(np.clip(f0, 0.0, SPECULAR_F0_MAX))
    return float((1.0 + r) / (1.0 - r))


def modulated_ior(eta: float, weight: float) -> float:
    """The graph's ``modulated_eta_s``: the IOR whose F0 is ``weight`` times ``eta``'s (clamped)."""
    f0 = float(np.clip(weight * ior_to_f0(eta), 0.0, SPECULAR_F0_MAX))
    e = np.sign(eta - 1.0) * np.sqrt(f0)
    return float((1.0 + e) / (1.0 - e))


def fresnel_dielectric(cos_theta: np.ndarray, ior: float) -> np.ndarray:
    """Unpolarised dielectric Fresnel reflectance (``mx_fresnel_dielectric``; 1 under TIR)."""
    c = cos_theta
    g2 = ior * ior + c * c - 1.0
    g = np.sqrt(np.maximum(g2, 0.0))
    r = 0.5 * ((g - c) / (g + c)) ** 2 * (1.0 + (((g + c) * c - 1.0) / ((g - c) * c + 1.0)) ** 2)
    return np.where(g2 < 0.0, 1.0, r)


GGX_ALBEDO_FIT = np.array([[0.1003, 0.9345, 1.0, 1.0], [-0.6303, -2.323, -1.765, 0.2281], [9.748, 2.229, 8.263, 15.94],
                           [-2.038, -3.748, 11.53, -55.83], [29.34, 1.424, 28.96, 13.08],
                           [-8.245, -0.7684, -7.507, 41.26], [-26.44, 1.436, -36.11, 54.9],
                           [19.99, 0.2913, 15.86, 300.2], [-5.448, 0.6286, 33.37, -285.1]])


def ggx_albedo_terms(n_v: np.ndarray, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of ``mx_ggx_dir_albedo_analytic`` (GGX directional albedo ``F0 A + F90 B``,
    a rational fit in ``mu_o`` and alpha), each clamped to [0, 1]."""
    c = GGX_ALBEDO_FIT
    y, y2 = alpha, alpha * alpha
    k0 = c[0] + c[2] * y + c[5] * y2        # the constant, x and x^2 coefficients of each column
    k1 = c[1] + c[3] * y + c[7] * y2
    k2 = c[4] + c[6] * y + c[8] * y2
    x = n_v
    r = [k0[j] + x * (k1[j] + x * k2[j]) for j in range(4)]
    return np.clip(r[0] / r[2], 0.0, 1.0), np.clip(r[1] / r[3], 0.0, 1.0)


def ggx_dir_albedo(n_v: np.ndarray, alpha: float, f0, f90) -> np.ndarray:
    """``mx_ggx_dir_albedo_analytic``: ``F0 A + F90 B``."""
    a, b = ggx_albedo_terms(n_v, alpha)
    return f0 * a + f90 * b


def dielectric_reflection(g: Geometry, alpha_x: float, alpha_y: float, rotation: float, ior: float):
    """The GGX dielectric reflection lobe (scalar, untinted, no cosine) and its throughput
    albedo ``E(wo)`` (with Turquin's compensation), as ``mx_dielectric_bsdf`` (R mode)."""
    c, s = np.cos(rotation), np.sin(rotation)
    ax2, ay2 = alpha_x * alpha_x, alpha_y * alpha_y
    hx, hy = c * g.h[:, 0] + s * g.h[:, 1], -s * g.h[:, 0] + c * g.h[:, 1]
    denom = hx * hx / ax2 + hy * hy / ay2 + g.h[:, 2] ** 2
    d = 1.0 / (np.pi * alpha_x * alpha_y * denom * denom)
    g2 = 1.0 / (1.0 + _lambda(g.wi, c, s, ax2, ay2) + _lambda(g.wo, c, s, ax2, ay2))
    avg = float(np.sqrt(alpha_x * alpha_y))
    fresnel = fresnel_dielectric(g.v_h, ior)
    a, b = ggx_albedo_terms(g.n_v, avg)
    e_ss = a + b
    comp = 1.0 + fresnel * (1.0 - e_ss) / e_ss
    f = d * fresnel * g2 * comp / (4.0 * g.n_v * g.n_l)
    comp_v = 1.0 + fresnel_dielectric(g.n_v, ior) * (1.0 - e_ss) / e_ss
    albedo = (ior_to_f0(ior) * a + (0.0 if ior == 1.0 else 1.0) * b) * comp_v
    return f, albedo


def _lambda(w: np.ndarray, c: float, s: float, ax2: float, ay2: float) -> np.ndarray:
    """Smith ``Lambda(w)`` of anisotropic GGX whose tangent is +X rotated by (cos ``c``, sin ``s``)."""
    x, y = c * w[:, 0] + s * w[:, 1], -s * w[:, 0] + c * w[:, 1]
    z2 = np.maximum(w[:, 2] ** 2, 1e-300)
    return 0.5 * (np.sqrt(1.0 + (ax2 * x * x + ay2 * y * y) / z2) - 1.0)


def fujii_dir_albedo(cos_theta: np.ndarray, roughness: float) -> np.ndarray:
    a = 1.0 / (1.0 + FUJII_1 * roughness)
    si = np.sqrt(np.maximum(0.0, 1.0 - cos_theta**2))
    gg = si * (np.arccos(np.clip(cos_theta, -1.0, 1.0)) - si * cos_theta) \
        + 2.0 * ((si / cos_theta) * (1.0 - si**3) - si) / 3.0
    return a + roughness * a * gg / np.pi


def eon_diffuse(g: Geometry, roughness: float, color: np.ndarray) -> np.ndarray:
    """``mx_oren_nayar_compensated_diffuse`` (N, 3): the EON reflectance times pi (divide by pi for f)."""
    return eon_combine(eon_terms(g, roughness), color)


def eon_terms(g: Geometry, roughness: float):
    """The colour-free parts of EON: the single-scattering lobe per unit albedo, the
    multiple-scattering shape and the average albedo ``E_avg``."""
    s = g.l_v - g.n_l * g.n_v
    stinv = np.where(s > 0.0, s / np.maximum(g.n_l, g.n_v), s)
    a = 1.0 / (1.0 + FUJII_1 * roughness)
    e_v, e_l = fujii_dir_albedo(g.n_v, roughness), fujii_dir_albedo(g.n_l, roughness)
    e_avg = a * (1.0 + FUJII_2 * roughness)
    shape = np.maximum(EPS, 1.0 - e_v) * np.maximum(EPS, 1.0 - e_l) / max(EPS, 1.0 - e_avg)
    return a * (1.0 + roughness * stinv), shape, e_avg


def eon_combine(terms, color: np.ndarray) -> np.ndarray:
    single, shape, e_avg = terms
    multi_color = color**2 * e_avg / (1.0 - color * max(0.0, 1.0 - e_avg))
    return color[None, :] * single[:, None] + multi_color[None, :] * shape[:, None]


def zeltner_albedo(n_v: np.ndarray, roughness: float) -> np.ndarray:
    """``mx_zeltner_sheen_dir_albedo``: the Gaussian fit of the LTC sheen's directional albedo."""
    y = roughness
    s = y * (0.0206607 + 1.58491 * y) / (0.0379424 + y * (1.32227 + y))
    m = y * (-0.193854 + y * (-1.14885 + y * (1.7932 - 0.95943 * y * y))) / (0.046391 + y)
    o = y * (0.000654023 + (-0.0207818 + 0.119681 * y) * y) / (1.26264 + y * (-1.92021 + y))
    return np.exp(-0.5 * ((n_v - m) / s) ** 2) / (s * np.sqrt(2.0 * np.pi)) + o


def zeltner_ltc(n_v: np.ndarray, roughness: float) -> tuple[np.ndarray, np.ndarray]:
    """The inverse LTC matrix coefficients ``(aInv, bInv)`` (rational fits)."""
    x, y = n_v, roughness
    a_inv = (2.58126 * x + 0.813703 * y) * y / (1.0 + 0.310327 * x * x + 2.60994 * x * y)
    b_inv = np.sqrt(np.maximum(1.0 - x, 0.0)) * (y - 1.0) * y**3 / (0.0000254053 + 1.71228 * x - 1.71506 * x * y
                                                                      + 1.34174 * y * y)
    return a_inv, b_inv


def zeltner_sheen(g: Geometry, roughness: float):
    """The LTC sheen ``E(mu_o) D_ltc(wi) / cos(theta_i)`` (scalar, no cosine) and its albedo ``E(mu_o)``."""
    r = float(np.clip(roughness, 0.01, 1.0))
    a_inv, b_inv = zeltner_ltc(g.n_v, r)
    w = g.ltc_w
    wx = a_inv * w[:, 0] + b_inv * w[:, 2]
    wy = a_inv * w[:, 1]
    len2 = wx * wx + wy * wy + w[:, 2] ** 2
    d = np.maximum(w[:, 2], 0.0) / np.pi * (a_inv / len2) ** 2
    albedo = zeltner_albedo(g.n_v, r)
    return albedo * d / g.n_l, albedo
