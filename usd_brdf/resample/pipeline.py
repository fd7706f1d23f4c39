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
from .advice import grid_advice
from .diagnostics import diagnostics
from .incident import IncidentInterpolator, MeasuredIncident, choose_correspondence
from .scan import IncidentScan, prepare_scan
from .symmetry import half_hemisphere, mirror_isotropic

METHODS: dict[str, Callable] = {"nurbs": nurbs.resample_incident, "scattered": scattered.resample_incident}
ANISOTROPIC, ISOTROPIC = "incidentOutgoing", "incidentOutgoingIsotropic"


def resample(samples: RawSamples, parameterization: str, axes: tuple[Axis, ...], method: str = "nurbs",
             radius: str = "log", workers: int | None = None, progress: bool | None = False,
             where: str = "raw samples", isotropic: str = "auto") -> BrdfTable:
    """The table of ``samples`` on ``axes`` (see the module docstring); ``progress`` shows tqdm bars.

    ``isotropic``: "yes" treats the material as isotropic (the scan is completed by its
    mirror image about each plane of incidence, :mod:`.symmetry`), "no" never does, and
    "auto" does when the grid is isotropic or the scan covers one half of the outgoing
    hemisphere only; ``provenance["resample"]["isotropy"]`` records which and why.
    """
    if method not in METHODS:
        raise ResampleError(f"method: expected one of {sorted(METHODS)}, found {method!r}")
    if parameterization not in (ANISOTROPIC, ISOTROPIC):
        raise ResampleError(f"grid: expected {ANISOTROPIC} or {ISOTROPIC}, found {parameterization}")
    samples, isotropy = complete_isotropic(samples, parameterization, isotropic)
    scans = prepare_scan(samples, where)
    advice = grid_advice(scans, parameterization, axes, len(samples.channels))
    workers = max(1, int(workers or os.cpu_count() or 1))
    measured, fit = measure_incidents(scans, parameterization, axes, method, radius, workers, progress)
    correspondence, loo = choose_correspondence(measured)
    interp = IncidentInterpolator(measured, correspondence)
    values, conf = fill_table(interp, parameterization, axes, workers, progress)
    table = BrdfTable(parameterization, axes, values, samples.channels, samples.color_space, confidence=conf,
                      provenance={"raw": dict(samples.provenance)})
    info = {"method": method, "radius": radius, "isotropy": isotropy, "grid_advice": advice,
            "incident_interpolation": {"weights": "bilinear in theta_i, phi_i", "correspondence": correspondence,
                                       "self_leave_one_out_score": loo},
            **_inputs(samples, scans), **fit, **diagnostics(table, scans)}
    return table.replace(provenance={**table.provenance, "resample": info})


ISOTROPY = ("auto", "yes", "no")


def complete_isotropic(samples: RawSamples, parameterization: str, isotropic: str) -> tuple[RawSamples, dict]:
    """``samples``, completed by their mirror images when the material is taken as
    isotropic (see :func:`resample`), and the record of that decision."""
    if isotropic not in ISOTROPY:
        raise ResampleError(f"isotropic: expected one of {ISOTROPY}, found {isotropic!r}")
    half = half_hemisphere(samples)
    if isotropic == "yes":
        reason = "declared (--isotropic yes)"
    elif isotropic == "no":
        reason = None
    elif parameterization == ISOTROPIC:
        reason = "the grid is isotropic"
    elif half:
        reason = "detected: every incident direction was measured over one half of the outgoing hemisphere"
    else:
        reason = None
    if reason is None:
        return samples, {"isotropic": False, "half_hemisphere": half, "mirrored_samples": 0}
    completed, added = mirror_isotropic(samples)
    return completed, {"isotropic": True, "reason": reason, "half_hemisphere": half, "mirrored_samples": added}


def _inputs(samples: RawSamples, scans: list[IncidentScan]) -> dict:
    mirrored = int(samples.provenance.get("mirrored_samples", 0))
    return {"samples": len(samples) - mirrored, "samples_used": int(sum(len(s.wo) for s in scans)),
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
    """Every measured incident direction read on its outgoing grid, with fit diagnostics
    (and the regions that fell back to the baseline, :func:`read_incident`)."""

    def one(scan: IncidentScan) -> tuple[MeasuredIncident, dict]:
        theta_o, phi_o = outgoing_grid(parameterization, axes, scan.phi_i)
        t, p = np.meshgrid(theta_o, phi_o, indexing="ij")
        wo = spherical_to_direction(t.ravel(), p.ravel())
        f, diag = read_incident(scan, wo, method, radius)
        shape = (len(theta_o), len(phi_o))
        m = MeasuredIncident(scan.theta_i, scan.phi_i, theta_o, phi_o, f.reshape(*shape, -1),
                             scan.confidence(wo).reshape(shape))
        return m, diag

    results = _map(one, scans, workers, progress, f"{method} per incident")
    measured = [m for m, _ in results]
    diags = [d for _, d in results]
    fit = {"fallback": [d["fallback"] for d in diags if "fallback" in d]}
    chi2 = [x for d in diags for x in d.get("fit_chi2", [])]
    if method == "nurbs":
        fit["curve_fit_chi2_mean"] = float(np.mean(chi2)) if chi2 else None
        fit["newton_converged"] = float(np.mean([x for d in diags for x in d.get("converged", [])] or [1.0]))
    return measured, fit


#: No table value exceeds this many times the highest valid sample of its incident direction.
BOUND_FACTOR = 10.0


def read_incident(scan: IncidentScan, wo: np.ndarray, method: str, radius: str) -> tuple[np.ndarray, dict]:
    """f at ``wo`` for one measured incident direction by ``method``: finite, >= 0, and at
    most :data:`BOUND_FACTOR` times the direction's highest valid sample.

    Where the NURBS method cannot loft the direction (too few runs, FITPACK refuses the
    data) or yields non-finite values, the scattered baseline is used instead, for the
    whole direction or for the non-finite outgoing directions only, and the diagnostics
    get ``fallback``: the incident direction (degrees), the reason and the fraction of
    outgoing directions it covers. Values the baseline cannot give either take the
    nearest valid sample's.
    """
    where = f"theta_i={np.degrees(scan.theta_i):.1f} phi_i={np.degrees(scan.phi_i):.1f} deg"
    try:
        f, diag = METHODS[method](scan, wo, radius)
        f, reason = np.array(f, dtype=np.float64), None
    except (ResampleError, ValueError, np.linalg.LinAlgError) as e:     # FITPACK and LAPACK refusals too
        if method == "scattered":
            raise ResampleError(f"incident {where}: the scattered baseline failed: {e}") from None
        f, diag, reason = np.full((len(wo), scan.values.shape[1]), np.nan), {}, str(e).split(": ", 1)[-1]
    bad = ~np.all(np.isfinite(f), axis=1)
    if method != "scattered" and bad.any():
        base, _ = scattered.resample_incident(scan, wo[bad], radius)
        f[bad] = base
        diag["fallback"] = {"incident_deg": [round(float(np.degrees(scan.theta_i)), 2),
                                             round(float(np.degrees(scan.phi_i)), 2)],
                            "reason": reason or f"{method} gave non-finite values",
                            "fraction": round(float(bad.mean()), 4), "where": where}
    still = ~np.isfinite(f)
    if still.any():
        f[still] = nearest_sample_values(scan, wo)[still]
    top = BOUND_FACTOR * np.max(scan.values, axis=0)
    return np.clip(f, 0.0, top[None, :]), diag


def nearest_sample_values(scan: IncidentScan, wo: np.ndarray) -> np.ndarray:
    """The value of the nearest valid sample to each direction ``wo`` (N, 3): ``(N, C)``."""
    from scipy.spatial import cKDTree

    _, k = cKDTree(scan.wo).query(np.asarray(wo, dtype=np.float64), k=1)
    return scan.values[k]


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
