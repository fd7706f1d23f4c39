"""Table file formats: one reader and one writer per format, one dispatcher.

``read_table(path, format=None)`` and ``write_table(table, path, format=None)`` pick
the format from the file extension unless ``format`` names it; an unknown format
raises an error listing the known ones.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from ...errors import TableFormatError
from ..brdf_table import BrdfTable
from ...readers import open_regular
from .exr import MAX_READ_VALUES, read_table_exr, write_table_exr
from .mbsdf import read_table_mbsdf, write_table_mbsdf
from .merl import read_table_merl, write_table_merl

READERS: dict[str, Callable[..., BrdfTable]] = {
    "exr": read_table_exr,
    "merl": read_table_merl,
    "mbsdf": read_table_mbsdf,
}
WRITERS: dict[str, Callable[[BrdfTable, Path], None]] = {
    "exr": write_table_exr,
    "merl": write_table_merl,
    "mbsdf": write_table_mbsdf,
}
EXTENSIONS = {".exr": "exr", ".binary": "merl", ".mbsdf": "mbsdf"}


def format_of(path: str | os.PathLike, format: str | None = None) -> str:
    """The format name for ``path``: ``format`` if given, else from the extension."""
    if format is not None:
        if format not in READERS:
            raise TableFormatError(f"unknown table format {format!r}; known: {', '.join(READERS)}")
        return format
    ext = Path(path).suffix.lower()
    try:
        return EXTENSIONS[ext]
    except KeyError:
        known = ", ".join(f"{e} ({n})" for e, n in EXTENSIONS.items())
        raise TableFormatError(f"{path}: unknown table extension {ext!r}; known: {known}") from None


def read_table(path: str | os.PathLike, format: str | None = None,
               max_values: int = MAX_READ_VALUES) -> BrdfTable:
    """Read a table file of any known format: a regular file holding at most ``max_values``
    values (:data:`usd_brdf.table.formats.exr.MAX_READ_VALUES`), refused from its header."""
    path = Path(path)
    fmt = format_of(path, format)
    open_regular(path, "table file", TableFormatError).close()
    return READERS[fmt](path, max_values=max_values)


#: Formats that store isotropic BRDFs only (and the parameterization they hold).
ISOTROPIC_FORMATS = {"merl": "halfDifferenceIsotropic", "mbsdf": "incidentOutgoingIsotropic"}


def write_table(table: BrdfTable, path: str | os.PathLike, format: str | None = None,
                isotropize: bool = False) -> None:
    """Write a table file of any known format, atomically.

    An anisotropic table is refused by an isotropic format (:func:`refuse_isotropizing`)
    and nothing is written, unless ``isotropize`` accepts its azimuthal average.
    """
    fmt = format_of(path, format)
    if not isotropize:
        refuse_isotropizing(table, path, fmt)
    WRITERS[fmt](table, Path(path))


def refuse_isotropizing(table: BrdfTable, path: str | os.PathLike, fmt: str) -> None:
    """Raise when ``fmt`` stores isotropic BRDFs only (MERL, ``.mbsdf``) and ``table`` is
    anisotropic (:func:`usd_brdf.table.isotropy.is_anisotropic`), stating the loss: the
    median and p95 relative difference between the table and its azimuthal average."""
    from ..isotropy import is_anisotropic, isotropy_loss

    if fmt not in ISOTROPIC_FORMATS:
        return
    loss = isotropy_loss(table)
    if is_anisotropic(loss):
        raise TableFormatError(
            f"{path}: {fmt} stores isotropic BRDFs ({ISOTROPIC_FORMATS[fmt]}) and this {table.parameterization} "
            f"table is anisotropic: its azimuthal average differs by {loss['median']:.1%} median, "
            f"{loss['p95']:.1%} p95; pass --isotropize to write the average anyway")


__all__ = ["read_table", "write_table", "format_of", "READERS", "WRITERS", "EXTENSIONS", "ISOTROPIC_FORMATS",
           "refuse_isotropizing",
           "read_table_exr", "write_table_exr", "read_table_merl", "write_table_merl",
           "read_table_mbsdf", "write_table_mbsdf"]
