"""The edit list: order, include/exclude semantics, validation, and `usd-brdf clean`."""

from __future__ import annotations

import json

import numpy as np
import pytest

from usd_brdf.cli import EXIT_BAD_INPUT, EXIT_OK, main
from usd_brdf.edit.edits import EditError, EditList, apply_edits, read_edits, write_edits
from usd_brdf.raw import Flag, RawSamples, read_raw_npz, write_raw_npz


def run_with_spikes():
    theta = np.radians(np.arange(0, 80, 2.5))
    n = len(theta)
    values = np.tile((0.2 + np.cos(theta))[:, None], (1, 3))
    values[[7, 21]] *= 6.0
    return RawSamples(np.full(n, 0.5), np.zeros(n), theta, np.full(n, np.pi), values, ids=np.arange(n) + 100)


def test_operations_apply_in_order_and_never_touch_values():
    raw = run_with_spikes()
    edits = EditList().add_auto().add("exclude", "holder in view", ids=[103, 104]).add("include", "real glint", ids=[107])
    out = apply_edits(raw, edits)
    auto = out.flags & Flag.AUTO_OUTLIER
    assert list(np.flatnonzero(auto)) == [21]            # 107 (row 7) was included back by hand
    assert list(np.flatnonzero(out.flags & Flag.MANUAL_EXCLUDED)) == [3, 4]
    assert np.array_equal(out.values, raw.values) and len(out) == len(raw)
    assert out.provenance["edits"]["digest"] == edits.digest()


def test_reapplying_starts_from_the_raw_flags():
    raw = run_with_spikes()
    once = apply_edits(raw, EditList().add_auto())
    again = apply_edits(once, EditList().add("exclude", "x", ids=[100]))
    assert not np.any(again.flags & Flag.AUTO_OUTLIER)  # the new list has no auto step


def test_unknown_ids_and_bad_files(tmp_path):
    raw = run_with_spikes()
    with pytest.raises(EditError, match=r"operations\[0\] \(exclude\): ids \[5\] not in the samples"):
        apply_edits(raw, EditList().add("exclude", "x", ids=[5]))
    good = EditList().add("exclude", "x", ids=[101])
    write_edits(good, tmp_path / "e.json")
    assert read_edits(tmp_path / "e.json").operations == good.operations
    for doc, match in [({"formatVersion": 2, "operations": []}, "formatVersion expected 1, found 2"),
                       ({"formatVersion": 1, "operations": [{"op": "delete"}]}, "op must be one of"),
                       ({"formatVersion": 1, "operations": [{"op": "exclude", "ids": ["a"], "author": "a",
                                                             "time": "t", "reason": "r"}]}, "list of integers"),
                       ({"formatVersion": 1, "operations": [{"op": "auto-outliers", "method": "magic",
                                                             "author": "a", "time": "t", "reason": "r"}]}, "method")]:
        (tmp_path / "bad.json").write_text(json.dumps(doc))
        with pytest.raises(EditError, match=match):
            read_edits(tmp_path / "bad.json")
    (tmp_path / "broken.json").write_text("{")
    with pytest.raises(EditError, match="broken.json:1: not valid JSON"):
        read_edits(tmp_path / "broken.json")


def test_clean_cli_writes_output_and_edits_beside_it(tmp_path, capsys):
    write_raw_npz(run_with_spikes(), tmp_path / "raw.npz")
    write_edits(EditList().add("exclude", "holder", ids=[110]), tmp_path / "manual.json")
    code = main(["clean", str(tmp_path / "raw.npz"), "--out", str(tmp_path / "clean.npz"),
                 "--edits", str(tmp_path / "manual.json")])
    assert code == EXIT_OK
    out = read_raw_npz(tmp_path / "clean.npz")
    used = read_edits(tmp_path / "clean.edits.json")
    assert [o["op"] for o in used.operations] == ["auto-outliers", "exclude"]
    assert set(np.flatnonzero(out.flags & Flag.AUTO_OUTLIER)) == {7, 21}
    assert list(np.flatnonzero(out.flags & Flag.MANUAL_EXCLUDED)) == [10]
    assert "2 automatic outliers, 1 excluded by hand" in capsys.readouterr().out
    assert main(["clean", str(tmp_path / "none.npz"), "--out", str(tmp_path / "x.npz")]) == EXIT_BAD_INPUT
    assert not (tmp_path / "x.npz").exists()
