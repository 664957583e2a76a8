"""Tests of avp_opt.dynamic_bounds: thrust rate, body rate, angular acceleration, moments.

References are independent of the module: the rotation is rebuilt here from a(t), psi(t), its
rates come from central differences, and the paper's printed bounds are written out here.
"""

from __future__ import annotations

import math
from fractions import Fraction

import numpy as np
import pytest

from avp_opt.dynamic_bounds import (
    QUANTITIES,
    DynamicLimits,
    bound_polynomial,
    check_dynamics,
    dynamic_quantities,
)
from avp_opt.scenario import G, Vehicle
from avp_opt.trajectory import Trajectory

VEH = Vehicle()  # 0.25 kg, J = diag(6e-4, 6e-4, 1.1e-3)
ASYM = Vehicle(mass=0.8, inertia=(4e-3, 6e-3, 9e-3), thrust_min=0.5, thrust_max=20.0)
LIMIT_FIELD = {
    "thrust_rate": "thrust_rate_max",
    "body_rate": "body_rate_max",
    "angular_accel": "angular_accel_max",
    "moment": "moment_max",
}

# --------------------------------------------------------------------------------------------
# independent helpers
# --------------------------------------------------------------------------------------------


def random_traj(seed: int, acc: float = 3.0, yaw: float = 1.0, segments: int = 2) -> Trajectory:
    """Hover plus a random acceleration polynomial of size about ``acc`` m/s^2 (degree 7 in
    normalised time, coefficients ``acc N(0,1)/(1+k)``) and a random yaw of size about ``yaw``
    rad; degree 9, segments of 0.5..1.2 s (not continuous at the breaks: each is tested
    alone)."""
    rng = np.random.default_rng(seed)
    n = 10
    durations = rng.uniform(0.5, 1.2, segments)
    coeffs = np.zeros((segments, 4, n))
    k = np.arange(n)
    for s, T in enumerate(durations):
        for axis in range(4):
            c = np.zeros(n)  # coefficients in normalised time u = t / T
            if axis < 3:
                acc_u = acc * rng.normal(size=n - 2) / (1.0 + k[: n - 2])
                c[2:] = acc_u * T**2 / ((k[: n - 2] + 1) * (k[: n - 2] + 2))
                c[:2] = rng.normal(size=2)
            else:
                c = yaw * rng.normal(size=n) / (1.0 + k)
            coeffs[s, axis] = c / T**k
    return Trajectory(durations, coeffs)


def poly_traj(T: float, x=(), y=(), z=(), psi=()) -> Trajectory:
    """One segment from ascending coefficient lists (missing entries are zero)."""
    c = np.zeros((1, 4, 10))
    for axis, coef in enumerate((x, y, z, psi)):
        c[0, axis, : len(coef)] = coef
    return Trajectory(np.array([T]), c)


def rotation(a: np.ndarray, psi: np.ndarray) -> np.ndarray:
    """R = [b1 b2 b3] of the Z-Y-X construction, (K, 3, 3)."""
    f = a + np.array([0.0, 0.0, G])
    b3 = f / np.linalg.norm(f, axis=-1, keepdims=True)
    b2d = np.stack([-np.sin(psi), np.cos(psi), np.zeros_like(psi)], axis=-1)
    b1 = np.cross(b2d, b3)
    b1 /= np.linalg.norm(b1, axis=-1, keepdims=True)
    b2 = np.cross(b3, b1)
    return np.stack([b1, b2, b3], axis=-1)


def rot_at(traj: Trajectory, t: np.ndarray) -> np.ndarray:
    return rotation(traj.evaluate(t, 2)[..., :3], traj.evaluate(t, 0)[..., 3])


def vee(m: np.ndarray) -> np.ndarray:
    return 0.5 * np.stack(
        [m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0], m[..., 1, 0] - m[..., 0, 1]],
        axis=-1,
    )


def omega_fd(traj: Trajectory, t: np.ndarray, h: float = 1e-5) -> np.ndarray:
    """Omega from hat(Omega) ~ R^T (R(t+h) - R(t-h)) / 2h."""
    r = rot_at(traj, t)
    rd = (rot_at(traj, t + h) - rot_at(traj, t - h)) / (2 * h)
    return vee(np.swapaxes(r, -1, -2) @ rd)


def local_grid(traj: Trajectory, seg: int, n: int) -> np.ndarray:
    return np.linspace(0.0, float(traj.durations[seg]), n)


def true_local(traj: Trajectory, seg: int, t_local: np.ndarray) -> dict[str, np.ndarray]:
    """True quantities from the segment's own polynomials (right end included) via a
    single-segment trajectory."""
    one = Trajectory(traj.durations[seg : seg + 1], traj.coeffs[seg : seg + 1])
    return dynamic_quantities(one, VEH, t_local)


# --------------------------------------------------------------------------------------------
# the bounds are true
# --------------------------------------------------------------------------------------------

CASES = [  # (seed, acceleration scale m/s^2, yaw scale rad, vehicle)
    (1, 3.0, 1.0, VEH),
    (2, 6.0, 0.3, VEH),  # strong tilt
    (3, 1.5, 4.0, ASYM),  # fast yaw, asymmetric inertia
    (4, 4.0, 2.0, ASYM),
    (22, 12.0, 1.0, VEH),  # tilt up to 70 deg, roll up to 70 deg (rho^2 = 0.12)
    (25, 8.0, 5.0, ASYM),  # inverted at times (b3z < 0), fast yaw
]


@pytest.mark.parametrize(("seed", "acc", "yaw", "veh"), CASES)
def test_every_bound_dominates_the_true_quantity(seed, acc, yaw, veh):
    traj = random_traj(seed, acc, yaw)
    for seg in range(len(traj.durations)):
        t = local_grid(traj, seg, 1500)
        one = Trajectory(traj.durations[seg : seg + 1], traj.coeffs[seg : seg + 1])
        q = dynamic_quantities(one, veh, t)
        f = one.evaluate(t, 2)[:, :3] + np.array([0.0, 0.0, G])
        assert np.min(np.linalg.norm(f, axis=-1)) > 1.0  # well away from free fall
        for name in QUANTITIES:
            bp = bound_polynomial(traj, veh, seg, name)
            assert bp.roll_proved, (name, seg)
            if bp.sigma2 is not None:
                assert np.min(q["roll_cos_sq"]) > float(bp.sigma2)
            bound = bp.value(t)
            true = np.abs(q[name])
            assert np.all(bound >= true * (1 - 1e-9) - 1e-12), (
                name,
                seg,
                float(np.max(true - bound)),
            )
            # the exact numerator P/F^K is the same function as the term-by-term value
            for tq in (Fraction(0), Fraction(float(t[700])), Fraction(float(t[-1]))):
                exact = math.sqrt(float(bp.value_exact(tq)))
                assert exact == pytest.approx(float(bp.value(float(tq))), rel=1e-8, abs=1e-12)


@pytest.mark.parametrize(
    ("traj", "name", "veh"),
    [
        # hover, jerk at 45 deg in the body plane: domegadot3 = -omega1 omega2 at t = 0
        (poly_traj(0.05, x=[0, 0, 0, 1.0], y=[0, 0, 0, 1.0]), "angular_accel", VEH),
        # hover, yaw acceleration only: domegadot3 = psiddot
        (poly_traj(0.05, psi=[0, 0, 1.0]), "angular_accel", VEH),
        # snap normal to the thrust, nothing else at t = 0
        (poly_traj(0.05, y=[0, 0, 0, 0, 2.0]), "moment", ASYM),
        # tilted hover with yaw spin and jerk
        (poly_traj(0.3, x=[0, 0, 3.0, 1.0], psi=[0, 10.0]), "moment", ASYM),
    ],
)
def test_bound_holds_where_one_term_dominates(traj, name, veh):
    t = local_grid(traj, 0, 400)
    bp = bound_polynomial(traj, veh, 0, name)
    assert bp.roll_proved
    true = np.abs(dynamic_quantities(traj, veh, t)[name])
    assert np.all(bp.value(t) >= true * (1 - 1e-9))


def test_thrust_rate_bound_is_tight_for_jerk_along_thrust():
    # vertical motion, constant yaw: j is parallel to b3, so |taudot| = m |j| exactly
    traj = poly_traj(1.0, z=[0, 0, 0, 0.5, 0.3])
    bp = bound_polynomial(traj, VEH, 0, "thrust_rate")
    t = local_grid(traj, 0, 50)
    q = dynamic_quantities(traj, VEH, t)
    np.testing.assert_allclose(bp.value(t), np.abs(q["thrust_rate"]), rtol=1e-12)


# --------------------------------------------------------------------------------------------
# dynamic_quantities against finite differences of R(t)
# --------------------------------------------------------------------------------------------


@pytest.mark.parametrize("veh", [VEH, ASYM])
def test_dynamic_quantities_match_finite_differences(veh):
    traj = random_traj(11, acc=4.0, yaw=2.0)
    br = traj.breaks
    t = np.concatenate([np.linspace(br[i] + 0.01, br[i + 1] - 0.01, 25) for i in range(2)])
    q = dynamic_quantities(traj, veh, t)
    np.testing.assert_allclose(q["rotation"], rot_at(traj, t), atol=1e-12)
    om = omega_fd(traj, t)
    scale = 1.0 + np.max(np.abs(om))
    np.testing.assert_allclose(q["omega"], om, atol=1e-6 * scale)
    np.testing.assert_allclose(q["body_rate"], np.linalg.norm(om, axis=-1), atol=1e-6 * scale)

    def d_omega(hh: float) -> np.ndarray:
        return (omega_fd(traj, t + hh) - omega_fd(traj, t - hh)) / (2 * hh)

    omd = (4 * d_omega(5e-4) - d_omega(1e-3)) / 3  # Richardson: O(h^4)
    scale_d = 1.0 + np.max(np.abs(omd))
    np.testing.assert_allclose(q["omega_dot"], omd, atol=1e-5 * scale_d)
    jd = np.asarray(veh.inertia)
    mom = jd * omd + np.cross(om, jd * om)
    np.testing.assert_allclose(q["moment_vector"], mom, atol=1e-5 * scale_d * jd.max())
    np.testing.assert_allclose(q["moment"], np.linalg.norm(mom, axis=-1), atol=1e-5 * scale_d)

    def thrust(tt: np.ndarray) -> np.ndarray:
        f = traj.evaluate(tt, 2)[..., :3] + np.array([0.0, 0.0, G])
        return veh.mass * np.linalg.norm(f, axis=-1)

    h = 1e-5
    np.testing.assert_allclose(
        q["thrust_rate"], (thrust(t + h) - thrust(t - h)) / (2 * h), atol=1e-6
    )


def test_paper_omega3_formula_holds():
    # eq. "omega_3orig def": omega3 = cos(theta)/cos(phi) psidot - omega2 tan(phi) (correct)
    traj = random_traj(12, acc=1.5, yaw=2.0)
    t = np.linspace(traj.t0 + 0.01, traj.breaks[1] - 0.01, 40)
    q = dynamic_quantities(traj, VEH, t)
    r = q["rotation"]
    assert np.all(r[:, 2, 2] > 0.3)  # not inverted: the Euler angles below are the usual ones
    theta = -np.arcsin(r[:, 2, 0])
    phi = np.arctan2(r[:, 2, 1], r[:, 2, 2])
    # R = Rz(psi) Ry(theta) Rx(phi) with the flat output's psi
    yaw = np.arctan2(r[:, 1, 0], r[:, 0, 0])
    np.testing.assert_allclose(
        np.angle(np.exp(1j * (yaw - traj.evaluate(t, 0)[:, 3]))), 0, atol=1e-9
    )
    psidot = traj.evaluate(t, 1)[:, 3]
    w2 = q["omega"][:, 1]
    np.testing.assert_allclose(
        q["omega"][:, 2], np.cos(theta) / np.cos(phi) * psidot - w2 * np.tan(phi), atol=1e-9
    )


# --------------------------------------------------------------------------------------------
# check_dynamics decisions
# --------------------------------------------------------------------------------------------


def fine_true_max(traj: Trajectory, seg: int, name: str, veh: Vehicle) -> float:
    t = local_grid(traj, seg, 20001)
    one = Trajectory(traj.durations[seg : seg + 1], traj.coeffs[seg : seg + 1])
    return float(np.max(np.abs(dynamic_quantities(one, veh, t)[name])))


@pytest.mark.parametrize("name", QUANTITIES)
def test_check_dynamics_limits_above_below_and_between(name):
    traj = random_traj(5, acc=3.0, yaw=0.5, segments=1)
    field = LIMIT_FIELD[name]
    probe = check_dynamics(traj, ASYM, DynamicLimits(**{field: 1e9}))
    assert [(c.quantity, c.segment, c.satisfied, c.detail) for c in probe] == [
        (name, 0, True, "proved")
    ]
    c0 = probe[0]
    assert c0.bound_max >= c0.sampled_max > 0
    true_max = fine_true_max(traj, 0, name, ASYM)
    assert true_max >= c0.sampled_max * (1 - 1e-12)

    above = check_dynamics(traj, ASYM, DynamicLimits(**{field: 1.01 * c0.bound_max}))[0]
    assert above.satisfied and above.detail == "proved"
    assert above.sampled_max == c0.sampled_max and above.bound_max == c0.bound_max

    below = check_dynamics(traj, ASYM, DynamicLimits(**{field: 0.99 * c0.sampled_max}))[0]
    assert not below.satisfied and below.detail == "limit exceeded"

    # just below the finely resolved true maximum: never satisfied
    tight = check_dynamics(traj, ASYM, DynamicLimits(**{field: true_max * (1 - 1e-7)}))[0]
    assert not tight.satisfied

    # between the true maximum and the bound's: may be conservative; if proved, it is true
    if c0.bound_max > 1.001 * true_max:
        mid = math.sqrt(true_max * c0.bound_max)
        between = check_dynamics(traj, ASYM, DynamicLimits(**{field: mid}))[0]
        assert between.detail in ("proved", "bound exceeds limit")
        assert between.satisfied == (between.detail == "proved")
        if between.satisfied:
            assert true_max < mid


def test_thrust_rate_decision_is_exact_at_the_limit():
    # z''' = 1.5 constant (exact in binary): taudot = m |j| = 0.375 N/s, the bound is tight
    traj = poly_traj(0.8, z=[0, 0, 0, 0.25])
    at = check_dynamics(traj, VEH, DynamicLimits(thrust_rate_max=0.375))[0]
    assert not at.satisfied and at.detail == "limit exceeded"  # strict: touching violates
    just = check_dynamics(traj, VEH, DynamicLimits(thrust_rate_max=math.nextafter(0.375, 1.0)))
    assert just[0].satisfied and just[0].sampled_max == 0.375 == just[0].bound_max
    # with 1/3 (a float slightly below 1/3) taudot is slightly below 0.5: proved, exactly
    third = poly_traj(0.8, z=[0, 0, 0, 1 / 3])
    assert check_dynamics(third, VEH, DynamicLimits(thrust_rate_max=0.5))[0].satisfied


def test_check_dynamics_reports_every_set_limit_per_segment():
    traj = random_traj(6, segments=2)
    probe = check_dynamics(traj, VEH, DynamicLimits(thrust_rate_max=1e9, angular_accel_max=1e9))
    tr_max = 2 * max(c.bound_max for c in probe if c.quantity == "thrust_rate")
    aa_max = 2 * max(c.bound_max for c in probe if c.quantity == "angular_accel")
    out = check_dynamics(
        traj, VEH, DynamicLimits(thrust_rate_max=tr_max, angular_accel_max=aa_max, moment_max=1e-9)
    )
    assert [(c.segment, c.quantity) for c in out] == [
        (0, "thrust_rate"),
        (0, "angular_accel"),
        (0, "moment"),
        (1, "thrust_rate"),
        (1, "angular_accel"),
        (1, "moment"),
    ]
    assert [c.satisfied for c in out] == [True, True, False, True, True, False]
    for c in out:
        assert c.bound_max >= c.sampled_max
    assert check_dynamics(traj, VEH, DynamicLimits()) == []


@pytest.mark.parametrize("bad", [0.0, -1.0, math.inf, math.nan])
def test_bad_limits_rejected(bad):
    with pytest.raises(ValueError, match="body_rate"):
        check_dynamics(random_traj(1), VEH, DynamicLimits(body_rate_max=bad))


def test_unknown_quantity_rejected():
    with pytest.raises(ValueError, match="unknown quantity"):
        bound_polynomial(random_traj(1), VEH, 0, "jerk")


# --------------------------------------------------------------------------------------------
# the roll singularity (eq. "roll_limit")
# --------------------------------------------------------------------------------------------


def test_singular_construction_is_never_proved():
    # psi = pi/2: b2_des = (-1, 0, 0); at t = 0.2 f = (-5, 0, 0) is parallel to it
    traj = poly_traj(0.5, x=[0, 0, -2.5], z=[0, 0, -(G + 1.0) / 2, 5.0 / 6.0], psi=[math.pi / 2])
    f = traj.evaluate(np.array([0.2]), 2)[0, :3] + [0, 0, G]
    assert abs(f[2]) < 1e-12 and f[0] == -5.0
    out = check_dynamics(
        traj,
        VEH,
        DynamicLimits(
            thrust_rate_max=1e6, body_rate_max=1e6, angular_accel_max=1e9, moment_max=1e6
        ),
    )
    assert out[0].quantity == "thrust_rate" and out[0].satisfied  # needs no roll bound
    for c in out[1:]:
        assert not c.satisfied and c.detail == "roll precondition not proved"


def test_large_but_regular_roll_is_proved_with_a_small_sigma():
    # psi = pi/2 and a strong sideways (body-roll) acceleration: roll about 60 degrees
    traj = poly_traj(0.6, x=[0, 0, -8.0, 0.5], psi=[math.pi / 2, 0.3])
    q = dynamic_quantities(traj, VEH, local_grid(traj, 0, 400))
    bp = bound_polynomial(traj, VEH, 0, "body_rate")
    assert bp.roll_proved and 0 < float(bp.sigma2) < float(np.min(q["roll_cos_sq"])) < 0.7
    t = local_grid(traj, 0, 2000)
    assert np.all(bp.value(t) >= dynamic_quantities(traj, VEH, t)["body_rate"] * (1 - 1e-9))


def test_roll_proof_is_not_vacuous():
    # f = (5, 0, 5) constant while psi sweeps 0 -> pi/2: rho^2 = (1 + cos^2 psi)/2 falls from 1
    # to 0.5 (at the end). sigma^2 above 0.5 must never be proved, below it must be.
    from avp_opt.dynamic_bounds import _prove_roll, _segment

    traj = poly_traj(1.0, x=[0, 0, 2.5], z=[0, 0, -(G - 5.0) / 2], psi=[0, math.pi / 2])
    t = local_grid(traj, 0, 1001)
    rho2 = dynamic_quantities(traj, VEH, t)["roll_cos_sq"]
    np.testing.assert_allclose(rho2, (1 + np.cos(t * math.pi / 2) ** 2) / 2, atol=1e-12)
    sg = _segment(traj, 0)
    for s2, expected in ((0.45, True), (0.49, True), (0.51, False), (0.6, False), (0.99, False)):
        for depth in (0, 3, 8):
            proved = _prove_roll(sg, Fraction(s2), Fraction(0), sg.T, depth)
            assert proved == (expected and depth == 8) or (proved and expected), (s2, depth)
    assert bound_polynomial(traj, VEH, 0, "body_rate").roll_proved


def test_rigorous_cos_sin_enclosure():
    from avp_opt.dynamic_bounds import _cos_sin

    for x in (0.0, 1e-9, -0.7, 1.5, -3.2, 7.9, 31.4):
        c, s, err = _cos_sin(Fraction(x))
        assert err < 1e-15
        assert abs(math.cos(x) - float(c)) <= float(err) + 1e-16
        assert abs(math.sin(x) - float(s)) <= float(err) + 1e-16


# --------------------------------------------------------------------------------------------
# what the paper's appendix prints
# --------------------------------------------------------------------------------------------


def test_paper_w12_bound_fails_near_free_fall():
    # eq. "w12 bound": omega1^2 + omega2^2 <= 2 (m/tau) |j|^2. Near free fall (|f| = 0.2 m/s^2)
    # with jerk normal to the thrust it is violated; the true value is |j_perp|^2/|f|^2.
    traj = poly_traj(0.1, x=[0, 0, 0, 1 / 6], z=[0, 0, -(G - 0.2) / 2])
    t = np.array([0.0])
    q = dynamic_quantities(traj, VEH, t)
    w12 = q["omega"][0, 0] ** 2 + q["omega"][0, 1] ** 2
    n, jn = 0.2, 1.0
    assert w12 == pytest.approx(jn**2 / n**2)  # 25 (rad/s)^2
    paper = 2 * (VEH.mass / (VEH.mass * n)) * jn**2  # 10
    assert w12 > 2 * paper
    # our bound holds there
    bp = bound_polynomial(traj, VEH, 0, "body_rate")
    assert bp.value(t)[0] ** 2 >= float(np.sum(q["omega"][0] ** 2)) * (1 - 1e-12)


def test_paper_omega_bound_fails_for_a_pure_yaw_spin():
    # hover, psi = 10 t: |Omega| = 10 rad/s, but eqs. "w3_2_ref"/"w3_bound"/"omega_bound" give
    # omega3^2 <= 50 and |Omega|^2 <= 52.5
    traj = poly_traj(1.0, psi=[0.0, 10.0])
    t = np.array([0.5])
    q = dynamic_quantities(traj, VEH, t)
    assert q["body_rate"][0] == pytest.approx(10.0)
    psidot, j2, m_tau = 10.0, 0.0, 1.0 / G
    w3_2_ref = 0.5 * psidot**2  # theta = phi = 0, omega2 = 0
    omega_bound = 2.5 * m_tau * j2 + 0.5 * psidot**2 + m_tau / 10 * j2 * psidot**2 + 2.5
    assert q["omega"][0, 2] ** 2 > w3_2_ref
    assert q["body_rate"][0] ** 2 > omega_bound
    assert bound_polynomial(traj, VEH, 0, "body_rate").value(t)[0] >= 10.0 * (1 - 1e-12)


def test_paper_omega3dot_bound_fails_for_a_yaw_acceleration():
    # hover, psi = t^2/2 at t = 0: omega3dot = psiddot = 1, eq. "omega_3dot bound" gives
    # sqrt(2)/2 (|psiddot| + ...) + |omega3| = 0.707
    traj = poly_traj(1.0, psi=[0.0, 0.0, 0.5])
    t = np.array([0.0])
    q = dynamic_quantities(traj, VEH, t)
    assert q["omega_dot"][0, 2] == pytest.approx(1.0)
    paper = math.sqrt(2) / 2 * (1.0 + 0.0 + 0.0 + 0.0) + 0.0
    assert q["omega_dot"][0, 2] > paper
    assert bound_polynomial(traj, VEH, 0, "angular_accel").value(t)[0] >= 1.0 * (1 - 1e-12)


def test_gyroscopic_term_constant_is_half_the_inertia_spread_and_sharp():
    rng = np.random.default_rng(0)
    jd = np.array([4e-3, 6e-3, 9e-3])
    om = rng.normal(size=(20000, 3))
    cross = np.linalg.norm(np.cross(om, jd * om), axis=-1)
    ratio = cross / np.sum(om * om, axis=-1)
    half = (jd.max() - jd.min()) / 2
    assert np.all(ratio <= half * (1 + 1e-12))
    # attained for Omega in the plane of the extreme axes at 45 degrees
    w = np.array([1.0, 0.0, 1.0]) / math.sqrt(2)
    assert np.linalg.norm(np.cross(w, jd * w)) == pytest.approx(half)
    # the finer bound used by the moment check: D3 |omega3| sqrt(W) + |J2 - J1| W / 2
    d3 = max(abs(jd[2] - jd[1]), abs(jd[2] - jd[0]))
    w12 = np.sum(om[:, :2] ** 2, axis=-1)
    finer = d3 * np.abs(om[:, 2]) * np.sqrt(w12) + abs(jd[1] - jd[0]) * w12 / 2
    assert np.all(cross <= finer * (1 + 1e-12))
    # for J1 == J2 (the usual quadrotor) it is never looser than the constant bound
    jq = np.array([5e-3, 5e-3, 9e-3])
    finer_q = (jq[2] - jq[0]) * np.abs(om[:, 2]) * np.sqrt(w12)
    assert np.all(np.linalg.norm(np.cross(om, jq * om), axis=-1) <= finer_q * (1 + 1e-12))
    assert np.all(finer_q <= (jq[2] - jq[0]) / 2 * np.sum(om * om, axis=-1) * (1 + 1e-12))


def test_the_row_cross_product_has_numpys_bits():
    """quantities._cross (the sampled check's hot path) is numpy.cross to the last bit."""
    from avp_opt.dynamic_bounds.quantities import _cross

    rng = np.random.default_rng(7)
    for k in (1, 3, 257):
        a = rng.normal(size=(k, 3)) * 10.0 ** rng.uniform(-8, 8, size=(k, 1))
        b = rng.normal(size=(k, 3))
        assert np.array_equal(_cross(a, b), np.cross(a, b))
