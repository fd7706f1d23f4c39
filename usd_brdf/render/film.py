"""Writing renders: a linear EXR in the working space with its metadata and AOV layers,
and a display-referred PNG through an OCIO display/view.

The EXR's beauty is ``R, G, B`` (float32, zip); AOVs are extra layers in the same file
(``albedo.R/G/B``, ``N.X/Y/Z`` world-space shading normals, ``depth.Z`` distance from
the camera along the ray in scene units), which Nuke and OIIO show as layers. Metadata
(strings or JSON; OIIO drops doubles): ``oiio:ColorSpace`` and ``usdBrdf:colorSpace``
(the working space), ``usdBrdf:ocioConfig``, ``usdBrdf:spp``, ``usdBrdf:seed``,
``usdBrdf:renderTime`` (s), ``usdBrdf:sceneDigest`` (sha256) and ``usdBrdf:render``
(JSON of every setting). Both files are written atomically.
"""

from __future__ import annotations

import os

import numpy as np

from ..imageio import write_image
from ..errors import UsdBrdfError

AOV_CHANNELS = {"albedo": ("R", "G", "B"), "normal": ("X", "Y", "Z"), "depth": ("Z",)}
AOV_LAYER = {"albedo": "albedo", "normal": "N", "depth": "depth"}


class FilmError(UsdBrdfError):
    """A render cannot be written."""


def write_exr(path: str | os.PathLike, beauty: np.ndarray, metadata: dict, aovs: dict | None = None) -> None:
    import OpenImageIO as oiio

    layers = [np.asarray(beauty, dtype=np.float32)]
    names = ["R", "G", "B"]
    for name, image in (aovs or {}).items():
        image = np.asarray(image, dtype=np.float32)
        layers.append(image if image.ndim == 3 else image[:, :, None])
        names += [f"{AOV_LAYER[name]}.{c}" for c in AOV_CHANNELS[name]]
    write_image(path, np.concatenate(layers, axis=2), oiio.FLOAT, tuple(names),
                {"compression": "zip", **metadata}, FilmError)


def write_display_png(path: str | os.PathLike, image: np.ndarray, space: str, display: str | None = None,
                      view: str | None = None, ocio: str | None = None) -> tuple[str, str]:
    """``image`` (linear, in ``space``) through the display/view transform, as an 8-bit PNG.
    Returns the (display, view) used."""
    import OpenImageIO as oiio

    from ..color.ocio import check_display_view, display_view

    display, view = check_display_view(display, view, ocio)
    shown = display_view(image, space, display, view, ocio)
    write_image(path, np.round(shown * 255.0).astype(np.uint8), oiio.UINT8, None,
                {"usdBrdf:display": display, "usdBrdf:view": view}, FilmError)
    return display, view
