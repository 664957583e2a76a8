"""Experiment ``lateral-error`` (table "lateral error"): the starts in the pad's axes, and the
quick run."""

from __future__ import annotations

import numpy as np
import pytest

from avp_opt.experiments import RunConfig, get_experiment
from avp_opt.experiments.closed_loop import scenario_for
from avp_opt.experiments.lateral_error import PAPER, STARTS, task_for


@pytest.mark.parametrize("start", STARTS)
def test_the_start_sits_at_the_tables_pad_coordinates(start) -> None:
    sc = scenario_for(task_for(start, 0, "analytic"))
    rel = np.asarray(sc.start.position) - np.asarray(sc.target.position)
    pad = sc.pad
    got = (rel @ pad.normal, rel @ pad.lateral, rel @ pad.upslope)
    np.testing.assert_allclose(got, start, atol=1e-12)


def test_quick_run_reports_the_errors_beside_the_paper() -> None:
    out = get_experiment("lateral-error").run(RunConfig(quick=True))
    (row,) = out.rows
    assert row["exit_status"] != "error", row["failed"]
    assert row["path_length_m"] > np.linalg.norm(STARTS[0]) - 0.05  # at least the straight line
    by = {c.quantity: c for c in out.comparisons}
    s2 = by["start (+2.5, +1, -0.1) m: s2 error"]
    assert s2.paper == PAPER[STARTS[0]][0]
    if row["exit_status"] == "contact":
        assert s2.ours == pytest.approx(abs(row["err_lateral_m"]))
