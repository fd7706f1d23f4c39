"""``usd-brdf demo``: the whole mission end to end on the shipped defaults.

A silk lining is measured on the simulated gonioreflectometer (a separate process,
over the serial protocol, with a shipped scan plan and material preset), cleaned,
resampled by the NURBS method, published as a USD material and bound into the
shipped shot. The set's light is reconstructed from bracketed mirror-ball
photographs synthesised from the shipped CC0 probe, as the set photographer would
have shot them, and scaled by the gaffer's light-meter reading. The approval frame
is rendered with the measured table and with the material's UsdPreviewSurface
fallback ("plastic"), both under the reconstructed probe, and compared with the
photograph: the ground-truth fabric under the original probe, through a camera model
(exposure, sensor noise, an 8-bit sRGB-encoded file). ``OUT_DIR/index.html`` links
every artefact.

Modules: :mod:`.runner` (settings, the stage runner), :mod:`.pipeline` (the staging folder, the result),
:mod:`.steps` (the stages), :mod:`.photography` (the camera model), :mod:`.figure`
(the side-by-side), :mod:`.index` (the front page).
"""

from .pipeline import DemoResult, run_demo
from .runner import FULL, QUICK, DemoError, DemoSettings

__all__ = ["FULL", "QUICK", "DemoError", "DemoResult", "DemoSettings", "run_demo"]
