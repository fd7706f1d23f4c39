"""The ``usd-brdf`` command: one thin module per command group.

Each module parses its arguments, calls one library function, prints the result's
``summary()`` and returns an :class:`ExitCode` (one table for every command):

==== =========================================================================
0    success, or the verdict pass
2    usage error (bad or missing arguments)
3    bad input: a file or value that fails its contract (one line names the
     file and the field); an approval entry that could not run
4    interrupted: Ctrl-C or SIGTERM; acquire: the device went silent or the
     link was lost (``--resume`` continues)
5    acquire: the journal, raw.npz or --log could not be written (disk full, read-only)
6    acquire: a device fault, or replies that drip, stall or stay invalid past --sample-timeout
10   verdict warn: compare, approve, validate (warnings)
11   verdict fail: compare, approve, validate (errors), the demo's point not shown
==== =========================================================================

An expected error prints one line, ``usd-brdf: error: <message>``, with no
traceback; ``--debug`` shows the traceback. Angles on the command line are degrees.
"""

from __future__ import annotations

from .codes import FOR_VERDICT, ExitCode
from .main import build_parser, main

EXIT_OK = ExitCode.OK
EXIT_USAGE = ExitCode.USAGE
EXIT_BAD_INPUT = ExitCode.BAD_INPUT
EXIT_INTERRUPTED = ExitCode.INTERRUPTED
EXIT_STORAGE = ExitCode.STORAGE
EXIT_DEVICE = ExitCode.DEVICE

__all__ = ["EXIT_BAD_INPUT", "EXIT_DEVICE", "EXIT_INTERRUPTED", "EXIT_OK", "EXIT_STORAGE", "EXIT_USAGE",
           "FOR_VERDICT", "ExitCode", "build_parser", "main"]
