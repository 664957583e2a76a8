"""The exact-kernel benchmark's quick mode runs, times every kernel on every case and checks
that the kernels agree."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from avp_opt.exact_poly import BACKENDS
from benchmarks import exact_backends


def test_exact_backends_quick_times_every_kernel_on_every_case(tmp_path: Path) -> None:
    out = tmp_path / "exact.json"
    assert exact_backends.main(["--quick", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    cases = [f"thrust {d:g} m" for d in exact_backends.DISTANCES] + ["dynamics 3.5 m", "plan 3.5 m"]
    assert set(res) == {f"{c} {k}" for c in cases for k in BACKENDS}
    for case in cases:
        ref = res[f"{case} {BACKENDS[0]}"]["median_ms"]
        for k in BACKENDS:
            v = res[f"{case} {k}"]
            assert 0.0 < v["median_ms"] <= v["p99_ms"] < 120_000.0, (case, k)
            assert v["vs_first"] == pytest.approx(v["median_ms"] / ref), (case, k)
