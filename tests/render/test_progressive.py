"""The running sum of a render's chunks: in any arrival order (Dask) and across a save and
load of the resume state, the finished image is bit-identical to the in-order merge."""

from __future__ import annotations

import numpy as np
import pytest

from usd_brdf.render.chunks import chunks, merge
from usd_brdf.render.progressive import Accumulation, ResumeError, identity, load_partial, save_partial
from usd_brdf.render.tracer import RenderSettings


def _parts(spp: int, shape=(6, 5, 3), seed: int = 0) -> list[np.ndarray]:
    """Chunk sums with wildly different magnitudes, so the order of additions shows in the bits."""
    rng = np.random.default_rng(seed)
    return [rng.random(shape) * 10.0 ** rng.integers(-6, 6) * (hi - lo) for lo, hi in chunks(spp)]


def test_any_arrival_order_gives_the_in_order_merge():
    spp = 30                                            # 8 chunks, the last of 2 samples
    parts = _parts(spp)
    expected = merge(parts, spp)
    for seed in range(5):
        acc = Accumulation(spp)
        order = np.random.default_rng(seed).permutation(len(parts))
        for i, k in enumerate(order):
            acc.add(int(k), parts[k])
            assert acc.spp_done == sum(chunks(spp)[j][1] - chunks(spp)[j][0] for j in order[:i + 1])
        assert acc.complete and acc.missing() == []
        assert np.array_equal(acc.image(), expected)
        assert acc.image().tobytes() == expected.tobytes()


def test_a_chunk_cannot_be_added_twice():
    acc = Accumulation(8)
    part = _parts(8)[0]
    acc.add(0, part)
    with pytest.raises(ValueError):
        acc.add(0, part)


def test_saved_and_loaded_state_continues_bit_identically(tmp_path):
    spp = 24
    parts = _parts(spp, seed=3)
    settings = RenderSettings(5, 6, spp, seed=2)
    ident = identity("digest", settings, working_space="ACEScg", ocio="ocio://x")
    acc = Accumulation(spp)
    for k in (0, 1, 3):                                  # chunk 3 arrived before chunk 2
        acc.add(k, parts[k])
    out = tmp_path / "partial.exr"
    save_partial(out, acc, ident, {"usdBrdf:seed": 2})
    loaded = load_partial(out, ident)
    assert loaded.next_chunk == 2 and sorted(loaded.pending) == [3] and loaded.missing() == [2, 4, 5]
    for k in loaded.missing():
        loaded.add(k, parts[k])
    assert loaded.image().tobytes() == merge(parts, spp).tobytes()
    other = identity("digest", RenderSettings(5, 6, spp, seed=3), working_space="ACEScg", ocio="ocio://x")
    with pytest.raises(ResumeError, match="settings.seed 2 != 3"):
        load_partial(out, other)
    # threads and batch size do not change the image: a resume may change them
    same = identity("digest", RenderSettings(5, 6, spp, seed=2, threads=7, batch_paths=99), working_space="ACEScg",
                    ocio="ocio://x")
    assert load_partial(out, same).next_chunk == 2
