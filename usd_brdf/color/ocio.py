"""OCIO: the config in use, conversions between named colour spaces, display transforms.

The config is the pinned built-in :data:`~usd_brdf.color.names.DEFAULT_CONFIG_URI`
unless ``$OCIO`` or an explicit URI/path says otherwise. Images are float arrays
``(..., 3)``; conversions go through OCIO's CPU processor. :func:`matrix` returns the
3x3 matrix of a conversion between two linear spaces (row vectors: ``rgb @ M.T``),
checked to be linear, for the hot paths where a per-pixel processor call is too slow.
"""

from __future__ import annotations

import os
from functools import lru_cache

import numpy as np

from ..errors import ColorError
from .luminance import LUMA_REC709
from .names import DEFAULT_CONFIG_URI


def config_uri(uri: str | None = None) -> str:
    """The config to use: ``uri`` if given, else ``$OCIO``, else the pinned default."""
    return uri or os.environ.get("OCIO") or DEFAULT_CONFIG_URI


@lru_cache(maxsize=8)
def get_config(uri: str | None = None):
    import PyOpenColorIO as OCIO

    uri = config_uri(uri)
    try:
        config = OCIO.Config.CreateFromFile(uri)
        config.validate()
    except (OCIO.Exception, OCIO.ExceptionMissingFile) as exc:
        raise ColorError(f"{uri}: not a usable OCIO config: {exc}") from None
    return config


def working_space(uri: str | None = None) -> str:
    """The config's ``scene_linear`` role: the render working space."""
    config = get_config(uri)
    space = config.getColorSpace("scene_linear")
    if space is None:
        raise ColorError(f"{config_uri(uri)}: has no scene_linear role")
    return space.getName()


def _check_space(config, name: str, uri: str | None) -> str:
    space = config.getColorSpace(name)
    if space is None:
        known = ", ".join(sorted(config.getColorSpaceNames())[:12])
        raise ColorError(f"{config_uri(uri)}: unknown colour space {name!r} (known include: {known}, ...)")
    return space.getName()


@lru_cache(maxsize=64)
def _processor(src: str, dst: str, uri: str | None):
    config = get_config(uri)
    src, dst = _check_space(config, src, uri), _check_space(config, dst, uri)
    return config.getProcessor(src, dst).getDefaultCPUProcessor()


def convert(image: np.ndarray, src: str, dst: str, uri: str | None = None) -> np.ndarray:
    """``image`` (..., 3) converted from colour space ``src`` to ``dst``, float32."""
    data = np.ascontiguousarray(image, dtype=np.float32).copy()
    if src == dst:
        return data
    flat = data.reshape(-1, 3)
    _processor(src, dst, uri).applyRGB(flat)
    return flat.reshape(data.shape)


@lru_cache(maxsize=64)
def matrix(src: str, dst: str, uri: str | None = None) -> np.ndarray:
    """The 3x3 matrix ``M`` with ``convert(rgb) == rgb @ M.T`` for linear ``src``, ``dst``."""
    basis = np.vstack([np.eye(3), [[0.3, 0.5, 0.2], [2.0, 0.1, 0.7]]]).astype(np.float32)
    out = convert(basis, src, dst, uri).astype(np.float64)
    m = out[:3].T
    expected = basis[3:].astype(np.float64) @ m.T
    if not np.allclose(out[3:], expected, rtol=1e-4, atol=1e-6):
        raise ColorError(f"{src!r} -> {dst!r} is not a linear (matrix) conversion in {config_uri(uri)}")
    return m


def check_display_view(display: str | None, view: str | None, uri: str | None = None) -> tuple[str, str]:
    """The (display, view) to use (the config's defaults for None); an unknown one raises :class:`ColorError`."""
    config = get_config(uri)
    display = display or config.getDefaultDisplay()
    view = view or config.getDefaultView(display)
    if display not in config.getDisplays():
        raise ColorError(f"{config_uri(uri)}: unknown display {display!r} (known: {', '.join(config.getDisplays())})")
    if view not in config.getViews(display):
        raise ColorError(f"{config_uri(uri)}: display {display!r} has no view {view!r} "
                         f"(known: {', '.join(config.getViews(display))})")
    return display, view


def display_view(image: np.ndarray, src: str, display: str | None = None, view: str | None = None,
                 uri: str | None = None) -> np.ndarray:
    """``image`` through the config's display/view transform (default display and view), float32
    display-referred values clipped to [0, 1]."""
    import PyOpenColorIO as OCIO

    config = get_config(uri)
    display, view = check_display_view(display, view, uri)
    transform = OCIO.DisplayViewTransform(src=_check_space(config, src, uri), display=display, view=view)
    cpu = config.getProcessor(transform).getDefaultCPUProcessor()
    data = np.ascontiguousarray(image, dtype=np.float32).copy()
    flat = data.reshape(-1, 3)
    cpu.applyRGB(flat)
    return np.clip(flat.reshape(data.shape), 0.0, 1.0)


XYZ_DISPLAY = "CIE XYZ-D65 - Display-referred"


def luminance(image: np.ndarray, space: str, uri: str | None = None) -> np.ndarray:
    """CIE Y (relative) of a linear image in colour space ``space``, ``image.shape[:-1]``."""
    from .names import LINEAR_REC709

    rgb = np.asarray(image, dtype=np.float64)
    if space != LINEAR_REC709:
        rgb = rgb @ matrix(space, LINEAR_REC709, uri).T
    return rgb @ LUMA_REC709


def display_to_xyz(image: np.ndarray, display: str, uri: str | None = None) -> np.ndarray:
    """Display-encoded values (as :func:`display_view` gives for ``display``) to CIE XYZ
    relative to the display's white (Y = 1), through the config's display reference."""
    config = get_config(uri)
    if config.getColorSpace(display) is None or config.getColorSpace(XYZ_DISPLAY) is None:
        raise ColorError(f"{config_uri(uri)}: cannot take display {display!r} to {XYZ_DISPLAY!r}")
    return convert(image, display, XYZ_DISPLAY, uri)


def convert_table(table, dst: str, uri: str | None = None):
    """A BRDF table with its RGB values converted into colour space ``dst`` (negative
    results, outside the destination gamut, are clipped to 0 as tables must be)."""
    if table.channels != ("R", "G", "B"):
        raise ColorError(f"table: only RGB tables convert between colour spaces, found {list(table.channels)}")
    if table.color_space == dst:
        return table
    m = matrix(table.color_space, dst, uri)
    values = np.maximum(np.asarray(table.values, dtype=np.float64) @ m.T, 0.0).astype(np.float32)
    return table.replace(values=values, color_space=dst)
