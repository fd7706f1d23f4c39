"""Spectral BRDF values to RGB in a named colour space (colour-science, CIE 1931 2 deg).

A spectral BRDF ``f(lambda)`` (1/sr, linear) is integrated against the CIE 1931
2-degree colour-matching functions under the colour space's own white (the
illuminant whose chromaticity is the space's white point: D65 for Rec.709 and
Rec.2020, the ACES white for ACEScg), normalised so that a spectrally flat
``f(lambda) = c`` gives RGB ``(c, c, c)``. The result is ``f`` in 1/sr per RGB
channel of that space, still without the cosine. Integration is the trapezoid rule
on the samples' own wavelengths (nm); the CMFs and illuminant are interpolated onto
them.
"""

from __future__ import annotations

import warnings

import numpy as np

from ..errors import ColorError
from .names import ACESCG, LINEAR_REC709

with warnings.catch_warnings():  # colour-science warns about optional matplotlib on import
    warnings.simplefilter("ignore")
    import colour

#: OCIO colour-space names (pinned config) -> colour-science RGB colourspaces.
RGB_SPACES = {
    LINEAR_REC709: "ITU-R BT.709",
    ACESCG: "ACEScg",
    "Linear Rec.2020": "ITU-R BT.2020",
    "Linear P3-D65": "P3-D65",
}
CMFS = "CIE 1931 2 Degree Standard Observer"


def _illuminant(space, wavelengths: np.ndarray) -> np.ndarray:
    """Relative spectral power of the space's white at ``wavelengths``."""
    xy = np.asarray(space.whitepoint)
    if np.allclose(xy, colour.CCS_ILLUMINANTS[CMFS]["D65"], atol=1e-4):
        sd = colour.SDS_ILLUMINANTS["D65"]
    else:
        # e.g. the ACES white (~6000 K): the daylight spectrum of that correlated colour temperature
        cct = colour.temperature.xy_to_CCT(xy, method="Hernandez 1999")
        sd = colour.sd_CIE_illuminant_D_series(colour.temperature.CCT_to_xy_CIE_D(cct))
    return np.interp(wavelengths, sd.wavelengths, sd.values)


def spectral_weights(wavelengths: np.ndarray, color_space: str) -> np.ndarray:
    """``(L, 3)`` weights: ``rgb = f(lambda) @ weights`` for spectral values at ``wavelengths`` (nm)."""
    if color_space not in RGB_SPACES:
        raise ColorError(f"no spectral conversion to {color_space!r}; supported: {', '.join(RGB_SPACES)}")
    lam = np.asarray(wavelengths, dtype=np.float64)
    if lam.ndim != 1 or len(lam) < 2 or np.any(np.diff(lam) <= 0):
        raise ColorError(f"wavelengths must be >= 2 increasing values in nm, got {lam}")
    cmfs = colour.MSDS_CMFS[CMFS]
    if lam[0] < cmfs.wavelengths[0] or lam[-1] > cmfs.wavelengths[-1]:
        raise ColorError(f"wavelengths {lam[0]:g}-{lam[-1]:g} nm outside the CMFs' "
                         f"{cmfs.wavelengths[0]:g}-{cmfs.wavelengths[-1]:g} nm")
    space = colour.RGB_COLOURSPACES[RGB_SPACES[color_space]]
    xyz_bar = np.stack([np.interp(lam, cmfs.wavelengths, cmfs.values[:, k]) for k in range(3)], axis=-1)
    trapezoid = np.gradient(lam)  # trapezoid weights on a possibly uneven grid (interior: mean spacing)
    trapezoid[0], trapezoid[-1] = (lam[1] - lam[0]) / 2, (lam[-1] - lam[-2]) / 2
    w = (_illuminant(space, lam) * trapezoid)[:, None] * xyz_bar      # (L, 3): XYZ per unit f
    to_rgb = np.asarray(space.matrix_XYZ_to_RGB)
    rgb_w = w @ to_rgb.T                                              # (L, 3)
    white = rgb_w.sum(axis=0)                                         # flat f = 1 -> this RGB
    return rgb_w / white                                              # flat f = c -> (c, c, c)


def spectral_to_rgb(values: np.ndarray, wavelengths: np.ndarray, color_space: str) -> np.ndarray:
    """Spectral values ``(N, L)`` at ``wavelengths`` (nm) -> ``(N, 3)`` RGB in ``color_space``."""
    values = np.asarray(values, dtype=np.float64)
    return values @ spectral_weights(wavelengths, color_space)
