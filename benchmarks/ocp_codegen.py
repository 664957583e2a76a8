"""The structured SQP as generated C beside the C QP and the Python solvers, in one run.

On the 3.5 m 90-degree case (the paper's FoV passes), for each step of the discretised NLP and
each structured solver of :data:`avp_opt.codegen.ocp_export.OCP_EXPORT_SOLVERS`:

* exports the solver (``avp-opt export-ocp``), builds it with ``-O2`` and times the solve inside
  C (``ocp_example --bench N``: clock_gettime per call, no Python in the loop);
* checks the C answer against the problem (the generated function's return code, nonzero when
  it failed; constraint violation and KKT residuals recomputed in Python) and against the
  Python solver's answer from the same start;
* times the same solver from Python (:class:`~avp_opt.formulations.nlp.NLPSolver`).

Beside them: the C QP library's first plan (``avp_example --bench N``, the whole replanning
step, :mod:`benchmarks.codegen`). Prints the medians (ms), the ratio to the C QP, the build
times and the checks; ``--json F`` writes them.

    python -m benchmarks.ocp_codegen [--quick] [--steps 0.05,0.02] [--json F]
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from avp_opt.codegen.export import bench_example, build_c, export_c, write_input_file
from avp_opt.codegen.layout import reference_scenario
from avp_opt.codegen.ocp_export import (
    OCP_EXPORT_SOLVERS,
    bench_ocp,
    build_ocp,
    check_ocp_export,
    export_ocp,
)
from avp_opt.formulations.nlp import make_nlp_solver
from avp_opt.scenario import scenario_from_flags
from avp_opt.timing import median_p99

FULL = {"c_runs": 200, "ocp_runs": 20, "py_runs": 5, "steps": (0.05, 0.02)}
QUICK = {"c_runs": 20, "ocp_runs": 3, "py_runs": 1, "steps": (0.05,)}


def run(cfg: dict, solvers: tuple[str, ...] = OCP_EXPORT_SOLVERS) -> dict[str, dict[str, float]]:
    """The figures: ``{"<path>": {"median_ms", "p99_ms", "vs_c_qp", ...}}``."""
    sc = reference_scenario(scenario_from_flags(distance=3.5, incline_deg=90))
    results: dict[str, dict[str, float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        qp_dir = Path(tmp) / "qp"
        tic = time.perf_counter()
        export_c(sc, qp_dir)
        build_c(qp_dir)
        build = time.perf_counter() - tic
        write_input_file(sc, qp_dir / "first.txt")
        bench = bench_example(qp_dir, qp_dir / "first.txt", cfg["c_runs"])
        qp_ms = bench.median_ms
        results["c-qp first plan"] = {
            "median_ms": qp_ms,
            "p99_ms": bench.p99_ms,
            "vs_c_qp": 1.0,
            "build_s": build,
        }
        for step in cfg["steps"]:
            for solver in solvers:
                d = Path(tmp) / f"{solver}-{step:g}"
                tic = time.perf_counter()
                ex = export_ocp(sc, d, solver=solver, step=step)
                build_ocp(d)
                build = time.perf_counter() - tic
                check = check_ocp_export(ex)
                bench = bench_ocp(d, cfg["ocp_runs"])
                tag = f"{1e3 * step:g}ms"
                results[f"c-{solver} {tag}"] = {
                    "median_ms": bench.median_ms,
                    "p99_ms": bench.p99_ms,
                    "vs_c_qp": bench.median_ms / qp_ms,
                    "build_s": build,
                    "status": float(check.answer.status),
                    "violation": check.violation,
                    "kkt": check.kkt,
                    "vs_python_x": check.difference,
                    "variables": float(ex.variables),
                }
                py = make_nlp_solver(ex.problem, solver, max_iter=ex.max_iter, tol=ex.tol)
                times = [1e3 * py(ex.x0).solve_time_s for _ in range(cfg["py_runs"])]
                med, p99 = median_p99(times)
                results[f"python-{solver} {tag}"] = {
                    "median_ms": med,
                    "p99_ms": p99,
                    "vs_c_qp": med / qp_ms,
                }
    return results


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="50 ms steps, a few runs")
    ap.add_argument("--steps", help="comma-separated steps of the discretised NLP, s")
    ap.add_argument("--json", type=Path, help="write the figures here")
    args = ap.parse_args(argv)
    cfg = dict(QUICK if args.quick else FULL)
    if args.steps:
        try:
            cfg["steps"] = tuple(float(s) for s in args.steps.split(","))
        except ValueError:
            print(f"ocp_codegen: --steps must be numbers, got {args.steps!r}", file=sys.stderr)
            return 2
    res = run(cfg)
    print(f"{'path':24s} {'median ms':>10s} {'p99 ms':>10s} {'/ C QP':>8s} {'build s':>8s} checks")
    for key, v in res.items():
        checks = (
            f"status {v['status']:g}, violation {v['violation']:.1e}, KKT {v['kkt']:.1e}, "
            f"|x - x_Python| {v['vs_python_x']:.1e}"
            if "kkt" in v
            else ""
        )
        build = f"{v['build_s']:8.1f}" if "build_s" in v else " " * 8
        print(
            f"{key:24s} {v['median_ms']:10.3f} {v['p99_ms']:10.3f} {v['vs_c_qp']:8.1f} "
            f"{build} {checks}"
        )
    if args.json:
        args.json.write_text(json.dumps(res, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
