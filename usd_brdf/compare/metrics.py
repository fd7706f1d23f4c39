"""Image metrics of a CG frame against its photograph, per pixel, then per region.

* **FLIP** (NVIDIA's ꟻLIP, the ``flip-evaluator`` package; Andersson et al. 2020) on
  the display-referred images (through the chosen OCIO view), LDR mode, 67 pixels per
  degree, in one pass. (Strips in worker processes were tried: the evaluator holds
  the GIL, and spawning workers cost more than the second core saved, 4.0 s against
  2.8 s for 2048 x 1080.)
* **CIEDE2000** (colour-science) between the display-referred images taken to CIE
  XYZ (D65, Y = 1 at display white) and CIE L*a*b*: the colour difference a person
  sees on that display. By default both images are first S-CIELAB filtered
  (:mod:`.scielab`, at the same 67 pixels per degree as FLIP), so that pixel-level
  noise a viewer cannot resolve does not count as colour error; ``spatial=False``
  gives the plain per-pixel difference.
* **Relative luminance error**: (mean Y_cg - mean Y_photo) / mean Y_photo over the
  region, on the scene-linear images (after any exposure match).
"""

from __future__ import annotations

import numpy as np

D65 = np.array([0.3127, 0.3290])
PPD = 67.0                       # pixels per degree of visual angle (FLIP's default viewing condition)


def _flip_strip(reference: np.ndarray, test: np.ndarray) -> np.ndarray:
    import flip_evaluator

    error, _, _ = flip_evaluator.evaluate(reference, test, "LDR", inputsRGB=True, applyMagma=False,
                                          computeMeanError=False)
    return np.asarray(error, dtype=np.float32).reshape(reference.shape[:2])


def flip_map(reference: np.ndarray, test: np.ndarray) -> np.ndarray:
    """FLIP error (H, W) in [0, 1] of display-encoded ``test`` against ``reference`` (sRGB, [0, 1])."""
    return _flip_strip(np.ascontiguousarray(reference, dtype=np.float32), np.ascontiguousarray(test, dtype=np.float32))


def delta_e_2000_map(reference_xyz: np.ndarray, test_xyz: np.ndarray, spatial: bool = True,
                     ppd: float = PPD, mask: np.ndarray | None = None) -> np.ndarray:
    """CIEDE2000 (H, W) between two CIE XYZ images (D65, Y = 1 at white); S-CIELAB filtered
    at ``ppd`` first when ``spatial``, within ``mask`` when given (outside it the map is
    not meaningful)."""
    import colour

    if spatial:
        from .scielab import scielab_filter

        reference_xyz, test_xyz = scielab_filter(reference_xyz, ppd, mask), scielab_filter(test_xyz, ppd, mask)
    lab_ref = colour.XYZ_to_Lab(np.asarray(reference_xyz, np.float64), illuminant=D65)
    lab_test = colour.XYZ_to_Lab(np.asarray(test_xyz, np.float64), illuminant=D65)
    return delta_e_2000_lab(lab_ref, lab_test)


def delta_e_2000_lab(lab_reference: np.ndarray, lab_test: np.ndarray) -> np.ndarray:
    """CIEDE2000 between CIE L*a*b* values (colour-science; Sharma, Wu & Dalal 2005)."""
    import colour

    return np.asarray(colour.difference.delta_E_CIE2000(lab_reference, lab_test), dtype=np.float32)


def stats(values: np.ndarray, mask: np.ndarray) -> dict[str, float]:
    """Mean and percentiles of a per-pixel map over a region."""
    v = values[mask].astype(np.float64)
    p50, p95, p99 = np.percentile(v, [50, 95, 99])
    return {"mean": float(v.mean()), "p50": float(p50), "p95": float(p95), "p99": float(p99), "max": float(v.max())}


def relative_luminance_error(y_test: np.ndarray, y_reference: np.ndarray, mask: np.ndarray) -> float:
    ref = float(y_reference[mask].mean())
    return float((y_test[mask].mean() - ref) / ref) if ref > 0 else float("inf")
