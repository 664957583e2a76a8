"""The fast QP assembly, the equality cache and the packed CasADi evaluation give what the plain
computations give."""

from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest
from numpy.polynomial import polynomial as npoly

from avp_opt.codegen.binding import replan_request
from avp_opt.formulations.fov import fov_times, linearize_fov, trust_half_widths
from avp_opt.formulations.program import START_ORDERS
from avp_opt.formulations.qp import attitude_window, build_perching_qp, window_times
from avp_opt.formulations.reduce import EqualityCache, eliminate_equalities
from avp_opt.models import evaluate_many, fov_linearization_function, rotation_function
from avp_opt.planner import plan
from avp_opt.scenario import Scenario, scenario_from_flags
from avp_opt.spline import cost_matrix, derivative_row
from avp_opt.spline_layout import CoefficientLayout


def _reference_qp(sc: Scenario, d: np.ndarray, fov) -> tuple:  # noqa: ANN001
    """The perching QP assembled row by row from :func:`derivative_row`, as its docstring
    states it (an independent, slow assembly)."""
    pl = sc.planner
    N, S = pl.degree, pl.segments
    n = S * 4 * (N + 1)
    rows, lo, hi, labels = [], [], [], []

    def row(seg: int, axis: int, order: int, tau: float) -> np.ndarray:
        r = np.zeros(n)
        r[CoefficientLayout(S, N).block(seg, axis)] = derivative_row(N, order, tau, d[seg])
        return r

    def add(r: np.ndarray, low: float, high: float, label: str) -> None:
        rows.append(r), lo.append(low), hi.append(high), labels.append(label)

    names = ("x", "y", "z", "yaw")
    st = sc.start
    state = np.array([st.position, st.velocity, st.acceleration, st.jerk, st.snap])
    yaw0 = np.radians([st.yaw_deg, st.yaw_rate_deg, st.yaw_accel_deg, 0.0, 0.0])
    for k in range(START_ORDERS):
        for a in range(4):
            v = state[k, a] if a < 3 else yaw0[k]
            add(row(0, a, k, 0.0), v, v, f"start:d{k}.{names[a]}")
    for i in range(S - 1):
        for k in range(START_ORDERS):
            for a in range(4):
                r = row(i, a, k, 1.0) - row(i + 1, a, k, 0.0)
                add(r, 0.0, 0.0, f"continuity:{i + 1}.d{k}.{names[a]}")
    s, acc = sc.touchdown_position, sc.touchdown_acceleration
    for a in range(3):
        add(row(S - 1, a, 0, 1.0), s[a], s[a], f"touchdown:position.{names[a]}")
    for a in range(3):
        add(row(S - 1, a, 2, 1.0), acc[a], acc[a], f"touchdown:acceleration.{names[a]}")
    add(row(S - 1, 3, 0, 1.0), sc.touchdown_yaw, sc.touchdown_yaw, "touchdown:yaw")
    vel = [row(S - 1, a, 1, 1.0) for a in range(3)]
    if sc.perch.v_in is not None:
        r = -sum(sc.pad.normal[a] * vel[a] for a in range(3))
        add(r, sc.perch.v_in, sc.perch.v_in, "impact_velocity:v_in")
    if sc.perch.v_slope is not None:
        r = sum(sc.pad.upslope[a] * vel[a] for a in range(3))
        add(r, sc.perch.v_slope, sc.perch.v_slope, "impact_velocity:v_slope")
    breaks = np.concatenate(([0.0], np.cumsum(d)))

    def locate(t: float) -> tuple[int, float]:
        seg = int(np.clip(np.searchsorted(breaks, t, side="right") - 1, 0, S - 1))
        return seg, float(np.clip((t - breaks[seg]) / d[seg], 0.0, 1.0))

    wlo, whi = attitude_window(sc)
    for j, t in enumerate(window_times(sc, float(d.sum()))):
        seg, tau = locate(float(t))
        for a in range(3):
            add(row(seg, a, 2, tau), wlo[a], whi[a], f"attitude_window:{j}.{names[a]}")
    if fov is not None:
        half = trust_half_widths()
        states = ("x", "y", "z", "yaw", "ax", "ay", "az")
        for k, t in enumerate(fov.times):
            seg, tau = locate(float(t))
            sel = [row(seg, a, 0, tau) for a in range(4)] + [row(seg, a, 2, tau) for a in range(3)]
            g, xi0 = fov.grad[k], fov.xi0[k]
            pid = int(fov.ids[k])
            add(sum(g[i] * sel[i] for i in range(7)), g @ xi0 - fov.h0[k] + fov.targets[k],
                np.inf, f"fov[{pid}]:cone")  # fmt: skip
            for i in range(7):
                add(sel[i], xi0[i] - half[i], xi0[i] + half[i], f"trust_region[{pid}]:{states[i]}")
    blocks = [
        2.0 * cost_matrix(N, pl.cost_derivative, T) * (pl.yaw_weight if a == 3 else 1.0)
        for T in d
        for a in range(4)
    ]
    P = np.zeros((n, n))
    for b, h in enumerate(blocks):
        w = N + 1
        P[b * w : (b + 1) * w, b * w : (b + 1) * w] = h
    return np.vstack(rows), np.array(lo), np.array(hi), tuple(labels), P


def _around(sc: Scenario):  # noqa: ANN202
    return plan(
        sc.replace(planner=dataclasses.replace(sc.planner, degree=9, segments=2))
    ).trajectory


LAYOUTS = [
    dict(),
    dict(degree=11, segments=3, fov_points=4),
    dict(degree=7, segments=1, fov_points=2),
    dict(degree=13, segments=5, fov_points=12),
]


@pytest.mark.parametrize("layout", LAYOUTS, ids=lambda x: str(x) or "default")
def test_assembly_equals_the_row_by_row_construction(layout: dict) -> None:
    sc = scenario_from_flags(distance=3.5, incline_deg=70, lateral=0.7)
    sc = sc.replace(planner=dataclasses.replace(sc.planner, **layout))
    d = np.array([0.9 + 0.1 * i for i in range(sc.planner.segments)])
    around = _around(sc)  # any trajectory serves as the linearisation point
    times = fov_times(float(d.sum()), sc.planner.fov_points)
    lin = linearize_fov(sc, around, times)
    for fov in (None, lin, lin.subset([0])):
        got = build_perching_qp(sc, d, fov).data
        A, lo, hi, labels, P = _reference_qp(sc, d, fov)
        assert got.labels == labels
        # round-off only: the Bernstein rows sum signed terms in another order
        np.testing.assert_allclose(got.A.toarray(), A, rtol=1e-12, atol=1e-13 * np.abs(A).max())
        np.testing.assert_allclose(got.l, lo, rtol=1e-14, atol=1e-300)
        np.testing.assert_allclose(got.u, hi, rtol=1e-14, atol=1e-300)
        np.testing.assert_allclose(got.P.toarray(), P, rtol=1e-14, atol=0.0)


def test_equality_cache_serves_the_qps_of_one_step_and_only_them() -> None:
    sc = scenario_from_flags(distance=3.5, incline_deg=90)
    first = plan(sc)
    d = first.qp.durations
    lin = linearize_fov(sc, first.trajectory, fov_times(float(d.sum()), 8))
    free, fov = build_perching_qp(sc, d).data, build_perching_qp(sc, d, lin).data
    fresh = eliminate_equalities(fov)  # no cache: computed afresh
    cache = EqualityCache()
    eliminate_equalities(free, cache)
    assert len(cache) == 1
    cached = eliminate_equalities(fov, cache)  # same equalities and cost: a hit
    assert len(cache) == 1
    for name in ("z0", "T", "dual_scale", "row_scale"):
        np.testing.assert_array_equal(getattr(cached, name), getattr(fresh, name))
    np.testing.assert_array_equal(cached.reduced.A.toarray(), fresh.reduced.A.toarray())
    # another start state changes the right-hand side: a new entry, the right answer
    moved = replan_request(sc, first.trajectory, 0.3)
    other = build_perching_qp(moved, d, lin).data
    red = eliminate_equalities(other, cache)
    assert len(cache) == 2
    E = other.A.toarray()[other.equality_mask]
    np.testing.assert_allclose(E @ red.z0, other.l[other.equality_mask], atol=1e-9)
    # relative to the sizes multiplied: T carries the whitening and sigma
    scale = float(np.abs(E).sum(axis=1).max() * np.abs(red.T).max())
    np.testing.assert_allclose(E @ red.T, 0.0, atol=1e-12 * scale)
    # and the cached arrays cannot be modified by a caller
    with pytest.raises(ValueError):
        red.T[0, 0] = 1.0


def test_recovered_equality_multipliers_satisfy_stationarity() -> None:
    sc = scenario_from_flags(distance=3.5, incline_deg=90)
    res = plan(sc, "proxsuite")
    qp, sol = res.qp.data, res.solution
    grad = qp.P @ sol.x + qp.q + qp.A.T @ sol.y
    assert np.max(np.abs(grad)) < 1e-6 * (1.0 + np.max(np.abs(qp.P @ sol.x)))
    red = eliminate_equalities(qp)  # no cache: computed afresh
    E = qp.A.toarray()[qp.equality_mask]
    want = np.linalg.pinv(E.T)
    np.testing.assert_allclose(red.eq_pinv_t, want, rtol=1e-9, atol=1e-10 * np.abs(want).max())


@pytest.mark.parametrize("k", [1, 3, 8, 57])
def test_packed_evaluation_equals_one_call_per_sample(k: int) -> None:
    rng = np.random.default_rng(k)
    fn = fov_linearization_function()
    x, psi, a = rng.normal(size=(k, 3)), rng.normal(size=k), rng.normal(size=(k, 3)) + [0, 0, 9.8]
    s, off = np.array([3.5, 0.2, 1.0]), np.array([0.05, 0.0, -0.02])
    h, grad = evaluate_many(fn, x, psi, a, s, off, 0.3, 0.8)
    for i in range(k):
        hi, gi = fn(x[i], psi[i], a[i], s, off, 0.3, 0.8)
        assert h[i] == pytest.approx(float(hi), rel=1e-13, abs=1e-14)
        np.testing.assert_allclose(grad[i], np.asarray(gi).ravel(), rtol=1e-13, atol=1e-14)
    # a matrix output keeps its (k, r, c) layout
    (R,) = evaluate_many(rotation_function(), a, psi)
    for i in range(k):
        np.testing.assert_allclose(R[i], np.asarray(rotation_function()(a[i], psi[i])), atol=1e-15)
    assert isinstance(fn, ca.Function)


@pytest.mark.parametrize("degree,segments", [(13, 2), (14, 3), (15, 2), (15, 4)])
def test_high_degrees_plan(degree: int, segments: int) -> None:
    """Degrees up to 15 plan (the monomial basis failed from 13 with 2 segments): the exchange
    trajectory is continuous to snap at every break and meets the touchdown conditions, checked
    on its monomials in seconds with numpy's polynomials."""
    sc = scenario_from_flags(distance=3.5, incline_deg=90)
    sc = sc.replace(planner=dataclasses.replace(sc.planner, degree=degree, segments=segments))
    res = plan(sc)
    traj = res.trajectory
    assert traj.coeffs.shape == (segments, 4, degree + 1)
    for i in range(segments - 1):
        T = traj.durations[i]
        for order in range(5):
            left = [npoly.polyval(T, npoly.polyder(traj.coeffs[i, a], order)) for a in range(4)]
            right = [npoly.polyder(traj.coeffs[i + 1, a], order)[0] for a in range(4)]
            scale = 1.0 + max(abs(v) for v in left)
            assert np.allclose(left, right, rtol=0.0, atol=1e-6 * scale), (i, order)
    T = traj.durations[-1]
    end = [npoly.polyval(T, traj.coeffs[-1, a]) for a in range(3)]
    np.testing.assert_allclose(end, sc.touchdown_position, atol=1e-6)
    acc = [npoly.polyval(T, npoly.polyder(traj.coeffs[-1, a], 2)) for a in range(3)]
    np.testing.assert_allclose(acc, sc.touchdown_acceleration, atol=1e-5)
