"""BRDF tables: regular grids, fast multilinear lookup, table files and interchange formats."""

from .brdf_table import Axis, BrdfTable, regular_axes
from .parameterization import PARAMETERIZATIONS, get_parameterization

__all__ = ["Axis", "BrdfTable", "regular_axes", "PARAMETERIZATIONS", "get_parameterization"]
