"""The loop's pad estimate (every detection fused, bias removed) and the touchdown aimed behind
the estimated plane, checked against independent computations."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import brentq

from avp_opt.avp.pad_filter import PadFilter, touchdown_aim
from avp_opt.scenario import G, PadFrame, Perch, Target
from avp_opt.sim.detection import ErrorModel, PadObservation

MODEL = ErrorModel(
    axial0=1e-3,
    axial2=8e-4,
    lateral0=1e-4,
    lateral2=2e-5,
    angle0=4e-3,
    angle2=1.3e-3,
    bias_table=((1.0, -1e-3), (3.0, -6e-3), (5.0, -25e-3)),
)
PAD = np.array([3.5, 0.0, 1.5])
NORMAL = np.array([-1.0, 0.0, 0.0])


def _obs(t: float, cam: np.ndarray, err: np.ndarray, normal=NORMAL) -> PadObservation:
    """A detection from the camera at ``cam``: the true centre, the model's bias along the line
    of sight, plus ``err``."""
    los = (PAD - cam) / np.linalg.norm(PAD - cam)
    d = float(np.linalg.norm(PAD - cam))
    psi = math.degrees(math.acos(abs(float(los @ NORMAL))))
    p = PAD + float(MODEL.axial_bias(d, psi)) * los + err
    return PadObservation(t, p, np.asarray(normal, float), d, None, math.nan, "analytic")


def _cams(k: int) -> list[np.ndarray]:
    return [np.array([0.3 * i, 0.05 * i, 1.5 - 0.02 * i]) for i in range(k)]


def test_a_bias_alone_is_removed_exactly() -> None:
    f = PadFilter(MODEL)
    for i, cam in enumerate(_cams(6)):
        est = f.update(_obs(0.1 * i, cam, np.zeros(3)), cam)
    np.testing.assert_allclose(est.position, PAD, atol=1e-12)


def test_fusion_is_the_information_weighted_mean() -> None:
    """With no random walk and no gate hit, the Kalman filter's answer is the batch weighted
    least-squares estimate: x = (sum R_i^-1)^-1 sum R_i^-1 z_i, P = (sum R_i^-1)^-1."""
    rng = np.random.default_rng(3)
    f = PadFilter(MODEL, position_std=0.005, attitude_std=0.002)
    info, vec = np.zeros((3, 3)), np.zeros(3)
    for i, cam in enumerate(_cams(8)):
        obs = _obs(0.1 * i, cam, rng.normal(0.0, 0.004, 3))
        z, R, d = f.measurement(obs, cam)
        # the range solves d + b(d) = |p_obs - x_est| (b at about the true view angle)
        psi = math.degrees(math.acos(abs(float((PAD - cam) @ NORMAL) / np.linalg.norm(PAD - cam))))
        d_obs = float(np.linalg.norm(obs.position - cam))
        assert d + MODEL.axial_bias(d, psi) == pytest.approx(d_obs, abs=1e-4)
        Ri = np.linalg.inv(R)
        info += Ri
        vec += Ri @ z
        est = f.update(obs, cam)
    P = np.linalg.inv(info)
    np.testing.assert_allclose(est.position, P @ vec, atol=1e-10)
    np.testing.assert_allclose(est.covariance, P, rtol=1e-8, atol=1e-14)
    assert est.used == 8 and est.rejected == 0
    # the normal's standard deviation is the covariance along it
    assert est.normal_std == pytest.approx(math.sqrt(NORMAL @ P @ NORMAL))


def test_a_random_walk_weighs_old_detections_less() -> None:
    """Two detections far apart in time: with a random walk the later one counts more."""
    cams = _cams(2)
    early = _obs(0.0, cams[0], np.array([-0.01, 0.0, 0.0]))
    late = _obs(2.0, cams[0], np.array([0.01, 0.0, 0.0]))
    still, walk = PadFilter(MODEL), PadFilter(MODEL, walk=0.02)
    for f in (still, walk):
        f.update(early, cams[0])
    a, b = still.update(late, cams[0]), walk.update(late, cams[0])
    assert a.position[0] == pytest.approx(PAD[0], abs=5e-4)  # about equal weights: the mean
    assert b.position[0] > a.position[0] + 0.002


def test_outliers_and_flipped_normals_are_gated() -> None:
    f = PadFilter(MODEL, position_std=0.005)
    cams = _cams(5)
    for i in range(3):
        f.update(_obs(0.1 * i, cams[i], np.zeros(3)), cams[i])
    before = f.estimate()
    est = f.update(_obs(0.3, cams[3], np.array([0.0, 0.0, 0.5])), cams[3])
    assert est.rejected == 1 and est.used == 3
    np.testing.assert_allclose(est.position, before.position)
    tilt = math.radians(40.0)
    flipped = np.array([-math.cos(tilt), math.sin(tilt), 0.0])
    est = f.update(_obs(0.4, cams[4], np.zeros(3), normal=flipped), cams[4])
    assert est.used == 4
    np.testing.assert_allclose(est.normal, NORMAL, atol=1e-12)


@pytest.mark.parametrize("incline", [90.0, 60.0])
def test_the_path_crosses_the_estimated_plane_at_the_pad_centre(incline: float) -> None:
    """From the aim point, the touchdown's quadratic path (the perch conditions' velocity and
    acceleration) meets the estimated plane, found by root finding, at the estimated centre,
    ``early`` seconds before the planned touchdown, and the aim lies ``depth`` behind it."""
    prior = Target(position=tuple(PAD), inclination_deg=incline)
    frame = PadFrame.from_angles(math.radians(incline), 0.0)
    n = frame.normal
    f = PadFilter(MODEL, position_std=0.004)
    for i, cam in enumerate(_cams(3)):
        est = f.update(dataclasses.replace(_obs(0.1 * i, cam, np.zeros(3)), normal=n), cam)
    perch = Perch()
    aim = touchdown_aim(est, prior, perch, 3.0, 0.01, 0.05)
    a_n = perch.alpha - G * float(n[2])
    if a_n <= 0.0:  # gravity keeps the vehicle closing after the touchdown: no margin
        assert aim.depth == 0.0 and aim.early == 0.0
        np.testing.assert_allclose(aim.offset, 0.0, atol=1e-15)
        np.testing.assert_allclose(aim.target.position, est.position, atol=1e-12)
        return
    half = 0.5 * perch.t_k  # the crossing inside the first half of the attitude window
    cap = perch.v_in * half + 0.5 * a_n * half**2
    assert aim.depth == pytest.approx(min(float(np.clip(3.0 * est.normal_std, 0.01, 0.05)), cap))
    # the target stays at the estimate (the FoV looks at the tag), the touchdown moves
    np.testing.assert_allclose(aim.target.position, est.position, atol=1e-12)
    p_f = np.asarray(aim.target.position) + np.asarray(aim.offset)
    assert float(n @ (p_f - est.position)) == pytest.approx(-aim.depth)
    v = -perch.v_in * n + perch.v_slope * frame.upslope
    a = perch.alpha * n - G * np.array([0.0, 0.0, 1.0])

    def path(tau: float) -> np.ndarray:
        return p_f - v * tau + 0.5 * a * tau**2

    tau = brentq(lambda s: float(n @ (path(s) - est.position)), 0.0, 0.5)
    assert tau == pytest.approx(aim.early, rel=1e-9)
    np.testing.assert_allclose(path(tau), est.position, atol=1e-9)


def test_no_margin_aims_at_the_estimate() -> None:
    f = PadFilter(MODEL)
    est = f.update(_obs(0.0, _cams(1)[0], np.zeros(3)), _cams(1)[0])
    aim = touchdown_aim(est, Target(position=tuple(PAD)), Perch(), 0.0, 0.0, 0.0)
    assert aim.depth == 0.0 and aim.early == 0.0
    np.testing.assert_allclose(aim.target.position, est.position)
    assert aim.offset == (0.0, 0.0, 0.0)


def test_the_bias_model_is_fronto_parallel_and_the_fit_recovers_it() -> None:
    from avp_opt.sim.detection import CalibrationCell, fit_error_model

    # interpolated, zero at 0, growing like d^2 past the table, fading off the normal
    assert MODEL.axial_bias(2.0) == pytest.approx(-3.5e-3)
    assert MODEL.axial_bias(10.0) == pytest.approx(-25e-3 * 4.0)
    assert MODEL.axial_bias(3.0, 10.0) == pytest.approx(-6e-3 * math.exp(-1.0))
    rng = np.random.default_rng(0)
    truth = {2.5: -2e-3, 5.0: -30e-3}
    cells = []
    for incl in (90.0, 80.0, 60.0):
        for d, b in truth.items():
            g = math.exp(-(((90.0 - incl) / 10.0) ** 2))
            ax = b * g + 1e-3 * rng.standard_normal(400)
            lat = 1e-4 * rng.standard_normal((400, 2))
            ang = np.full(400, 0.01)
            cells.append(CalibrationCell(incl, d, 400, ax, lat, ang))
    fitted = fit_error_model(cells)
    for (d, b), (d_fit, b_fit) in zip(truth.items(), fitted.bias_table, strict=True):
        assert d_fit == d and b_fit == pytest.approx(b, abs=2e-4)


def test_a_sideways_touchdown_velocity_moves_the_aim_across() -> None:
    """With the touchdown velocity of a plan that arrives moving sideways, the crossing is still
    at the centre: the aim moves across by that velocity times ``early``."""
    prior = Target(position=tuple(PAD), inclination_deg=90.0)
    frame = PadFrame.from_angles(math.radians(90.0), 0.0)
    n = frame.normal
    f = PadFilter(MODEL, position_std=0.004)
    cam = _cams(1)[0]
    est = f.update(dataclasses.replace(_obs(0.0, cam, np.zeros(3)), normal=n), cam)
    v = -0.3 * n - 2.0 * frame.upslope + 1.5 * frame.lateral
    a = 4.0 * n - G * np.array([0.0, 0.0, 1.0])
    aim = touchdown_aim(est, prior, Perch(), 3.0, 0.01, 0.05, velocity=v, acceleration=a)
    p_f = np.asarray(aim.target.position) + np.asarray(aim.offset)
    assert float((p_f - est.position) @ frame.lateral) == pytest.approx(1.5 * aim.early)
    tau = brentq(lambda s: float(n @ (p_f - v * s + 0.5 * a * s**2 - est.position)), 0.0, 0.5)
    np.testing.assert_allclose(p_f - v * tau + 0.5 * a * tau**2, est.position, atol=1e-9)


def test_the_touchdown_offset_moves_the_touchdown_not_the_tag() -> None:
    from avp_opt.codegen.layout import reference_scenario
    from avp_opt.errors import ScenarioError
    from avp_opt.scenario import Scenario

    base = Scenario()
    moved = base.replace(perch=dataclasses.replace(base.perch, aim=(0.01, 0.0, 0.05)))
    np.testing.assert_allclose(
        moved.touchdown_position - base.touchdown_position, (0.01, 0.0, 0.05), atol=1e-15
    )
    assert moved.target == base.target
    ref = reference_scenario(moved)  # the C library has no offset: the target carries it
    np.testing.assert_allclose(ref.touchdown_position, moved.touchdown_position, atol=1e-15)
    assert ref.perch.aim == (0.0, 0.0, 0.0)
    with pytest.raises(ScenarioError):
        base.replace(perch=dataclasses.replace(base.perch, aim=(2.0, 0.0, 0.0)))


def test_where_no_margin_is_taken_a_steeper_crossing_bounds_the_along_pad_error() -> None:
    """60-degree pad (gravity keeps closing: no margin). A true plane ``3 sigma`` off the
    estimate along the normal is crossed, by the touchdown's quadratic path through the planned
    touchdown (found by root finding), within about ``crossing`` of the estimated centre along
    the pad at the raised speed into the pad; at the paper's 0.3 m/s more than 1.5 times as far."""
    incline, crossing = 60.0, 0.075
    prior = Target(position=tuple(PAD), inclination_deg=incline)
    frame = PadFrame.from_angles(math.radians(incline), 0.0)
    n, u = frame.normal, frame.upslope
    f = PadFilter(MODEL, position_std=0.01)
    for i, cam in enumerate(_cams(3)):
        est = f.update(dataclasses.replace(_obs(0.1 * i, cam, np.zeros(3)), normal=n), cam)
    perch = Perch()
    sigma = est.normal_std
    aim = touchdown_aim(est, prior, perch, 3.0, 0.01, 0.05, crossing=crossing, v_in_max=1.0)
    assert aim.depth == 0.0 and aim.v_in is not None
    assert perch.v_in < aim.v_in < 1.0  # the rule binds, the cap does not
    assert aim.perch(perch).v_in == aim.v_in and aim.perch(perch).aim == aim.offset
    a = perch.alpha * n - G * np.array([0.0, 0.0, 1.0])

    def along(v_in: float, delta: float) -> float:
        v = -v_in * n + perch.v_slope * u  # through the planned touchdown at the estimate

        def path(tau: float) -> np.ndarray:  # tau > 0 after the planned touchdown
            return est.position + v * tau + 0.5 * a * tau**2

        tau = brentq(lambda s: float(n @ (path(s) - est.position)) + delta, -0.5, 0.5)
        return abs(float(u @ (path(tau) - est.position)))

    for delta in (3.0 * sigma, -3.0 * sigma):
        assert along(aim.v_in, delta) <= 1.1 * crossing
        assert along(perch.v_in, delta) > 1.5 * crossing
    # on a wall the margin is taken, and the speed lets the path close it in the first half of
    # the attitude window (at 0.3 m/s only 3.4 cm of the wanted margin would fit)
    # (a wide along-pad budget, 0.3 m, so that the margin decides the speed)
    g = PadFilter(MODEL, position_std=0.025)
    for i, cam in enumerate(_cams(3)):
        on_wall = g.update(_obs(0.1 * i, cam, np.zeros(3)), cam)
    wall = touchdown_aim(on_wall, Target(position=tuple(PAD)), perch, 3.0, 0.01, 0.05, crossing=0.3)
    want = min(3.0 * on_wall.normal_std, 0.05)
    half, a_w = 0.5 * perch.t_k, perch.alpha
    assert want > perch.v_in * half + 0.5 * a_w * half**2  # the cap at 0.3 m/s binds
    assert wall.v_in is not None and perch.v_in < wall.v_in < 1.0
    assert wall.depth == pytest.approx(want)
    assert wall.v_in * half + 0.5 * a_w * half**2 >= want - 1e-12
    assert wall.v_in > 3.0 * on_wall.normal_std * abs(perch.v_slope) / 0.3
    # crossing 0 keeps the perch condition's speed
    assert touchdown_aim(est, prior, perch, 3.0, 0.01, 0.05).v_in is None
