"""BrdfTable: a regular grid of BRDF values on named axes, with fast multilinear lookup.

Values are ``f(wi, wo)`` in 1/sr, linear, without the cosine, float32, finite and
non-negative, shaped ``(*axis_sizes, C)``. Axis coordinates are explicit (radians)
and may be non-uniform. An optional ``confidence`` grid (same axis sizes, in [0, 1])
says how well the measurement supports each node (1 = measured densely, 0 = filled
in). All arrays are read-only: a table is loaded once and shared.

Directions are local-frame unit vectors (normal +Z, tangent +X; see
:mod:`usd_brdf.frames`); see :mod:`usd_brdf.table.parameterization` for the axes.

>>> from usd_brdf.models import Lambert
>>> t = BrdfTable.from_model(Lambert(albedo=0.5), "incidentOutgoingIsotropic", (8, 8, 9))
>>> round(float(t.eval([[0, 0, 1]], [[0.6, 0, 0.8]])[0, 0]) * 3.141592653589793, 6)
0.5
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from ..color.names import LINEAR_REC709
from ..errors import TableError
from ..frames import spherical_to_direction
from ..hemisphere import cosine_hemisphere, directional_albedo
from . import lookup
from .parameterization import Parameterization, get_parameterization

UNITS = "1/sr"
#: The colour-space field of a table whose channels are wavelengths ("550nm", ...).
SPECTRAL = "spectral"
MAX_CELLS = 1 << 31  # about 8 GB of float32 RGB: nothing real is larger
#: The largest BRDF value a table file may hold, 1/sr: far above any measured peak (a GGX lobe of
#: roughness 0.001 peaks near 3e5), far below what a flipped high exponent bit makes of a value.
MAX_VALUE = 1e7
_UNIFORM_RTOL = 1e-9


def _readonly(a: np.ndarray) -> np.ndarray:
    """A C-contiguous read-only array: shared as is if already read-only, else a private copy.

    Copying keeps the caller's array writeable and the table immune to later writes to it.
    """
    if not a.flags.writeable and a.flags.c_contiguous:
        return a
    a = np.array(a, order="C", copy=True)
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Axis:
    """One table axis: its name, node coordinates (radians, strictly increasing) and period."""

    name: str
    values: np.ndarray
    period: float | None = None

    def __post_init__(self):
        object.__setattr__(self, "values", _readonly(np.asarray(self.values, dtype=np.float64)))

    def __len__(self) -> int:
        return len(self.values)

    @property
    def inv_step(self) -> float:
        """1 / node spacing for uniform axes, 0 for non-uniform ones (binary search)."""
        v = self.values
        if len(v) < 2:
            return 0.0
        step = np.diff(v)
        if np.allclose(step, step[0], rtol=_UNIFORM_RTOL, atol=0.0):
            return float((len(v) - 1) / (v[-1] - v[0]))
        return 0.0

    def to_json(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "values": [float(x) for x in self.values],
            "periodic": self.period is not None,
            "period": self.period,
        }

    def __eq__(self, other) -> bool:
        return (
            isinstance(other, Axis)
            and self.name == other.name
            and self.period == other.period
            and np.array_equal(self.values, other.values)
        )


def regular_axes(parameterization: str, shape: tuple[int, ...]) -> tuple[Axis, ...]:
    """Uniform axes for ``parameterization`` with ``shape`` nodes.

    Clamped axes get cell centres ``lo + (k + 0.5)(hi - lo)/n`` (never exactly at the
    horizon, where f is singular for many models); periodic axes get ``k * period / n``.
    """
    p = get_parameterization(parameterization)
    if len(shape) != p.ndim:
        raise TableError(f"{parameterization}: needs {p.ndim} axis sizes, got {len(shape)}: {shape}")
    axes = []
    for dom, n in zip(p.domains, shape):
        n = int(n)
        if n < 1:
            raise TableError(f"{parameterization}: axis {dom.name} needs >= 1 node, got {n}")
        if dom.period is not None:
            vals = np.arange(n) * (dom.period / n) + dom.lo
        else:
            vals = dom.lo + (np.arange(n) + 0.5) * ((dom.hi - dom.lo) / n)
        axes.append(Axis(dom.name, vals, dom.period))
    return tuple(axes)


@dataclass(frozen=True, eq=False)
class BrdfTable:
    """A tabulated BRDF; see the module docstring for units and conventions."""

    parameterization: str
    axes: tuple[Axis, ...]
    values: np.ndarray
    channels: tuple[str, ...] = ("R", "G", "B")
    color_space: str = LINEAR_REC709
    confidence: np.ndarray | None = None
    provenance: dict[str, Any] = field(default_factory=dict)
    units: str = UNITS

    def __post_init__(self):
        object.__setattr__(self, "axes", tuple(self.axes))
        object.__setattr__(self, "channels", tuple(self.channels))
        self._check_axes()
        values = np.asarray(self.values)
        shape = self.shape + (len(self.channels),)
        if values.shape != shape:
            raise TableError(f"values: expected shape {shape} (axes x channels), got {values.shape}")
        values = values.astype(np.float32, copy=False)
        _check_values(values, "values")
        object.__setattr__(self, "values", _readonly(values))
        if self.confidence is not None:
            conf = np.asarray(self.confidence).astype(np.float32, copy=False)
            if conf.shape != self.shape:
                raise TableError(f"confidence: expected shape {self.shape}, got {conf.shape}")
            if not np.all((conf >= 0.0) & (conf <= 1.0)):
                raise TableError("confidence: values must lie in [0, 1]")
            object.__setattr__(self, "confidence", _readonly(conf))
        if self.units != UNITS:
            raise TableError(f"units: expected {UNITS!r}, got {self.units!r}")
        self._check_channels()
        json.dumps(self.provenance)  # provenance must be JSON-serialisable

    # --- structure -------------------------------------------------------------

    @property
    def param(self) -> Parameterization:
        return get_parameterization(self.parameterization)

    @property
    def shape(self) -> tuple[int, ...]:
        """Node counts along the axes (without the channel axis)."""
        return tuple(len(a) for a in self.axes)

    @property
    def n_cells(self) -> int:
        return int(np.prod(self.shape))

    def axis(self, name: str) -> Axis:
        for a in self.axes:
            if a.name == name:
                return a
        raise TableError(f"table has no axis {name!r}; axes are {[a.name for a in self.axes]}")

    @property
    def wavelengths(self) -> np.ndarray | None:
        """Channel wavelengths in nm for a spectral table, else ``None``."""
        w = [wavelength_of(c) for c in self.channels]
        return None if any(x is None for x in w) else np.array(w)

    def _check_channels(self) -> None:
        if not self.channels or len(set(self.channels)) != len(self.channels):
            raise TableError(f"channels: need distinct names, got {list(self.channels)}")
        if "confidence" in self.channels:
            raise TableError("channels: 'confidence' is reserved for the confidence grid")
        if self.wavelengths is not None:
            if self.color_space != SPECTRAL:
                raise TableError(f"color_space: channels are wavelengths, expected {SPECTRAL!r}, "
                                 f"got {self.color_space!r}")
        elif not self.color_space or self.color_space == SPECTRAL:
            raise TableError(f"color_space: channels {list(self.channels)} need a named OCIO colour space, "
                             f"got {self.color_space!r}")

    def _check_axes(self) -> None:
        p = get_parameterization(self.parameterization)
        names = tuple(a.name for a in self.axes)
        if names != p.axis_names:
            raise TableError(f"{self.parameterization}: axes must be {p.axis_names}, got {names}")
        for a, dom in zip(self.axes, p.domains):
            check_axis(a, dom)
        if np.prod([float(len(a)) for a in self.axes]) > MAX_CELLS:
            raise TableError(f"table has {self.shape} cells, more than the limit of {MAX_CELLS}")

    # --- lookup ----------------------------------------------------------------

    def coords(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        """Folded coordinates ``(N, ndim)`` of direction pairs (compiled; equals ``param.coords``)."""
        wi, wo = _direction_pairs(wi, wo)
        out = np.empty((wi.shape[0], len(self.axes)))
        lookup.COORD_KERNELS[len(self.axes)](lookup.KIND[self.parameterization], wi, wo, out)
        return out

    def eval(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        """``f(wi, wo)`` in 1/sr, no cosine, float32 ``(N, C)``; 0 where either is below the horizon.

        ``wi``, ``wo``: ``(N, 3)`` unit vectors in the local frame (or one ``(3,)``
        direction broadcast against the other). Multilinear in the table's axes.
        """
        return self._eval_grid(self.values.reshape(self.n_cells, -1), wi, wo)

    def _eval_grid(self, flat_values: np.ndarray, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        """Fused direction -> coordinate -> multilinear lookup of ``(cells, C)`` values."""
        wi, wo = _direction_pairs(wi, wo)
        out = np.empty((wi.shape[0], flat_values.shape[1]), dtype=np.float32)
        lookup.EVAL_KERNELS[self.parameterization](wi, wo, *self._kernel_axes, flat_values, out)
        return out

    def eval_cos(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        """``f(wi, wo) * cos(theta_i)``, float32 ``(N, C)``."""
        wi = np.atleast_2d(np.asarray(wi, dtype=np.float64))
        return self.eval(wi, wo) * np.maximum(wi[:, 2:3], 0.0).astype(np.float32)

    def eval_coords(self, coords: np.ndarray) -> np.ndarray:
        """Multilinear lookup at folded axis coordinates ``(N, ndim)`` (radians) -> float32 ``(N, C)``."""
        return self._interp(self.values.reshape(self.n_cells, -1), coords)

    def confidence_at(self, wi: np.ndarray, wo: np.ndarray) -> np.ndarray:
        """Interpolated confidence ``(N,)`` in [0, 1] (0 below the horizon); ones without a confidence grid."""
        if self.confidence is None:
            return np.ones(len(_direction_pairs(wi, wo)[0]), dtype=np.float32)
        return self._eval_grid(self.confidence.reshape(-1, 1), wi, wo)[:, 0]

    def _interp(self, flat_values: np.ndarray, coords: np.ndarray) -> np.ndarray:
        coords = np.ascontiguousarray(np.atleast_2d(coords), dtype=np.float64)
        if coords.ndim != 2 or coords.shape[1] != len(self.axes):
            raise TableError(f"coordinates must be (N, {len(self.axes)}), got {coords.shape}")
        if not np.all(np.isfinite(coords)):
            raise TableError(f"coordinates: {int((~np.isfinite(coords)).sum())} non-finite values")
        out = np.empty((coords.shape[0], flat_values.shape[1]), dtype=np.float32)
        kernel = lookup.INTERP_KERNELS[len(self.axes)]
        kernel(coords, *self._kernel_axes, flat_values, out)
        return out

    @property
    def _kernel_axes(self):
        cached = self.__dict__.get("_axes_packed")
        if cached is None:
            sizes = np.array([len(a) for a in self.axes], dtype=np.int64)
            starts = np.concatenate([[0], np.cumsum(sizes)[:-1]]).astype(np.int64)
            nodes = np.concatenate([a.values for a in self.axes])
            periods = np.array([a.period or 0.0 for a in self.axes])
            inv_steps = np.array([a.inv_step for a in self.axes])
            cached = (nodes, starts, sizes, periods, inv_steps)
            object.__setattr__(self, "_axes_packed", cached)
        return cached

    # --- construction ----------------------------------------------------------

    @classmethod
    def from_function(
        cls,
        f,
        parameterization: str,
        axes: tuple[Axis, ...] | tuple[int, ...],
        channels: tuple[str, ...] = ("R", "G", "B"),
        color_space: str = LINEAR_REC709,
        provenance: dict[str, Any] | None = None,
    ) -> "BrdfTable":
        """Tabulate ``f(wi, wo) -> (N, C)`` (1/sr, no cosine) at every node of the grid.

        ``axes`` is a tuple of :class:`Axis` or of node counts (then :func:`regular_axes`).
        """
        if all(isinstance(a, (int, np.integer)) for a in axes):
            axes = regular_axes(parameterization, tuple(axes))
        values = tabulate(f, parameterization, axes, len(channels))
        return cls(parameterization, axes, values, channels, color_space, provenance=dict(provenance or {}))

    @classmethod
    def from_model(cls, model, parameterization: str, axes) -> "BrdfTable":
        """Tabulate an analytic model (see :mod:`usd_brdf.models`) exactly at the grid nodes."""
        return cls.from_function(
            model.eval, parameterization, axes, model.channels, model.color_space,
            provenance={"source": "model", "model": model.name},
        )

    def resampled(self, parameterization: str, axes) -> "BrdfTable":
        """This table looked up at the nodes of another grid (confidence resampled too)."""
        out = BrdfTable.from_function(self.eval, parameterization, axes, self.channels,
                                      self.color_space, provenance=dict(self.provenance))
        if self.confidence is None:
            return out
        conf = tabulate(lambda wi, wo: self.confidence_at(wi, wo)[:, None], parameterization, out.axes, 1)
        return out.replace(confidence=conf[..., 0])

    def reciprocal(self) -> "BrdfTable":
        """The reciprocal part ``(f(wi, wo) + f(wo, wi)) / 2`` on the same nodes.

        Measured tables are never exactly reciprocal (see :meth:`reciprocity_error`);
        this is the explicit, recorded way to make one so. Where the incident and
        outgoing axes are identical the swap is a transpose of the grid (exact);
        otherwise the swapped table is looked up at the nodes. Confidence becomes the
        lower of the two. ``halfDifferenceIsotropic`` tables are reciprocal by
        construction and come back unchanged.
        """
        if self.parameterization == "halfDifferenceIsotropic":
            return self
        swap = self._swap_axes()
        if swap is not None:
            values = 0.5 * (self.values + self.values.transpose(*swap, len(swap)))
            conf = None if self.confidence is None else np.minimum(self.confidence, self.confidence.transpose(*swap))
        else:
            def averaged(wi, wo):
                return 0.5 * (self.eval(wi, wo) + self.eval(wo, wi))

            def lower_confidence(wi, wo):
                return np.minimum(self.confidence_at(wi, wo), self.confidence_at(wo, wi))[:, None]

            values = tabulate(averaged, self.parameterization, self.axes, len(self.channels))
            conf = None
            if self.confidence is not None:
                conf = tabulate(lower_confidence, self.parameterization, self.axes, 1)[..., 0]
        provenance = dict(self.provenance)
        provenance["reciprocal"] = {"method": "average of f(wi,wo) and f(wo,wi)",
                                    "exact_transpose": swap is not None,
                                    "error_before": self.reciprocity_error()}
        return self.replace(values=values, confidence=conf, provenance=provenance)

    def _swap_axes(self) -> tuple[int, ...] | None:
        """The grid transpose that swaps wi and wo, when the axes allow an exact one."""
        a = self.axes
        if self.parameterization == "incidentOutgoingIsotropic" and a[0].values.shape == a[1].values.shape \
                and np.array_equal(a[0].values, a[1].values):
            return (1, 0, 2)
        if self.parameterization == "incidentOutgoing" and a[0] == Axis("theta_i", a[2].values) \
                and np.array_equal(a[1].values, a[3].values):
            return (2, 3, 0, 1)
        return None

    def replace(self, **changes) -> "BrdfTable":
        """A copy with some fields replaced (validated again)."""
        fields = {k: getattr(self, k) for k in (
            "parameterization", "axes", "values", "channels", "color_space",
            "confidence", "provenance", "units")}
        fields.update(changes)
        return BrdfTable(**fields)

    # --- diagnostics -----------------------------------------------------------

    def albedo(self, wo: np.ndarray, n_mu: int = 96, n_phi: int = 192) -> np.ndarray:
        """Directional albedo ``integral f(wi, wo) cos(theta_i) dwi`` per channel, ``(len(wo), C)``."""
        return directional_albedo(self.eval, wo, n_mu, n_phi)

    def albedo_range(self, n_theta: int = 9, n_phi: int = 4) -> tuple[float, float]:
        """Minimum and maximum directional albedo over all channels and a spread of ``wo``."""
        theta = np.radians(np.linspace(0.0, 85.0, n_theta))
        phi = np.arange(n_phi) * (2.0 * np.pi / n_phi)
        t, p = np.meshgrid(theta, phi, indexing="ij")
        rho = self.albedo(spherical_to_direction(t.ravel(), p.ravel()))
        return float(rho.min()), float(rho.max())

    def reciprocity_error(self, n: int = 20000, seed: int = 0) -> float:
        """Relative RMS of ``f(wi, wo) - f(wo, wi)`` over seeded random pairs, all channels.

        ``sqrt(mean((f(wi,wo) - f(wo,wi))^2)) / sqrt(mean(((f(wi,wo) + f(wo,wi)) / 2)^2))``,
        with directions uniform in projected solid angle. 0 for a reciprocal table.
        """
        rng = np.random.default_rng(seed)
        wi, wo = _cosine_directions(rng, n), _cosine_directions(rng, n)
        a = self.eval(wi, wo).astype(np.float64)
        b = self.eval(wo, wi).astype(np.float64)
        scale = np.sqrt(np.mean(((a + b) / 2.0) ** 2))
        return float(np.sqrt(np.mean((a - b) ** 2)) / scale) if scale > 0 else 0.0


def tabulate(f, parameterization: str, axes: tuple[Axis, ...], n_channels: int,
             chunk: int = 1 << 18) -> np.ndarray:
    """``f(wi, wo) -> (N, C)`` evaluated at every grid node: float32 ``(*sizes, C)``.

    Nodes whose directions fall below the horizon (possible in half/difference
    parameterizations) hold 0.
    """
    p = get_parameterization(parameterization)
    grids = np.meshgrid(*[a.values for a in axes], indexing="ij")
    coords = np.stack([g.ravel() for g in grids], axis=-1)
    values = np.zeros((len(coords), n_channels), dtype=np.float32)
    for s in range(0, len(coords), chunk):
        wi, wo = p.directions(coords[s : s + chunk])
        up = (wi[:, 2] > 0.0) & (wo[:, 2] > 0.0)
        if np.any(up):
            values[s : s + chunk][up] = np.asarray(f(wi[up], wo[up]))
    return values.reshape(*(len(a) for a in axes), n_channels)


def wavelength_of(channel: str) -> float | None:
    """550.0 for a channel named ``"550nm"``; ``None`` for other names."""
    if not channel.endswith("nm"):
        return None
    try:
        value = float(channel[:-2])
    except ValueError:
        return None
    return value if np.isfinite(value) and value > 0 else None


def _direction_pairs(wi, wo) -> tuple[np.ndarray, np.ndarray]:
    """``wi``, ``wo`` as C-contiguous float64 ``(N, 3)`` arrays of equal length."""
    wi = np.atleast_2d(np.asarray(wi, dtype=np.float64))
    wo = np.atleast_2d(np.asarray(wo, dtype=np.float64))
    if wi.shape[-1] != 3 or wo.shape[-1] != 3 or wi.ndim != 2 or wo.ndim != 2:
        raise TableError(f"directions must be (N, 3) arrays, got {wi.shape} and {wo.shape}")
    if len(wi) != len(wo):
        wi, wo = np.broadcast_arrays(wi, wo)
    if not (np.isfinite(wi).all() and np.isfinite(wo).all()):
        raise TableError("directions: non-finite (NaN/Inf) components")
    return np.ascontiguousarray(wi), np.ascontiguousarray(wo)


def _cosine_directions(rng: np.random.Generator, n: int) -> np.ndarray:
    u1 = rng.random(n)
    return cosine_hemisphere(u1, rng.random(n))


def check_axis(axis: Axis, domain) -> None:
    """Raise :class:`TableError` unless ``axis`` fits ``domain`` (names, period, node values)."""
    v = axis.values
    where = f"axis {axis.name}"
    if v.ndim != 1 or len(v) < 1:
        raise TableError(f"{where}: needs a 1-D array of >= 1 node, got shape {v.shape}")
    if not np.all(np.isfinite(v)):
        raise TableError(f"{where}: node coordinates must be finite")
    if len(v) > 1 and not np.all(np.diff(v) > 0):
        raise TableError(f"{where}: node coordinates must be strictly increasing")
    if axis.period != domain.period:
        raise TableError(f"{where}: period expected {domain.period}, got {axis.period}")
    hi_ok = v[-1] < domain.hi if domain.period is not None else v[-1] <= domain.hi + 1e-12
    if v[0] < domain.lo - 1e-12 or not hi_ok:
        raise TableError(
            f"{where}: nodes must lie in [{domain.lo:.6g}, {domain.hi:.6g}"
            f"{')' if domain.period else ']'}, got [{v[0]:.6g}, {v[-1]:.6g}]"
        )


def _check_values(values: np.ndarray, where: str) -> None:
    finite = np.isfinite(values)
    if not np.all(finite):
        raise TableError(f"{where}: {int((~finite).sum())} non-finite (NaN/Inf) values")
    neg = values < 0
    if np.any(neg):
        raise TableError(f"{where}: {int(neg.sum())} negative values (min {float(values.min()):.6g})")
