"""The benchmarks' quick modes run and show what the README claims of them."""

from __future__ import annotations

from benchmarks import conditioning


def test_conditioning_quick_shows_why_equalities_are_eliminated() -> None:
    rows = {r.formulation.split()[0]: r for r in conditioning.run(conditioning.QUICK)}
    naive, ours = rows["naive"], rows["ours"]
    assert naive.cond > 1e5 and abs(ours.cond - 1.0) < 1e-6
    # At the planner's tolerances the naive basis stalls OSQP; ours converges accurately.
    status, iters, _ = naive.results["osqp accurate"]
    assert status == "max_iter_reached" and iters >= 20000
    for key in ("osqp accurate", "proxsuite accurate"):
        status, iters, err = ours.results[key]
        assert status == "solved" and iters < 1000 and err < 1e-6, key
