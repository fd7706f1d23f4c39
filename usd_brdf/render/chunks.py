"""The samples of a render cut into fixed chunks, and the merge of the chunks' partial renders.

The ``spp`` samples of every pixel are cut into chunks of ``CHUNK_SPP`` (the last may
be shorter); a chunk's partial render is the per-pixel sum of radiance over its
samples, and the image is the sum of the partial renders in chunk order divided by
``spp``. The chunks do not depend on who renders them (threads in :mod:`.render`,
Dask workers in :mod:`.distributed`), so a seed gives one image, bit for bit,
whatever the number of workers.
"""

from __future__ import annotations

import numpy as np

CHUNK_SPP = 4


def chunks(spp: int, chunk_spp: int = CHUNK_SPP) -> list[tuple[int, int]]:
    """Sample ranges ``[start, stop)`` covering ``0..spp`` in order."""
    return [(s, min(s + chunk_spp, spp)) for s in range(0, spp, chunk_spp)]


def merge(chunk_sums: list[np.ndarray], spp: int) -> np.ndarray:
    """The image (float32, the mean over ``spp`` samples) from per-chunk pixel sums, added in chunk order."""
    total = np.zeros_like(chunk_sums[0])
    for part in chunk_sums:
        total += part
    return (total / spp).astype(np.float32)
