"""A scene's materials, table samplers and dome packed into arrays for the compiled wavefront.

:func:`pack` turns the tracer's materials (each :class:`.bsdf.Bsdf`, with its
:class:`.bsdf.KernelSpec` when it has analytic components) into the tuples
:mod:`.compiled_bsdf` reads, the table samplers into flat arrays with per-sampler offsets,
and the dome's sampling tables into :class:`Packed` ``dome``. Every material's sampling
lobes are compiled; a material's value is computed in the kernel when its components are
analytic (Lambert, conductor, GGX, UsdPreviewSurface), otherwise by its own ``eval``
(measured tables: their compiled lookup; OpenPBR and other models: numpy) on all its
directions of a bounce at once. A lobe the kernel lacks or a second dome makes
:func:`pack` return the reason: such a scene renders on the numpy reference path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..table.sampling import TableSampler
from . import compiled_bsdf as cb
from .bsdf import CosineLobe, GgxLobe
from .environment import inversion_table
from .lights import DomeLight


@dataclass(frozen=True)
class Packed:
    mat: tuple          # compiled_bsdf's material records (comps, lobes)
    tab: tuple          # the table samplers (ts, cell)
    dome: tuple         # (inversion table, p_cell, flat, w, h, rows, to_world) of the scene's DomeLight, or dummies
    dome_index: int     # the dome's index among the tracer's lights, -1 without one
    compiled: np.ndarray  # (M,) bool: materials whose value the kernel computes (else their numpy eval)
    textured: np.ndarray  # (M,) bool: compiled materials whose diffuse colour comes from a texture per hit


class _Samplers:
    """Table samplers collected while packing (by identity) and flattened with per-sampler offsets."""

    def __init__(self):
        self.samplers = []

    def sampler(self, sampler) -> int:
        for i, s in enumerate(self.samplers):
            if s is sampler:
                return i
        self.samplers.append(sampler)
        return len(self.samplers) - 1

    def arrays(self) -> tuple:
        """``(ts, cell)`` of :mod:`.compiled_bsdf`: ``ts`` float64, first a header of
        ``SAMPLER_HEADER`` numbers per sampler (isotropic, outgoing nodes in theta and phi,
        incident cells in theta and phi, the offsets of theta_o, phi_o, row_cdf in ``ts``, of
        cell_cdf in ``cell``, of omega in ``ts``), then their arrays; ``cell`` the float32 cell CDFs."""
        head = cb.SAMPLER_HEADER * max(len(self.samplers), 1)
        rows, f64, cells = [], [np.zeros(1)], [np.zeros(1, np.float32)]
        n_f, n_c = head + 1, 1
        for s in self.samplers:
            off_to, off_po = n_f, n_f + len(s.theta_o)
            off_row = off_po + len(s.phi_o)
            off_omega = off_row + s.row_cdf.size
            parts = [s.theta_o, s.phi_o, s.row_cdf.ravel(), s.omega]
            f64.extend(np.asarray(p, np.float64) for p in parts)
            n_f += sum(p.size for p in parts)
            rows.append([int(s.isotropic), len(s.theta_o), len(s.phi_o), s.n_theta, s.n_phi,
                         off_to, off_po, off_row, n_c, off_omega])
            cells.append(np.ascontiguousarray(s.cell_cdf, np.float32).ravel())
            n_c += s.cell_cdf.size
        header = np.array(rows or [[0] * cb.SAMPLER_HEADER], np.float64).ravel()
        return np.concatenate([header] + f64), np.concatenate(cells)


def _lobe(lobe, tables: _Samplers):
    """``(LOBE_* kind, [alpha_x, alpha_y, rotation, sampler])`` of a sampling lobe, or None."""
    angle = 0.0
    if type(lobe).__name__ == "RotatedLobe":
        angle, lobe = float(lobe.angle), lobe.lobe
    if isinstance(lobe, CosineLobe) and angle == 0.0:
        return cb.LOBE_COSINE, [0.0, 0.0, 0.0, 0.0]
    if isinstance(lobe, GgxLobe):
        return cb.LOBE_GGX, [lobe.alpha_x, lobe.alpha_y, angle, 0.0]
    if isinstance(lobe, TableSampler) and angle == 0.0:
        return cb.LOBE_TABLE, [0.0, 0.0, 0.0, float(tables.sampler(lobe))]
    return None


def pack_materials(materials) -> tuple[tuple, tuple, np.ndarray, np.ndarray] | str:
    """The material and sampler tuples of :mod:`.compiled_bsdf`, the materials whose value the
    kernel computes (the others' comes from their numpy ``eval``) and the textured ones; or
    why a material's sampling cannot be compiled."""
    m = max(len(materials), 1)
    comp_kind = np.zeros((m, cb.MAX_COMPONENTS), np.int64)
    comp_par = np.zeros((m, cb.MAX_COMPONENTS, cb.COMP_PARAMS))
    factor = np.ones((m, 3))
    matrix = np.zeros((m, 3, 3))
    has_matrix = np.zeros(m, np.int64)
    lobe_kind = np.zeros((m, cb.MAX_LOBES), np.int64)
    lobe_w = np.zeros((m, cb.MAX_LOBES))
    lobe_par = np.zeros((m, cb.MAX_LOBES, cb.LOBE_PARAMS))
    n_lobes = np.ones(m, np.int64)
    lobe_kind[:, 0] = cb.LOBE_COSINE
    lobe_w[:, 0] = 1.0
    textured = np.zeros(m, bool)
    compiled = np.zeros(m, bool)
    tables = _Samplers()
    for i, material in enumerate(materials):
        if len(material.bsdf.lobes) > cb.MAX_LOBES:
            return f"{material.name}: more than {cb.MAX_LOBES} sampling lobes"
        spec = material.bsdf.kernel
        kinds = [kind for kind, _ in spec.components] if spec is not None else []
        compiled[i] = bool(kinds) and cb.COMP_TABLE not in kinds
        if compiled[i]:
            for j, (kind, par) in enumerate(spec.components):
                comp_kind[i, j] = kind
                comp_par[i, j, :len(par)] = par
                textured[i] |= kind == cb.COMP_PREVIEW_TEXTURED
            if textured[i] != (material.texture is not None):
                compiled[i] = textured[i] = False          # a texture the kernel does not read: numpy eval
                comp_kind[i] = cb.COMP_NONE
            factor[i] = spec.factor
            if spec.matrix is not None:
                matrix[i], has_matrix[i] = spec.matrix, 1
        for j, (weight, lobe) in enumerate(material.bsdf.lobes):
            found = _lobe(lobe, tables)
            if found is None:
                return f"{material.name}: a sampling lobe ({type(lobe).__name__}) the kernel lacks"
            lobe_kind[i, j], lobe_par[i, j] = found
            lobe_w[i, j] = weight
        n_lobes[i] = len(material.bsdf.lobes)
    return _records(comp_kind, comp_par, factor, matrix, has_matrix, lobe_kind, lobe_w, lobe_par, n_lobes), \
        tables.arrays(), compiled, textured


def _records(comp_kind, comp_par, factor, matrix, has_matrix, lobe_kind, lobe_w, lobe_par, n_lobes) -> tuple:
    """``(comps, lobes)``: one float64 row per material (:mod:`.compiled_bsdf`'s layout)."""
    m = len(n_lobes)
    comps = np.zeros((m, cb.COMP_COLS))
    comps[:, 0:3], comps[:, 3], comps[:, 4:13] = factor, has_matrix, matrix.reshape(m, 9)
    for j in range(cb.MAX_COMPONENTS):
        b = cb.COMP_HEAD + j * cb.COMP_STRIDE
        comps[:, b], comps[:, b + 1:b + cb.COMP_STRIDE] = comp_kind[:, j], comp_par[:, j]
    lobes = np.zeros((m, cb.LOBE_COLS))
    lobes[:, 0] = n_lobes
    for j in range(cb.MAX_LOBES):
        b = 1 + j * cb.LOBE_STRIDE
        lobes[:, b], lobes[:, b + 1], lobes[:, b + 2:b + cb.LOBE_STRIDE] = lobe_kind[:, j], lobe_w[:, j], lobe_par[:, j]
    return comps, lobes


def pack(tracer) -> Packed | str:
    """The tracer's scene for the compiled wavefront, or the reason it cannot be compiled."""
    packed = pack_materials(tracer.scene.materials)
    if isinstance(packed, str):
        return packed
    mat, tab, compiled, textured = packed
    domes = [k for k, light in enumerate(tracer.lights) if isinstance(light, DomeLight)]
    if len(domes) > 1:
        return "more than one DomeLight"
    if domes:
        env = tracer.lights[domes[0]].environment
        h, w = env.shape
        dome = (env._table, env._p_cell, env._flat, w, h, env._rows, env.to_world)
    else:
        dome = (inversion_table(np.ones((1, 1)))[0], np.ones(1), np.zeros((1, 3), np.float32), 1, 1, 1, np.eye(3))
    return Packed(mat, tab, dome, domes[0] if domes else -1, compiled, textured)
