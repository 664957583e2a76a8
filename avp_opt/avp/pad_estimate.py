"""From a tag observation to the planner's target (the pad estimate used when replanning)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from ..scenario import Target

__all__ = ["target_from_observation"]


def target_from_observation(position: np.ndarray, normal: np.ndarray, prior: Target) -> Target:
    """The :class:`~avp_opt.scenario.Target` with the observed centre and the inclination and
    azimuth of the observed outward normal.

    ``n = cos(theta) e3 - sin(theta) d`` (conventions.md) gives ``theta = arccos(n_z)`` and
    ``d = -n_h / |n_h|``. The inclination is clipped to the supported 0..90 deg (a noisy normal of
    a wall may point slightly down); below 0.5 deg the azimuth is undefined and the prior's is
    kept. The tag size is the prior's.
    """
    n = np.asarray(normal, float)
    n = n / np.linalg.norm(n)
    theta = math.degrees(math.acos(float(np.clip(n[2], -1.0, 1.0))))
    theta = min(max(theta, 0.0), 90.0)
    if theta < 0.5:
        azimuth = prior.azimuth_deg
    else:
        azimuth = math.degrees(math.atan2(-n[1], -n[0]))
        # keep the branch of the prior so that the touchdown yaw does not jump by 360 deg
        azimuth = prior.azimuth_deg + math.remainder(azimuth - prior.azimuth_deg, 360.0)
    return dataclasses.replace(
        prior,
        position=tuple(float(v) for v in position),  # type: ignore[arg-type]
        inclination_deg=theta,
        azimuth_deg=azimuth,
    )
