"""The experiments' executors, statistics, output files and CLI."""

from __future__ import annotations

import csv
import math

import matplotlib
import numpy as np
import pytest
from scipy import stats

from avp_opt.experiments import (
    Comparison,
    DaskExecutor,
    ExecutorError,
    ExperimentOutput,
    LocalExecutor,
    make_executor,
    write_outputs,
)
from avp_opt.experiments.executor import task_seeds
from avp_opt.experiments.stats import mean_ci, wilson_ci

matplotlib.use("Agg")


def _draw(seed: int) -> list[float]:
    """A seeded random task (module level, so that other processes can import it)."""
    return np.random.default_rng(seed).normal(size=3).tolist()


def test_task_seeds_are_deterministic_and_distinct():
    a, b = task_seeds(7, 50), task_seeds(7, 50)
    assert a == b and len(set(a)) == 50 and task_seeds(8, 50) != a
    assert task_seeds(7, 10) == a[:10]  # a task's seed does not depend on the batch size


def test_every_executor_gives_the_same_results_in_order():
    from dask.distributed import Client, LocalCluster

    seeds = task_seeds(3, 12)
    want = [_draw(s) for s in seeds]
    assert LocalExecutor(1).map(_draw, seeds) == want
    assert LocalExecutor(2).map(_draw, seeds) == want
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        ex = make_executor(client=client)
        assert isinstance(ex, DaskExecutor) and ex.map(_draw, seeds) == want


def test_a_seeded_experiment_gives_the_same_rows_on_a_dask_cluster():
    """The rendered-camera localisation study (random poses and image noise per frame) run on a
    Dask LocalCluster of two processes reproduces the in-process run row for row."""
    from dask.distributed import Client, LocalCluster

    from avp_opt.experiments import RunConfig, run_experiment

    local = run_experiment("localization", RunConfig(quick=True, seed=5))
    with (
        LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None
        ) as cluster,
        Client(cluster) as client,
    ):
        config = RunConfig(quick=True, seed=5, executor=make_executor(client=client))
        remote = run_experiment("localization", config)
    assert len(local.rows) > 3 and remote.rows == local.rows


def test_executor_errors_are_typed():
    with pytest.raises(ExecutorError, match="at least 1"):
        LocalExecutor(0)
    with pytest.raises(ExecutorError, match="cannot reach the Dask scheduler"):
        DaskExecutor(address="tcp://127.0.0.1:9", timeout=1.0)


def test_mean_ci_is_the_student_interval():
    x = [1.0, 2.0, 4.0, 7.0]
    m, lo, hi = mean_ci(x)
    ref = stats.t.interval(0.95, len(x) - 1, loc=np.mean(x), scale=stats.sem(x))
    assert m == pytest.approx(3.5) and (lo, hi) == pytest.approx(ref)
    assert math.isnan(mean_ci([2.0])[1]) and math.isnan(mean_ci([])[0])


def test_wilson_interval_matches_the_closed_form_and_stays_in_0_1():
    # 0 of 10: upper bound z^2 / (n + z^2) (the rule of three's refined cousin)
    z = stats.norm.ppf(0.975)
    p, lo, hi = wilson_ci(0, 10)
    assert p == 0.0 and lo == 0.0 and hi == pytest.approx(z * z / (10 + z * z))
    p, lo, hi = wilson_ci(10, 10)
    assert p == 1.0 and hi == pytest.approx(1.0) and lo == pytest.approx(10 / (10 + z * z))
    p, lo, hi = wilson_ci(7, 20)
    assert lo < p < hi and 0.0 < lo and hi < 1.0
    # the score interval in closed form: centre (p + z^2/2n) / (1 + z^2/n)
    n = 20
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    assert (lo, hi) == pytest.approx((centre - half, centre + half), rel=1e-12)


def test_write_outputs_writes_the_table_the_comparison_and_the_figure(tmp_path):
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    out = ExperimentOutput(
        name="demo",
        title="Demo",
        paper_ref='table "demo"',
        rows=[{"a": 1, "b": 2.5}, {"a": 2, "c": "x"}],
        comparisons=[Comparison("share in view", 61.2, 70.0, "%", (58.0, 64.0), 10, "why")],
        summary="We differ because of the camera model.",
        figure=fig,
        settings={"quick": True, "seed": 0},
    )
    paths = write_outputs(out, tmp_path / "o")
    with paths["csv"].open() as fh:
        rows = list(csv.DictReader(fh))
    assert [list(r) for r in rows] == [["a", "b", "c"]] * 2 and rows[1]["c"] == "x"
    md = paths["md"].read_text()
    assert "| share in view | 61.2 % | 58 .. 64 | 10 | 70 % | why |" in md
    assert "camera model" in md and paths["png"].stat().st_size > 1000
    plt.close(fig)
