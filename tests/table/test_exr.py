"""The EXR table file: bit-exact round trips, the atlas layout, and every reader check."""

from __future__ import annotations

import json
import os

import numpy as np
import OpenImageIO as oiio
import pytest

from usd_brdf.atomic import atomic_path
from usd_brdf.errors import TableFormatError
from usd_brdf.models import get_model
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import read_table, write_table
from usd_brdf.table.formats.exr import from_atlas, to_atlas

SHAPES = {
    "incidentOutgoing": (3, 4, 5, 6),
    "incidentOutgoingIsotropic": (5, 6, 7),
    "halfDifference": (4, 3, 5, 6),
    "halfDifferenceIsotropic": (5, 4, 6),
}


def assert_tables_equal(a: BrdfTable, b: BrdfTable) -> None:
    assert a.parameterization == b.parameterization
    assert a.axes == b.axes
    assert a.channels == b.channels and a.color_space == b.color_space
    assert np.array_equal(a.values, b.values)
    assert (a.confidence is None) == (b.confidence is None)
    if a.confidence is not None:
        assert np.array_equal(a.confidence, b.confidence)


@pytest.fixture
def wool():
    return BrdfTable.from_model(get_model("wool_suit"), "incidentOutgoing", SHAPES["incidentOutgoing"])


@pytest.mark.parametrize("param", list(SHAPES))
def test_round_trip_is_bit_exact(param, tmp_path, rng):
    table = BrdfTable.from_model(get_model("silk_lining"), param, SHAPES[param])
    table = table.replace(confidence=rng.random(table.shape).astype(np.float32),
                          provenance={"material": "silk_lining", "seed": 7})
    write_table(table, tmp_path / "t.exr")
    back = read_table(tmp_path / "t.exr")
    assert_tables_equal(table, back)
    assert back.provenance == {"material": "silk_lining", "seed": 7}


def test_spectral_channel_order_survives(tmp_path, rng):
    names = ("380nm", "550nm", "1000nm")  # EXR would sort these as 1000, 380, 550
    values = rng.random((3, 4, 5, 3)).astype(np.float32)
    table = BrdfTable.from_function(lambda wi, wo: np.ones((len(wi), 3)), "incidentOutgoingIsotropic",
                                    (3, 4, 5), channels=names, color_space="spectral")
    table = table.replace(values=values)
    write_table(table, tmp_path / "s.exr")
    back = read_table(tmp_path / "s.exr")
    assert back.channels == names and np.array_equal(back.values, values)
    assert list(back.wavelengths) == [380.0, 550.0, 1000.0]


def test_atlas_layout_tiles_outgoing_hemispheres(wool, tmp_path):
    write_table(wool, tmp_path / "w.exr")
    inp = oiio.ImageInput.open(str(tmp_path / "w.exr"))
    spec = inp.spec()
    pixels = inp.read_image(0, 0, 0, spec.nchannels, "float")
    inp.close()
    n0, n1, n2, n3 = wool.shape
    assert (spec.height, spec.width) == (n0 * n2, n1 * n3)
    assert spec.getattribute("compression") == "zip"
    i0, i1, i2, i3 = 2, 3, 4, 5
    assert np.array_equal(pixels[i0 * n2 + i2, i1 * n3 + i3, :3], wool.values[i0, i1, i2, i3])
    grid = np.arange(2 * 3 * 4 * 5 * 2).reshape(2, 3, 4, 5, 2)
    assert np.array_equal(from_atlas(to_atlas(grid), (2, 3, 4, 5)), grid)


# --- corrupt files -----------------------------------------------------------------


def rewrite(src, dst, attrs=None, pixels=None, drop=(), size=None):
    """Copy an EXR table file changing metadata, pixels or size."""
    inp = oiio.ImageInput.open(str(src))
    spec = inp.spec()
    data = inp.read_image(0, 0, 0, spec.nchannels, "float")
    inp.close()
    if pixels is not None:
        data = pixels(data.copy())
    if size is not None:
        data = data[: size[0], : size[1]]
    new = oiio.ImageSpec(data.shape[1], data.shape[0], spec.nchannels, oiio.FLOAT)
    new.channelnames = spec.channelnames
    for p in spec.extra_attribs:
        if p.name.startswith("usdBrdf:") and p.name not in drop:
            new.attribute(p.name, p.value)
    for k, v in (attrs or {}).items():
        new.attribute(k, v)
    out = oiio.ImageOutput.create(str(dst))
    out.open(str(dst), new)
    out.write_image(np.ascontiguousarray(data))
    out.close()
    return dst


def _neg(d):
    d[1, 2, 0] = -0.5
    return d


def _nan(d):
    d[0, 0, 1] = np.nan
    return d


def _inf(d):
    d[3, 3, 2] = np.inf
    return d


@pytest.mark.parametrize("change, match", [
    (dict(drop=("usdBrdf:axes",)), "usdBrdf:axes missing"),
    (dict(drop=("usdBrdf:parameterization",)), "usdBrdf:parameterization missing"),
    (dict(attrs={"usdBrdf:formatVersion": 2}), "formatVersion expected 1, found 2"),
    (dict(attrs={"usdBrdf:formatVersion": "1"}), "formatVersion must be int"),
    (dict(attrs={"usdBrdf:parameterization": "bispherical"}), "bispherical' unknown"),
    (dict(attrs={"usdBrdf:axes": "[{not json"}), "usdBrdf:axes is not valid JSON"),
    (dict(attrs={"usdBrdf:channels": '["R", "G", "X"]'}), "usdBrdf:channels says"),
    (dict(attrs={"usdBrdf:units": "1/m"}), "units expected '1/sr'"),
    (dict(attrs={"usdBrdf:provenance": "[]"}), "provenance must be a JSON object"),
    (dict(size=(15, 23)), r"axes say 3x4x5x6 cells \(atlas 24x15\), pixels hold 23x15"),
    (dict(pixels=_neg), "channel R: 1 values not finite and >= 0, first -0.5"),
    (dict(pixels=_nan), "channel G: 1 values not finite"),
    (dict(pixels=_inf), "channel B: 1 values not finite"),
])
def test_reader_rejects_corrupt_files(change, match, wool, tmp_path):
    write_table(wool, tmp_path / "good.exr")
    bad = rewrite(tmp_path / "good.exr", tmp_path / "bad.exr", **change)
    with pytest.raises(TableFormatError, match=match) as e:
        read_table(bad)
    assert str(bad) in str(e.value)


def test_reader_rejects_bad_axes(wool, tmp_path):
    write_table(wool, tmp_path / "good.exr")
    axes = [a.to_json() for a in wool.axes]
    for mutate, match in [
        (lambda a: a[1].update(periodic=False), "phi_i.periodic expected True"),
        (lambda a: a[0].update(name="theta_x"), "expected axis 'theta_i'"),
        (lambda a: a[2].update(values=a[2]["values"][::-1]), "strictly increasing"),
        (lambda a: a[0].update(values=["a"] * len(a[0]["values"])), "list of numbers"),
    ]:
        broken = json.loads(json.dumps(axes))
        mutate(broken)
        bad = rewrite(tmp_path / "good.exr", tmp_path / "bad.exr", attrs={"usdBrdf:axes": json.dumps(broken)})
        with pytest.raises(TableFormatError, match=match):
            read_table(bad)


def test_truncated_and_foreign_files(wool, tmp_path):
    write_table(wool, tmp_path / "good.exr")
    data = (tmp_path / "good.exr").read_bytes()
    (tmp_path / "cut.exr").write_bytes(data[: len(data) // 2])
    with pytest.raises(TableFormatError, match="cut.exr"):
        read_table(tmp_path / "cut.exr")
    (tmp_path / "text.exr").write_text("not an image")
    with pytest.raises(TableFormatError, match="text.exr: cannot open"):
        read_table(tmp_path / "text.exr")
    plain = oiio.ImageSpec(4, 4, 3, oiio.FLOAT)
    out = oiio.ImageOutput.create(str(tmp_path / "plain.exr"))
    out.open(str(tmp_path / "plain.exr"), plain)
    out.write_image(np.zeros((4, 4, 3), np.float32))
    out.close()
    with pytest.raises(TableFormatError, match="usdBrdf:formatVersion missing"):
        read_table(tmp_path / "plain.exr")


def test_writes_are_atomic(wool, tmp_path):
    target = tmp_path / "t.exr"
    write_table(wool, target)
    before = target.read_bytes()
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_bytes(b"half a file")
            raise RuntimeError("interrupted")
    assert target.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["t.exr"]  # no stray temporary file


def test_written_files_get_ordinary_permissions(wool, tmp_path):
    old = os.umask(0o022)
    try:
        write_table(wool, tmp_path / "new.exr")
    finally:
        os.umask(old)
    assert (tmp_path / "new.exr").stat().st_mode & 0o777 == 0o644  # not mkstemp's 0600
    os.chmod(tmp_path / "new.exr", 0o640)
    write_table(wool, tmp_path / "new.exr")
    assert (tmp_path / "new.exr").stat().st_mode & 0o777 == 0o640  # a replaced file keeps its mode
