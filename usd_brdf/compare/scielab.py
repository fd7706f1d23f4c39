"""S-CIELAB: the spatial pre-filter of CIE L*a*b* colour differences (Zhang & Wandell,
"A spatial extension of CIELAB for digital color image reproduction", SID 1996/1997).

Per-pixel CIELAB differences treat the eye as if it resolved colour error at every
pixel. It does not: at normal viewing distances a person averages pixel-level noise
(a path tracer's, a camera sensor's) away, while a shifted highlight or a wrong hue
over an area stays visible. S-CIELAB filters the image in an opponent colour space
(luminance, red-green, blue-yellow; Poirson & Wandell) with each channel's spatial
sensitivity, a normalised sum of Gaussians whose widths are in degrees of visual
angle, then returns to CIE XYZ for an ordinary L*a*b* difference. The angular scale
is set by the pixels per degree, as FLIP's is (67 ppd: a 0.7 m view of a 4K 24-inch
monitor).

With a mask (the region under approval), the filter is a normalised convolution
(Knutsson & Westin 1993): each Gaussian averages only the pixels inside the mask,
so what lies outside (a background the plate clipped, say) does not bleed into the
region's colour differences.

The parameters are those of the reference implementation (scielab 1.2, weights
normalised to sum to one; "halfwidths" are full widths at half maximum, in degrees;
kernels are limited to one degree of visual angle, odd sample counts).
"""

from __future__ import annotations

import numpy as np

# CIE 1931 XYZ -> opponent channels (O1 luminance, O2 red-green, O3 blue-yellow).
XYZ_TO_OPPONENT = np.array([[0.2787336, 0.7218031, -0.1065520],
                            [-0.4487736, 0.2898056, 0.0771569],
                            [0.0859513, -0.5899859, 0.5011089]])
# Per channel: (full width at half maximum in degrees, weight) of each Gaussian.
CHANNEL_GAUSSIANS = (((0.05, 1.00327), (0.225, 0.114416), (7.0, -0.117686)),
                     ((0.0685, 0.616725), (0.826, 0.383275)),
                     ((0.0920, 0.567885), (0.6451, 0.432115)))
FWHM_PER_SIGMA = 2.0 * np.sqrt(2.0 * np.log(2.0))


def _kernel(fwhm_px: float, width: int) -> np.ndarray:
    """A unit-sum 1D Gaussian of the given full width at half maximum, ``width`` taps."""
    x = np.arange(width) - width // 2
    sigma = max(fwhm_px / FWHM_PER_SIGMA, 1e-6)
    g = np.exp(-0.5 * (x / sigma) ** 2)
    return g / g.sum()


def channel_kernels(ppd: float) -> list[list[tuple[np.ndarray, float]]]:
    """The separable 1D kernels and weights of each opponent channel at ``ppd`` pixels per degree."""
    width = max(int(np.ceil(ppd / 2.0)) * 2 - 1, 1)         # one degree, odd
    return [[(_kernel(fwhm * ppd, width), weight) for fwhm, weight in gaussians]
            for gaussians in CHANNEL_GAUSSIANS]


def _blur(plane: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    from scipy.ndimage import convolve1d

    return convolve1d(convolve1d(plane, kernel, axis=0, mode="reflect"), kernel, axis=1, mode="reflect")


def scielab_filter(xyz: np.ndarray, ppd: float, mask: np.ndarray | None = None) -> np.ndarray:
    """The S-CIELAB spatially filtered version of an (H, W, 3) CIE XYZ image, still in XYZ.

    A flat field is unchanged (every kernel has unit sum); borders reflect. With an
    (H, W) boolean ``mask``, only pixels inside it contribute (normalised
    convolution); values outside the mask are then meaningless.
    """
    xyz = np.asarray(xyz, dtype=np.float64)
    opponent = xyz @ XYZ_TO_OPPONENT.T
    weight_map = None if mask is None else np.asarray(mask, dtype=np.float64)
    filtered = np.zeros_like(opponent)
    for c, kernels in enumerate(channel_kernels(ppd)):
        plane = opponent[..., c]
        for kernel, weight in kernels:
            if weight_map is None:
                filtered[..., c] += weight * _blur(plane, kernel)
            else:
                support = _blur(weight_map, kernel)
                filtered[..., c] += weight * _blur(plane * weight_map, kernel) / np.maximum(support, 1e-12)
    return filtered @ np.linalg.inv(XYZ_TO_OPPONENT).T
