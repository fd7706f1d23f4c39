"""Compiled per-vertex geometry for the tracer (numba, no GIL, one pass per hit).

:func:`shade_hits` does what :func:`usd_brdf.frames.local_frame` and a handful of
numpy gathers would: barycentric interpolation of the hit point and shading normal,
the texture coordinates, the two-sided flips (geometric normal toward the arriving path, shading normal to
the geometric side), the tangent frame (Gram-Schmidt, Duff et al.'s perpendicular
when the tangent is degenerate; rows tangent, bitangent, normal), the material's
tangent rotation about the normal, and ``wo`` in that frame.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, error_model="numpy")
def shade_hits(positions, normals, uvs, ng_tri, tangents, material_ids, rotation, prim, bu, bv, d,
               p_out, frame_out, ng_out, wo_out, mat_out, uv_out):
    for k in range(len(prim)):
        tri = prim[k]
        u, v = bu[k], bv[k]
        w = 1.0 - u - v
        nsx = nsy = nsz = 0.0
        for a in range(3):
            p_out[k, a] = w * positions[tri, 0, a] + u * positions[tri, 1, a] + v * positions[tri, 2, a]
        for a in range(2):
            uv_out[k, a] = w * uvs[tri, 0, a] + u * uvs[tri, 1, a] + v * uvs[tri, 2, a]
        nsx = w * normals[tri, 0, 0] + u * normals[tri, 1, 0] + v * normals[tri, 2, 0]
        nsy = w * normals[tri, 0, 1] + u * normals[tri, 1, 1] + v * normals[tri, 2, 1]
        nsz = w * normals[tri, 0, 2] + u * normals[tri, 1, 2] + v * normals[tri, 2, 2]
        inv = 1.0 / max(np.sqrt(nsx * nsx + nsy * nsy + nsz * nsz), 1e-300)
        nsx, nsy, nsz = nsx * inv, nsy * inv, nsz * inv
        gx, gy, gz = ng_tri[tri, 0], ng_tri[tri, 1], ng_tri[tri, 2]
        wx, wy, wz = -d[k, 0], -d[k, 1], -d[k, 2]
        if gx * wx + gy * wy + gz * wz < 0.0:
            gx, gy, gz = -gx, -gy, -gz
        if nsx * gx + nsy * gy + nsz * gz < 0.0:
            nsx, nsy, nsz = -nsx, -nsy, -nsz
        ng_out[k, 0], ng_out[k, 1], ng_out[k, 2] = gx, gy, gz
        tx, ty, tz = tangents[tri, 0], tangents[tri, 1], tangents[tri, 2]
        for _ in range(2):                      # Gram-Schmidt twice, as frames.local_frame
            dot = tx * nsx + ty * nsy + tz * nsz
            tx, ty, tz = tx - dot * nsx, ty - dot * nsy, tz - dot * nsz
        tl = np.sqrt(tx * tx + ty * ty + tz * tz)
        if tl > 1e-6:
            tx, ty, tz = tx / tl, ty / tl, tz / tl
        else:
            sign = 1.0 if nsz >= 0.0 else -1.0
            aa = -1.0 / (sign + nsz)
            bb = nsx * nsy * aa
            tx, ty, tz = 1.0 + sign * nsx * nsx * aa, sign * bb, -sign * nsx
        bx = nsy * tz - nsz * ty
        by = nsz * tx - nsx * tz
        bz = nsx * ty - nsy * tx
        m = material_ids[tri]
        mat_out[k] = m
        angle = rotation[m]
        if angle != 0.0:
            c, s = np.cos(angle), np.sin(angle)
            tx, ty, tz, bx, by, bz = (c * tx + s * bx, c * ty + s * by, c * tz + s * bz,
                                      -s * tx + c * bx, -s * ty + c * by, -s * tz + c * bz)
        frame_out[k, 0, 0], frame_out[k, 0, 1], frame_out[k, 0, 2] = tx, ty, tz
        frame_out[k, 1, 0], frame_out[k, 1, 1], frame_out[k, 1, 2] = bx, by, bz
        frame_out[k, 2, 0], frame_out[k, 2, 1], frame_out[k, 2, 2] = nsx, nsy, nsz
        wo_out[k, 0] = tx * wx + ty * wy + tz * wz
        wo_out[k, 1] = bx * wx + by * wy + bz * wz
        wo_out[k, 2] = nsx * wx + nsy * wy + nsz * wz
