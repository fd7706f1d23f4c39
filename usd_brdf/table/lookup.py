"""Compiled multilinear lookup: direction pairs -> folded coordinates -> values.

All kernels are numba-compiled, parallel over queries (``prange``) and cached on
disk after the first call. Each parallel kernel hands chunks of 256 queries to a
serial function into which the helpers are inlined (see ``_CHUNK``):

* ``eval_<parameterization>``: the hot path. For each chunk of queries, one
  loop computes the folded coordinates (vectorised by LLVM: the arctangent below is
  branch-free) and a second interpolates. Pairs with either direction at or below
  the horizon give 0.
* ``interp3``/``interp4``: multilinear interpolation at given coordinates.
* ``coords3``/``coords4``: the coordinate maps alone (tests compare them with the
  numpy reference in :mod:`usd_brdf.table.parameterization`).

Interpolation uses explicit, possibly non-uniform node coordinates. Periodic axes
interpolate between the last node and the first node plus the period; clamped axes
hold the end values. Values are float32 ``(cells, C)`` in C order of the axes;
accumulation is float64. ``benchmarks/bench_table_lookup.py`` compares this with
scipy's RegularGridInterpolator on the same data.
"""

from __future__ import annotations

import numpy as np
from numba import njit, prange

TWO_PI = 2.0 * np.pi
# Fast-math without "nnan"/"ninf", so comparisons with NaN keep their IEEE meaning
# (callers reject non-finite inputs before they get here).
_FAST = {"contract", "arcp", "reassoc", "nsz", "afn"}
_CHUNK = 256  # queries per parallel task; a chunk's coordinates are computed in one vector loop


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


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _interp3_range(coords, lo, hi, nodes, starts, sizes, periods, inv_steps, values, out):
    for q in range(lo, hi):
        _trilinear(coords[q, 0], coords[q, 1], coords[q, 2],
                   nodes, starts, sizes, periods, inv_steps, values, out, q)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _interp4_range(coords, lo, hi, nodes, starts, sizes, periods, inv_steps, values, out):
    for q in range(lo, hi):
        _quadrilinear(coords[q, 0], coords[q, 1], coords[q, 2], coords[q, 3],
                      nodes, starts, sizes, periods, inv_steps, values, out, q)


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def interp3(coords, nodes, starts, sizes, periods, inv_steps, values, out):
    """Trilinear lookup of ``values`` ``(cells, C)`` at ``coords`` ``(N, 3)`` into ``out`` ``(N, C)``."""
    n = coords.shape[0]
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        lo = chunk * _CHUNK
        _interp3_range(coords, lo, min(n, lo + _CHUNK), nodes, starts, sizes, periods, inv_steps, values, out)


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def interp4(coords, nodes, starts, sizes, periods, inv_steps, values, out):
    """Quadrilinear lookup of ``values`` ``(cells, C)`` at ``coords`` ``(N, 4)`` into ``out`` ``(N, C)``."""
    n = coords.shape[0]
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        lo = chunk * _CHUNK
        _interp4_range(coords, lo, min(n, lo + _CHUNK), nodes, starts, sizes, periods, inv_steps, values, out)


# --- direction pairs -> folded coordinates -------------------------------------------


# Cephes atan (S. L. Moshier, "Methods and Programs for Mathematical Functions",
# 1989): range reduction to |t| <= tan(pi/8) and a rational approximation, relative
# error ~1e-16. Written without branches (selects only) so LLVM vectorises the
# coordinate loops below: ~4x faster than calling libm's atan2 per query here.
_TAN_3PI_8 = 2.41421356237309504880
_MOREBITS = 6.123233995736765886130e-17


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def _atan_nonneg(x):
    big = x > _TAN_3PI_8
    mid = x > 0.66
    t = -1.0 / x if big else ((x - 1.0) / (x + 1.0) if mid else x)
    y0 = 0.5 * np.pi if big else (0.25 * np.pi if mid else 0.0)
    extra = _MOREBITS if big else (0.5 * _MOREBITS if mid else 0.0)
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
    swap = ay > ax
    num = ax if swap else ay
    den = ay if swap else ax
    a = _atan_nonneg(num / den if den > 0.0 else 0.0)
    a = 0.5 * np.pi - a if swap else a
    a = np.pi - a if x < 0.0 else a
    return -a if y < 0.0 else a


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def _theta_phi(x, y, z):
    """Polar angle in [0, pi] and azimuth in [0, 2 pi) of a unit vector."""
    theta = _atan2(np.sqrt(x * x + y * y), z)  # more accurate than arccos(z) near the pole
    phi = _atan2(y, x)
    phi = phi + TWO_PI if phi < 0.0 else phi
    phi = 0.0 if phi >= TWO_PI else phi
    return theta, phi


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def _half_diff(ix, iy, iz, ox, oy, oz):
    """Rusinkiewicz (theta_h, phi_h, theta_d, phi_d) of one pair; no trigonometric calls."""
    hx = ix + ox
    hy = iy + oy
    hz = iz + oz
    norm = np.sqrt(hx * hx + hy * hy + hz * hz)
    inv = 1.0 / norm if norm > 0.0 else 0.0
    hx *= inv
    hy *= inv
    hz *= inv
    rho = np.sqrt(hx * hx + hy * hy)  # sin(theta_h)
    cp = hx / rho if rho > 0.0 else 1.0  # cos(phi_h)
    sp = hy / rho if rho > 0.0 else 0.0
    theta_h = _atan2(rho, hz)
    phi_h = _atan2(hy, hx)
    phi_h = phi_h + TWO_PI if phi_h < 0.0 else phi_h
    phi_h = 0.0 if phi_h >= TWO_PI else phi_h
    # d = R_y(-theta_h) R_z(-phi_h) wi
    x1 = cp * ix + sp * iy
    y1 = -sp * ix + cp * iy
    dx = hz * x1 - rho * iz
    dz = rho * x1 + hz * iz
    theta_d, phi_d = _theta_phi(dx, y1, dz)
    return theta_h, phi_h, theta_d, phi_d


# --- one fused kernel per parameterization ----------------------------------------
# Each kernel inlines only its own coordinate map: a single kernel dispatching over
# all four parameterizations took twice as long to compile for the same speed. They
# are written out rather than made by a factory because numba's disk cache keys
# kernels by qualified name, so factory-made kernels never hit the cache.


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def _io(wi, wo, q):
    ti, pi_ = _theta_phi(wi[q, 0], wi[q, 1], wi[q, 2])
    to, po = _theta_phi(wo[q, 0], wo[q, 1], wo[q, 2])
    return ti, pi_, to, po


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def _io_iso(wi, wo, q):
    ti, pi_ = _theta_phi(wi[q, 0], wi[q, 1], wi[q, 2])
    to, po = _theta_phi(wo[q, 0], wo[q, 1], wo[q, 2])
    d = po - pi_
    d = d + TWO_PI if d < 0.0 else d
    d = TWO_PI - d if d > np.pi else d
    return ti, to, d


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def _hd(wi, wo, q):
    return _half_diff(wi[q, 0], wi[q, 1], wi[q, 2], wo[q, 0], wo[q, 1], wo[q, 2])


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def _hd_iso(wi, wo, q):
    th, _, td, pd = _half_diff(wi[q, 0], wi[q, 1], wi[q, 2], wo[q, 0], wo[q, 1], wo[q, 2])
    pd = pd - np.pi if pd >= np.pi else pd
    return th, td, pd


@njit(cache=True, inline="always", error_model="numpy", fastmath=_FAST)
def _below(wi, wo, q, out):
    """Zero ``out[q]`` and return True when either direction is at or below the horizon."""
    if wi[q, 2] > 0.0 and wo[q, 2] > 0.0:
        return False
    for ch in range(out.shape[1]):
        out[q, ch] = 0.0
    return True


# Each parallel kernel calls one serial chunk function, into which numba inlines the
# coordinate map and the interpolation. Inlining them into the prange body instead
# made numba's parfor passes take ~55 s CPU per kernel to compile (first use after
# install), against ~20 s this way, for lookups ~4% slower; not inlining at all
# compiles in ~7 s but makes lookups ~25% slower (1M queries, one thread).


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _chunk_incident_outgoing(wi, wo, lo, m, nodes, starts, sizes, periods, inv_steps, values, out):
    a, b, c, d = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    for k in range(m):
        a[k], b[k], c[k], d[k] = _io(wi, wo, lo + k)
    for k in range(m):
        if not _below(wi, wo, lo + k, out):
            _quadrilinear(a[k], b[k], c[k], d[k], nodes, starts, sizes, periods, inv_steps, values, out, lo + k)


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def eval_incident_outgoing(wi, wo, nodes, starts, sizes, periods, inv_steps, values, out):
    n = wi.shape[0]
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        lo = chunk * _CHUNK
        _chunk_incident_outgoing(wi, wo, lo, min(n, lo + _CHUNK) - lo,
                                nodes, starts, sizes, periods, inv_steps, values, out)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _chunk_incident_outgoing_isotropic(wi, wo, lo, m, nodes, starts, sizes, periods, inv_steps, values, out):
    a, b, c = np.empty(m), np.empty(m), np.empty(m)
    for k in range(m):
        a[k], b[k], c[k] = _io_iso(wi, wo, lo + k)
    for k in range(m):
        if not _below(wi, wo, lo + k, out):
            _trilinear(a[k], b[k], c[k], nodes, starts, sizes, periods, inv_steps, values, out, lo + k)


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def eval_incident_outgoing_isotropic(wi, wo, nodes, starts, sizes, periods, inv_steps, values, out):
    n = wi.shape[0]
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        lo = chunk * _CHUNK
        _chunk_incident_outgoing_isotropic(wi, wo, lo, min(n, lo + _CHUNK) - lo,
                                          nodes, starts, sizes, periods, inv_steps, values, out)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _chunk_half_difference(wi, wo, lo, m, nodes, starts, sizes, periods, inv_steps, values, out):
    a, b, c, d = np.empty(m), np.empty(m), np.empty(m), np.empty(m)
    for k in range(m):
        a[k], b[k], c[k], d[k] = _hd(wi, wo, lo + k)
    for k in range(m):
        if not _below(wi, wo, lo + k, out):
            _quadrilinear(a[k], b[k], c[k], d[k], nodes, starts, sizes, periods, inv_steps, values, out, lo + k)


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def eval_half_difference(wi, wo, nodes, starts, sizes, periods, inv_steps, values, out):
    n = wi.shape[0]
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        lo = chunk * _CHUNK
        _chunk_half_difference(wi, wo, lo, min(n, lo + _CHUNK) - lo,
                              nodes, starts, sizes, periods, inv_steps, values, out)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _chunk_half_difference_isotropic(wi, wo, lo, m, nodes, starts, sizes, periods, inv_steps, values, out):
    a, b, c = np.empty(m), np.empty(m), np.empty(m)
    for k in range(m):
        a[k], b[k], c[k] = _hd_iso(wi, wo, lo + k)
    for k in range(m):
        if not _below(wi, wo, lo + k, out):
            _trilinear(a[k], b[k], c[k], nodes, starts, sizes, periods, inv_steps, values, out, lo + k)


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def eval_half_difference_isotropic(wi, wo, nodes, starts, sizes, periods, inv_steps, values, out):
    n = wi.shape[0]
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        lo = chunk * _CHUNK
        _chunk_half_difference_isotropic(wi, wo, lo, min(n, lo + _CHUNK) - lo,
                                        nodes, starts, sizes, periods, inv_steps, values, out)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _coords4_range(kind, wi, wo, lo, hi, out):
    for q in range(lo, hi):
        if kind == 0:
            out[q, 0], out[q, 1], out[q, 2], out[q, 3] = _io(wi, wo, q)
        else:
            out[q, 0], out[q, 1], out[q, 2], out[q, 3] = _hd(wi, wo, q)


@njit(cache=True, error_model="numpy", fastmath=_FAST)
def _coords3_range(kind, wi, wo, lo, hi, out):
    for q in range(lo, hi):
        if kind == 1:
            out[q, 0], out[q, 1], out[q, 2] = _io_iso(wi, wo, q)
        else:
            out[q, 0], out[q, 1], out[q, 2] = _hd_iso(wi, wo, q)


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def coords4(kind, wi, wo, out):
    """Folded coordinates ``(N, 4)``; kind 0 = incidentOutgoing, 2 = halfDifference."""
    n = wi.shape[0]
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        lo = chunk * _CHUNK
        _coords4_range(kind, wi, wo, lo, min(n, lo + _CHUNK), out)


@njit(cache=True, parallel=True, error_model="numpy", fastmath=_FAST)
def coords3(kind, wi, wo, out):
    """Folded coordinates ``(N, 3)``; kind 1 = incidentOutgoingIsotropic, 3 = halfDifferenceIsotropic."""
    n = wi.shape[0]
    for chunk in prange((n + _CHUNK - 1) // _CHUNK):
        lo = chunk * _CHUNK
        _coords3_range(kind, wi, wo, lo, min(n, lo + _CHUNK), out)


KIND = {
    "incidentOutgoing": 0,
    "incidentOutgoingIsotropic": 1,
    "halfDifference": 2,
    "halfDifferenceIsotropic": 3,
}
EVAL_KERNELS = {
    "incidentOutgoing": eval_incident_outgoing,
    "incidentOutgoingIsotropic": eval_incident_outgoing_isotropic,
    "halfDifference": eval_half_difference,
    "halfDifferenceIsotropic": eval_half_difference_isotropic,
}
COORD_KERNELS = {3: coords3, 4: coords4}
INTERP_KERNELS = {3: interp3, 4: interp4}
