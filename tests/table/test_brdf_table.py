"""BrdfTable: exact at nodes, equal to RegularGridInterpolator between them, validated."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import RegularGridInterpolator

from usd_brdf.errors import TableError
from usd_brdf.frames import spherical_to_direction
from usd_brdf.models import Lambert, get_model
from usd_brdf.table import Axis, BrdfTable, regular_axes
from usd_brdf.table.formats.merl import merl_axes
from tests.conftest import hemisphere

RGI_RTOL = 1e-5        # the agreement target with scipy
COORD_TOL = 1e-12      # compiled vs numpy coordinate maps, radians
SHAPES = {
    "incidentOutgoing": (6, 8, 7, 12),
    "incidentOutgoingIsotropic": (9, 10, 12),
    "halfDifference": (8, 6, 7, 10),
    "halfDifferenceIsotropic": (9, 8, 12),
}


@pytest.fixture(scope="module")
def silk_tables():
    silk = get_model("silk_lining")
    return {p: BrdfTable.from_model(silk, p, shape) for p, shape in SHAPES.items()}


def rgi_reference(table: BrdfTable, coords: np.ndarray) -> np.ndarray:
    """scipy on periodic-padded axes with clamped theta: the independent reference."""
    points, values, c = [], table.values.astype(np.float64), coords.copy()
    for k, axis in enumerate(table.axes):
        v = axis.values
        if axis.period is not None:
            c[:, k] = v[0] + np.mod(c[:, k] - v[0], axis.period)
            v = np.append(v, v[0] + axis.period)
            values = np.concatenate([values, np.take(values, [0], axis=k)], axis=k)
        else:
            c[:, k] = np.clip(c[:, k], v[0], v[-1])
        points.append(v)
    return RegularGridInterpolator(points, values)(c)


def random_coords(table, rng, n=20000, margin=0.4):
    return np.stack([rng.uniform(d.lo - margin, d.hi + margin, n) for d in table.param.domains], axis=-1)


@pytest.mark.parametrize("param", list(SHAPES))
def test_lookup_agrees_with_regular_grid_interpolator(param, silk_tables, rng):
    table = silk_tables[param]
    coords = random_coords(table, rng)
    ours = table.eval_coords(coords)
    ref = rgi_reference(table, coords)
    rel = np.abs(ours - ref) / np.maximum(np.abs(ref), 1e-6)
    assert rel.max() < RGI_RTOL


def test_lookup_on_non_uniform_axes_agrees_with_rgi(rng):
    axes = merl_axes((12, 10, 16))
    table = BrdfTable.from_model(get_model("ggx"), "halfDifferenceIsotropic", axes)
    assert table.axes[0].inv_step == 0.0  # square-root warped: binary search path
    coords = random_coords(table, rng)
    ref = rgi_reference(table, coords)
    rel = np.abs(table.eval_coords(coords) - ref) / np.maximum(np.abs(ref), 1e-6)
    assert rel.max() < RGI_RTOL


@pytest.mark.parametrize("param", list(SHAPES))
def test_exact_at_grid_nodes(param, silk_tables):
    table = silk_tables[param]
    grids = np.meshgrid(*[a.values for a in table.axes], indexing="ij")
    nodes = np.stack([g.ravel() for g in grids], axis=-1)
    assert np.array_equal(table.eval_coords(nodes), table.values.reshape(-1, 3))


@pytest.mark.parametrize("param", list(SHAPES))
def test_eval_at_node_directions_reproduces_the_model(param, silk_tables):
    table, silk = silk_tables[param], get_model("silk_lining")
    grids = np.meshgrid(*[a.values for a in table.axes], indexing="ij")
    nodes = np.stack([g.ravel() for g in grids], axis=-1)
    wi, wo = table.param.directions(nodes)
    up = (wi[:, 2] > 1e-6) & (wo[:, 2] > 1e-6)
    model = silk.eval(wi[up], wo[up])
    looked_up = table.eval(wi[up], wo[up])
    assert np.allclose(looked_up, model, rtol=1e-5, atol=1e-6)


@pytest.mark.parametrize("param", list(SHAPES))
def test_compiled_coordinates_equal_numpy_reference(param, silk_tables, rng):
    table = silk_tables[param]
    wi, wo = hemisphere(rng, 5000), hemisphere(rng, 5000)
    ours, ref = table.coords(wi, wo), table.param.coords(wi, wo)
    for k, axis in enumerate(table.axes):
        d = np.abs(ours[:, k] - ref[:, k])
        if axis.period is not None:
            d = np.minimum(d, axis.period - d)
        assert d.max() < COORD_TOL, axis.name


def test_below_horizon_is_zero(silk_tables):
    table = silk_tables["incidentOutgoing"]
    up, down = spherical_to_direction(0.4, 0.1), np.array([0.6, 0.0, -0.8])
    assert np.all(table.eval(up, down) == 0) and np.all(table.eval(down, up) == 0)


def test_arrays_are_read_only(silk_tables):
    table = silk_tables["incidentOutgoing"]
    with pytest.raises(ValueError):
        table.values[0, 0, 0, 0, 0] = 1.0
    with pytest.raises(ValueError):
        table.axes[0].values[0] = 0.0


def test_lambert_table_albedo_and_reciprocity():
    table = BrdfTable.from_model(Lambert(albedo=0.5), "incidentOutgoingIsotropic", (16, 16, 8))
    rho = table.albedo(spherical_to_direction(np.radians([0.0, 45.0, 80.0]), np.zeros(3)))
    assert np.allclose(rho, 0.5, rtol=1e-6)
    assert table.reciprocity_error() < 1e-6


def test_reciprocity_error_detects_a_non_reciprocal_table():
    def lopsided(wi, wo):  # brighter for grazing light than for grazing view
        return np.repeat((0.1 + 0.4 * (1 - wi[:, 2]))[:, None], 3, axis=1)

    table = BrdfTable.from_function(lopsided, "incidentOutgoingIsotropic", (16, 16, 8))
    assert table.reciprocity_error() > 0.2


def test_confidence_is_interpolated_and_validated():
    base = BrdfTable.from_model(Lambert(), "incidentOutgoingIsotropic", (4, 4, 4))
    conf = np.ones(base.shape, np.float32)
    conf[:, :, 0] = 0.0
    table = base.replace(confidence=conf)
    wi = spherical_to_direction(0.5, 0.0)
    assert table.confidence_at(wi, spherical_to_direction(0.5, 0.0))[0] == 0.0   # delta_phi 0: clamped to node 0
    assert table.confidence_at(wi, spherical_to_direction(0.5, np.pi))[0] == 1.0
    with pytest.raises(TableError, match="confidence"):
        base.replace(confidence=np.full(base.shape, 1.5, np.float32))
    with pytest.raises(TableError, match="confidence"):
        base.replace(confidence=np.ones((2, 2, 2), np.float32))


def test_resampled_table_follows_the_model(rng):
    model = get_model("cotton_shirt")
    src = BrdfTable.from_model(model, "incidentOutgoingIsotropic", (45, 45, 90))
    dst = src.resampled("halfDifferenceIsotropic", merl_axes((45, 45, 90)))
    wi, wo = hemisphere(rng, 2000, 0.2), hemisphere(rng, 2000, 0.2)
    err = np.abs(dst.eval(wi, wo) - model.eval(wi, wo)) / model.eval(wi, wo)
    assert np.median(err) < 0.02


@pytest.mark.parametrize("bad, match", [
    (dict(values=np.ones((4, 4, 3, 3), np.float32)), "expected shape"),
    (dict(values=-np.ones((4, 4, 4, 3), np.float32)), "negative"),
    (dict(values=np.full((4, 4, 4, 3), np.nan, np.float32)), "non-finite"),
    (dict(parameterization="halfDifferenceIsotropic"), "axes must be"),
    (dict(parameterization="cylindrical"), "unknown parameterization"),
    (dict(units="1/m^2"), "units"),
])
def test_invalid_tables_are_rejected(bad, match):
    good = BrdfTable.from_model(Lambert(), "incidentOutgoingIsotropic", (4, 4, 4))
    with pytest.raises(TableError, match=match):
        good.replace(**bad)


def test_invalid_axes_are_rejected():
    axes = list(regular_axes("incidentOutgoingIsotropic", (4, 4, 4)))
    values = np.ones((4, 4, 4, 3), np.float32)
    for broken, match in [
        (Axis("theta_i", np.array([0.1, 0.1, 0.2, 0.3])), "strictly increasing"),
        (Axis("theta_i", np.array([0.1, 0.2, 0.3, 2.0])), "must lie in"),
        (Axis("theta_i", np.linspace(0.1, 1.0, 4), period=np.pi), "period"),
    ]:
        with pytest.raises(TableError, match=match):
            BrdfTable("incidentOutgoingIsotropic", [broken] + axes[1:], values)


def test_regular_axes_layout():
    axes = regular_axes("incidentOutgoing", (9, 8, 9, 8))
    assert np.allclose(np.degrees(axes[0].values), 5 + 10 * np.arange(9))   # cell centres
    assert np.allclose(np.degrees(axes[1].values), 45 * np.arange(8))       # periodic from 0
    assert axes[1].period == 2 * np.pi and axes[0].period is None


def test_reciprocal_part_of_a_measured_table(mbsdf_files):
    from usd_brdf.table.formats import read_table

    measured = read_table(mbsdf_files[0])
    assert measured.reciprocity_error() > 0.1
    sym = measured.reciprocal()
    assert sym.reciprocity_error() < 1e-6
    assert np.array_equal(sym.values, sym.values.transpose(1, 0, 2, 3))
    assert sym.provenance["reciprocal"]["exact_transpose"] is True
    assert np.isclose(sym.provenance["reciprocal"]["error_before"], measured.reciprocity_error())
    # The average keeps the energy: mean value over the grid is unchanged.
    assert np.isclose(sym.values.mean(), measured.values.mean(), rtol=1e-6)


def test_reciprocal_on_grids_without_an_exact_swap(rng):
    def lopsided(wi, wo):
        return np.repeat((0.1 + 0.4 * (1 - wi[:, 2]))[:, None], 3, axis=1)

    table = BrdfTable.from_function(lopsided, "halfDifference", (8, 6, 8, 12))
    table = table.replace(confidence=np.ones(table.shape, np.float32))
    sym = table.reciprocal()
    assert sym.provenance["reciprocal"]["exact_transpose"] is False
    assert sym.reciprocity_error() < 0.5 * table.reciprocity_error()
    assert sym.confidence is not None and sym.confidence.min() >= 0.0
    assert BrdfTable.from_function(lopsided, "halfDifferenceIsotropic", (6, 6, 8)).reciprocal().provenance.get(
        "reciprocal") is None  # reciprocal by construction


def test_resampled_keeps_confidence():
    base = BrdfTable.from_model(Lambert(), "incidentOutgoingIsotropic", (6, 6, 6))
    table = base.replace(confidence=np.full(base.shape, 0.5, np.float32))
    out = table.resampled("halfDifferenceIsotropic", (5, 5, 6))
    assert out.confidence is not None and np.allclose(out.confidence[out.values[..., 0] > 0], 0.5)


def test_channel_and_colour_space_rules():
    base = BrdfTable.from_model(Lambert(), "incidentOutgoingIsotropic", (3, 3, 3))
    with pytest.raises(TableError, match="need a named OCIO colour space"):
        base.replace(color_space="")
    with pytest.raises(TableError, match="channels are wavelengths"):
        base.replace(channels=("400nm", "500nm", "600nm"))
    with pytest.raises(TableError, match="reserved"):
        base.replace(channels=("R", "G", "confidence"))
    spectral = base.replace(channels=("400nm", "500nm", "600nm"), color_space="spectral")
    assert list(spectral.wavelengths) == [400.0, 500.0, 600.0] and base.wavelengths is None


def test_tables_do_not_freeze_or_alias_the_callers_arrays():
    base = BrdfTable.from_model(Lambert(), "incidentOutgoingIsotropic", (3, 3, 3))
    mine = np.array(base.values)
    table = base.replace(values=mine)
    assert mine.flags.writeable  # the caller's array stays theirs
    mine[...] = 7.0
    assert np.all(table.values != 7.0)


def test_non_finite_inputs_are_safe(silk_tables):
    table = silk_tables["incidentOutgoing"]
    nan = np.array([[np.nan, 0.0, 1.0]])
    with pytest.raises(TableError, match="directions: non-finite"):
        table.eval(nan, nan)  # NaN never reaches an array index
    with pytest.raises(TableError, match="non-finite"):
        table.eval_coords(np.array([[0.1, np.nan, 0.2, 0.3]]))


def test_module_examples():
    import doctest

    import usd_brdf.table.brdf_table as module

    assert doctest.testmod(module).failed == 0
