"""Approval thresholds and the verdict.

A thresholds file (TOML) sets ``warn`` and ``fail`` limits per metric, for every
region, with optional per-region overrides::

    [thresholds]
    flip_mean = { warn = 0.05, fail = 0.10 }
    de2000_p95 = { warn = 4.0, fail = 8.0 }

    [regions.face]
    flip_mean = { warn = 0.03, fail = 0.06 }

Metrics: ``flip_mean``, ``flip_p95``, ``de2000_mean``, ``de2000_p95`` and
``luminance`` (the absolute relative luminance error). A region fails if any metric
reaches its ``fail`` limit, warns if any reaches its ``warn`` limit; the frame's
verdict is the worst region's.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..readers import finite_number, read_toml
from . import CompareError
from .verdicts import ORDER

METRICS = ("flip_mean", "flip_p95", "de2000_mean", "de2000_p95", "luminance")
DEFAULTS = {
    "flip_mean": {"warn": 0.08, "fail": 0.15},
    "flip_p95": {"warn": 0.30, "fail": 0.50},
    "de2000_mean": {"warn": 2.0, "fail": 4.0},
    "de2000_p95": {"warn": 5.0, "fail": 10.0},
    "luminance": {"warn": 0.05, "fail": 0.15},
}
#: The largest thresholds file read, in bytes (1 MiB); ``max_bytes`` raises it.
MAX_THRESHOLDS_BYTES = 1 << 20


def _check(table, where: str) -> dict:
    if not isinstance(table, dict):
        raise CompareError(f"{where}: expected a table of metrics, found {str(table)[:60]!r}")
    out = {}
    for metric, limits in table.items():
        if metric not in METRICS:
            raise CompareError(f"{where}: unknown metric {metric[:60]!r}; known: {', '.join(METRICS)}")
        if not isinstance(limits, dict) or set(limits) - {"warn", "fail"}:
            raise CompareError(f"{where}: {metric}: expected {{ warn = x, fail = y }}, found {str(limits)[:60]}")
        merged = {**DEFAULTS[metric], **limits}
        if not all(finite_number(v) and v >= 0 for v in merged.values()) or merged["warn"] > merged["fail"]:
            raise CompareError(f"{where}: {metric}: expected 0 <= warn <= fail (finite numbers), found {merged}")
        out[metric] = {k: float(v) for k, v in merged.items()}
    return out


def load_thresholds(path: str | os.PathLike | None, max_bytes: int = MAX_THRESHOLDS_BYTES) -> dict:
    """``{"thresholds": {...}, "regions": {name: {...}}}`` with the defaults filled in.

    ``path`` must be a regular UTF-8 TOML file of at most ``max_bytes``."""
    if path is None:
        return {"thresholds": {k: dict(v) for k, v in DEFAULTS.items()}, "regions": {}, "source": "defaults"}
    path = Path(path)
    data = read_toml(path, "thresholds file", CompareError, max_bytes)
    unknown = set(data) - {"thresholds", "regions"}
    if unknown:
        raise CompareError(f"{path}: unknown table(s) {sorted(unknown)}; expected [thresholds] and [regions.NAME]")
    base = {k: dict(v) for k, v in DEFAULTS.items()}
    base.update(_check(data.get("thresholds", {}), f"{path} [thresholds]"))
    regions = data.get("regions", {})
    if not isinstance(regions, dict):
        raise CompareError(f"{path}: regions must be tables [regions.NAME], found {str(regions)[:60]!r}")
    regions = {name: _check(t, f"{path} [regions.{name}]") for name, t in regions.items()}
    return {"thresholds": base, "regions": regions, "source": str(path)}


def judge(metrics: dict[str, float], limits: dict) -> tuple[str, list[str]]:
    """The verdict for one region's metrics and the reasons (metrics over a limit)."""
    verdict, reasons = "pass", []
    for metric, value in metrics.items():
        lim = limits[metric]
        level = "fail" if value >= lim["fail"] else "warn" if value >= lim["warn"] else "pass"
        if level != "pass":
            reasons.append(f"{metric} {value:.4g} >= {level} {lim[level]:.4g}")
        if ORDER[level] > ORDER[verdict]:
            verdict = level
    return verdict, reasons


def limits_for(thresholds: dict, region: str) -> dict:
    return {**thresholds["thresholds"], **thresholds["regions"].get(region, {})}
