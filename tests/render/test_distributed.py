"""Dask scale-out: the image for a seed is identical with 1 and 2 workers, and with threads."""

from __future__ import annotations

import numpy as np

from usd_brdf.render.render import render_scene
from usd_brdf.render.scene import load_scene
from usd_brdf.render.tracer import RenderSettings, Tracer
from tests.conftest import real_file
from tests.render import scenes


def test_one_and_two_workers_give_the_same_image(tmp_path):
    from usd_brdf.render.distributed import render_distributed

    path = scenes.sphere_in_dome(tmp_path / "scene.usda", probe=real_file("hdri", "city.exr"))
    settings = RenderSettings(32, 24, 12, seed=9)
    local = render_scene(Tracer(load_scene(path)), settings)
    one = render_distributed(path, settings, workers=1)
    two = render_distributed(path, settings, workers=2)
    assert np.array_equal(one, two)
    assert np.array_equal(one, local)
    assert one.shape == (24, 32, 3) and one.mean() > 0
