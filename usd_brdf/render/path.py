"""What the two path tracers (numpy :mod:`.tracer`, compiled :mod:`.wavefront`) share: the
roulette depth, the ray limits and the sample values of a bounce."""

from __future__ import annotations

import numpy as np

from . import rng

RR_DEPTH = 3
OFFSET_SCALE = 2e-5              # ray-origin offset, relative to the scene's extent
FAR = 1e30


def bounce_uniforms(stream, pid, depth: int, candidates: int) -> np.ndarray:
    """``(N, rng.DIMS_PER_BOUNCE)`` sample values of a bounce; only the dimensions the
    estimators use with ``candidates`` are drawn (the rest stay 0). A value does not depend
    on which others are drawn with it."""
    u = np.zeros((len(pid), rng.DIMS_PER_BOUNCE))
    stream.columns(pid, rng.bounce_dim(depth, 0), bounce_columns(candidates), u)
    return u


def bounce_columns(candidates: int) -> np.ndarray:
    """The offsets within a bounce's dimensions (:mod:`.rng`) the estimators draw with ``candidates``."""
    extra = max(candidates - 1, 0)
    return np.array([k0 + j for k0, k in ((0, rng.RIS_LIGHT + 2 * extra), (rng.RIS_BSDF, 2 * extra),
                                          (rng.RIS_LOBE, extra)) for j in range(k)], np.int64)
