"""Analytic BRDFs: reference models, the simulator's ground-truth fabrics.

``get_model(name)`` returns a model by registry name; every model evaluates
``f(wi, wo)`` in 1/sr without the cosine (see :mod:`usd_brdf.models.base`).
"""

from __future__ import annotations

from collections.abc import Callable

from ..errors import ModelError
from ..hemisphere import directional_albedo
from .base import BrdfModel, SumModel
from .diffuse import OrenNayar
from .fabrics import cotton_shirt, silk_lining, wool_suit
from .lambert import Lambert
from .microfacet import GGX, RoughConductor
from .sheen import CharlieSheen, RetroLobe

MODELS: dict[str, Callable[[], BrdfModel]] = {
    "lambert": lambda: Lambert(albedo=0.5),
    "ggx": lambda: GGX(alpha_x=0.2, alpha_y=0.2, f0=0.9),
    "ggx_sharp": lambda: GGX(alpha_x=0.05, alpha_y=0.05, f0=0.9, name="ggx_sharp"),
    "ggx_alpha_0.1": lambda: GGX(alpha_x=0.1, alpha_y=0.1, f0=0.9, name="ggx_alpha_0.1"),
    "rough_gold": lambda: RoughConductor(alpha_x=0.3, alpha_y=0.3, name="rough_gold"),
    "silk_lining": silk_lining,
    "cotton_shirt": cotton_shirt,
    "wool_suit": wool_suit,
    # An isotropic coating like the real measured ones: a rough dielectric (GGX alpha 0.1,
    # f0 0.04) over a dark red diffuse base; its values span about four decades.
    "coating": lambda: SumModel((GGX(alpha_x=0.1, alpha_y=0.1, f0=0.04), Lambert(albedo=(0.12, 0.03, 0.02))),
                                name="coating"),
}


def get_model(name: str) -> BrdfModel:
    """The registered model ``name``; an unknown name raises with the known ones listed."""
    try:
        factory = MODELS[name]
    except KeyError:
        raise ModelError(f"unknown model {name!r}; known models: {', '.join(sorted(MODELS))}") from None
    return factory()


__all__ = [
    "BrdfModel", "SumModel", "Lambert", "GGX", "RoughConductor", "OrenNayar", "CharlieSheen", "RetroLobe",
    "silk_lining", "cotton_shirt", "wool_suit", "MODELS", "get_model", "directional_albedo",
]
