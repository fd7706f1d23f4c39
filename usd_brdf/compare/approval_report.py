"""The approval report as a type: what ``compare`` writes to ``report.json`` and returns.

Every reader (the report page, ``approve``, the demo and its index) uses these
fields, so a renamed metric fails where it is read, not at run time in another
module. :meth:`ApprovalReport.to_json` writes the JSON layout of docs/approvals.md;
:meth:`ApprovalReport.from_json` reads it back. Metrics are on display-referred
images (FLIP, CIEDE2000) and scene-linear luminance (a signed relative error).
"""

from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path


@dataclass(frozen=True)
class Metrics:
    """One region's figures: FLIP and CIEDE2000 means and 95th percentiles, and the
    relative luminance error ``(mean Y_cg - mean Y_photo) / mean Y_photo`` (signed)."""

    flip_mean: float
    flip_p95: float
    de2000_mean: float
    de2000_p95: float
    luminance: float


@dataclass(frozen=True)
class RegionResult:
    pixels: int
    rect: list | None
    verdict: str
    reasons: tuple[str, ...]
    metrics: Metrics
    flip: dict               # stats of the FLIP map in the region (mean, p50, p95, max ...)
    de2000: dict

    def line(self, name: str, matched: bool = False) -> str:
        """The console line for this region (``matched``: the exposure was matched on it)."""
        m = self.metrics
        why = f" ({'; '.join(self.reasons)})" if self.reasons else ""
        lum = "matched" if matched else f"{m.luminance:+.2%}"
        return (f"{name}: {self.verdict}: FLIP mean {m.flip_mean:.4f} p95 {m.flip_p95:.4f}, dE00 mean "
                f"{m.de2000_mean:.3f} p95 {m.de2000_p95:.3f}, luminance {lum}{why}")


@dataclass(frozen=True)
class Exposure:
    """The exposure match: the render scaled by ``scale`` (``stops`` = log2) to the photo in ``region``."""

    region: str
    scale: float = 1.0
    stops: float = 0.0


@dataclass(frozen=True)
class ApprovalReport:
    title: str
    verdict: str
    inputs: dict             # "cg" and "photo": path, sha256, colorspace, width, height, format
    working_space: str
    ocio_config: str
    display: str
    view: str
    exposure_match: Exposure
    mask: str | None
    regions: dict[str, RegionResult]
    thresholds: dict
    metric_notes: dict
    usd_brdf_version: str
    timings_s: dict
    created: str
    images: dict = field(default_factory=dict)   # PNG names in the report folder

    @property
    def frame(self) -> RegionResult:
        """The whole frame (within the mask, if any): the region every approval has."""
        return self.regions["frame"]

    def region_lines(self) -> list[str]:
        return [r.line(name, name == self.exposure_match.region) for name, r in self.regions.items()]

    def to_json(self) -> dict:
        return asdict(self)

    @classmethod
    def from_json(cls, data: dict) -> "ApprovalReport":
        regions = {name: RegionResult(**{**r, "reasons": tuple(r["reasons"]), "metrics": Metrics(**r["metrics"])})
                   for name, r in data["regions"].items()}
        known = {f.name for f in fields(cls)}
        return cls(**{**{k: v for k, v in data.items() if k in known}, "regions": regions,
                      "exposure_match": Exposure(**data["exposure_match"])})

    @classmethod
    def read(cls, path: str | os.PathLike) -> "ApprovalReport":
        """A ``report.json`` written by :func:`usd_brdf.compare.compare.compare`."""
        return cls.from_json(json.loads(Path(path).read_text(encoding="utf-8")))
