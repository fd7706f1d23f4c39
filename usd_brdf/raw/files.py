"""Raw-sample files as stage functions: CSV import and export, spectral to RGB.

Each returns a frozen result whose ``summary()`` is the line the CLI prints.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

from .csv_io import MAX_CSV_BYTES, MAX_ROWS, read_raw_csv, write_raw_csv
from .samples import MAX_SAMPLES, read_raw_npz, write_raw_npz
from .spectral import samples_to_rgb


@dataclass(frozen=True)
class RawWritten:
    """A raw file written: its path, sample count, channels and colour space."""

    out: Path
    samples: int
    channels: tuple[str, ...]
    color_space: str
    detail: str = ""

    def summary(self) -> str:
        if self.detail:
            return f"wrote {self.out}: {self.samples} samples, {self.detail}"
        return f"wrote {self.out}: {self.samples} samples, channels {', '.join(self.channels)} ({self.color_space})"


def import_csv_file(csv: str | os.PathLike, out: str | os.PathLike, radians: bool = False,
                    color_space: str | None = None, material: str | None = None,
                    to_rgb: str | None = None, max_rows: int = MAX_ROWS, max_bytes: int = MAX_CSV_BYTES) -> RawWritten:
    """A CSV of raw samples (docs/raw-format.md) to a RawSamples ``.npz``; spectral columns
    folded to RGB in ``to_rgb`` when given."""
    samples = read_raw_csv(csv, radians=radians, color_space=color_space, material=material, max_bytes=max_bytes,
                           max_rows=max_rows)
    if to_rgb:
        samples = samples_to_rgb(samples, to_rgb)
    write_raw_npz(samples, out)
    return RawWritten(Path(out), len(samples), tuple(samples.channels), samples.color_space)


@dataclass(frozen=True)
class CsvWritten:
    out: Path
    samples: int

    def summary(self) -> str:
        return f"wrote {self.out}: {self.samples} samples"


def export_csv_file(raw: str | os.PathLike, out: str | os.PathLike, radians: bool = False,
                    max_samples: int = MAX_SAMPLES) -> CsvWritten:
    """A RawSamples ``.npz`` to CSV (degrees unless ``radians``)."""
    samples = read_raw_npz(raw, max_samples=max_samples)
    write_raw_csv(samples, out, radians=radians)
    return CsvWritten(Path(out), len(samples))


def to_rgb_file(raw: str | os.PathLike, out: str | os.PathLike, color_space: str,
                max_samples: int = MAX_SAMPLES) -> RawWritten:
    """Spectral samples (``400nm, ...`` channels) folded to R, G, B in ``color_space``."""
    samples = samples_to_rgb(read_raw_npz(raw, max_samples=max_samples), color_space)
    write_raw_npz(samples, out)
    lam = samples.provenance["spectral_source"]["wavelengths_nm"]
    return RawWritten(Path(out), len(samples), tuple(samples.channels), samples.color_space,
                      f"{len(lam)} bands {lam[0]:g}-{lam[-1]:g} nm folded to R, G, B ({samples.color_space})")
