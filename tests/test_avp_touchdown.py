"""A pad estimated a centimetre and a half too near: aimed at the estimated plane the vehicle
perches in the air (it travels only v_in^2 / (2 alpha) = 1.1 cm past the planned touchdown on a
wall); with the touchdown planned behind the plane it touches the pad."""

from __future__ import annotations

import dataclasses

import pytest

from avp_opt.avp import AvpSettings, run_episode
from avp_opt.avp.status import ExitStatus
from avp_opt.scenario import scenario_from_flags
from avp_opt.sim.detection import AnalyticDetector, ErrorModel
from avp_opt.sim.estimator import EstimatorNoise

EXACT = ErrorModel(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
NEAR = 0.015
"""How much too near every detection puts the pad, m (more than the 1.1 cm overshoot)."""


class TooNear(AnalyticDetector):
    """Exact detections of the pad, moved ``near`` (m) towards the camera side along its
    normal."""

    def __init__(self, scenario, near: float) -> None:
        super().__init__(scenario, 0, EXACT)
        self.near = near

    def observe(self, t, x_true, R_true, Omega_true, x_est=None, R_est=None):  # type: ignore[override]
        obs = super().observe(t, x_true, R_true, Omega_true, x_est, R_est)
        if obs is None:
            return None
        return dataclasses.replace(obs, position=obs.position + self.near * self.pad.normal)


@pytest.mark.parametrize("mode", ["oneshot"])
def test_a_pad_estimated_too_near_is_touched_with_the_margin(mode: str) -> None:
    sc = scenario_from_flags(distance=3.5, incline_deg=90.0)
    base = AvpSettings(mode=mode, detection="analytic", noise=EstimatorNoise(), keep_frames=0)
    flush = dataclasses.replace(base, touchdown_sigmas=0.0, touchdown_depth_min=0.0)
    # v_in^2 / (2 alpha): how far the vehicle goes past the planned touchdown on a wall
    assert sc.perch.v_in**2 / (2 * sc.perch.alpha) < NEAR
    missed = run_episode(sc, flush, seed=0, detector=TooNear(sc, NEAR))
    assert missed.exit_status is ExitStatus.TIMEOUT and not missed.success
    hit = run_episode(sc, base, seed=0, detector=TooNear(sc, NEAR))
    assert hit.exit_status is ExitStatus.CONTACT and hit.success, hit.table()
    info = hit.pad_estimate
    # in the frame the vehicle flies in: its held estimate (300 Hz) lags the truth by a few ms
    assert info["error_normal_m"] == pytest.approx(NEAR, abs=1e-3)
    assert info["aim_depth_m"] == pytest.approx(base.touchdown_depth_min)
    # an exact estimate: the path crosses the pad plane before the planned touchdown, shifted
    # up the slope so that it crosses at the centre (unshifted, 2 m/s x 28 ms = 5.6 cm short)
    exact = run_episode(sc, base, seed=0, detector=TooNear(sc, 0.0))
    assert exact.success, exact.table()
    assert abs(exact.interception_error["upslope"]) < 0.01
