"""The EXR header of every lighting file: merged brackets, lat-long probes, metered probes, plates.

One home for the keys (docs/lighting.md specifies them). Every file holds linear
RGB, float32, zip-compressed, with ``usdBrdf:colorSpace`` and ``oiio:ColorSpace``
naming its OCIO colour space. Structured values are JSON strings (OpenImageIO drops
``double`` and long ``int`` arrays from EXR headers):

==========================  ===============  ==============================================
key                         file             value (JSON)
==========================  ===============  ==============================================
``usdBrdf:bracket``         merged bracket   ``files`` (names), ``times_s``, ``bits``,
                                             ``clipped_fraction``, ``response`` (or null)
``usdBrdf:probe``           lat-long probe   ``convention``, ``balls``, ``filled_fraction``,
                                             ``reflectance``
``usdBrdf:meter``           metered probe    ``irradiance_up_rgb``, ``scale_rgb``, ``source``
``usdBrdf:plateCalibration`` calibrated plate ``method``, ``matrix`` (3x3), ``residual_de2000``,
                                             ``source``, ``source_sha256``, ``source_colorspace``
==========================  ===============  ==============================================
"""

from __future__ import annotations

#: The lat-long orientation written into ``usdBrdf:probe`` (see :mod:`usd_brdf.latlong`).
CONVENTION = "UsdLux DomeLight lat-long (+Y up, -Z at u = 0, +X at u = 1/4)"
BRACKET, PROBE, METER, PLATE = "usdBrdf:bracket", "usdBrdf:probe", "usdBrdf:meter", "usdBrdf:plateCalibration"


def linear_rgb(color_space: str, key: str, value: dict) -> dict:
    """The header of a linear RGB lighting file in ``color_space`` with one structured ``key``."""
    return {"compression": "zip", "usdBrdf:colorSpace": color_space, "oiio:ColorSpace": color_space, key: value}


def probe_record(balls: list[str], filled_fraction: float, reflectance: float) -> dict:
    """``usdBrdf:probe``: how a lat-long probe was made (the UsdLux DomeLight convention)."""
    return {"convention": CONVENTION, "balls": balls, "filled_fraction": float(filled_fraction),
            "reflectance": float(reflectance)}
