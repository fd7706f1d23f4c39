"""The project's exception hierarchy.

Every expected failure raises a subclass of :class:`UsdBrdfError` whose message
names the file, the field, and both the expected and the found value, so the CLI
can print it as one line and exit non-zero.
"""

from __future__ import annotations


class UsdBrdfError(Exception):
    """Base class of every error usd_brdf raises on bad input or a failed stage."""


class TableError(UsdBrdfError):
    """A BRDF table is malformed, or a table file does not match its contract."""


class TableFormatError(TableError):
    """A table file (EXR, MERL .binary, MDL .mbsdf) cannot be read or written."""


class ModelError(UsdBrdfError):
    """An analytic BRDF model was asked for with an unknown name or bad parameters."""


class ResampleError(UsdBrdfError):
    """Raw samples cannot be resampled onto the requested grid."""


class ColorError(UsdBrdfError):
    """A colour conversion cannot be done as asked: an OCIO config, colour space,
    display or view that is not usable, or a spectral conversion outside the supported
    spaces and wavelengths."""


class SceneError(UsdBrdfError):
    """A USD stage cannot be rendered as it is (topology, an unresolved asset, no camera)."""
