"""Spectral ground truth from an RGB model: Smits (1999) upsampling, per direction pair.

Real reflectometers measure spectra; the analytic models of this package are RGB.
:class:`SpectralModel` turns an RGB model's ``f(wi, wo)`` (1/sr, linear Rec.709, no
cosine) into a spectral ``f(lambda)`` at given wavelengths (nm), by Smits' seven basis
spectra (white, cyan, magenta, yellow, red, green, blue; colour-science's
``SDS_SMITS1999``, linearly interpolated, constant beyond 380-720 nm). Smits'
construction is homogeneous of degree 1 and non-negative for non-negative RGB, so it
applies to BRDF values of any magnitude, and a grey ``f`` gives a flat spectrum.

Folding the spectrum back (:func:`usd_brdf.color.spectral.spectral_to_rgb`) gives the
model's RGB only approximately: Smits' basis is fitted to sRGB primaries under an
equal-energy white, the fold uses the colour space's own white. The difference is a
few percent on saturated colours and below 1% on greys; a spectral simulator scan's
truth is therefore the spectrum, not the RGB model.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .base import BrdfModel

#: The colour-space field of spectral samples and tables (as in raw files and tables).
SPECTRAL = "spectral"

#: Smits' basis in the order of :func:`smits_coefficients`.
BASIS = ("white", "cyan", "magenta", "yellow", "red", "green", "blue")
#: The default bands of a simulated spectral instrument: 400 to 700 nm every 20 nm.
DEFAULT_WAVELENGTHS_NM = tuple(float(x) for x in range(400, 701, 20))


def band_name(wavelength_nm: float) -> str:
    """A channel name for a band, ``550nm`` (as raw files and tables name them)."""
    return f"{wavelength_nm:g}nm"


def smits_basis(wavelengths_nm) -> np.ndarray:
    """``(7, L)``: Smits' basis spectra at ``wavelengths_nm`` (linear, constant outside 380-720 nm)."""
    from ..color.spectral import colour  # colour-science, imported once with its warnings silenced

    sds = colour.recovery.SDS_SMITS1999
    lam = np.asarray(wavelengths_nm, dtype=np.float64)
    return np.stack([np.interp(lam, sds[k].wavelengths, sds[k].values) for k in BASIS])


def smits_coefficients(rgb: np.ndarray) -> np.ndarray:
    """``(N, 7)`` weights of Smits' basis for ``(N, 3)`` RGB (vectorised Smits 1999).

    The smallest channel takes white; the next the secondary made of the two larger
    channels; the rest the primary of the largest.
    """
    rgb = np.asarray(rgb, dtype=np.float64)
    r, g, b = rgb[:, 0], rgb[:, 1], rgb[:, 2]
    c = np.zeros((len(rgb), 7))
    W, C, M, Y, R, G, B = range(7)
    rmin, gmin = (r <= g) & (r <= b), (g <= r) & (g <= b) & ~((r <= g) & (r <= b))
    bmin = ~(rmin | gmin)
    _pair(c, rmin, r, g, b, W, C, G, B)
    _pair(c, gmin, g, r, b, W, M, R, B)
    _pair(c, bmin, b, r, g, W, Y, R, G)
    return c


def _pair(c, mask, low, x, y, white, secondary, primary_x, primary_y):
    """Smits' rule where ``low`` is the smallest channel and ``x``, ``y`` the others."""
    low, x, y = low[mask], x[mask], y[mask]
    c[mask, white] = low
    x_le_y = x <= y
    rows = np.flatnonzero(mask)
    c[rows, secondary] = np.where(x_le_y, x, y) - low
    c[rows[x_le_y], primary_y] = (y - x)[x_le_y]
    c[rows[~x_le_y], primary_x] = (x - y)[~x_le_y]


@dataclass(frozen=True)
class SpectralModel(BrdfModel):
    """An RGB model's ``f`` upsampled to spectra at ``wavelengths_nm`` (see the module docstring)."""

    rgb: BrdfModel
    wavelengths_nm: tuple[float, ...] = DEFAULT_WAVELENGTHS_NM

    def __post_init__(self):
        lam = np.asarray(self.wavelengths_nm, dtype=np.float64)
        if lam.ndim != 1 or len(lam) < 2 or np.any(np.diff(lam) <= 0) or lam[0] < 360 or lam[-1] > 830:
            raise ValueError(f"wavelengths: need >= 2 increasing values within 360-830 nm, got {list(lam)}")
        object.__setattr__(self, "_basis", smits_basis(lam))

    @property
    def name(self) -> str:
        return f"{self.rgb.name}, spectral"

    @property
    def channels(self) -> tuple[str, ...]:
        return tuple(band_name(w) for w in self.wavelengths_nm)

    @property
    def color_space(self) -> str:
        return SPECTRAL

    def _eval_upper(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        return smits_coefficients(self.rgb._eval_upper(wi, wo)) @ self._basis
