"""What a resampled table records about itself (``provenance["resample"]``), shown by
``usd-brdf table info``: the directional albedo at every measured incident
direction, the reciprocity error, how much of the table was measured versus
filled in, and how far the table is from the samples it was made from.

Albedo is ``rho(wi) = integral f(wi, wo) cos(theta_o) dwo`` over the outgoing
hemisphere (dimensionless, <= 1 for an energy-conserving material), read from the
finished table. A cell counts as measured when its coverage confidence is 1.
"""

from __future__ import annotations

import numpy as np

from ..hemisphere import directional_albedo
from ..table import BrdfTable
from .scan import IncidentScan


def diagnostics(table: BrdfTable, scans: list[IncidentScan]) -> dict:
    wi = np.array([s.wi for s in scans])
    # rho(wi): integrate over wo, so swap the roles of the callable's arguments.
    rho = directional_albedo(lambda a, b: table.eval(b, a), wi, n_mu=48, n_phi=96)
    conf = table.confidence
    return {
        "albedo_per_incident": [
            {"theta_i_deg": round(float(np.degrees(s.theta_i)), 3), "phi_i_deg": round(float(np.degrees(s.phi_i)), 3),
             "albedo": [round(float(x), 5) for x in r]}
            for s, r in zip(scans, rho)],
        "albedo_max": float(rho.max()),
        "reciprocity_error": table.reciprocity_error(),
        "cells_measured_fraction": float(np.mean(conf >= 1.0)),
        "cells_filled_fraction": float(np.mean(conf < 1.0)),
        "confidence_mean": float(conf.mean()),
        "residual_vs_samples": _residual(table, scans),
        "noise_relative_median": float(np.median(np.concatenate([(s.sigma / np.maximum(s.values, 1e-12)).ravel()
                                                                 for s in scans]))),
    }


def _residual(table: BrdfTable, scans: list[IncidentScan]) -> dict:
    """Relative difference of the table from the valid samples it was made from: median, p95.

    About the noise level when the grid resolves the lobes; far above it when the
    table's axes are too coarse for the material (the lookup cross-fades a lobe).
    """
    wi = np.concatenate([np.broadcast_to(s.wi, s.wo.shape) for s in scans])
    wo = np.concatenate([s.wo for s in scans])
    f = np.concatenate([s.values for s in scans])
    rel = np.abs(table.eval(wi, wo) - f) / np.maximum(f, 1e-12)
    return {"median": float(np.median(rel)), "p95": float(np.percentile(rel, 95))}
