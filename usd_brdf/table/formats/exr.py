"""The table file: an OpenEXR atlas read and written with OpenImageIO.

Contract (docs/table-format.md has the full spec):

* The last two axes form one tile (rows = second-to-last axis, columns = last axis);
  leading axes lay the tiles out row-major: the first leading axis goes down, the
  second across. ``incidentOutgoing`` (theta_i, phi_i, theta_o, phi_o) is therefore
  an image of ``n_theta_i * n_theta_o`` rows by ``n_phi_i * n_phi_o`` columns, each
  tile the outgoing hemisphere for one incident direction.
* float32 pixels, lossless ZIP compression; channels are the table's channels
  (``R, G, B`` or one per wavelength, e.g. ``550nm``) plus optional ``confidence``.
* Metadata: ``usdBrdf:formatVersion`` (int), ``usdBrdf:parameterization``,
  ``usdBrdf:axes`` (JSON), ``usdBrdf:channels`` (JSON, the channel order, since EXR
  sorts channel names), ``usdBrdf:colorSpace``, ``usdBrdf:units`` ("1/sr"),
  ``usdBrdf:provenance`` (JSON).

The reader checks every field against the header before it reads any pixel.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

import numpy as np
import OpenImageIO as oiio

from ...errors import TableError, TableFormatError
from ...imageio import write_image
from ...readers import MAX_READ_VALUES, check_inflation, finite_number, loads_json, open_regular
from ..brdf_table import MAX_VALUE, UNITS, Axis, BrdfTable, check_axis, wavelength_of
from ..parameterization import PARAMETERIZATIONS

FORMAT_VERSION = 1
CONFIDENCE = "confidence"
# MAX_READ_VALUES (defined in usd_brdf.readers, so the CLI's parser can show it without importing
# the table package and its compiled kernels): the largest table a reader accepts, checked from the
# header before anything else; pixels are read in blocks straight into the table (at the limit a read
# peaks near 500 MB, the interpreter and OpenImageIO included, so a small file must also pass
# MAX_TABLE_INFLATION). ``max_values`` raises it.

#: Above 64 MiB decoded, a table file may decode to at most this many times its size on disk, so a
#: 1 MB file decodes to at most 128 MiB. Measured values compress 1.4-4:1 with EXR's ZIP; a constant
#: table on the standard grid 775:1, a bomb of zeros further. A raised ``max_values`` lifts it.
MAX_TABLE_INFLATION = 128
#: The most channels a table file may have.
MAX_CHANNELS = 1024
#: The longest usdBrdf:* string attribute, in characters (axes JSON of 4096-node axes is ~100 KB).
MAX_ATTRIBUTE_CHARS = 1 << 24
#: The longest colour-space name (OCIO names are a few dozen characters).
MAX_COLORSPACE_CHARS = 256


# --- layout ------------------------------------------------------------------------


def atlas_size(shape: tuple[int, ...]) -> tuple[int, int]:
    """(height, width) of the atlas image for a table of axis sizes ``shape``."""
    *lead, rows, cols = shape
    down = lead[0] if len(lead) >= 1 else 1
    across = lead[1] if len(lead) >= 2 else 1
    return down * rows, across * cols


def to_atlas(grid: np.ndarray) -> np.ndarray:
    """A ``(*shape, C)`` grid laid out as an ``(height, width, C)`` atlas."""
    *shape, nc = grid.shape
    if len(shape) == 4:
        return grid.transpose(0, 2, 1, 3, 4).reshape(shape[0] * shape[2], shape[1] * shape[3], nc)
    if len(shape) == 3:
        return grid.reshape(shape[0] * shape[1], shape[2], nc)
    raise TableFormatError(f"atlas layout needs 3 or 4 axes, got {len(shape)}")


def from_atlas(atlas: np.ndarray, shape: tuple[int, ...]) -> np.ndarray:
    """Inverse of :func:`to_atlas`: ``(height, width, C)`` -> ``(*shape, C)``."""
    nc = atlas.shape[-1]
    if len(shape) == 4:
        n0, n1, n2, n3 = shape
        return atlas.reshape(n0, n2, n1, n3, nc).transpose(0, 2, 1, 3, 4)
    return atlas.reshape(*shape, nc)


# --- writing -----------------------------------------------------------------------


def write_table_exr(table: BrdfTable, path: str | os.PathLike) -> None:
    """Write ``table`` to ``path`` as an EXR atlas, atomically."""
    path = Path(path)
    grid = table.values
    names = list(table.channels)
    if table.confidence is not None:
        grid = np.concatenate([grid, table.confidence[..., None]], axis=-1)
        names.append(CONFIDENCE)
    pixels = np.ascontiguousarray(to_atlas(grid), dtype=np.float32)
    write_image(path, pixels, oiio.FLOAT, tuple(names), {
        "compression": "zip",
        "usdBrdf:formatVersion": FORMAT_VERSION,
        "usdBrdf:parameterization": table.parameterization,
        "usdBrdf:axes": json.dumps([a.to_json() for a in table.axes]),
        "usdBrdf:channels": json.dumps(names),
        "usdBrdf:colorSpace": table.color_space,
        "usdBrdf:units": table.units,
        "usdBrdf:provenance": json.dumps(table.provenance, sort_keys=True),
    }, TableFormatError)


# --- reading -----------------------------------------------------------------------


def read_table_exr(path: str | os.PathLike, max_values: int = MAX_READ_VALUES) -> BrdfTable:
    """Read and validate an EXR table file; any mismatch raises :class:`TableFormatError`.

    The size the header declares is checked against ``max_values`` first, then every
    metadata field, all before any pixel is read."""
    path = Path(path)
    open_regular(path, "table file", TableFormatError).close()
    inp = oiio.ImageInput.open(str(path))
    if inp is None:
        raise TableFormatError(f"{path}: cannot open as an image: {_first_line(oiio.geterror()) or 'unknown error'}")
    try:
        if inp.format_name() != "openexr":
            raise TableFormatError(f"{path}: expected an OpenEXR file, found {inp.format_name()!r}")
        spec = inp.spec()
        _check_size(path, spec, max_values)
        header = _read_header(path, spec)
        values, conf = _read_grid(path, inp, spec, header)
    finally:
        inp.close()
    return _build_table(path, header, values, conf)


def _first_line(text: str | None) -> str:
    lines = (text or "").strip().splitlines()
    return lines[0][:300] if lines else ""


def _check_size(path: Path, spec, max_values: int) -> None:
    """The declared size, before anything else is read: a small file may claim a huge image."""
    if not 1 <= spec.nchannels <= MAX_CHANNELS:
        raise TableFormatError(f"{path}: {spec.nchannels} channels, expected 1..{MAX_CHANNELS}")
    values = spec.width * spec.height * spec.nchannels
    if spec.width < 1 or spec.height < 1 or values > max_values:
        raise TableFormatError(f"{path}: the header declares {spec.width}x{spec.height}x{spec.nchannels} values, "
                               f"expected 1..{max_values} (raise the limit with max_values)")
    if max_values <= MAX_READ_VALUES:
        check_inflation(path, "table file", TableFormatError, 4 * values, MAX_TABLE_INFLATION,
                        f"raise the limit above {MAX_READ_VALUES} values (--max-values, max_values)")


def _meta(path: Path, spec, key: str, kind: type) -> Any:
    name = f"usdBrdf:{key}"
    value = spec.getattribute(name)
    if value is None:
        raise TableFormatError(f"{path}: metadata {name} missing")
    if not isinstance(value, kind) or isinstance(value, bool):
        raise TableFormatError(f"{path}: metadata {name} must be {kind.__name__}, found {type(value).__name__}")
    if isinstance(value, str):
        _check_text(path, name, value)
    return value


def _check_text(path: Path, name: str, value: str) -> None:
    if len(value) > MAX_ATTRIBUTE_CHARS:
        raise TableFormatError(f"{path}: metadata {name} is {len(value)} characters, more than {MAX_ATTRIBUTE_CHARS}")
    try:
        value.encode("utf-8")
    except UnicodeEncodeError as e:
        raise TableFormatError(f"{path}: metadata {name} is not UTF-8 text (bytes at character {e.start})") from None


def _json(path: Path, spec, key: str) -> Any:
    return loads_json(_meta(path, spec, key, str), f"{path}: usdBrdf:{key}", TableFormatError)


def _read_header(path: Path, spec) -> dict[str, Any]:
    """Every metadata field parsed and checked against the image header; no pixels read."""
    version = _meta(path, spec, "formatVersion", int)
    if version != FORMAT_VERSION:
        raise TableFormatError(f"{path}: usdBrdf:formatVersion expected {FORMAT_VERSION}, found {version}")
    pname = _meta(path, spec, "parameterization", str)
    if pname not in PARAMETERIZATIONS:
        raise TableFormatError(
            f"{path}: usdBrdf:parameterization {pname[:60]!r} unknown; known: {', '.join(PARAMETERIZATIONS)}"
        )
    axes = _parse_axes(path, _json(path, spec, "axes"), pname)
    channels = _channels(path, spec, _json(path, spec, "channels"))
    units = _meta(path, spec, "units", str)
    if units != UNITS:
        raise TableFormatError(f"{path}: usdBrdf:units expected {UNITS!r}, found {units[:60]!r}")
    provenance = _json(path, spec, "provenance")
    if not isinstance(provenance, dict):
        raise TableFormatError(f"{path}: usdBrdf:provenance must be a JSON object")
    shape = tuple(len(a) for a in axes)
    height, width = atlas_size(shape)
    if (spec.height, spec.width) != (height, width):
        raise TableFormatError(
            f"{path}: axes say {'x'.join(map(str, shape))} cells (atlas {width}x{height}), "
            f"pixels hold {spec.width}x{spec.height}"
        )
    if spec.x != 0 or spec.y != 0 or spec.depth != 1:
        raise TableFormatError(f"{path}: data window must start at 0,0 with depth 1, found {spec.x},{spec.y} depth {spec.depth}")
    if str(spec.format) != "float":
        raise TableFormatError(f"{path}: pixel type expected float (32-bit), found {spec.format}")
    color_space = _meta(path, spec, "colorSpace", str)
    if not 0 < len(color_space) <= MAX_COLORSPACE_CHARS:
        raise TableFormatError(f"{path}: usdBrdf:colorSpace must be 1 to {MAX_COLORSPACE_CHARS} characters, "
                               f"found {len(color_space)}")
    return {
        "parameterization": pname, "axes": axes, "channels": channels, "units": units,
        "color_space": color_space, "provenance": provenance,
    }


def _channels(path: Path, spec, channels: Any) -> list[str]:
    """usdBrdf:channels: the image's channel set, in table order: ``R, G, B``, ``Y`` or increasing
    wavelengths, then optionally ``confidence`` (a swapped order would swap the colours)."""
    if not (isinstance(channels, list) and channels and all(isinstance(c, str) for c in channels)):
        raise TableFormatError(f"{path}: usdBrdf:channels must be a non-empty JSON list of names")
    if len(set(channels)) != len(channels) or set(channels) != set(spec.channelnames):
        raise TableFormatError(
            f"{path}: usdBrdf:channels says {_short(channels)}, the image has channels {_short(list(spec.channelnames))}"
        )
    names = channels[:-1] if channels[-1] == CONFIDENCE else channels
    waves = [wavelength_of(c) for c in names]
    spectral = all(w is not None for w in waves) and all(b > a for a, b in zip(waves, waves[1:]))
    if names not in (["R", "G", "B"], ["Y"]) and not (names and spectral):
        raise TableFormatError(f"{path}: usdBrdf:channels {_short(channels)}: expected R, G, B or Y or increasing "
                               f"wavelengths, then optionally confidence")
    return channels


def _short(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 100 else text[:97] + "..."


def _parse_axes(path: Path, data: Any, pname: str) -> tuple[Axis, ...]:
    domains = PARAMETERIZATIONS[pname].domains
    if not isinstance(data, list) or len(data) != len(domains):
        raise TableFormatError(f"{path}: usdBrdf:axes must list {len(domains)} axes for {pname}")
    return tuple(_parse_axis(path, entry, dom) for entry, dom in zip(data, domains))


def _parse_axis(path: Path, entry: Any, dom) -> Axis:
    """One axis entry: its name, finite node values, and periodic/period agreeing with the domain."""
    where = f"{path}: usdBrdf:axes {dom.name}"
    if not isinstance(entry, dict) or entry.get("name") != dom.name:
        found = entry.get("name") if isinstance(entry, dict) else entry
        raise TableFormatError(f"{path}: usdBrdf:axes expected axis {dom.name!r}, found {_short(found)}")
    values = entry.get("values")
    if not isinstance(values, list) or not all(finite_number(v) for v in values):
        raise TableFormatError(f"{where}.values must be a list of numbers (finite)")
    periodic = entry.get("periodic")
    if periodic is not (dom.period is not None):
        raise TableFormatError(f"{where}.periodic expected {dom.period is not None}, found {_short(periodic)}")
    if "period" not in entry:
        raise TableFormatError(f"{where}.period missing (expected {dom.period!r})")
    if entry["period"] != dom.period or isinstance(entry["period"], bool):
        raise TableFormatError(f"{where}.period expected {dom.period!r}, found {_short(entry['period'])}")
    axis = Axis(dom.name, np.array(values, dtype=np.float64), dom.period)
    try:
        check_axis(axis, dom)
    except Exception as e:
        raise TableFormatError(f"{path}: usdBrdf:axes: {e}") from None
    return axis


#: Bytes of atlas rows read at a time, straight into the table's arrays (no full-image buffer).
READ_BLOCK_BYTES = 1 << 23


def _read_grid(path: Path, inp, spec, header: dict[str, Any]) -> tuple[np.ndarray, np.ndarray | None]:
    """The value grid ``(*shape, C)`` and the confidence grid (or ``None``), filled block by block
    of atlas rows: peak memory is the table plus one block."""
    shape = tuple(len(a) for a in header["axes"])
    names = header["channels"]
    order = [list(spec.channelnames).index(c) for c in names]
    has_conf = names[-1] == CONFIDENCE
    values = np.empty(shape + (len(names) - has_conf,), np.float32)
    conf = np.empty(shape, np.float32) if has_conf else None
    rows = shape[-2]
    step = max(1, READ_BLOCK_BYTES // (spec.width * spec.nchannels * 4))
    whole = None if not spec.tile_width else _read_rows(path, inp, spec, 0, spec.height)
    for i0 in range(shape[0]):
        for a in range(0, rows, step):
            b = min(a + step, rows)
            y0 = i0 * rows
            block = whole[y0 + a:y0 + b] if whole is not None else _read_rows(path, inp, spec, y0 + a, y0 + b)
            if len(shape) == 4:
                block = block.reshape(b - a, shape[1], shape[3], -1).transpose(1, 0, 2, 3)
                at = (i0, slice(None), slice(a, b))
            else:
                at = (i0, slice(a, b))
            values[at] = block[..., order[:values.shape[-1]]]
            if conf is not None:
                conf[at] = block[..., order[-1]]
    return values, conf


def _read_rows(path: Path, inp, spec, y0: int, y1: int) -> np.ndarray:
    if spec.tile_width:
        pixels = inp.read_image(0, 0, 0, spec.nchannels, "float")
    else:
        pixels = inp.read_scanlines(0, 0, y0, y1, 0, 0, spec.nchannels, "float")
    if pixels is None or inp.has_error:
        raise TableFormatError(f"{path}: pixel data unreadable (truncated or corrupt): "
                               f"{_first_line(inp.geterror())}")
    return np.asarray(pixels, dtype=np.float32).reshape(-1, spec.width, spec.nchannels)


def _build_table(path: Path, header: dict[str, Any], values: np.ndarray, conf: np.ndarray | None) -> BrdfTable:
    names = [c for c in header["channels"] if c != CONFIDENCE]
    _check_pixels(path, values, names, header["axes"])
    if conf is not None:
        _check_pixels(path, conf[..., None], [CONFIDENCE], header["axes"])
    for a in (values, conf):
        if a is not None:
            a.flags.writeable = False  # the table shares them: no second copy
    try:
        return BrdfTable(
            header["parameterization"], header["axes"], values, tuple(names), header["color_space"],
            confidence=conf, provenance=header["provenance"], units=header["units"],
        )
    except TableFormatError:
        raise
    except TableError as e:
        raise TableFormatError(f"{path}: {e}") from None


def _check_pixels(path: Path, grid: np.ndarray, names: list[str], axes: tuple[Axis, ...]) -> None:
    """NaN, Inf or negative values (or confidence outside [0, 1]) raise, naming the first cell."""
    for k, name in enumerate(names):
        ch = grid[..., k]
        hi = 1.0 if name == CONFIDENCE else MAX_VALUE
        bad = ~np.isfinite(ch) | (ch < 0.0) | (ch > hi)
        if np.any(bad):
            idx = np.unravel_index(int(np.argmax(bad)), ch.shape)
            where = ", ".join(f"{a.name}={np.degrees(a.values[i]):.4g} deg" for a, i in zip(axes, idx))
            allowed = "[0, 1]" if name == CONFIDENCE else f"<= {MAX_VALUE:g} 1/sr" if np.isfinite(ch[idx]) and ch[idx] > hi \
                else "finite and >= 0"
            raise TableFormatError(
                f"{path}: channel {name}: {int(bad.sum())} values not {allowed}, first {ch[idx]} at {where}"
            )
