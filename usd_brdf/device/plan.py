"""Scan plans: which incident directions to light from, and along which outgoing
azimuth planes the detector sweeps theta_o, as a real gonioreflectometer does.

A plan is a TOML file (shipped defaults in ``assets/plans/``). People write them, so
angles are degrees and every key says so::

    [plan]
    name = "quick"
    theta_o_deg = { start = 0.0, stop = 80.0, step = 10.0 }   # the detector sweep

    [[incident]]
    theta_deg = 30.0
    phi_deg = 0.0
    planes_deg = [0.0, 90.0, 180.0, 270.0]                    # outgoing azimuths

An ``[[incident]]`` entry may carry its own ``theta_o_deg``, and ``holes``: regions the
detector skips (the sample holder in view, readings known to fail), each
``{ phi_deg = [from, to], theta_o_deg = [low, high] }``, the azimuth range running
counter-clockwise from ``from`` to ``to`` (it may wrap through 0)::

    holes = [ { phi_deg = [200.0, 215.0], theta_o_deg = [30.0, 65.0] } ]

``usd_brdf.device.irregular`` writes plans with uneven azimuths and holes like these. An optional ``[device]``
table sets instrument settings (``integration_ms``, ``averages``); they are
validated by the driver before the scan starts and are part of the digest. :func:`load_plan`
expands the plan into ordered points (incident, then plane, then theta_o); a
point's index is its identity in the journal and the raw samples. The digest is the
SHA-256 of the canonical expansion, so reformatting the file keeps it.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import UsdBrdfError
from ..readers import loads_toml, read_regular_text

#: The most points a plan may expand to, counted before holes are cut (the shipped dense plan has 51,660;
#: 250,000 points stay under 150 MB and a few seconds to expand); ``max_points`` raises it.
MAX_POINTS = 250_000
#: The largest plan file read, in bytes (16 MiB); ``max_bytes`` raises it.
MAX_PLAN_BYTES = 1 << 24
#: The most holes one ``[[incident]]`` may list.
MAX_HOLES = 256
#: Device settings are integers in [0, MAX_SETTING].
MAX_SETTING = (1 << 31) - 1


class PlanError(UsdBrdfError):
    """A scan plan that cannot be read or is out of range."""


@dataclass(frozen=True, slots=True)
class PlanPoint:
    """One commanded geometry, radians."""

    index: int
    theta_i: float
    phi_i: float
    theta_o: float
    phi_o: float


@dataclass(frozen=True)
class ScanPlan:
    name: str
    points: tuple[PlanPoint, ...]
    digest: str
    source: str
    settings: tuple[tuple[str, int], ...] = ()

    def __len__(self) -> int:
        return len(self.points)


def _sweep(path: Path, where: str, spec, max_points: int = MAX_POINTS) -> list[float]:
    if not isinstance(spec, dict) or set(spec) != {"start", "stop", "step"}:
        raise PlanError(f"{path}: {where}.theta_o_deg must be {{start, stop, step}}, got {_short(spec)}")
    start, stop, step = (_number(path, f"{where}.theta_o_deg.{k}", spec[k]) for k in ("start", "stop", "step"))
    if step <= 0:
        raise PlanError(f"{path}: {where}.theta_o_deg.step = {step} must be > 0")
    for k, v in (("start", start), ("stop", stop)):
        if not 0.0 <= v <= 90.0:
            raise PlanError(f"{path}: {where}.theta_o_deg.{k} = {v} deg outside [0, 90]")
    if stop < start:
        raise PlanError(f"{path}: {where}.theta_o_deg.stop = {stop} is below start = {start}")
    n = int(math.floor((stop - start) / step + 1e-9)) + 1
    if n > max_points:
        raise PlanError(f"{path}: {where}.theta_o_deg has {n} steps, more than {max_points}")
    return [start + k * step for k in range(n)]


def _short(v) -> str:
    text = repr(v)
    return text if len(text) <= 80 else text[:77] + "..."


def _number(path: Path, where: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise PlanError(f"{path}: {where} must be a finite number, got {_short(v)}")
    return float(v)


def _angle(path: Path, where: str, v, lo: float, hi: float) -> float:
    x = _number(path, where, v)
    if not lo <= x <= hi:
        raise PlanError(f"{path}: {where} = {x} deg outside [{lo:g}, {hi:g}]")
    return x


def _holes(path: Path, where: str, spec) -> list[tuple[float, float, float, float]]:
    if not isinstance(spec, list):
        raise PlanError(f"{path}: {where}.holes must be a list of {{phi_deg, theta_o_deg}} tables, got {_short(spec)}")
    if len(spec) > MAX_HOLES:
        raise PlanError(f"{path}: {where}.holes lists {len(spec)} holes, more than {MAX_HOLES}")
    holes = []
    for j, hole in enumerate(spec):
        at = f"{where}.holes[{j}]"
        if not isinstance(hole, dict) or set(hole) != {"phi_deg", "theta_o_deg"}:
            raise PlanError(f"{path}: {at} must be {{ phi_deg = [from, to], theta_o_deg = [low, high] }}, got {_short(hole)}")
        for key, hi in (("phi_deg", 360.0), ("theta_o_deg", 90.0)):
            if not isinstance(hole[key], list) or len(hole[key]) != 2:
                raise PlanError(f"{path}: {at}.{key} must be a list of two numbers, got {_short(hole[key])}")
        phi = [_angle(path, f"{at}.phi_deg[{k}]", v, 0.0, 360.0) for k, v in enumerate(hole["phi_deg"])]
        theta = [_angle(path, f"{at}.theta_o_deg[{k}]", v, 0.0, 90.0) for k, v in enumerate(hole["theta_o_deg"])]
        if theta[1] < theta[0]:
            raise PlanError(f"{path}: {at}.theta_o_deg = {theta}: high is below low")
        holes.append((*phi, *theta))
    return holes


def _in_hole(phi_o: float, theta_o: float, hole: tuple[float, float, float, float]) -> bool:
    """Whether (phi_o, theta_o), degrees, lies in ``hole``; its azimuth range may wrap through 0."""
    start, stop, low, high = hole
    return low <= theta_o <= high and (phi_o - start) % 360.0 <= (stop - start) % 360.0


def _expand(ti: float, pi_: float, planes: list[float], sweep: list[float], holes: list[tuple]) -> list[tuple]:
    """(theta_i, phi_i, theta_o, phi_o) of every plane x sweep point outside the holes (as :func:`_in_hole`),
    the hole tests vectorised over the sweep: holes x points work at array speed."""
    theta = np.array(sweep)
    out = []
    for po in planes:
        keep = np.ones(len(sweep), dtype=bool)
        for start, stop, low, high in holes:
            if (po - start) % 360.0 <= (stop - start) % 360.0:
                keep &= ~((theta >= low) & (theta <= high))
        out += [(ti, pi_, to, po) for to, k in zip(sweep, keep.tolist()) if k]
    return out


def parse_plan(text: str, path: Path, max_points: int = MAX_POINTS) -> ScanPlan:
    """Validate and expand a plan's TOML text. The point count (planes x theta_o steps,
    before holes) is checked against ``max_points`` before each incident is expanded."""
    doc = loads_toml(text, str(path), PlanError)
    head = doc.get("plan")
    if not isinstance(head, dict) or not isinstance(head.get("name"), str) or not 0 < len(head["name"]) <= 256:
        raise PlanError(f"{path}: needs a [plan] table with a name (1 to 256 characters)")
    incidents = doc.get("incident")
    if not isinstance(incidents, list) or not incidents:
        raise PlanError(f"{path}: needs at least one [[incident]]")
    geometry: list[tuple[float, float, float, float]] = []
    for k, inc in enumerate(incidents):
        geometry += _incident(path, f"incident[{k}]", inc, head, max_points - len(geometry), max_points)
    settings = _settings(path, doc.get("device", {}))
    canonical = json.dumps({"geometry": geometry, "device": settings}, separators=(",", ":"))
    digest = "sha256:" + hashlib.sha256(canonical.encode()).hexdigest()
    points = tuple(PlanPoint(i, *(math.radians(x) for x in g)) for i, g in enumerate(geometry))
    return ScanPlan(head["name"], points, digest, str(path), settings)


def _incident(path: Path, where: str, inc, head: dict, room: int, max_points: int) -> list[tuple]:
    """One ``[[incident]]``'s points, refused before expansion if they would pass ``max_points``."""
    if not isinstance(inc, dict):
        raise PlanError(f"{path}: {where} must be a table, got {_short(inc)}")
    ti = _angle(path, f"{where}.theta_deg", inc.get("theta_deg"), 0.0, 90.0)
    pi_ = _angle(path, f"{where}.phi_deg", inc.get("phi_deg", 0.0), 0.0, 360.0)
    planes = inc.get("planes_deg")
    if not isinstance(planes, list) or not planes:
        raise PlanError(f"{path}: {where}.planes_deg must be a non-empty list")
    planes = [_angle(path, f"{where}.planes_deg[{j}]", p, 0.0, 360.0) for j, p in enumerate(planes)]
    sweep = _sweep(path, where, inc.get("theta_o_deg", head.get("theta_o_deg")), max_points)
    if len(planes) * len(sweep) > room:
        raise PlanError(f"{path}: {where} adds {len(planes)} planes x {len(sweep)} theta_o steps: the plan would "
                        f"pass the limit of {max_points} points (raise it with max_points)")
    return _expand(ti, pi_, planes, sweep, _holes(path, where, inc.get("holes", [])))


def _settings(path: Path, settings) -> tuple[tuple[str, int], ...]:
    if not isinstance(settings, dict) or not all(isinstance(v, int) and not isinstance(v, bool)
                                                 and 0 <= v <= MAX_SETTING for v in settings.values()):
        raise PlanError(f"{path}: [device] settings must be integers in [0, {MAX_SETTING}], got {_short(settings)}")
    return tuple(sorted(settings.items()))


def load_plan(path: str | os.PathLike, max_points: int = MAX_POINTS, max_bytes: int = MAX_PLAN_BYTES) -> ScanPlan:
    """Read, validate and expand a TOML scan plan (a regular UTF-8 file of at most ``max_bytes``)."""
    path = Path(path)
    return parse_plan(read_regular_text(path, "scan plan", PlanError, max_bytes), path, max_points)
