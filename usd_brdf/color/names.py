"""Names of OCIO colour spaces, from the pinned built-in config.

The default config is pinned to a built-in URI (not ``ocio://default``) so that
results do not change when OCIO is upgraded; ``$OCIO`` overrides it.
"""

DEFAULT_CONFIG_URI = "ocio://cg-config-v2.2.0_aces-v1.3_ocio-v2.4"
LINEAR_REC709 = "Linear Rec.709 (sRGB)"
ACESCG = "ACEScg"
