"""A simulated gonioreflectometer: the device side of the wire protocol.

:class:`SimulatedDevice` is the instrument: it answers commands (docs/device-protocol.md)
by measuring a ground-truth model from :mod:`usd_brdf.models` with a real device's
defects. :func:`serve` runs it as a separate process on a pseudo-terminal or a
loopback TCP port and adds link faults.

Measurement defects are a deterministic function of the seed and the *commanded*
geometry, so measuring the same point twice gives the same reading (commands are
idempotent), and an interrupted, resumed scan reads exactly what an uninterrupted
one reads. Link faults draw from their own random stream.

* positioning jitter: the arms reach the commanded angles plus N(0, ``jitter_deg``), 0.03 deg
  by default (real instruments: about 0.1 deg);
* multiplicative noise N(0, ``noise``), reported as ``sigma``;
* outliers at ``outlier_rate``: spikes (x 3 to 10) and drop-outs (x 0 to 0.1);
* a blind spot within ``blind_spot_deg`` of retro-reflection, where the detector
  shadows the source: ``ERR 30 BLIND_SPOT``;
* a spectral detector (``wavelengths_nm``): the model's RGB upsampled to spectra by
  Smits (1999), :mod:`usd_brdf.models.spectral`;
* detector saturation: readings above ``saturation`` (in f cos(theta_i), 1/sr) clip
  and are flagged;
* link faults at ``fault_rate`` per reply: dropped, truncated or corrupted replies,
  stalls longer than any sane timeout, device resets, corrupted commands;
* a slow device: after ``stall_after`` replies every reply is ``stall_s`` late, and
  with ``drip_s`` every reply after ``drip_after`` is sent one byte at a time,
  ``drip_s`` seconds apart (a failing UART, a congested bridge).
"""

from __future__ import annotations

import json
import os
import select
import socket
import sys
import time
import tty
import zlib
from dataclasses import dataclass, field
from typing import IO

import numpy as np

from ..frames import spherical_to_direction
from ..models import get_model
from ..models.spectral import SpectralModel
from .protocol import (
    MAX_LINE, PHI_RANGE_DEG, SETTINGS, THETA_RANGE_DEG, Command, ErrorCode, FrameError, Reply, fmt_float, unframe,
)

JITTER_DEG = 0.03
FIRMWARE = "1.2"


@dataclass
class Defects:
    noise: float = 0.01
    outlier_rate: float = 0.002
    blind_spot_deg: float = 5.0
    saturation: float = 50.0
    jitter_deg: float = JITTER_DEG


@dataclass
class SimulatedDevice:
    """The instrument's state machine: ``handle(Command) -> Reply``."""

    material: str
    seed: int = 0
    defects: Defects = field(default_factory=Defects)
    truth: IO[str] | None = None
    homed: bool = False
    boot: int = 1
    source: tuple[float, float] = (0.0, 0.0)     # commanded, degrees
    detector: tuple[float, float] = (0.0, 0.0)
    settings: dict[str, int] = field(default_factory=lambda: {"integration_ms": 100, "averages": 1})
    n_measured: int = 0
    #: Bands of a spectral instrument (nm); None: an RGB instrument (the model's own channels).
    wavelengths_nm: tuple[float, ...] | None = None

    def __post_init__(self):
        rgb = get_model(self.material)
        self.model = rgb if self.wavelengths_nm is None else SpectralModel(rgb, tuple(self.wavelengths_nm))

    # --- commands --------------------------------------------------------------

    def handle(self, cmd: Command) -> Reply:
        handler = getattr(self, f"_cmd_{cmd.verb.lower()}", None)
        if handler is None:
            return Reply.error(cmd.seq, ErrorCode.UNKNOWN_COMMAND, cmd.verb)
        try:
            return handler(cmd)
        except ValueError as e:
            return Reply.error(cmd.seq, ErrorCode.BAD_ARGUMENT, str(e).replace(" ", "_")[:60])

    def _cmd_idn(self, cmd):
        return Reply(cmd.seq, True, ("usd_brdf", "SIM-GONIO-1", f"sim-{self.material}-{self.seed}", FIRMWARE))

    def _cmd_status(self, cmd):
        return Reply(cmd.seq, True, (
            f"homed={int(self.homed)}", f"boot={self.boot}",
            f"source={fmt_float(self.source[0])},{fmt_float(self.source[1])}",
            f"detector={fmt_float(self.detector[0])},{fmt_float(self.detector[1])}",
            "channels=" + ",".join(self.model.channels),
        ))

    def _cmd_home(self, cmd):
        self.homed = True
        self.source = (0.0, 0.0)
        self.detector = (0.0, 0.0)
        return Reply(cmd.seq, True)

    def _cmd_src(self, cmd):
        return self._move(cmd, "source")

    def _cmd_det(self, cmd):
        return self._move(cmd, "detector")

    def _cmd_set(self, cmd):
        if len(cmd.args) != 2 or cmd.args[0] not in SETTINGS:
            return Reply.error(cmd.seq, ErrorCode.BAD_ARGUMENT, f"SET takes one of {sorted(SETTINGS)} and a value")
        name, value = cmd.args[0], int(cmd.args[1])
        lo, hi = SETTINGS[name]
        if not lo <= value <= hi:
            return Reply.error(cmd.seq, ErrorCode.OUT_OF_RANGE, f"{name}={value}_outside_[{lo},{hi}]")
        self.settings[name] = value
        return Reply(cmd.seq, True, (f"{name}={value}",))

    def _move(self, cmd, arm):
        if not self.homed:
            return Reply.error(cmd.seq, ErrorCode.NOT_HOMED, "HOME_first")
        if len(cmd.args) != 2:
            return Reply.error(cmd.seq, ErrorCode.BAD_ARGUMENT, "expected_THETA_PHI")
        theta, phi = float(cmd.args[0]), float(cmd.args[1])
        if not (np.isfinite(theta) and np.isfinite(phi)):
            return Reply.error(cmd.seq, ErrorCode.BAD_ARGUMENT, "non-finite_angle")
        if not (THETA_RANGE_DEG[0] <= theta <= THETA_RANGE_DEG[1] and PHI_RANGE_DEG[0] <= phi <= PHI_RANGE_DEG[1]):
            return Reply.error(cmd.seq, ErrorCode.OUT_OF_RANGE, f"theta={theta},phi={phi}")
        setattr(self, arm, (theta, phi))
        reached = self._reached(arm)
        return Reply(cmd.seq, True, (fmt_float(reached[0]), fmt_float(reached[1])))

    def _reached(self, arm) -> tuple[float, float]:
        theta, phi = getattr(self, arm)
        rng = self._rng(arm, theta, phi)
        dt, dp = rng.normal(0.0, self.defects.jitter_deg, 2)
        return (min(max(theta + dt, 0.0), 90.0), phi + dp)

    def _rng(self, *key) -> np.random.Generator:
        # Stable across processes: no hash() (salted per process) of strings.
        words = [self.seed] + [int(round(x * 1e6)) % (1 << 63) if isinstance(x, float) else zlib.crc32(x.encode())
                               for x in key]
        return np.random.default_rng(np.random.SeedSequence(words))

    def _cmd_meas(self, cmd):
        if not self.homed:
            return Reply.error(cmd.seq, ErrorCode.NOT_HOMED, "HOME_first")
        src, det = self._reached("source"), self._reached("detector")
        wi = spherical_to_direction(np.radians(src[0]), np.radians(src[1]))
        wo = spherical_to_direction(np.radians(det[0]), np.radians(det[1]))
        if np.degrees(np.arccos(np.clip(wi @ wo, -1, 1))) < self.defects.blind_spot_deg:
            return Reply.error(cmd.seq, ErrorCode.BLIND_SPOT, "detector_shadows_source")
        f_true = self.model.eval(wi, wo)[0]
        values, sigma, kind, saturated = self._reading(wi, wo)
        self.n_measured += 1
        mid = self.n_measured
        fields = (f"id={self.boot}.{mid}",
                  "src=" + ",".join(map(fmt_float, src)), "det=" + ",".join(map(fmt_float, det)),
                  f"sat={int(saturated)}",
                  "v=" + ",".join(map(fmt_float, values)), "s=" + ",".join(map(fmt_float, sigma)))
        if self.truth is not None:
            self.truth.write(json.dumps({
                "id": f"{self.boot}.{mid}", "commanded": [*self.source, *self.detector],
                "reached": [*src, *det], "v": [fmt_float(v) for v in values],
                "f_true": [fmt_float(v) for v in f_true],
                "outlier": kind, "saturated": saturated}) + "\n")
            self.truth.flush()
        return Reply(cmd.seq, True, fields)

    def _reading(self, wi, wo):
        return self._defects(self.model.eval(wi, wo)[0], wi[2])

    def _defects(self, f, cos_i):
        """A reading of the true ``f`` at the commanded geometry: noise, outliers, saturation."""
        rng = self._rng("meas", *self.source, *self.detector)
        noise = 1.0 + self.defects.noise * rng.standard_normal(len(f))
        values = f * np.maximum(noise, 0.0)
        kind = None
        u = rng.random()
        if u < self.defects.outlier_rate / 2:
            kind, values = "spike", values * rng.uniform(3.0, 10.0)
        elif u < self.defects.outlier_rate:
            kind, values = "dropout", values * rng.uniform(0.0, 0.1)
        full_scale = self.defects.saturation / max(cos_i, 1e-6)
        saturated = bool(np.any(values > full_scale))
        values = np.minimum(values, full_scale)
        sigma = self.defects.noise * np.abs(values) + 1e-6
        return values, sigma, kind, saturated

    def reset(self) -> None:
        """A power glitch: the arms lose their reference; the next boot is counted."""
        self.homed = False
        self.boot += 1
        if self.truth is not None:
            self.truth.write(json.dumps({"event": "reset", "boot": self.boot}) + "\n")
            self.truth.flush()


def simulate_raw(material: str, points, seed: int = 0, defects: Defects | None = None,
                 wavelengths_nm: tuple[float, ...] | None = None):
    """The readings the device would return for plan ``points``, without the link.

    ``wavelengths_nm`` makes it a spectral instrument (channels ``400nm, ...``, colour
    space ``spectral``; :mod:`usd_brdf.models.spectral`).

    Same defects and the same per-point random draws as :class:`SimulatedDevice`
    (the model is evaluated in one batch). Returns ``(RawSamples, truth)`` where
    ``truth`` holds the noiseless values and the injected outlier kind per sample;
    blind-spot points are left out, as the device refuses them.
    """
    from ..raw import Flag, RawSamples

    dev = SimulatedDevice(material, seed, defects or Defects(), wavelengths_nm=wavelengths_nm)
    geometry, reached = [], []
    for p in points:
        dev.source = (float(np.degrees(p.theta_i)), float(np.degrees(p.phi_i)))
        dev.detector = (float(np.degrees(p.theta_o)), float(np.degrees(p.phi_o)))
        geometry.append((p.index, dev.source, dev.detector))
        reached.append((*dev._reached("source"), *dev._reached("detector")))
    r = np.radians(np.array(reached))
    wi = spherical_to_direction(r[:, 0], r[:, 1])
    wo = spherical_to_direction(r[:, 2], r[:, 3])
    keep = np.degrees(np.arccos(np.clip(np.sum(wi * wo, axis=1), -1, 1))) >= dev.defects.blind_spot_deg
    f_true = dev.model.eval(wi, wo)
    values, sigma, kinds, flags, ids = [], [], [], [], []
    for k in np.flatnonzero(keep):
        index, dev.source, dev.detector = geometry[k]
        v, s, kind, sat = dev._defects(f_true[k], wi[k, 2])
        values.append(v)
        sigma.append(s)
        kinds.append(kind)
        ids.append(index)
        flags.append(int(Flag.SATURATED) if sat else 0)
    r = r[keep]
    raw = RawSamples(r[:, 0], np.mod(r[:, 1], 2 * np.pi), r[:, 2], np.mod(r[:, 3], 2 * np.pi), np.array(values),
                     dev.model.channels, dev.model.color_space, sigma=np.array(sigma), ids=ids, flags=flags,
                     provenance={"material": material, "device": f"simulate_raw seed {seed}", "seed": seed})
    return raw, {"f_true": f_true[keep], "outlier": kinds}


# --- the link: faults and the server loop ------------------------------------------


FAULTS = ("drop", "truncate", "corrupt", "stall", "reset", "garble_command", "hangup")


@dataclass
class Link:
    """Injects link faults into the replies of a device."""

    device: SimulatedDevice
    fault_rate: float = 0.0
    seed: int = 0
    stall_s: float = 1.5
    hangup_after: int | None = None   # the link is lost for good (the process exits) after N replies
    reset_after: int | None = None
    stall_after: int | None = None    # every reply after N replies is stall_s late
    drip_s: float = 0.0               # seconds between the bytes of a reply (0: sent at once)
    drip_after: int = 0               # replies sent whole before the dripping starts
    can_hang_up: bool = False         # TCP only: a pty cannot be unplugged and plugged in again
    replies: int = 0
    hang_up_now: bool = False

    def __post_init__(self):
        self.rng = np.random.default_rng([self.seed, 0xFA17])

    def respond(self, line: bytes) -> tuple[bytes, float]:
        """Bytes to send back for one received line, and a delay before sending them."""
        self.replies += 1
        fault = FAULTS[self.rng.integers(len(FAULTS))] if self.rng.random() < self.fault_rate else None
        if self.reset_after is not None and self.replies >= self.reset_after:
            self.reset_after, fault = None, "reset"  # once
        try:
            cmd = Command.parse(unframe(line))
        except FrameError:
            return Reply.error(0, ErrorCode.BAD_FRAME, "bad_frame").encode(), 0.0
        if fault == "hangup":
            if self.can_hang_up:
                self.hang_up_now = True
                return b"", 0.0
            fault = None
        if fault == "garble_command":
            return Reply.error(cmd.seq, ErrorCode.BAD_FRAME, "bad_frame").encode(), 0.0
        if fault == "reset":
            self.device.reset()
            return b"", 0.0
        out = self.device.handle(cmd).encode()
        if fault == "drop":
            return b"", 0.0
        if fault == "truncate":
            return out[: max(1, int(self.rng.integers(1, len(out) - 1)))], 0.0
        if fault == "corrupt":
            k = int(self.rng.integers(0, len(out) - 1))
            return out[:k] + bytes([out[k] ^ 0x20 or 0x41]) + out[k + 1:], 0.0
        if fault == "stall" or (self.stall_after is not None and self.replies > self.stall_after):
            return out, self.stall_s
        return out, 0.0

    def dripping(self) -> bool:
        """True when the current reply goes out one byte at a time."""
        return self.drip_s > 0 and self.replies > self.drip_after

    def send(self, write, out: bytes) -> None:
        """Send ``out`` whole, or byte by byte ``drip_s`` apart."""
        if not self.dripping():
            write(out)
            return
        for k in range(len(out)):
            write(out[k:k + 1])
            time.sleep(self.drip_s)

    def link_lost_for_good(self) -> bool:
        return self.hangup_after is not None and self.replies >= self.hangup_after

    def should_hang_up(self) -> bool:
        """True once per hang-up: a random one, or the final ``hangup_after`` one."""
        if self.hang_up_now or self.link_lost_for_good():
            self.hang_up_now = False
            return True
        return False


def _pump(read_fd: int, write, link: Link, closed) -> bool:
    """Serve lines from ``read_fd`` until the peer closes; False when it hung up on us."""
    buf = b""
    while True:
        r, _, _ = select.select([read_fd], [], [], 0.5)
        if not r:
            continue
        try:
            chunk = os.read(read_fd, 4096)
        except OSError:
            return False
        if not chunk:
            return False
        buf += chunk
        while b"\n" in buf:
            line, buf = buf.split(b"\n", 1)
            out, delay = link.respond(line + b"\n")
            if delay:
                time.sleep(delay)
            if out:
                try:
                    link.send(write, out)
                except OSError:  # the peer went away (a driver that gave up on a slow reply)
                    return False
            if link.should_hang_up():
                closed()
                return True
        if len(buf) > MAX_LINE:
            buf = b""


def serve_pty(link: Link, announce=print) -> None:
    """Serve on a new pseudo-terminal; announce its path first."""
    master, slave = os.openpty()
    tty.setraw(slave)  # no echo before the client configures the line
    announce(os.ttyname(slave))
    while True:
        _pump(master, lambda b: os.write(master, b), link, lambda: None)


def serve_tcp(link: Link, host: str, port: int, announce=print) -> None:
    """Serve on a loopback TCP port, one client at a time; announce the pyserial URL first.

    A random hang-up closes the connection and the next client is accepted; after
    ``hangup_after`` replies the link is lost for good and the function returns.
    """
    link.can_hang_up = True
    if host not in ("127.0.0.1", "localhost", "::1"):
        raise ValueError(f"the simulator serves loopback only, not {host}")
    srv = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
    srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
    srv.bind((host, port))
    srv.listen(1)
    announce(f"socket://{host}:{srv.getsockname()[1]}")
    while True:
        conn, _ = srv.accept()
        conn.setsockopt(socket.IPPROTO_TCP, socket.TCP_NODELAY, 1)
        with conn:
            _pump(conn.fileno(), conn.sendall, link, lambda c=conn: c.shutdown(socket.SHUT_RDWR))
        if link.link_lost_for_good():
            srv.close()
            return


def announce_line(text: str) -> None:
    print(text, flush=True)
    sys.stdout.flush()
