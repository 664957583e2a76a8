"""The structured SQP as generated C (issue 20 point 3): the export builds, its answer is a KKT
point of the Python problem, recomputed from the problem alone, and equals the Python solver's
answer; bad requests fail with typed errors."""

from __future__ import annotations

import shutil
import subprocess
import sys

import numpy as np
import pytest

from avp_opt.codegen.ocp_export import (
    OCP_EXPORT_SOLVERS,
    bench_ocp,
    build_ocp,
    check_ocp_export,
    export_ocp,
    run_ocp_example,
)
from avp_opt.errors import CodegenError, ScenarioError
from avp_opt.formulations.nlp.solve import FEAS_TOL, STATIONARITY_TOL
from avp_opt.scenario import scenario_from_flags

needs_cc = pytest.mark.skipif(
    shutil.which("cc") is None or shutil.which("make") is None, reason="no C compiler or make"
)


@pytest.fixture(scope="module")
def wall():
    return scenario_from_flags(distance=3.5, incline_deg=90.0)


@needs_cc
@pytest.mark.parametrize("solver", OCP_EXPORT_SOLVERS)
def test_generated_solver_answers_the_python_problem(wall, solver, tmp_path):
    ex = export_ocp(wall, tmp_path / solver, solver=solver, step=0.05)
    assert ex.stages == len(ex.problem.stage_layout.rows) - 1 > 30
    build_ocp(ex.directory, cflags="-O1")
    check = check_ocp_export(ex)
    assert check.answer.status == 0
    # the C answer is a KKT point of the problem, recomputed in Python
    assert check.violation <= FEAS_TOL
    assert check.kkt <= STATIONARITY_TOL
    # and the Python solver's answer from the same start, with the same options
    assert check.python_status == "solved"
    scale = max(1.0, float(np.max(np.abs(check.answer.x))))
    assert check.difference <= 1e-4 * scale
    # the path is the plan's: it ends at the touchdown point
    traj = ex.problem.to_trajectory(check.answer.x)
    end = traj.evaluate(np.array([traj.t0 + traj.duration]), 0)[0, :3]
    assert np.allclose(end, wall.touchdown_position, atol=1e-6)
    bench = bench_ocp(ex.directory, 3)
    assert bench.status == 0 and bench.runs == 3 and 0.0 < bench.median_ms <= bench.p99_ms


def test_unknown_solver_and_bad_step_are_typed(wall, tmp_path):
    with pytest.raises(CodegenError, match="fatrop, sqp-hpipm"):
        export_ocp(wall, tmp_path, solver="ipopt")
    with pytest.raises(ScenarioError, match="positive"):
        export_ocp(wall, tmp_path, step=0.0)
    with pytest.raises(CodegenError, match="ocp_example"):
        run_ocp_example(tmp_path)


def test_cli_refuses_an_unknown_solver_in_one_line(tmp_path):
    proc = subprocess.run(
        [sys.executable, "-m", "avp_opt.cli", "export-ocp", "--out", str(tmp_path), "--solver",
         "qrqp"],
        capture_output=True,
        text=True,
    )  # fmt: skip
    assert proc.returncode != 0
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and "unknown structured solver 'qrqp'" in lines[0]


def test_hpipm_options_start_from_hpipm_defaults(tmp_path):
    """CasADi's generated C sets the HPIPM options it knows one by one on the stack; the export
    starts them from HPIPM's defaults for their mode first (the fields left unset made the
    answer depend on the stack: an infeasible point with status 0 at -O1 on gcc 12)."""
    from avp_opt.codegen.ocp_export import _default_hpipm_options

    src = tmp_path / "avp_ocp.c"
    src.write_text("int f() {\n  p.hpipm_options.mu0 = 100.;\n  p.hpipm_options.mode = 3;\n}\n")
    _default_hpipm_options(src)
    lines = src.read_text().splitlines()
    assert lines[1].startswith("  d_ocp_qp_ipm_arg_set_default((enum hpipm_mode) 3, &p.hpipm")
    assert lines[2] == "  p.hpipm_options.mu0 = 100.;"  # the generated options still win
    src.write_text("int f() { return 0; }\n")
    with pytest.raises(CodegenError, match="no HPIPM options"):
        _default_hpipm_options(src)
