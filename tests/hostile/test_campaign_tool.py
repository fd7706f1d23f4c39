"""tools/hostile_campaign.py: every hostile test lands in a named row, and failures are classified."""

from __future__ import annotations

import importlib.util
import subprocess
import sys

from tests.conftest import REPO

spec = importlib.util.spec_from_file_location("hostile_campaign", REPO / "tools" / "hostile_campaign.py")
campaign = importlib.util.module_from_spec(spec)
spec.loader.exec_module(campaign)


def test_every_hostile_test_has_a_named_row():
    out = subprocess.run([sys.executable, "-m", "pytest", "--collect-only", "-q", "-p", "no:cacheprovider",
                          str(REPO / "tests" / "hostile")], capture_output=True, text=True, cwd=REPO, timeout=300)
    ids = [line for line in out.stdout.splitlines() if "::" in line and "test_campaign_tool" not in line]
    assert len(ids) > 400
    rows = {campaign.row_of(i) for i in ids}
    assert not [r for r in rows if r.startswith("other")], rows
    assert len(rows) == len(campaign.ROWS)


def test_failures_are_classified_by_what_went_wrong():
    c = campaign.classify
    assert c("E   Failed: DID NOT RAISE <class 'TableFormatError'>") == "accepted silently"
    assert c("E   subprocess.TimeoutExpired: Command '...' timed out after 60 seconds") == "hang"
    assert c("E   AssertionError: 412 MB: x.png: ...\nE   assert 412.0 < MEMORY_MB") == "memory"
    assert c("E   AssertionError: Traceback (most recent call last):\n  File ...") == "traceback"
    assert c("    read_table(p)\nE   KeyError: 'usdBrdf:axes'") == "traceback"
    assert c("E   AssertionError: usd-brdf: error: ...\nE   assert (0 == EXIT_BAD_INPUT") == "wrong exit"
    assert c("E   AssertionError: reads /etc/passwd outside the asset root") == "outside root"
    assert c("E   assert 'field' in 'x.csv: line 2'") == "other"
