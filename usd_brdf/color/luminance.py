"""Rec.709 luminance: the one home of the luminance weights.

CIE Y (relative, dimensionless for reflectances, in the input's units for radiance)
of linear Rec.709 RGB with the D65 white: ITU-R BT.709-6 item 3.2,
``Y = 0.2126 R + 0.7152 G + 0.0722 B``. Other linear spaces are converted to Rec.709
first (:func:`usd_brdf.color.ocio.luminance`).
"""

from __future__ import annotations

import numpy as np

#: The weights, read-only: ``rgb @ LUMA_REC709`` is Y.
LUMA_REC709 = np.array([0.2126, 0.7152, 0.0722])
LUMA_REC709.setflags(write=False)


def rec709_luminance(rgb) -> np.ndarray:
    """Y of linear Rec.709 RGB ``(..., 3)`` as float64, shape ``rgb.shape[:-1]``."""
    return np.asarray(rgb, dtype=np.float64) @ LUMA_REC709
