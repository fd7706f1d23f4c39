"""Progressive, interruptible and resumable renders: the running sum of a render's chunks.

A render is the sum of its chunks' per-pixel radiance sums (:mod:`.chunks`), added in
chunk order, divided by ``spp``. :class:`Accumulation` holds that sum as it grows:
the float64 sum of the chunks ``0 .. next_chunk - 1`` (added in order), plus chunks
that finished out of order (Dask workers) kept aside until their turn. Continuing
an accumulation adds the remaining chunks in the same order, so a render that was
interrupted and resumed is bit-identical to one that never stopped.

An interrupted render leaves two files beside each other (:func:`save_partial`):

- the EXR at ``--out``: a valid image (the mean over the samples done so far), its
  ``usdBrdf:spp`` the samples done and ``usdBrdf:partial`` a JSON string
  ``{"spp_done", "spp_target", "chunks_done", "state", "state_sha256"}``;
- the state ``OUT.resume-HASH.npz`` (:func:`state_path`, HASH the start of its
  sha256, so a save never overwrites the state the EXR on disk names): the float64 sums, the chunk
  indices they hold and the render's identity (:func:`identity`: scene digest,
  every render setting that changes the image (frame, spp, seed, depth, sampler, ...),
  camera, models, render context, working space, OCIO config, chunk size, usd_brdf
  version), written atomically before the EXR that names it and its sha256; older
  states are removed after. A kill at any point leaves a consistent pair.

:func:`load_partial` reads them back for ``render --resume`` and refuses (one line)
a state whose identity differs from the render asked for. :class:`StopOnSignals`
turns SIGINT and SIGTERM into a ``threading.Event`` the render loop polls between
batches, so Ctrl-C stops at a clean point instead of raising inside a worker thread.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
import signal
import threading
from dataclasses import asdict, dataclass, field
from pathlib import Path

import numpy as np

from ..errors import UsdBrdfError
from .chunks import chunks

STATE_INFIX = ".resume-"
#: RenderSettings fields that do not change a bit of the image (so a resume may change them).
IMAGE_INDEPENDENT = ("threads", "batch_paths")
STATE_FORMAT = 1


class ResumeError(UsdBrdfError):
    """A partial render cannot be resumed as asked (missing, damaged, or another render's)."""


@dataclass
class Accumulation:
    """The chunk sums of a render of ``spp`` samples per pixel, ``(H, W, 3)`` float64 each.

    ``total`` is the sum of chunks ``0 .. next_chunk - 1`` added in chunk order (None
    before the first); ``pending`` maps chunk index to the sum of a chunk that finished
    ahead of its turn.
    """

    spp: int
    total: np.ndarray | None = None
    next_chunk: int = 0
    pending: dict = field(default_factory=dict)

    @property
    def ranges(self) -> list[tuple[int, int]]:
        return chunks(self.spp)

    def missing(self) -> list[int]:
        """Indices of the chunks still to render, in order."""
        return [k for k in range(self.next_chunk, len(self.ranges)) if k not in self.pending]

    def add(self, k: int, part: np.ndarray) -> None:
        """Chunk ``k``'s sums; folded into ``total`` in chunk order as soon as its turn comes."""
        if k < self.next_chunk or k in self.pending:
            raise ValueError(f"chunk {k} added twice")
        self.pending[k] = np.asarray(part, dtype=np.float64)
        while self.next_chunk in self.pending:
            part = self.pending.pop(self.next_chunk)
            # zeros + part would be part exactly: start from a copy, as chunks.merge does
            self.total = part.copy() if self.total is None else self.total + part
            self.next_chunk += 1

    @property
    def complete(self) -> bool:
        return self.next_chunk == len(self.ranges)

    @property
    def spp_done(self) -> int:
        ranges = self.ranges
        done = list(range(self.next_chunk)) + sorted(self.pending)
        return sum(ranges[k][1] - ranges[k][0] for k in done)

    def image(self) -> np.ndarray:
        """The mean radiance (H, W, 3) float32 over the samples done (all of them when complete:
        bit-identical to :func:`.chunks.merge` of the same chunks)."""
        if self.total is None and not self.pending:
            raise ValueError("no chunk rendered yet")
        if self.complete:
            return (self.total / self.spp).astype(np.float32)
        total = self.total.copy() if self.total is not None else 0.0
        for k in sorted(self.pending):
            total = total + self.pending[k]
        return (total / self.spp_done).astype(np.float32)


def identity(scene_digest: str, settings, camera=None, overrides=None, render_context: str = "usdBrdf",
             working_space: str = "", ocio: str = "") -> dict:
    """What must match for a partial render to be continued: everything the image depends
    on (every setting but :data:`IMAGE_INDEPENDENT`; workers do not count either)."""
    from .. import __version__
    from .chunks import CHUNK_SPP
    from .environment import DOME_SAMPLING

    return {
        "scene_digest": scene_digest,
        "settings": {k: v for k, v in asdict(settings).items() if k not in IMAGE_INDEPENDENT},
        "camera": camera,
        "models": {str(k): repr(v) for k, v in sorted((overrides or {}).items())},
        "render_context": render_context,
        "working_space": working_space,
        "ocio": ocio,
        "chunk_spp": CHUNK_SPP,
        "dome_sampling": DOME_SAMPLING,
        "usd_brdf": __version__,
    }


def state_path(out: str | os.PathLike, sha256: str) -> Path:
    """The resume state of content ``sha256`` beside the EXR ``out``: ``OUT.resume-HASH.npz``."""
    out = Path(out)
    return out.with_name(f"{out.name}{STATE_INFIX}{sha256[:16]}.npz")


def state_files(out: str | os.PathLike) -> list[Path]:
    """Every resume state beside ``out`` (one, but for a save cut short by a kill)."""
    import glob

    out = Path(out)
    return sorted(Path(p) for p in glob.glob(glob.escape(str(out)) + STATE_INFIX + "*.npz"))


def _state_bytes(acc: Accumulation, ident: dict) -> bytes:
    arrays = {"total": acc.total if acc.total is not None else np.zeros((0,)),
              "pending_index": np.array(sorted(acc.pending), dtype=np.int64)}
    for k in sorted(acc.pending):
        arrays[f"pending_{k}"] = acc.pending[k]
    meta = {"format": STATE_FORMAT, "identity": ident, "spp": acc.spp, "next_chunk": acc.next_chunk}
    buf = io.BytesIO()
    np.savez(buf, meta=np.frombuffer(json.dumps(meta, sort_keys=True).encode(), dtype=np.uint8), **arrays)
    return buf.getvalue()


def save_partial(out: str | os.PathLike, acc: Accumulation, ident: dict, metadata: dict) -> Path:
    """Write the resume state, then the partial EXR naming it (both atomically); returns the state's path."""
    from ..atomic import write_bytes_atomic
    from .film import write_exr

    data = _state_bytes(acc, ident)
    sha = hashlib.sha256(data).hexdigest()
    state = state_path(out, sha)
    write_bytes_atomic(state, data)
    partial = {"spp_done": acc.spp_done, "spp_target": acc.spp, "chunks_done": acc.next_chunk + len(acc.pending),
               "state": state.name, "state_sha256": sha}
    write_exr(out, acc.image(), {**metadata, "usdBrdf:spp": int(acc.spp_done),
                                 "usdBrdf:partial": json.dumps(partial, sort_keys=True)})
    for old in state_files(out):
        if old != state:
            old.unlink(missing_ok=True)
    return state


def partial_header(out: str | os.PathLike) -> dict | None:
    """The ``usdBrdf:partial`` record of the EXR ``out`` (None: a finished render or no such file)."""
    import OpenImageIO as oiio

    inp = oiio.ImageInput.open(str(out))
    if inp is None:
        oiio.geterror()
        return None
    try:
        text = inp.spec().get_string_attribute("usdBrdf:partial", "")
    finally:
        inp.close()
    if not text:
        return None
    try:
        record = json.loads(text)
    except ValueError:
        raise ResumeError(f"{out}: usdBrdf:partial is not JSON") from None
    if not isinstance(record, dict) or not isinstance(record.get("state"), str):
        raise ResumeError(f"{out}: usdBrdf:partial has no state file")
    return record


def load_partial(out: str | os.PathLike, ident: dict) -> Accumulation:
    """The accumulation saved by :func:`save_partial` for ``out``; a missing or damaged
    state, or one of another render (its identity differs from ``ident``), raises
    :class:`ResumeError` naming the first difference."""
    record = partial_header(out)
    if record is None:
        raise ResumeError(f"{out}: not a partial render (no usdBrdf:partial in its header); nothing to resume")
    state = Path(out).with_name(Path(record["state"]).name)
    try:
        data = state.read_bytes()
    except OSError as exc:
        raise ResumeError(f"{state}: the resume state of {out} cannot be read ({exc.strerror})") from None
    if hashlib.sha256(data).hexdigest() != record.get("state_sha256"):
        raise ResumeError(f"{state}: does not match the partial render {out} (sha256 differs)")
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            meta = json.loads(bytes(z["meta"]).decode())
            total = z["total"]
            pending = {int(k): z[f"pending_{int(k)}"] for k in z["pending_index"]}
    except (ValueError, KeyError, OSError) as exc:
        raise ResumeError(f"{state}: not a resume state ({exc})") from None
    if meta.get("format") != STATE_FORMAT:
        raise ResumeError(f"{state}: resume state format {meta.get('format')!r}, expected {STATE_FORMAT}")
    _check_identity(out, meta["identity"], ident)
    acc = Accumulation(int(meta["spp"]), total if total.size else None, int(meta["next_chunk"]), {})
    acc.pending = pending
    shape = (ident["settings"]["height"], ident["settings"]["width"], 3)
    for part in ([acc.total] if acc.total is not None else []) + list(pending.values()):
        if part.shape != shape or part.dtype != np.float64:
            raise ResumeError(f"{state}: sums of shape {part.shape}, expected {shape}")
    return acc


def _flat(d: dict, prefix: str = "") -> dict:
    out = {}
    for k, v in d.items():
        if isinstance(v, dict) and k != "models":
            out.update(_flat(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def _check_identity(out, saved: dict, asked: dict) -> None:
    a, b = _flat(saved), _flat(asked)
    for key in sorted(set(a) | set(b)):
        if a.get(key) != b.get(key):
            what = "the scene changed" if key == "scene_digest" else f"{key} {a.get(key)!r} != {b.get(key)!r} asked"
            raise ResumeError(f"{out}: cannot resume: {what} (the partial render was of other settings); "
                              f"render again without --resume")


def remove_state(out: str | os.PathLike) -> None:
    """Remove ``out``'s resume state once the finished EXR has replaced the partial one."""
    for state in state_files(out):
        state.unlink(missing_ok=True)


class StopOnSignals:
    """Within ``with``: the first SIGINT or SIGTERM sets :attr:`event` (the render stops at
    its next batch and saves what it has); a second one raises KeyboardInterrupt as usual.
    Only the main thread can install handlers; elsewhere the event is never set by signals."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.event = threading.Event()
        self.signal: int | None = None
        self._previous: dict = {}

    def _handler(self, signum, frame):
        if self.event.is_set():
            raise KeyboardInterrupt
        self.signal = signum
        self.event.set()

    def __enter__(self) -> "StopOnSignals":
        if threading.current_thread() is threading.main_thread():
            for s in self.SIGNALS:
                self._previous[s] = signal.signal(s, self._handler)
        return self

    def __exit__(self, *exc) -> None:
        for s, previous in self._previous.items():
            signal.signal(s, previous)
        self._previous.clear()
