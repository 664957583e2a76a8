"""The FoV cone model, its linearisation (eq. "FoV linear") and the QP rows built from it."""

from __future__ import annotations

import math

import numpy as np
import pytest

from avp_opt.formulations.fov import (
    FovLinearization,
    fov_times,
    linearize_fov,
    trust_half_widths,
)
from avp_opt.formulations.qp import build_perching_qp
from avp_opt.models import evaluate_many, fov_function, fov_linearization_function
from avp_opt.models.fov import FOV_EPS
from avp_opt.planner import initial_duration
from avp_opt.scenario import scenario_from_flags
from avp_opt.solvers import solve_qp

S = np.array([3.0, 0.5, 1.2])
OFFSET = np.array([0.05, 0.0, -0.02])
TILT = math.radians(15.0)
RATIO = math.tan(math.radians(35.0))


def _random_states(n: int, seed: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    return (
        rng.uniform(-1.0, 1.0, (n, 3)),
        rng.uniform(-1.0, 1.0, n),
        rng.normal(scale=3.0, size=(n, 3)),
    )


def test_smooth_margin_is_conservative_and_tight() -> None:
    x, psi, a = _random_states(2000, 0)
    h, _ = evaluate_many(fov_linearization_function(), x, psi, a, S, OFFSET, TILT, RATIO)
    front, cone = evaluate_many(fov_function(), x, psi, a, S, OFFSET, TILT, RATIO)
    exact_visible = (front > 0) & (cone >= 0)
    assert np.all(exact_visible[h >= 0])  # h >= 0 implies visible
    # where in front, h differs from the paper's cone margin by at most eps
    infront = front > 0
    assert np.all(cone[infront] - h[infront] <= FOV_EPS + 1e-12)
    assert np.all(cone[infront] - h[infront] >= 0.0)
    assert 0.1 < exact_visible.mean() < 0.9


def test_fov_gradient_matches_finite_differences() -> None:
    x, psi, a = _random_states(20, 1)
    h, grad = evaluate_many(fov_linearization_function(), x, psi, a, S, OFFSET, TILT, RATIO)
    step = 1e-6
    for i in range(7):
        e = np.zeros(7)
        e[i] = step
        xi = np.column_stack([x, psi, a])
        hp, _ = evaluate_many(
            fov_linearization_function(),
            (xi + e)[:, :3],
            (xi + e)[:, 3],
            (xi + e)[:, 4:],
            S,
            OFFSET,
            TILT,
            RATIO,
        )
        hm, _ = evaluate_many(
            fov_linearization_function(),
            (xi - e)[:, :3],
            (xi - e)[:, 3],
            (xi - e)[:, 4:],
            S,
            OFFSET,
            TILT,
            RATIO,
        )
        assert np.allclose(grad[:, i], (hp - hm) / (2 * step), rtol=1e-5, atol=1e-6)


def test_fov_times_exclude_both_ends() -> None:
    t = fov_times(1.8, 8)
    assert t.size == 8 and t[0] > 0 and t[-1] < 1.8
    assert np.allclose(np.diff(t), 0.2)


@pytest.mark.parametrize("backend", ["osqp", "proxsuite", "daqp", "piqp"])
def test_fov_rows_hold_and_linearisation_error_is_small(backend: str) -> None:
    s = scenario_from_flags(distance=3.5, incline_deg=90.0)
    T = initial_duration(s)
    d = np.full(2, T / 2)
    base = build_perching_qp(s, d)
    traj0 = base.trajectory(solve_qp(base.data, backend).x)
    lin = linearize_fov(s, traj0, fov_times(T, 8)[:5], policy="progressive")
    pqp = build_perching_qp(s, d, lin)
    groups = pqp.data.groups()
    assert {f"fov[{k}]" for k in range(5)} <= set(groups)
    assert len(groups["trust_region[0]"]) == 7
    sol = solve_qp(pqp.data, backend)
    assert sol.status.ok
    traj = pqp.trajectory(sol.x)
    pos, acc = traj.evaluate(lin.times, 0), traj.evaluate(lin.times, 2)
    xi = np.column_stack([pos[:, :4], acc[:, :3]])
    # trust region (inscribed boxes of eq. "FoV region"), hence the paper's 2-norm balls
    assert np.all(np.abs(xi - lin.xi0) <= trust_half_widths() + 1e-7)
    assert np.all(np.linalg.norm(xi[:, :3] - lin.xi0[:, :3], axis=1) <= 0.05 + 1e-7)
    assert np.all(np.linalg.norm(xi[:, 4:] - lin.xi0[:, 4:], axis=1) <= 0.2 + 1e-7)
    # linearised margin meets its target, and the exact margin is close to the linear prediction
    h_lin = lin.h0 + np.sum(lin.grad * (xi - lin.xi0), axis=1)
    assert np.all(h_lin >= lin.targets - 1e-6)
    h_exact, _ = evaluate_many(
        fov_linearization_function(),
        xi[:, :3],
        xi[:, 3],
        xi[:, 4:],
        np.asarray(s.target.position),
        np.zeros(3),
        0.0,
        math.tan(math.radians(35.0)),
    )
    assert np.all(np.abs(h_exact - h_lin) < 0.02)


def test_progressive_targets_only_relax_points_out_of_view() -> None:
    s = scenario_from_flags(distance=3.5)
    T = initial_duration(s)
    base = build_perching_qp(s, np.full(2, T / 2))
    traj0 = base.trajectory(solve_qp(base.data, "osqp").x)
    times = fov_times(T, 8)
    prog = linearize_fov(s, traj0, times, policy="progressive")
    strict = linearize_fov(s, traj0, times, policy="strict")
    assert np.all(strict.targets == 0.0)
    assert np.all(prog.targets[prog.h0 >= 0] == 0.0)
    out = prog.h0 < 0
    assert out.any()
    assert np.all(prog.targets[out] > prog.h0[out]) and np.all(prog.targets[out] <= 0.0)
    with pytest.raises(ValueError, match="unknown FoV policy"):
        linearize_fov(s, traj0, times, policy="lenient")


def test_subset_keeps_original_ids() -> None:
    lin = FovLinearization(
        np.arange(4.0), np.zeros((4, 7)), np.zeros(4), np.zeros((4, 7)), np.zeros(4), np.arange(4)
    )
    sub = lin.subset([1, 3])
    assert list(sub.ids) == [1, 3] and list(sub.times) == [1.0, 3.0]
