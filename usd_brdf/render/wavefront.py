"""The compiled wavefront: the tracer's estimator with its per-vertex work in one numba kernel.

Per bounce, for all live paths of a batch: one Embree call finds the hits
(:meth:`.tracer.Tracer._intersect`), :func:`.kernels.shade_hits` builds the shading frames,
and :func:`vertex` (called by :meth:`.tracer.Tracer.radiance`'s path loop in place of
:meth:`.tracer.Tracer._scatter`) does everything else a vertex needs without Python per ray:

* BSDF sampling of the continuation (lobe choice, GGX visible normals, cosine, tabulated
  lobes; :mod:`.compiled_bsdf`), its value ``f`` and ``f cos / pdf``;
* next-event estimation: one light chosen uniformly; the dome by resampled importance
  sampling over ``dome_candidates`` dome and as many BSDF candidates (the same estimator
  as :meth:`.tracer.Tracer._nee_resampled`: balance-heuristic weights of
  ``mean_RGB(f Le) cos``, one candidate kept), other lights (and the dome without
  candidates) by their sample and the power heuristic against the BSDF density; the
  samples of lights other than the dome are drawn by their numpy ``sample`` (one vectorised
  call per light and bounce), the dome's in the kernel;
* the unshadowed contribution and its shadow ray, traced for all vertices in one Embree
  occlusion call.

Russian roulette, emission found by escaping rays and the bookkeeping of live paths are
array operations per bounce, as in the numpy reference. The sample values, their
dimensions and the estimator are the reference's (:mod:`.tracer`), so the two paths give the
same image to floating-point rounding (tests/render/test_kernels.py). Frames: world for
``p``, ``ng``, ray directions; local (rows of ``frame``: tangent, bitangent, normal) for
``wo``, ``wi``; ``f`` in 1/sr without the cosine; densities per steradian; radiance in the
scene's linear RGB.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from . import rng
from .compiled_bsdf import bsdf_eval, bsdf_pdf, bsdf_sample
from .environment import dome_uv, lookup_uv, prefetch_lookup, prefetch_row_cdf, sample_at, sample_uv
from .path import FAR

MAX_CANDIDATES = rng.MAX_CANDIDATES
_opts = dict(cache=True, nogil=True, error_model="numpy", _nrt=False)     # see compiled_bsdf: nothing allocates


@njit(inline="always", **_opts)
def _power(a, b):
    a2, b2 = a * a, b * b
    return a2 / max(a2 + b2, 1e-300) if a2 > 0.0 else 0.0


@njit(inline="always", **_opts)
def _to_local(frame, k, x, y, z):
    return (frame[k, 0, 0] * x + frame[k, 0, 1] * y + frame[k, 0, 2] * z,
            frame[k, 1, 0] * x + frame[k, 1, 1] * y + frame[k, 1, 2] * z,
            frame[k, 2, 0] * x + frame[k, 2, 1] * y + frame[k, 2, 2] * z)


@njit(inline="always", **_opts)
def _to_world(frame, k, x, y, z):
    return (frame[k, 0, 0] * x + frame[k, 1, 0] * y + frame[k, 2, 0] * z,
            frame[k, 0, 1] * x + frame[k, 1, 1] * y + frame[k, 2, 1] * z,
            frame[k, 0, 2] * x + frame[k, 1, 2] * y + frame[k, 2, 2] * z)


MODE_NONE, MODE_RIS, MODE_NEE = 0, 1, 2


CHUNK = 32          # vertices per chunk of sample_vertex's passes (their dome data stays in L1)


@njit(**_opts)
def sample_vertex(mat, tab, dome, dome_index, n_lights, candidates, frame, ng, wo, mats, u, light_ix,
                  pre_wi, pre_dist, pre_li, pre_pdf, s_wi, s_ww, s_le, s_pl, s_pb, s_need, s_dist, mode, s_uv):
    """Phase 1 of a vertex: every direction whose BSDF value the estimator needs, in slots.

    Slot 0: the continuation (BSDF sample; ``s_pb`` its density, ``s_need`` its validity,
    the geometric-normal test included). The resampled dome estimator (``mode`` RIS) puts
    dome candidates ``c`` in slots ``1 + c`` and BSDF candidates ``c > 0`` in ``candidates +
    c`` (BSDF candidate 0 is slot 0), each with its dome radiance ``s_le`` and dome density
    ``s_pl``; plain NEE (``mode`` NEE) puts the light sample in slot 1 with its radiance,
    density and distance. ``s_need``: the slot's value is needed (the candidate or sample
    can carry light). Directions local (``s_wi``) and world (``s_ww``); ``s_uv`` scratch
    (the dome map's ``u, v, cos(lat)`` of the BSDF directions; ``u, v, p_cell`` of the dome samples).

    Vertices go by chunks of :data:`CHUNK` in three passes, so that the dome's scattered
    table reads are prefetched a chunk's work ahead of their use: (A) the BSDF samples, the
    map coordinates of their directions (prefetching their texels) and the conditional CDF
    lines the dome samples will search; (B) the dome samples' map coordinates (the CDF
    inversion, :func:`.environment.sample_uv`, into ``s_uv`` of their slots), prefetching
    their texels; (C) the dome samples' directions and lookups, the densities. Each vertex computes what it did in
    one pass, in the same order: the values do not depend on the chunking."""
    rec, p_cell, flat, dw, dh, drows, rot = dome
    lobes, (ts, cell) = mat[1], tab
    n = len(mats)
    for c0 in range(0, n, CHUNK):
        c1 = min(c0 + CHUNK, n)
        for k in range(c0, c1):
            m = mats[k]
            ox, oy, oz = wo[k, 0], wo[k, 1], wo[k, 2]
            gx, gy, gz = ng[k, 0], ng[k, 1], ng[k, 2]
            x, y, z, pdf, valid = bsdf_sample(lobes, ts, cell, m, ox, oy, oz, u[k, rng.LOBE_CHOICE],
                                              u[k, rng.BSDF_SAMPLE], u[k, rng.BSDF_SAMPLE + 1])
            wx, wy, wz = _to_world(frame, k, x, y, z)
            valid = valid and (wx * gx + wy * gy + wz * gz) > 0.0
            s_wi[k, 0, 0], s_wi[k, 0, 1], s_wi[k, 0, 2] = x, y, z
            s_ww[k, 0, 0], s_ww[k, 0, 1], s_ww[k, 0, 2] = wx, wy, wz
            s_pb[k, 0] = pdf
            s_need[k, 0] = valid
            for j in range(1, s_need.shape[1]):
                s_need[k, j] = False
            mode[k] = MODE_NONE
            if n_lights == 0 or light_ix[k] != dome_index:
                continue
            for c in range(max(candidates, 1)):                 # the dome samples' conditional CDFs
                kd = rng.dome_sample_dim(c)
                prefetch_row_cdf(rec, dw, drows, u[k, kd], u[k, kd + 1])
            if candidates == 0:
                continue
            mode[k] = MODE_RIS
            for c in range(1, candidates):
                j = candidates + c
                kb = rng.RIS_BSDF + 2 * (c - 1)
                a, b, cz, pb, bvalid = bsdf_sample(lobes, ts, cell, m, ox, oy, oz, u[k, rng.RIS_LOBE + c - 1],
                                                   u[k, kb], u[k, kb + 1])
                sx, sy, sz = _to_world(frame, k, a, b, cz)
                s_wi[k, j, 0], s_wi[k, j, 1], s_wi[k, j, 2] = a, b, cz
                s_ww[k, j, 0], s_ww[k, j, 1], s_ww[k, j, 2] = sx, sy, sz
                s_pb[k, j] = pb
                s_need[k, j] = bvalid
            for c in range(candidates):                         # BSDF candidate c: slot 0, then candidates + c
                j = 0 if c == 0 else candidates + c
                _uv_slot(p_cell, flat, dw, dh, drows, rot, s_ww[k, j, 0], s_ww[k, j, 1], s_ww[k, j, 2], s_uv, k, j)
        if n_lights == 0:
            continue
        for k in range(c0, c1):
            if light_ix[k] == dome_index:
                for c in range(max(candidates, 1)):                # dome sample c: slot 1 + c
                    kd = rng.dome_sample_dim(c)
                    uu, vv, pc = sample_uv(rec, dw, drows, u[k, kd], u[k, kd + 1])
                    s_uv[k, 1 + c, 0], s_uv[k, 1 + c, 1], s_uv[k, 1 + c, 2] = uu, vv, pc
                    prefetch_lookup(p_cell, flat, dw, dh, drows, uu, vv)
        for k in range(c0, c1):
            m = mats[k]
            ox, oy, oz = wo[k, 0], wo[k, 1], wo[k, 2]
            gx, gy, gz = ng[k, 0], ng[k, 1], ng[k, 2]
            lk = light_ix[k]
            if lk == dome_index and candidates > 0:
                for c in range(candidates):
                    j = 1 + c
                    kd = rng.dome_sample_dim(c)
                    sx, sy, sz, pl = sample_at(flat, dw, dh, drows, rot, s_uv[k, j, 0], s_uv[k, j, 1], s_uv[k, j, 2],
                                               s_le[k], j)
                    a, b, cz = _to_local(frame, k, sx, sy, sz)
                    s_ww[k, j, 0], s_ww[k, j, 1], s_ww[k, j, 2] = sx, sy, sz
                    s_wi[k, j, 0], s_wi[k, j, 1], s_wi[k, j, 2] = a, b, cz
                    s_pl[k, j] = pl
                    good = (pl > 0.0 and cz > 0.0 and (sx * gx + sy * gy + sz * gz) > 0.0
                            and np.isfinite(a) and np.isfinite(b) and np.isfinite(cz))
                    s_need[k, j] = good
                    s_pb[k, j] = bsdf_pdf(lobes, ts, cell, m, a, b, cz, ox, oy, oz) if good else 0.0
                for c in range(candidates):                     # BSDF candidate c: slot 0, then candidates + c
                    j = 0 if c == 0 else candidates + c
                    s_pl[k, j] = lookup_uv(p_cell, flat, dw, dh, drows, s_uv[k, j, 0], s_uv[k, j, 1], s_uv[k, j, 2],
                                           s_le[k], j)
                    if c == 0:
                        continue
                    sx, sy, sz = s_ww[k, j, 0], s_ww[k, j, 1], s_ww[k, j, 2]
                    pb = s_pb[k, j]
                    good = s_need[k, j] and pb > 0.0 and (sx * gx + sy * gy + sz * gz) > 0.0
                    s_need[k, j] = good
                    s_pb[k, j] = pb if good else 0.0
                continue
            if lk == dome_index:
                sx, sy, sz, pl = sample_at(flat, dw, dh, drows, rot, s_uv[k, 1, 0], s_uv[k, 1, 1], s_uv[k, 1, 2],
                                           s_le[k], 1)             # dome sample 0 (LIGHT_SAMPLE), pass B
                dist = np.inf
            else:
                sx, sy, sz, pl, dist = pre_wi[k, 0], pre_wi[k, 1], pre_wi[k, 2], pre_pdf[k], pre_dist[k]
                for c in range(3):
                    s_le[k, 1, c] = pre_li[k, c]
            a, b, cz = _to_local(frame, k, sx, sy, sz)
            s_wi[k, 1, 0], s_wi[k, 1, 1], s_wi[k, 1, 2] = a, b, cz
            s_ww[k, 1, 0], s_ww[k, 1, 1], s_ww[k, 1, 2] = sx, sy, sz
            s_pl[k, 1] = pl
            s_dist[k] = dist
            if (pl > 0.0 and cz > 0.0 and (sx * gx + sy * gy + sz * gz) > 0.0
                    and (s_le[k, 1, 0] > 0.0 or s_le[k, 1, 1] > 0.0 or s_le[k, 1, 2] > 0.0)):
                mode[k] = MODE_NEE
                s_need[k, 1] = True
                s_pb[k, 1] = bsdf_pdf(lobes, ts, cell, m, a, b, cz, ox, oy, oz)


@njit(inline="always", **_opts)
def _uv_slot(p_cell, flat, dw, dh, drows, rot, wx, wy, wz, s_uv, k, j):
    """The dome map's coordinates of slot ``j``'s direction into ``s_uv[k, j]``; prefetch its texels."""
    uu, vv, cl = dome_uv(rot, wx, wy, wz)
    s_uv[k, j, 0], s_uv[k, j, 1], s_uv[k, j, 2] = uu, vv, cl
    prefetch_lookup(p_cell, flat, dw, dh, drows, uu, vv)


@njit(**_opts)
def eval_slots(mat, compiled, mats, s_wi, wo, tex, s_need, s_f):
    """Phase 2 for materials of analytic components: ``s_f`` (1/sr, no cosine) of every needed slot."""
    comps = mat[0]
    for k in range(len(mats)):
        m = mats[k]
        if not compiled[m]:
            continue
        t0, t1, t2 = tex[k, 0], tex[k, 1], tex[k, 2]
        for j in range(s_need.shape[1]):
            if s_need[k, j]:
                r, g, b = bsdf_eval(comps, m, s_wi[k, j, 0], s_wi[k, j, 1], s_wi[k, j, 2], wo[k, 0], wo[k, 1],
                                    wo[k, 2], t0, t1, t2)
                s_f[k, j, 0], s_f[k, j, 1], s_f[k, j, 2] = r, g, b


@njit(**_opts)
def finish_vertex(candidates, n_lights, offset, light_delta, p, ng, u, light_ix, mode, order, w, target,
                  s_wi, s_ww, s_le, s_pl, s_pb, s_need, s_dist, s_f,
                  contrib, shadow_o, shadow_d, shadow_t, has_shadow, new_d, new_pdf, factor, ok):
    """Phase 3: the continuation's ``f cos / pdf``, and the NEE contribution (no path throughput,
    unshadowed) with its shadow ray (``order``, ``w``, ``target``: scratch of ``2 max(candidates, 1)``):
    the resampled candidate kept with probability proportional
    to ``mean_RGB(f Le) cos / (m p_dome + m p_bsdf)`` (candidates in the order dome 0..m-1,
    BSDF 0..m-1), or the light sample weighted by the power heuristic (1 for delta lights)."""
    for j in range(candidates):
        order[j] = 1 + j
        order[candidates + j] = candidates + j
    if candidates > 0:
        order[candidates] = 0
    for k in range(len(mode)):
        z, pdf, valid = s_wi[k, 0, 2], s_pb[k, 0], s_need[k, 0]
        scale = z / max(pdf, 1e-300)
        for c in range(3):
            factor[k, c] = s_f[k, 0, c] * scale if valid else 0.0
            contrib[k, c] = 0.0
            new_d[k, c] = s_ww[k, 0, c]
        new_pdf[k] = pdf
        ok[k] = valid
        has_shadow[k] = False
        if mode[k] == MODE_RIS:
            mc = candidates
            total = 0.0
            for i in range(2 * mc):
                j = order[i]
                t = 0.0
                if s_need[k, j]:
                    t = ((s_f[k, j, 0] * s_le[k, j, 0] + s_f[k, j, 1] * s_le[k, j, 1])
                         + s_f[k, j, 2] * s_le[k, j, 2]) / 3.0 * max(s_wi[k, j, 2], 0.0)
                pb = s_pb[k, j] if s_need[k, j] else 0.0
                denom = mc * (s_pl[k, j] + pb)
                target[i] = t
                w[i] = t / max(denom, 1e-300) if (t > 0.0 and denom > 0.0) else 0.0
                total += w[i]
            if not total > 0.0:
                continue
            pick = 2 * mc - 1
            for i in range(2 * mc - 1, -1, -1):
                if w[i] > 0.0:
                    pick = i
                    break
            threshold = u[k, rng.RIS_SELECT] * total
            cdf = 0.0
            for i in range(2 * mc):
                cdf += w[i]
                if cdf > threshold:
                    pick = i
                    break
            j = order[pick]
            scale = s_wi[k, j, 2] * total / target[pick]
            for c in range(3):
                contrib[k, c] = n_lights * (s_f[k, j, c] * s_le[k, j, c] * scale)
                shadow_o[k, c] = p[k, c] + ng[k, c] * offset
                shadow_d[k, c] = s_ww[k, j, c]
            shadow_t[k] = FAR
            has_shadow[k] = True
        elif mode[k] == MODE_NEE:
            if not (s_f[k, 1, 0] > 0.0 or s_f[k, 1, 1] > 0.0 or s_f[k, 1, 2] > 0.0):
                continue
            pdf_sel = s_pl[k, 1] / n_lights
            weight = 1.0 if light_delta[light_ix[k]] else _power(pdf_sel, s_pb[k, 1])
            scale = s_wi[k, 1, 2] * weight / pdf_sel
            for c in range(3):
                contrib[k, c] = s_f[k, 1, c] * s_le[k, 1, c] * scale
                shadow_o[k, c] = p[k, c] + ng[k, c] * offset
                shadow_d[k, c] = s_ww[k, 1, c]
            dist = s_dist[k]
            shadow_t[k] = dist * (1.0 - 1e-4) - offset if np.isfinite(dist) else FAR
            has_shadow[k] = True


def _light_samples(tracer, packed, p, u, light_ix):
    """Samples ``(wi, dist, radiance, pdf)`` of the lights other than the dome, each drawn by its
    numpy ``sample`` for the vertices that chose it (zeros elsewhere)."""
    n = len(p)
    wi, dist, li, pdf = np.zeros((n, 3)), np.full(n, np.inf), np.zeros((n, 3)), np.zeros(n)
    lights = tracer.lights
    for k, light in enumerate(lights):
        if k == packed.dome_index:
            continue
        sel = slice(None) if len(lights) == 1 else np.nonzero(light_ix == k)[0]
        p_k = p[sel]
        if len(p_k) == 0:
            continue
        w_k, d_k, l_k, q_k = light.sample(p_k, u[sel, rng.LIGHT_SAMPLE], u[sel, rng.LIGHT_SAMPLE + 1])
        wi[sel], dist[sel], li[sel], pdf[sel] = w_k, d_k, l_k, q_k
    return wi, dist, li, pdf


def _textures(tracer, packed, mats, uv):
    """Per-hit diffuse colours ``(N, 3)`` of textured materials (zeros elsewhere)."""
    tex = np.zeros((len(mats), 3))
    for m in np.nonzero(packed.textured)[0]:
        sel = np.nonzero(mats == m)[0]
        if len(sel):
            tex[sel] = tracer.scene.materials[m].texture.lookup(uv[sel])
    return tex


def _numpy_values(tracer, packed, mats, uv, wo, s_wi, s_need, s_f) -> None:
    """Phase 2 for the other materials (tables, OpenPBR, ...): their own ``eval`` on all their
    needed slots of the bounce at once."""
    present = np.unique(mats)
    for m in present[~packed.compiled[present]]:
        k, j = np.nonzero(s_need & (mats == m)[:, None])
        if len(k):
            bsdf = tracer.scene.materials[m].bsdf_at(uv[k])
            s_f[k, j] = bsdf.eval(s_wi[k, j], wo[k])


def vertex(tracer, packed, p, frame, ng, wo, mats, uv, u, candidates):
    """:meth:`.tracer.Tracer._scatter` compiled: the NEE contribution (shadowed), the continuation's
    world direction, density, throughput factor and validity, with one occlusion call."""
    n = len(p)
    n_lights = len(tracer.lights)
    light_ix = (np.minimum((u[:, rng.LIGHT_CHOICE] * n_lights).astype(np.int64), n_lights - 1)
                if n_lights else np.full(n, -1, np.int64))
    pre = _light_samples(tracer, packed, p, u, light_ix)
    delta = np.array([bool(light.delta) for light in tracer.lights] or [False])
    slots = max(2 * candidates, 2)
    s_wi, s_ww, s_le = np.zeros((n, slots, 3)), np.zeros((n, slots, 3)), np.zeros((n, slots, 3))
    s_pl, s_pb, s_need = np.zeros((n, slots)), np.zeros((n, slots)), np.zeros((n, slots), bool)
    s_dist, mode = np.full(n, np.inf), np.zeros(n, np.int64)
    mats = mats.astype(np.int64)
    sample_vertex(packed.mat, packed.tab, packed.dome, packed.dome_index, n_lights, candidates, frame, ng, wo, mats,
                  u, light_ix, *pre, s_wi, s_ww, s_le, s_pl, s_pb, s_need, s_dist, mode, np.empty((n, slots, 3)))
    s_f = np.zeros((n, slots, 3))
    eval_slots(packed.mat, packed.compiled, mats, s_wi, wo, _textures(tracer, packed, mats, uv), s_need, s_f)
    if not packed.compiled.all():
        _numpy_values(tracer, packed, mats, uv, wo, s_wi, s_need, s_f)
    contrib, shadow_o, shadow_d = np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3))
    shadow_t, has = np.empty(n), np.empty(n, bool)
    new_d, new_pdf, factor, ok = np.empty((n, 3)), np.empty(n), np.empty((n, 3)), np.empty(n, bool)
    n_c = 2 * max(candidates, 1)
    finish_vertex(candidates, n_lights, tracer.offset, delta, p, ng, u, light_ix, mode, np.zeros(n_c, np.int64),
                  np.zeros(n_c), np.zeros(n_c), s_wi, s_ww, s_le, s_pl, s_pb,
                  s_need, s_dist, s_f, contrib, shadow_o, shadow_d, shadow_t, has, new_d, new_pdf, factor, ok)
    idx = np.nonzero(has)[0]
    if len(idx):
        blocked = tracer._occluded(shadow_o[idx], shadow_d[idx], shadow_t[idx])
        contrib[idx[blocked]] = 0.0
    return contrib, new_d, new_pdf, factor, ok



@njit(**_opts)
def _advance(offset, rr_depth, depth, L, T, alive, p, ng, u, contrib, new_d, new_pdf, throughput, ok,
             o_out, d_out, pdf_out, p_out, alive_out):
    """:meth:`.tracer.Tracer._advance` per path, the same operations in the same order; returns
    how many paths survive (their rays compacted to the front of the ``*_out`` arrays)."""
    n_out = 0
    roulette = depth + 1 >= rr_depth
    for k in range(len(alive)):
        a = alive[k]
        t0 = T[a, 0]
        t1 = T[a, 1]
        t2 = T[a, 2]
        L[a, 0] += t0 * contrib[k, 0]
        L[a, 1] += t1 * contrib[k, 1]
        L[a, 2] += t2 * contrib[k, 2]
        t0, t1, t2 = t0 * throughput[k, 0], t1 * throughput[k, 1], t2 * throughput[k, 2]
        good = ok[k]
        if roulette:
            top = _nan_max(t0, t1, t2)
            q = min(max(top, 0.0), 0.95) if top == top else top
            good = good and u[k, rng.ROULETTE] < q
            scale = max(q, 1e-12) if q == q else q
            t0, t1, t2 = t0 / scale, t1 / scale, t2 / scale
        good = good and np.isfinite(t0) and np.isfinite(t1) and np.isfinite(t2) and _nan_max(t0, t1, t2) > 0.0
        T[a, 0], T[a, 1], T[a, 2] = t0, t1, t2
        if not good:
            continue
        dot = new_d[k, 0] * ng[k, 0] + new_d[k, 1] * ng[k, 1] + new_d[k, 2] * ng[k, 2]
        side = 1.0 if dot > 0.0 else (-1.0 if dot < 0.0 else (0.0 if dot == 0.0 else dot))    # np.sign
        for c in range(3):
            o_out[n_out, c] = p[k, c] + ng[k, c] * side * offset
            d_out[n_out, c] = new_d[k, c]
            p_out[n_out, c] = p[k, c]
        pdf_out[n_out] = new_pdf[k]
        alive_out[n_out] = a
        n_out += 1
    return n_out


@njit(inline="always", **_opts)
def _nan_max(a, b, c):
    """``max`` of three with numpy's NaN propagation."""
    if a != a or b != b or c != c:
        return np.nan
    return max(max(a, b), c)


def advance(offset, rr_depth, L, T, alive, p, ng, u, contrib, new_d, new_pdf, throughput, ok, depth):
    """:meth:`.tracer.Tracer._advance` compiled: ``L`` and ``T`` updated in place, the surviving
    paths' ``(alive, o, d, prev_pdf, prev_p)``."""
    n = len(alive)
    o, d, pdf, p_next, alive_next = np.empty((n, 3)), np.empty((n, 3)), np.empty(n), np.empty((n, 3)), \
        np.empty(n, alive.dtype)
    m = _advance(offset, rr_depth, depth, L, T, alive, p, ng, u, contrib, new_d, new_pdf, throughput, ok,
                 o, d, pdf, p_next, alive_next)
    return alive_next[:m], o[:m], d[:m], pdf[:m], p_next[:m]
