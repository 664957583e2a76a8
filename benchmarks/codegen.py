"""Replanning latency of the generated C library beside the Python path, in one run.

Exports the 3.5 m 90-degree case, builds it with ``make`` (``-O2``), and times, on the same
machine in the same run:

* **C**: ``avp_replan`` called in a loop inside ``avp_example --bench N`` (clock_gettime per
  call, no Python in the loop), for a first plan and for a replan 0.3 s later around the first
  plan, in both formulations (``qp``: the linearised QP; ``sqp``: SQP on the exact cone);
* **Python**: :func:`avp_opt.planner.plan` on the same requests, with every QP backend of
  :data:`avp_opt.solvers.BACKENDS` (:data:`~avp_opt.codegen.layout.REFERENCE_SOLVER` is the C
  library's reference, :data:`~avp_opt.solvers.DEFAULT_SOLVER` the planner's default), and, for
  ``sqp``, its reference
  :func:`avp_opt.codegen.sqp_reference.python_sqp_replan` (the coefficient NLP by ipopt, NLP
  construction included, as a user of the Python path pays it).

Prints the median and p99 (ms) and the ratio to the C library of the same formulation;
``--json F`` writes them.

    python -m benchmarks.codegen [--quick] [--json F]
"""

from __future__ import annotations

import argparse
import functools
import json
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path

from avp_opt.codegen.binding import REFERENCE_OPTIONS, CReplanner, replan_request
from avp_opt.codegen.export import bench_example, build_c, export_c, write_input_file
from avp_opt.codegen.layout import reference_scenario
from avp_opt.codegen.sqp_reference import python_sqp_replan
from avp_opt.planner import plan
from avp_opt.scenario import scenario_from_flags
from avp_opt.solvers import BACKENDS
from avp_opt.timing import median_p99, timed

FULL = {"c_runs": 2000, "py_runs": 60, "nlp_runs": 10}
QUICK = {"c_runs": 20, "py_runs": 2, "nlp_runs": 1}


def _c_bench(directory: Path, request: Path, runs: int) -> tuple[float, float]:
    bench = bench_example(directory, request, runs)
    if bench.status != 0:
        raise RuntimeError(f"the C replan of {request.name} returned status {bench.status}")
    return bench.median_ms, bench.p99_ms


def _timed(call: Callable[[], object], runs: int) -> tuple[float, float]:
    """Median and p99 (ms) of ``runs`` calls."""
    return median_p99(timed(call, runs)[0])


def run(cfg: dict[str, int]) -> dict[str, dict[str, float]]:
    """The figures, ms: ``{"<path> <request>": {"median_ms", "p99_ms", "vs_c"}}``; ``vs_c`` is the
    ratio of the median to that of the C library of the same formulation."""
    sc = reference_scenario(scenario_from_flags(distance=3.5, incline_deg=90))
    results: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        prev = plan(sc, options=REFERENCE_OPTIONS).trajectory
        t = 0.3
        req2 = replan_request(sc, prev, t)
        requests = (("first plan", sc, {}), ("replan", req2, {"previous": prev, "t0": t}))
        for formulation in ("qp", "sqp"):
            d = Path(tmp) / formulation
            export_c(sc, d, formulation=formulation)
            build_c(d)
            first = CReplanner(d).replan(sc)
            if first.trajectory is None:
                raise RuntimeError(f"the C first plan failed: {first.reason_text}")
            write_input_file(sc, d / "first plan.txt")
            write_input_file(req2, d / "replan.txt", previous=prev, previous_offset=t)
            for name, scen, kw in requests:
                med, p99 = _c_bench(d, d / f"{name}.txt", cfg["c_runs"])
                results[f"c-{formulation} {name}"] = {"median_ms": med, "p99_ms": p99}
                if formulation == "qp":
                    paths = {
                        f"python-{s}": functools.partial(plan, scen, solver=s, **kw)
                        for s in PY_SOLVERS
                    }
                else:
                    paths = {"python-ipopt-nlp": functools.partial(python_sqp_replan, scen, **kw)}
                runs = cfg["py_runs"] if formulation == "qp" else cfg["nlp_runs"]
                for path, call in paths.items():
                    med, p99 = _timed(call, runs)
                    results[f"{path} {name}"] = {"median_ms": med, "p99_ms": p99}
                c_med = results[f"c-{formulation} {name}"]["median_ms"]
                for key in (f"c-{formulation} {name}", *(f"{p} {name}" for p in paths)):
                    results[key]["vs_c"] = results[key]["median_ms"] / c_med
    return results


PY_SOLVERS = tuple(BACKENDS)
"""Backends of the Python path timed beside the C library's ``qp`` formulation: all of them."""


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a few runs (seconds)")
    ap.add_argument("--json", type=Path, help="write the figures here")
    args = ap.parse_args(argv)
    res = run(QUICK if args.quick else FULL)
    print(f"{'path':34s} {'median ms':>10s} {'p99 ms':>10s} {'median / C':>11s}")
    for key, v in res.items():
        print(f"{key:34s} {v['median_ms']:10.3f} {v['p99_ms']:10.3f} {v['vs_c']:11.1f}")
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
