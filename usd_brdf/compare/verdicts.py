"""The verdicts of an approval, in order of severity; one home for their order."""

from __future__ import annotations

#: Verdicts from best to worst; "error" is an approval entry that could not run.
VERDICTS = ("pass", "warn", "fail", "error")
ORDER = {v: k for k, v in enumerate(VERDICTS)}


def worst(verdicts) -> str:
    """The most severe of ``verdicts`` ("pass" for none)."""
    return max(verdicts, key=ORDER.__getitem__, default="pass")
