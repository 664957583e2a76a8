"""The planning call's explicit context: its program functions (virtual machine or compiled) and
its caches, and plans from several threads at once."""

from __future__ import annotations

import shutil
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

from avp_opt.formulations.fov import fov_times, linearize_fov
from avp_opt.formulations.qp import FUNCTIONS, ProgramFunctions, build_perching_qp
from avp_opt.planner import PlanContext, plan
from avp_opt.scenario import scenario_from_flags

FLAGS = [
    dict(distance=3.5, incline_deg=90),
    dict(distance=1.5, incline_deg=45),
    dict(distance=7.5, incline_deg=60),
    dict(distance=2.5, incline_deg=30, lateral=0.4, azimuth_deg=20),
]


def test_a_plan_uses_the_context_it_is_given():
    ctx = PlanContext(functions=ProgramFunctions())
    sc = scenario_from_flags(**FLAGS[0])
    res = plan(sc, context=ctx, diagnostics=False)
    assert len(ctx.equalities) >= 1  # the call's QPs went through its equality cache
    assert len(ctx.functions._functions) >= 1  # its QPs came from its functions
    assert FUNCTIONS.get() is not ctx.functions  # restored after the call
    again = plan(sc, diagnostics=False)
    assert np.allclose(res.trajectory.coeffs, again.trajectory.coeffs, rtol=1e-12, atol=1e-12)


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_compiled_functions_give_the_virtual_machines_rows():
    sc = scenario_from_flags(**FLAGS[1])
    first = plan(sc, diagnostics=False)
    d = first.qp.durations
    lin = linearize_fov(sc, first.trajectory, fov_times(float(d.sum()), sc.planner.fov_points))
    vm = build_perching_qp(sc, d, lin, ProgramFunctions()).data
    compiled = ProgramFunctions(compiled=True)
    assert compiled.compiled
    cc = build_perching_qp(sc, d, lin, compiled).data
    assert vm.rows == cc.rows
    for a, b in ((vm.A.toarray(), cc.A.toarray()), (vm.P.toarray(), cc.P.toarray())):
        assert np.allclose(a, b, rtol=1e-13, atol=1e-13 * np.abs(a).max())
    for a, b in ((vm.l, cc.l), (vm.u, cc.u)):
        fin = np.isfinite(a)
        assert np.array_equal(fin, np.isfinite(b))
        assert np.allclose(a[fin], b[fin], rtol=1e-13, atol=1e-13)


def test_plans_from_four_threads_are_the_sequential_plans():
    """Each thread plans with its own context; the shared program functions serve them all."""
    scenarios = [scenario_from_flags(**f) for f in FLAGS]
    alone = [plan(s, diagnostics=False).trajectory.coeffs for s in scenarios]
    with ThreadPoolExecutor(max_workers=4) as pool:
        together = list(
            pool.map(lambda s: plan(s, diagnostics=False).trajectory.coeffs, scenarios * 2)
        )
    for got, want in zip(together, alone * 2, strict=True):
        # (the same plan up to round-off: BLAS may run other kernels under another thread)
        err = float(np.abs(got - want).max()) / max(1.0, float(np.abs(want).max()))
        assert err <= 1e-9
