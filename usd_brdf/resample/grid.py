"""The regular grid a resampled table is written on, from a CLI spec or a TOML file.

A spec names each axis of one parameterization, in degrees, as ``start:stop:step``:
``theta_i=0:80:5,phi_i=0:360:10,theta_o=0:89:1,phi_o=0:360:2`` (anisotropic,
``incidentOutgoing``) or ``theta_i=0:80:5,theta_o=0:89:1,delta_phi=0:180:2``
(isotropic, ``incidentOutgoingIsotropic``). Clamped axes include ``stop``; a periodic
axis spanning its whole period leaves ``stop`` out (360 deg is 0 deg). A TOML file
holds the same keys under ``[grid]``, each a spec string, a table
``{start = 0, stop = 80, step = 5}`` or an explicit list of degrees. Node coordinates
come back in radians, as every :class:`~usd_brdf.table.Axis`.
"""

from __future__ import annotations

import os
import tomllib
from pathlib import Path

import numpy as np

from ..errors import ResampleError
from ..table import Axis
from ..table.parameterization import get_parameterization

MAX_NODES = 4096          # per axis
MAX_CELLS = 1 << 28       # per table (268 M cells: ~3 GB of float32 RGB)
_BY_AXES = {
    ("theta_i", "phi_i", "theta_o", "phi_o"): "incidentOutgoing",
    ("theta_i", "theta_o", "delta_phi"): "incidentOutgoingIsotropic",
}


class GridError(ResampleError):
    """A grid spec or grid file is malformed."""


def parse_grid(spec: str | os.PathLike) -> tuple[str, tuple[Axis, ...]]:
    """``(parameterization, axes)`` from a spec string or the path of a TOML grid file."""
    text = os.fspath(spec)
    if text.endswith(".toml") or (os.path.sep in text and Path(text).is_file()):
        return _from_toml(Path(text))
    entries = {}
    for part in filter(None, (p.strip() for p in text.split(","))):
        name, sep, rng = part.partition("=")
        if not sep:
            raise GridError(f"grid {text!r}: expected name=start:stop:step, found {part!r}")
        entries[name.strip()] = rng.strip()
    return build_grid(entries, f"grid {text!r}")


def _from_toml(path: Path) -> tuple[str, tuple[Axis, ...]]:
    try:
        doc = tomllib.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise GridError(f"{path}: cannot read grid file: {exc}") from None
    grid = doc.get("grid")
    if not isinstance(grid, dict):
        raise GridError(f"{path}: expected a [grid] table, found keys {sorted(doc)}")
    return build_grid(grid, str(path))


def build_grid(entries: dict, where: str = "grid") -> tuple[str, tuple[Axis, ...]]:
    """``(parameterization, axes)`` from axis entries as a ``[grid]`` TOML table holds them
    (a spec string, a ``{start, stop, step}`` table or a list of degrees per axis)."""
    names = tuple(entries)
    param_name = next((p for axes, p in _BY_AXES.items() if sorted(axes) == sorted(names)), None)
    if param_name is None:
        known = "; ".join(",".join(a) for a in _BY_AXES)
        raise GridError(f"{where}: axes expected one of [{known}], found {','.join(names) or 'none'}")
    param = get_parameterization(param_name)
    axes = []
    for dom in param.domains:
        deg = _nodes_deg(entries[dom.name], dom, f"{where}: {dom.name}")
        axes.append(Axis(dom.name, np.radians(deg), dom.period))
    cells = int(np.prod([len(a) for a in axes]))
    if cells > MAX_CELLS:
        raise GridError(f"{where}: expected at most {MAX_CELLS} cells, found {cells}")
    return param_name, tuple(axes)


def _nodes_deg(value, dom, where: str) -> np.ndarray:
    lo, hi = np.degrees(dom.lo), np.degrees(dom.hi)
    if isinstance(value, str):
        try:
            start, stop, step = (float(x) for x in value.split(":"))
        except ValueError:
            raise GridError(f"{where}: expected start:stop:step in degrees, found {value!r}") from None
        nodes = _arange(start, stop, step, dom.period is not None and np.isclose(stop - start, hi - lo), where)
    elif isinstance(value, dict):
        try:
            return _nodes_deg(f"{value['start']}:{value['stop']}:{value['step']}", dom, where)
        except KeyError as exc:
            raise GridError(f"{where}: expected start, stop and step, missing {exc}") from None
    elif isinstance(value, list) and all(isinstance(x, (int, float)) for x in value):
        nodes = np.asarray(value, dtype=np.float64)
    else:
        raise GridError(f"{where}: expected 'start:stop:step', a table or a list of degrees, found {value!r}")
    if not 1 <= len(nodes) <= MAX_NODES:
        raise GridError(f"{where}: expected 1 to {MAX_NODES} nodes, found {len(nodes)}")
    if np.any(np.diff(nodes) <= 0) or not np.all(np.isfinite(nodes)):
        raise GridError(f"{where}: nodes must be finite and strictly increasing")
    top = hi if dom.period is None else lo + np.degrees(dom.period)
    if nodes[0] < lo - 1e-9 or nodes[-1] > top + 1e-9 or (dom.period is not None and nodes[-1] >= top - 1e-9):
        end = "]" if dom.period is None else ")"
        raise GridError(f"{where}: nodes expected in [{lo:g}, {top:g}{end} deg, "
                        f"found {nodes[0]:g} to {nodes[-1]:g}")
    return nodes


def _arange(start: float, stop: float, step: float, full_period: bool, where: str) -> np.ndarray:
    if not (np.isfinite(step) and step > 0):
        raise GridError(f"{where}: step expected > 0, found {step:g}")
    if stop < start:
        raise GridError(f"{where}: stop expected >= start, found {start:g}:{stop:g}")
    n = int(np.floor((stop - start) / step + 1e-9)) + 1
    if n > MAX_NODES:
        raise GridError(f"{where}: expected at most {MAX_NODES} nodes, found {n}")
    nodes = start + step * np.arange(n)
    if full_period and np.isclose(nodes[-1], stop):
        nodes = nodes[:-1]
    return nodes
