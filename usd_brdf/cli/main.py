"""The ``usd-brdf`` parser and the one place that turns errors into exit codes."""

from __future__ import annotations

import argparse
import signal
import sys
import warnings
from collections.abc import Sequence

from .. import __version__
from ..errors import UsdBrdfError
from . import approval, demo, device, lighting, raw, render, resample, table, usd, views
from .codes import ExitCode, help_epilog

#: Command modules in the order ``--help`` lists them.
GROUPS = (table, raw, resample, usd, views, device, render, approval, lighting, demo)
#: The options (argparse dests) that name files or folders a command writes.
OUTPUT_DESTS = ("out", "output", "out_dir", "display", "figure", "figures", "mask_out", "log")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="usd-brdf", description="Measured BRDFs: from reflectometer data to colour-managed USD material assets.",
        epilog=help_epilog(), formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--version", action="version", version=f"usd-brdf {__version__}")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for group in GROUPS:
        group.add(sub)
    return parser


def _one_line_warnings(message, category, filename, lineno, file=None, line=None):
    print(f"usd-brdf: warning: {message}", file=sys.stderr)


class Terminated(Exception):
    """SIGTERM, raised in the main thread so that cleanup runs as for Ctrl-C."""


def _on_sigterm(signum, frame):
    raise Terminated()


#: Options whose values may start with "-" (a negative angle), which argparse takes for an option.
SIGNED_OPTIONS = ("--wi", "--wo", "--incident")


def _join_signed(argv: list[str]) -> list[str]:
    """``--wo -10,0`` as ``--wo=-10,0``, so the value reaches its checks instead of argparse's."""
    out, k = [], 0
    while k < len(argv):
        if argv[k] in SIGNED_OPTIONS and k + 1 < len(argv) and argv[k + 1].startswith("-") and \
                argv[k + 1][1:2].isdigit():
            out.append(f"{argv[k]}={argv[k + 1]}")
            k += 2
        else:
            out.append(argv[k])
            k += 1
    return out


def main(argv: Sequence[str] | None = None) -> int:
    argv = _join_signed(list(sys.argv[1:] if argv is None else argv))
    args = build_parser().parse_args(argv)
    with warnings.catch_warnings():
        warnings.simplefilter("default")  # a user sees every data warning, once
        warnings.showwarning = _one_line_warnings
        code = int(_run(args))
    if code == ExitCode.INTERRUPTED:
        _forget_nested_keyboard_interrupt()
    return code


def _forget_nested_keyboard_interrupt() -> None:
    """Make an interrupt we handled exit with our code, not by SIGINT.

    CPython sets a sticky flag when a KeyboardInterrupt leaves code run through
    ``PyRun_String`` (usd-core's libusd_ms links it), and at exit kills the process with SIGINT
    if the flag is set, even when the exception was caught further up: ``demo`` interrupted
    mid-stage then ended with -2 instead of 4 about half the time. Each ``PyRun_SimpleString``
    clears the flag before it runs, so running an empty one clears it. Not CPython: nothing to do.
    """
    try:
        import ctypes

        ctypes.pythonapi.PyRun_SimpleString(b"pass")
    except (ImportError, AttributeError, OSError):
        return                          # not CPython: no such flag


def _refuse_overwriting_inputs(args: argparse.Namespace) -> None:
    """No output of a command may be one of its input files (:func:`usd_brdf.outputs.refuse_inputs`)."""
    from ..outputs import refuse_inputs

    values = vars(args)
    outputs = [(f"--{d.replace('_', '-')}", values[d]) for d in OUTPUT_DESTS if isinstance(values.get(d), str)]
    inputs = [v for d, value in values.items() if d not in OUTPUT_DESTS
              for v in (value if isinstance(value, list) else [value]) if isinstance(v, str)]
    refuse_inputs(outputs, inputs)


def _run(args: argparse.Namespace) -> int:
    previous = signal.signal(signal.SIGTERM, _on_sigterm) if _main_thread() else None
    try:
        _refuse_overwriting_inputs(args)
        return args.func(args)
    except BrokenPipeError:  # output piped into `head` and closed: not an error
        sys.stdout = None
        return ExitCode.OK
    except (KeyboardInterrupt, Terminated):
        print("usd-brdf: interrupted; nothing half-written is left under the output's name", file=sys.stderr)
        return ExitCode.INTERRUPTED
    except (UsdBrdfError, OSError) as e:
        if args.debug:
            raise
        print(f"usd-brdf: error: {e}", file=sys.stderr)
        return ExitCode.BAD_INPUT
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _main_thread() -> bool:
    import threading

    return threading.current_thread() is threading.main_thread()
