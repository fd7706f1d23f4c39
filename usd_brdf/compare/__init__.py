"""CG-versus-photo approvals: images into one colour space, perceptual metrics per
region, thresholds and a verdict, reports, and batch approvals on Dask."""

from ..errors import UsdBrdfError


class CompareError(UsdBrdfError):
    """An input to a comparison is missing, unreadable or inconsistent."""


def load_toml(path, what: str) -> dict:
    """A TOML file's tables; a missing or malformed file is a CompareError naming it."""
    import tomllib
    from pathlib import Path

    path = Path(path)
    try:
        return tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise CompareError(f"{path}: {what} not found") from None
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as exc:
        raise CompareError(f"{path}: not valid TOML: {exc}") from None
