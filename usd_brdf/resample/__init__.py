"""Resampling irregular raw samples onto a regular table grid.

``resample(samples, parameterization, axes, method="nurbs")``: the NURBS method
(:mod:`.nurbs`) or the scattered-data baseline (:mod:`.scattered`) per measured
incident direction, then interpolation across incident directions
(:mod:`.incident`). Grids come from :func:`parse_grid`.
"""

from .grid import GridError, parse_grid
from .pipeline import METHODS, resample

__all__ = ["GridError", "METHODS", "parse_grid", "resample"]
