"""The variable-projection fits: the compiled columns are the model's, the colour solve is
exact, and the fit errors on the shipped fabrics are no worse than the fits they replaced."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.models import get_model
from usd_brdf.models.openpbr import Geometry, openpbr_f
from usd_brdf.models.openpbr_colours import best_colours
from usd_brdf.models.openpbr_fit import BASE, COAT, _Projected, fit_openpbr, unpack, vector
from usd_brdf.models.preview import _cosine, fit_preview

# The errors of the previous fits (trust-region least squares on every parameter, 6000
# pairs, seed 0): UsdPreviewSurface (metallic workflow) and OpenPBR Surface.
PREVIOUS = {"silk_lining": (0.7787, 0.0962), "cotton_shirt": (0.1746, 0.0495), "wool_suit": (0.5741, 0.3694)}


def _pairs(n, seed=3):
    rng = np.random.default_rng(seed)
    return _cosine(rng, n), _cosine(rng, n)


@pytest.mark.parametrize("coat", [False, True])
def test_the_projected_residual_is_the_models(coat):
    """For any shape parameters, the colours the projection solves for, put in an
    OpenPbrSurface and evaluated by openpbr_f, give the projected residual."""
    wi, wo = _pairs(400)
    target = get_model("silk_lining").eval(wi, wo)
    problem = _Projected.of(wi, wo, target, 2.0, len(wi))
    layout = BASE + COAT if coat else BASE
    values = {"base_diffuse_roughness": 0.6, "specular_roughness": 0.45, "specular_roughness_anisotropy": 0.7,
              "specular_rotation": 1.1, "specular_f0": 0.3, "fuzz_weight": 0.4, "fuzz_roughness": 0.35,
              "coat_weight": 0.6, "coat_color": np.array([0.9, 0.6, 0.8]), "coat_roughness": 0.3,
              "coat_roughness_anisotropy": 0.4, "coat_rotation": -0.7, "coat_f0": 0.08}
    p = vector(values, layout)
    residual = problem.residual(p, layout)[0].copy()
    surface = problem.surface(p, layout)
    assert surface.coat_weight == (0.6 if coat else 0.0)
    direct = (openpbr_f(Geometry.of(wi, wo), surface) - target) / 2.0
    assert np.allclose(residual, direct, rtol=1e-9, atol=1e-12)
    assert dict(unpack(p, layout))["specular_f0"] == pytest.approx(0.3)


def test_the_colour_solve_finds_the_exact_colours_and_respects_the_bounds():
    rng = np.random.default_rng(7)
    basis = np.abs(rng.normal(size=(300, 4)))
    fixed = 0.1 * np.abs(rng.normal(size=300))
    x, s, z = np.array([0.2, 0.55, 0.9]), np.array([0.7, 0.3, 0.05]), np.array([0.1, 0.25, 0.0])
    e_avg, coat_w, coat_color, coat_ior = 0.83, 0.4, np.array([0.5, 0.8, 1.0]), 1.7
    f0 = ((coat_ior - 1) / (coat_ior + 1)) ** 2
    k = 1 - (1 - f0) / coat_ior ** 2
    u = (1 + coat_w * (coat_color - 1)) * (1 + coat_w * ((1 - k) / (1 - x * k) - 1))
    m = x * x * e_avg / (1 - x * (1 - e_avg))
    target = basis @ np.stack([z, u * s, u * x, u * m]) + fixed[:, None]
    rest = target - fixed[:, None]
    got = best_colours(basis.T @ basis, basis.T @ rest, np.sum(rest ** 2, axis=0), 0.3, coat_w, coat_color, coat_ior,
                       1.0, e_avg)
    for want, have in zip((x, s, z), got):
        assert np.allclose(have, want, atol=1e-5)
    # a target beyond the bounds: the colours stay in them (z <= fuzz weight, s and x <= 1)
    bright = 5.0 * target
    rest = bright - fixed[:, None]
    x2, s2, z2 = best_colours(basis.T @ basis, basis.T @ rest, np.sum(rest ** 2, axis=0), 0.3, coat_w, coat_color,
                              coat_ior, 1.0, e_avg)
    assert np.all((0 <= x2) & (x2 <= 1)) and np.all((0 <= s2) & (s2 <= 1)) and np.all((0 <= z2) & (z2 <= 0.3))


@pytest.mark.parametrize("name", sorted(PREVIOUS))
def test_fit_errors_are_no_worse_than_before(name):
    f = get_model(name).eval
    preview, openpbr = fit_preview(f), fit_openpbr(f)
    before_preview, before_openpbr = PREVIOUS[name]
    assert preview.error <= before_preview + 5e-5
    assert openpbr.error <= before_openpbr + 5e-5
    assert openpbr.error < preview.error
