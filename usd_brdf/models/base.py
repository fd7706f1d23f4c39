"""The analytic BRDF interface shared by every model.

A model evaluates ``f(wi, wo)`` for arrays of local-frame direction pairs
(``(N, 3)``, normal +Z, tangent +X; see :mod:`usd_brdf.frames`). ``eval`` returns
``(N, C)`` values in 1/sr, linear, *without* the cosine; ``eval_cos`` multiplies
by ``cos(theta_i)``. Pairs with either direction at or below the horizon give 0.
RGB models state their OCIO colour space in ``color_space``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


RGB = ("R", "G", "B")
from ..color.names import LINEAR_REC709


def as_rgb(value) -> np.ndarray:
    """A colour parameter as a float64 ``(3,)`` array (a scalar means grey)."""
    v = np.asarray(value, dtype=np.float64)
    return np.broadcast_to(v, (3,)).copy() if v.ndim == 0 else v.reshape(3)


class BrdfModel:
    """Base class: subclasses implement :meth:`_eval_upper` for upper-hemisphere pairs."""

    name: str = "model"
    channels: tuple[str, ...] = RGB
    color_space: str = LINEAR_REC709

    def eval(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        """``f(wi, wo)`` in 1/sr, no cosine, shape ``(N, C)``; 0 below the horizon."""
        wi = np.atleast_2d(np.asarray(wi, dtype=np.float64))
        wo = np.atleast_2d(np.asarray(wo, dtype=np.float64))
        wi, wo = np.broadcast_arrays(wi, wo)
        out = np.zeros((wi.shape[0], len(self.channels)))
        up = (wi[:, 2] > 0.0) & (wo[:, 2] > 0.0)
        if np.any(up):
            out[up] = self._eval_upper(wi[up], wo[up])
        return out

    def eval_cos(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        """``f(wi, wo) * cos(theta_i)``, shape ``(N, C)``: the integrand of reflected radiance."""
        wi = np.atleast_2d(np.asarray(wi, dtype=np.float64))
        return self.eval(wi, wo) * np.maximum(wi[:, 2:3], 0.0)

    def _eval_upper(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        raise NotImplementedError(f"{type(self).__name__} must implement _eval_upper")

    def __add__(self, other: "BrdfModel") -> "SumModel":
        return SumModel((self, other))


@dataclass(frozen=True)
class SumModel(BrdfModel):
    """The sum of several lobes (a non-layered mixture; albedos add)."""

    lobes: tuple[BrdfModel, ...]
    name: str = "sum"

    def _eval_upper(self, wi, wo):
        return sum(lobe._eval_upper(wi, wo) for lobe in self.lobes)

    def __add__(self, other):
        return SumModel(self.lobes + (other,), self.name)


def named(model: BrdfModel, name: str) -> BrdfModel:
    """``model`` with its ``name`` set (models are frozen dataclasses)."""
    object.__setattr__(model, "name", name)
    return model
