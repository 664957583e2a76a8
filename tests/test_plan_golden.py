"""The planner's decisions on the stored request set (``tests/plan_golden.py``) are unchanged:
time extensions, FoV points kept or dropped, the backend that answered, the SCP iteration, and,
where those match, the coefficients within :data:`plan_golden.COEFF_REL`."""

from __future__ import annotations

import json

import pytest
from plan_golden import COEFF_REL, GOLDEN, MIN_REQUESTS, coeff_error, decisions, discrete

STORED = json.loads(GOLDEN.read_text())["requests"]


def test_the_stored_set_is_large_and_varied() -> None:
    assert len(STORED) >= MIN_REQUESTS
    reqs = [r["request"] for r in STORED]
    assert {r["fov"] for r in reqs} == {"off", "passes", "scp"}
    assert min(r["distance"] for r in reqs) == 1.5 and max(r["distance"] for r in reqs) == 7.5
    assert {0.0, 90.0} <= {r["incline"] for r in reqs}
    assert any(r["lateral"] for r in reqs) and any(r["yaw_deg"] for r in reqs)
    assert any(r["velocity"][0] for r in reqs)
    assert any(r["decisions"].get("extensions", 0) > 0 for r in STORED)


@pytest.mark.parametrize("i", range(len(STORED)))
def test_plan_makes_the_stored_decisions(i: int) -> None:
    stored = STORED[i]["decisions"]
    now = decisions(STORED[i]["request"])
    assert discrete(now) == discrete(stored)
    if "error" not in stored:
        assert coeff_error(now, stored) <= COEFF_REL
