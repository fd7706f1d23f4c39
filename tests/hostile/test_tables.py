"""Hostile table files: EXR metadata (every usdBrdf:* attribute) and pixels, MERL and .mbsdf
truncation, size claims and bit flips. Each is refused in one line naming the file and the
field, or read into a table whose values are finite, >= 0 and <= MAX_VALUE."""

from __future__ import annotations

import json
import struct
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from usd_brdf.errors import TableFormatError
from usd_brdf.models import get_model
from usd_brdf.table import BrdfTable
from usd_brdf.table.brdf_table import MAX_VALUE
from usd_brdf.table.formats import read_table, write_table
from usd_brdf.table.formats.mbsdf import MAGIC
from tests.hostile.util import SPECIAL, check_refused, refuse, special_file
from tests.table.test_exr import rewrite

FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])


@pytest.fixture(scope="module")
def good(tmp_path_factory):
    """A small anisotropic table with a confidence channel, as an EXR."""
    t = BrdfTable.from_model(get_model("ggx"), "incidentOutgoing", (3, 4, 5, 6))
    t = t.replace(confidence=np.full(t.shape, 0.5, np.float32))
    path = tmp_path_factory.mktemp("good") / "good.exr"
    write_table(t, path)
    return path


def _axes(good) -> list[dict]:
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(good))
    text = inp.spec().getattribute("usdBrdf:axes")
    inp.close()
    return json.loads(text)


def _mutated_axes(good, mutate) -> str:
    axes = _axes(good)
    mutate(axes)
    return json.dumps(axes)


def _deep(n: int) -> str:
    return "[" * n + "]" * n


def _del_period(axes):
    del axes[1]["period"]


def _big_value(axes):
    axes[0]["values"][0] = 10 ** 400


EXR_META = [
    ("usdBrdf:axes", lambda g: _deep(100_000), "nested"),
    ("usdBrdf:channels", lambda g: _deep(100_000), "nested"),
    ("usdBrdf:provenance", lambda g: '{"a": ' + _deep(50_000) + "}", "nested"),
    ("usdBrdf:axes", lambda g: _mutated_axes(g, _big_value), "integer of 401 digits"),
    ("usdBrdf:axes", lambda g: _mutated_axes(g, lambda a: a[0]["values"].__setitem__(0, "1e999")).replace(
        '"1e999"', "1e999"), "overflows"),
    ("usdBrdf:axes", lambda g: _mutated_axes(g, lambda a: a[0]["values"].__setitem__(0, float("nan"))), "NaN"),
    ("usdBrdf:provenance", lambda g: '{"x": Infinity}', "Infinity"),
    ("usdBrdf:provenance", lambda g: '{"n": 1' + "0" * 5000 + "}", "integer of 5001 digits"),
    ("usdBrdf:axes", lambda g: _mutated_axes(g, _del_period), "phi_i.period missing"),
    ("usdBrdf:axes", lambda g: _mutated_axes(g, lambda a: a[1].update(period=3.0)), "phi_i.period expected"),
    ("usdBrdf:axes", lambda g: _mutated_axes(g, lambda a: a[0].update(period=1.0)), "theta_i.period expected None"),
    ("usdBrdf:axes", lambda g: _mutated_axes(g, lambda a: a[0].update(periodic=True)), "theta_i.periodic expected False"),
    ("usdBrdf:axes", lambda g: _mutated_axes(g, lambda a: a[3].update(periodic="true")), "phi_o.periodic expected True"),
    ("usdBrdf:axes", lambda g: _mutated_axes(g, lambda a: a[0].update(values=[True, 0.5, 1.0])), "theta_i.values"),
    ("usdBrdf:axes", lambda g: _mutated_axes(g, lambda a: a[2].update(values=a[2]["values"][:-1])), "axes say"),
    ("usdBrdf:axes", lambda g: _mutated_axes(g, lambda a: a.pop()), "must list 4 axes"),
    ("usdBrdf:axes", lambda g: '{"name": "theta_i"}', "must list 4 axes"),
    ("usdBrdf:channels", lambda g: '["B", "G", "R", "confidence"]', "usdBrdf:channels"),
    ("usdBrdf:channels", lambda g: '["confidence", "R", "G", "B"]', "usdBrdf:channels"),
    ("usdBrdf:channels", lambda g: '["G", "R", "B", "confidence"]', "usdBrdf:channels"),
    ("usdBrdf:channels", lambda g: '"RGB"', "usdBrdf:channels"),
    ("usdBrdf:parameterization", lambda g: "x" * 100_000, "usdBrdf:parameterization"),
    ("usdBrdf:units", lambda g: "sr", "usdBrdf:units"),
    ("usdBrdf:colorSpace", lambda g: "c" * 100_000, "usdBrdf:colorSpace"),
    ("usdBrdf:colorSpace", lambda g: "", "usdBrdf:colorSpace"),
    ("usdBrdf:provenance", lambda g: "null", "usdBrdf:provenance"),
    ("usdBrdf:formatVersion", lambda g: 2, "usdBrdf:formatVersion"),
]


@pytest.mark.parametrize("attr, text, field", EXR_META, ids=[f"{a}-{f}" for a, _, f in EXR_META])
def test_exr_metadata_refused_naming_file_and_field(good, tmp_path, attr, text, field):
    bad = rewrite(good, tmp_path / "bad.exr", attrs={attr: text(good)})
    message = refuse(lambda: read_table(bad), str(bad), field, error=TableFormatError)
    assert attr in message or "axes" in message or "channels" in message


PATCHED = ["usdBrdf:colorSpace", "usdBrdf:parameterization", "usdBrdf:units", "usdBrdf:axes",
           "usdBrdf:channels", "usdBrdf:provenance"]


@pytest.mark.parametrize("attr", PATCHED)
def test_exr_non_utf8_attribute_refused(good, tmp_path, attr):
    marker = "QQQQQQQQ"
    value = '{"tag": "QQQQQQQQ"}' if attr in ("usdBrdf:provenance",) else marker
    if attr in ("usdBrdf:axes", "usdBrdf:channels"):
        value = json.dumps(["QQQQQQQQ"])
    bad = rewrite(good, tmp_path / "bad.exr", attrs={attr: value})
    data = bad.read_bytes()
    bad.write_bytes(data.replace(marker.encode(), b"\xff\xfe\x80abcd\xc3"))
    refuse(lambda: read_table(bad), str(bad), attr, "not UTF-8", error=TableFormatError)


def test_exr_header_claiming_2_28_pixels_refused_before_reading(good, tmp_path):
    data = bytearray(good.read_bytes())
    for name in (b"dataWindow\x00box2i\x00", b"displayWindow\x00box2i\x00"):
        at = data.index(name) + len(name) + 4
        data[at:at + 16] = struct.pack("<4i", 0, 0, 16383, 16383)
    huge = tmp_path / "huge.exr"
    huge.write_bytes(bytes(data))
    refuse(lambda: read_table(huge), str(huge), error=TableFormatError)
    # the project's own limit, from the header, before any metadata or pixel
    refuse(lambda: read_table(good, max_values=1000), str(good), "declares", "1000", error=TableFormatError)


@pytest.mark.parametrize("value, field", [(1e30, "channel"), (np.inf, "channel"), (np.nan, "channel"),
                                          (-1e-3, "channel"), (2.0, "confidence")])
def test_exr_pixel_out_of_range_refused(good, tmp_path, value, field):
    def poke(d):
        d[2, 3, 3 if field == "confidence" else 1] = value
        return d

    bad = rewrite(good, tmp_path / "bad.exr", pixels=poke)
    refuse(lambda: read_table(bad), str(bad), field, error=TableFormatError)


@FAST
@given(attr=st.sampled_from(["usdBrdf:parameterization", "usdBrdf:axes", "usdBrdf:channels", "usdBrdf:colorSpace",
                             "usdBrdf:units", "usdBrdf:provenance"]),
       text=st.text(alphabet=st.characters(codec="utf-8", exclude_characters="\x00"), max_size=200)
       | st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=5),
                      lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=5), c, max_size=4),
                      max_leaves=20).map(lambda v: json.dumps(v)))
def test_exr_any_attribute_text_is_read_or_refused_cleanly(good, tmp_path, attr, text):
    bad = rewrite(good, tmp_path / "any.exr", attrs={attr: text})
    try:
        table = read_table(bad)
    except TableFormatError as e:
        assert "\n" not in str(e) and str(bad) in str(e)
    else:
        assert np.all(np.isfinite(table.values)) and table.values.min() >= 0


@FAST
@given(cell=st.integers(0, 3 * 4 * 5 * 6 - 1), channel=st.integers(0, 3), bit=st.integers(0, 31))
def test_exr_pixel_bit_flips_are_refused_or_in_range(good, tmp_path, cell, channel, bit):
    def flip(d):
        h, w, _ = d.shape
        view = d[..., channel].reshape(-1).view(np.uint32)
        view[cell] ^= np.uint32(1 << bit)
        d[..., channel] = view.view(np.float32).reshape(h, w)
        return d

    bad = rewrite(good, tmp_path / "flip.exr", pixels=flip)
    try:
        table = read_table(bad)
    except TableFormatError as e:
        assert "\n" not in str(e) and "channel" in str(e)
    else:
        assert np.all(np.isfinite(table.values)) and 0 <= table.values.min() and table.values.max() <= MAX_VALUE


# --- MERL --------------------------------------------------------------------------

DIMS = (4, 4, 8)


def merl_bytes(rng=None) -> bytes:
    rng = rng or np.random.default_rng(0)
    planes = rng.random((3, *DIMS)) * 100
    planes[0, 0, 0, 0] = -1.0  # MERL's own invalid marker
    return np.array(DIMS, "<i4").tobytes() + planes.astype("<f8").tobytes()


@pytest.fixture
def merl(tmp_path):
    path = tmp_path / "m.binary"
    path.write_bytes(merl_bytes())
    return path


@FAST
@given(cut=st.integers(0, 12 + 3 * 4 * 4 * 8 * 8 - 1))
def test_merl_truncated_anywhere_refused(tmp_path, cut):
    path = tmp_path / "cut.binary"
    path.write_bytes(merl_bytes()[:cut])
    refuse(lambda: read_table(path), str(path), error=TableFormatError)


@pytest.mark.parametrize("dims, field", [((90, 90, 180), "header says 90x90x180"), ((0, 4, 8), "outside"),
                                         ((4096, 4096, 4096), "header says"), ((-5, 4, 8), "outside")])
def test_merl_size_claims_refused(tmp_path, dims, field):
    path = tmp_path / "claim.binary"
    path.write_bytes(np.array(dims, "<i4").tobytes() + merl_bytes()[12:])
    refuse(lambda: read_table(path), str(path), field, error=TableFormatError)


@pytest.mark.parametrize("value, field", [(np.nan, "non-finite"), (np.inf, "non-finite"), (1e300, "above 1e+07")])
def test_merl_bit_flipped_values_refused(tmp_path, value, field):
    data = bytearray(merl_bytes())
    data[12 + 8 * 17: 12 + 8 * 18] = np.array([value], "<f8").tobytes()
    path = tmp_path / "flip.binary"
    path.write_bytes(bytes(data))
    refuse(lambda: read_table(path), str(path), field, "channel R", error=TableFormatError)


def test_merl_flipped_sign_is_reported(tmp_path):
    data = bytearray(merl_bytes())
    data[12 + 8 * 18 + 7] ^= 0x80  # the sign bit of one value
    path = tmp_path / "sign.binary"
    path.write_bytes(bytes(data))
    with pytest.warns(UserWarning, match="negative values other than MERL's -1"):
        table = read_table(path)
    assert table.provenance["import"]["unusual_negative"] == 1


@FAST
@given(byte=st.integers(12, 12 + 3 * 4 * 4 * 8 * 8 - 1), bit=st.integers(0, 7))
def test_merl_any_bit_flip_is_refused_or_in_range(tmp_path, byte, bit):
    _flipped_is_refused_or_in_range(merl_bytes(), tmp_path / "flip.binary", byte, bit)


def _flipped_is_refused_or_in_range(original: bytes, path, byte: int, bit: int) -> None:
    """``original`` with one bit flipped is refused in one line naming the file, or reads finite
    values within [0, MAX_VALUE]."""
    data = bytearray(original)
    data[byte] ^= 1 << bit
    path.write_bytes(bytes(data))
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            table = read_table(path)
    except TableFormatError as e:
        assert "\n" not in str(e) and str(path) in str(e)
    else:
        assert np.all(np.isfinite(table.values)) and 0 <= table.values.min() and table.values.max() <= MAX_VALUE


# --- .mbsdf ------------------------------------------------------------------------

RES = (4, 6)


def mbsdf_bytes(values=None) -> bytes:
    values = np.random.default_rng(1).random((RES[0], RES[0], RES[1], 3)) if values is None else values
    head = np.array([1, *RES], "<u4").tobytes()
    return MAGIC + b'\nkey="v"\nMBSDF_DATA_REFLECTION=\n' + head + values.astype("<f4").tobytes()


@FAST
@given(cut=st.integers(0, len(mbsdf_bytes()) - 1))
def test_mbsdf_truncated_anywhere_refused(tmp_path, cut):
    path = tmp_path / "cut.mbsdf"
    path.write_bytes(mbsdf_bytes()[:cut])
    refuse(lambda: read_table(path), str(path), error=TableFormatError)


@pytest.mark.parametrize("res, field", [((4096, 4096), "header says"), ((0, 6), "resolution"),
                                        ((2 ** 31, 6), "resolution")])
def test_mbsdf_size_claims_refused(tmp_path, res, field):
    data = mbsdf_bytes()
    at = data.index(b"REFLECTION=\n") + len(b"REFLECTION=\n")
    path = tmp_path / "claim.mbsdf"
    path.write_bytes(data[:at] + np.array([1, *res], "<u4").tobytes() + data[at + 12:])
    refuse(lambda: read_table(path), str(path), field, error=TableFormatError)


@pytest.mark.parametrize("value, field", [(np.nan, "non-finite"), (np.inf, "non-finite"), (3e37, "above 1e+07")])
def test_mbsdf_bit_flipped_values_refused(tmp_path, value, field):
    values = np.random.default_rng(1).random((RES[0], RES[0], RES[1], 3))
    values[1, 2, 3, 1] = value
    path = tmp_path / "flip.mbsdf"
    path.write_bytes(mbsdf_bytes(values))
    refuse(lambda: read_table(path), str(path), field, error=TableFormatError)


def test_mbsdf_negative_values_clamped_and_counted(tmp_path):
    values = np.random.default_rng(1).random((RES[0], RES[0], RES[1], 3))
    values[0, 0, 0, 0] = -0.25
    path = tmp_path / "neg.mbsdf"
    path.write_bytes(mbsdf_bytes(values))
    with pytest.warns(UserWarning, match="1 negative values"):
        table = read_table(path)
    assert table.provenance["import"]["negative_values"] == 1 and table.values.min() == 0


@FAST
@given(byte=st.integers(0, len(mbsdf_bytes()) - 1), bit=st.integers(0, 7))
def test_mbsdf_any_bit_flip_is_refused_or_in_range(tmp_path, byte, bit):
    _flipped_is_refused_or_in_range(mbsdf_bytes(), tmp_path / "flip.mbsdf", byte, bit)


@pytest.mark.parametrize("kind", SPECIAL)
@pytest.mark.parametrize("suffix", [".exr", ".binary", ".mbsdf"])
def test_tables_only_from_regular_files(tmp_path, kind, suffix):
    path = special_file(tmp_path, kind, suffix)
    refuse(lambda: read_table(path), str(path), kind, error=TableFormatError)


# --- through the CLI: exit 3, one line, under 300 MB ---------------------------------


def test_cli_table_info_refuses_hostile_tables(good, tmp_path):
    deep = rewrite(good, tmp_path / "deep.exr", attrs={"usdBrdf:axes": _deep(200_000)})
    check_refused(tmp_path, ["table", "info", deep], "deep.exr", "usdBrdf:axes", "nested")
    (tmp_path / "cut.binary").write_bytes(merl_bytes()[:500])
    check_refused(tmp_path, ["table", "info", tmp_path / "cut.binary"], "cut.binary", "header says")
    values = np.random.default_rng(1).random((RES[0], RES[0], RES[1], 3))
    values[0, 1, 2, 0] = np.nan
    (tmp_path / "nan.mbsdf").write_bytes(mbsdf_bytes(values))
    check_refused(tmp_path, ["table", "info", tmp_path / "nan.mbsdf"], "nan.mbsdf", "non-finite")
    fifo = special_file(tmp_path, "a FIFO", ".exr")
    check_refused(tmp_path, ["table", "info", fifo], "special.exr", "a FIFO")


def _zeros_table(path, shape):
    """An incidentOutgoing table of ``shape``, all zeros (RGB and confidence), written to ``path``:
    the most compressible table file there is."""
    from usd_brdf.table.brdf_table import regular_axes

    write_table(BrdfTable("incidentOutgoing", regular_axes("incidentOutgoing", shape),
                          np.zeros(shape + (3,), np.float32), confidence=np.zeros(shape, np.float32)), path)
    return path


def test_a_small_file_of_2_24_values_reads_under_300_mb(tmp_path):
    """All zeros, 2^24 values compress to ~75 KB; blocks of rows go straight into the table."""
    import subprocess
    import sys

    from tests.hostile.util import MEMORY_MB

    shape = (16, 64, 64, 64)
    path = _zeros_table(tmp_path / "zeros.exr", shape)
    assert path.stat().st_size < 1_000_000
    child = ("import sys; from usd_brdf.table.formats import read_table; t = read_table(sys.argv[1]); "
             "print(t.shape, [l.split()[1] for l in open('/proc/self/status') if l.startswith('VmHWM')][0])")
    out = subprocess.run([sys.executable, "-c", child, str(path)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    shape_text, peak_kb = out.stdout.rsplit(" ", 1)
    assert shape_text == "(16, 64, 64, 64)" and int(peak_kb) / 1024 < MEMORY_MB


def test_a_small_file_of_2_26_values_is_a_decompression_bomb_refused_under_300_mb(tmp_path):
    """2^26 values is inside MAX_READ_VALUES, but ~280 KB of zeros decoding to 256 MiB is refused from the
    header (it peaked near 500 MB before); raising --max-values reads it."""
    shape = (16, 64, 64, 256)
    path = _zeros_table(tmp_path / "zeros.exr", shape)
    assert path.stat().st_size < 1_000_000
    line = check_refused(tmp_path, ["table", "info", path], "zeros.exr", "decompression bomb")
    assert "--max-values" in line
    small = (16, 64, 64, 128)       # 2^25 values, 128 MiB: read once the limit is raised
    _zeros_table(path, small)
    refuse(lambda: read_table(path), str(path), "decompression bomb", error=TableFormatError)
    assert read_table(path, max_values=(1 << 26) + 1).shape == small
