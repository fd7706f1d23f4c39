"""``usd-brdf device simulate`` and ``usd-brdf acquire``: the reflectometer and its scans."""

from __future__ import annotations

import argparse
import math
import signal
import sys
import threading

from .codes import ExitCode
from .common import bands, host_port, progress_bar, report


def cmd_simulate(args: argparse.Namespace) -> int:
    from ..device.start import serve_device, simulated_device

    truth = open(args.truth, "a", encoding="utf-8") if args.truth else None
    device = simulated_device(args.material, args.preset, seed=args.seed, noise=args.noise,
                              outlier_rate=args.outlier_rate, jitter_deg=args.jitter_deg,
                              wavelengths_nm=args.spectral, truth=truth)
    serve_device(device, args.listen, args.fault_rate, args.stall, args.hangup_after, args.reset_after,
                 stall_after=args.stall_after, drip=args.drip, drip_after=args.drip_after)
    return ExitCode.OK


def _bar(total: int, done: int):
    return progress_bar(total, "acquire", "sample", initial=done).update


def _fail(message: str, code: ExitCode) -> int:
    print(f"usd-brdf: {message}", file=sys.stderr)
    return code


class _Terminated(KeyboardInterrupt):
    """SIGTERM during a scan: handled as Ctrl-C is, with the resume hint."""


def _on_sigterm(signum, frame):
    raise _Terminated()


def _seconds(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and 0.001 <= value <= 3600):
        raise argparse.ArgumentTypeError(f"expected seconds in [0.001, 3600], got {text!r}")
    return value


RESUME = "run again with --resume to continue"


def cmd_acquire(args: argparse.Namespace) -> int:
    from ..device.acquire import acquire, device_log
    from ..device.driver import DeviceError, DeviceTimeout, Reflectometer, SettingError
    from ..device.journal import StorageError
    from ..device.plan import load_plan

    plan = load_plan(args.plan)
    main_thread = threading.current_thread() is threading.main_thread()
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if main_thread else None
    try:
        with device_log(args.log):
            try:
                device = Reflectometer(args.device, timeout=args.timeout, sample_timeout=args.sample_timeout)
            except DeviceTimeout as e:
                return _fail(f"error: {e}", ExitCode.INTERRUPTED)
            try:
                result = acquire(device, plan, args.out, resume=args.resume, sample=args.sample,
                                 operator=args.operator, progress=_bar)
            finally:
                device.close()
    except DeviceTimeout as e:
        return _fail(f"interrupted: {e}; {RESUME}", ExitCode.INTERRUPTED)
    except KeyboardInterrupt as e:
        how = "SIGTERM" if isinstance(e, _Terminated) else "the user"
        return _fail(f"interrupted by {how}; every sample taken is in the journal; {RESUME}", ExitCode.INTERRUPTED)
    except StorageError as e:
        return _fail(f"error: {e}; free space or fix the folder's permissions, then {RESUME}", ExitCode.STORAGE)
    except SettingError as e:
        return _fail(f"error: {args.plan}: [device] {e}", ExitCode.BAD_INPUT)
    except DeviceError as e:
        return _fail(f"device error: {e}", ExitCode.DEVICE)
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
    report(result)
    return ExitCode.OK


def add(sub) -> None:
    dev = sub.add_parser("device", help="the reflectometer simulator")
    dsub = dev.add_subparsers(dest="device_command", required=True, metavar="COMMAND")
    sim = dsub.add_parser("simulate", help="serve the device protocol for a ground-truth material")
    which = sim.add_mutually_exclusive_group(required=True)
    which.add_argument("--material", help="a model name from usd_brdf.models (e.g. silk_lining)")
    which.add_argument("--preset", metavar="FILE", help="a material preset: model and device defects "
                                                        "(assets/materials/*.toml)")
    where = sim.add_mutually_exclusive_group()
    where.add_argument("--pty", action="store_true", help="serve on a new pseudo-terminal (default)")
    where.add_argument("--listen", type=host_port, metavar="127.0.0.1:PORT", help="serve on a loopback TCP port")
    sim.add_argument("--noise", type=float, help="relative measurement noise (default: the preset's, else 0.01)")
    sim.add_argument("--outlier-rate", type=float, help="outliers per reading (default: the preset's, else 0.002)")
    sim.add_argument("--jitter-deg", type=float,
                     help="positioning jitter of both arms, deg (default: the preset's, else 0.03)")
    sim.add_argument("--spectral", nargs="?", const="400:700:20", type=bands, metavar="START:STOP:STEP",
                     help="a spectral instrument: bands in nm (default 400:700:20, 16 bands); the RGB model "
                          "is upsampled by Smits (1999)")
    sim.add_argument("--fault-rate", type=float, default=0.0, help="link faults per reply")
    sim.add_argument("--stall", type=float, default=1.5, help="seconds a stalled reply is late (default 1.5)")
    sim.add_argument("--stall-after", type=int, default=None, metavar="N",
                     help="after N replies, every reply is --stall seconds late (a device too slow to use)")
    sim.add_argument("--drip", type=float, default=0.0, metavar="SECONDS",
                     help="send every reply one byte at a time, SECONDS apart (a device that drips bytes)")
    sim.add_argument("--drip-after", type=int, default=0, metavar="N", help="start dripping after N replies")
    sim.add_argument("--hangup-after", type=int, default=None, metavar="N", help="drop the link once after N replies")
    sim.add_argument("--reset-after", type=int, default=None, metavar="N", help="reset the device once after N replies")
    sim.add_argument("--seed", type=int, help="defects' random seed (default: the preset's, else 0)")
    sim.add_argument("--truth", metavar="FILE", help="append every measurement's ground truth (JSON lines)")
    sim.set_defaults(func=cmd_simulate)

    acq = sub.add_parser("acquire", help="run a scan plan on a reflectometer into a journal and raw.npz")
    acq.add_argument("--device", required=True, metavar="URL", help="pyserial URL: /dev/tty..., socket://HOST:PORT")
    acq.add_argument("--plan", required=True, help="TOML scan plan (assets/plans/)")
    acq.add_argument("--out", required=True, metavar="DIR")
    acq.add_argument("--resume", action="store_true", help="continue the interrupted scan in DIR")
    acq.add_argument("--sample", help="the material sample's name (provenance)")
    acq.add_argument("--operator", help="who ran the scan (provenance; default: the login name)")
    acq.add_argument("--timeout", type=_seconds, default=0.5,
                     help="seconds the whole of each reply may take to arrive (default 0.5)")
    acq.add_argument("--sample-timeout", type=_seconds, default=5.0,
                     help="seconds one command with its retries, and one sample (moves and measurement), may "
                          "take (default 5); a device slower than this is a fault (exit 6)")
    acq.add_argument("--log", metavar="FILE", help="write every line sent to and read from the device to FILE")
    acq.set_defaults(func=cmd_acquire)
