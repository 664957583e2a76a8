"""The GBC thrust-check benchmark's quick mode runs and shows what the planner guide says."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from benchmarks import sturm


def test_sturm_quick_times_both_paths_on_every_trajectory(tmp_path: Path) -> None:
    out = tmp_path / "sturm.json"
    assert sturm.main(["--quick", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert set(res) == {f"{d:g} m {p}" for d in sturm.DISTANCES for p in ("fast", "exact")}
    for key, v in res.items():
        assert 0.0 < v["median_ms"] <= v["p99_ms"] < 60_000.0, key
        ref = res[key.rsplit(" ", 1)[0] + " exact"]
        assert v["vs_exact"] == pytest.approx(v["median_ms"] / ref["median_ms"]), key
    for d in sturm.DISTANCES:
        # the planner's call is decided by the float prefilter, the exact-only path never is
        assert res[f"{d:g} m fast"]["methods"] == "bernstein-float x4"
        assert "bernstein-float" not in res[f"{d:g} m exact"]["methods"]
        # and it is clearly faster (a loose factor: the quick mode times a few runs only)
        assert res[f"{d:g} m fast"]["vs_exact"] < 0.5
