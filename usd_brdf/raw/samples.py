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
import struct
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from ..atomic import pending_commit, write_bytes_atomic
from ..errors import UsdBrdfError
from ..readers import loads_json, open_regular

FORMAT_VERSION = 1
ANGLES = ("theta_i", "phi_i", "theta_o", "phi_o")
#: The most samples a reader accepts (a scan plan has at most 1,000,000 points); ``max_samples`` raises it.
MAX_SAMPLES = 1 << 20
#: The most array bytes a ``.npz`` may declare in its ``.npy`` headers (128 MiB); ``max_bytes`` raises it.
MAX_NPZ_BYTES = 1 << 27
#: The most channels (spectral bands) a file may hold.
MAX_CHANNELS = 1024
#: The longest metadata JSON, in characters (4 MiB).
MAX_METADATA_CHARS = 1 << 22
#: The longest channel name (colour-space names may be 4 times longer).
MAX_NAME_CHARS = 64
#: Angles may stray this far outside their range (positioning jitter of the arms): 1 degree.
ANGLE_SLACK = float(np.radians(1.0))


class RawError(UsdBrdfError):
    """Raw samples are malformed, or a raw-sample file does not match its contract."""


class Flag(enum.IntFlag):
    """Per-sample flag bits."""

    AUTO_OUTLIER = 1      #: flagged by automatic outlier detection
    MANUAL_EXCLUDED = 2   #: excluded by hand in the edit list
    SATURATED = 4         #: the detector saturated: the value is a lower bound
    NON_FINITE = 8        #: NaN or Inf value

    @classmethod
    def all(cls) -> int:
        """Every defined bit."""
        return int(cls.AUTO_OUTLIER | cls.MANUAL_EXCLUDED | cls.SATURATED | cls.NON_FINITE)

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


ALL_FLAGS = Flag.all()


def _frozen(a: np.ndarray) -> np.ndarray:
    """A read-only C-contiguous array: shared if it already is one (as the reader's are), else a copy."""
    if not a.flags.writeable and a.flags.c_contiguous:
        return a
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


def read_raw_npz(path: str | os.PathLike, max_samples: int = MAX_SAMPLES,
                 max_bytes: int = MAX_NPZ_BYTES) -> RawSamples:
    """Read and validate a RawSamples ``.npz`` file (``allow_pickle=False``).

    Only a regular file is read. Every array's dtype and shape come from its ``.npy``
    header and are checked, with the sample count (``max_samples``) and the declared
    array bytes (``max_bytes``), before any array is decompressed; each member's zip
    CRC-32 is verified; angles, flags, ids, sigma and metadata are validated.
    """
    path = Path(path)
    record = pending_commit(path)
    if record is not None:
        raise RawError(f"{path}: an interrupted write left it and the files written with it half-replaced "
                       f"({record.name}); run the command that wrote it again")
    with open_regular(path, "raw samples (.npz)", RawError) as f:
        zf = _zip(path, f)
        with zf:
            headers = {k: _header(path, zf, k) for k in _members(path, zf)}
            _check_layout(path, headers, max_samples, max_bytes)
            meta = _read_meta(path, _load(path, zf, "metadata"))
            arrays = {k: _load(path, zf, k) for k in headers if k != "metadata"}
    _check_fields(path, arrays)
    try:
        return RawSamples(**{k: arrays[k] for k in (*ANGLES, "values", "ids", "flags")},
                          sigma=arrays.get("sigma"), channels=tuple(meta["channels"]),
                          color_space=meta["colorSpace"], provenance=meta["provenance"])
    except RawError as e:
        raise RawError(f"{path}: {e}") from None


_REQUIRED = (*ANGLES, "values", "ids", "flags", "metadata")
_ZIP_ERRORS = (zipfile.BadZipFile, zipfile.LargeZipFile, zlib.error, EOFError, OSError, ValueError,
               RuntimeError, NotImplementedError, KeyError, struct.error)


#: Leading bytes of files people hand ``raw`` commands by mistake, and the command that reads them.
_OTHER_FORMATS = ((b"\x76\x2f\x31\x01", "an OpenEXR image (a table? `usd-brdf table info`)"),
                  (b"\x89PNG", "a PNG image"), (b"\xff\xd8\xff", "a JPEG image"),
                  (b"#usda", "a USD layer (`usd-brdf validate`)"), (b"PXR-USDC", "a USD crate layer (`usd-brdf validate`)"),
                  (b"NVIDIA ARC MBSDF", "an .mbsdf table (`usd-brdf table info`)"))


def _zip(path: Path, f) -> zipfile.ZipFile:
    try:
        return zipfile.ZipFile(f)
    except _ZIP_ERRORS as e:
        f.seek(0)
        head = f.read(32)
        kind = next((name for magic, name in _OTHER_FORMATS if head.startswith(magic)), None)
        if kind:
            raise RawError(f"{path}: not a raw-sample .npz file: it is {kind}") from None
        raise RawError(f"{path}: not a readable .npz file ({_reason(e)})") from None


def _reason(e: BaseException) -> str:
    text = str(e).splitlines()[0] if str(e) else type(e).__name__
    return text[:200]


def _members(path: Path, zf: zipfile.ZipFile) -> list[str]:
    names = {n[:-4] for n in zf.namelist() if n.endswith(".npy")}
    missing = [k for k in _REQUIRED if k not in names]
    if missing:
        raise RawError(f"{path}: missing arrays {missing}")
    return [k for k in (*_REQUIRED, "sigma") if k in names]


def _header(path: Path, zf: zipfile.ZipFile, key: str) -> tuple[tuple[int, ...], np.dtype]:
    """An array's shape and dtype from its .npy header, without reading its data."""
    fmt = np.lib.format
    try:
        with zf.open(f"{key}.npy") as f:
            major, _ = fmt.read_magic(f)
            read = fmt.read_array_header_1_0 if major == 1 else fmt.read_array_header_2_0
            shape, _, dtype = read(f)
    except _ZIP_ERRORS as e:
        raise RawError(f"{path}: array {key}: damaged or unreadable .npy header ({_reason(e)})") from None
    return shape, dtype


def _load(path: Path, zf: zipfile.ZipFile, key: str) -> np.ndarray:
    """One array, its zip CRC-32 checked (the member is read to its end, and no further)."""
    try:
        with zf.open(f"{key}.npy") as f:
            arr = np.lib.format.read_array(f, allow_pickle=False)
            if f.read(1):
                raise RawError(f"{path}: array {key}: data continues past the size its header declares")
    except _ZIP_ERRORS as e:
        raise RawError(f"{path}: array {key}: damaged or unreadable ({_reason(e)})") from None
    arr.flags.writeable = False
    return arr


def _check_layout(path: Path, headers: dict, max_samples: int, max_bytes: int) -> int:
    """Dtypes, shapes, sample count and declared bytes, all from the headers: nothing is decompressed yet."""
    for key, (shape, dtype) in headers.items():
        _check_dtype(path, key, dtype)
    n = _check_shapes(path, {k: shape for k, (shape, _) in headers.items()})
    if n > max_samples:
        raise RawError(f"{path}: {n} samples exceed the limit of {max_samples} (raise it with max_samples)")
    declared = sum(int(np.prod(shape, dtype=object)) * dtype.itemsize for shape, dtype in headers.values())
    if declared > max_bytes:
        raise RawError(f"{path}: arrays declare {declared} bytes, more than the limit of {max_bytes} "
                       f"(raise it with max_bytes)")
    return n


_KINDS = {"ids": "iu", "flags": "iu", "metadata": "U"}


def _check_dtype(path: Path, key: str, dtype: np.dtype) -> None:
    kinds = _KINDS.get(key, "f")
    if dtype.kind == "O" or dtype.hasobject:
        raise RawError(f"{path}: array {key} has dtype object, which cannot be read without pickle")
    if dtype.fields is not None or dtype.kind not in kinds or (dtype.kind == "f" and dtype.itemsize > 8):
        want = {"f": "float64", "iu": "an integer dtype", "U": "a unicode string"}[kinds]
        raise RawError(f"{path}: array {key} has dtype {dtype.str}, expected {want}")
    if key == "metadata" and dtype.itemsize // 4 > MAX_METADATA_CHARS:
        raise RawError(f"{path}: metadata is {dtype.itemsize // 4} characters, more than the limit of "
                       f"{MAX_METADATA_CHARS}")


def _check_shapes(path: Path, shapes: dict[str, tuple[int, ...]]) -> int:
    """Sample count, after checking every array's header shape (before loading data)."""
    n = shapes["theta_i"][0] if len(shapes["theta_i"]) == 1 else -1
    for k in (*ANGLES, "ids", "flags"):
        if shapes[k] != (n,):
            raise RawError(f"{path}: array {k} has shape {shapes[k]}, expected {n} samples")
    for k in ("values", "sigma"):
        if k in shapes and (len(shapes[k]) != 2 or shapes[k][0] != n or not 1 <= shapes[k][1] <= MAX_CHANNELS):
            raise RawError(f"{path}: array {k} has shape {shapes[k]}, expected ({n}, 1..{MAX_CHANNELS})")
    if shapes["metadata"] != ():
        raise RawError(f"{path}: array metadata has shape {shapes['metadata']}, expected a 0-d string")
    return n


def _read_meta(path: Path, arr: np.ndarray) -> dict[str, Any]:
    meta = loads_json(str(arr), f"{path}: metadata", RawError)
    if not isinstance(meta, dict):
        raise RawError(f"{path}: metadata must be a JSON object")
    if meta.get("formatVersion") != FORMAT_VERSION:
        raise RawError(f"{path}: metadata.formatVersion expected {FORMAT_VERSION}, found {meta.get('formatVersion')}")
    for key, kind in (("channels", list), ("colorSpace", str), ("provenance", dict)):
        if not isinstance(meta.get(key), kind):
            raise RawError(f"{path}: metadata.{key} must be a JSON {kind.__name__}")
    bad = [c for c in meta["channels"] if not isinstance(c, str) or not 0 < len(c) <= MAX_NAME_CHARS]
    if bad:
        raise RawError(f"{path}: metadata.channels must be names of 1 to {MAX_NAME_CHARS} characters, "
                       f"found {str(bad[0])[:40]!r}")
    if not 0 < len(meta["colorSpace"]) <= MAX_NAME_CHARS * 4:
        raise RawError(f"{path}: metadata.colorSpace must be 1 to {MAX_NAME_CHARS * 4} characters")
    return meta


def _check_fields(path: Path, arrays: dict[str, np.ndarray]) -> None:
    """Angles finite and in range, flags with defined bits only, ids in int64, sigma >= 0."""
    ids = arrays["ids"]
    for name in ANGLES:
        check_angles(f"{path}: {name}", arrays[name], name.startswith("theta"), ids)
    check_flags(f"{path}: flags", arrays["flags"], ids)
    if ids.dtype.kind == "u" and ids.size and int(ids.max()) > np.iinfo(np.int64).max:
        raise RawError(f"{path}: ids: {int(ids.max())} does not fit in int64")
    sigma = arrays.get("sigma")
    if sigma is not None and np.any(sigma < 0):
        raise RawError(f"{path}: sigma: {int((sigma < 0).sum())} negative values (a standard deviation is >= 0)")


def check_angles(where: str, a: np.ndarray, theta: bool, ids: np.ndarray) -> None:
    """theta in [0, pi/2], phi in [0, 2 pi], both finite, with :data:`ANGLE_SLACK` for positioning jitter."""
    lo, hi = (0.0, np.pi / 2) if theta else (0.0, 2 * np.pi)
    a = np.asarray(a, dtype=np.float64)
    bad = ~np.isfinite(a) | (a < lo - ANGLE_SLACK) | (a > hi + ANGLE_SLACK)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise RawError(f"{where}: {int(bad.sum())} values not finite or outside [{lo:g}, {hi:.6g}] rad, "
                       f"first {float(a[k])!r} at id {int(ids[k])}")


def check_flags(where: str, flags: np.ndarray, ids: np.ndarray) -> None:
    """Flags hold only the bits :class:`Flag` defines."""
    flags = np.asarray(flags)
    bad = (flags < 0) | ((flags.astype(np.uint64, copy=False) & ~np.uint64(ALL_FLAGS)) != 0) \
        if flags.dtype.kind == "i" else (flags & ~np.asarray(ALL_FLAGS, flags.dtype)) != 0
    if np.any(bad):
        k = int(np.argmax(bad))
        raise RawError(f"{where}: {int(bad.sum())} samples have bits Flag does not define, first {int(flags[k])} "
                       f"at id {int(ids[k])} (defined: 1, 2, 4, 8)")
