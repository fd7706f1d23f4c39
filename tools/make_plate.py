"""Generate the sample plate the README's example compares against: ``assets/shot/plate.png``.

The ground-truth silk_lining (the simulator's model) bound to the shipped shot's cloth,
rendered at 256 x 256 under the shot's own probe, through the demo's camera model
(exposure, shot and read noise, 8-bit sRGB; :mod:`usd_brdf.demo.photography`), and
the cloth's matte (``assets/shot/cloth_mask.png``, primary rays, eroded by 2 px).
Run from the repository root: ``python tools/make_plate.py`` (about a minute).
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

RES, SPP, SEED = 256, 256, 7
CLOTH, MATERIAL = "/Shot/Geo/Cloth", "/Shot/Materials/truth"


def main() -> None:
    import OpenImageIO as oiio
    from scipy.ndimage import binary_erosion

    from usd_brdf.demo.photography import PLATE_COLORSPACE, exposure_for, photograph, truth_layer_text
    from usd_brdf.imageio import read_rgb, write_image
    from usd_brdf.models import get_model
    from usd_brdf.render.files import render_to_file
    from usd_brdf.render.render import coverage
    from usd_brdf.render.scene import load_scene
    from usd_brdf.render.tracer import RenderSettings, Tracer

    folder = REPO / "assets" / "shot"
    with tempfile.TemporaryDirectory() as tmp:
        scene = Path(tmp) / "truth.usda"
        scene.write_text(truth_layer_text(str(folder / "shot.usda"), MATERIAL, CLOTH))
        exr = Path(tmp) / "truth.exr"
        render_to_file(scene, exr, RenderSettings(RES, RES, SPP, SEED, 8, 2),
                       overrides={MATERIAL: get_model("silk_lining")})
        radiance, spec = read_rgb(exr, "truth render", RuntimeError)
        matte = coverage(Tracer(load_scene(scene)), RenderSettings(RES, RES, 1, seed=5), [MATERIAL])
    mask = binary_erosion(matte > 0.999, iterations=2)
    working = spec.get_string_attribute("usdBrdf:colorSpace")
    exposure = exposure_for(radiance, mask)
    write_image(folder / "plate.png", photograph(radiance, working, exposure, seed=11), oiio.UINT8, None,
                {"oiio:ColorSpace": PLATE_COLORSPACE, "usdBrdf:colorSpace": PLATE_COLORSPACE,
                 "Software": "usd_brdf tools/make_plate.py (the demo's camera model)"})
    write_image(folder / "cloth_mask.png", (mask * 255).astype(np.uint8), oiio.UINT8)
    print(f"wrote {folder / 'plate.png'} and cloth_mask.png: {RES}x{RES}, exposure x{exposure:.4g}, "
          f"cloth {mask.mean():.0%} of the frame")


if __name__ == "__main__":
    main()
