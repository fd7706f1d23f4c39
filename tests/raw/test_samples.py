"""RawSamples and its .npz file: round trip, flags, and a checked reader."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

from usd_brdf.raw import Flag, RawError, RawSamples, read_raw_npz, write_raw_npz


def samples(n=6):
    rng = np.random.default_rng(0)
    return RawSamples(rng.random(n), rng.random(n), rng.random(n), rng.random(n), rng.random((n, 3)),
                      sigma=rng.random((n, 3)) * 0.01, ids=np.arange(n) * 3, provenance={"material": "silk"})


def test_round_trip(tmp_path):
    s = samples()
    write_raw_npz(s, tmp_path / "r.npz")
    r = read_raw_npz(tmp_path / "r.npz")
    for k in ("theta_i", "phi_i", "theta_o", "phi_o", "values", "sigma", "ids", "flags"):
        assert np.array_equal(getattr(s, k), getattr(r, k)), k
    assert r.provenance == {"material": "silk"} and r.channels == ("R", "G", "B")


def test_non_finite_values_are_always_flagged():
    v = np.ones((3, 3))
    v[1, 2] = np.nan
    v[2, 0] = np.inf
    s = RawSamples(np.zeros(3), np.zeros(3), np.zeros(3), np.zeros(3), v)
    assert list(s.flags & Flag.NON_FINITE) == [0, 8, 8]
    again = s.with_flags(np.zeros(3))  # flags can be rewritten, NON_FINITE cannot be cleared
    assert list(again.flags & Flag.NON_FINITE) == [0, 8, 8]


def test_validation():
    with pytest.raises(RawError, match="phi_i: expected 3 samples"):
        RawSamples(np.zeros(3), np.zeros(2), np.zeros(3), np.zeros(3), np.ones((3, 3)))
    with pytest.raises(RawError, match="unique"):
        RawSamples(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.ones((2, 3)), ids=[1, 1])
    with pytest.raises(RawError, match="channels"):
        RawSamples(np.zeros(2), np.zeros(2), np.zeros(2), np.zeros(2), np.ones((2, 2)))


def test_reader_rejects_bad_files(tmp_path):
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(RawError, match="junk.npz: not a readable .npz"):
        read_raw_npz(tmp_path / "junk.npz")
    with pytest.raises(RawError, match="no such file"):
        read_raw_npz(tmp_path / "none.npz")
    s = samples()
    good = dict(theta_i=s.theta_i, phi_i=s.phi_i, theta_o=s.theta_o, phi_o=s.phi_o, values=s.values,
                ids=s.ids, flags=s.flags)
    meta = {"formatVersion": 1, "channels": ["R", "G", "B"], "colorSpace": "ACEScg", "provenance": {}}
    for change, match in [
        (dict(metadata=np.array(json.dumps(dict(meta, formatVersion=9)))), "formatVersion expected 1, found 9"),
        (dict(metadata=np.array("{bad")), "metadata is not valid JSON"),
        (dict(metadata=np.array(json.dumps(meta)), phi_o=s.phi_o[:3]), "array phi_o has shape"),
        (dict(metadata=np.array(json.dumps(meta)), values=np.array([object()] * 6, dtype=object)), "cannot be read without pickle"),
    ]:
        buf = io.BytesIO()
        np.savez(buf, **dict(good, **change))
        (tmp_path / "bad.npz").write_bytes(buf.getvalue())
        with pytest.raises(RawError, match=match):
            read_raw_npz(tmp_path / "bad.npz")
