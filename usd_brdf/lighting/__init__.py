"""Lighting reconstruction: HDR light probes from mirror-ball photographs (merging
brackets, unwrapping the ball into a lat-long probe) and plate calibration."""

from ..errors import UsdBrdfError


class LightingError(UsdBrdfError):
    """A bracket, mirror-ball image or plate cannot be reconstructed as asked."""
