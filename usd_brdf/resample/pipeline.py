"""Raw samples to a BrdfTable: per measured incident direction, resample the
outgoing hemisphere (NURBS or the scattered baseline), then interpolate across
incident directions onto the table's grid and record the diagnostics.

The table's outgoing axes are the grid every measured incident direction is read
on (theta_o x phi_o, or theta_o x (phi_i +/- delta_phi) for isotropic tables), so
a table node at a measured incident direction holds exactly what the method read
there. Work is spread over ``workers`` threads (the ray casting, Newton refinement
and lookups release the GIL); results do not depend on the number of workers.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from typing import Callable

import numpy as np

from ..errors import ResampleError
from ..frames import spherical_to_direction
from ..raw import RawSamples
from ..table import Axis, BrdfTable
from . import nurbs, scattered
from .diagnostics import diagnostics
from .incident import IncidentInterpolator, MeasuredIncident, choose_correspondence
from .scan import IncidentScan, prepare_scan

METHODS: dict[str, Callable] = {"nurbs": nurbs.resample_incident, "scattered": scattered.resample_incident}
ANISOTROPIC, ISOTROPIC = "incidentOutgoing", "incidentOutgoingIsotropic"


def resample(samples: RawSamples, parameterization: str, axes: tuple[Axis, ...], method: str = "nurbs",
             radius: str = "log", workers: int | None = None, progress: bool | None = False,
             where: str = "raw samples") -> BrdfTable:
    """The table of ``samples`` on ``axes`` (see the module docstring); ``progress`` shows tqdm bars."""
    if method not in METHODS:
        raise ResampleError(f"method: expected one of {sorted(METHODS)}, found {method!r}")
    if parameterization not in (ANISOTROPIC, ISOTROPIC):
        raise ResampleError(f"grid: expected {ANISOTROPIC} or {ISOTROPIC}, found {parameterization}")
    scans = prepare_scan(samples, where)
    workers = max(1, int(workers or os.cpu_count() or 1))
    measured, fit = measure_incidents(scans, parameterization, axes, method, radius, workers, progress)
    correspondence, loo = choose_correspondence(measured)
    interp = IncidentInterpolator(measured, correspondence)
    values, conf = fill_table(interp, parameterization, axes, workers, progress)
    table = BrdfTable(parameterization, axes, values, samples.channels, samples.color_space, confidence=conf,
                      provenance={"raw": dict(samples.provenance)})
    info = {"method": method, "radius": radius,
            "incident_interpolation": {"weights": "bilinear in theta_i, phi_i", "correspondence": correspondence,
                                       "self_leave_one_out_score": loo},
            **_inputs(samples, scans), **fit, **diagnostics(table, scans)}
    return table.replace(provenance={**table.provenance, "resample": info})


def _inputs(samples: RawSamples, scans: list[IncidentScan]) -> dict:
    return {"samples": len(samples), "samples_used": int(sum(len(s.wo) for s in scans)),
            "samples_excluded": int(sum(s.n_excluded for s in scans)), "incident_directions": len(scans),
            "runs": int(sum(len(s.runs) for s in scans))}


def outgoing_grid(parameterization: str, axes: tuple[Axis, ...], phi_i: float) -> tuple[np.ndarray, np.ndarray]:
    """The outgoing (theta_o, phi_o) nodes one measured incident direction is read on."""
    if parameterization == ANISOTROPIC:
        return axes[2].values, axes[3].values
    dphi = axes[2].values
    phi = np.unique(np.round(np.mod(phi_i + np.concatenate([dphi, -dphi]), 2 * np.pi), 12))
    return axes[1].values, phi


def measure_incidents(scans: list[IncidentScan], parameterization, axes, method, radius, workers, progress):
    """Every measured incident direction read on its outgoing grid, with fit diagnostics."""
    run = METHODS[method]

    def one(scan: IncidentScan) -> tuple[MeasuredIncident, dict]:
        theta_o, phi_o = outgoing_grid(parameterization, axes, scan.phi_i)
        t, p = np.meshgrid(theta_o, phi_o, indexing="ij")
        wo = spherical_to_direction(t.ravel(), p.ravel())
        f, diag = run(scan, wo, radius)
        if not np.all(np.isfinite(f)):
            raise ResampleError(f"incident theta_i={np.degrees(scan.theta_i):.1f} deg: {method} produced non-finite values")
        shape = (len(theta_o), len(phi_o))
        m = MeasuredIncident(scan.theta_i, scan.phi_i, theta_o, phi_o,
                             np.maximum(f, 0.0).reshape(*shape, -1), scan.confidence(wo).reshape(shape))
        return m, diag

    results = _map(one, scans, workers, progress, f"{method} per incident")
    measured = [m for m, _ in results]
    diags = [d for _, d in results]
    fit = {}
    if diags and "fit_chi2" in diags[0]:
        chi2 = [x for d in diags for x in d["fit_chi2"]]
        fit["curve_fit_chi2_mean"] = float(np.mean(chi2)) if chi2 else None
        fit["newton_converged"] = float(np.mean([x for d in diags for x in d["converged"]]))
    return measured, fit


def fill_table(interp: IncidentInterpolator, parameterization: str, axes, workers, progress):
    """Values ``(*shape, C)`` and confidence ``(*shape)`` on the table's grid."""
    if parameterization == ANISOTROPIC:
        t, p = np.meshgrid(axes[2].values, axes[3].values, indexing="ij")
        wo = spherical_to_direction(t.ravel(), p.ravel())
        targets = [(ti, pi) for ti in axes[0].values for pi in axes[1].values]

        def one(target):
            return interp.eval(target[0], target[1], wo)
        out_shape = (len(axes[2]), len(axes[3]))
    else:
        t, d = np.meshgrid(axes[1].values, axes[2].values, indexing="ij")
        t, d = t.ravel(), d.ravel()
        azimuths = _azimuths(interp)
        targets = list(axes[0].values)

        def one(theta):
            f_sum, c_sum = 0.0, 0.0
            for phi in azimuths:
                for sign in (1.0, -1.0):
                    f, c = interp.eval(theta, phi, spherical_to_direction(t, phi + sign * d))
                    f_sum, c_sum = f_sum + f, c_sum + c
            n = 2 * len(azimuths)
            return f_sum / n, c_sum / n
        out_shape = (len(axes[1]), len(axes[2]))

    results = _map(one, targets, workers, progress, "incident interpolation")
    lead = tuple(len(a) for a in axes[: len(axes) - 2])
    values = np.stack([f for f, _ in results]).reshape(*lead, *out_shape, -1)
    conf = np.stack([c for _, c in results]).reshape(*lead, *out_shape)
    return np.maximum(values, 0.0).astype(np.float32), np.clip(conf, 0.0, 1.0).astype(np.float32)


def _azimuths(interp: IncidentInterpolator) -> list[float]:
    """The distinct measured azimuths (to 1 deg), where an isotropic table averages the material."""
    az = sorted({round(float(np.degrees(m.phi_i)) % 360.0) % 360 for m in interp.measured if m.theta_i > 1e-3})
    return [float(np.radians(a)) for a in az] or [0.0]


def _map(fn, items, workers: int, progress, desc: str) -> list:
    from tqdm import tqdm

    items = list(items)
    with ThreadPoolExecutor(max_workers=workers) as pool:
        it = pool.map(fn, items)
        return list(tqdm(it, total=len(items), desc=desc, unit="dir", disable=not progress if progress is not None
                         else None, leave=False))
