"""PNG figures of light-probe reconstruction (matplotlib, Agg).

* :func:`response_figure`: the recovered inverse camera response f^-1 per channel
  against the 8-bit code, on a log axis, with the ground truth when it is known.
* :func:`exposures_figure`: a merged HDR shown at several exposures (stops), each
  through the OCIO display view, so clipping and noise in the merge can be seen.
* :func:`probe_figure`: an unwrapped lat-long probe through the display view, with the
  directions no ball saw (the blind spot and the rim, filled) outlined.
"""

from __future__ import annotations

import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from ..atomic import atomic_path  # noqa: E402


def _save(fig, path: str | os.PathLike) -> None:
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110, format="png")
    plt.close(fig)


def response_figure(response: np.ndarray, path: str | os.PathLike, truth: np.ndarray | None = None,
                    title: str = "recovered camera response") -> None:
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    codes = np.arange(256)
    for c, colour in enumerate(("tab:red", "tab:green", "tab:blue")):
        ax.semilogy(codes[1:], response[1:, c], color=colour, lw=1.6, label=f"f^-1, {'RGB'[c]}")
    if truth is not None:
        ax.semilogy(codes[1:], truth[1:], "k--", lw=1.0, label="ground truth")
    ax.set_xlabel("8-bit code")
    ax.set_ylabel("relative exposure (linear)")
    ax.set_title(title)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower right")
    fig.tight_layout()
    _save(fig, path)


def exposures_figure(hdr: np.ndarray, path: str | os.PathLike, space: str, stops=(-6, -3, 0, 3, 6),
                     ocio: str | None = None) -> None:
    from ..color.ocio import display_view, luminance

    key = float(np.exp(np.mean(np.log(np.maximum(luminance(hdr, space, ocio), 1e-6)))))   # log-average
    base = 0.18 / max(key, 1e-12)
    fig, axes = plt.subplots(1, len(stops), figsize=(3.0 * len(stops), 3.0 * hdr.shape[0] / hdr.shape[1] + 0.5))
    for ax, s in zip(np.atleast_1d(axes), stops):
        ax.imshow(display_view(hdr * (base * 2.0 ** s), space, uri=ocio))
        ax.set_title(f"{s:+d} stops")
        ax.axis("off")
    fig.tight_layout()
    _save(fig, path)


def probe_figure(probe: np.ndarray, valid: np.ndarray, path: str | os.PathLike, space: str,
                 ocio: str | None = None, title: str = "unwrapped probe") -> None:
    from ..color.ocio import display_view, luminance

    key = float(np.exp(np.mean(np.log(np.maximum(luminance(probe, space, ocio), 1e-6)))))
    shown = display_view(probe * (0.18 / max(key, 1e-12)), space, uri=ocio)
    h, w = valid.shape
    fig, ax = plt.subplots(figsize=(9.0, 9.0 * h / w + 0.6))
    ax.imshow(shown, extent=(180, -180, -90, 90))
    lon = np.linspace(180, -180, w)
    lat = np.linspace(90, -90, h)
    ax.contour(lon, lat, valid.astype(float), levels=[0.5], colors="red", linewidths=1.2)
    ax.set_xlabel("longitude (deg; 0 = +Z, +90 = +X)")
    ax.set_ylabel("latitude (deg; +90 = +Y)")
    ax.set_title(f"{title}: red outlines the directions filled (blind spot, rim)")
    fig.tight_layout()
    _save(fig, path)
