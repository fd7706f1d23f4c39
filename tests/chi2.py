"""One chi-squared goodness-of-fit helper for direction samplers (after Mitsuba 3's chi2.py).

Samples are histogrammed on a (theta, phi) grid of the upper hemisphere; the expected
count of each bin is the sample count times the integral of the claimed pdf over the
bin (midpoint quadrature, ``RES`` x ``RES`` points per bin, with the ``sin(theta)``
Jacobian). Bins expected to hold fewer than 5 samples are pooled, so the chi-squared
approximation holds. The significance is Sidak-corrected for the number of tests a
module runs. On failure both histograms are written as a PNG next to the test's
temporary folder, for a person to look at.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy import stats

ALPHA = 0.01          # the family-wise false-failure rate
MIN_EXPECTED = 5.0
RES = 12              # quadrature points per bin and axis


@dataclass
class Chi2Result:
    statistic: float
    dof: int
    p_value: float
    significance: float
    observed: np.ndarray
    expected: np.ndarray

    @property
    def passed(self) -> bool:
        return self.p_value > self.significance


def sidak(alpha: float, n_tests: int) -> float:
    """The per-test significance that keeps the family-wise rate at ``alpha``."""
    return 1.0 - (1.0 - alpha) ** (1.0 / n_tests)


def chi2_directions(sample, pdf, n: int = 400_000, n_theta: int = 24, n_phi: int = 48, seed: int = 7,
                    n_tests: int = 1, out: Path | None = None) -> Chi2Result:
    """``sample(u1, u2) -> (wi (N, 3), valid (N,))`` against ``pdf(wi (M, 3)) -> (M,)`` per sr."""
    rng = np.random.default_rng(seed)
    wi, valid = sample(rng.random(n), rng.random(n))
    wi = wi[valid & (wi[:, 2] > 0.0)]
    theta = np.arccos(np.clip(wi[:, 2], -1.0, 1.0))
    phi = np.mod(np.arctan2(wi[:, 1], wi[:, 0]), 2.0 * np.pi)
    observed, _, _ = np.histogram2d(theta, phi, bins=(n_theta, n_phi), range=((0.0, 0.5 * np.pi), (0.0, 2.0 * np.pi)))
    dt, dp = 0.5 * np.pi / n_theta, 2.0 * np.pi / n_phi
    qt = (np.arange(n_theta * RES) + 0.5) * dt / RES
    qp = (np.arange(n_phi * RES) + 0.5) * dp / RES
    tt, pp = np.meshgrid(qt, qp, indexing="ij")
    dirs = np.stack([np.sin(tt) * np.cos(pp), np.sin(tt) * np.sin(pp), np.cos(tt)], axis=-1).reshape(-1, 3)
    density = pdf(dirs).reshape(tt.shape) * np.sin(tt) * (dt / RES) * (dp / RES)
    expected = density.reshape(n_theta, RES, n_phi, RES).sum(axis=(1, 3)) * n
    result = _test(observed, expected, sidak(ALPHA, n_tests))
    if not result.passed and out is not None:
        _write_figure(out, observed, expected)
    return result


def _test(observed: np.ndarray, expected: np.ndarray, significance: float) -> Chi2Result:
    obs, exp = observed.ravel(), expected.ravel()
    small = exp < MIN_EXPECTED
    stat = float(np.sum((obs[~small] - exp[~small]) ** 2 / exp[~small]))
    bins = int(np.count_nonzero(~small))
    pooled_obs, pooled_exp = obs[small].sum(), exp[small].sum()
    if pooled_exp > 0:
        stat += (pooled_obs - pooled_exp) ** 2 / pooled_exp
        bins += 1
    elif pooled_obs > 0:                     # samples where the pdf says there can be none
        stat = np.inf
    dof = max(bins - 1, 1)
    return Chi2Result(stat, dof, float(stats.chi2.sf(stat, dof)), significance, observed, expected)


def _write_figure(out: Path, observed: np.ndarray, expected: np.ndarray) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 2, figsize=(10, 3))
    for ax, data, title in ((axes[0], observed, "observed"), (axes[1], expected, "expected")):
        im = ax.imshow(data, aspect="auto", origin="upper", extent=(0, 360, 90, 0))
        ax.set_title(title)
        ax.set_xlabel("phi (deg)")
        ax.set_ylabel("theta (deg)")
        fig.colorbar(im, ax=ax)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=90)
    plt.close(fig)
