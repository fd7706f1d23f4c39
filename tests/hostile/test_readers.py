"""The shared bounded readers: regular files only, byte limits, JSON depth without recursion."""

from __future__ import annotations

import json
import os
import threading

import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from usd_brdf.errors import UsdBrdfError
from usd_brdf.readers import json_depth, loads_json, read_regular_bytes, read_regular_text
from tests.hostile.util import SPECIAL, refuse, special_file

JSON = st.recursive(st.none() | st.booleans() | st.integers() | st.floats(allow_nan=False, allow_infinity=False) | st.text(max_size=6),
                    lambda c: st.lists(c, max_size=4) | st.dictionaries(st.text(max_size=4), c, max_size=4),
                    max_leaves=40)


def depth(v) -> int:
    if isinstance(v, list):
        return 1 + max((depth(x) for x in v), default=0)
    if isinstance(v, dict):
        return 1 + max((depth(x) for x in v.values()), default=0)
    return 0


@settings(max_examples=200, deadline=None)
@given(doc=JSON, chunk=st.integers(1, 64))
def test_json_depth_matches_the_structure_at_any_chunk_size(doc, chunk):
    text = json.dumps(doc)
    assert json_depth(text, chunk=chunk) == depth(doc)
    assert loads_json(text, "x", UsdBrdfError) == json.loads(text)


def test_deep_json_is_refused_without_recursion():
    refuse(lambda: loads_json("[" * 1_000_000 + "]" * 1_000_000, "deep.json", UsdBrdfError), "deep.json", "nested")
    refuse(lambda: loads_json('{"a": ' * 100_000 + "1" + "}" * 100_000, "deep.json", UsdBrdfError), "nested")


@pytest.mark.parametrize("kind", SPECIAL)
def test_special_files_are_refused_without_blocking(tmp_path, kind):
    path = special_file(tmp_path, kind)
    done = []
    worker = threading.Thread(target=lambda: done.append(
        refuse(lambda: read_regular_bytes(path, "input", UsdBrdfError), str(path), kind)), daemon=True)
    worker.start()
    worker.join(30)
    assert done, f"reading {kind} blocked"


def test_a_fifo_with_a_writer_is_still_refused(tmp_path):
    path = special_file(tmp_path, "a FIFO")
    fd = os.open(path, os.O_RDWR | os.O_NONBLOCK)  # a writer holding it open
    try:
        refuse(lambda: read_regular_text(path, "input", UsdBrdfError), "a FIFO")
    finally:
        os.close(fd)


def test_byte_limits_and_missing_files(tmp_path):
    path = tmp_path / "f.txt"
    path.write_bytes(b"x" * 1000)
    refuse(lambda: read_regular_bytes(path, "input", UsdBrdfError, limit_bytes=999), "1000 bytes", "limit of 999")
    assert len(read_regular_bytes(path, "input", UsdBrdfError, limit_bytes=1000)) == 1000
    refuse(lambda: read_regular_text(tmp_path / "none", "input", UsdBrdfError), "no such file")
    path.write_bytes(b"ok \xff")
    refuse(lambda: read_regular_text(path, "input", UsdBrdfError), "not UTF-8", "byte 3")
