"""The resample stage as a file function: a raw ``.npz`` to a table file.

:func:`resample_file` records in the table's provenance what a published asset
needs to trace it back: the raw file's name and SHA-256 (``raw_file``,
``raw_sha256``, read by ``publish`` into ``usdBrdf:rawDigest``) and the grid as
given, besides :func:`usd_brdf.resample.resample`'s own diagnostics.
"""

from __future__ import annotations

import hashlib
import os
from dataclasses import dataclass, field
from pathlib import Path

from ..raw import read_raw_npz
from ..raw.samples import MAX_SAMPLES
from ..table.files import EnergyNote, apply_energy
from ..table.formats import write_table
from .grid import parse_grid
from .pipeline import resample


@dataclass(frozen=True)
class Resampled:
    """What :func:`resample_file` wrote; ``info`` is ``provenance["resample"]``."""

    out: Path
    shape: tuple[int, ...]
    parameterization: str
    info: dict = field(repr=False)
    energy: EnergyNote | None = None

    def summary(self) -> str:
        return (f"wrote {self.out}: {' x '.join(str(n) for n in self.shape)} {self.parameterization} table, "
                f"{self.info['cells_measured_fraction']:.1%} of cells measured, "
                f"residual vs samples median {self.info['residual_vs_samples']['median']:.2%}")

    def notes(self) -> list[str]:
        """One line each for what a user must know: grid advice, isotropy, fallbacks."""
        info = self.info
        lines = list(info.get("grid_advice", []))
        iso = info.get("isotropy", {})
        if iso.get("isotropic"):
            lines.append(f"isotropic ({iso['reason']}): {iso['mirrored_samples']} mirrored samples complete the scan")
        elif iso.get("half_hemisphere"):
            lines.append("warning: every incident direction covers one half of the outgoing hemisphere and "
                         "--isotropic no was given: the other half is extrapolated")
        fallback = info.get("fallback", [])
        if fallback:
            where = "; ".join(f"{f['where']}: {f['reason']} ({f['fraction']:.0%} of its directions)"
                              for f in fallback)
            lines.append(f"warning: {info['method']} fell back to the scattered baseline at {len(fallback)} of "
                         f"{info['incident_directions']} incident directions: {where}")
        return lines


def file_sha256(path: str | os.PathLike) -> str:
    """The SHA-256 of a file's bytes, read in 1 MiB blocks."""
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def resample_file(raw: str | os.PathLike, grid: str, out: str | os.PathLike, method: str = "nurbs",
                  radius: str = "log", workers: int | None = None, isotropic: str = "auto",
                  energy: str = "warn", progress=None, max_samples: int = MAX_SAMPLES) -> Resampled:
    """Resample ``raw`` (RawSamples .npz) onto ``grid`` into the table file ``out``.

    ``grid`` is the CLI's text (``theta_i=0:80:5,...`` in degrees, or a TOML file);
    the other arguments are :func:`usd_brdf.resample.resample`'s and the energy rule
    of :func:`usd_brdf.table.files.apply_energy`.
    """
    samples = read_raw_npz(raw, max_samples=max_samples)
    parameterization, axes = parse_grid(grid)
    table = resample(samples, parameterization, axes, method=method, radius=radius, workers=workers,
                     progress=progress, where=str(raw), isotropic=isotropic)
    info = {**table.provenance["resample"], "raw_file": Path(raw).name, "raw_sha256": file_sha256(raw),
            "grid": str(grid)}
    table, note = apply_energy(table.replace(provenance={**table.provenance, "resample": info}), energy, str(out))
    write_table(table, out)
    return Resampled(Path(out), tuple(table.shape), parameterization, info, note)
