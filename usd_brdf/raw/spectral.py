"""Spectral raw samples to RGB in a named colour space (see :mod:`usd_brdf.color.spectral`)."""

from __future__ import annotations

import numpy as np

from ..color.spectral import spectral_weights
from .samples import RawError, RawSamples


def samples_to_rgb(samples: RawSamples, color_space: str) -> RawSamples:
    """RGB samples in ``color_space``; sigma is propagated (independent errors per band).

    The wavelengths are kept in the provenance (``spectral_source``).
    """
    lam = [c[:-2] for c in samples.channels]
    if samples.color_space != "spectral":
        raise RawError(f"samples are already RGB in {samples.color_space!r}, not spectral")
    w = spectral_weights(np.array(lam, dtype=np.float64), color_space)
    values = samples.values @ w
    sigma = None if samples.sigma is None else np.sqrt((samples.sigma ** 2) @ (w ** 2))
    prov = dict(samples.provenance, spectral_source={
        "wavelengths_nm": [float(x) for x in lam], "observer": "CIE 1931 2 degree",
        "illuminant": f"the white of {color_space}"})
    return RawSamples(samples.theta_i, samples.phi_i, samples.theta_o, samples.phi_o, values, ("R", "G", "B"),
                      color_space, sigma, samples.ids, samples.flags, prov)
