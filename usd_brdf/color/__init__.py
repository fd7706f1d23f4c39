"""Colour conventions: the pinned OCIO config and the colour-space names the project uses."""

from .names import ACESCG, DEFAULT_CONFIG_URI, LINEAR_REC709

__all__ = ["ACESCG", "DEFAULT_CONFIG_URI", "LINEAR_REC709"]
