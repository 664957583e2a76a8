"""The randomised robustness campaign (experiment ``robustness``): its quick draw, its
independent dense checker (which must be able to fail), executor independence and the CLI."""

from __future__ import annotations

import csv
import dataclasses

import matplotlib
import numpy as np
import pytest

from avp_opt.cli import main
from avp_opt.dynamic_bounds.quantities import dynamic_quantities
from avp_opt.errors import ScenarioError
from avp_opt.experiments import LocalExecutor, RunConfig, get_experiment
from avp_opt.experiments import robustness as rb
from avp_opt.experiments.executor import task_seeds
from avp_opt.planner import plan
from avp_opt.scenario import LIMITS, Perch, PlannerSettings, Start, Vehicle, scenario_from_flags
from avp_opt.trajectory import Trajectory

matplotlib.use("Agg")

TYPED = {"ok", "InfeasibleError", "SolverError", "SolverNotFound", "ScenarioError"}


@pytest.fixture(scope="module")
def quick_csv(tmp_path_factory):
    """The quick campaign through the CLI, in-process (one worker): its rows and file paths."""
    out = tmp_path_factory.mktemp("robustness")
    assert main(["experiment", "robustness", "--quick", "--out", str(out), "--workers", "1"]) == 0
    with (out / "robustness.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    return rows, out


def test_cli_quick_writes_the_table_the_comparison_and_the_figure(quick_csv):
    rows, out = quick_csv
    assert len(rows) == rb.QUICK
    md = (out / "robustness.md").read_text()
    assert "| outcome: ok |" in md and "| outcome: BUG | 0 |" in md
    assert "worst relative residual: thrust" in md and "time per plan (mean)" in md
    assert (out / "robustness.png").stat().st_size > 1000


def test_quick_draw_has_no_bug_and_ok_and_typed_infeasible_rows(quick_csv):
    rows, _ = quick_csv
    outcomes = [r["outcome"] for r in rows]
    bugs = [(r["index"], r["reason"], r["reproducer"]) for r in rows if r["outcome"] == "BUG"]
    assert bugs == []
    assert set(outcomes) <= TYPED
    assert outcomes.count("ok") >= 10 and outcomes.count("InfeasibleError") >= 1
    reasons = {r["reason"] for r in rows if r["outcome"] == "InfeasibleError"}
    assert "motors too weak" in reasons  # the forced weak-motor task (index 7)
    for r in rows:
        if r["outcome"] == "ok":
            res = [float(r[f"res_{k}"]) for k in rb.CHECKS]
            assert all(0.0 <= x <= rb.TOL for x in res), r["index"]
        else:
            assert r["message"].strip() and r["reason"].strip()
        if r["index"] in ("7", "27", "47"):
            assert (r["outcome"], r["reason"]) == ("InfeasibleError", "motors too weak")


def test_rows_do_not_depend_on_the_executor(quick_csv):
    rows, _ = quick_csv
    one = get_experiment("robustness").run(RunConfig(quick=True, trials=8))
    two = get_experiment("robustness").run(
        RunConfig(quick=True, trials=8, executor=LocalExecutor(2))
    )

    # the executor's part is exact: each row is its own task's (the drawn request, the outcome
    # and its reason); the residuals of an SCP plan are only compared against the tolerance,
    # since a spawned worker's round-off may take the non-convex SCP to another local minimum
    def strip(rs):
        return [
            {k: v for k, v in r.items() if k != "time_s" and not k.startswith("res_")} for r in rs
        ]

    exact = ("index", "seed", "outcome", "reason")
    assert [[r[k] for k in exact] for r in one.rows] == [[r[k] for k in exact] for r in two.rows]
    keys = list(one.rows[0])
    draws = keys[: keys.index("outcome")]  # the drawn request, in the table's column order
    assert [[r[k] for k in draws] for r in one.rows] == [[r[k] for k in draws] for r in two.rows]
    for r in (*one.rows, *two.rows):
        if r["outcome"] == "ok":
            assert all(0.0 <= float(r[f"res_{k}"]) <= rb.TOL for k in rb.CHECKS), r["index"]
    assert len(strip(one.rows)) == len(strip(two.rows))
    # a task's row depends on its seed only: the 8-task run is the prefix of the quick run
    assert [str(r["seed"]) for r in one.rows] == [r["seed"] for r in rows[:8]]
    assert [r["outcome"] for r in one.rows] == [r["outcome"] for r in rows[:8]]


@pytest.fixture(scope="module")
def planned():
    """A plan with the paper's FoV passes: its cone and trust rows are the claims the checker
    must be able to refute (an elastic SCP plan claims none; the campaign checks its report)."""
    sc = scenario_from_flags(
        distance=3.5,
        incline_deg=60.0,
        lateral=0.5,
        perch=Perch(v_in=0.5),
        planner=PlannerSettings(fov_method="passes"),
    )
    return sc, plan(sc)


def _with(result, coeffs):
    traj = result.trajectory
    return dataclasses.replace(
        result, trajectory=Trajectory(durations=traj.durations, coeffs=coeffs, t0=traj.t0)
    )


def test_dense_check_passes_a_plan_and_flags_corrupted_coefficients(planned):
    sc, result = planned
    assert rb.failed_checks(rb.dense_check(result, sc)) == []
    assert result.fov.kept  # the FoV rows are part of what is checked
    c = result.trajectory.coeffs
    # the constant term of x on the first segment: the start position (and continuity) break
    bad = c.copy()
    bad[0, 0, 0] += 1e-4
    failed = rb.failed_checks(rb.dense_check(_with(result, bad), sc))
    assert "start" in failed and "continuity" in failed and "touchdown_position" not in failed
    # the t^5 term of the yaw on the first segment: the start state (to snap) is untouched, the
    # yaw at the FoV points leaves the trust region, the break no longer joins
    bad = c.copy()
    bad[0, 3, 5] += 1.0
    failed = rb.failed_checks(rb.dense_check(_with(result, bad), sc))
    assert "fov_rows" in failed and "continuity" in failed and "start" not in failed
    # a small change of the last segment's z: touchdown position, acceleration, window
    bad = c.copy()
    bad[-1, 2, 7] += 1e-3
    failed = rb.failed_checks(rb.dense_check(_with(result, bad), sc))
    assert {"touchdown_position", "touchdown_acceleration", "attitude_window"} <= set(failed)
    assert "continuity" not in failed  # the t^7 term vanishes to snap at the segment's start


def test_dense_check_flags_thrust_and_dynamic_limits_the_plan_does_not_meet(planned):
    sc, result = planned
    traj = result.trajectory
    t = np.linspace(traj.t0, traj.t_final, 4001)
    tau = sc.vehicle.mass * np.linalg.norm(traj.evaluate(t, 2)[:, :3] + [0, 0, 9.81], axis=1)
    low = sc.replace(vehicle=dataclasses.replace(sc.vehicle, thrust_max=0.99 * tau.max()))
    assert rb.dense_check(result, sc)["thrust_margin_rel"] > 0.0
    assert "thrust" in rb.failed_checks(rb.dense_check(result, low))
    assert rb.dense_check(result, low)["thrust_margin_rel"] < 0.0
    high = sc.replace(vehicle=dataclasses.replace(sc.vehicle, thrust_min=1.01 * tau.min()))
    assert rb.failed_checks(rb.dense_check(result, high)) == ["thrust"]
    # our finite-difference body rates against the planner's closed form, then limits around
    # the true maxima: 1 % below is flagged, 1 % above passes
    inner = t[np.min(np.abs(t[:, None] - traj.breaks[None, :]), axis=1) > 5 * rb.FD_STEP]
    q = dynamic_quantities(traj, sc.vehicle, inner)
    assert rb._omega(traj, inner) == pytest.approx(q["omega"], rel=1e-6, abs=1e-6)
    for name, key in (
        ("thrust_rate_max", "thrust_rate"),
        ("body_rate_max", "body_rate"),
        ("angular_accel_max", "angular_accel"),
        ("moment_max", "moment"),
    ):
        peak = float(np.max(np.abs(q[key])))
        for factor, flagged in ((0.99, True), (1.01, False)):
            v = dataclasses.replace(sc.vehicle, **{name: factor * peak})
            failed = rb.failed_checks(rb.dense_check(result, sc.replace(vehicle=v)))
            assert ("dynamics" in failed) is flagged, (name, factor)


def test_untyped_errors_and_weak_motors_become_typed_or_bug_rows(monkeypatch):
    seed = 12345  # a drawn geometry in front of the pad: planning is reached
    weak = rb.run_case(rb.Case(0, seed, weak=True))
    assert (weak["outcome"], weak["reason"]) == ("InfeasibleError", "motors too weak")
    assert "too weak" in weak["message"] and "scenario_from_flags(" in weak["reproducer"]
    names = {
        "scenario_from_flags": scenario_from_flags,
        "Perch": Perch,
        "Vehicle": Vehicle,
        "PlannerSettings": PlannerSettings,
        "Start": Start,
    }
    rebuilt = eval(weak["reproducer"], names)
    assert rebuilt == rb.scenario_of(rb.draw(rb.Case(0, seed, weak=True)))

    def broken(scenario):
        raise ZeroDivisionError("boom")

    monkeypatch.setattr(rb, "plan", broken)
    row = rb.run_case(rb.Case(1, seed))
    assert (row["outcome"], row["reason"], row["message"]) == (
        "BUG",
        "untyped ZeroDivisionError",
        "boom",
    )


def test_start_yaw_velocity_and_azimuth_are_drawn_varied_in_range_and_from_the_seed():
    seeds = [int(s) for s in task_seeds(0, 40)]
    draws = [rb.draw(rb.Case(i, s)) for i, s in enumerate(seeds)]
    assert draws == [rb.draw(rb.Case(i, s)) for i, s in enumerate(seeds)]  # the seed alone
    new = ("azimuth_deg", "start_yaw_deg", "start_vx_mps", "start_vy_mps", "start_vz_mps")
    for key, limit in zip(
        new,
        ("target.azimuth_deg", "start.yaw_deg", *["start.velocity"] * 3),
        strict=True,
    ):
        values = np.array([p[key] for p in draws])
        assert np.unique(values).size == values.size and np.ptp(values) > 0.0, key
        assert np.all(np.abs(values) <= LIMITS[limit][0]), key
    assert np.ptp([p["azimuth_deg"] for p in draws]) > 180.0
    assert np.ptp([p["start_yaw_deg"] for p in draws]) > 180.0
    # the scenario carries them, and the reproducer rebuilds it
    p = next(q for q in draws if _valid(q))
    sc = rb.scenario_of(p)
    assert sc.target.azimuth_deg == p["azimuth_deg"] and sc.start.yaw_deg == p["start_yaw_deg"]
    assert sc.start.velocity == (p["start_vx_mps"], p["start_vy_mps"], p["start_vz_mps"])
    names = {"scenario_from_flags": scenario_from_flags, "Perch": Perch, "Vehicle": Vehicle}
    names |= {"PlannerSettings": PlannerSettings, "Start": Start}
    assert eval(rb.reproducer(p), names) == sc
    # another seed, other values
    other = rb.draw(rb.Case(0, seeds[0] + 1))
    assert all(other[k] != draws[0][k] for k in new)


def _valid(p):
    try:
        rb.scenario_of(p)
    except ScenarioError:
        return False
    return True
