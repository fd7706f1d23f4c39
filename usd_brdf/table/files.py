"""Table files as stage functions: convert one format to another, with the energy policy.

:func:`apply_energy` is the energy rule every table writer shares (``resample``,
``table convert``): a directional albedo above 1 + 0.02 is reported, or with
``clamp`` the offending incident rows are scaled to albedo 1 (recorded in the
provenance; :mod:`usd_brdf.table.energy`).
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from .brdf_table import BrdfTable
from .energy import check_energy, clamp_energy
from .formats import ISOTROPIC_FORMATS, format_of, read_table, refuse_isotropizing, write_table
from .formats.exr import MAX_READ_VALUES

ENERGY_MODES = ("warn", "clamp")


@dataclass(frozen=True)
class EnergyNote:
    """What :func:`apply_energy` found: a line for stdout (clamped) or stderr (a warning)."""

    line: str
    is_warning: bool


def apply_energy(table: BrdfTable, mode: str, what: str) -> tuple[BrdfTable, EnergyNote | None]:
    """``table`` checked for energy gain; with ``mode == "clamp"`` the gaining rows scaled to 1."""
    if mode not in ENERGY_MODES:
        raise ValueError(f"energy mode {mode!r}: expected one of {ENERGY_MODES}")
    check = check_energy(table)
    if not check.gains:
        return table, None
    if mode == "clamp":
        table, rows = clamp_energy(table, check)
        return table, EnergyNote(f"energy: directional albedo {check.worst:.3f} at {check.where()}; {rows} "
                                 f"incident row(s) scaled to albedo 1 (--energy clamp)", False)
    return table, EnergyNote(check.warning(what), True)


@dataclass(frozen=True)
class Converted:
    """What :func:`convert_file` wrote."""

    output: Path
    format: str
    written: str                    # the parameterization in the file
    source: str                     # the table's own parameterization
    reciprocity: tuple[float, float] | None = None   # error before and after --reciprocal
    energy: EnergyNote | None = None

    def notes(self) -> list[str]:
        """Lines printed before the summary."""
        if self.reciprocity is None:
            return []
        before, after = self.reciprocity
        return [f"reciprocal part taken: reciprocity error {before:.4g} -> {after:.2g}"]

    def summary(self) -> str:
        resampled = f", resampled from {self.source}" if self.written != self.source else ""
        return f"wrote {self.output} ({self.format}, {self.written}{resampled})"


def convert_file(source: str | os.PathLike, output: str | os.PathLike, reciprocal: bool = False,
                 isotropize: bool = False, energy: str = "warn", max_values: int = MAX_READ_VALUES) -> Converted:
    """Convert a table file by extension (.exr, .binary, .mbsdf).

    An anisotropic table is refused by the isotropic formats unless ``isotropize``
    (the message states the loss); ``reciprocal`` stores ``(f(wi,wo) + f(wo,wi))/2``.
    """
    fmt = format_of(output)  # an unknown extension fails before anything is read
    table = read_table(source, max_values=max_values)
    reciprocity = None
    if reciprocal:
        table = table.reciprocal()
        reciprocity = (table.provenance.get("reciprocal", {}).get("error_before", 0.0), table.reciprocity_error())
    if not isotropize:
        refuse_isotropizing(table, output, fmt)  # before anything else is written
    table, note = apply_energy(table, energy, str(output))
    write_table(table, output, isotropize=True)
    return Converted(Path(output), fmt, ISOTROPIC_FORMATS.get(fmt, table.parameterization), table.parameterization,
                     reciprocity, note)
