"""The resampled dome estimator (RIS over dome and BSDF candidates) is unbiased: its
images agree, pixel by pixel within the noise, with the NEE + power-heuristic MIS that
the Mitsuba cross-validation checks, and it has less variance on a glossy sphere."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.render import crossval
from usd_brdf.render.render import render_scene
from usd_brdf.render.scene import load_scene
from usd_brdf.render.tracer import RenderSettings, Tracer
from tests.conftest import real_file

RES, SPP, SEEDS = 24, 16, 6


@pytest.fixture(scope="module")
def tracer(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("ris")
    probe = crossval.plain_probe(real_file("hdri", "city.exr"), tmp / "city.exr")
    scene = load_scene(crossval.write_usd(tmp / "xval.usda", probe), overrides=crossval.models(),
                       working_space="Linear Rec.709 (sRGB)")
    return Tracer(scene)


def _stack(tracer, candidates, sampler="independent", seed0=0):
    return np.stack([render_scene(tracer, RenderSettings(RES, RES, SPP, seed0 + s, 4, 2, sampler=sampler,
                                                         dome_candidates=candidates))
                     for s in range(SEEDS)]).astype(np.float64)


@pytest.fixture(scope="module")
def plain(tracer):
    return _stack(tracer, 0, seed0=100)


@pytest.mark.parametrize("candidates", [1, 3])
def test_resampled_dome_agrees_with_plain_mis(tracer, plain, candidates):
    ris = _stack(tracer, candidates)
    m_a, m_b = plain.mean(axis=0), ris.mean(axis=0)
    se = np.sqrt(plain.var(axis=0, ddof=1) / SEEDS + ris.var(axis=0, ddof=1) / SEEDS)
    z = (m_a - m_b) / np.maximum(se, 1e-12)
    assert abs(m_b.mean() / m_a.mean() - 1.0) < 0.01
    assert np.mean(np.abs(z) > 4.0) < 0.01
    assert 0.6 < np.mean(z ** 2) < 1.6            # chi-squared per pixel ~ 1 for unbiased estimators


def test_resampling_lowers_the_variance_of_the_glossy_sphere(tracer, plain):
    ris = _stack(tracer, 2, seed0=200)
    hit = plain.var(axis=0).mean(axis=-1) > 0
    ratio = ris.var(axis=0, ddof=1).mean(axis=-1)[hit].mean() / plain.var(axis=0, ddof=1).mean(axis=-1)[hit].mean()
    assert ratio < 0.85


def test_a_bad_candidate_count_is_refused(tracer):
    with pytest.raises(ValueError, match="dome_candidates"):
        render_scene(tracer, RenderSettings(4, 4, 1, dome_candidates=9))
