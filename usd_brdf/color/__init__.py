"""Colour conventions: the pinned OCIO config, the colour-space names the project uses and
the Rec.709 luminance weights."""

from .luminance import LUMA_REC709, rec709_luminance
from .names import ACESCG, DEFAULT_CONFIG_URI, LINEAR_REC709

__all__ = ["ACESCG", "DEFAULT_CONFIG_URI", "LINEAR_REC709", "LUMA_REC709", "rec709_luminance"]
