"""MERL .binary and MDL .mbsdf: conventions, real files, exact round trips, hostile headers."""

from __future__ import annotations

import tracemalloc
import warnings

import numpy as np
import pytest

from usd_brdf.errors import TableFormatError
from usd_brdf.frames import from_half_diff, spherical_to_direction
from usd_brdf.models import get_model
from usd_brdf.table import BrdfTable
from usd_brdf.table.formats import read_table, write_table
from usd_brdf.table.formats.mbsdf import MAGIC, mbsdf_axes
from usd_brdf.table.formats.merl import SCALE, merl_axes
from tests.table.test_exr import assert_tables_equal

PEAK_MEMORY_LIMIT = 100 * 2**20  # bytes, the bound for hostile headers


def merl_bytes(planes: np.ndarray) -> bytes:
    return np.array(planes.shape[1:], "<i4").tobytes() + planes.astype("<f8").tobytes()


# --- MERL --------------------------------------------------------------------------


def merl_reference_index(wi: np.ndarray, wo: np.ndarray) -> tuple[int, int, int]:
    """MERL's own lookup (BRDFRead.cpp, Matusik 2003), transcribed independently."""
    h = (wi + wo) / np.linalg.norm(wi + wo)
    theta_h, phi_h = np.arccos(h[2]), np.arctan2(h[1], h[0])

    def rot(v, axis, a):
        c, s = np.cos(a), np.sin(a)
        x, y, z = v
        if axis == "z":
            return np.array([c * x - s * y, s * x + c * y, z])
        return np.array([c * x + s * z, y, -s * x + c * z])

    d = rot(rot(wi, "z", -phi_h), "y", -theta_h)
    theta_d, phi_d = np.arccos(np.clip(d[2], -1, 1)), np.arctan2(d[1], d[0])
    th_deg = theta_h / (np.pi / 2) * 90
    ih = 0 if theta_h <= 0 else min(int(np.sqrt(th_deg * 90)), 89)
    idd = min(max(int(theta_d / (np.pi / 2) * 90), 0), 89)
    if phi_d < 0:
        phi_d += np.pi
    ip = min(max(int(phi_d / np.pi * 180), 0), 179)
    return ih, idd, ip


def test_merl_nodes_follow_merls_own_index_functions(tmp_path, rng):
    planes = rng.random((3, 90, 90, 180)) * 100
    (tmp_path / "m.binary").write_bytes(merl_bytes(planes))
    table = read_table(tmp_path / "m.binary")
    assert table.parameterization == "halfDifferenceIsotropic" and table.confidence is None
    th, td, pd = (a.values for a in table.axes)
    for _ in range(200):
        # kd >= 1: at theta_d = 0 the difference vector is the pole and phi_d is undefined
        kh, kd, kp = rng.integers(1, 89), rng.integers(1, 89), rng.integers(0, 179)
        # a hair inside the node, so MERL's floor lands on the same cell
        wi, wo = from_half_diff(th[kh] + 1e-9, rng.uniform(0, 2 * np.pi), td[kd] + 1e-9, pd[kp] + 1e-9)
        if wi[2] <= 0 or wo[2] <= 0:
            continue
        assert merl_reference_index(wi, wo) == (kh, kd, kp)
        expected = planes[:, kh, kd, kp] * SCALE
        assert np.allclose(table.eval(wi, wo)[0], expected, rtol=1e-5)


def test_merl_invalid_samples_and_exact_round_trip(tmp_path, rng):
    planes = rng.random((3, 12, 10, 16)) * 1500
    planes[:, 11, 9, :] = -1.0  # invalid
    (tmp_path / "m.binary").write_bytes(merl_bytes(planes))
    table = read_table(tmp_path / "m.binary")
    assert table.provenance["import"]["invalid_samples"] == 16
    assert np.all(table.confidence[11, 9] == 0) and np.all(table.values[11, 9] == 0)
    assert table.axes == merl_axes((12, 10, 16))
    write_table(table, tmp_path / "again.binary")
    assert_tables_equal(table, read_table(tmp_path / "again.binary"))
    assert (tmp_path / "again.binary").read_bytes()[:12] == (tmp_path / "m.binary").read_bytes()[:12]


def test_merl_write_resamples_other_grids(tmp_path, rng):
    model = get_model("ggx")
    src = BrdfTable.from_model(model, "incidentOutgoingIsotropic", (45, 45, 90))
    write_table(src, tmp_path / "g.binary")
    back = read_table(tmp_path / "g.binary")
    assert back.shape == (90, 90, 180)
    wi = spherical_to_direction(np.radians(40), 0.0)
    wo = spherical_to_direction(np.radians(40), np.radians(150))
    assert np.allclose(back.eval(wi, wo), model.eval(wi, wo), rtol=0.05)


@pytest.mark.parametrize("header, size, match", [
    ((90, 90, 180), 12 + 1000, r"header says 90x90x180 samples \(34992012 bytes\), file has 1012 bytes"),
    ((4096, 4096, 4096), 4096, "file has 4096 bytes"),
    ((90, -1, 180), 1000, "outside"),
    ((2**31 - 1, 1, 1), 1000, "outside"),
])
def test_merl_hostile_headers_rejected_without_allocating(header, size, match, tmp_path):
    path = tmp_path / "evil.binary"
    path.write_bytes(np.array(header, "<i4").tobytes() + bytes(size - 12))
    tracemalloc.start()
    with pytest.raises(TableFormatError, match=match):
        read_table(path)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert peak < PEAK_MEMORY_LIMIT


def test_merl_short_file(tmp_path):
    (tmp_path / "s.binary").write_bytes(b"\x01\x00")
    with pytest.raises(TableFormatError, match="too short"):
        read_table(tmp_path / "s.binary")


# --- MDL mbsdf ---------------------------------------------------------------------


def test_real_mbsdf_files_import_with_their_defects_reported(mbsdf_files):
    for path in mbsdf_files:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            table = read_table(path)
        report = table.provenance["import"]
        assert table.shape == (45, 45, 90) and table.channels == ("R", "G", "B")
        assert report["negative_values"] > 0 and report["min_value"] < 0
        assert any("negative values" in str(w.message) for w in caught)
        assert table.values.min() >= 0
        assert report["node_reciprocity_error"] > 0.1   # real data: not reciprocal
        assert table.reciprocity_error() > 0.1
        # The specular peak sits at theta_i ~ theta_o (within a bin) and delta_phi -> pi.
        for i in range(5, 30, 4):
            row = table.values[i, :, :, :].sum(axis=-1)
            j, k = np.unravel_index(np.argmax(row), row.shape)
            assert abs(int(j) - i) <= 1 and k >= 88, (path.name, i, j, k)


def test_real_mbsdf_is_smooth_along_delta_phi(mbsdf_files):
    table = read_table(mbsdf_files[0])
    v = table.values[10, 10, :60, :].sum(axis=-1)  # away from the peak
    jumps = np.abs(np.diff(v)) / np.maximum(v[1:], 1e-6)
    assert np.median(jumps) < 0.05


def test_mbsdf_round_trip_is_exact(mbsdf_files, tmp_path):
    table = read_table(mbsdf_files[0])
    write_table(table, tmp_path / "c.mbsdf")
    assert_tables_equal(table, read_table(tmp_path / "c.mbsdf"))
    write_table(table, tmp_path / "c.exr")
    assert_tables_equal(table, read_table(tmp_path / "c.exr"))


def _mbsdf(blocks, keys=b"") -> bytes:
    out = MAGIC + b"\n" + keys
    for name, kind, rt, rp, data in blocks:
        out += name + b"=\n" + np.array([kind, rt, rp], "<u4").tobytes() + data
    return out


def test_mbsdf_transmission_block_is_skipped_and_recorded(tmp_path, rng):
    refl = rng.random((4, 4, 6, 3)).astype("<f4")
    trans = rng.random((4, 4, 6)).astype("<f4")
    (tmp_path / "rt.mbsdf").write_bytes(_mbsdf(
        [(b"MBSDF_DATA_REFLECTION", 1, 4, 6, refl.tobytes()),
         (b"MBSDF_DATA_TRANSMISSION", 0, 4, 6, trans.tobytes())],
        keys=b'author="lab"\n'))
    table = read_table(tmp_path / "rt.mbsdf")
    assert np.array_equal(table.values, refl)
    assert table.axes == mbsdf_axes(4, 6)
    assert table.provenance["import"]["skipped_blocks"] == ["MBSDF_DATA_TRANSMISSION"]
    assert table.provenance["header"] == {"author": "lab"}


def test_mbsdf_scalar_block(tmp_path):
    data = np.full((3, 3, 5), 0.25, "<f4")
    (tmp_path / "s.mbsdf").write_bytes(_mbsdf([(b"MBSDF_DATA", 0, 3, 5, data.tobytes())]))
    table = read_table(tmp_path / "s.mbsdf")
    assert table.channels == ("Y",) and np.all(table.values == 0.25)


@pytest.mark.parametrize("content, match", [
    (b"NVIDIA ARC MBSDF V2\nMBSDF_DATA=\n", "not an mbsdf file"),
    (MAGIC + b"\nno equals sign here\n", "is not key"),
    (_mbsdf([(b"MBSDF_DATA", 7, 4, 4, b"")]), "type expected 0 .scalar. or 1 .RGB., found 7"),
    (_mbsdf([(b"MBSDF_DATA", 1, 4096, 4096, bytes(64))]),
     r"header says 4096x4096x4096x3 values \(824633720832 bytes\), the file holds 64 bytes"),
    (_mbsdf([(b"MBSDF_DATA", 1, 0, 4, b"")]), "resolution 0x4 outside"),
    (_mbsdf([(b"MBSDF_DATA", 1, 2, 2, np.zeros(24, "<f4").tobytes())]) + b"junk\n", "expected an MBSDF_DATA"),
    (_mbsdf([(b"MBSDF_DATA", 1, 2, 2, np.full(24, np.nan, "<f4").tobytes())]), "non-finite"),
    (_mbsdf([(b"MBSDF_DATA_TRANSMISSION", 0, 2, 2, np.zeros(8, "<f4").tobytes())]), "no reflection block"),
])
def test_mbsdf_malformed_files(content, match, tmp_path):
    path = tmp_path / "bad.mbsdf"
    path.write_bytes(content)
    tracemalloc.start()
    with pytest.raises(TableFormatError, match=match) as e:
        read_table(path)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    assert str(path) in str(e.value)
    assert peak < PEAK_MEMORY_LIMIT


def test_unknown_format_lists_the_known_ones(tmp_path):
    with pytest.raises(TableFormatError, match=r"unknown table extension '.brdf'; known: .exr"):
        read_table(tmp_path / "x.brdf")
    with pytest.raises(TableFormatError, match="no such file"):
        read_table(tmp_path / "missing.exr")
