"""The plate stage as a file function: a photograph brought to scene-linear working-space colour.

Exposure and white balance from a grey card, or a 3x3 matrix from a ColorChecker
(:mod:`usd_brdf.lighting.plate`); the header is ``usdBrdf:plateCalibration``
(:mod:`usd_brdf.lighting.headers`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from ..color.ocio import working_space
from ..imageio import MAX_PIXELS, write_image
from ..lighting.headers import PLATE, linear_rgb
from ..lighting.plate import CHART, apply, calibrate_chart, calibrate_grey
from ..lighting import LightingError
from .images import load_image

#: A chart area whose best matrix leaves more than this mean CIEDE2000 holds no chart (a real
#: chart under A, D65 or FL2 calibrates to 0.7-1.9; a wrong rectangle to 15 and more).
CHART_MAX_DE2000 = 6.0


@dataclass(frozen=True)
class CalibratedPlate:
    out: Path
    working_space: str
    method: str                 # "grey" or "chart"
    patches_used: int
    residual_de2000: float

    def summary(self) -> str:
        detail = (f"{self.patches_used} patches, mean CIEDE2000 {self.residual_de2000:.2f}"
                  if self.method == "chart" else "grey card at 18%")
        return f"wrote {self.out}: {self.working_space}, {detail}"


def calibrate_plate_file(plate: str | os.PathLike, out: str | os.PathLike,
                         grey: tuple[float, float, float, float] | None = None,
                         chart: tuple[float, float, float, float] | None = None, chart_name: str = CHART,
                         plate_colorspace: str | None = None, ocio: str | None = None,
                         max_pixels: int = MAX_PIXELS) -> CalibratedPlate:
    """Calibrate ``plate`` by the grey card or the chart in rectangle ``x, y, w, h`` (pixels)."""
    import OpenImageIO as oiio

    if (grey is None) == (chart is None):
        raise ValueError("give exactly one of grey and chart")
    working = working_space(ocio)
    image = load_image(plate, "plate", plate_colorspace, ocio, max_pixels=max_pixels)
    pixels = image.pixels
    if grey is not None:
        calibration = calibrate_grey(pixels, grey)
    else:
        encoded = image.bit_depth in ("uint8", "uint16")
        calibration = calibrate_chart(pixels, chart, working, ocio,
                                      clip_level=float(pixels.max()) if encoded else None, chart_name=chart_name)
    if calibration.method == "chart" and calibration.residual_de2000 > CHART_MAX_DE2000:
        raise LightingError(f"{plate}: --chart {','.join(f'{v:g}' for v in chart)}: no ColorChecker there: the best "
                            f"matrix leaves a mean CIEDE2000 of {calibration.residual_de2000:.1f} over "
                            f"{calibration.patches_used} patches (a chart calibrates below {CHART_MAX_DE2000:g}); "
                            "nothing written")
    record = {"method": calibration.method, "matrix": calibration.matrix.tolist(),
              "residual_de2000": calibration.residual_de2000, "source": str(plate), "source_sha256": image.sha256,
              "source_colorspace": image.source_space}
    write_image(out, apply(pixels, calibration), oiio.FLOAT, ("R", "G", "B"), linear_rgb(working, PLATE, record))
    return CalibratedPlate(Path(out), working, calibration.method, calibration.patches_used,
                           calibration.residual_de2000)
