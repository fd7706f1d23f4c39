"""Raw measurements: the RawSamples model and its native .npz file."""

from .samples import ANGLES, Flag, RawError, RawSamples, read_raw_npz, write_raw_npz

__all__ = ["ANGLES", "Flag", "RawError", "RawSamples", "read_raw_npz", "write_raw_npz"]
