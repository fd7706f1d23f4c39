"""Compiled multilinear lookup: direction pairs -> folded coordinates -> values.

Two kernels, both compiled with numba and parallel over queries (``prange``):

* ``coords_*``: the parameterization maps of :mod:`usd_brdf.table.parameterization`
  in scalar form, so a million direction pairs become coordinates in one pass. They
  compute exactly what the numpy reference versions compute (tested).
* ``interp3``/``interp4``: multilinear interpolation on a grid with explicit,
  possibly non-uniform node coordinates. Periodic axes interpolate between the last
  node and the first node plus the period; clamped axes hold the end values. Values
  are float32 ``(cells, C)`` in C order of the axes; accumulation is float64.

The numpy + scipy alternative (RegularGridInterpolator on padded axes) gives the
same numbers; ``benchmarks/bench_table_lookup.py`` measures both.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

TWO_PI = 2.0 * np.pi
# Fast-math without "nnan"/"ninf": NaN inputs still clamp to valid indices.
_FAST = {"contract", "arcp", "reassoc", "nsz", "afn"}


# --- axis brackets -----------------------------------------------------------------


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def _bracket(x, nodes, start, size, period, inv_step):
    """Neighbouring node indices ``(k0, k1)`` of ``x`` on one axis and the weight ``t`` of ``k1``."""
    x0 = nodes[start]
    xl = nodes[start + size - 1]
    if period > 0.0:
        x = x - period * np.floor((x - x0) / period)
        if x >= xl:
            span = x0 + period - xl
            t = (x - xl) / span if span > 0.0 else 0.0
            return size - 1, 0, min(max(t, 0.0), 1.0)
    else:
        if x <= x0:
            return 0, 0, 0.0
        if x >= xl:
            return size - 1, size - 1, 0.0
    if inv_step > 0.0:
        k = int((x - x0) * inv_step)
        k = min(max(k, 0), size - 2)
    else:
        lo = 0
        hi = size - 1
        while hi - lo > 1:
            mid = (lo + hi) >> 1
            if nodes[start + mid] <= x:
                lo = mid
            else:
                hi = mid
        k = lo
    a = nodes[start + k]
    b = nodes[start + k + 1]
    t = (x - a) / (b - a)
    return k, k + 1, min(max(t, 0.0), 1.0)


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def _trilinear(x, y, z, nodes, starts, sizes, periods, inv_steps, values, out, q):
    """``out[q, :]`` = trilinear interpolation of ``values`` at ``(x, y, z)``."""
    a0, a1, ta = _bracket(x, nodes, starts[0], sizes[0], periods[0], inv_steps[0])
    b0, b1, tb = _bracket(y, nodes, starts[1], sizes[1], periods[1], inv_steps[1])
    c0, c1, tc = _bracket(z, nodes, starts[2], sizes[2], periods[2], inv_steps[2])
    s0 = sizes[1] * sizes[2]
    s1 = sizes[2]
    o00 = a0 * s0 + b0 * s1
    o01 = a0 * s0 + b1 * s1
    o10 = a1 * s0 + b0 * s1
    o11 = a1 * s0 + b1 * s1
    ua = 1.0 - ta
    ub = 1.0 - tb
    uc = 1.0 - tc
    for ch in range(values.shape[1]):
        v00 = uc * values[o00 + c0, ch] + tc * values[o00 + c1, ch]
        v01 = uc * values[o01 + c0, ch] + tc * values[o01 + c1, ch]
        v10 = uc * values[o10 + c0, ch] + tc * values[o10 + c1, ch]
        v11 = uc * values[o11 + c0, ch] + tc * values[o11 + c1, ch]
        out[q, ch] = ua * (ub * v00 + tb * v01) + ta * (ub * v10 + tb * v11)


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def _quadrilinear(x, y, z, w, nodes, starts, sizes, periods, inv_steps, values, out, q):
    """``out[q, :]`` = quadrilinear interpolation of ``values`` at ``(x, y, z, w)``."""
    a0, a1, ta = _bracket(x, nodes, starts[0], sizes[0], periods[0], inv_steps[0])
    b0, b1, tb = _bracket(y, nodes, starts[1], sizes[1], periods[1], inv_steps[1])
    c0, c1, tc = _bracket(z, nodes, starts[2], sizes[2], periods[2], inv_steps[2])
    d0, d1, td = _bracket(w, nodes, starts[3], sizes[3], periods[3], inv_steps[3])
    s0 = sizes[1] * sizes[2] * sizes[3]
    s1 = sizes[2] * sizes[3]
    s2 = sizes[3]
    ua = 1.0 - ta
    ub = 1.0 - tb
    uc = 1.0 - tc
    ud = 1.0 - td
    # Offsets of the 8 (a, b, c) corners; the last axis is lerped in place.
    oa0 = a0 * s0
    oa1 = a1 * s0
    ob0 = b0 * s1
    ob1 = b1 * s1
    oc0 = c0 * s2
    oc1 = c1 * s2
    for ch in range(values.shape[1]):
        acc = 0.0
        for ia in range(2):
            oa = oa1 if ia else oa0
            wa = ta if ia else ua
            for ib in range(2):
                ob = oa + (ob1 if ib else ob0)
                wb = wa * (tb if ib else ub)
                e0 = ob + oc0
                e1 = ob + oc1
                v0 = ud * values[e0 + d0, ch] + td * values[e0 + d1, ch]
                v1 = ud * values[e1 + d0, ch] + td * values[e1 + d1, ch]
                acc += wb * (uc * v0 + tc * v1)
        out[q, ch] = acc


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def interp3(coords, nodes, starts, sizes, periods, inv_steps, values, out):
    """Trilinear lookup of ``values`` ``(cells, C)`` at ``coords`` ``(N, 3)`` into ``out`` ``(N, C)``."""
    for q in prange(coords.shape[0]):
        _trilinear(coords[q, 0], coords[q, 1], coords[q, 2],
                   nodes, starts, sizes, periods, inv_steps, values, out, q)


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def interp4(coords, nodes, starts, sizes, periods, inv_steps, values, out):
    """Quadrilinear lookup of ``values`` ``(cells, C)`` at ``coords`` ``(N, 4)`` into ``out`` ``(N, C)``."""
    for q in prange(coords.shape[0]):
        _quadrilinear(coords[q, 0], coords[q, 1], coords[q, 2], coords[q, 3],
                      nodes, starts, sizes, periods, inv_steps, values, out, q)


# --- direction pairs -> folded coordinates -------------------------------------------


# Cephes atan (S. L. Moshier, "Methods and Programs for Mathematical Functions",
# 1989): range reduction to |t| <= tan(pi/8) and a rational approximation, relative
# error ~1e-16. About 30% faster than the libm call here, and atan2(sin, cos) is
# more accurate than arccos near the pole.
_TAN_3PI_8 = 2.41421356237309504880
_MOREBITS = 6.123233995736765886130e-17


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def _atan_nonneg(x):
    if x > _TAN_3PI_8:
        y0, t, extra = 0.5 * np.pi, -1.0 / x, _MOREBITS
    elif x > 0.66:
        y0, t, extra = 0.25 * np.pi, (x - 1.0) / (x + 1.0), 0.5 * _MOREBITS
    else:
        y0, t, extra = 0.0, x, 0.0
    z = t * t
    p = (((-8.750608600031904122785e-1 * z - 1.615753718733365076637e1) * z
          - 7.500855792314704667340e1) * z - 1.228866684490136173410e2) * z - 6.485021904942025371773e1
    q = ((((z + 2.485846490142306297962e1) * z + 1.650270098316988542046e2) * z
          + 4.328810604912902668951e2) * z + 4.853903996359136964868e2) * z + 1.945506571482613964425e2
    return y0 + (t * z * p / q + t) + extra


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def _atan2(y, x):
    """atan2 for finite inputs (``atan2(0, 0) = 0``), in [-pi, pi]."""
    ax = abs(x)
    ay = abs(y)
    if ay <= ax:
        a = _atan_nonneg(ay / ax) if ax > 0.0 else 0.0
    else:
        a = 0.5 * np.pi - _atan_nonneg(ax / ay)
    if x < 0.0:
        a = np.pi - a
    return -a if y < 0.0 else a


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def _theta_phi(x, y, z):
    """Polar angle in [0, pi] and azimuth in [0, 2 pi) of a unit vector."""
    theta = _atan2(np.sqrt(x * x + y * y), z)
    phi = _atan2(y, x)
    if phi < 0.0:
        phi += TWO_PI
        if phi >= TWO_PI:
            phi = 0.0
    return theta, phi


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def _half_diff(ix, iy, iz, ox, oy, oz):
    hx = ix + ox
    hy = iy + oy
    hz = iz + oz
    norm = np.sqrt(hx * hx + hy * hy + hz * hz)
    if norm > 0.0:
        hx /= norm
        hy /= norm
        hz /= norm
    theta_h, phi_h = _theta_phi(hx, hy, hz)
    cp = np.cos(phi_h)
    sp = np.sin(phi_h)
    x1 = cp * ix + sp * iy
    y1 = -sp * ix + cp * iy
    ct = np.cos(theta_h)
    st = np.sin(theta_h)
    dx = ct * x1 - st * iz
    dz = st * x1 + ct * iz
    theta_d, phi_d = _theta_phi(dx, y1, dz)
    return theta_h, phi_h, theta_d, phi_d


# Parameterization codes shared by the kernels below.
INCIDENT_OUTGOING = 0
INCIDENT_OUTGOING_ISOTROPIC = 1
HALF_DIFFERENCE = 2
HALF_DIFFERENCE_ISOTROPIC = 3
KIND = {
    "incidentOutgoing": INCIDENT_OUTGOING,
    "incidentOutgoingIsotropic": INCIDENT_OUTGOING_ISOTROPIC,
    "halfDifference": HALF_DIFFERENCE,
    "halfDifferenceIsotropic": HALF_DIFFERENCE_ISOTROPIC,
}


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def _coords(kind, wi, wo, q):
    """Folded coordinates of pair ``q``; the 4th is unused (0) for 3-axis parameterizations."""
    ix, iy, iz = wi[q, 0], wi[q, 1], wi[q, 2]
    ox, oy, oz = wo[q, 0], wo[q, 1], wo[q, 2]
    if kind == INCIDENT_OUTGOING or kind == INCIDENT_OUTGOING_ISOTROPIC:
        ti, pi_ = _theta_phi(ix, iy, iz)
        to, po = _theta_phi(ox, oy, oz)
        if kind == INCIDENT_OUTGOING:
            return ti, pi_, to, po
        d = po - pi_
        if d < 0.0:
            d += TWO_PI
        if d > np.pi:
            d = TWO_PI - d
        return ti, to, d, 0.0
    th, ph, td, pd = _half_diff(ix, iy, iz, ox, oy, oz)
    if kind == HALF_DIFFERENCE:
        return th, ph, td, pd
    if pd >= np.pi:
        pd -= np.pi
    return th, td, pd, 0.0


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def coords_kernel(kind, wi, wo, out):
    """Folded coordinates ``out`` ``(N, ndim)`` of direction pairs ``wi``, ``wo`` ``(N, 3)``."""
    ndim = out.shape[1]
    for q in prange(wi.shape[0]):
        c0, c1, c2, c3 = _coords(kind, wi, wo, q)
        out[q, 0] = c0
        out[q, 1] = c1
        out[q, 2] = c2
        if ndim == 4:
            out[q, 3] = c3


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def eval3(kind, wi, wo, nodes, starts, sizes, periods, inv_steps, values, out):
    """Fused coordinates + trilinear lookup for the 3-axis (isotropic) parameterizations."""
    for q in prange(wi.shape[0]):
        if wi[q, 2] <= 0.0 or wo[q, 2] <= 0.0:
            for ch in range(values.shape[1]):
                out[q, ch] = 0.0
            continue
        c0, c1, c2, _ = _coords(kind, wi, wo, q)
        _trilinear(c0, c1, c2, nodes, starts, sizes, periods, inv_steps, values, out, q)


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def eval4(kind, wi, wo, nodes, starts, sizes, periods, inv_steps, values, out):
    """Fused coordinates + quadrilinear lookup for the 4-axis (anisotropic) parameterizations."""
    for q in prange(wi.shape[0]):
        if wi[q, 2] <= 0.0 or wo[q, 2] <= 0.0:
            for ch in range(values.shape[1]):
                out[q, ch] = 0.0
            continue
        c0, c1, c2, c3 = _coords(kind, wi, wo, q)
        _quadrilinear(c0, c1, c2, c3, nodes, starts, sizes, periods, inv_steps, values, out, q)


INTERP_KERNELS = {3: interp3, 4: interp4}
EVAL_KERNELS = {3: eval3, 4: eval4}
