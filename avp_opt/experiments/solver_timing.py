"""Table "solving time" (tab:solving_time): QP backends against the SQP discretisation.

The paper solves its perception-aware QP with OOQP in 11 ms and the same perching problem as a
discrete-time NLP on 1 ms setpoints with ACADOS (SQP) in 13 ms on an Intel i5-9300H; on board,
OOQP takes 29 ms (Snapdragon) and 28 ms (Xavier NX), ACADOS 40 ms on the Xavier NX.

We time, on the paper's setting (90-degree pad 3.5 m ahead, :func:`scenario_from_flags`):

* ``qp``: the planner's final perception-aware QP (linearised FoV rows and trust region, the
  problem OOQP solves) by every backend of :data:`avp_opt.solvers.BACKENDS`
  (:func:`~avp_opt.solvers.solve_qp`, the call timed as ``avp-opt compare`` times it);
* ``planner``: the whole planning step :func:`avp_opt.planner.plan` with each backend
  (FoV-free solve, FoV pass, Sturm checks, metrics);
* ``discrete-nlp``: the discretised NLP of :func:`~avp_opt.formulations.nlp.build_discrete_nlp`
  (flat-state setpoints, held snap, the QP's FoV rows at the nearest nodes: ``compare``'s
  ``discrete-nlp`` row) solved from the QP's answer by each solver of
  :attr:`TimingSpec.nlp_solvers` (CasADi ``sqpmethod`` with ``qrqp``, ipopt, and the
  structure-exploiting fatrop and ``sqpmethod`` with HPIPM) at steps from 50 ms down to the
  paper's 1 ms; the figure's second panel is solve time against step with the QP and the
  planning step as reference lines;
* ``c-qp`` (and ``c-sqp`` in full mode): the generated C library (:mod:`avp_opt.codegen`, built
  with ``-O2``) timed inside C by ``avp_example --bench N``, when a C compiler is present;
* ``c-ocp-<step>`` (full mode): fatrop's generated C on the same discretised NLP
  (:mod:`avp_opt.codegen.ocp_export`, ``-O2``), timed inside C by ``ocp_example --bench N``, its
  answer checked against the problem and the Python solver's.

All timed loops run one after the other in ONE executor task, so that no two timings share the
CPU with each other (the experiment's other cells would otherwise compete for the cores). The
machine is shared and loaded by other work: medians are reported, with the distribution-free
95 % interval of the median from order statistics, and p99.
"""

from __future__ import annotations

import functools
import math
import shutil
import tempfile
import time
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from scipy import stats

from ..codegen import CReplanner, build_c, export_c, reference_scenario
from ..codegen.export import bench_example
from ..codegen.ocp_export import (
    bench_ocp,
    blasfeo_target,
    build_ocp,
    check_ocp_export,
    export_ocp,
)
from ..compare import PAPER_SOLVING_TIME_MS, CompareSettings
from ..formulations.nlp import OCP_SOLVERS, build_discrete_nlp, make_nlp_solver
from ..formulations.nlp.solve import FEAS_TOL, STATIONARITY_TOL
from ..machine import machine
from ..planner import PlanResult, plan
from ..scenario import PlannerSettings, Scenario, scenario_from_flags
from ..solvers import BACKENDS, DEFAULT_SOLVER, solve_qp
from ..timing import timed
from .base import Comparison, Experiment, ExperimentOutput, RunConfig

__all__ = [
    "EXPERIMENT",
    "TimedRow",
    "TimingSpec",
    "TimingResult",
    "median_ci",
    "run",
    "time_solvers",
]


@dataclass(frozen=True)
class TimingSpec:
    """What to time: the pad (``distance`` m, ``inclination_deg``), repeats per QP backend and
    per planning step, ``(step s, repeats)`` of the discretised SQP, the C library's benchmark
    runs and formulations (empty: no C)."""

    distance: float = 3.5
    inclination_deg: float = 90.0
    qp_repeats: int = 200
    plan_repeats: int = 40
    sqp_steps: tuple[tuple[float, int], ...] = (
        (0.05, 10),
        (0.02, 10),
        (0.01, 5),
        (0.005, 3),
        (0.002, 1),
        (0.001, 1),
    )
    nlp_solvers: tuple[str, ...] = ("sqp-qrqp", "ipopt", "fatrop", "sqp-hpipm")
    c_runs: int = 2000
    c_formulations: tuple[str, ...] = ("qp", "sqp")
    c_ocp_steps: tuple[float, ...] = (0.05, 0.02)
    c_ocp_runs: int = 20

    @classmethod
    def quick(cls) -> TimingSpec:
        """Seconds' worth: a few repeats, the 20 ms step only (qrqp and fatrop), the C ``qp``
        library."""
        return cls(
            qp_repeats=5,
            plan_repeats=2,
            sqp_steps=((0.02, 3),),
            nlp_solvers=("sqp-qrqp", "fatrop"),
            c_runs=100,
            c_formulations=("qp",),
            c_ocp_steps=(),
        )

    def scenario(self) -> Scenario:
        """The timed request, with the paper's FoV step (``fov_method = "passes"``): its QP is
        the paper's, the one the SQP discretisation and the C library solve too."""
        return scenario_from_flags(
            distance=self.distance,
            incline_deg=self.inclination_deg,
            planner=PlannerSettings(fov_method="passes"),
        )


@dataclass(frozen=True)
class TimedRow:
    """One timed formulation and solver.

    ``times_ms`` are the individual wall times (ms; empty for the C library, which reports only
    ``median_ms`` and ``p99_ms``); ``cost`` the snap cost of eq. "cost integral"
    (m^2 s^-7), ``build_ms`` the one-off construction (CasADi solver; C export and build)."""

    kind: str
    solver: str
    status: str
    repeats: int
    median_ms: float
    p99_ms: float
    iterations: int
    cost: float
    variables: int
    build_ms: float = 0.0
    times_ms: tuple[float, ...] = field(default_factory=tuple)
    note: str = ""


@dataclass(frozen=True)
class TimingResult:
    """The rows and the machine they were timed on (load averages before and after)."""

    rows: list[TimedRow]
    machine: dict[str, Any]


def median_ci(values: Any, level: float = 0.95) -> tuple[float, float]:
    """Distribution-free interval of the median from order statistics: ``(x_(k), x_(n-k+1))``
    with ``k`` the binomial(n, 1/2) ``(1 - level)/2`` quantile; NaN below 6 values."""
    x = np.sort(np.asarray(values, dtype=float))
    n = x.size
    k = int(stats.binom.ppf((1.0 - level) / 2.0, n, 0.5)) if n else 0
    if n < 6 or k < 1:
        return math.nan, math.nan
    return float(x[k - 1]), float(x[n - k])


def _row(kind: str, solver: str, status: str, times: list[float], **kw: Any) -> TimedRow:
    arr = np.asarray(times, dtype=float)
    return TimedRow(
        kind=kind,
        solver=solver,
        status=status,
        repeats=arr.size,
        median_ms=float(np.median(arr)),
        p99_ms=float(np.percentile(arr, 99)),
        times_ms=tuple(float(t) for t in arr),
        **kw,
    )


def _c_rows(sc: Scenario, spec: TimingSpec) -> list[TimedRow]:
    ref = reference_scenario(sc)
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for formulation in spec.c_formulations:
            d = Path(tmp) / formulation
            tic = time.perf_counter()
            export_c(ref, d, formulation=formulation)
            build_c(d)
            build = 1e3 * (time.perf_counter() - tic)
            res = CReplanner(d).replan(ref)
            bench = bench_example(d, "example_input.txt", spec.c_runs)
            iterations = res.qp_iterations + res.sqp_iterations
            rows.append(
                TimedRow(
                    kind=f"c-{formulation}",
                    solver="generated C (dual active set)",
                    status="solved" if bench.status == 0 else f"status {bench.status}",
                    repeats=bench.runs,
                    median_ms=bench.median_ms,
                    p99_ms=bench.p99_ms,
                    iterations=iterations,
                    cost=res.cost,
                    variables=0 if res.trajectory is None else res.trajectory.coeffs.size,
                    build_ms=build,
                    note="avp_replan timed inside C; -O2; whole replanning step"
                    + (", SQP on the exact cone" if formulation == "sqp" else ""),
                )
            )
    return rows


def _c_ocp_rows(sc: Scenario, ref: PlanResult, spec: TimingSpec) -> list[TimedRow]:
    """fatrop's generated C on the discretised NLP of each step of ``spec.c_ocp_steps``."""
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        for step in spec.c_ocp_steps:
            tic = time.perf_counter()
            ex = export_ocp(sc, Path(tmp) / f"{step:g}", solver="fatrop", step=step, result=ref)
            build_ocp(ex.directory)
            build = 1e3 * (time.perf_counter() - tic)
            check = check_ocp_export(ex)
            bench = bench_ocp(ex.directory, spec.c_ocp_runs)
            ok = check.answer.status == 0 and check.violation <= FEAS_TOL
            ok = ok and check.kkt <= STATIONARITY_TOL
            rows.append(
                TimedRow(
                    kind=f"c-ocp-{1e3 * step:g}ms",
                    solver="generated C (fatrop)",
                    status="solved" if ok else f"failed (return code {check.answer.status})",
                    repeats=bench.runs,
                    median_ms=bench.median_ms,
                    p99_ms=bench.p99_ms,
                    iterations=-1,
                    cost=check.cost,
                    variables=ex.variables,
                    build_ms=build,
                    note=f"ocp_example timed inside C; -O2; KKT {check.kkt:.1e}, "
                    f"|x_C - x_Python| {check.difference:.1e}; BLASFEO {blasfeo_target()}",
                )
            )
    return rows


def time_solvers(spec: TimingSpec) -> TimingResult:
    """Run every timed loop of the module docstring, one after the other (module level: the
    experiment's single executor task)."""
    before = machine()
    sc = spec.scenario()
    ref = plan(sc, DEFAULT_SOLVER)
    data = ref.qp.data
    rows: list[TimedRow] = []
    for backend in BACKENDS:
        times, sol = timed(functools.partial(solve_qp, data, backend), spec.qp_repeats)
        rows.append(
            _row("qp", backend, sol.status.value, times, iterations=sol.iterations,
                 cost=sol.objective, variables=data.n,
                 note="final perception-aware QP, equality elimination included")
        )  # fmt: skip
    qp_status = {r.solver: r.status for r in rows}
    for backend in BACKENDS:
        times, res = timed(functools.partial(plan, sc, backend), spec.plan_repeats)
        status = res.solution.status.value
        fallback = (
            f"; its {qp_status[backend]} answer re-solved by the fallback "
            + ", ".join(sc.planner.fallback)
            if qp_status[backend] != "solved" and status == "solved"
            else ""
        )
        rows.append(
            _row("planner", backend, status, times, iterations=res.solution.iterations,
                 cost=res.solution.objective, variables=res.qp.data.n,
                 note=f"whole planning step, {res.extensions} extensions{fallback}")
        )  # fmt: skip
    total, frac, targets = ref.nlp_fov_rows()
    for step, repeats in spec.sqp_steps:
        tic = time.perf_counter()
        problem = build_discrete_nlp(sc, total, step, fov_points=frac, fov_targets=targets)
        built = time.perf_counter() - tic
        x0 = problem.x_from_trajectory(ref.trajectory)
        for name in spec.nlp_solvers:
            tic = time.perf_counter()
            limit = CompareSettings().iteration_limit(name)
            solver = make_nlp_solver(problem, name, max_iter=limit)
            build = 1e3 * (built + time.perf_counter() - tic)
            results = [solver(x0) for _ in range(repeats)]
            last = results[-1]
            rows.append(
                _row(f"discrete-nlp-{1e3 * step:g}ms", name, last.status.value,
                     [1e3 * r.solve_time_s for r in results], iterations=last.iterations,
                     cost=last.snap_cost, variables=problem.n, build_ms=build,
                     note=f"setpoints every {1e3 * step:g} ms, QP's FoV rows, from the QP's "
                     f"answer ({last.native_status})")
            )  # fmt: skip
    if spec.c_formulations and shutil.which("cc") and shutil.which("make"):
        rows += _c_rows(sc, spec)
    if spec.c_ocp_steps and shutil.which("cc") and shutil.which("make"):
        rows += _c_ocp_rows(sc, ref, spec)
    after = machine()
    return TimingResult(rows, {**before, "load_1min_after": after["load_1min"]})


def _table(rows: list[TimedRow]) -> list[dict[str, Any]]:
    out = []
    for r in rows:
        lo, hi = median_ci(r.times_ms)
        out.append(
            {
                "kind": r.kind,
                "solver": r.solver,
                "status": r.status,
                "repeats": r.repeats,
                "median_ms": r.median_ms,
                "median_ci_low_ms": lo,
                "median_ci_high_ms": hi,
                "p99_ms": r.p99_ms,
                "iterations": r.iterations,
                "snap_cost": r.cost,
                "variables": r.variables,
                "build_ms": r.build_ms,
                "note": r.note,
            }
        )
    return out


def _step(row: dict[str, Any]) -> str:
    """``"20 ms"`` from the kind ``"discrete-nlp-20ms"``."""
    return row["kind"].rsplit("-", 1)[-1].replace("ms", " ms")


def _step_ms(kind: str) -> float:
    """The step (ms) of a ``discrete-nlp-20ms`` or ``c-ocp-20ms`` kind."""
    return float(kind.rsplit("-", 1)[-1].removesuffix("ms"))


def _step_s(row: dict[str, Any]) -> float:
    """The step (s) of a ``discrete-nlp-20ms`` row."""
    return _step_ms(row["kind"]) / 1e3


def _comparisons(rows: list[dict[str, Any]]) -> list[Comparison]:
    paper = PAPER_SOLVING_TIME_MS
    qp_i5 = paper["OOQP (linearised QP), Intel i5-9300H"]
    sqp_i5 = paper["ACADOS SQP (1 ms setpoints), Intel i5-9300H"]
    out = []

    def comp(r: dict[str, Any], quantity: str, value: float | None, note: str) -> Comparison:
        ci = (r["median_ci_low_ms"], r["median_ci_high_ms"])
        return Comparison(
            quantity,
            r["median_ms"],
            value,
            "ms",
            ci if all(math.isfinite(c) for c in ci) else None,
            r["repeats"],
            note,
        )

    for r in rows:
        if r["kind"] in ("qp", "planner"):
            what = "QP solve" if r["kind"] == "qp" else "planning step"
            out.append(comp(r, f"{what}, {r['solver']}", qp_i5, "paper: OOQP, Intel i5-9300H"))
    nlp = [r for r in rows if r["kind"].startswith("discrete-nlp")]
    for r in nlp:
        out.append(
            comp(r, f"discrete NLP, {_step(r)} setpoints, {r['solver']} ({r['status']})",
                 sqp_i5, "paper: ACADOS (1 ms setpoints), Intel i5-9300H")
        )  # fmt: skip
    for r in rows:
        if r["kind"].startswith("c-"):
            board, what = (
                (paper["OOQP, Snapdragon (on board)"], "OOQP on board (Snapdragon)")
                if r["kind"] == "c-qp"
                else (sqp_i5, "ACADOS (1 ms setpoints), Intel i5-9300H")
                if r["kind"].startswith("c-ocp")
                else (paper["ACADOS SQP, Xavier NX"], "ACADOS on a Xavier NX")
            )
            out.append(
                comp(r, f"generated C, {r['kind'][2:]}", board,
                     f"paper: {what}; ours on this x86 machine")
            )  # fmt: skip
    qp = next(r for r in rows if r["kind"] == "qp" and r["solver"] == DEFAULT_SOLVER)
    step_row = next(r for r in rows if r["kind"] == "planner" and r["solver"] == DEFAULT_SOLVER)
    sqp = [r for r in nlp if r["solver"] == "sqp-qrqp"]

    def ratio(quantity: str, r: dict[str, Any], over: dict[str, Any], note: str) -> Comparison:
        """``r``'s median over ``over``'s, beside the paper's ACADOS over OOQP."""
        value = r["median_ms"] / over["median_ms"]
        return Comparison(quantity, value, sqp_i5 / qp_i5, "x", trials=r["repeats"], note=note)

    for name in OCP_SOLVERS:
        solved = [r for r in nlp if r["solver"] == name and r["status"] == "solved"]
        if solved:
            fine = min(solved, key=_step_s)
            label = f"{name} ({_step(fine)}, its finest solved step) over the planning step "
            note = "ratio of medians; paper: ACADOS over OOQP"
            out.append(ratio(f"{label}({DEFAULT_SOLVER}) median", fine, step_row, note))
    if sqp:
        fine = min(sqp, key=_step_s)
        label = f"SQP ({_step(fine)}) over QP ({DEFAULT_SOLVER}) median"
        out.append(ratio(label, fine, qp, "ratio of medians"))
        out.append(
            Comparison(
                f"snap cost, SQP ({_step(fine)}) over QP",
                fine["snap_cost"] / qp["snap_cost"],
                "similar",
                note="the held-snap family is richer than two degree-9 polynomials",
            )
        )
    return out


def _figure(rows: list[TimedRow]) -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    nlp = [r for r in rows if r.kind.startswith("discrete-nlp")]
    rows = [r for r in rows if not r.kind.startswith("discrete-nlp")]
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(13, 4.5), width_ratios=(3, 2))
    labels = [f"{r.kind}\n{r.solver.split(' ')[0]}" for r in rows]
    pos = np.arange(len(rows))
    many = [i for i, r in enumerate(rows) if len(r.times_ms) >= 5]
    if many:
        ax.violinplot([rows[i].times_ms for i in many], positions=many, showextrema=False)
    ax.scatter(pos, [r.median_ms for r in rows], color="k", zorder=3, label="median")
    ax.scatter(pos, [r.p99_ms for r in rows], marker="_", s=200, color="r", label="p99")
    ax.axhline(11.0, color="tab:blue", ls="--", lw=1, label="paper OOQP, i5 (11 ms)")
    ax.axhline(13.0, color="tab:orange", ls=":", lw=1, label="paper ACADOS, i5 (13 ms)")
    ax.set_xticks(pos, labels, fontsize=7)
    ax.set(yscale="log", ylabel="wall time (ms)", title='Table "solving time": this machine')
    ax.legend(fontsize=7)
    ax.grid(True, axis="y", which="both", alpha=0.3)
    # solve time against the step of the discretised NLP, every solver; a failed solve is an x
    for name in dict.fromkeys(r.solver for r in nlp):
        mine = sorted((r for r in nlp if r.solver == name), key=lambda r: _step_ms(r.kind))
        xs = np.array([_step_ms(r.kind) for r in mine])
        ys = np.array([r.median_ms for r in mine])
        ok = np.array([r.status == "solved" for r in mine])
        (line,) = ax2.plot(xs, ys, "-o", ms=4, label=name)
        ax2.scatter(xs[~ok], ys[~ok], marker="x", s=60, color=line.get_color(), zorder=3)
    c_ocp = sorted((r for r in rows if r.kind.startswith("c-ocp")), key=lambda r: _step_ms(r.kind))
    if c_ocp:
        xs = np.array([_step_ms(r.kind) for r in c_ocp])
        ax2.plot(xs, [r.median_ms for r in c_ocp], "-s", ms=5, color="k", label="fatrop, C")
    for r in rows:
        if r.solver == DEFAULT_SOLVER and r.kind in ("qp", "planner"):
            ax2.axhline(r.median_ms, color="k" if r.kind == "qp" else "grey", ls="--", lw=1,
                        label=f"{r.kind} ({DEFAULT_SOLVER})")  # fmt: skip
    title = "discretised NLP: solve time against step (x: failed)"
    ax2.set(xscale="log", yscale="log", xlabel="step of the setpoints (ms)",
            ylabel="solve time (ms)", title=title)  # fmt: skip
    ax2.legend(fontsize=7)
    ax2.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    return fig


def _order(ratio: float) -> str:
    """``ratio`` of ours to the paper's, in words."""
    if 1.0 / 3.0 <= ratio <= 3.0:
        return f"the same order, {ratio:.1f} times"
    return f"{ratio:.1f} times, {'slower' if ratio > 1.0 else 'faster'} beyond a factor 3"


def _summary(rows: list[dict[str, Any]], mach: dict[str, Any]) -> str:
    by = {(r["kind"], r["solver"]): r for r in rows}
    qps = [by[("qp", b)] for b in BACKENDS if ("qp", b) in by]
    px = by[("qp", DEFAULT_SOLVER)]
    step = by[("planner", DEFAULT_SOLVER)]
    name = DEFAULT_SOLVER
    each = ", ".join(
        f"{r['median_ms']:.1f} ms by {r['solver']} ({r['iterations']} iterations)" for r in qps
    )
    slowest = max(qps, key=lambda r: r["median_ms"])
    nlp = [r for r in rows if r["kind"].startswith("discrete-nlp")]
    sqp = [r for r in nlp if r["solver"] == "sqp-qrqp"]
    fine = min(sqp, key=_step_s) if sqp else None
    c = by.get(("c-qp", "generated C (dual active set)"))
    c_sqp = by.get(("c-sqp", "generated C (dual active set)"))
    parts = [
        f"Timed on {mach['cpu']} ({mach['cpus']} CPUs, shared; 1-minute load "
        f"{mach['load_1min']:.1f} before and {mach['load_1min_after']:.1f} after), all loops in "
        "one process one after the other, medians quoted because the machine is noisy. "
        f"The linearised QP is solved in {each}, against OOQP's 11 ms on an i5-9300H "
        f"({_order(px['median_ms'] / 11.0)} for {name}, the planner's default backend); the "
        f"whole planning step takes {step['median_ms']:.0f} ms with {name}. The spread "
        f"between our backends (a factor {slowest['median_ms'] / px['median_ms']:.3g} from "
        f"{name} to the slowest) and between repeats on this loaded machine is as "
        "large as any gap to the paper's number, and the CPUs differ, so only the order of "
        "magnitude is comparable."
    ]
    if fine is not None:
        parts.append(
            f" The SQP is where we differ: on {_step(fine)} setpoints CasADi's "
            f"sqpmethod with qrqp takes {fine['median_ms']:.0f} ms "
            f"{'in its one solve ' if fine['repeats'] == 1 else ''}"
            f"({fine['median_ms'] / px['median_ms']:.3g} times the {name} QP; "
            f"{fine['variables']} variables, {fine['iterations']} iterations), against ACADOS's "
            "13 ms (1.2 times OOQP). The difference is the solver, not SQP: ACADOS exploits "
            "the stage structure of a discrete-time optimal control problem (HPIPM's Riccati "
            "recursion in generated code), while qrqp factorises the whole sparse KKT system; "
            "the paper's conclusion that the two formulations take similar time off board does "
            "not transfer to a generic SQP. The discretised answer's snap cost is "
            f"{fine['snap_cost'] / px['snap_cost']:.2f} times the QP's."
        )
    for name in OCP_SOLVERS:
        mine = sorted((r for r in nlp if r["solver"] == name), key=_step_s)
        if not mine:
            continue
        solved = [r for r in mine if r["status"] == "solved"]
        finest = mine[0]
        text = (
            f" {name} (structure-exploiting) on {_step(finest)} setpoints: "
            f"{finest['status']} in {finest['median_ms']:.0f} ms, {finest['iterations']} "
            f"iterations ({finest['median_ms'] / step['median_ms']:.3g} times the planning step)"
        )
        if solved and solved[0] is not finest:
            best = solved[0]
            text += (
                f"; its finest solved step is {_step(best)}: {best['median_ms']:.0f} ms, "
                f"{best['median_ms'] / step['median_ms']:.3g} times the planning step"
            )
        parts.append(text + ".")
    c_ocp = sorted((r for r in rows if r["kind"].startswith("c-ocp")), key=_step_s)
    if any(r["solver"] == "fatrop" for r in nlp):
        target = blasfeo_target()
        kernels = " (plain C kernels, no AVX2)" if target == "GENERIC" else ""
        parts.append(
            f" CasADi's BLASFEO, on which fatrop's and HPIPM's factorisations run, is built for "
            f"its {target} target here{kernels}."
        )
    for r in c_ocp:
        py = by.get((f"discrete-nlp-{_step(r).replace(' ', '')}", "fatrop"))
        versus = f" (from Python {py['median_ms']:.1f} ms)" if py is not None else ""
        parts.append(
            f" fatrop's generated C on {_step(r)} setpoints: {r['status']} in "
            f"{r['median_ms']:.1f} ms inside C{versus}, "
            f"{r['median_ms'] / step['median_ms']:.3g} times the planning step."
        )
    if c is not None:
        parts.append(
            f" The generated C library runs the whole replanning step in {c['median_ms']:.1f} ms "
            f"(p99 {c['p99_ms']:.1f} ms) on this x86 machine, against the paper's 28-29 ms on "
            "board; no ARM board was available, so the on-board column is not reproduced."
        )
    if c is not None and c_sqp is not None:
        parts.append(
            f" Generated code narrows the gap: the C library's SQP on the exact cone "
            f"(spline coefficients, not setpoints) takes {c_sqp['median_ms']:.1f} ms, "
            f"{c_sqp['median_ms'] / c['median_ms']:.1f} times its QP, for a snap cost "
            f"{c_sqp['snap_cost'] / c['snap_cost']:.3f} times the QP's."
        )
    return "".join(parts)


def run(config: RunConfig) -> ExperimentOutput:
    """Table "solving time": one executor task times everything (:class:`TimingSpec`; quick:
    :meth:`TimingSpec.quick`); ``config.trials`` overrides the QP repeats."""
    spec = TimingSpec.quick() if config.quick else TimingSpec()
    if config.trials is not None:
        spec = replace(spec, qp_repeats=int(config.trials))
    (result,) = config.executor.map(time_solvers, [spec], desc="solver timing")
    rows = _table(result.rows)
    mach = result.machine
    return ExperimentOutput(
        name=EXPERIMENT.name,
        title=EXPERIMENT.title,
        paper_ref=EXPERIMENT.paper_ref,
        rows=rows,
        comparisons=_comparisons(rows),
        summary=_summary(rows, mach),
        figure=_figure(result.rows),
        settings={
            "machine": f"{mach['cpu']} ({mach['platform']}, {mach['cpus']} CPUs)",
            "load (1 min) before/after": f"{mach['load_1min']:.2f}/{mach['load_1min_after']:.2f}",
            "scenario": f"{spec.inclination_deg:g} deg pad {spec.distance:g} m ahead",
            "repeats": f"QP {spec.qp_repeats}, planner {spec.plan_repeats}, "
            + ", ".join(f"NLP {1e3 * s:g} ms {n}" for s, n in spec.sqp_steps)
            + f" ({', '.join(spec.nlp_solvers)})"
            + (f", C {spec.c_runs}" if spec.c_formulations else "")
            + (
                ", C fatrop "
                + ", ".join(f"{1e3 * s:g} ms" for s in spec.c_ocp_steps)
                + f" {spec.c_ocp_runs}"
                if spec.c_ocp_steps
                else ""
            ),
            "timing": "all loops in one executor task, one after the other; medians",
            "executor": config.executor.name,
        },
    )


EXPERIMENT = Experiment(
    name="solver-timing",
    title="Solving time: QP backends against the discretised NLP (this machine)",
    paper_ref='table "solving time" (tab:solving_time)',
    run=run,
)
