"""The set photographer's camera, simulated: what reaches a file from scene radiance.

Two kinds of picture are taken on set, with the same physical model of a camera:

* **Mirror-ball brackets** (:func:`shoot_bracket`): the ball is seen through the
  camera's *unknown* response curve (a tone curve with a shoulder, as a camera's
  JPEG engine applies), one 8-bit frame every ``step`` stops. The pipeline recovers
  the response from the frames themselves (Debevec-Malik, :mod:`usd_brdf.lighting.hdr`).
* **The plate** (:func:`photograph`): the reference photograph of the costume under
  the set's light, written as a camera writes a colour-managed file: exposure, sensor
  noise, then 8-bit sRGB encoding (OCIO ``sRGB Encoded Rec.709 (sRGB)``, declared in
  the file's metadata), values above white clipped.

Sensor noise is photon shot noise plus read noise, in units where 1.0 is the
sensor's white: variance = x / full_well + read_noise^2. A full well of 40,000
electrons and a read noise of 3 electrons are those of a current full-frame sensor
at base ISO (about 1.2% noise at 18% grey).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

PLATE_COLORSPACE = "sRGB Encoded Rec.709 (sRGB)"
SENSOR_SPACE = "Linear Rec.709 (sRGB)"


@dataclass(frozen=True)
class Sensor:
    full_well: float = 40000.0          # electrons at white
    read_noise: float = 3.0             # electrons, RMS

    def expose(self, x: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Signal ``x`` (1 = white, linear) plus shot and read noise; not clipped."""
        x = np.maximum(np.asarray(x, dtype=np.float64), 0.0)
        sigma = np.sqrt(x / self.full_well + (self.read_noise / self.full_well) ** 2)
        return x + rng.standard_normal(x.shape) * sigma


def response(x: np.ndarray) -> np.ndarray:
    """The camera's tone curve for the bracket frames: linear [0, 1] -> code [0, 1], f(1) = 1.

    The Rec.709 OETF (a linear toe, so read noise in the blacks stays small) followed
    by a shoulder that compresses the highlights.
    """
    x = np.clip(x, 0.0, 1.0)
    u = np.where(x < 0.018, 4.5 * x, 1.099 * np.power(x, 0.45) - 0.099)
    return 1.1 * u / (0.1 + u)


def quantise_8bit(code: np.ndarray) -> np.ndarray:
    return np.round(np.clip(code, 0.0, 1.0) * 255.0).astype(np.uint8)


def shoot_bracket(ball_radiance: np.ndarray, stops: int = 20, step: int = 2, gain: float = 4.0, seed: int = 0,
                  sensor: Sensor = Sensor()) -> tuple[list[np.ndarray], np.ndarray]:
    """8-bit frames (uint8, H x W x 3) of a mirror-ball image and their exposure times (s).

    ``ball_radiance`` is linear; frame k is exposed for 2^-k s (k = 0, step, ... stops)
    at ``gain`` (radiance 1 for 1 s reaches ``gain`` times white before the curve).
    """
    rng = np.random.default_rng(seed)
    times = np.array([2.0 ** -k for k in range(0, stops + 1, step)])
    frames = [quantise_8bit(response(sensor.expose(ball_radiance * gain * t, rng))) for t in times]
    return frames, times


def photograph(radiance_working: np.ndarray, working_space: str, exposure: float, seed: int = 0,
               sensor: Sensor = Sensor(), ocio: str | None = None) -> np.ndarray:
    """The plate: 8-bit sRGB-encoded codes (uint8, H x W x 3) of a scene-linear image.

    ``exposure`` scales radiance to sensor units (1 = white); noise is added in the
    sensor's linear Rec.709 RGB, then the values are sRGB encoded through OCIO.
    """
    from ..color.ocio import convert

    rng = np.random.default_rng(seed)
    sensor_rgb = convert(np.asarray(radiance_working, np.float32) * np.float32(exposure), working_space,
                         SENSOR_SPACE, ocio)
    signal = np.clip(sensor.expose(sensor_rgb, rng), 0.0, 1.0).astype(np.float32)
    return quantise_8bit(convert(signal, SENSOR_SPACE, PLATE_COLORSPACE, ocio))


def exposure_for(radiance_working: np.ndarray, mask: np.ndarray, percentile: float = 99.0,
                 level: float = 0.9) -> float:
    """The photographer's exposure: the ``percentile`` of the subject's brightest channel at ``level``
    of white (the highlights on the costume are kept below clipping)."""
    peak = float(np.percentile(np.asarray(radiance_working).max(axis=-1)[mask], percentile))
    return level / max(peak, 1e-12)


def truth_layer_text(sublayer: str, material: str, cloth: str) -> str:
    """The photograph's world: a ``.usda`` over ``sublayer`` (the shot) binding ``cloth`` to a
    Material ``material`` that only a ground-truth model renders (``render --model``);
    nothing measured is in it. Authored with Sdf: every ancestor of the cloth is an ``over``."""
    from pxr import Sdf

    layer = Sdf.Layer.CreateAnonymous(".usda")
    layer.subLayerPaths.append(sublayer)
    layer.defaultPrim = "Shot"
    spec = Sdf.CreatePrimInLayer(layer, material)
    spec.specifier, spec.typeName = Sdf.SpecifierDef, "Material"
    spec.nameParent.specifier, spec.nameParent.typeName = Sdf.SpecifierDef, "Scope"
    target = Sdf.CreatePrimInLayer(layer, cloth)
    for over in (target, target.nameParent, target.nameParent.nameParent):
        over.specifier = Sdf.SpecifierOver
    target.SetInfo("apiSchemas", Sdf.TokenListOp.Create(prependedItems=["MaterialBindingAPI"]))
    rel = Sdf.RelationshipSpec(target, "material:binding", custom=False)
    rel.targetPathList.Prepend(Sdf.Path(material))
    return layer.ExportToString()
