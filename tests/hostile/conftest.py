"""Each hostile test records how many hostile cases it put through (``hostile_cases`` in its report's
user properties), so tools/hostile_campaign.py can tabulate the campaign by reader."""

from __future__ import annotations

import pytest

from tests.hostile import util


@pytest.fixture(autouse=True)
def _count_hostile_cases(request):
    util.CASES[0] = 0
    yield
    request.node.user_properties.append(("hostile_cases", max(1, util.CASES[0])))
