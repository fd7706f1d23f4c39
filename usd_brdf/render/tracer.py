"""The wavefront path tracer: Embree for rays; this module's numpy shading is the reference
path (``RenderSettings.kernel = "numpy"``), :mod:`.wavefront` the same estimator compiled
(``"numba"``, the default; :meth:`Tracer.kernel_for`).

A batch of paths advances one bounce at a time. At every vertex:

1. **Emission found by the path**: rays that miss the geometry see the lights at
   infinity (dome, distant cones); rays that pass an area light see it. Beyond the
   camera ray, emission is weighted by the power heuristic against light sampling;
   with the resampled dome estimator (``dome_candidates > 0``; the default is 0) a dome
   is seen by camera rays only, since its NEE covers all of its light.
2. **Next-event estimation**: one light chosen uniformly, a direction sampled from it,
   a shadow ray; weighted by the power heuristic against BSDF sampling (weight 1 for
   delta lights). A dome instead gets resampled importance sampling: of
   ``dome_candidates`` dome samples and as many BSDF samples (the first is the path's
   continuation), weighted by the unshadowed ``f Le cos`` over the balance-heuristic
   density, one is kept and gets the shadow ray (:meth:`Tracer._nee_resampled`): the
   product of a glossy lobe and a broad sky is sampled better per sample than by either
   alone, though not per unit of time since the dome is sampled by CDF inversion
   (:class:`RenderSettings`), so it is off by default.
3. **BSDF sampling** continues the path; the throughput takes ``f cos / pdf``.
4. **Russian roulette** from ``RR_DEPTH`` on, with survival ``min(0.95, max T)``.

Shading is two-sided: the shading frame turns to the side the path arrives from.
Embree's ``tnear`` is fixed at 0, so every secondary ray starts ``offset`` away from
the surface along the geometric normal, on the side it leaves toward. A path's
random numbers are a pure function of (seed, pixel, sample, dimension) in the stream
``RenderSettings.sampler`` names (:mod:`.rng`: ZSobol, the default, or independent),
and a batch's pixel sums add its samples in a fixed order: the image does not depend
on how the work is split.

Radiance is in the scene's linear RGB (the lights' and materials' colour space).
"""

from __future__ import annotations

import threading
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from functools import partial

import numpy as np

from . import rng, wavefront
from .compiled_scene import pack
from .kernels import shade_hits
from .lights import DomeLight
from .path import FAR, OFFSET_SCALE, RR_DEPTH, bounce_uniforms  # noqa: F401 (re-exported)
from .sampling import power_heuristic

_bounce_uniforms = bounce_uniforms


@dataclass(frozen=True)
class RenderSettings:
    width: int = 256
    height: int = 256
    spp: int = 16
    seed: int = 0
    max_depth: int = 8              # scattering events per path (Mitsuba's max_depth is this + 1)
    threads: int = 2
    #: Paths traced together: Python and numpy overhead per batch against memory per batch. At
    #: 32768 a batch's per-bounce arrays (up to 3 MiB each) were returned to the kernel and
    #: faulted in again by the worker threads' glibc arenas: on two threads, 0.5 M page faults and
    #: 1.1 s of system time per 3.3 s frame (bench scene, 256 x 256, 64 spp); 16384 takes that
    #: frame 2.86 s against 3.30 s (mean of 3), one thread unchanged (5.23 s against 5.21 s).
    batch_paths: int = 16384
    sampler: str = "zsobol"         # the sample stream (rng.SAMPLERS): "zsobol" or "independent"
    #: Resampled dome NEE: candidates per strategy; 0 (the default) is plain NEE with the power
    #: heuristic. With the dome sampled by CDF inversion, 2 candidates lower the per-sample error
    #: by 5% (bench scene, MSE x spp 0.119 against 0.125) and the variance inside the demo's silk
    #: by 42%, but cost 1.2-2.2x the time: variance x time is 16% worse on the bench scene on two
    #: threads (mean of three paired runs), 32% on one (median of four), and 26% worse on the
    #: demo's silk (2026-12-25).
    dome_candidates: int = 0
    kernel: str = "numba"           # the per-vertex code (KERNELS): compiled wavefront, or the numpy reference


KERNELS = ("numba", "numpy")


class Tracer:
    """A scene made ready to trace: its Embree BVH and per-triangle shading arrays."""

    def __init__(self, scene):
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        if scene.camera is None:
            raise ValueError(f"{scene.source}: no UsdGeom.Camera to render from")
        self.scene = scene
        self.embree = rtcore_scene.EmbreeScene()
        if scene.n_triangles:
            vertices = scene.positions.reshape(-1, 3).astype(np.float32)
            faces = np.arange(len(vertices), dtype=np.int32).reshape(-1, 3)
            TriangleMesh(self.embree, vertices, faces)
        lo, hi = scene.bounds()
        self.extent = float(max(np.max(np.abs(lo)), np.max(np.abs(hi)), np.linalg.norm(hi - lo), 1e-3))
        self.offset = OFFSET_SCALE * self.extent
        self.ng = np.ascontiguousarray(scene.geometric_normals())
        self.rotation = np.array([m.tangent_rotation for m in scene.materials] or [0.0], dtype=np.float64)
        self.lights = list(scene.lights)
        self.area_lights = [light for light in self.lights if not light.infinite]
        self.infinite_lights = [light for light in self.lights if light.infinite]
        emission = np.array([m.emission for m in scene.materials], dtype=np.float64).reshape(-1, 3)
        self.emissive = emission if np.any(emission > 0.0) else None
        self._lock = threading.Lock()
        self.stats = {"rays": 0, "shadow_rays": 0, "paths": 0}
        self._packed = None
        if scene.n_triangles:                        # commit the BVH before threads share it
            self._intersect(np.zeros((1, 3)), np.array([[0.0, 0.0, 1.0]]))

    def _count(self, key: str, n: int) -> None:
        with self._lock:
            self.stats[key] += int(n)

    # --- rays -------------------------------------------------------------------

    def _intersect(self, o, d):
        if not self.scene.n_triangles:
            n = len(o)
            return np.full(n, np.inf), np.full(n, -1, np.int64), np.zeros(n), np.zeros(n)
        self._count("rays", len(o))
        hit = self.embree.run(o.astype(np.float32), d.astype(np.float32), output=1)
        prim = hit["primID"].astype(np.int64)
        t = np.where(prim >= 0, hit["tfar"].astype(np.float64), np.inf)
        return t, prim, hit["u"].astype(np.float64), hit["v"].astype(np.float64)

    def _occluded(self, o, d, dist):
        if not self.scene.n_triangles or len(o) == 0:
            return np.zeros(len(o), bool)
        dists = np.minimum(dist, FAR).astype(np.float32)
        self._count("shadow_rays", len(o))
        return self.embree.run(o.astype(np.float32), d.astype(np.float32), query="OCCLUDED", dists=dists) >= 0

    # --- a batch of paths ---------------------------------------------------------

    def compiled(self):
        """The scene packed for the compiled wavefront (:func:`.compiled_scene.pack`, once), or
        the reason it cannot be (a string): such a scene renders on the numpy path."""
        if self._packed is None:
            packed = pack(self)
            with self._lock:
                if self._packed is None:
                    self._packed = packed
        return self._packed

    def kernel_for(self, settings: RenderSettings) -> str:
        """The kernel that renders with ``settings``: "numba" unless asked for numpy or the
        scene has no compiled form (:meth:`compiled`)."""
        if settings.kernel not in KERNELS:
            raise ValueError(f"kernel {settings.kernel!r}: expected one of {', '.join(KERNELS)}")
        return "numba" if settings.kernel == "numba" and not isinstance(self.compiled(), str) else "numpy"

    def radiance(self, pixels: np.ndarray, samples: np.ndarray, settings: RenderSettings) -> np.ndarray:
        """Radiance ``(N, 3)`` of the paths (pixel index, sample index) of one batch."""
        w, h = settings.width, settings.height
        if not 0 <= settings.dome_candidates <= rng.MAX_CANDIDATES:
            raise ValueError(f"dome_candidates {settings.dome_candidates}: expected 0 to {rng.MAX_CANDIDATES}")
        # the per-vertex work: the compiled wavefront or the numpy reference (same estimator, same samples)
        compiled = self.kernel_for(settings) == "numba"
        scatter = partial(wavefront.vertex, self, self.compiled()) if compiled else self._scatter
        advance = partial(wavefront.advance, self.offset, RR_DEPTH) if compiled else self._advance
        resampled = settings.dome_candidates > 0
        path_id = pixels.astype(np.uint64) * np.uint64(settings.spp) + samples.astype(np.uint64)
        stream = rng.stream(settings.sampler, settings.seed, w, h, settings.spp)
        jitter = stream.uniforms(path_id, 0, rng.CAMERA_DIMS)
        px = (pixels % w) + jitter[:, 0]
        py = (pixels // w) + jitter[:, 1]
        o, d, t_max = self.scene.camera.rays(px, py, w, h)
        n = len(pixels)
        self._count("paths", n)
        L = np.zeros((n, 3))
        T = np.ones((n, 3))
        alive = np.arange(n)
        prev_pdf = np.zeros(n)              # BSDF density of the last bounce (0: camera ray)
        prev_p = o.copy()
        for depth in range(settings.max_depth + 1):
            if len(alive) == 0:
                break
            t, prim, bu, bv = self._intersect(o, d)
            if depth == 0:                                   # the far clipping plane
                t = np.where(t <= t_max, t, np.inf)
                prim = np.where(np.isfinite(t), prim, -1)
            self._add_emission(L, T, alive, o, d, t, prim, prev_pdf, prev_p, depth, resampled)
            if self.emissive is not None:                   # emissive surfaces: found only by the path
                hits = prim >= 0
                L[alive[hits]] += T[alive[hits]] * self.emissive[self.scene.material_ids[prim[hits]]]
            if depth == settings.max_depth:                  # the last ray only collects emission
                break
            keep = prim >= 0
            alive, d, prim, bu, bv = alive[keep], d[keep], prim[keep], bu[keep], bv[keep]
            if len(alive) == 0:
                break
            pid = path_id[alive]
            p, frame, ng, wo, mats, uv = self._shading(prim, bu, bv, d)
            u = _bounce_uniforms(stream, pid, depth, settings.dome_candidates)
            contrib, new_d, new_pdf, throughput, ok = scatter(p, frame, ng, wo, mats, uv, u, settings.dome_candidates)
            alive, o, d, prev_pdf, prev_p = advance(L, T, alive, p, ng, u, contrib, new_d, new_pdf, throughput, ok,
                                                    depth)
        return L

    def _advance(self, L, T, alive, p, ng, u, contrib, new_d, new_pdf, throughput, ok, depth):
        """After a vertex: its NEE contribution into ``L``, the throughput ``T`` times the
        continuation's factor, Russian roulette from ``RR_DEPTH`` on (survival ``min(0.95, max T)``),
        and the surviving paths' next rays: ``(alive, o, d, prev_pdf, prev_p)``
        (:func:`.wavefront.advance` compiled)."""
        T_a = T[alive]
        L[alive] += T_a * contrib
        T_a = T_a * throughput
        if depth + 1 >= RR_DEPTH:
            q = np.clip(T_a.max(axis=1), 0.0, 0.95)
            survive = u[:, rng.ROULETTE] < q
            ok &= survive
            T_a = T_a / np.maximum(q, 1e-12)[:, None]
        ok &= np.all(np.isfinite(T_a), axis=1) & (T_a.max(axis=1) > 0.0)
        T[alive] = T_a
        side = np.sign(np.sum(new_d * ng, axis=1))[:, None]
        return alive[ok], (p + ng * side * self.offset)[ok], new_d[ok], new_pdf[ok], p[ok]

    def _add_emission(self, L, T, alive, o, d, t, prim, prev_pdf, prev_p, depth, resampled=False):
        """Emission reached by the rays of this bounce (area lights before ``t``; infinite lights on a miss).
        With ``resampled`` a dome is seen by camera rays only: NEE covers the rest (:meth:`_nee_resampled`)."""
        n_lights = max(len(self.lights), 1)
        for light in self.area_lights:
            t_l, Le = light.intersect(o, d)
            seen = t_l < t
            if not np.any(seen):
                continue
            weight = np.ones(len(o)) if depth == 0 else \
                power_heuristic(prev_pdf, light.pdf(prev_p, d, t_l) / n_lights)
            L[alive[seen]] += T[alive[seen]] * Le[seen] * weight[seen, None]
        seen_by_misses = [light for light in self.infinite_lights
                          if not (resampled and depth > 0 and isinstance(light, DomeLight))]
        if not seen_by_misses:
            return
        miss = prim < 0
        if not np.any(miss):
            return
        d_miss = d[miss]
        for light in seen_by_misses:
            Le, pdf_light = light.miss(d_miss)
            if depth == 0:
                weight = np.ones(len(d_miss))
            else:
                weight = power_heuristic(prev_pdf[miss], pdf_light / n_lights)
            L[alive[miss]] += T[alive[miss]] * Le * weight[:, None]

    def _shading(self, prim, bu, bv, d):
        """Hit points, two-sided shading frames, geometric normals facing the path, local wo,
        material ids and texture coordinates (:func:`.kernels.shade_hits`)."""
        n = len(prim)
        p, frame, ng, wo = np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((n, 3)), np.empty((n, 3))
        mats, uv = np.empty(n, np.int32), np.empty((n, 2))
        s = self.scene
        shade_hits(s.positions, s.normals, s.uvs, self.ng, s.tangents, s.material_ids, self.rotation, prim, bu, bv,
                   np.ascontiguousarray(d), p, frame, ng, wo, mats, uv)
        return p, frame, ng, wo, mats, uv

    def _scatter(self, p, frame, ng, wo, mats, uv, u, candidates=0):
        """NEE contribution ``(N, 3)`` (without the path throughput), and the continuation:
        new world direction, its BSDF density, the throughput factor and validity. ``u``:
        the bounce's ``(N, rng.DIMS_PER_BOUNCE)`` sample values; ``candidates``: the
        resampled dome estimator's candidates per strategy (0: plain NEE, :meth:`_nee`)."""
        n = len(p)
        contrib = np.zeros((n, 3))
        new_d = np.zeros((n, 3))
        new_pdf = np.zeros(n)
        factor = np.zeros((n, 3))
        ok = np.zeros(n, bool)
        light_ix = np.minimum((u[:, rng.LIGHT_CHOICE] * len(self.lights)).astype(np.int64), len(self.lights) - 1) \
            if self.lights else None
        groups = np.unique(mats)
        for m in groups:
            sel = slice(None) if len(groups) == 1 else np.nonzero(mats == m)[0]
            bsdf = self.scene.materials[m].bsdf_at(uv[sel])
            wo_m, frame_m, ng_m, u_m = wo[sel], frame[sel], ng[sel], u[sel]
            wi, pdf, valid = bsdf.sample(wo_m, u_m[:, rng.LOBE_CHOICE], u_m[:, rng.BSDF_SAMPLE],
                                         u_m[:, rng.BSDF_SAMPLE + 1])
            wi_w = np.einsum("nji,nj->ni", frame_m, wi)
            valid &= np.einsum("ij,ij->i", wi_w, ng_m) > 0.0     # no leaks through the geometric surface
            f = bsdf.eval(wi, wo_m)
            weight = f * (wi[:, 2] / np.maximum(pdf, 1e-300))[:, None]
            weight[~valid] = 0.0
            if self.lights:
                contrib[sel] = self._nee(p[sel], frame_m, ng_m, wo_m, bsdf, light_ix[sel], u_m,
                                         (wi, wi_w, pdf, valid), candidates)
            new_d[sel], new_pdf[sel], factor[sel], ok[sel] = wi_w, pdf, weight, valid
        return contrib, new_d, new_pdf, factor, ok

    def _nee(self, p, frame, ng, wo, bsdf, light_ix, u, continuation, candidates):
        """Light-sampling contribution f cos Li w / pdf per vertex (no path throughput): one
        light chosen uniformly; the dome by :meth:`_nee_resampled` when ``candidates``."""
        out = np.zeros((len(p), 3))
        n_lights = len(self.lights)
        u1, u2 = u[:, rng.LIGHT_SAMPLE], u[:, rng.LIGHT_SAMPLE + 1]
        for k, light in enumerate(self.lights):
            sel = np.arange(len(p)) if n_lights == 1 else np.nonzero(light_ix == k)[0]
            if len(sel) == 0:
                continue
            if candidates and isinstance(light, DomeLight):
                rows = sel if n_lights > 1 else slice(None)
                out[sel] = n_lights * self._nee_resampled(
                    p[rows], frame[rows], ng[rows], wo[rows], bsdf if n_lights == 1 else bsdf.subset(sel),
                    light, u[rows], tuple(c[rows] for c in continuation), candidates)
                continue
            p_k = p if n_lights == 1 else p[sel]
            frame_k = frame if n_lights == 1 else frame[sel]
            ng_k = ng if n_lights == 1 else ng[sel]
            wo_k = wo if n_lights == 1 else wo[sel]
            bsdf_k = bsdf if n_lights == 1 else bsdf.subset(sel)
            uu1, uu2 = (u1, u2) if n_lights == 1 else (u1[sel], u2[sel])
            wi_w, dist, Li, pdf_l = light.sample(p_k, uu1, uu2)
            wi = np.einsum("nij,nj->ni", frame_k, wi_w)
            # Cheap tests first: the BSDF is evaluated only toward directions that can carry light.
            idx = np.nonzero((pdf_l > 0.0) & (wi[:, 2] > 0.0) & (np.einsum("ij,ij->i", wi_w, ng_k) > 0.0)
                             & np.any(Li > 0.0, axis=1))[0]
            if len(idx) == 0:
                continue
            f = bsdf_k.subset(idx).eval(wi[idx], wo_k[idx])
            keep = np.any(f > 0.0, axis=1)
            idx, f = idx[keep], f[keep]
            origin = p_k[idx] + ng_k[idx] * self.offset
            shadow_dist = np.where(np.isfinite(dist[idx]), dist[idx] * (1.0 - 1e-4) - self.offset, FAR)
            free = ~self._occluded(origin, wi_w[idx], shadow_dist)
            idx, f = idx[free], f[free]
            pdf_sel = pdf_l[idx] / n_lights
            if light.delta:
                weight = np.ones(len(idx))
            else:
                weight = power_heuristic(pdf_sel, bsdf.pdf(wi[idx], wo_k[idx]))
            out[sel[idx]] = f * Li[idx] * (wi[idx, 2] * weight / pdf_sel)[:, None]
        return out

    def _nee_resampled(self, p, frame, ng, wo, bsdf, light, u, continuation, m):
        """The dome's direct light by resampled importance sampling (Talbot et al. 2005) over
        ``m`` dome samples and ``m`` BSDF samples (the first is the path's continuation).

        Candidate ``x`` gets the weight ``p_hat(x) / (m p_dome(x) + m p_bsdf(x))`` (the balance
        heuristic over all candidates, Bitterli et al. 2020's generalised RIS), with the target
        ``p_hat = mean_RGB(f Le) cos(theta_i)``, the unshadowed integrand; one candidate ``y``
        is kept with probability proportional to its weight and the estimate is
        ``f Le cos (y) V(y) / p_hat(y) * sum of weights`` (no path throughput): unbiased
        wherever ``p_hat > 0`` covers the integrand, and it covers the dome's whole
        contribution, so rays that escape after a bounce add no dome emission.
        Directions world unless named local; densities per steradian; f without cosine."""
        n = len(p)
        wi_c, pdf_c, valid_c = continuation[0], continuation[2], continuation[3]
        wi_l, wiw_l, le_l, pl_l, ok_l = [], [], [], [], []
        for c in range(m):                                     # dome samples
            k = rng.dome_sample_dim(c)
            wi_w, _, Le, pdf_l = light.sample(p, u[:, k], u[:, k + 1])
            wi_l.append(np.einsum("nij,nj->ni", frame, wi_w))
            wiw_l.append(wi_w)
            le_l.append(Le)
            pl_l.append(pdf_l)
            ok_l.append(pdf_l > 0.0)
        for c in range(m):                                     # BSDF samples
            if c == 0:
                wi, pdf_b, valid = wi_c, pdf_c, valid_c
            else:
                k = rng.RIS_BSDF + 2 * (c - 1)
                wi, pdf_b, valid = bsdf.sample(wo, u[:, rng.RIS_LOBE + c - 1], u[:, k], u[:, k + 1])
            wi_w = np.einsum("nji,nj->ni", frame, wi)
            Le, pdf_l = light.miss(wi_w)
            wi_l.append(wi)
            wiw_l.append(wi_w)
            le_l.append(Le)
            pl_l.append(pdf_l)
            ok_l.append(valid & (pdf_b > 0.0))
        wi, wi_w, Le = np.concatenate(wi_l), np.concatenate(wiw_l), np.concatenate(le_l)
        pdf_l, ok = np.concatenate(pl_l), np.concatenate(ok_l)
        rows = np.tile(np.arange(n), 2 * m)
        wo_r, ng_r = wo[rows], ng[rows]
        ok &= (wi[:, 2] > 0.0) & (np.einsum("ij,ij->i", wi_w, ng_r) > 0.0) & np.all(np.isfinite(wi), axis=1)
        f = np.zeros((len(wi), 3))
        pdf_b = np.zeros(len(wi))
        idx = np.nonzero(ok)[0]
        if len(idx):
            b = bsdf.subset(rows[idx])
            f[idx] = b.eval(wi[idx], wo_r[idx])
            pdf_b[idx] = b.pdf(wi[idx], wo_r[idx])
        target = np.where(ok, np.mean(f * Le, axis=1) * np.maximum(wi[:, 2], 0.0), 0.0)
        denom = m * (pdf_l + pdf_b)
        w = np.where((target > 0.0) & (denom > 0.0), target / np.maximum(denom, 1e-300), 0.0).reshape(2 * m, n)
        cdf = np.cumsum(w, axis=0)
        total = cdf[-1]
        above = cdf > (u[:, rng.RIS_SELECT] * total)[None, :]
        last = 2 * m - 1 - np.argmax(w[::-1] > 0.0, axis=0)        # when rounding leaves no cdf above u * total
        pick = np.where(above.any(axis=0), np.argmax(above, axis=0), last)
        chosen = pick * n + np.arange(n)
        has = np.nonzero(total > 0.0)[0]
        out = np.zeros((n, 3))
        if len(has) == 0:
            return out
        y = chosen[has]
        origin = p[has] + ng[has] * self.offset
        free = ~self._occluded(origin, wi_w[y], np.full(len(has), FAR))
        has, y = has[free], y[free]
        out[has] = f[y] * Le[y] * (wi[y, 2] * total[has] / target[y])[:, None]
        return out

    # --- images ---------------------------------------------------------------------

    def render_samples(self, settings: RenderSettings, sample_start: int, sample_stop: int,
                       progress=None, stop=None) -> np.ndarray:
        """The sum over samples ``[sample_start, sample_stop)`` of every pixel's radiance,
        ``(height, width, 3)`` float64. Batches run on ``settings.threads`` threads; each
        batch's pixel sums are independent of the split. Once ``stop`` (a
        ``threading.Event``) is set, batches not yet started are skipped: the caller drops
        that incomplete result (an interrupted render, :mod:`.progressive`)."""
        w, h = settings.width, settings.height
        n_pix = w * h
        n_s = sample_stop - sample_start
        per_batch = max(1, settings.batch_paths // max(n_s, 1)) if n_s <= settings.batch_paths else 1
        batches = [(lo, min(lo + per_batch, n_pix)) for lo in range(0, n_pix, per_batch)]
        out = np.zeros((n_pix, 3))

        def run(batch):
            if stop is not None and stop.is_set():
                return
            lo, hi = batch
            pixels = np.repeat(np.arange(lo, hi), n_s)
            samples = np.tile(np.arange(sample_start, sample_stop), hi - lo)
            radiance = self.radiance(pixels, samples, settings)
            out[lo:hi] = radiance.reshape(hi - lo, n_s, 3).sum(axis=1)
            if progress is not None:
                progress((hi - lo) * n_s)

        if settings.threads <= 1:
            for b in batches:
                run(b)
        else:
            with ThreadPoolExecutor(settings.threads) as pool:
                list(pool.map(run, batches))
        return out.reshape(h, w, 3)
