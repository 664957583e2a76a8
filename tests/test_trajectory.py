"""Trajectory evaluation against numpy's own polynomial derivative and evaluation."""

import numpy as np
import pytest
from numpy.polynomial import polynomial as npoly

from avp_opt.trajectory import Trajectory


def test_evaluate_matches_numpy_polyder_polyval_at_every_order() -> None:
    rng = np.random.default_rng(0)
    coeffs = rng.normal(size=(3, 4, 10))
    traj = Trajectory(np.array([0.5, 0.7, 0.3]), coeffs, t0=0.2)
    t = np.linspace(0.0, 2.0, 57)  # inside and on both sides of [t0, t_f] (extrapolation)
    b = traj.breaks
    seg = np.clip(np.searchsorted(b, t, side="right") - 1, 0, 2)
    local = t - b[seg]
    for order in range(12):
        ref = np.array(
            [
                [npoly.polyval(local[i], npoly.polyder(coeffs[seg[i], a], order)) for a in range(4)]
                for i in range(t.size)
            ]
        )
        np.testing.assert_allclose(traj.evaluate(t, order), ref, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(traj.evaluate(float(t[7]), order), ref[7], rtol=1e-12)
    with pytest.raises(ValueError):
        traj.evaluate(0.3, -1)
