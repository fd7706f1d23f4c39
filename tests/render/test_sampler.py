"""The samplers in the tracer: a path's radiance does not depend on the batch it is traced
in (so chunked, threaded, Dask and resumed renders agree bit for bit), ZSobol is unbiased
against the independent sampler, and has less variance per sample on the bench scene."""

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
    tmp = tmp_path_factory.mktemp("sampler")
    probe = crossval.plain_probe(real_file("hdri", "city.exr"), tmp / "city.exr")
    scene = load_scene(crossval.write_usd(tmp / "xval.usda", probe), overrides=crossval.models(),
                       working_space="Linear Rec.709 (sRGB)")
    return Tracer(scene)


@pytest.mark.parametrize("sampler", ["zsobol", "independent"])
def test_a_path_is_the_same_in_any_batch(tracer, sampler):
    settings = RenderSettings(RES, RES, 8, seed=3, max_depth=4, sampler=sampler)
    pixels = np.repeat(np.arange(RES * RES), 8)
    samples = np.tile(np.arange(8), RES * RES)
    full = tracer.radiance(pixels, samples, settings)
    pick = np.random.default_rng(1).permutation(len(pixels))[:700]
    assert np.array_equal(tracer.radiance(pixels[pick], samples[pick], settings), full[pick])
    late = samples >= 4                                   # a chunk of samples 4..7, as Dask or a resume renders it
    assert np.array_equal(tracer.radiance(pixels[late], samples[late], settings), full[late])


def _stack(tracer, sampler, seed0):
    return np.stack([render_scene(tracer, RenderSettings(RES, RES, SPP, seed0 + s, 4, 2, sampler=sampler))
                     for s in range(SEEDS)]).astype(np.float64)


def test_zsobol_is_unbiased_and_has_less_variance_than_independent(tracer):
    zs, ind = _stack(tracer, "zsobol", 0), _stack(tracer, "independent", 50)
    m_z, m_i = zs.mean(axis=0), ind.mean(axis=0)
    v_z, v_i = zs.var(axis=0, ddof=1), ind.var(axis=0, ddof=1)
    z = (m_z - m_i) / np.maximum(np.sqrt((v_z + v_i) / SEEDS), 1e-12)
    assert abs(m_z.mean() / m_i.mean() - 1.0) < 0.01
    assert np.mean(np.abs(z) > 4.0) < 0.01
    hit = v_i.mean(axis=-1) > 0
    assert v_z.mean(axis=-1)[hit].mean() / v_i.mean(axis=-1)[hit].mean() < 0.8


def test_seeds_give_different_zsobol_images(tracer):
    a = render_scene(tracer, RenderSettings(8, 8, 4, seed=1, max_depth=2))
    b = render_scene(tracer, RenderSettings(8, 8, 4, seed=2, max_depth=2))
    assert not np.array_equal(a, b)
    assert np.array_equal(a, render_scene(tracer, RenderSettings(8, 8, 4, seed=1, max_depth=2, threads=1)))


def test_render_sampler_option_picks_the_stream_and_records_it(capsys, tmp_path):
    import json

    import OpenImageIO as oiio

    from usd_brdf.cli import EXIT_OK, EXIT_USAGE
    from tests.conftest import run_cli

    scene = crossval.write_usd(tmp_path / "xval.usda", real_file("hdri", "city.exr"))
    images = {}
    for sampler in ("zsobol", "independent"):
        out = tmp_path / f"{sampler}.exr"
        code, _, err = run_cli(capsys, "render", scene, "--out", out, "--res", "16", "12", "--spp", "4",
                               "--max-depth", "2", "--sampler", sampler)
        assert code == EXIT_OK, err
        buf = oiio.ImageBuf(str(out))
        assert json.loads(buf.spec().get_string_attribute("usdBrdf:render"))["sampler"] == sampler
        images[sampler] = buf.get_pixels(oiio.FLOAT)
    assert not np.array_equal(images["zsobol"], images["independent"])
    with pytest.raises(SystemExit) as exc:                 # argparse refuses it before anything runs
        run_cli(capsys, "render", scene, "--out", tmp_path / "x.exr", "--sampler", "halton")
    assert exc.value.code == EXIT_USAGE and "--sampler" in capsys.readouterr().err
    assert not (tmp_path / "x.exr").exists()
