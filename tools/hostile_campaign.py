"""Run the hostile-input suite (tests/hostile) and tabulate it the way issue 18 measured the campaign.

    python tools/hostile_campaign.py [-n 2] [--json out.json]

Rows are readers and commands; "cases" counts the hostile inputs each test put through
(``tests.hostile.util.CASES``: every refusal checked and every CLI child run, including
hypothesis' draws), "tests" the pytest items. A failing item is classified from its report:
a traceback (an unexpected exception, or "Traceback" in a child's stderr), a hang (a
timeout or the hang guard), memory (the peak over budget), a wrong exit code, input
accepted silently (DID NOT RAISE), a read outside a root, or another failed check. Exits
1 when any cell outside "tests"/"cases" is not 0.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from collections import defaultdict
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
COLUMNS = ("traceback", "hang", "memory", "wrong exit", "accepted silently", "outside root", "other")
#: (row, file, pattern on the test name): the first match wins.
ROWS = (
    ("raw `.npz` (info, clean, resample, plot, view, export)", "test_raw.py", r"npz|raw_only|hostile_raw|written|another_kind"),
    ("raw CSV", "test_raw.py", r"csv"),
    ("EXR tables (metadata, size claims, bombs, truncation)", "test_tables.py", r"exr|2_2\d|table_info|tables_only"),
    ("MERL, `.mbsdf`", "test_tables.py", r"merl|mbsdf"),
    ("file-system oddities, JSON (shared readers)", "test_readers.py", r""),
    ("edit lists", "test_texts.py", r"edit"),
    ("TOML thresholds, scan plans, presets", "test_texts.py", r""),
    ("acquisition (device, link, journal, storage, signals)", "test_device.py", r""),
    ("USD validate, bind, render, approve manifests", "test_usd.py", r""),
    ("compare (images: size claims, bombs, cuts, bit flips)", "test_images.py", r""),
    ("probe merge, probe unwrap, plate, limits", "test_lighting_and_limits.py", r""),
    ("data loss (outputs never destroy inputs, kills at every step)", "test_data_loss.py", r""),
)


def row_of(nodeid: str) -> str:
    path, _, name = nodeid.partition("::")
    for row, file, pattern in ROWS:
        if path.endswith(file) and re.search(pattern, name):
            return row
    return f"other ({Path(path).name})"


def classify(text: str) -> str:
    """The failure column of a failed report's text."""
    if "DID NOT RAISE" in text:
        return "accepted silently"
    if "TimeoutExpired" in text or re.search(r"elapsed < HANG_SECONDS|Timeout", text):
        return "hang"
    if "MEMORY_MB" in text or re.search(r"peak[^\n]*MB", text):
        return "memory"
    if "Traceback (most recent call last)" in text or not re.search(r"^E\s+(AssertionError|assert )", text, re.M):
        return "traceback"
    if re.search(r"EXIT_|code ==|returncode", text):
        return "wrong exit"
    if "outside" in text:
        return "outside root"
    return "other"


class Tally:
    """A pytest plugin: one row per reader, counting tests, cases and failures by kind."""

    def __init__(self) -> None:
        self.rows: dict[str, dict[str, int]] = defaultdict(lambda: defaultdict(int))
        self.failures: list[tuple[str, str]] = []

    def pytest_runtest_logreport(self, report) -> None:
        row = self.rows[row_of(report.nodeid)]
        if report.when == "teardown":       # the count is recorded when the test's fixture finishes
            row["cases"] += dict(report.user_properties).get("hostile_cases", 0)
        if report.when == "call" or (report.when == "setup" and not report.passed):
            if report.when == "call" or report.failed:
                row["tests"] += 1
            if report.failed:
                kind = classify(report.longreprtext)
                row[kind] += 1
                self.failures.append((report.nodeid, kind))
            if report.skipped:
                row["skipped"] += 1


def table(rows: dict[str, dict[str, int]]) -> str:
    head = ("reader / command", "tests", "cases") + COLUMNS
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    order = [r for r, _, _ in ROWS] + sorted(set(rows) - {r for r, _, _ in ROWS})
    total = defaultdict(int)
    for name in order:
        if name in rows:
            cells = rows[name]
            for k, v in cells.items():
                total[k] += v
            lines.append("| " + " | ".join([name] + [str(cells.get(k, 0)) for k in head[1:]]) + " |")
    lines.append("| **total** | " + " | ".join(str(total.get(k, 0)) for k in head[1:]) + " |")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("-n", default="auto", help="pytest-xdist workers (default auto; 0 runs in this process)")
    ap.add_argument("--json", type=Path, help="also write the rows and failures as JSON")
    ap.add_argument("-k", default=None, help="pytest -k expression (a subset)")
    args = ap.parse_args(argv)
    tally = Tally()
    opts = [str(REPO / "tests" / "hostile"), "-q", "-p", "no:cacheprovider", "-n", args.n]
    if args.k:
        opts += ["-k", args.k]
    code = pytest.main(opts, plugins=[tally])
    print(table(tally.rows))
    for nodeid, kind in tally.failures:
        print(f"failed ({kind}): {nodeid}")
    if args.json:
        args.json.write_text(json.dumps({"rows": tally.rows, "failures": tally.failures}, indent=2))
    bad = sum(v for r in tally.rows.values() for k, v in r.items() if k in COLUMNS)
    return 1 if bad or code not in (0, 5) else 0


if __name__ == "__main__":
    sys.exit(main())
