"""The full rigid-body NLP beside the flatness QP (issue 20, point 4; no table of the paper).

For each case (a 90-degree wall 3.5 m and 7.5 m ahead, a 60-degree pad 3.5 m ahead) the QP plans
with the paper's vehicle (:func:`avp_opt.planner.plan`, the default perception-aware method),
and the rigid-body NLP of :func:`~avp_opt.formulations.nlp.rigid_body.build_rigid_body_nlp`
(position, velocity, attitude, body rate; thrust and moments as inputs; the exact cone, the perch
conditions on the state) is solved by ipopt from that plan at the same duration, once for the
paper's vehicle (thrust limits only) and once for the closed loop's vehicle
(:data:`avp_opt.sim.flight_limits.FLIGHT_LIMITS`: ``|M| <= 0.17`` N m, ``|M_3| <= 0.03`` N m,
``|Omega| <= 15`` rad/s on the real inputs and state).

Side by side, measured the same way for both (:class:`~avp_opt.formulations.nlp.rigid_body_measures.
RigidBodyMeasures`): the effort ``int |M|^2 + lambda^2 (d tau/dt)^2 dt`` (N^2 m^2 s; the NLP's
cost, on the QP's path through the flatness map), the share of the time with the pad centre in
the cone (eq. "fov nonlinear"), the largest thrust, moment, yaw moment and body rate, and the
flight limits each exceeds: whether the QP's assumption that its flat path is flyable by the
real inputs holds. Solver status, iterations, solve time and KKT residuals of every answer.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from ..formulations.nlp import solve_nlp
from ..formulations.nlp.rigid_body import build_rigid_body_nlp
from ..formulations.nlp.rigid_body_measures import compare_with_plan, flown_states
from ..metrics import flatness_along
from ..planner import plan
from ..scenario import Scenario, scenario_from_flags
from ..sim.flight_limits import FLIGHT_LIMITS, flight_scenario
from .base import Comparison, Experiment, ExperimentOutput, RunConfig

__all__ = ["EXPERIMENT", "RigidBodySpec", "CaseResult", "solve_case", "format_table", "run", "main"]


@dataclass(frozen=True)
class RigidBodySpec:
    """The cases ``(distance m, inclination deg)``, the NLP's nodes, and which vehicles the NLP
    flies (``False``: the paper's, ``True``: the flight-limited one)."""

    cases: tuple[tuple[float, float], ...] = ((3.5, 90.0), (7.5, 90.0), (3.5, 60.0))
    nodes: int = 41
    limited: tuple[bool, ...] = (False, True)
    max_iter: int = 500

    @classmethod
    def quick(cls) -> RigidBodySpec:
        """Seconds' worth: the 3.5 m wall, 31 nodes, the limited vehicle only."""
        return cls(cases=((3.5, 90.0),), nodes=31, limited=(True,))


@dataclass(frozen=True)
class CaseResult:
    """One case: the table rows and, per row, the time series of the figure (s, N m, rad/s)."""

    rows: list[dict[str, Any]]
    series: list[dict[str, np.ndarray]]


def _scenario(distance: float, incline: float) -> Scenario:
    return scenario_from_flags(distance=distance, incline_deg=incline)


def _limit_text(violations: list[str]) -> str:
    return "yes" if not violations else "no: " + "; ".join(violations)


def solve_case(item: tuple[RigidBodySpec, float, float]) -> CaseResult:
    """Plan the case with the QP, solve the rigid-body NLP(s) from it (module docstring)."""
    spec, distance, incline = item
    sc = _scenario(distance, incline)
    limited_vehicle = flight_scenario(sc).vehicle
    label = f"{distance:g} m, {incline:g} deg"
    tic = time.perf_counter()
    qp = plan(sc)
    plan_time = time.perf_counter() - tic
    traj = qp.trajectory
    rows: list[dict[str, Any]] = []
    series: list[dict[str, np.ndarray]] = []
    for limited in spec.limited:
        nsc = flight_scenario(sc) if limited else sc
        problem = build_rigid_body_nlp(nsc, traj.duration, nodes=spec.nodes)
        x0 = problem.x_from_trajectory(traj)
        res = solve_nlp(problem, "ipopt", x0=x0, max_iter=spec.max_iter)
        cmp = compare_with_plan(problem, res, traj)
        if not rows:  # the QP row, measured with the same weight
            kkt = qp.kkt
            rows.append({
                "case": label, "formulation": "flatness QP", "status": qp.solution.status.value,
                "iterations": qp.solution.iterations, "time_s": plan_time,
                **asdict(cmp.qp), "effort_on_nlp_grid": cmp.guess_effort,
                "within_flight_limits": _limit_text(cmp.qp.violations(limited_vehicle)),
                "stationarity": kkt.stationarity, "primal": kkt.primal,
                "complementarity": kkt.complementarity, "max_violation": float("nan"),
                "duration_s": traj.duration, "nodes": 0,
            })  # fmt: skip
            series.append(_qp_series(sc, traj))
        rows.append({
            "case": label,
            "formulation": "rigid-body NLP" + (", flight limits" if limited else ""),
            "status": cmp.status, "iterations": cmp.iterations, "time_s": cmp.solve_time_s,
            **asdict(cmp.nlp), "effort_on_nlp_grid": cmp.nlp.effort,
            "within_flight_limits": _limit_text(cmp.nlp.violations(limited_vehicle)),
            "stationarity": cmp.kkt["stationarity"], "primal": cmp.kkt["primal"],
            "complementarity": cmp.kkt["complementarity"], "max_violation": cmp.max_violation,
            "duration_s": traj.duration, "nodes": spec.nodes,
        })  # fmt: skip
        series.append(_nlp_series(problem, res.x))
    return CaseResult(rows, series)


def _qp_series(sc: Scenario, traj: Any) -> dict[str, np.ndarray]:
    t = traj.sample(801)
    _, _, _, Om, _, M = flatness_along(traj, sc.vehicle, t)
    return {
        "t": t - traj.t0,
        "moment": np.linalg.norm(M, axis=1),
        "rate": np.linalg.norm(Om, axis=1),
    }


def _nlp_series(problem: Any, xv: np.ndarray) -> dict[str, np.ndarray]:
    t, states, inputs = flown_states(problem, xv, 801)
    return {
        "t": t,
        "moment": np.linalg.norm(inputs[:, 1:], axis=1),
        "rate": np.linalg.norm(states[:, 10:13], axis=1),
    }


def _figure(cases: list[CaseResult]) -> Any:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, len(cases), figsize=(4.5 * len(cases), 6), squeeze=False)
    for j, case in enumerate(cases):
        top, bottom = axes[0, j], axes[1, j]
        for row, s in zip(case.rows, case.series, strict=True):
            kw: dict[str, Any] = {"label": row["formulation"], "lw": 1.2}
            if row["formulation"] == "flatness QP":
                top.plot(s["t"], s["moment"], **kw)
            else:
                top.step(s["t"], s["moment"], where="post", **kw)
            bottom.plot(s["t"], s["rate"], **kw)
        top.axhline(FLIGHT_LIMITS.moment_max, color="k", ls=":", lw=1, label="flight limit")
        bottom.axhline(FLIGHT_LIMITS.body_rate_max, color="k", ls=":", lw=1, label="flight limit")
        top.set(title=case.rows[0]["case"], ylabel="|M| (N m)")
        bottom.set(xlabel="t (s)", ylabel="|Omega| (rad/s)")
        for ax in (top, bottom):
            ax.grid(True, alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    fig.suptitle("Real inputs: flatness QP against the rigid-body NLP (same duration)")
    fig.tight_layout()
    return fig


def _comparisons(rows: list[dict[str, Any]]) -> list[Comparison]:
    out = []
    for qp in (r for r in rows if r["formulation"] == "flatness QP"):
        for r in (r for r in rows if r["case"] == qp["case"] and r is not qp):
            name = f"{qp['case']}, {r['formulation']}"
            out.append(Comparison(f"{name}: effort over the QP's", r["effort"] / qp["effort"],
                                  None, "x", note=f"status {r['status']}"))  # fmt: skip
            out.append(Comparison(f"{name}: time in view (QP {qp['visibility_time']:.3f})",
                                  r["visibility_time"], None))  # fmt: skip
            out.append(Comparison(f"{name}: largest moment (QP {qp['moment_max']:.3g})",
                                  r["moment_max"], None, "N m"))  # fmt: skip
    return out


def _summary(rows: list[dict[str, Any]]) -> str:
    parts = [
        "The paper has no rigid-body reference; these are ours. The flatness QP's plan is flown "
        "by the rigid body exactly (flatness), so its real inputs are its flatness-map inputs. "
    ]
    for qp in (r for r in rows if r["formulation"] == "flatness QP"):
        nlps = [r for r in rows if r["case"] == qp["case"] and r is not qp]
        text = (
            f"{qp['case']}: the QP asks for up to {qp['moment_max']:.3g} N m "
            f"({qp['yaw_moment_max']:.3g} N m about b3) and {qp['body_rate_max']:.3g} rad/s, "
            f"within the flight limits: {qp['within_flight_limits']}. "
        )
        for r in nlps:
            text += (
                f"The {r['formulation']} ({r['status']}, {r['iterations']} iterations, "
                f"{r['time_s']:.2f} s) perches with the same duration and conditions for "
                f"{r['effort'] / qp['effort']:.3g} times the QP's effort, "
                f"{r['moment_max']:.3g} N m and {r['body_rate_max']:.3g} rad/s at most, "
                "the pad in view "
                f"{100 * r['visibility_time']:.1f} % of the time (QP "
                f"{100 * qp['visibility_time']:.1f} %). "
            )
        parts.append(text)
    qps = [r for r in rows if r["formulation"] == "flatness QP"]
    over = [q["case"] for q in qps if q["within_flight_limits"] != "yes"]
    fine = [
        r
        for r in rows
        if r["formulation"].endswith("flight limits")
        and r["status"] == "solved"
        and r["within_flight_limits"] == "yes"
    ]
    if over and fine:
        parts.append(
            f"The QP's flat paths exceed the flight limits in {len(over)} of {len(qps)} cases "
            f"({', '.join(over)}), while the rigid-body NLP meets them at the same duration in "
            f"{len(fine)}: the QP never minimises the moments (it minimises snap), and the "
            "limits it assumes are checked on the flatness map only when the vehicle sets them. "
        )
    parts.append(
        "Visibility is constrained at the nodes of the cone's span [T/(n_p+1), n_p T/(n_p+1)] "
        "only; the shares above are of the whole flight."
    )
    return "".join(parts)


def run(config: RunConfig) -> ExperimentOutput:
    """Every case in one executor task each (:class:`RigidBodySpec`; quick:
    :meth:`RigidBodySpec.quick`)."""
    spec = RigidBodySpec.quick() if config.quick else RigidBodySpec()
    items = [(spec, d, inc) for d, inc in spec.cases]
    cases = config.executor.map(solve_case, items, desc="rigid-body NLP")
    rows = [row for case in cases for row in case.rows]
    return ExperimentOutput(
        name=EXPERIMENT.name,
        title=EXPERIMENT.title,
        paper_ref=EXPERIMENT.paper_ref,
        rows=rows,
        comparisons=_comparisons(rows),
        summary=_summary(rows),
        figure=_figure(cases),
        settings={
            "cases": ", ".join(f"{d:g} m at {i:g} deg" for d, i in spec.cases),
            "nodes": spec.nodes,
            "NLP vehicles": ", ".join("flight limits" if x else "paper" for x in spec.limited),
            "solver": f"ipopt from the QP plan, max_iter {spec.max_iter}",
            "executor": config.executor.name,
        },
    )


EXPERIMENT = Experiment(
    name="rigid-body",
    title="The rigid-body NLP beside the flatness QP: cost, visibility and real inputs",
    paper_ref="none (ours): issue 20, point 4",
    run=run,
)

_COLUMNS = (
    ("case", "case", "{}"), ("formulation", "formulation", "{}"), ("status", "status", "{}"),
    ("iterations", "iter", "{}"), ("time_s", "time s", "{:.2f}"), ("effort", "effort", "{:.3g}"),
    ("visibility_time", "in view", "{:.3f}"), ("thrust_max", "tau max N", "{:.3g}"),
    ("moment_max", "|M| max", "{:.3g}"), ("yaw_moment_max", "|M3| max", "{:.3g}"),
    ("body_rate_max", "|W| max", "{:.3g}"), ("stationarity", "stat", "{:.1e}"),
    ("primal", "primal", "{:.1e}"), ("complementarity", "compl", "{:.1e}"),
    ("within_flight_limits", "within flight limits", "{}"),
)  # fmt: skip


def format_table(rows: list[dict[str, Any]]) -> str:
    """The rows as a plain-text table."""
    cells = [[h for _, h, _ in _COLUMNS]]
    cells += [[f.format(r[k]) for k, _, f in _COLUMNS] for r in rows]
    widths = [max(len(c[i]) for c in cells) for i in range(len(_COLUMNS))]
    return "\n".join(
        "  ".join(c.ljust(w) for c, w in zip(line, widths, strict=True)) for line in cells
    )


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m avp_opt.experiments.rigid_body [--quick]``: print the table."""
    ap = argparse.ArgumentParser(prog="python -m avp_opt.experiments.rigid_body",
                                 description=EXPERIMENT.title)  # fmt: skip
    ap.add_argument("--quick", action="store_true", help="the 3.5 m wall only, 31 nodes")
    args = ap.parse_args(argv)
    out = run(RunConfig(quick=args.quick))
    print(format_table(out.rows))
    print()
    print(out.summary)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
