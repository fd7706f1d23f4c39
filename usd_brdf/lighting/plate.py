"""Plate calibration: a photograph brought to scene-linear colour in the working space.

* **Grey card** (``--grey X,Y,W,H``): per-channel gains that make the card's mean an
  18% neutral grey. This sets exposure and white balance at once.
* **ColorChecker** (``--chart X,Y,W,H``, the chart's 4 x 6 patch area, dark skin at top
  left): the 24 patches are sampled at the centre half of each cell. A 3x3 matrix is
  solved by least squares, mapping the plate's linear RGB to colour-science's reference
  values for the chart ("ColorChecker24 - After November 2014", xyY under D50, by
  default), then refined to minimise the patches' mean CIEDE2000. The
  reference values are taken to the working space with a Bradford adaptation to the
  space's white. Patches that are clipped (any channel >= 0.98 of the plate's maximum
  in an encoded file) are left out of the solve.

The plate is first decoded to linear (OCIO: 8/16-bit files as sRGB-encoded unless
told otherwise) and converted into the working space; the calibration then applies
there. The output is a linear EXR in the working space.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import LightingError

GREY_CARD = 0.18
CHART = "ColorChecker24 - After November 2014"
ROWS, COLS = 4, 6


@dataclass(frozen=True)
class Calibration:
    matrix: np.ndarray          # 3x3, applied as rgb @ matrix.T, working space
    method: str                 # "grey" or "chart"
    residual_de2000: float      # mean CIEDE2000 of the patches/card after calibration (chart: over patches used)
    patches_used: int


def _rect(text_or_rect, shape, what) -> tuple[int, int, int, int]:
    x, y, w, h = text_or_rect
    if w < 2 or h < 2 or x < 0 or y < 0 or x + w > shape[1] or y + h > shape[0]:
        raise LightingError(f"{what} {x},{y},{w},{h} does not fit the {shape[1]}x{shape[0]} plate")
    return int(x), int(y), int(w), int(h)


def chart_reference(working: str, ocio: str | None = None, chart_name: str = CHART) -> np.ndarray:
    """The 24 reference patch colours (24, 3), linear, in ``working`` (Bradford from the
    chart's illuminant to D65, then the working space's own conversion)."""
    import colour

    from ..color.names import LINEAR_REC709
    from ..color.ocio import matrix

    if chart_name not in colour.CCS_COLOURCHECKERS:
        raise LightingError(f"unknown chart {chart_name!r}; known: {', '.join(sorted(colour.CCS_COLOURCHECKERS))}")
    chart = colour.CCS_COLOURCHECKERS[chart_name]
    xyy = np.array(list(chart.data.values()))
    xyz_d50 = colour.xyY_to_XYZ(xyy)
    xyz_d65 = colour.adaptation.chromatic_adaptation_VonKries(
        xyz_d50, colour.xyY_to_XYZ(np.r_[chart.illuminant, 1.0]),
        colour.xyY_to_XYZ(np.r_[colour.CCS_ILLUMINANTS["CIE 1931 2 Degree Standard Observer"]["D65"], 1.0]),
        transform="Bradford")
    rec709 = colour.XYZ_to_RGB(xyz_d65, colour.RGB_COLOURSPACES["sRGB"], apply_cctf_encoding=False)
    return rec709 @ matrix(LINEAR_REC709, working, ocio).T


def sample_chart(plate: np.ndarray, rect: tuple[int, int, int, int]) -> np.ndarray:
    """Mean RGB of each of the 24 patches (centre half of each cell), row-major from top left."""
    x, y, w, h = rect
    out = []
    for r in range(ROWS):
        for c in range(COLS):
            x0, x1 = x + (c + 0.25) * w / COLS, x + (c + 0.75) * w / COLS
            y0, y1 = y + (r + 0.25) * h / ROWS, y + (r + 0.75) * h / ROWS
            cell = plate[int(round(y0)):max(int(round(y1)), int(round(y0)) + 1),
                         int(round(x0)):max(int(round(x1)), int(round(x0)) + 1)]
            out.append(cell.reshape(-1, 3).mean(axis=0))
    return np.array(out)


def _working_to_xyz(working: str, ocio: str | None) -> np.ndarray:
    """3x3: linear ``working`` RGB to CIE XYZ (D65 white, Y = 1 for white), via Linear Rec.709."""
    import colour

    from ..color.names import LINEAR_REC709
    from ..color.ocio import matrix

    return colour.RGB_COLOURSPACES["sRGB"].matrix_RGB_to_XYZ @ matrix(working, LINEAR_REC709, ocio)


def _lab(rgb: np.ndarray, to_xyz: np.ndarray) -> np.ndarray:
    """CIE L*a*b* (D65, 2 degree observer) of linear working-space RGB (N, 3)."""
    import colour

    return colour.XYZ_to_Lab(rgb @ to_xyz.T)


def _de2000(lab_a: np.ndarray, lab_b: np.ndarray) -> np.ndarray:
    import colour

    return np.asarray(colour.difference.delta_E_CIE2000(lab_a, lab_b))


def calibrate_grey(plate: np.ndarray, rect) -> Calibration:
    x, y, w, h = _rect(rect, plate.shape, "--grey")
    mean = plate[y:y + h, x:x + w].reshape(-1, 3).mean(axis=0)
    if np.any(mean <= 0):
        raise LightingError(f"--grey {x},{y},{w},{h}: the card's mean {mean.tolist()} has a channel <= 0")
    return Calibration(np.diag(GREY_CARD / mean), "grey", 0.0, 1)


def calibrate_chart(plate: np.ndarray, rect, working: str, ocio: str | None = None,
                    clip_level: float | None = None, chart_name: str = CHART) -> Calibration:
    """The 3x3 matrix: linear least squares, then refined to minimise the patches' CIEDE2000."""
    from scipy.optimize import least_squares

    rect = _rect(rect, plate.shape, "--chart")
    measured = sample_chart(plate, rect)
    reference = chart_reference(working, ocio, chart_name)
    use = np.ones(len(measured), bool)
    if clip_level is not None:
        use &= np.all(measured < 0.98 * clip_level, axis=1)
    use &= np.all(measured > 0, axis=1)
    if use.sum() < 6:
        raise LightingError(f"--chart {','.join(map(str, rect))}: only {use.sum()} usable patches (need 6; "
                            "is the rectangle on the chart, and the chart not clipped?)")
    solution, *_ = np.linalg.lstsq(measured[use], reference[use], rcond=None)
    start = solution.T.ravel()
    to_xyz = _working_to_xyz(working, ocio)          # hoisted: least_squares calls residuals ~3000 times
    reference_lab = _lab(reference[use], to_xyz)

    def residuals(p):
        return _de2000(_lab(np.maximum(measured[use] @ p.reshape(3, 3).T, 1e-9), to_xyz), reference_lab)

    refined = least_squares(residuals, start, x_scale="jac")
    m = refined.x.reshape(3, 3) if refined.cost <= 0.5 * np.sum(residuals(start) ** 2) else solution.T
    residual = float(residuals(m.ravel()).mean())
    return Calibration(m, "chart", residual, int(use.sum()))


def apply(plate: np.ndarray, calibration: Calibration) -> np.ndarray:
    return (plate.astype(np.float64) @ calibration.matrix.T).astype(np.float32)
