"""Tensor-product B-spline surfaces (non-rational NURBS) and ray intersection with them.

A surface ``S(u, v) = sum_a sum_b N_a(u) N_b(v) P[a, b]`` of degree ``k`` in both
parameters, with knot vectors ``tu`` (periodic in ``u``: the surface is closed, and
``u`` is wrapped into ``[tu[k], tu[n_u])``) and ``tv`` (clamped: ``v`` is held inside
``[tv[k], tv[n_v]]``). Control points ``P`` are ``(n_u, n_v, 3)`` (float64). The
basis and its first derivative follow Piegl and Tiller, *The NURBS Book*,
algorithms A2.1 to A2.3. Kernels are numba-compiled, release the GIL, and are
cached on disk.

:func:`intersect_rays` finds, for rays from the origin with unit directions ``d``,
the ``(u, v, t)`` with ``S(u, v) = t d``: Embree brackets the hit on a tessellation
of the surface, and Newton's method on the exact surface refines it.
"""

from __future__ import annotations

import numba
import numpy as np

_JIT = dict(cache=True, nogil=True, fastmath=False)


@numba.njit(**_JIT)
def _span(t, k, n, x):
    """Knot span ``s`` with ``t[s] <= x < t[s + 1]``, ``k <= s < n`` (A2.1)."""
    if x >= t[n]:
        return n - 1
    if x <= t[k]:
        return k
    lo, hi = k, n
    while hi - lo > 1:
        mid = (lo + hi) // 2
        if x < t[mid]:
            hi = mid
        else:
            lo = mid
    return lo


@numba.njit(**_JIT)
def _basis(t, k, s, x, N, dN):
    """Non-zero basis functions ``N[0..k]`` of span ``s`` at ``x`` and their derivatives ``dN``."""
    left = np.empty(k + 1)
    right = np.empty(k + 1)
    low = np.zeros(k + 1)       # degree k - 1 values
    N[0] = 1.0
    for j in range(1, k + 1):
        left[j] = x - t[s + 1 - j]
        right[j] = t[s + j] - x
        saved = 0.0
        for r in range(j):
            temp = N[r] / (right[r + 1] + left[j - r])
            N[r] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        N[j] = saved
        if j == k - 1:
            for r in range(k):
                low[r] = N[r]
    # N'_{i,k} = k (N_{i,k-1} / (t[i+k] - t[i]) - N_{i+1,k-1} / (t[i+k+1] - t[i+1])), i = s - k + j
    for j in range(k + 1):
        i = s - k + j
        d = 0.0
        if j >= 1:
            den = t[i + k] - t[i]
            if den > 0.0:
                d += low[j - 1] / den
        if j <= k - 1:
            den = t[i + k + 1] - t[i + 1]
            if den > 0.0:
                d -= low[j] / den
        dN[j] = k * d


@numba.njit(**_JIT)
def _wrap(u, lo, hi):
    p = hi - lo
    u = lo + (u - lo) % p
    if u >= hi:
        u = lo
    return u


@numba.njit(**_JIT)
def _point(tu, tv, P, k, u, v, out):
    """``out[0:3] = S``, ``out[3:6] = dS/du``, ``out[6:9] = dS/dv`` at ``(u, v)``."""
    nu, nv = P.shape[0], P.shape[1]
    Nu, dNu = np.empty(k + 1), np.empty(k + 1)
    Nv, dNv = np.empty(k + 1), np.empty(k + 1)
    su = _span(tu, k, nu, u)
    sv = _span(tv, k, nv, v)
    _basis(tu, k, su, u, Nu, dNu)
    _basis(tv, k, sv, v, Nv, dNv)
    for c in range(9):
        out[c] = 0.0
    for a in range(k + 1):
        ia = su - k + a
        for b in range(k + 1):
            ib = sv - k + b
            for c in range(3):
                p = P[ia, ib, c]
                out[c] += Nu[a] * Nv[b] * p
                out[3 + c] += dNu[a] * Nv[b] * p
                out[6 + c] += Nu[a] * dNv[b] * p


@numba.njit(**_JIT)
def evaluate(tu, tv, P, k, u, v):
    """Surface points ``(N, 3)`` and partials ``dS/du``, ``dS/dv`` at parameter arrays ``u, v``."""
    n = len(u)
    S = np.empty((n, 3))
    Su = np.empty((n, 3))
    Sv = np.empty((n, 3))
    out = np.empty(9)
    ulo, uhi = tu[k], tu[P.shape[0]]
    vlo, vhi = tv[k], tv[P.shape[1]]
    for i in range(n):
        uu = _wrap(u[i], ulo, uhi)
        vv = min(max(v[i], vlo), vhi)
        _point(tu, tv, P, k, uu, vv, out)
        for c in range(3):
            S[i, c] = out[c]
            Su[i, c] = out[3 + c]
            Sv[i, c] = out[6 + c]
    return S, Su, Sv


@numba.njit(**_JIT)
def _newton(tu, tv, P, k, d, u0, v0, t0, iters, tol):
    """Refine ray-surface hits ``S(u, v) = t d``; returns ``t``, ``(u, v)`` and a converged mask."""
    n = len(t0)
    t_out = t0.copy()
    u_out = u0.copy()
    v_out = v0.copy()
    ok = np.zeros(n, dtype=np.bool_)
    out = np.empty(9)
    ulo, uhi = tu[k], tu[P.shape[0]]
    vlo, vhi = tv[k], tv[P.shape[1]]
    for i in range(n):
        u, v, t = u0[i], v0[i], t0[i]
        for _ in range(iters):
            _point(tu, tv, P, k, u, v, out)
            F0 = out[0] - t * d[i, 0]
            F1 = out[1] - t * d[i, 1]
            F2 = out[2] - t * d[i, 2]
            res = np.sqrt(F0 * F0 + F1 * F1 + F2 * F2)
            if res <= tol * max(abs(t), 1e-300):
                ok[i] = True
                break
            # Solve [Su Sv -d] (du, dv, dt) = -F by Cramer's rule.
            a0, a1, a2 = out[3], out[4], out[5]
            b0, b1, b2 = out[6], out[7], out[8]
            c0, c1, c2 = -d[i, 0], -d[i, 1], -d[i, 2]
            det = a0 * (b1 * c2 - b2 * c1) - b0 * (a1 * c2 - a2 * c1) + c0 * (a1 * b2 - a2 * b1)
            scale = np.sqrt(a0 * a0 + a1 * a1 + a2 * a2) * np.sqrt(b0 * b0 + b1 * b1 + b2 * b2)
            if abs(det) <= 1e-12 * max(scale, 1e-300):
                # Degenerate parameterization (the pole): the hit is the projection on the ray.
                t = out[0] * d[i, 0] + out[1] * d[i, 1] + out[2] * d[i, 2]
                ok[i] = res <= 1e-3 * max(abs(t), 1e-300)
                break
            r0, r1, r2 = -F0, -F1, -F2
            du = (r0 * (b1 * c2 - b2 * c1) - b0 * (r1 * c2 - r2 * c1) + c0 * (r1 * b2 - r2 * b1)) / det
            dv = (a0 * (r1 * c2 - r2 * c1) - r0 * (a1 * c2 - a2 * c1) + c0 * (a1 * r2 - a2 * r1)) / det
            dt = (a0 * (b1 * r2 - b2 * r1) - b0 * (a1 * r2 - a2 * r1) + r0 * (a1 * b2 - a2 * b1)) / det
            u = _wrap(u + du, ulo, uhi)
            v = min(max(v + dv, vlo), vhi)
            t = t + dt
        t_out[i], u_out[i], v_out[i] = t, u, v
    return t_out, u_out, v_out, ok


def tessellate(tu, tv, P, k, n_u: int, n_v: int):
    """Triangles of the surface on an ``(n_u + 1) x n_v`` parameter grid (the seam column doubled).

    Returns vertices ``(M, 3)`` float32, faces ``(F, 3)`` int32, and each vertex's ``(u, v)``.
    """
    u = np.linspace(tu[k], tu[P.shape[0]], n_u + 1)
    v = np.linspace(tv[k], tv[P.shape[1]], n_v)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    S, _, _ = evaluate(tu, tv, P, k, uu.ravel(), vv.ravel())
    # The seam column is evaluated at the wrapped u (= the first column); keep its own u.
    ids = np.arange((n_u + 1) * n_v).reshape(n_u + 1, n_v)
    a, b, c, e = ids[:-1, :-1], ids[1:, :-1], ids[1:, 1:], ids[:-1, 1:]
    faces = np.concatenate([np.stack([a, b, c], -1).reshape(-1, 3), np.stack([a, c, e], -1).reshape(-1, 3)])
    return S.astype(np.float32), faces.astype(np.int32), np.stack([uu.ravel(), vv.ravel()], -1)


def intersect_rays(tu, tv, P, k, d: np.ndarray, n_u: int, n_v: int, iters: int = 8, tol: float = 1e-9):
    """Hit distances ``t`` (N,) of rays from the origin along unit ``d`` (N, 3) with the surface.

    Embree on a tessellation gives the nearest hit and its parameters (barycentric
    interpolation of the vertices' ``(u, v)``); Newton's method on the exact surface
    refines them. Rays Embree misses, and hits Newton cannot confirm, keep the
    tessellation's distance (0 for a miss); ``converged`` says which were refined.
    """
    from embreex import rtcore_scene
    from embreex.mesh_construction import TriangleMesh

    verts, faces, uv = tessellate(tu, tv, P, k, n_u, n_v)
    scene = rtcore_scene.EmbreeScene()
    TriangleMesh(scene, verts, faces)
    d = np.ascontiguousarray(d, dtype=np.float64)
    hit = scene.run(np.zeros((len(d), 3), np.float32), d.astype(np.float32), output=1)
    prim = np.asarray(hit["primID"])
    found = prim >= 0
    t0 = np.where(found, np.asarray(hit["tfar"], dtype=np.float64), 0.0)
    f = faces[np.where(found, prim, 0)]
    bu, bv = np.asarray(hit["u"], np.float64), np.asarray(hit["v"], np.float64)
    w0 = (1.0 - bu - bv)[:, None]
    uv0 = w0 * uv[f[:, 0]] + bu[:, None] * uv[f[:, 1]] + bv[:, None] * uv[f[:, 2]]
    t, _, _, ok = _newton(tu, tv, P, k, d, uv0[:, 0].copy(), uv0[:, 1].copy(), t0, iters, tol)
    ok &= found & (t > 0)
    t = np.where(ok, t, t0)
    return t, ok
