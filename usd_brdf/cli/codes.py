"""The exit status of every ``usd-brdf`` command: one enum, errors apart from verdicts."""

from __future__ import annotations

from enum import IntEnum


class ExitCode(IntEnum):
    """``usd-brdf`` exit codes (README, "Exit codes"; ``usd-brdf --help``).

    0 is success and a passing verdict. 2-6 are errors: nothing was judged. 10 and
    11 are verdicts of a run that completed: its outputs are written.
    """

    OK = 0             # success; a verdict of pass
    USAGE = 2          # bad or missing arguments (argparse)
    BAD_INPUT = 3      # a file or value that fails its contract; an approval entry that could not run
    INTERRUPTED = 4    # interrupted: Ctrl-C or SIGTERM, a silent device or a lost link (acquire --resume continues)
    STORAGE = 5        # acquire: the journal, raw.npz or --log could not be written (disk full, read-only)
    DEVICE = 6         # acquire: a device fault, or replies that drip, stall or stay invalid past --sample-timeout
    WARN = 10          # verdict: warnings (compare, approve, validate)
    FAIL = 11          # verdict: fail (compare, approve), errors found (validate), the demo's point not shown


#: Verdicts of compare and approve ("error": an approval entry that could not run).
FOR_VERDICT = {"pass": ExitCode.OK, "warn": ExitCode.WARN, "fail": ExitCode.FAIL, "error": ExitCode.BAD_INPUT}



def help_epilog() -> str:
    """The exit-code table for ``--help``."""
    return ("exit codes:\n  0    success, or the verdict pass\n  2    usage error\n  3    bad input (one line names "
            "the file and the field)\n  4    interrupted (Ctrl-C, SIGTERM, a silent device: acquire --resume "
            "continues)\n  5    storage: the journal, raw.npz or --log could not be written\n  6    device fault: a fault, or replies that drip, stall or stay invalid\n  10   verdict: "
            "warn (compare, approve, validate)\n  11   verdict: fail (compare, approve), errors (validate), the demo's "
            "point not shown")
