"""The closed-loop experiments: anticipation (table "anti error"), oneshot-vs-avp (table "sim
center error") and noise (figure "Sensor noise"), in their quick settings."""

from __future__ import annotations

import csv
import dataclasses
import math

import matplotlib
import numpy as np
import pytest
from scipy import stats

from avp_opt.avp import run_episode
from avp_opt.cli import main
from avp_opt.experiments import LocalExecutor, RunConfig, get_experiment, write_outputs
from avp_opt.experiments.closed_loop import (
    EpisodeTask,
    episode_row,
    episode_settings,
    rms_ci,
    run_task,
    scenario_for,
)
from avp_opt.experiments.executor import task_seeds
from avp_opt.sim.estimator import EstimatorNoise

matplotlib.use("Agg")


@pytest.fixture(scope="module")
def anticipation_quick():
    return get_experiment("anticipation").run(RunConfig(quick=True, seed=3))


@pytest.fixture(scope="module")
def oneshot_vs_avp_quick():
    return get_experiment("oneshot-vs-avp").run(RunConfig(quick=True, seed=4))


def test_rms_ci_is_the_root_of_the_mean_square_interval_and_shrinks():
    rng = np.random.default_rng(0)
    x = rng.normal(0.0, 0.05, size=10)
    rms, lo, hi = rms_ci(x)
    ref = stats.t.interval(0.95, x.size - 1, loc=np.mean(x**2), scale=stats.sem(x**2))
    assert rms == pytest.approx(np.sqrt(np.mean(x**2)))
    assert (lo, hi) == pytest.approx(np.sqrt(np.clip(ref, 0.0, None)))
    assert lo < rms < hi
    many = np.concatenate([x, rng.normal(0.0, 0.05, size=150)])
    rms2, lo2, hi2 = rms_ci(many)
    assert lo2 < rms2 < hi2 and hi2 - lo2 < 0.5 * (hi - lo)
    assert math.isnan(rms_ci([0.1])[1]) and math.isnan(rms_ci([float("nan")])[0])


def test_anticipation_rmse_recomputed_from_the_episode_log(anticipation_quick):
    (row,) = anticipation_quick.rows
    task = EpisodeTask(row["distance_m"], "avp", row["detection"], row["seed"])
    assert row["seed"] == task_seeds(3, 1)[0] and row["switches"] > 10
    scenario = scenario_for(task)
    res = run_episode(scenario, episode_settings(task), seed=task.seed)
    mine = episode_row(task, scenario, res)
    # the experiment flew this episode: equal up to the solvers' round-off, which depends on
    # memory alignment and BLAS kernels (ProxSuite and BLAS sums), so a rerun may differ in the
    # 9th digit; a closed loop can turn such a difference into one more or one fewer switch (a
    # replan decided at a feasibility or visibility boundary), so the switch count and the
    # RMSEs of the two runs are compared only as far as every correct rerun must agree
    assert mine["exit_status"] == row["exit_status"]
    assert abs(mine["switches"] - row["switches"]) <= 1
    if mine["switches"] == row["switches"]:
        for key in [f"{p}_{a}_m" for p in ("anti", "noanti") for a in "xyz"]:
            assert mine[key] == pytest.approx(row[key], rel=1e-6), key
    lg = res.log
    t, x, x_est = np.asarray(lg.t), np.asarray(lg.x), np.asarray(lg.x_est)
    lat = episode_settings(task).latency_floor_s
    anti, noanti = [], []
    # eq. "anti" from the log: x_0 = x_n(t_rp) + P(t_ex) - P(t_rp), P the plan flown at t_rp
    for j, t_ex in enumerate(lg.switch_times):
        plan = lg.trajectories[j]
        k_ex = int(np.argmin(np.abs(t - t_ex)))
        k_rp = int(np.argmin(np.abs(t - (t_ex - lat))))
        t_rp = t[k_rp]
        x0 = x_est[k_rp] + plan.evaluate(t_ex)[:3] - plan.evaluate(t_rp)[:3]
        anti.append(x0 - x[k_ex])
        noanti.append(x_est[k_rp] - x[k_ex])
    assert len(anti) == mine["switches"]
    want = np.sqrt(np.mean(np.square(anti), axis=0))
    want_no = np.sqrt(np.mean(np.square(noanti), axis=0))
    for i, a in enumerate("xyz"):
        assert mine[f"anti_{a}_m"] == pytest.approx(want[i], rel=1e-9)
        assert mine[f"noanti_{a}_m"] == pytest.approx(want_no[i], rel=1e-9)
    # anticipating beats planning from the 33-ms-old estimate along the flight direction
    assert row["anti_x_m"] < row["noanti_x_m"]


def test_anticipation_comparison_holds_the_trial_and_the_paper(anticipation_quick, tmp_path):
    out = anticipation_quick
    (row,) = out.rows
    c = {x.quantity: x for x in out.comparisons}["anticipation RMSE x, 1.5 m"]
    assert c.ours == row["anti_x_m"] and c.paper == 0.014 and c.trials == 1 and c.ci is None
    paths = write_outputs(out, tmp_path)
    assert sorted(paths) == ["csv", "md", "png"]
    assert "0.014 m" in paths["md"].read_text() and paths["png"].stat().st_size > 1000


def test_oneshot_vs_avp_quick_aggregates_its_rows(oneshot_vs_avp_quick, tmp_path):
    out = oneshot_vs_avp_quick
    assert [r["mode"] for r in out.rows] == ["oneshot", "avp"]
    assert len({r["seed"] for r in out.rows}) == 1  # paired: same seed for both modes
    # ... so both plan first towards the same detection
    first = [(r["first_det_normal_m"], r["first_det_upslope_m"]) for r in out.rows]
    assert first[0] == first[1] and 0.0 < abs(first[0][0]) < 0.05
    comps = {c.quantity: c for c in out.comparisons}
    for r in out.rows:
        who = {"oneshot": "one-shot", "avp": "AVP"}[r["mode"]]
        assert r["exit_status"] == "contact"
        s2 = comps[f"s2 error, {who}, 1.5 m"]
        assert s2.ours == pytest.approx(abs(r["err_lateral_m"])) and s2.trials == 1
        rate = comps[f"success rate, {who}, 1.5 m"]
        assert rate.ours == (100.0 if r["success"] else 0.0) and rate.ci[0] < rate.ci[1]
    assert comps["s3 error, AVP, 1.5 m"].paper == 0.05
    assert comps["tracking RMSE z, one-shot, 1.5 m"].paper == 0.04
    paths = write_outputs(out, tmp_path)
    with paths["csv"].open() as fh:
        assert len(list(csv.DictReader(fh))) == 2
    assert "one-shot" in paths["md"].read_text()


def test_rows_are_identical_whatever_the_executor():
    # the paper's FoV passes: a convex planner, whose answers agree to round-off in any process
    # (the default SCP is non-convex: a spawned worker's round-off can take another path to
    # another local minimum, which says nothing about the executor under test)
    tasks = [EpisodeTask(1.5, "oneshot", "analytic", s, fov="passes") for s in task_seeds(11, 2)]
    one = LocalExecutor(1).map(run_task, tasks)
    two = LocalExecutor(2).map(run_task, tasks)
    # The executor's part is exact: every row is its own task's (fields, seed, input order) and
    # the episode's discrete outcome. The measured floats are compared to 1e-6, not bitwise: a
    # spawned worker is a fresh process whose solvers' round-off (ProxSuite and BLAS sums, which
    # depend on memory alignment and on the BLAS kernels) is not the calling process's.
    exact = ("distance_m", "mode", "detection", "noise_std", "seed", "exit_status", "success")
    for a, b in zip(one, two, strict=True):
        assert list(a) == list(b)
        assert [a[k] for k in exact] == [b[k] for k in exact], (a, b)
        for k, v in a.items():
            if isinstance(v, float):
                assert b[k] == pytest.approx(v, rel=1e-6, abs=1e-9, nan_ok=True), (k, v, b[k])
            else:
                assert b[k] == v, (k, v, b[k])
    assert one[0]["seed"] != one[1]["seed"] and one[0] != one[1]


def test_a_loop_error_becomes_a_counted_failure_row():
    row = run_task(EpisodeTask(1.5, "hover", "analytic", 0))
    assert row["exit_status"] == "error" and row["success"] is False
    assert "ScenarioError" in row["failed"] and math.isnan(row["tracking_rmse_m"])


def test_noise_cli_quick_writes_its_files_and_noise_zero_is_noise_free(tmp_path):
    argv = ["experiment", "noise", "--quick", "--seed", "5", "--workers", "1"]
    assert main([*argv, "--out", str(tmp_path)]) == 0
    assert all((tmp_path / f"noise.{ext}").stat().st_size > 0 for ext in ("csv", "md", "png"))
    with (tmp_path / "noise.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    cells = {(r["noise_in"], r["noise_std"], r["noise_scale"], r["mode"]) for r in rows}
    assert cells == {
        (p, std, scale, m)
        for p, std, scale in (("control", "0.05", ""), ("estimate", "vio", "0.0"))
        + (("estimate", "vio", "1.0"),)
        for m in ("oneshot", "avp")
    }
    zero = next(r for r in rows if r["noise_scale"] == "0.0" and r["mode"] == "oneshot")
    task = EpisodeTask(1.7, "oneshot", "analytic", int(zero["seed"]), noise_scale=0.0)
    settings = dataclasses.replace(episode_settings(task), noise=EstimatorNoise())
    res = run_episode(scenario_for(task), settings, seed=task.seed)
    # the noise-free estimate is the truth, sampled at 300 Hz and held for up to 3 steps
    x, x_est = np.asarray(res.log.x), np.asarray(res.log.x_est)
    held = [np.all(x_est[lag:] == x[: len(x) - lag], axis=1) for lag in range(4)]
    assert np.all(np.any([np.r_[np.zeros(lag, bool), h] for lag, h in enumerate(held)], axis=0))
    tr = math.sqrt(sum(res.tracking_rmse[a] ** 2 for a in "xyz"))
    # a rerun of the episode: equal up to the solvers' alignment- and BLAS-dependent round-off
    assert float(zero["tracking_rmse_m"]) == pytest.approx(tr, rel=1e-6)
    # the VIO-like error drifts the estimate: the true path leaves the reference
    noisy = next(r for r in rows if r["noise_scale"] == "1.0" and r["mode"] == "oneshot")
    assert float(noisy["tracking_rmse_m"]) > 3 * tr


def test_interception_counts_a_miss_as_infinite_in_the_median():
    from avp_opt.experiments.closed_loop import interception

    def row(lat, up, ok, status="contact"):
        return {"err_lateral_m": lat, "err_upslope_m": up, "success": ok, "exit_status": status}

    rows = [row(0.03, 0.04, True), row(0.06, 0.08, True), row(0.3, 0.0, False)]
    med, rms = interception(rows)
    assert med == pytest.approx(0.1)  # the middle of 0.05, 0.1 and inf (off the pad: a miss)
    # RMS over the contacts, the off-pad one included
    assert rms == pytest.approx(math.sqrt((0.05**2 + 0.1**2 + 0.3**2) / 3))
    more = [*rows, row(0.0, 0.0, False, "timeout"), row(0.0, 0.0, False, "timeout")]
    assert math.isinf(interception(more)[0])  # 3 of 5 missed
    assert interception(more)[1] == pytest.approx(rms)  # time-outs are no contacts
