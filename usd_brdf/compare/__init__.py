"""CG-versus-photo approvals: images into one colour space, perceptual metrics per
region, thresholds and a verdict, reports, and batch approvals on Dask."""

from ..errors import UsdBrdfError


class CompareError(UsdBrdfError):
    """An input to a comparison is missing, unreadable or inconsistent."""
