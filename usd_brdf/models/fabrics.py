"""Ground-truth fabrics: the simulator's "real" costume samples.

Each fabric is a sum of published lobes (see each function), chosen so that it is
reciprocal, energy-conserving (directional albedo <= 1 in every channel, checked
numerically in tests/models) and shows a feature UsdPreviewSurface cannot express:
anisotropy, retro-reflection, or sheen. Colours are linear Rec.709 (sRGB) primaries.
The tangent +X is the warp thread.
"""

from __future__ import annotations

from .base import BrdfModel, named
from .diffuse import OrenNayar
from .lambert import Lambert
from .microfacet import GGX
from .sheen import CharlieSheen, RetroLobe


def silk_lining() -> BrdfModel:
    """Shot-silk lining: strongly anisotropic, two thread-direction lobes, coloured sheen.

    Follows the yarn structure of Irawan & Marschner, "Specular Reflection from Woven
    Cloth", ACM TOG 2012: warp and weft yarns each reflect in a highlight elongated
    across their own direction. Each yarn family is modelled as an anisotropic GGX
    lobe (Walter et al. 2007, Heitz 2014) narrow along the thread and wide across it.
    A satin lining is warp-faced, so the warp (+X, crimson) lobe dominates the weft
    (+Y, gold) one; the highlight changes colour with azimuth (shot silk), over a
    dark crimson Lambertian base.
    """
    warp = GGX(alpha_x=0.06, alpha_y=0.50, f0=1.0, weight=(0.70, 0.19, 0.16), name="warp")
    weft = GGX(alpha_x=0.35, alpha_y=0.08, f0=1.0, weight=(0.18, 0.15, 0.04), name="weft")
    base = Lambert(albedo=(0.06, 0.012, 0.02), name="base")
    return named(warp + weft + base, "silk_lining")


def cotton_shirt() -> BrdfModel:
    """Pale blue cotton shirting: rough diffuse with a grazing sheen.

    Oren-Nayar rough diffuse (Oren & Nayar 1994) plus the Charlie sheen of Estevez &
    Kulla (2017) for the fibres that stand off the weave and light up at grazing.
    """
    base = OrenNayar(albedo=(0.52, 0.60, 0.72), sigma=0.45, name="base")
    sheen = CharlieSheen(color=(0.22, 0.24, 0.27), roughness=0.45, name="sheen")
    return named(base + sheen, "cotton_shirt")


def wool_suit() -> BrdfModel:
    """Charcoal-navy worsted wool: dark, with a retro-reflective fuzz.

    Oren-Nayar rough diffuse (Oren & Nayar 1994) with a high slope deviation, a
    Lafortune retro-reflective lobe (Lafortune et al. 1997) for the back-scattering
    fuzz, and a faint Charlie sheen (Estevez & Kulla 2017) at grazing.
    """
    base = OrenNayar(albedo=(0.045, 0.05, 0.075), sigma=0.9, name="base")
    fuzz = RetroLobe(albedo=(0.05, 0.055, 0.07), exponent=6.0, name="fuzz")
    sheen = CharlieSheen(color=(0.05, 0.05, 0.06), roughness=0.8, name="sheen")
    return named(base + fuzz + sheen, "wool_suit")
