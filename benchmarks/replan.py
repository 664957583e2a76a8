"""Replanning latency: the full step per QP backend beside CVXPY, the SQP and the generated C.

Measured in one run, on one core (BLAS threads set to 1 before numpy loads and the process
pinned to one CPU where the OS allows it), on the 3.5 m, 90-degree case with 8 FoV points:

* **the step, per QP backend** (``osqp``, ``proxsuite``, ``daqp``, ``piqp``): one replanning step
  of the AVP loop, :func:`avp_opt.avp.step.replan_step` (anticipation of eq. "anti", the pad
  estimate, the FoV rows re-linearised around the plan being flown, QP build, equality
  elimination, solve, every row re-checked, the exact thrust check of Algorithm "GBC", the
  time extensions and the body-rate check), 0.3 s into the first plan with a 2 mm / 2 cm/s
  estimate error and a pad estimate 1 cm and 0.5 degree off;
* **cvxpy**: the final QP of that step modelled in CVXPY as a user writes it (variable,
  ``quad_form``, ``==`` and ``<=`` rows; the full problem, no elimination) and solved by its
  default QP solver, Clarabel, at its default tolerances, model construction included;
* **sqp**: the SQP discretisation of the same request (flat-state setpoints every 20 ms, CasADi
  ``sqpmethod`` with ``qrqp``, the step's FoV rows; warm-started from the QP's answer, the
  solver call only, as :mod:`avp_opt.compare` times it);
* **c**, **c_sqp**: the generated C library (:mod:`avp_opt.codegen`, ``-O2``) on the same request
  around the same plan, ``avp_replan`` timed inside C (``avp_example --bench``), in its ``qp``
  and ``sqp`` formulations; **c_from_python**: the ``qp`` library called from Python through
  :class:`avp_opt.codegen.CReplanner` (ctypes, the trajectory object built), on the same request.
  The C library drops every FoV row when a pass fails (``drop-all``) and has no elastic LP.

These are the paper's FoV step (``planner.fov_method = "passes"``, :func:`paper_case`), whose
QP the CVXPY model, the SQP and the C library reproduce. **replan_scp** and **episode_scp** time
the planner's default FoV step, the elastic SCP (:mod:`avp_opt.fov_elastic`) with the loop's
budget (``AvpSettings.fov_iterations`` subproblems from the plan being flown), with the default
backend: the same step, and every step of one AVP episode replayed.

Every entry has the median and p99 over its runs (ms) and ``vs_cvxpy``, the ratio of the CVXPY
model's median to its own. The step is timed twice: the nominal step (from the plan's own state
towards the true pad) and one with estimate errors (``replan_perturbed``), since whether a FoV
point conflicts (and the elastic LP runs) decides most of its cost; every step of one AVP
episode is also replayed per backend (``episode``). For the fastest backend both steps are
broken into their parts (each timed on its own, so they need not add up exactly) and profiled
(``--profile``).

Scaling (``--no-scaling`` skips it): the step's latency against the number of segments (1 to 8),
FoV points (0 to 32) and the degree (7 to 15), one varied at a time around 2 segments, 8 points,
degree 9; a table and a plot beside the JSON file, named after it (``--json docs/latency.json``
writes ``docs/latency_scaling.md`` and ``docs/latency_scaling.png``, the documentation's copy;
the default, ``benchmarks/results/latest_scaling.md`` and ``.png``).

    python -m benchmarks.replan [--quick] [--json F] [--backend B] [--no-scaling] [--profile]

``make bench`` writes ``benchmarks/results/latest.json``.
"""

from __future__ import annotations

import os

if __name__ == "__main__":  # one core: before numpy is imported (not when imported by tests)
    for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import cProfile  # noqa: E402
import dataclasses  # noqa: E402
import io  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import pstats  # noqa: E402
import shutil  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from collections.abc import Callable, Iterator  # noqa: E402
from dataclasses import dataclass  # noqa: E402
from pathlib import Path  # noqa: E402
from typing import Any  # noqa: E402

import numpy as np  # noqa: E402
from tqdm import tqdm  # noqa: E402

from avp_opt import timing  # noqa: E402
from avp_opt.avp import run_episode  # noqa: E402
from avp_opt.avp.pad_filter import PadEstimate  # noqa: E402
from avp_opt.avp.settings import AvpSettings  # noqa: E402
from avp_opt.avp.step import (  # noqa: E402
    ReplanInputs,
    ReplanStep,
    loop_request,
    peak_body_rate,
)
from avp_opt.errors import AvpError  # noqa: E402
from avp_opt.formulations.elastic import conflicting_groups  # noqa: E402
from avp_opt.formulations.fov import fov_times, linearize_fov  # noqa: E402
from avp_opt.formulations.nlp import build_discrete_nlp, make_nlp_solver  # noqa: E402
from avp_opt.formulations.qp import FOV_GROUPS, build_perching_qp  # noqa: E402
from avp_opt.machine import machine  # noqa: E402
from avp_opt.planner import plan  # noqa: E402
from avp_opt.scenario import Scenario, scenario_from_flags  # noqa: E402
from avp_opt.solvers import (  # noqa: E402
    BACKENDS,
    DEFAULT_SOLVER,
    SolverOptions,
    available_backends,
    solve_qp,
)
from avp_opt.thrust_bounds import check_thrust  # noqa: E402

RESULTS = Path(__file__).resolve().parent / "results"


@dataclass(frozen=True)
class Config:
    """Runs per timed loop and what to include."""

    step_runs: int = 300
    """Steps timed per backend (fewer for a backend slower than ``budget_s`` allows)."""
    budget_s: float = 6.0
    """Wall-clock budget of one timed loop, s: a loop stops early past it (at least 5 runs)."""
    cvxpy_runs: int = 60
    sqp_runs: int = 10
    c_runs: int = 5000
    scaling_runs: int = 40
    replay_repeats: int = 3
    """Runs of each recorded episode step per backend (the step's figure is their median)."""
    segments: tuple[int, ...] = (1, 2, 3, 4, 5, 6, 7, 8)
    fov_points: tuple[int, ...] = (0, 1, 2, 4, 8, 12, 16, 24, 32)
    degrees: tuple[int, ...] = (7, 8, 9, 10, 11, 12, 13, 14, 15)


FULL = Config()
QUICK = Config(
    step_runs=3,
    budget_s=2.0,
    cvxpy_runs=2,
    sqp_runs=1,
    c_runs=20,
    scaling_runs=2,
    replay_repeats=1,
    segments=(1, 2, 3),
    fov_points=(0, 8),
    degrees=(9, 11),
)

T_RP = 0.3
"""Replanning time of the timed step, s into the first plan."""
PAD_STD = 0.005
"""Standard deviation of the step's pad estimate, m per axis (the touchdown margin is sized
from it)."""


@contextlib.contextmanager
def one_core() -> Iterator[str]:
    """Pin this process to the first CPU it may run on for the duration (the previous affinity
    comes back afterwards); yields what was done."""
    if not hasattr(os, "sched_setaffinity"):
        yield "not pinned (no sched_setaffinity)"
        return
    before = os.sched_getaffinity(0)
    cpu = min(before)
    os.sched_setaffinity(0, {cpu})
    try:
        yield f"pinned to CPU {cpu}"
    finally:
        os.sched_setaffinity(0, before)


def timed(call: Callable[[], object], runs: int, budget_s: float) -> tuple[list[float], object]:
    """Wall times (ms) of ``runs`` calls after one warm-up call (stopping after ``budget_s``
    once at least 5 runs are in), and the last call's value."""
    return timing.timed(call, runs, budget_s=budget_s, warmup=True)


def stats(times: list[float]) -> dict[str, float]:
    """Median and p99 (ms) and the number of runs."""
    median, p99 = timing.median_p99(times)
    return {"median_ms": median, "p99_ms": p99, "runs": len(times)}


def step_case(
    scenario: Scenario, settings: AvpSettings, perturbed: bool = False, first: str = DEFAULT_SOLVER
) -> ReplanInputs:
    """The step 0.3 s into the loop's first plan of ``scenario`` (made with backend
    ``first``): from the plan's own state towards the true pad (``perturbed=False``), or with a
    2 mm / 2 cm/s estimate error and a pad estimate 1 cm and 0.5 degree off (``True``). Which
    FoV points stay compatible depends on the step (on the 3.5 m wall one conflicts in the
    nominal step, none in the perturbed one; 3 in 4 steps of an episode have a conflict).
    Raises the planner's error when the first plan fails."""
    request = loop_request(scenario, dataclasses.replace(settings, solver=first))
    current = plan(request, diagnostics=False).trajectory
    t_ex = T_RP + settings.latency_floor_s
    pos, vel = current.evaluate(T_RP, 0)[:3], current.evaluate(T_RP, 1)[:3]
    pad = scenario.pad
    tilt = math.radians(0.5) if perturbed else 0.0
    shift = 0.01 if perturbed else 0.0
    normal = math.cos(tilt) * pad.normal + math.sin(tilt) * pad.lateral
    estimate = PadEstimate(
        position=np.asarray(scenario.target.position, float) + shift * pad.lateral,
        normal=normal,
        covariance=PAD_STD**2 * np.eye(3),
        used=1,
        rejected=0,
        t=T_RP,
    )
    err = (0.002, 0.02) if perturbed else (0.0, 0.0)
    return ReplanInputs(scenario, current, T_RP, t_ex, pos + err[0], vel + err[1], estimate)


def settings_for(backend: str) -> AvpSettings:
    """The loop's settings with ``backend`` and no fallback backend."""
    return dataclasses.replace(AvpSettings(), solver=backend)


def time_steps(case: ReplanInputs, backends: list[str], cfg: Config) -> dict[str, dict[str, Any]]:
    """The step per backend (module docstring)."""
    out: dict[str, dict[str, Any]] = {}
    for backend in tqdm(backends, desc="step per backend", leave=False, disable=None):
        s = settings_for(backend)
        times, step = timed(lambda s=s: case.run(s), cfg.step_runs, cfg.budget_s)
        assert isinstance(step, ReplanStep)
        res = step.attempt.result
        out[backend] = {
            **stats(times),
            "status": "solved" if res is not None else step.attempt.error,
            "extensions": res.extensions if res is not None else None,
            "fov_points_kept": len(res.fov.kept) if res is not None else None,
        }
    return out


def paper_case() -> Scenario:
    """The 3.5 m, 90-degree case with the paper's FoV step (``fov_method = "passes"``, 8 points):
    the step whose QP the CVXPY model, the SQP and the C library reproduce."""
    sc = scenario_from_flags(distance=3.5, incline_deg=90)
    return sc.replace(planner=dataclasses.replace(sc.planner, fov_method="passes"))


def record_episode(seed: int = 0, scenario: Scenario | None = None) -> list[ReplanInputs]:
    """The inputs of every replanning step of one AVP episode (default: :func:`paper_case`;
    default loop settings and estimate noise, analytic detector, ``seed``)."""
    steps: list[ReplanInputs] = []
    sc = scenario or paper_case()
    run_episode(sc, AvpSettings(), seed=seed, on_replan=lambda st: steps.append(st.inputs))
    return steps


def replay_episode(
    steps: list[ReplanInputs], backends: list[str], repeats: int
) -> dict[str, dict[str, Any]]:
    """Each recorded step replayed with each backend (the median of ``repeats`` runs per step):
    the median and p99 over the steps, and how many had a FoV conflict (a point dropped) or
    failed."""
    out: dict[str, dict[str, Any]] = {}
    for backend in tqdm(backends, desc="episode replay", leave=False, disable=None):
        s = settings_for(backend)
        per_step: list[float] = []
        kinds: list[str] = []
        for inputs in steps:
            times, step = timed(lambda i=inputs, s=s: i.run(s), repeats, 1.0)
            assert isinstance(step, ReplanStep)
            per_step.append(float(np.median(times)))
            res = step.attempt.result
            if res is None:
                kinds.append("failed")
            elif res.fov.requested and len(res.fov.kept) < len(res.fov.times):
                kinds.append("conflict")
            else:
                kinds.append("clean")
        arr = np.asarray(per_step)
        by = {k: arr[np.asarray(kinds) == k] for k in ("clean", "conflict", "failed")}

        def med(x: np.ndarray) -> float:
            return float(np.median(x)) if x.size else math.nan

        out[backend] = {
            **stats(per_step),
            "steps": len(steps),
            "fov_conflicts": int(by["conflict"].size),
            "failed": int(by["failed"].size),
            "max_ms": float(arr.max()) if arr.size else math.nan,
            "median_clean_ms": med(by["clean"]),
            "median_conflict_ms": med(by["conflict"]),
        }
    return out


def time_cvxpy(qp_data: Any, cfg: Config) -> dict[str, Any]:
    """The CVXPY model of the step's final QP at CVXPY's default tolerances (module docstring)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        times, sol = timed(
            lambda: solve_qp(qp_data, "cvxpy", SolverOptions()), cfg.cvxpy_runs, cfg.budget_s
        )
    return {**stats(times), "status": getattr(sol, "native_status", "?")}


def time_sqp(step: ReplanStep, cfg: Config, h: float = 0.02) -> dict[str, Any]:
    """The SQP discretisation of the step's request (module docstring)."""
    res = step.attempt.result
    assert res is not None
    sc = res.qp.scenario
    total, frac, targets = res.nlp_fov_rows()
    tic = time.perf_counter()
    problem = build_discrete_nlp(sc, total, h, fov_points=frac, fov_targets=targets)
    solver = make_nlp_solver(problem, "sqp-qrqp", max_iter=50)
    build_ms = 1e3 * (time.perf_counter() - tic)
    traj = dataclasses.replace(res.trajectory, t0=0.0)
    x0 = problem.x_from_trajectory(traj)
    results = [solver(x0) for _ in range(max(cfg.sqp_runs, 1))]
    return {
        **stats([1e3 * r.solve_time_s for r in results]),
        "status": results[-1].status.value,
        "iterations": results[-1].iterations,
        "variables": problem.n,
        "step_ms": 1e3 * h,
        "build_ms": build_ms,
    }


def time_c(step: ReplanStep, case: ReplanInputs, cfg: Config) -> dict[str, dict[str, Any]]:
    """The generated C library on the step's request, both formulations (module docstring);
    empty when there is no C compiler."""
    if shutil.which("cc") is None or shutil.which("make") is None:
        return {}
    from avp_opt.codegen.binding import CReplanner
    from avp_opt.codegen.export import bench_example, build_c, export_c, write_input_file
    from avp_opt.codegen.layout import reference_scenario

    request = reference_scenario(step.request)
    out: dict[str, dict[str, Any]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for formulation, key in (("qp", "c"), ("sqp", "c_sqp")):
            d = Path(tmp) / formulation
            export_c(request, d, formulation=formulation)
            build_c(d)
            write_input_file(
                request, d / "step.txt", previous=case.current, previous_offset=case.t_ex
            )
            b = bench_example(d, d / "step.txt", cfg.c_runs)
            out[key] = {
                "median_ms": b.median_ms,
                "p99_ms": b.p99_ms,
                "runs": b.runs,
                "status": "solved" if b.status == 0 else f"status {b.status}",
            }
            if formulation == "qp":  # the same library called from Python (ctypes)
                lib = CReplanner(d)
                offset = case.t_ex - case.current.t0

                def call(lib: CReplanner = lib, offset: float = offset) -> object:
                    return lib.replan(request, case.current, offset, t0=case.t_ex)

                times, res = timed(call, cfg.step_runs, cfg.budget_s)
                out["c_from_python"] = {
                    **stats(times),
                    "status": "solved" if getattr(res, "status", 1) == 0 else "failed",
                }
    return out


def breakdown(case: ReplanInputs, backend: str, cfg: Config) -> dict[str, float]:
    """Median (ms) of each part of the step with ``backend``, each timed on its own."""
    s = settings_for(backend)
    step = case.run(s)
    res = step.attempt.result
    if res is None:
        return {}
    req, traj = step.request, res.trajectory
    d = res.qp.durations
    pl = req.planner
    times = fov_times(float(d.sum()), pl.fov_points)
    lin = linearize_fov(req, case.current, times, t_start=case.t_ex, policy=pl.fov_policy)
    runs, budget = max(cfg.step_runs // 3, 3), cfg.budget_s / 4
    parts: dict[str, Callable[[], object]] = {
        "whole step": lambda: case.run(s),
        "plan()": lambda: plan(req, previous=case.current, t0=case.t_ex, diagnostics=False),
        "FoV linearisation": lambda: linearize_fov(
            req, case.current, times, t_start=case.t_ex, policy=pl.fov_policy
        ),
        "QP build": lambda: build_perching_qp(req, d, lin),
        "QP solve (elimination included)": lambda: solve_qp(res.qp.data, backend),
        "thrust check (GBC)": lambda: check_thrust(traj, req.vehicle),
        "body-rate check": lambda: peak_body_rate(traj, req),
    }
    if len(res.fov.kept) < len(res.fov.times):  # the pass with every point failed
        full = build_perching_qp(req, d, lin).data
        hard = [g for g, r in full.group_specs.items() if r.group not in FOV_GROUPS]
        parts["elastic LP (the FoV conflict)"] = lambda: conflicting_groups(
            full, hard=hard, minimal=pl.fov_fallback == "drop-conflicting"
        )
    return {name: float(np.median(timed(f, runs, budget)[0])) for name, f in parts.items()}


def profile(case: ReplanInputs, backend: str, runs: int = 200, top: int = 25) -> str:
    """cProfile of ``runs`` steps with ``backend``, the ``top`` functions by own time."""
    s = settings_for(backend)
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(runs):
        case.run(s)
    prof.disable()
    buf = io.StringIO()
    pstats.Stats(prof, stream=buf).sort_stats("tottime").print_stats(top)
    return buf.getvalue()


def scaling(backend: str, cfg: Config) -> list[dict[str, Any]]:
    """The step's latency (``backend``) with one of segments, FoV points and degree varied."""
    base = paper_case()
    grid = (
        [("segments", v, {"segments": v}) for v in cfg.segments]
        + [("fov_points", v, {"fov_points": v}) for v in cfg.fov_points]
        + [("degree", v, {"degree": v}) for v in cfg.degrees]
    )
    rows = []
    s = settings_for(backend)
    for param, value, change in tqdm(grid, desc="scaling", leave=False, disable=None):
        sc = base.replace(planner=dataclasses.replace(base.planner, **change))
        row: dict[str, Any] = {"parameter": param, "value": value}
        try:
            case = step_case(sc, s, first=backend)
        except AvpError as e:
            rows.append({**row, "status": f"first plan: {type(e).__name__}: {e}"})
            continue
        times, step = timed(lambda case=case: case.run(s), cfg.scaling_runs, cfg.budget_s / 3)
        assert isinstance(step, ReplanStep)
        res = step.attempt.result
        rows.append(
            {
                **row,
                **stats(times),
                "status": "solved" if res is not None else step.attempt.error,
                "variables": res.qp.data.n if res is not None else None,
                "rows": res.qp.data.m if res is not None else None,
                "fov_points_kept": len(res.fov.kept) if res is not None else None,
            }
        )
    return rows


def scaling_outputs(rows: list[dict[str, Any]], backend: str, directory: Path, stem: str) -> None:
    """``STEM_scaling.md`` (a table per parameter) and ``STEM_scaling.png`` (median and p99
    against it) in ``directory``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = {"segments": "segments", "fov_points": "FoV points", "degree": "degree"}
    lines = [
        f"# Replanning step latency against the problem size ({backend})",
        "",
        "One parameter varied at a time around 2 segments, 8 FoV points, degree 9; the 3.5 m",
        "90-degree case; `python -m benchmarks.replan`. Medians and p99 in ms. Where fewer FoV",
        "points are kept than requested, a pass conflicted and the elastic LP ran: that, more",
        "than the size, sets the cost.",
        "",
    ]
    fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), sharey=True)
    for ax, (param, label) in zip(axes, labels.items(), strict=True):
        sub = [r for r in rows if r["parameter"] == param]
        lines += [
            f"## {label}",
            "",
            f"| {label} | variables | rows | FoV points kept | median ms | p99 ms | status |",
            "|---:|---:|---:|---:|---:|---:|---|",
        ]
        for r in sub:
            med = f"{r['median_ms']:.3f}" if "median_ms" in r else "-"
            p99 = f"{r['p99_ms']:.3f}" if "p99_ms" in r else "-"
            lines.append(
                f"| {r['value']} | {r.get('variables') or '-'} | {r.get('rows') or '-'} | "
                f"{r.get('fov_points_kept', '-')} | {med} | {p99} | {r['status']} |"
            )
        lines.append("")
        ok = [r for r in sub if "median_ms" in r and r["status"] == "solved"]
        x = [r["value"] for r in ok]
        ax.plot(x, [r["median_ms"] for r in ok], "o-", label="median")
        ax.plot(x, [r["p99_ms"] for r in ok], "s--", label="p99")
        requested = {"fov_points": None}.get(param, 8)
        hit = [
            r
            for r in ok
            if r.get("fov_points_kept") is not None
            and r["fov_points_kept"] < (r["value"] if requested is None else requested)
        ]
        ax.plot(
            [r["value"] for r in hit],
            [r["median_ms"] for r in hit],
            "rx",
            ms=11,
            mew=2,
            label="a FoV point conflicted (elastic LP)",
        )
        ax.set_xlabel(label)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("replanning step (ms)")
    axes[0].legend(fontsize=8)
    fig.suptitle(f"Replanning step latency, {backend} backend, one core")
    fig.tight_layout()
    directory.mkdir(parents=True, exist_ok=True)
    fig.savefig(directory / f"{stem}_scaling.png", dpi=110)
    plt.close(fig)
    (directory / f"{stem}_scaling.md").write_text("\n".join(lines))


def machine_line(info: dict[str, Any], pinned: str) -> str:
    """One line: CPU model, count, platform, Python, pinning and the load when it started."""
    return (
        f"{info['cpu']} ({info['cpus']} CPUs), {info['platform']}, Python "
        f"{sys.version.split()[0]}, {pinned}, load {info['load_1min']:.2f} at start"
    )


def run(
    cfg: Config, backends: list[str] | None = None, with_scaling: bool = True
) -> dict[str, Any]:
    """All figures (module docstring) as the ``latest.json`` document, measured on one core."""
    with one_core() as pinned:
        return _run(cfg, backends, with_scaling, pinned)


def _run(
    cfg: Config, backends: list[str] | None, with_scaling: bool, pinned: str
) -> dict[str, Any]:
    info = machine()
    names = backends or [b for b in available_backends() if b != "cvxpy"]
    sc = paper_case()
    case = step_case(sc, AvpSettings())
    replan: dict[str, dict[str, Any]] = time_steps(case, names, cfg)
    case_b = step_case(sc, AvpSettings(), perturbed=True)
    perturbed = time_steps(case_b, names, cfg)
    ref_step = case.run(settings_for(DEFAULT_SOLVER if DEFAULT_SOLVER in names else names[0]))
    ref = ref_step.attempt.result
    if ref is None:
        raise RuntimeError(f"the reference step failed: {ref_step.attempt.error}")
    replan["cvxpy"] = time_cvxpy(ref.qp.data, cfg)
    replan["sqp"] = time_sqp(ref_step, cfg)
    replan.update(time_c(ref_step, case, cfg))
    cvx = replan["cvxpy"]["median_ms"]
    for v in (*replan.values(), *perturbed.values()):
        v["vs_cvxpy"] = cvx / v["median_ms"]
    solved = [b for b in names if replan[b]["status"] == "solved"]
    fastest = min(solved, key=lambda b: replan[b]["median_ms"]) if solved else names[0]
    doc: dict[str, Any] = {
        "machine": machine_line(info, pinned),
        "case": "3.5 m, 90 deg, 2 segments, degree 9, 8 FoV points; step 0.3 s into the plan",
        "replan": replan,
        "replan_perturbed": perturbed,
        "fastest_backend": fastest,
        "breakdown_ms": {
            "nominal": breakdown(case, fastest, cfg),
            "perturbed": breakdown(case_b, fastest, cfg),
        },
        "qp_size": {"variables": ref.qp.data.n, "rows": ref.qp.data.m},
    }
    steps = record_episode()
    doc["episode"] = replay_episode(steps, names, cfg.replay_repeats)
    # the default FoV step, the elastic SCP, with the loop's budget: the step and an episode
    scp = scenario_from_flags(distance=3.5, incline_deg=90)
    first = DEFAULT_SOLVER if DEFAULT_SOLVER in names else names[0]
    doc["replan_scp"] = time_steps(step_case(scp, AvpSettings()), [first], cfg)
    doc["episode_scp"] = replay_episode(record_episode(scenario=scp), [first], cfg.replay_repeats)
    if with_scaling:
        doc["scaling"] = {"backend": fastest, "rows": scaling(fastest, cfg)}
    doc["load_1min_after"] = machine()["load_1min"]
    return doc


def report(doc: dict[str, Any]) -> str:
    """The printed tables."""
    head = f"{'path':12s} {'median ms':>10s} {'p99 ms':>10s} {'runs':>6s} {'vs cvxpy':>9s}  status"

    def rows(entries: dict[str, dict[str, Any]]) -> list[str]:
        out = []
        for key, v in entries.items():
            kept = (
                f", {v['fov_points_kept']} of 8 FoV points kept" if "fov_points_kept" in v else ""
            )
            out.append(
                f"{key:12s} {v['median_ms']:10.3f} {v['p99_ms']:10.3f} {v['runs']:6d} "
                f"{v['vs_cvxpy']:8.1f}x  {v['status']}{kept}"
            )
        return out

    lines = [f"machine: {doc['machine']}", f"case: {doc['case']}", "", head]
    lines += rows(doc["replan"])
    lines += ["", "the same step with estimate errors (2 mm, 2 cm/s; pad 1 cm, 0.5 deg off):"]
    lines += rows(doc["replan_perturbed"])
    lines += ["", "the steps of one AVP episode replayed (median of each step over its runs):"]
    for key, v in doc["episode"].items():
        lines.append(
            f"{key:12s} {v['median_ms']:10.3f} {v['p99_ms']:10.3f} {v['steps']:6d} steps: "
            f"{v['fov_conflicts']} with a FoV conflict (median {v['median_conflict_ms']:.2f} ms), "
            f"the others {v['median_clean_ms']:.2f} ms, {v['failed']} failed, "
            f"max {v['max_ms']:.1f} ms"
        )
    if "replan_scp" in doc:
        lines += ["", "the default FoV step (elastic SCP, AvpSettings.fov_iterations subproblems):"]
        for key, v in doc["replan_scp"].items():
            lines.append(
                f"{key:12s} {v['median_ms']:10.3f} {v['p99_ms']:10.3f} {v['runs']:6d}  "
                f"{v['status']}"
            )
        for key, v in doc["episode_scp"].items():
            lines.append(
                f"{key:12s} episode replay: median {v['median_ms']:.2f} ms, p99 "
                f"{v['p99_ms']:.2f} ms, max {v['max_ms']:.1f} ms over {v['steps']} steps, "
                f"{v['failed']} failed (the 30 Hz period: 33.3 ms)"
            )
    for which, parts in doc["breakdown_ms"].items():
        lines += ["", f"parts of the {which} step ({doc['fastest_backend']}), medians:"]
        for name, ms in parts.items():
            lines.append(f"  {name:34s} {ms:8.3f} ms")
    if "scaling" in doc:
        lines += ["", f"scaling ({doc['scaling']['backend']}):"]
        for r in doc["scaling"]["rows"]:
            med = f"{r['median_ms']:8.3f} ms" if "median_ms" in r else "       -   "
            kept = r.get("fov_points_kept", "-")
            lines.append(
                f"  {r['parameter']:10s} {r['value']:3d}  {med}  {kept} FoV points kept, "
                f"{r['status']}"
            )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="a few runs (seconds)")
    ap.add_argument("--json", type=Path, default=RESULTS / "latest.json", help="output file")
    ap.add_argument(
        "--backend", action="append", choices=sorted(set(BACKENDS) - {"cvxpy"}),
        help="time only these backends (repeatable; default all available)",
    )  # fmt: skip
    ap.add_argument("--no-scaling", action="store_true", help="skip the scaling study")
    ap.add_argument("--profile", action="store_true", help="print a profile of the fastest step")
    args = ap.parse_args(argv)
    cfg = QUICK if args.quick else FULL
    doc = run(cfg, args.backend, with_scaling=not args.no_scaling)
    print(report(doc))
    args.json.parent.mkdir(parents=True, exist_ok=True)
    args.json.write_text(json.dumps(doc, indent=2))
    if "scaling" in doc:
        rows, backend = doc["scaling"]["rows"], doc["scaling"]["backend"]
        scaling_outputs(rows, backend, args.json.parent, args.json.stem)
    if args.profile:
        sc = paper_case()
        print(profile(step_case(sc, AvpSettings()), doc["fastest_backend"]))
    return 0


if __name__ == "__main__":
    sys.exit(main())
