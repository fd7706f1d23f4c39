"""Raw measurements: the RawSamples model, its native .npz file, CSV import/export, structure."""

from .samples import ANGLES, Flag, RawError, RawSamples, read_raw_npz, write_raw_npz

__all__ = ["ANGLES", "Flag", "RawError", "RawSamples", "read_raw_npz", "write_raw_npz"]
