"""Array sizes of a USD crate (``.usdc``) file, read from its headers before USD reads it.

A crate file holds integer arrays compressed: a 236 KB file can declare 30 M faces, and
USD allocates every array in full when a value is read. :func:`array_sizes` reads only
the table of contents, the FIELDS section (its value representations: one 8-byte word
per field, LZ4-compressed) and, for every array value, the element count stored in the
8 bytes before its data; time-sampled values are followed to their sample values; in a usdz
package, every crate layer it stores. Nothing else is decompressed. :func:`check_crate` refuses a file with an array longer than a
limit, and any structure that does not fit in the file, with one line naming the file.
"""

from __future__ import annotations

import os
import struct
import zipfile
from pathlib import Path

from ..readers import open_regular

#: Most fields a crate file may declare (their representations are decoded: 8 bytes each).
MAX_FIELDS = 1 << 22
#: Most time samples per value followed.
MAX_SAMPLES = 1 << 20
_ARRAY, _INLINED = 1 << 63, 1 << 62
_PAYLOAD = (1 << 48) - 1
_TIME_SAMPLES = 46


class _Bad(Exception):
    """A malformed crate structure; turned into one line naming the file."""


def lz4_block(src: bytes, limit: int) -> bytes:
    """An LZ4 block decompressed, refusing more than ``limit`` bytes of output or a bad offset."""
    out, i, n = bytearray(), 0, len(src)
    while i < n:
        token = src[i]
        i += 1
        length, i = _length(src, i, token >> 4)
        out += src[i:i + length]
        i += length
        if len(out) > limit:
            raise _Bad(f"LZ4 data decompresses past {limit} bytes")
        if i >= n:
            break
        offset = src[i] | (src[i + 1] << 8) if i + 1 < n else 0
        i += 2
        length, i = _length(src, i, token & 15)
        length += 4
        if offset == 0 or offset > len(out) or len(out) + length > limit:
            raise _Bad("LZ4 data is corrupt (a match outside the output)")
        start = len(out) - offset
        while length > 0:
            piece = out[start:start + min(length, offset)]
            out += piece
            length -= len(piece)
    return bytes(out)


def _length(src: bytes, i: int, nibble: int) -> tuple[int, int]:
    length = nibble
    if nibble == 15:
        while i < len(src):
            b = src[i]
            i += 1
            length += b
            if b != 255:
                break
    return length, i


def fast_decompress(src: bytes, limit: int) -> bytes:
    """USD's TfFastCompression framing: a chunk count byte, then one LZ4 block or int32-sized chunks."""
    if not src:
        raise _Bad("empty compressed data")
    if src[0] == 0:
        return lz4_block(src[1:], limit)
    out, i = b"", 1
    for _ in range(src[0]):
        if i + 4 > len(src):
            raise _Bad("compressed chunks cut short")
        size = struct.unpack_from("<i", src, i)[0]
        if size < 0 or i + 4 + size > len(src):
            raise _Bad("a compressed chunk runs past its section")
        out += lz4_block(src[i + 4:i + 4 + size], limit - len(out))
        i += 4 + size
    return out


class _Crate:
    """A crate file inside ``f`` at ``base`` (0, or a usdz entry's data), ``size`` bytes long."""

    def __init__(self, f, size: int, base: int = 0):
        self.f, self.size, self.base = f, size, base
        head = self.read(0, 24)
        self.version = tuple(head[8:11])
        self.toc = struct.unpack_from("<q", head, 16)[0]

    def read(self, offset: int, n: int) -> bytes:
        if offset < 0 or n < 0 or offset + n > self.size:
            raise _Bad(f"{n} bytes at offset {offset} lie outside the file ({self.size} bytes)")
        self.f.seek(self.base + offset)
        return self.f.read(n)

    def u64(self, offset: int) -> int:
        return struct.unpack("<Q", self.read(offset, 8))[0]

    def sections(self) -> dict[str, tuple[int, int]]:
        count = self.u64(self.toc)
        if count > 64:
            raise _Bad(f"the table of contents declares {count} sections")
        raw = self.read(self.toc + 8, 32 * count)
        return {name.rstrip(b"\0").decode("ascii", "replace"): (start, size)
                for name, start, size in struct.iter_unpack("<16sqq", raw)}

    def reps(self) -> list[int]:
        """Every field's value representation (FIELDS section, crate 0.4 and later)."""
        start, size = self.sections().get("FIELDS", (0, 0))
        if self.version < (0, 4, 0):
            raise _Bad(f"crate version {'.'.join(map(str, self.version))} is older than 0.4.0 (not supported)")
        count = self.u64(start)
        if count > MAX_FIELDS:
            raise _Bad(f"declares {count} fields, more than the limit of {MAX_FIELDS}")
        at = start + 8
        at += 8 + self.u64(at)                      # the compressed token indices
        packed = self.u64(at)
        if at + 8 + packed > start + size:
            raise _Bad("the FIELDS section's value representations run past it")
        data = fast_decompress(self.read(at + 8, packed), 8 * count)
        if len(data) != 8 * count:
            raise _Bad(f"the FIELDS section holds {len(data) // 8} value representations, not {count}")
        return [r for (r,) in struct.iter_unpack("<Q", data)]

    def array_length(self, rep: int) -> int:
        if rep & _INLINED or not rep & _PAYLOAD:
            return 0
        offset = rep & _PAYLOAD
        if self.version < (0, 7, 0):
            return struct.unpack("<I", self.read(offset, 4))[0]
        return self.u64(offset)

    def sample_reps(self, rep: int) -> list[int]:
        """The value representations of a TimeSamples value: at its offset a jump to the times'
        representation, after that a jump to the sample count and the samples' representations."""
        at = (rep & _PAYLOAD) + struct.unpack("<q", self.read(rep & _PAYLOAD, 8))[0] + 8
        at += struct.unpack("<q", self.read(at, 8))[0]
        count = self.u64(at)
        if count > MAX_SAMPLES:
            raise _Bad(f"a value declares {count} time samples, more than the limit of {MAX_SAMPLES}")
        return [r for (r,) in struct.iter_unpack("<Q", self.read(at + 8, 8 * count))]


def _sizes(crate: _Crate) -> list[int]:
    sizes = []
    for rep in crate.reps():
        if rep & _ARRAY:
            sizes.append(crate.array_length(rep))
        elif (rep >> 48) & 0xFF == _TIME_SAMPLES and not rep & _INLINED:
            sizes += [crate.array_length(r) for r in crate.sample_reps(rep) if r & _ARRAY]
    return sizes


def array_sizes(path: str | os.PathLike, error: type[Exception]) -> list[int]:
    """The element count of every array value in the crate file at ``path`` (time samples
    included), or in every crate layer of the usdz package at ``path``, read from their
    headers; a structure outside the file raises ``error``."""
    path = Path(path)
    with open_regular(path, "USD crate layer", error) as f:
        size = os.fstat(f.fileno()).st_size
        try:
            if f.read(2) == b"PK":
                return [n for base, length in _usdz_crates(f) for n in _sizes(_Crate(f, length, base))]
            return _sizes(_Crate(f, size))
        except (_Bad, struct.error, zipfile.BadZipFile, ValueError) as exc:
            raise error(f"{path}: not a readable USD crate file: {_first_line(exc)}") from None


def _first_line(exc: Exception) -> str:
    return (str(exc).splitlines() or [type(exc).__name__])[0][:200]


#: Most entries a usdz package may hold.
MAX_USDZ_ENTRIES = 10000


def _usdz_crates(f) -> list[tuple[int, int]]:
    """(data offset, size) of every stored crate layer in a usdz (an uncompressed zip)."""
    f.seek(0)
    with zipfile.ZipFile(f) as z:
        infos = z.infolist()
        if len(infos) > MAX_USDZ_ENTRIES:
            raise _Bad(f"the package holds {len(infos)} entries, more than the limit of {MAX_USDZ_ENTRIES}")
        found = []
        for info in infos:
            f.seek(info.header_offset)
            local = f.read(30)
            if len(local) < 30 or local[:4] != b"PK\x03\x04":
                raise _Bad(f"entry {info.filename!r} has no local header")
            name_len, extra_len = struct.unpack_from("<HH", local, 26)
            base = info.header_offset + 30 + name_len + extra_len
            f.seek(base)
            if f.read(8) == b"PXR-USDC":
                if info.compress_type != zipfile.ZIP_STORED:
                    raise _Bad(f"entry {info.filename!r} is compressed; usdz entries are stored")
                found.append((base, info.file_size))
        return found


def check_crate(path: str | os.PathLike, max_elements: int | None, error: type[Exception]) -> None:
    """Refuse a crate file holding an array of more than ``max_elements`` elements (None: only
    the headers are checked), before USD reads any of it."""
    sizes = array_sizes(path, error)
    largest = max(sizes, default=0)
    if max_elements is not None and largest > max_elements:
        raise error(f"{path}: declares an array of {largest:,} elements, more than the limit of "
                    f"{max_elements:,} (raise it with --max-triangles)")
