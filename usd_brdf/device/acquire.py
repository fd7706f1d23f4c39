"""Run a scan plan on a reflectometer: journaled, resumable, and nothing lost.

For each plan point not yet in the journal: move the source (when it changes) and
the detector, measure, check the reported positions against the commanded ones,
append the sample to the journal (fsynced) and only then send the next command.
A point the device cannot measure (the blind spot near retro-reflection) is
journaled as missing with the device's reason. At the end the journal becomes a
RawSamples ``.npz`` (atomic) with full provenance.

Each sample (moves and measurement) runs under the driver's per-sample deadline
(:meth:`Reflectometer.sample`). On resume every journal record is checked against the
plan and the device (:func:`record_check`) before any is taken.
"""

from __future__ import annotations

import contextlib
import datetime
import getpass
import logging
import math
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..frames import wrap_angle
from ..raw import Flag, RawSamples, write_raw_npz
from ..readers import finite_number
from .driver import NEGATIVE_SIGMAS, DeviceError, Measurement, Reflectometer
from .journal import JOURNAL_BYTES_PER_POINT, Journal, JournalError, StorageError
from .plan import PlanPoint, ScanPlan
from .protocol import ErrorCode, Reply

JOURNAL = "journal.jsonl"
RAW = "raw.npz"
#: Reported and commanded positions further apart than this are a fault (radians).
POSITION_TOLERANCE = math.radians(0.5)


class PositionError(DeviceError):
    """The device reports arm positions far from the commanded ones."""


@dataclass
class AcquireResult:
    raw_path: Path
    samples: int
    missing: list[tuple[int, str]]
    torn_bytes: int
    stats: dict[str, Any]

    def notes(self) -> list[str]:
        return [f"repaired the journal's torn tail ({self.torn_bytes} bytes)"] if self.torn_bytes else []

    def summary(self) -> str:
        kinds = ", ".join(sorted({why.split(":")[0] for _, why in self.missing})) or "none"
        return (f"wrote {self.raw_path}: {self.samples} samples, {len(self.missing)} plan point(s) missing "
                f"({kinds}); {self.stats['retries']} retries, {self.stats['rehomed']} re-homes")


def _now() -> str:
    return datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds")


def _sample_record(point: PlanPoint, m: Measurement) -> dict[str, Any]:
    return {"type": "sample", "point": point.index, "id": m.id,
            "src": [m.theta_i, m.phi_i], "det": [m.theta_o, m.phi_o],
            "v": list(m.values), "s": list(m.sigma), "sat": m.saturated}


def _numbers(rec: dict[str, Any], key: str, n: int) -> list[float]:
    value = rec.get(key)
    if not isinstance(value, list) or len(value) != n:
        got = f"{len(value)} values" if isinstance(value, list) else type(value).__name__
        raise ValueError(f"field {key} must be a list of {n} numbers, found {got}")
    for k, x in enumerate(value):
        if not finite_number(x):
            raise ValueError(f"field {key}[{k}] is {str(x)[:40]} (must be a finite number)")
    return value


def record_check(plan: ScanPlan, channels: int) -> Callable[[dict[str, Any]], None]:
    """A check of one journal record (raises ``ValueError`` naming the field): a plan point index,
    journaled once; a sample's positions finite, theta in [0, 90] deg and within the position
    tolerance of the plan point; ``channels`` finite values (none negative beyond noise) and
    non-negative sigmas; ``sat`` a boolean; a missing point's reason a text."""
    seen: set[int] = set()
    n = len(plan)

    def check(rec: dict[str, Any]) -> None:
        point = rec.get("point")
        if not isinstance(point, int) or isinstance(point, bool):
            raise ValueError("field point is missing or not an integer" if point is None
                             else f"field point is {str(point)[:40]!r}, not an integer")
        if not 0 <= point < n:
            raise ValueError(f"field point is {point}, outside the plan's points 0..{n - 1}")
        if point in seen:
            raise ValueError(f"point {point} is journaled twice")
        if rec["type"] == "missing":
            if not isinstance(rec.get("reason"), str):
                raise ValueError("field reason of a missing point is missing or not text")
            seen.add(point)
            return
        if not isinstance(rec.get("id"), str) or not rec["id"]:
            raise ValueError("field id is missing or not text")
        if not isinstance(rec.get("sat"), bool):
            raise ValueError("field sat is missing or not true/false")
        src, det = _numbers(rec, "src", 2), _numbers(rec, "det", 2)
        values, sigma = _numbers(rec, "v", channels), _numbers(rec, "s", channels)
        pt = plan.points[point]
        for name, got, want in (("src theta", src[0], pt.theta_i), ("src phi", src[1], pt.phi_i),
                                ("det theta", det[0], pt.theta_o), ("det phi", det[1], pt.phi_o)):
            if name.endswith("theta") and not 0.0 <= got <= math.pi / 2 + 1e-12:
                raise ValueError(f"field {name} is {math.degrees(got):.6g} deg, outside [0, 90]")
            if abs(got - want) > POSITION_TOLERANCE:
                raise ValueError(f"field {name} is {math.degrees(got):.3f} deg, plan point {point} has "
                                 f"{math.degrees(want):.3f} deg")
        for k, (v, sd) in enumerate(zip(values, sigma)):
            if sd < 0:
                raise ValueError(f"field s[{k}] is {sd} (negative)")
            if v < -max(NEGATIVE_SIGMAS * sd, 1e-12):
                raise ValueError(f"field v[{k}] is {v}, negative beyond noise (sigma {sd})")
        seen.add(point)

    return check


def _check_positions(device: Reflectometer, point: PlanPoint, m: Measurement) -> None:
    for name, got, want in (("theta_i", m.theta_i, point.theta_i), ("phi_i", m.phi_i, point.phi_i),
                            ("theta_o", m.theta_o, point.theta_o), ("phi_o", m.phi_o, point.phi_o)):
        if abs(got - want) > POSITION_TOLERANCE:
            raise PositionError(device.url, "MEAS", Reply(0, False, code=0, name="POSITION",
                                message=f"point {point.index}: {name} reported {math.degrees(got):.3f} deg, "
                                        f"commanded {math.degrees(want):.3f} deg"))


def run_scan(device: Reflectometer, plan: ScanPlan, journal: Journal,
             progress: Callable[[int], None] = lambda n: None, channels: tuple[str, ...] = ("R", "G", "B")) -> None:
    """Measure every plan point not yet in ``journal``."""
    done = journal.done()
    source = None
    for point in plan.points:
        if point.index in done:
            continue
        with device.sample():
            if source != (point.theta_i, point.phi_i):
                source = None  # until the move is confirmed
                device.move_source(point.theta_i, point.phi_i)
                source = (point.theta_i, point.phi_i)
            device.move_detector(point.theta_o, point.phi_o)
            try:
                m = device.measure()
            except DeviceError as e:
                if e.code != ErrorCode.BLIND_SPOT:
                    raise
                record = {"type": "missing", "point": point.index, "reason": f"{e.name}: {e.reply.message}"}
            else:
                _check_positions(device, point, m)
                if len(m.values) != len(channels):
                    raise DeviceError(device.url, "MEAS", Reply(0, False, code=0, name="BAD_REPLY", message=(
                        f"field v has {len(m.values)} values, the device reports {len(channels)} channels")))
                record = _sample_record(point, m)
        journal.append(record)
        progress(1)


def channels_color_space(channels: tuple[str, ...]) -> str:
    """``spectral`` for wavelength channels (``400nm, ...``), else the device's RGB space (Rec.709 linear)."""
    return "spectral" if channels and all(c.endswith("nm") for c in channels) else "Linear Rec.709 (sRGB)"


def journal_to_raw(plan: ScanPlan, journal: Journal, provenance: dict[str, Any],
                   channels: tuple[str, ...]) -> tuple[RawSamples, list[tuple[int, str]]]:
    """The journal's samples as RawSamples (ids = plan point indices), and the missing points."""
    samples = sorted((r for r in journal.records if r["type"] == "sample"), key=lambda r: r["point"])
    missing = sorted((r["point"], r["reason"]) for r in journal.records if r["type"] == "missing")
    n = len(samples)
    arr = lambda key, k: np.array([r[key][k] for r in samples], dtype=np.float64)  # noqa: E731
    values = np.array([r["v"] for r in samples], dtype=np.float64).reshape(n, len(channels))
    sigma = np.array([r["s"] for r in samples], dtype=np.float64).reshape(n, len(channels))
    flags = np.array([int(Flag.SATURATED) if r["sat"] else 0 for r in samples], dtype=np.uint32)
    prov = dict(provenance, missing_points=[{"point": p, "reason": why} for p, why in missing],
                device_measurement_ids=[r["id"] for r in samples])
    # Arms report physical angles (jitter can give phi slightly below 0): wrap into [0, 2 pi).
    raw = RawSamples(arr("src", 0), wrap_angle(arr("src", 1)), arr("det", 0), wrap_angle(arr("det", 1)),
                     values, channels, channels_color_space(channels),
                     sigma=sigma, ids=[r["point"] for r in samples], flags=flags, provenance=prov)
    return raw, missing


def acquire(device: Reflectometer, plan: ScanPlan, out_dir: str | Path, resume: bool = False,
            sample: str | None = None, operator: str | None = None,
            progress: Callable[[int, int], Callable[[int], None]] | None = None) -> AcquireResult:
    """Run ``plan`` on ``device`` into ``out_dir`` (journal + raw.npz); see the module docstring."""
    out_dir = Path(out_dir)
    identity = device.identify()
    channels = tuple(device.status().get("channels", "R,G,B").split(","))
    torn = 0
    if resume:
        journal, torn = Journal.resume(out_dir / JOURNAL, plan.digest, record_check(plan, len(channels)),
                                       limit_bytes=JOURNAL_BYTES_PER_POINT * (len(plan) + 16))
        if journal.header.get("device") != str(identity):
            journal.close()
            raise JournalError(f"{out_dir / JOURNAL}: scan was recorded on {journal.header.get('device')!r}, "
                               f"the device now attached is {str(identity)!r}")
    else:
        journal = Journal.create(out_dir / JOURNAL, {
            "plan_digest": plan.digest, "plan": plan.name, "plan_file": plan.source,
            "device": str(identity), "started": _now(), "points": len(plan),
            "sample": sample, "operator": operator or getpass.getuser()})
    try:
        device.home()
        for name, value in plan.settings:
            device.set(name, value)
        tick = progress(len(plan), len(journal.done())) if progress else (lambda n: None)
        run_scan(device, plan, journal, tick, channels)
        h = journal.header
        provenance = {
            "material": h.get("sample") or identity.serial, "device": h["device"], "operator": h["operator"],
            "started": h["started"], "finished": _now(), "plan": h["plan"], "plan_digest": plan.digest,
            "plan_points": len(plan), "device_settings": dict(plan.settings), "resumed": resume,
            "driver": dict(device.stats),
        }
        raw, missing = journal_to_raw(plan, journal, provenance, channels)
        try:
            write_raw_npz(raw, out_dir / RAW)
        except OSError as e:
            raise StorageError(f"{out_dir / RAW}: cannot write the scan: {e.strerror or e} (the journal is "
                               f"complete)") from None
        return AcquireResult(out_dir / RAW, len(raw), missing, torn,
                             dict(device.stats, journal_write_s=journal.write_s))
    finally:
        journal.close()


class _DeviceLog(logging.FileHandler):
    """The ``--log`` file: a failed write stops the scan (StorageError) instead of printing tracebacks."""

    def handleError(self, record: logging.LogRecord) -> None:
        error = sys.exc_info()[1]
        raise StorageError(f"{self.baseFilename}: cannot write the device log: "
                           f"{getattr(error, 'strerror', None) or error}")


@contextlib.contextmanager
def device_log(path: str | os.PathLike | None):
    """Log every line sent to and read from the device to ``path`` while the block runs.

    The file is opened and a first line written and flushed before anything is sent, so a log that
    cannot be written (``/dev/full``, a read-only folder, a directory) is a :class:`StorageError`
    up front; a write that fails later stops the scan with the same error."""
    if path is None:
        yield
        return
    try:
        handler = _DeviceLog(path)
    except OSError as e:
        raise StorageError(f"{path}: cannot open the device log: {e.strerror or e}") from None
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    logger = logging.getLogger("usd_brdf.device")
    try:
        try:
            handler.stream.write(f"{_now()} usd-brdf acquire: device log opened\n")
            handler.flush()
        except OSError as e:
            raise StorageError(f"{path}: cannot write the device log: {e.strerror or e}") from None
        logger.addHandler(handler)
        level = logger.level
        logger.setLevel(logging.DEBUG)
        try:
            yield
        finally:
            logger.removeHandler(handler)
            logger.setLevel(level)
    finally:
        try:
            handler.close()
        except OSError:  # what could not be written is reported already
            pass
