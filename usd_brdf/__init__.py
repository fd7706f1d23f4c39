"""usd_brdf: measured BRDFs from reflectometer data to colour-managed USD material assets."""

from .errors import UsdBrdfError

__version__ = "0.2.0"
__all__ = ["UsdBrdfError", "__version__"]
