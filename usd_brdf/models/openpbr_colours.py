"""The colour solve of the OpenPBR fit's variable projection, compiled (numba).

Per channel, the model of :mod:`usd_brdf.models.openpbr_fit` is
``z P + C + U(x) (s Q + x S + m(x) M)`` with the base colour ``x`` in [0, 1], the
specular colour ``s`` in [0, 1] and ``z`` (fuzz weight times fuzz colour) in
[0, fuzz weight]. Given the 4 x 4 inner products ``G`` of the columns ``P, Q, S, M``
(over the fit's pairs: cosine-weighted by the pairs' distribution), their products ``r``
with the target minus ``C`` and that target's squared norm, :func:`best_colours` finds
``(x, s, z)`` without touching the pairs: for a base colour, ``(z, s)`` is a box-bounded
linear least-squares problem with a closed form (:func:`_box`); the base colour is searched
(a grid, then golden sections to 1e-10, so the result moves continuously with the shape
parameters).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

GRID = 17          # base-colour values of the first search
GOLDEN = 48        # golden-section steps around the best of them (0.618^48: 1e-10 of the bracket)


@njit(cache=True)
def _u(x, coat_weight, coat_color, coat_ior, darkening):
    """The coat's factor on the layers under it (colour and darkening) for base colour ``x``."""
    if coat_weight <= 0.0:
        return 1.0
    f0 = ((coat_ior - 1.0) / (coat_ior + 1.0)) ** 2
    k = 1.0 - (1.0 - f0) / (coat_ior * coat_ior)
    dark = (1.0 - k) / (1.0 - x * k)
    mix = coat_weight * darkening
    return (1.0 + coat_weight * (coat_color - 1.0)) * (1.0 + mix * (dark - 1.0))


@njit(cache=True)
def _m(x, e_avg):
    """EON's multiple-scattering colour for base colour ``x``."""
    return x * x * e_avg / (1.0 - x * max(0.0, 1.0 - e_avg))


@njit(cache=True)
def _box(g, r0, r1, r2, r3, yy, x, z_max, coat_weight, coat_color, coat_ior, darkening, e_avg):
    """``(cost, s, z)`` for base colour ``x``: the best ``z`` in [0, z_max] and ``s`` in [0, 1]."""
    u = _u(x, coat_weight, coat_color, coat_ior, darkening)
    ux, um = u * x, u * _m(x, e_avg)
    a11, a12, a22 = g[0, 0], u * g[0, 1], u * u * g[1, 1]
    b1 = r0 - ux * g[0, 2] - um * g[0, 3]
    b2 = u * (r1 - ux * g[1, 2] - um * g[1, 3])
    const = yy - 2.0 * (ux * r2 + um * r3) + ux * ux * g[2, 2] + 2.0 * ux * um * g[2, 3] + um * um * g[3, 3]
    best_c, best_s, best_z = np.inf, 0.0, 0.0
    det = a11 * a22 - a12 * a12
    if det > 1e-14 * a11 * a22 and det > 0.0:
        z = (b1 * a22 - b2 * a12) / det
        s = (b2 * a11 - b1 * a12) / det
        if 0.0 <= z <= z_max and 0.0 <= s <= 1.0:
            return const - 2.0 * (z * b1 + s * b2) + z * z * a11 + 2.0 * z * s * a12 + s * s * a22, s, z
    for edge in range(4):
        if edge < 2:                        # z at a bound, s clipped
            z = 0.0 if edge == 0 else z_max
            s = (b2 - z * a12) / a22 if a22 > 0.0 else 0.0
            s = min(max(s, 0.0), 1.0)
        else:                               # s at a bound, z clipped
            s = 0.0 if edge == 2 else 1.0
            z = (b1 - s * a12) / a11 if a11 > 0.0 else 0.0
            z = min(max(z, 0.0), z_max)
        c = const - 2.0 * (z * b1 + s * b2) + z * z * a11 + 2.0 * z * s * a12 + s * s * a22
        if c < best_c:
            best_c, best_s, best_z = c, s, z
    return best_c, best_s, best_z


@njit(cache=True)
def best_colours(g, r, yy, z_max, coat_weight, coat_color, coat_ior, darkening, e_avg):
    """``(x, s, z)`` (each (3,)) minimising the squared residual per channel; see the module docstring.

    ``g`` (4, 4) and ``r`` (4, 3) the inner products, ``yy`` (3,) the target's squared norm
    per channel; ``coat_color`` (3,) (ignored at ``coat_weight`` 0). The base colour: the
    best of :data:`GRID` values, then :data:`GOLDEN` golden-section steps between its
    neighbours (the profile may have a kink where ``s`` or ``z`` meets a bound, which a
    parabola would overshoot)."""
    xs, ss, zs = np.zeros(3), np.zeros(3), np.zeros(3)
    ratio = 0.5 * (math.sqrt(5.0) - 1.0)
    for ch in range(3):
        args = (g, r[0, ch], r[1, ch], r[2, ch], r[3, ch], yy[ch])
        coat = (coat_weight, coat_color[ch], coat_ior, darkening, e_avg)
        step = 1.0 / (GRID - 1)
        centre, best = 0.0, np.inf
        for i in range(GRID):
            c = _box(*args, i * step, z_max, *coat)[0]
            if c < best:
                best, centre = c, i * step
        lo, hi = max(centre - step, 0.0), min(centre + step, 1.0)
        a, b = hi - ratio * (hi - lo), lo + ratio * (hi - lo)
        fa, fb = _box(*args, a, z_max, *coat)[0], _box(*args, b, z_max, *coat)[0]
        for _ in range(GOLDEN):
            if fa <= fb:
                hi, b, fb = b, a, fa
                a = hi - ratio * (hi - lo)
                fa = _box(*args, a, z_max, *coat)[0]
            else:
                lo, a, fa = a, b, fb
                b = lo + ratio * (hi - lo)
                fb = _box(*args, b, z_max, *coat)[0]
        x = a if fa <= fb else b
        if min(fa, fb) > best:          # the grid point itself (an end of [0, 1])
            x = centre
        c, s, z = _box(*args, x, z_max, *coat)
        xs[ch], ss[ch], zs[ch] = x, s, z
    return xs, ss, zs


@njit(cache=True)
def projected_residual(basis, fixed, target, scale, z_max, coat_weight, coat_color, coat_ior, darkening, e_avg, out):
    """The residual ``(model - target) / scale`` (N, 3) into ``out`` for the best colours of
    :func:`best_colours` on the columns ``basis`` (N, 4) and the coat lobe ``fixed`` (N,);
    returns ``(x, s, z)``."""
    n = basis.shape[0]
    g = np.zeros((4, 4))
    r = np.zeros((4, 3))
    yy = np.zeros(3)
    for p in range(n):
        for i in range(4):
            bi = basis[p, i]
            for j in range(i, 4):
                g[i, j] += bi * basis[p, j]
            for ch in range(3):
                r[i, ch] += bi * (target[p, ch] - fixed[p])
        for ch in range(3):
            t = target[p, ch] - fixed[p]
            yy[ch] += t * t
    for i in range(4):
        for j in range(i):
            g[i, j] = g[j, i]
    xs, ss, zs = best_colours(g, r, yy, z_max, coat_weight, coat_color, coat_ior, darkening, e_avg)
    w = np.zeros((4, 3))
    for ch in range(3):
        u = _u(xs[ch], coat_weight, coat_color[ch], coat_ior, darkening)
        w[0, ch], w[1, ch], w[2, ch], w[3, ch] = zs[ch], u * ss[ch], u * xs[ch], u * _m(xs[ch], e_avg)
    for p in range(n):
        for ch in range(3):
            out[p, ch] = (basis[p, 0] * w[0, ch] + basis[p, 1] * w[1, ch] + basis[p, 2] * w[2, ch]
                          + basis[p, 3] * w[3, ch] + fixed[p] - target[p, ch]) / scale
    return xs, ss, zs
