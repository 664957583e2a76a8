"""The benchmarks' quick modes run and show what the docs (docs/guide/) claim of them."""

from __future__ import annotations

import shutil

import pytest

from benchmarks import codegen, conditioning


def test_conditioning_quick_shows_why_equalities_are_eliminated() -> None:
    rows = {r.formulation.split()[0]: r for r in conditioning.run(conditioning.QUICK)}
    naive, ours = rows["naive"], rows["ours"]
    assert naive.cond > 1e5 and abs(ours.cond - 1.0) < 1e-6
    # At the planner's tolerances ours converges accurately. What the naive formulation does
    # (OSQP at its iteration limit on the 1.5 m wall, 250 iterations here) moves with the
    # round-off of its data, so the docs table reports it and no test asserts it.
    for key in ("osqp accurate", "proxsuite accurate"):
        status, iters, err = ours.results[key]
        assert status == "solved" and iters < 1000 and err < 1e-6, key


@pytest.mark.skipif(shutil.which("cc") is None or shutil.which("make") is None, reason="no cc")
def test_codegen_quick_times_every_path_of_both_formulations() -> None:
    res = codegen.run(codegen.QUICK)
    qp_paths = ("c-qp", *(f"python-{s}" for s in codegen.PY_SOLVERS))
    assert {"python-proxsuite", "python-osqp", "python-daqp"} <= set(qp_paths)  # every backend
    paths = (*qp_paths, "c-sqp", "python-ipopt-nlp")
    assert set(res) == {f"{p} {r}" for p in paths for r in ("first plan", "replan")}
    for key, v in res.items():
        assert 0.0 < v["median_ms"] <= v["p99_ms"] < 60_000.0, key
        c = res[("c-qp " if key.split()[0] in qp_paths else "c-sqp ") + key.split(" ", 1)[1]]
        assert v["vs_c"] == pytest.approx(v["median_ms"] / c["median_ms"]), key


def test_moving_pad_latency_quick_prints_every_cell(capsys) -> None:
    from benchmarks import moving_pad_latency

    assert moving_pad_latency.main(["--quick"]) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if "p99" in line and "period" in line]
    assert len(rows) == 3 + 2  # static, lateral and toward on the 3.5 m wall; both pooled
    for line in rows:
        n, med, p99, mx = line.split()[-8:-4]
        assert int(n) > 10 and 0.0 < float(med) <= float(p99) <= float(mx)
