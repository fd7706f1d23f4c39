"""Starting the simulated reflectometer: a device from a preset or a model, served on a link.

:func:`simulated_device` builds the instrument (a preset's model, seed and defects,
each overridable); :func:`serve_device` serves it on a new pseudo-terminal or a
loopback TCP port with link faults; :func:`simulator_process` runs
``usd-brdf device simulate`` as a separate process (as a real instrument is) and
yields its URL.
"""

from __future__ import annotations

import contextlib
import os
import subprocess
import sys
import time
from dataclasses import replace
from pathlib import Path
from typing import IO

from ..errors import UsdBrdfError
from ..models import get_model
from .presets import load_preset
from .simulator import Defects, Link, SimulatedDevice, announce_line, serve_pty, serve_tcp


def simulated_device(material: str | None = None, preset: str | os.PathLike | None = None, seed: int | None = None,
                     noise: float | None = None, outlier_rate: float | None = None, jitter_deg: float | None = None,
                     wavelengths_nm: tuple[float, ...] | None = None, truth: IO[str] | None = None) -> SimulatedDevice:
    """The instrument of ``preset`` (a TOML file) or of model ``material``, with overrides.

    An unknown model fails here, before anything is served.
    """
    if (material is None) == (preset is None):
        raise ValueError("give exactly one of material and preset")
    if preset is not None:
        p = load_preset(preset)
        material, base_seed, defects = p.material, p.seed, p.defects
    else:
        base_seed, defects = 0, Defects()
    get_model(material)
    changes = {k: v for k, v in (("noise", noise), ("outlier_rate", outlier_rate), ("jitter_deg", jitter_deg))
               if v is not None}
    return SimulatedDevice(material, base_seed if seed is None else seed, replace(defects, **changes), truth,
                           wavelengths_nm=wavelengths_nm)


def serve_device(device: SimulatedDevice, listen: tuple[str, int] | None = None, fault_rate: float = 0.0,
                 stall: float = 1.5, hangup_after: int | None = None, reset_after: int | None = None,
                 announce=announce_line, stall_after: int | None = None, drip: float = 0.0,
                 drip_after: int = 0) -> None:
    """Serve ``device`` until the link is closed or the process interrupted (returns then).

    ``stall_after``: every reply after that many is ``stall`` s late; ``drip``: seconds between the
    bytes of every reply after ``drip_after`` (:class:`~.simulator.Link`)."""
    link = Link(device, fault_rate, device.seed, stall, hangup_after, reset_after, stall_after=stall_after,
                drip_s=drip, drip_after=drip_after)
    try:
        if listen:
            serve_tcp(link, *listen, announce=announce)
        else:
            serve_pty(link, announce=announce)
    except KeyboardInterrupt:
        return


class SimulatorError(UsdBrdfError):
    """The simulator process did not start."""


def _stop(proc: subprocess.Popen) -> None:
    """End a background process: terminate, and kill it if it has not gone in 5 s."""
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


@contextlib.contextmanager
def simulator_process(preset: str | os.PathLike, log: str | os.PathLike, timeout: float = 30.0):
    """``usd-brdf device simulate --preset PRESET --listen 127.0.0.1:0`` as a separate process;
    yields ``(url, pid)`` and stops it on exit.

    Its output goes to ``log`` (a pipe nobody reads would fill and stall it); the URL
    is the first line it writes.
    """
    log = Path(log)
    with open(log, "w", encoding="utf-8") as sink:
        proc = subprocess.Popen([sys.executable, "-m", "usd_brdf.cli", "device", "simulate", "--preset",
                                 str(preset), "--listen", "127.0.0.1:0"], stdout=sink, stderr=subprocess.STDOUT,
                                text=True)
    try:
        deadline = time.monotonic() + timeout
        url = ""
        while not url.startswith("socket://"):
            if proc.poll() is not None or time.monotonic() > deadline:
                raise SimulatorError(f"the device simulator did not start: {log.read_text().strip() or 'no output'}")
            time.sleep(0.05)
            url = (log.read_text().splitlines() or [""])[0].strip()
        yield url, proc.pid
    finally:
        _stop(proc)
