"""A measured table as a tracer BSDF: the table's value, its tabulated sampler and cosine."""

from __future__ import annotations

import numpy as np

from ..table.sampling import TableSampler
from . import compiled_bsdf as cb
from .bsdf import Bsdf, CosineLobe, KernelSpec

TABLE_LOBE_WEIGHT = 0.8      # the rest is cosine sampling, for what the tabulation resolves coarsely


def table_bsdf(table, factor=1.0, sampler: TableSampler | None = None) -> Bsdf:
    """``factor * table.eval`` (scale x tint per channel), sampled by MIS of its tabulated
    ``f cos`` distribution and cosine (balance heuristic, one-sample mixture)."""
    if len(table.channels) != 3:
        raise ValueError(f"render: tables need R, G, B channels, found {list(table.channels)}")
    sampler = sampler or TableSampler.build(table)
    factor = np.broadcast_to(np.asarray(factor, dtype=np.float64), (3,)).copy()

    def f(wi, wo):
        return table.eval(wi, wo).astype(np.float64) * factor

    # A TableSampler is a Lobe as it is: sample(wo, u1, u2) and pdf(wi, wo).
    return Bsdf(f, ((TABLE_LOBE_WEIGHT, sampler),
                  (1.0 - TABLE_LOBE_WEIGHT, CosineLobe())),
                f"table:{table.provenance.get('model', '') or table.parameterization}",
                kernel=KernelSpec(((cb.COMP_TABLE, table),), factor))
