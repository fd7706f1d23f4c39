"""The tracer's BSDFs compiled (numba): evaluate, sample and give the density, one vertex at a time.

The same functions as :mod:`.bsdf`, :mod:`.measured` and :mod:`.openpbr_bsdf`'s lobes, in the
same order of floating-point operations where it matters (the reference numpy path and this
one give the same image to float rounding, tests/render/test_kernels.py). Everything is in
the local shading frame (normal +Z, tangent +X); ``f`` in 1/sr without the cosine, RGB in the
render working space; densities per steradian.

A material is a row of the packed arrays of :func:`usd_brdf.render.compiled_scene.pack`:

* value components (``COMP_*``), summed, times a per-channel factor, then optionally a
  3x3 colour matrix (negatives clipped), exactly as :class:`.scene_materials.ColorConverter`;
* sampling lobes (``LOBE_*``) with mixture weights: the one-sample balance heuristic of
  :class:`.bsdf.Bsdf`.

A material is two float64 records, one row each of ``comps`` (its value: ``factor`` (3),
``has_matrix``, ``matrix`` (3x3, row-major), then per component its ``COMP_*`` kind and
``COMP_PARAMS`` parameters; :data:`COMP_COLS` columns) and ``lobes`` (its sampling: the
number of lobes, then per lobe its ``LOBE_*`` kind, weight, ``alpha_x``, ``alpha_y``,
rotation (radians) and sampler index; :data:`LOBE_COLS` columns). ``ts`` holds the table
samplers (float64: :data:`SAMPLER_HEADER` numbers per sampler, then their node angles, row
CDFs and solid angles at the header's offsets), ``cell`` their float32 cell CDFs; ``tex``
the per-hit diffuse colour of textured preview surfaces. One record per material, passed
as one array, keeps the calls between these functions cheap: a tuple of nine arrays
passed by value cost more than a Lambert sample itself. Measured tables are evaluated by their
own compiled lookup (:mod:`usd_brdf.table.lookup`, called by :mod:`.wavefront` on all the
directions of a bounce at once): inlining the quadrilinear lookup here cost minutes of
compilation. Values of OpenPBR and other models without analytic components here come from
their numpy ``eval`` the same way; their sampling lobes are all compiled.
"""

from __future__ import annotations

import numpy as np
from numba import njit


COMP_NONE, COMP_LAMBERT, COMP_CONDUCTOR, COMP_GGX, COMP_PREVIEW, COMP_TABLE, COMP_PREVIEW_TEXTURED = range(7)
LOBE_NONE, LOBE_COSINE, LOBE_GGX, LOBE_TABLE = range(4)
MAX_COMPONENTS = 4
MAX_LOBES = 4
COMP_PARAMS = 12
LOBE_PARAMS = 4            # alpha_x, alpha_y, rotation (radians), sampler index
COMP_HEAD = 13             # factor (3), has_matrix, matrix (9)
COMP_STRIDE = 1 + COMP_PARAMS
COMP_COLS = COMP_HEAD + MAX_COMPONENTS * COMP_STRIDE
LOBE_STRIDE = 2 + LOBE_PARAMS        # kind, weight, parameters
LOBE_COLS = 1 + MAX_LOBES * LOBE_STRIDE
SAMPLER_HEADER = 10        # isotropic, theta_o nodes, phi_o nodes, n_theta, n_phi, offsets of
#                            theta_o, phi_o, row_cdf (in ts), cell_cdf (in cell), omega (in ts)
ROUGHNESS_MIN = 0.001      # models.preview.ROUGHNESS_MIN
INV_PI = 1.0 / np.pi
TWO_PI = 2.0 * np.pi

# No reference counting (_nrt=False): these functions allocate nothing, and numba's atomic
# increments of every array passed between them cost ~20x the arithmetic of a Lambert value.
# Functions taking arrays are called, not inlined at numba IR level: inlining them (nested
# in the three kernels of .wavefront) gave the same speed for 2.4x the compile time.
_opts = dict(cache=True, nogil=True, error_model="numpy", _nrt=False)


# --- microfacet pieces ------------------------------------------------------------------


@njit(inline="always", **_opts)
def _half(ix, iy, iz, ox, oy, oz):
    hx, hy, hz = ix + ox, iy + oy, iz + oz
    n = np.sqrt(hx * hx + hy * hy + hz * hz)
    if n > 0.0:
        return hx / n, hy / n, hz / n
    return 0.0, 0.0, 0.0


@njit(inline="always", **_opts)
def ggx_ndf(hx, hy, hz, ax, ay):
    """Anisotropic GGX D(h), 1/sr (models.microfacet.ggx_ndf)."""
    a = hx / ax
    b = hy / ay
    denom = a * a + b * b + hz * hz
    return 1.0 / (np.pi * ax * ay * (denom * denom))


@njit(inline="always", **_opts)
def smith_lambda(x, y, z, ax, ay):
    z2 = max(z * z, 1e-300)
    a = ax * x
    b = ay * y
    a2_tan2 = (a * a + b * b) / z2
    return 0.5 * (np.sqrt(1.0 + a2_tan2) - 1.0)


@njit(inline="always", **_opts)
def conductor_fresnel(cos_i, eta, k):
    """Exact conductor Fresnel of one channel (models.microfacet.conductor_fresnel)."""
    c = min(max(cos_i, 0.0), 1.0)
    c2 = c * c
    s2 = 1.0 - c2
    s4 = s2 * s2
    t1 = eta * eta - k * k - s2
    ke = k * eta
    a2_b2 = np.sqrt(max(t1 * t1 + 4.0 * (ke * ke), 0.0))
    a = np.sqrt(max(0.5 * (a2_b2 + t1), 0.0))
    term1 = a2_b2 + c2
    term2 = 2.0 * c * a
    r_s = (term1 - term2) / max(term1 + term2, 1e-300)
    term3 = a2_b2 * c2 + s4
    term4 = term2 * s2
    r_p = r_s * (term3 - term4) / max(term3 + term4, 1e-300)
    return 0.5 * (r_s + r_p)


# --- tabulated sampling of measured tables (table.sampling.TableSampler) ------------------


@njit(inline="always", **_opts)
def _rotate(x, y, angle):
    c, s = np.cos(angle), np.sin(angle)
    return c * x - s * y, s * x + c * y


@njit(**_opts)
def _sampler_node(ts, s, wox, woy, woz):
    """table.sampling.TableSampler._node: the outgoing node and the azimuth to rotate by."""
    h = SAMPLER_HEADER * s
    iso, n_to, n_po = ts[h] != 0.0, int(ts[h + 1]), int(ts[h + 2])
    theta = np.arccos(min(max(woz, -1.0), 1.0))
    phi = np.arctan2(woy, wox)
    phi = phi + TWO_PI if phi < 0.0 else phi              # np.mod(phi, 2 pi), as the numpy sampler
    it = min(max(int(theta / (0.5 * np.pi) * n_to), 0), n_to - 1)
    if iso:
        return it, phi
    ip = int(np.rint(phi / TWO_PI * n_po)) % n_po
    return it * n_po + ip, 0.0


@njit(**_opts)
def table_sample(ts, cell, s, wox, woy, woz, u1, u2):
    """TableSampler.sample for one ``wo``: a local direction (possibly below the horizon)."""
    f64 = ts
    h = SAMPLER_HEADER * s
    iso, n_theta, n_phi = ts[h] != 0.0, int(ts[h + 3]), int(ts[h + 4])
    node, rot = _sampler_node(ts, s, wox, woy, woz)
    row0 = int(ts[h + 7]) + node * (n_theta + 1)
    lo, hi = 0, n_theta + 1                     # count of row_cdf entries <= u1 (a sorted row)
    while lo < hi:
        mid = (lo + hi) >> 1
        if f64[row0 + mid] <= u1:
            lo = mid + 1
        else:
            hi = mid
    i = min(max(lo - 1, 0), n_theta - 1)
    a_, b_ = f64[row0 + i], f64[row0 + i + 1]
    v1 = min(max((u1 - a_) / max(b_ - a_, 1e-300), 0.0), 1.0)
    c0 = int(ts[h + 8]) + (node * n_theta + i) * (n_phi + 1)
    lo, hi = 0, n_phi + 1
    while lo < hi:
        mid = (lo + hi) >> 1
        if np.float64(cell[c0 + mid]) <= u2:
            lo = mid + 1
        else:
            hi = mid
    j = min(max(lo - 1, 0), n_phi - 1)
    a_, b_ = np.float64(cell[c0 + j]), np.float64(cell[c0 + j + 1])
    v2 = min(max((u2 - a_) / max(b_ - a_, 1e-300), 0.0), 1.0)
    a = np.cos(i * (0.5 * np.pi / n_theta))
    b = np.cos((i + 1) * (0.5 * np.pi / n_theta))
    cos_t = a - v1 * (a - b)
    sin_t = np.sqrt(max(1.0 - cos_t * cos_t, 0.0))
    phi = (j + v2) * (TWO_PI / n_phi)
    x, y, z = sin_t * np.cos(phi), sin_t * np.sin(phi), cos_t
    if iso:
        x, y = _rotate(x, y, rot)
    return x, y, z


@njit(**_opts)
def table_pdf(ts, cell, s, ix, iy, iz, wox, woy, woz):
    """TableSampler.pdf for one pair; 0 below the horizon."""
    if iz <= 0.0:
        return 0.0
    f64 = ts
    h = SAMPLER_HEADER * s
    iso, n_theta, n_phi = ts[h] != 0.0, int(ts[h + 3]), int(ts[h + 4])
    node, rot = _sampler_node(ts, s, wox, woy, woz)
    x, y = (ix, iy) if not iso else _rotate(ix, iy, -rot)
    theta = np.arccos(min(max(iz, -1.0), 1.0))
    phi = np.arctan2(y, x)
    phi = phi + TWO_PI if phi < 0.0 else phi              # np.mod(phi, 2 pi), as the numpy sampler
    i = min(max(int(theta / (0.5 * np.pi) * n_theta), 0), n_theta - 1)
    j = min(max(int(phi / TWO_PI * n_phi), 0), n_phi - 1)
    row0 = int(ts[h + 7]) + node * (n_theta + 1)
    p_row = f64[row0 + i + 1] - f64[row0 + i]
    c0 = int(ts[h + 8]) + (node * n_theta + i) * (n_phi + 1)
    p_in_row = np.float64(cell[c0 + j + 1]) - np.float64(cell[c0 + j])
    return p_row * p_in_row / f64[int(ts[h + 9]) + i]


# --- GGX visible normals ----------------------------------------------------------------


@njit(**_opts)
def ggx_sample(wox, woy, woz, ax, ay, u1, u2):
    """GgxLobe.sample: reflect ``wo`` about a GGX visible normal (Heitz 2018)."""
    if not woz > 0.0:
        wox, woy, woz = 0.0, 0.0, 1.0
    vx, vy, vz = ax * wox, ay * woy, woz
    n = np.sqrt(vx * vx + vy * vy + vz * vz)
    vx, vy, vz = vx / n, vy / n, vz / n
    lensq = vx * vx + vy * vy
    if lensq > 0.0:
        inv = 1.0 / np.sqrt(max(lensq, 1e-300))
        t1x, t1y, t1z = -vy * inv, vx * inv, 0.0
    else:
        t1x, t1y, t1z = 1.0, 0.0, 0.0
    t2x = vy * t1z - vz * t1y
    t2y = vz * t1x - vx * t1z
    t2z = vx * t1y - vy * t1x
    r, phi = np.sqrt(u1), TWO_PI * u2
    p1, p2 = r * np.cos(phi), r * np.sin(phi)
    s = 0.5 * (1.0 + vz)
    p2 = (1.0 - s) * np.sqrt(max(1.0 - p1 * p1, 0.0)) + s * p2
    p3 = np.sqrt(max(1.0 - p1 * p1 - p2 * p2, 0.0))
    nx = p1 * t1x + p2 * t2x + p3 * vx
    ny = p1 * t1y + p2 * t2y + p3 * vy
    nz = p1 * t1z + p2 * t2z + p3 * vz
    hx, hy, hz = ax * nx, ay * ny, max(nz, 1e-9)
    n = np.sqrt(hx * hx + hy * hy + hz * hz)
    hx, hy, hz = hx / n, hy / n, hz / n
    d = wox * hx + woy * hy + woz * hz
    return 2.0 * d * hx - wox, 2.0 * d * hy - woy, 2.0 * d * hz - woz


@njit(**_opts)
def ggx_pdf(ix, iy, iz, ox, oy, oz, ax, ay):
    """GgxLobe.pdf: G1(wo) D(h) / (4 cos(theta_o))."""
    hx, hy, hz = ix + ox, iy + oy, iz + oz
    norm = np.sqrt(hx * hx + hy * hy + hz * hz)
    if not (iz > 0.0 and oz > 0.0 and norm > 0.0):
        return 0.0
    hx, hy, hz = hx / norm, hy / norm, hz / norm
    g1 = 1.0 / (1.0 + smith_lambda(ox, oy, oz, ax, ay))
    return g1 * ggx_ndf(hx, hy, hz, ax, ay) / (4.0 * max(oz, 1e-300))


# --- one material ------------------------------------------------------------------------


@njit(**_opts)
def _component(kind, rec, b, ix, iy, iz, ox, oy, oz, t0, t1, t2):
    """Component ``kind``'s ``f`` (both directions above the horizon; parameters
    ``rec[b:b + COMP_PARAMS]``; ``t``: the hit's texture colour), as three scalars."""
    if kind == COMP_LAMBERT:
        return rec[b] / np.pi, rec[b + 1] / np.pi, rec[b + 2] / np.pi
    if kind == COMP_CONDUCTOR or kind == COMP_GGX:
        ax, ay = rec[b], rec[b + 1]
        hx, hy, hz = _half(ix, iy, iz, ox, oy, oz)
        d = ggx_ndf(hx, hy, hz, ax, ay)
        cos_d = ix * hx + iy * hy + iz * hz
        if kind == COMP_CONDUCTOR:
            g = 1.0 / ((1.0 + smith_lambda(ix, iy, iz, ax, ay)) * (1.0 + smith_lambda(ox, oy, oz, ax, ay)))
            scalar = d * g / (4.0 * iz * oz)
            return (conductor_fresnel(cos_d, rec[b + 2], rec[b + 5]) * scalar,
                    conductor_fresnel(cos_d, rec[b + 3], rec[b + 6]) * scalar,
                    conductor_fresnel(cos_d, rec[b + 4], rec[b + 7]) * scalar)
        g2 = 1.0 / (1.0 + smith_lambda(ix, iy, iz, ax, ay) + smith_lambda(ox, oy, oz, ax, ay))
        m = (1.0 - min(max(cos_d, 0.0), 1.0)) ** 5.0
        scalar = d * g2 / (4.0 * iz * oz)
        f0, f1, f2 = rec[b + 2], rec[b + 3], rec[b + 4]
        return ((f0 + (1.0 - f0) * m) * scalar * rec[b + 5], (f1 + (1.0 - f1) * m) * scalar * rec[b + 6],
                (f2 + (1.0 - f2) * m) * scalar * rec[b + 7])
    if kind == COMP_PREVIEW or kind == COMP_PREVIEW_TEXTURED:
        # parameters: diffuse (3), f0 (3), f90 (3), roughness (models.preview._preview_f)
        r = max(rec[b + 9], ROUGHNESS_MIN)
        alpha = r * r
        hx, hy, hz = _half(ix, iy, iz, ox, oy, oz)
        n_h = min(max(hz, 0.0), 1.0)
        e_h = min(max(ox * hx + oy * hy + oz * hz, 0.0), 1.0)
        a2 = alpha * alpha
        t = n_h * n_h * (a2 - 1.0) + 1.0
        d = a2 / (np.pi * (t * t))
        kk = 0.5 * alpha
        g = (oz / (oz * (1.0 - kk) + kk)) * (iz / (iz * (1.0 - kk) + kk))
        s = (1.0 - e_h) ** 5.0
        spec = d * g / (4.0 * iz * oz)
        return (_preview_channel(kind, rec[b], rec[b + 3], rec[b + 6], s, spec, t0),
                _preview_channel(kind, rec[b + 1], rec[b + 4], rec[b + 7], s, spec, t1),
                _preview_channel(kind, rec[b + 2], rec[b + 5], rec[b + 8], s, spec, t2))
    return 0.0, 0.0, 0.0


@njit(inline="always", **_opts)
def _preview_channel(kind, diffuse, f0, f90, s, spec, tex):
    """One channel of UsdPreviewSurface's ``f``: the diffuse colour, or the hit's texture colour ``tex``."""
    F = f0 + (f90 - f0) * s
    if kind == COMP_PREVIEW:
        return diffuse / np.pi * (1.0 - F) + F * spec
    sp = F * spec
    white = (1.0 / np.pi * (1.0 - F) + sp) - sp
    return tex * white + sp


@njit(**_opts)
def bsdf_eval(comps, m, ix, iy, iz, ox, oy, oz, t0, t1, t2):
    """Material ``m``'s ``f(wi, wo)`` as three scalars (Bsdf.eval; 0 where either is below the
    horizon) for materials of analytic components (``eval_compiled``); ``t``: the hit's texture colour."""
    if not (iz > 0.0 and oz > 0.0):
        return 0.0, 0.0, 0.0
    r = g = b = 0.0
    for j in range(MAX_COMPONENTS):
        base = COMP_HEAD + j * COMP_STRIDE
        kind = int(comps[m, base])
        if kind == COMP_NONE:
            break
        dr, dg, db = _component(kind, comps[m], base + 1, ix, iy, iz, ox, oy, oz, t0, t1, t2)
        r, g, b = r + dr, g + dg, b + db
    r, g, b = r * comps[m, 0], g * comps[m, 1], b * comps[m, 2]
    if comps[m, 3] != 0.0:
        return (max(r * comps[m, 4] + g * comps[m, 5] + b * comps[m, 6], 0.0),
                max(r * comps[m, 7] + g * comps[m, 8] + b * comps[m, 9], 0.0),
                max(r * comps[m, 10] + g * comps[m, 11] + b * comps[m, 12], 0.0))
    return r, g, b


@njit(**_opts)
def _lobe_pdf(kind, ax, ay, angle, sampler, ts, cell, ix, iy, iz, ox, oy, oz):
    if kind == LOBE_COSINE:
        return max(iz, 0.0) * INV_PI
    if kind == LOBE_GGX:
        if angle != 0.0:
            ix, iy = _rotate(ix, iy, -angle)
            ox, oy = _rotate(ox, oy, -angle)
        return ggx_pdf(ix, iy, iz, ox, oy, oz, ax, ay)
    return table_pdf(ts, cell, sampler, ix, iy, iz, ox, oy, oz)


@njit(**_opts)
def bsdf_pdf(lobes, ts, cell, m, ix, iy, iz, ox, oy, oz):
    """Bsdf.pdf: the lobe mixture's density per steradian of ``wi`` given ``wo``."""
    rec = lobes[m]
    total = 0.0
    for j in range(int(rec[0])):
        b = 1 + j * LOBE_STRIDE
        total += rec[b + 1] * _lobe_pdf(int(rec[b]), rec[b + 2], rec[b + 3], rec[b + 4], int(rec[b + 5]), ts, cell,
                                        ix, iy, iz, ox, oy, oz)
    return total if (iz > 0.0 and oz > 0.0) else 0.0


@njit(**_opts)
def bsdf_sample(lobes, ts, cell, m, ox, oy, oz, u_lobe, u1, u2):
    """Bsdf.sample: ``(wi_x, wi_y, wi_z, pdf, valid)`` (pdf 0 when not valid)."""
    rec = lobes[m]
    n = int(rec[0])
    edge = 0.0
    choice = 0
    for j in range(n):                          # searchsorted(cumsum(weights), u, "right")
        edge += rec[2 + j * LOBE_STRIDE]
        if edge <= u_lobe:
            choice = j + 1
    b = 1 + min(choice, n - 1) * LOBE_STRIDE
    kind, angle = int(rec[b]), rec[b + 4]
    if kind == LOBE_COSINE:
        r, phi = np.sqrt(u1), TWO_PI * u2
        x, y, z = r * np.cos(phi), r * np.sin(phi), np.sqrt(max(1.0 - u1, 0.0))
    elif kind == LOBE_GGX:
        a, c = ox, oy
        if angle != 0.0:
            a, c = _rotate(ox, oy, -angle)
        x, y, z = ggx_sample(a, c, oz, rec[b + 2], rec[b + 3], u1, u2)
        if angle != 0.0:
            x, y = _rotate(x, y, angle)
    else:
        x, y, z = table_sample(ts, cell, int(rec[b + 5]), ox, oy, oz, u1, u2)
    pdf = bsdf_pdf(lobes, ts, cell, m, x, y, z, ox, oy, oz)
    valid = z > 0.0 and oz > 0.0 and pdf > 0.0 and np.isfinite(x) and np.isfinite(y) and np.isfinite(z)
    return x, y, z, (pdf if valid else 0.0), valid


# --- array forms (tests, chi-squared checks of the compiled samplers) ---------------------


@njit(**_opts)
def sample_many(lobes, ts, cell, m, wo, u_lobe, u1, u2, wi_out, pdf_out, valid_out):
    """:func:`bsdf_sample` of material ``m`` for every row of ``wo``."""
    for k in range(len(wo)):
        x, y, z, pdf, valid = bsdf_sample(lobes, ts, cell, m, wo[k, 0], wo[k, 1], wo[k, 2], u_lobe[k], u1[k], u2[k])
        wi_out[k, 0], wi_out[k, 1], wi_out[k, 2] = x, y, z
        pdf_out[k] = pdf
        valid_out[k] = valid


@njit(**_opts)
def pdf_many(lobes, ts, cell, m, wi, wo, out):
    """:func:`bsdf_pdf` of material ``m`` for every row pair."""
    for k in range(len(wo)):
        out[k] = bsdf_pdf(lobes, ts, cell, m, wi[k, 0], wi[k, 1], wi[k, 2], wo[k, 0], wo[k, 1], wo[k, 2])


@njit(**_opts)
def eval_many(comps, m, wi, wo, tex, out):
    """:func:`bsdf_eval` of material ``m`` (analytic components) for every row pair."""
    for k in range(len(wo)):
        out[k, 0], out[k, 1], out[k, 2] = bsdf_eval(comps, m, wi[k, 0], wi[k, 1], wi[k, 2], wo[k, 0], wo[k, 1],
                                                     wo[k, 2], tex[k, 0], tex[k, 1], tex[k, 2])
