"""Hostile raw samples: the ``.npz`` (damaged or encrypted members, dtypes, size claims read
from the .npy headers before decompressing, angles, flags, metadata) and the CSV (cells,
field sizes, header-only files, duplicates and negative values)."""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from usd_brdf.raw import RawError, RawSamples, read_raw_npz, write_raw_npz
from usd_brdf.raw.csv_io import read_raw_csv
from usd_brdf.raw.samples import MAX_SAMPLES
from tests.hostile.util import SPECIAL, check_refused, refuse, special_file

FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
N = 6
META = {"formatVersion": 1, "channels": ["R", "G", "B"], "colorSpace": "ACEScg", "provenance": {}}


def arrays(**change) -> dict:
    rng = np.random.default_rng(3)
    good = dict(theta_i=rng.random(N), phi_i=rng.random(N) * 6, theta_o=rng.random(N), phi_o=rng.random(N) * 6,
                values=rng.random((N, 3)), ids=np.arange(N), flags=np.zeros(N, np.uint32),
                metadata=np.array(json.dumps(META)))
    good.update(change)
    return {k: v for k, v in good.items() if v is not None}


def npz(path, compressed=True, **change):
    buf = io.BytesIO()
    (np.savez_compressed if compressed else np.savez)(buf, **arrays(**change))
    path.write_bytes(buf.getvalue())
    return path


def with_meta(**change) -> np.ndarray:
    return np.array(json.dumps(dict(META, **change)))


NPZ_CASES = [
    (dict(theta_i=np.full(N, 5.0)), "theta_i"),            # 5 rad
    (dict(phi_o=np.full(N, 100.0)), "phi_o"),               # 100 rad
    (dict(theta_o=np.array([0.1, np.inf, 0, 0, 0, 0])), "theta_o"),
    (dict(phi_i=np.array([np.nan, 0, 0, 0, 0, 0])), "phi_i"),
    (dict(theta_i=np.full(N, -0.5)), "theta_i"),
    (dict(flags=np.array([0, 16, 0, 0, 0, 0], np.uint32)), "flags"),
    (dict(flags=np.array([0, 1 << 31, 0, 0, 0, 0], np.uint32)), "flags"),
    (dict(flags=np.array([0, -1, 0, 0, 0, 0], np.int64)), "flags"),
    (dict(ids=np.array([0, 1, 2, 3, 4, 2 ** 64 - 1], np.uint64)), "ids"),
    (dict(ids=np.array([0, 1, 2, 3, 4, 4])), "ids"),
    (dict(sigma=-np.ones((N, 3))), "sigma"),
    (dict(values=np.array(["a"] * N * 3).reshape(N, 3)), "dtype"),
    (dict(values=np.zeros(N, dtype=[("r", "f8"), ("g", "f8"), ("b", "f8")])), "values"),
    (dict(theta_i=np.array(["0.1"] * N)), "theta_i has dtype"),
    (dict(values=np.array([object()] * N, dtype=object)), "pickle"),
    (dict(ids=np.arange(N, dtype=np.float64)), "ids has dtype"),
    (dict(metadata=np.array(5)), "metadata has dtype"),
    (dict(metadata=np.array(["{}", "{}"])), "metadata"),
    (dict(metadata=np.array("[" * 100_000 + "]" * 100_000)), "nested"),
    (dict(metadata=np.array('{"formatVersion": 1' + "0" * 5000 + "}")), "integer of 5001 digits"),
    (dict(metadata=np.array('{"formatVersion": NaN}')), "NaN"),
    (dict(metadata=with_meta(channels=["R" * 100_000, "G", "B"])), "metadata.channels"),
    (dict(metadata=with_meta(channels=[1, 2, 3])), "metadata.channels"),
    (dict(metadata=with_meta(colorSpace="")), "metadata.colorSpace"),
    (dict(metadata=with_meta(channels=["R", "G"])), "values"),
    (dict(values=np.zeros((N, 0))), "values"),
    (dict(phi_o=np.zeros((N, 2))), "phi_o"),
    (dict(flags=None), "missing arrays"),
]


@pytest.mark.parametrize("change, field", NPZ_CASES, ids=[f"{k}-{f}" for c, f in NPZ_CASES for k in [next(iter(c))]])
def test_npz_refused_naming_file_and_field(tmp_path, change, field):
    path = npz(tmp_path / "bad.npz", **change)
    refuse(lambda: read_raw_npz(path), str(path), field, error=RawError)


def test_a_written_file_still_reads(tmp_path):
    s = RawSamples(*(arrays()[k] for k in ("theta_i", "phi_i", "theta_o", "phi_o", "values")))
    write_raw_npz(s, tmp_path / "ok.npz")
    assert len(read_raw_npz(tmp_path / "ok.npz")) == N


def _member_offset(data: bytes, name: str) -> int:
    with zipfile.ZipFile(io.BytesIO(data)) as zf:
        info = zf.getinfo(name)
    return info.header_offset + 30 + len(info.filename.encode()) + len(info.extra)


def test_npz_damaged_member_refused(tmp_path):
    data = bytearray(npz(tmp_path / "ok.npz").read_bytes())
    at = _member_offset(bytes(data), "values.npy")
    data[at + 40] ^= 0x55
    path = tmp_path / "damaged.npz"
    path.write_bytes(bytes(data))
    refuse(lambda: read_raw_npz(path), str(path), "values", error=RawError)


def test_npz_flipped_bit_in_stored_member_caught_by_crc(tmp_path):
    data = bytearray(npz(tmp_path / "ok.npz", compressed=False).read_bytes())
    at = _member_offset(bytes(data), "values.npy")
    data[at + 128 + 9] ^= 0x01  # a value's bit, past the .npy header: only the CRC sees it
    path = tmp_path / "flipped.npz"
    path.write_bytes(bytes(data))
    refuse(lambda: read_raw_npz(path), str(path), "values", "damaged", error=RawError)


def encrypted(path):
    """The zip's members marked encrypted (general-purpose flag bit 0), as a password-protected zip is."""
    data = bytearray(path.read_bytes())
    for sig, flag_at in ((b"PK\x03\x04", 6), (b"PK\x01\x02", 8)):
        at = data.find(sig)
        while at >= 0:
            data[at + flag_at] |= 0x01
            at = data.find(sig, at + 4)
    path.write_bytes(bytes(data))
    return path


def test_npz_encrypted_member_refused(tmp_path):
    path = encrypted(npz(tmp_path / "locked.npz"))
    refuse(lambda: read_raw_npz(path), str(path), "encrypted", error=RawError)


@FAST
@given(cut=st.integers(0, 2000))
def test_npz_truncated_anywhere_refused(tmp_path, cut):
    data = npz(tmp_path / "ok.npz").read_bytes()
    path = tmp_path / "cut.npz"
    path.write_bytes(data[: min(cut, len(data) - 1)])
    refuse(lambda: read_raw_npz(path), str(path), error=RawError)


@FAST
@given(byte=st.integers(0, 10_000), bit=st.integers(0, 7))
def test_npz_any_bit_flip_is_refused_or_valid(tmp_path, byte, bit):
    data = bytearray(npz(tmp_path / "ok.npz").read_bytes())
    data[byte % len(data)] ^= 1 << bit
    path = tmp_path / "flip.npz"
    path.write_bytes(bytes(data))
    try:
        s = read_raw_npz(path)
    except RawError as e:
        assert "\n" not in str(e) and str(path) in str(e)
    else:
        assert np.all(np.isfinite(s.theta_i)) and s.theta_i.max() <= np.pi / 2 + 0.02


def header_only_npz(path, n: int, channels: int = 3) -> None:
    """An npz whose .npy headers declare ``n`` samples over a few bytes of data (a zip bomb's claim)."""
    fmt = np.lib.format
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED) as zf:
        for key, shape, dtype in [("theta_i", (n,), "<f8"), ("phi_i", (n,), "<f8"), ("theta_o", (n,), "<f8"),
                                  ("phi_o", (n,), "<f8"), ("values", (n, channels), "<f8"), ("ids", (n,), "<i8"),
                                  ("flags", (n,), "<u4"), ("metadata", (), "<U200")]:
            buf = io.BytesIO()
            fmt.write_array_header_1_0(buf, {"descr": dtype, "fortran_order": False, "shape": shape})
            zf.writestr(f"{key}.npy", buf.getvalue() + bytes(64))


def test_npz_declaring_16m_samples_refused_before_decompressing(tmp_path):
    path = tmp_path / "claims.npz"
    header_only_npz(path, 16 * 1024 * 1024)
    assert path.stat().st_size < 10_000
    refuse(lambda: read_raw_npz(path), str(path), "16777216 samples", str(MAX_SAMPLES), error=RawError)
    header_only_npz(path, 200_000, channels=1000)
    refuse(lambda: read_raw_npz(path), str(path), "declare", error=RawError)


def test_npz_data_past_its_declared_size_refused(tmp_path):
    buf = io.BytesIO()
    np.save(buf, np.zeros(N))
    blob = buf.getvalue() + bytes(1 << 20)
    path = npz(tmp_path / "long.npz")
    with zipfile.ZipFile(path, "a") as zf:
        zf.writestr("zz.npy", b"")
    data = io.BytesIO()
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(data, "w", zipfile.ZIP_DEFLATED) as dst:
        for name in src.namelist():
            dst.writestr(name, blob if name == "theta_i.npy" else src.read(name))
    path.write_bytes(data.getvalue())
    refuse(lambda: read_raw_npz(path), str(path), "theta_i", "past the size", error=RawError)


# --- CSV ---------------------------------------------------------------------------

HEAD = "theta_i,phi_i,theta_o,phi_o,R,G,B"


def csv_file(tmp_path, text, name="s.csv"):
    path = tmp_path / name
    path.write_bytes(text if isinstance(text, bytes) else text.encode())
    return path


CSV_CASES = [
    (HEAD + ",flags\n10,0,10,0,1,1,1,nan\n", "s.csv:2: flags"),
    (HEAD + ",flags\n10,0,10,0,1,1,1,-1\n", "s.csv:2: flags"),
    (HEAD + ",flags\n10,0,10,0,1,1,1,1e300\n", "s.csv:2: flags"),
    (HEAD + ",flags\n10,0,10,0,1,1,1,16\n", "s.csv:2: flags"),
    (HEAD + ",flags\n10,0,10,0,1,1,1,2.5\n", "s.csv:2: flags"),
    (HEAD + ",flags\n10,0,10,0,1,1,1,inf\n", "s.csv:2: flags"),
    (HEAD + ",id\n10,0,10,0,1,1,1,1.5\n", "s.csv:2: id"),
    (HEAD + ",id\n10,0,10,0,1,1,1,1e300\n", "s.csv:2: id"),
    (HEAD + ",id\n10,0,10,0,1,1,1,nan\n", "s.csv:2: id"),
    (HEAD + "\n10,0,10,0,1,\"" + "x" * 200_000 + "\",1\n", "s.csv:2: not CSV (field larger"),
    (HEAD + "\n", "a header and no samples"),
    (HEAD + "\n\n\n", "a header and no samples"),
    ("", "empty file"),
    (HEAD + "\n10,0,10,0,1,\x001,1\n", "s.csv:2: G"),
    ((HEAD + "\n10,0,10,0,1,1,\xff\n").encode("latin-1"), "not UTF-8"),
    (HEAD + "\nnan,0,10,0,1,1,1\n", "s.csv:2: theta_i"),
    (HEAD + "\n10,inf,10,0,1,1,1\n", "s.csv:2: phi_i"),
    (HEAD + "\n10,0,10,5730,1,1,1\n", "s.csv:2: phi_o"),
    (HEAD + "\n10,0,-1,0,1,1,1\n", "s.csv:2: theta_o"),
    (HEAD + "\n10,0,10,0,1,1,1e999999\n", None),  # inf value: flagged non-finite, not refused
    (HEAD + ",id\n10,0,10,0,1,1,1,3\n20,0,10,0,1,1,1,3\n", "ids"),
    ("R,G,B\n1,1,1\n", "header lacks"),
    ("theta_i,phi_i,theta_o,phi_o," + ",".join(["R"] * 50_000) + "\n", "repeated column"),
]


@pytest.mark.parametrize("text, field", CSV_CASES, ids=[str(f) for _, f in CSV_CASES])
def test_csv_refused_naming_file_line_and_field(tmp_path, text, field):
    path = csv_file(tmp_path, text)
    if field is None:
        assert read_raw_csv(path).flags[0] == 8  # non-finite, never used
        return
    refuse(lambda: read_raw_csv(path), str(path), field, error=RawError)


def test_csv_duplicates_and_negative_values_are_kept_with_a_warning(tmp_path):
    path = csv_file(tmp_path, HEAD + "\n10,0,10,0,1,-0.5,1\n10,0,10,0,1,1,1\n20,0,10,0,1,1,1\n")
    with pytest.warns(UserWarning) as record:
        s = read_raw_csv(path)
    messages = [str(w.message) for w in record]
    assert len(s) == 3
    assert any("1 rows repeat the angles of an earlier row (first at line 3)" in m for m in messages)
    assert any("1 rows hold negative values (first at line 2" in m for m in messages)
    assert all(str(path) in m and "\n" not in m for m in messages)


def test_csv_limits_can_be_raised(tmp_path):
    path = csv_file(tmp_path, HEAD + "\n10,0,10,0,1,1,1\n20,0,10,0,1,1,1\n30,0,10,0,1,1,1\n")
    refuse(lambda: read_raw_csv(path, max_rows=2), str(path), "more than 2 rows", error=RawError)
    refuse(lambda: read_raw_csv(path, max_bytes=20), str(path), "more than the limit of 20", error=RawError)
    assert len(read_raw_csv(path, max_rows=3)) == 3


@FAST
@given(text=st.text(alphabet=st.sampled_from(list("0123456789.,-+eEnaif \n\"x")), max_size=300))
def test_csv_any_body_is_read_or_refused_cleanly(tmp_path, text):
    path = csv_file(tmp_path, HEAD + ",flags,id\n" + text)
    try:
        s = read_raw_csv(path)
    except RawError as e:
        assert "\n" not in str(e) and str(path) in str(e)
    else:
        assert np.all((s.flags & ~np.uint32(15)) == 0)
        assert np.all(np.isfinite(s.theta_i)) and np.all((s.phi_o >= 0) & (s.phi_o < 2 * np.pi))


@pytest.mark.parametrize("kind", SPECIAL)
def test_raw_only_from_regular_files(tmp_path, kind):
    csv_path = special_file(tmp_path, kind, ".csv")
    refuse(lambda: read_raw_csv(csv_path), str(csv_path), kind, error=RawError)
    npz_path = special_file(tmp_path / "other" if (tmp_path / "other").mkdir() is None else tmp_path, kind, ".npz")
    refuse(lambda: read_raw_npz(npz_path), str(npz_path), kind, error=RawError)


# --- through the CLI -----------------------------------------------------------------


def test_cli_refuses_hostile_raw_files(tmp_path):
    out = tmp_path / "o.npz"
    check_refused(tmp_path, ["raw", "info", encrypted(npz(tmp_path / "locked.npz"))], "locked.npz", "encrypted")
    header_only_npz(tmp_path / "claims.npz", 16 * 1024 * 1024)
    check_refused(tmp_path, ["raw", "info", tmp_path / "claims.npz"], "claims.npz", "16777216 samples")
    check_refused(tmp_path, ["clean", npz(tmp_path / "far.npz", theta_i=np.full(N, 5.0)), "--out", out],
                  "far.npz", "theta_i")
    fifo = special_file(tmp_path, "a FIFO", ".csv")
    check_refused(tmp_path, ["raw", "import", fifo, "--out", out], "special.csv", "a FIFO")
    zero = tmp_path / "zero.csv"
    zero.symlink_to("/dev/zero")
    check_refused(tmp_path, ["raw", "import", zero, "--out", out], "zero.csv", "a character device")
    wide = csv_file(tmp_path, HEAD + "\n10,0,10,0,1,\"" + "x" * 200_000 + "\",1\n", "wide.csv")
    check_refused(tmp_path, ["raw", "import", wide, "--out", out], "wide.csv:2", "field larger")
    flags = csv_file(tmp_path, HEAD + ",flags\n10,0,10,0,1,1,1,-3\n", "flags.csv")
    check_refused(tmp_path, ["raw", "import", flags, "--out", out], "flags.csv:2", "flags")
    assert not out.exists()


def real_16m_npz(path, n: int = 16 * 1024 * 1024) -> None:
    """A genuine compressed npz of ``n`` zero samples (about 1.1 MB on disk), written in chunks."""
    fmt = np.lib.format
    chunk = bytes(1 << 23)
    with zipfile.ZipFile(path, "w", zipfile.ZIP_DEFLATED, compresslevel=9) as zf:
        for key, shape, dtype in [("theta_i", (n,), "<f8"), ("phi_i", (n,), "<f8"), ("theta_o", (n,), "<f8"),
                                  ("phi_o", (n,), "<f8"), ("values", (n, 3), "<f8"), ("ids", (n,), "<i8"),
                                  ("flags", (n,), "<u4")]:
            with zf.open(f"{key}.npy", "w", force_zip64=True) as f:
                fmt.write_array_header_1_0(f, {"descr": dtype, "fortran_order": False, "shape": shape})
                left = int(np.prod(shape)) * np.dtype(dtype).itemsize
                while left:
                    f.write(chunk[:min(left, len(chunk))])
                    left -= min(left, len(chunk))
        zf.writestr("metadata.npy", _npy(np.array(json.dumps(META))))


def _npy(a: np.ndarray) -> bytes:
    buf = io.BytesIO()
    np.save(buf, a)
    return buf.getvalue()


def test_a_genuine_compressed_npz_of_16m_samples_is_refused_from_its_headers(tmp_path):
    path = tmp_path / "sixteen.npz"
    real_16m_npz(path)
    assert path.stat().st_size < 2_000_000
    check_refused(tmp_path, ["raw", "info", path], "sixteen.npz", "16777216 samples", str(MAX_SAMPLES))


@pytest.mark.parametrize("name, kind", [("assets/tables/carpaint_red.mbsdf", "table info"),
                                        ("assets/shot/shot.usda", "validate"),
                                        ("assets/shot/plate.png", "PNG"),
                                        ("assets/hdri/courtyard.exr", "table info")])
def test_a_file_of_another_kind_given_as_raw_data_is_named(name, kind):
    """`raw info table.exr` said "not a zip file"; it now says what the file is and which command reads it."""
    from tests.conftest import REPO

    path = REPO / name
    message = refuse(lambda: read_raw_npz(path), str(path), "not a raw-sample .npz file", kind, error=RawError)
    assert "zip" not in message
