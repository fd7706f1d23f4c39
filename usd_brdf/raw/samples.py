"""RawSamples: the measured, irregular BRDF samples, and their native ``.npz`` file.

N samples with ``theta_i, phi_i, theta_o, phi_o`` (float64, radians, local frame:
normal +Z, tangent +X; see :mod:`usd_brdf.frames`), ``values`` (N x C, f in 1/sr,
linear, no cosine), optional ``sigma`` (N x C, one standard deviation, 1/sr),
unique integer ``ids``, ``flags`` (bit field, see :class:`Flag`), channel names
(``R, G, B`` in ``color_space``, or wavelengths ``"550nm"`` with ``color_space``
``"spectral"``) and ``provenance`` (material, device, operator, dates, scan plan
digest, ...). Nothing is ever deleted from raw data: cleaning only sets flags.

The ``.npz`` file holds one array per field plus ``metadata``, a JSON string (format
version, channels, colour space, provenance). It is written atomically and read
with ``allow_pickle=False``; every array is checked against the others.
"""

from __future__ import annotations

import enum
import io
import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import pending_commit, write_bytes_atomic
from ..errors import UsdBrdfError

FORMAT_VERSION = 1
ANGLES = ("theta_i", "phi_i", "theta_o", "phi_o")
MAX_SAMPLES = 1 << 26  # 67 M samples: far beyond any gonioreflectometer session


class RawError(UsdBrdfError):
    """Raw samples are malformed, or a raw-sample file does not match its contract."""


class Flag(enum.IntFlag):
    """Per-sample flag bits."""

    AUTO_OUTLIER = 1      #: flagged by automatic outlier detection
    MANUAL_EXCLUDED = 2   #: excluded by hand in the edit list
    SATURATED = 4         #: the detector saturated: the value is a lower bound
    NON_FINITE = 8        #: NaN or Inf value

    @classmethod
    def excluded(cls) -> int:
        """Bits that take a sample out of resampling."""
        return int(cls.AUTO_OUTLIER | cls.MANUAL_EXCLUDED | cls.SATURATED | cls.NON_FINITE)


@dataclass(frozen=True, eq=False)
class RawSamples:
    """Measured samples; see the module docstring for frames and units."""

    theta_i: np.ndarray
    phi_i: np.ndarray
    theta_o: np.ndarray
    phi_o: np.ndarray
    values: np.ndarray
    channels: tuple[str, ...] = ("R", "G", "B")
    color_space: str = "Linear Rec.709 (sRGB)"
    sigma: np.ndarray | None = None
    ids: np.ndarray | None = None
    flags: np.ndarray | None = None
    provenance: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self):
        n = len(np.atleast_1d(self.theta_i))
        for name in ANGLES:
            a = np.asarray(getattr(self, name), dtype=np.float64).reshape(-1)
            if len(a) != n:
                raise RawError(f"{name}: expected {n} samples, got {len(a)}")
            object.__setattr__(self, name, _frozen(a))
        values = np.asarray(self.values, dtype=np.float64).reshape(n, -1) if n else \
            np.zeros((0, len(self.channels)))
        if values.shape[1] != len(self.channels):
            raise RawError(f"values: expected {len(self.channels)} channels {list(self.channels)}, "
                           f"got {values.shape[1]}")
        object.__setattr__(self, "values", _frozen(values))
        object.__setattr__(self, "channels", tuple(self.channels))
        if self.sigma is not None:
            sigma = np.asarray(self.sigma, dtype=np.float64)
            if sigma.shape != values.shape:
                raise RawError(f"sigma: expected shape {values.shape}, got {sigma.shape}")
            object.__setattr__(self, "sigma", _frozen(sigma))
        ids = np.arange(n, dtype=np.int64) if self.ids is None else np.asarray(self.ids, dtype=np.int64)
        if ids.shape != (n,) or len(np.unique(ids)) != n:
            raise RawError(f"ids: expected {n} unique integers")
        object.__setattr__(self, "ids", _frozen(ids))
        flags = np.zeros(n, dtype=np.uint32) if self.flags is None else np.asarray(self.flags, dtype=np.uint32)
        if flags.shape != (n,):
            raise RawError(f"flags: expected {n} entries, got {flags.shape}")
        flags = flags | np.where(np.all(np.isfinite(values), axis=1), 0, int(Flag.NON_FINITE)).astype(np.uint32)
        object.__setattr__(self, "flags", _frozen(flags))
        json.dumps(self.provenance)

    def __len__(self) -> int:
        return len(self.theta_i)

    def with_flags(self, flags: np.ndarray, provenance: dict[str, Any] | None = None) -> "RawSamples":
        """A copy with new flags (and optionally provenance); values are never touched."""
        return RawSamples(self.theta_i, self.phi_i, self.theta_o, self.phi_o, self.values, self.channels,
                          self.color_space, self.sigma, self.ids, flags,
                          self.provenance if provenance is None else provenance)


def _frozen(a: np.ndarray) -> np.ndarray:
    a = np.array(a, order="C", copy=True)
    a.flags.writeable = False
    return a


# --- the .npz file -----------------------------------------------------------------


def raw_npz_bytes(samples: RawSamples) -> bytes:
    """The content of the RawSamples ``.npz`` file of ``samples``."""
    arrays = {name: getattr(samples, name) for name in ANGLES}
    arrays.update(values=samples.values, ids=samples.ids, flags=samples.flags)
    if samples.sigma is not None:
        arrays["sigma"] = samples.sigma
    meta = {"formatVersion": FORMAT_VERSION, "channels": list(samples.channels),
            "colorSpace": samples.color_space, "provenance": samples.provenance}
    buf = io.BytesIO()
    np.savez_compressed(buf, metadata=np.array(json.dumps(meta, sort_keys=True)), **arrays)
    return buf.getvalue()


def write_raw_npz(samples: RawSamples, path: str | os.PathLike) -> None:
    """Write ``samples`` to ``path`` (.npz), atomically."""
    write_bytes_atomic(path, raw_npz_bytes(samples))


def read_raw_npz(path: str | os.PathLike) -> RawSamples:
    """Read and validate a RawSamples ``.npz`` file (``allow_pickle=False``)."""
    path = Path(path)
    record = pending_commit(path)
    if record is not None:
        raise RawError(f"{path}: an interrupted write left it and the files written with it half-replaced "
                       f"({record.name}); run the command that wrote it again")
    try:
        npz = np.load(path, allow_pickle=False)
    except FileNotFoundError:
        raise RawError(f"{path}: no such file") from None
    except (ValueError, OSError) as e:
        raise RawError(f"{path}: not a readable .npz file ({e})") from None
    with npz:
        missing = [k for k in (*ANGLES, "values", "ids", "flags", "metadata") if k not in npz.files]
        if missing:
            raise RawError(f"{path}: missing arrays {missing}")
        meta = _read_meta(path, npz["metadata"])
        _check_shapes(path, npz)
        try:
            fields = {k: npz[k] for k in (*ANGLES, "values", "ids", "flags")}
            sigma = npz["sigma"] if "sigma" in npz.files else None
        except ValueError as e:  # object arrays need pickle, which is never allowed
            raise RawError(f"{path}: an array cannot be read without pickle: {e}") from None
    try:
        return RawSamples(**fields, sigma=sigma, channels=tuple(meta["channels"]),
                          color_space=meta["colorSpace"], provenance=meta["provenance"])
    except RawError as e:
        raise RawError(f"{path}: {e}") from None


def _read_meta(path: Path, arr: np.ndarray) -> dict[str, Any]:
    try:
        meta = json.loads(str(arr))
    except json.JSONDecodeError as e:
        raise RawError(f"{path}: metadata is not valid JSON ({e.msg})") from None
    if not isinstance(meta, dict):
        raise RawError(f"{path}: metadata must be a JSON object")
    if meta.get("formatVersion") != FORMAT_VERSION:
        raise RawError(f"{path}: metadata.formatVersion expected {FORMAT_VERSION}, found {meta.get('formatVersion')}")
    for key, kind in (("channels", list), ("colorSpace", str), ("provenance", dict)):
        if not isinstance(meta.get(key), kind):
            raise RawError(f"{path}: metadata.{key} must be a JSON {kind.__name__}")
    return meta


def _check_shapes(path: Path, npz) -> int:
    """Sample count, after checking every array's header shape (before loading data)."""
    n = None
    for k in (*ANGLES, "ids", "flags", "values"):
        shape = _header_shape(npz, k)
        if n is None:
            n = shape[0] if shape else -1
        if not shape or shape[0] != n:
            raise RawError(f"{path}: array {k} has shape {shape}, expected {n} samples")
    if n > MAX_SAMPLES:
        raise RawError(f"{path}: {n} samples exceed the limit of {MAX_SAMPLES}")
    return n


def _header_shape(npz, key: str) -> tuple[int, ...]:
    """An array's shape from its .npy header, without reading its data."""
    fmt = np.lib.format
    with npz.zip.open(f"{key}.npy") as f:
        major, _ = fmt.read_magic(f)
        read_header = fmt.read_array_header_1_0 if major == 1 else fmt.read_array_header_2_0
        shape, _, _ = read_header(f)
    return shape
