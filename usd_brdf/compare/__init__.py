"""CG-versus-photo approvals: images into one colour space, perceptual metrics per
region, thresholds and a verdict, reports, and batch approvals on Dask."""

from ..errors import UsdBrdfError


class CompareError(UsdBrdfError):
    """An input to a comparison is missing, unreadable or inconsistent."""


#: Largest TOML file read (thresholds, manifests): 1 MiB.
MAX_TOML_BYTES = 1 << 20


def load_toml(path, what: str) -> dict:
    """A TOML file's tables, read through :func:`usd_brdf.readers.read_toml`: a regular UTF-8
    file of at most :data:`MAX_TOML_BYTES`; anything else is a CompareError naming it."""
    from pathlib import Path

    from ..readers import read_toml

    path = Path(path)
    if not path.exists() and not path.is_symlink():
        raise CompareError(f"{path}: {what} not found")
    return read_toml(path, what, CompareError, MAX_TOML_BYTES)
