"""Linearised field-of-view rows and their trust region (paper eqs. "FoV linear", "FoV region").

At ``n_p`` times ``t_k`` the smooth FoV margin ``h(xi)`` of :mod:`avp_opt.models.fov`, with
``xi = (x, y, z, psi, a_x, a_y, a_z)``, is expanded around the flat state ``xi0_k`` predicted by
the previous trajectory (the FoV-free solution for a first plan)::

    h(xi0_k) + grad_h(xi0_k) (xi_k - xi0_k) >= 0                       (eq. "FoV linear")

and ``xi_k`` is kept near ``xi0_k`` so that the expansion stays accurate (eq. "FoV region").

Two policies set the right-hand side (``target_k``; the paper's is 0):

* ``"strict"`` (the paper): ``h_lin >= 0`` at every point. When the previous trajectory has the
  tag out of view at a point by more than the trust region can repair (measured: by 0.3 to 1.4 m
  of margin on the paper's own 3.5 m and 7.5 m wall cases, while the vehicle pitches beyond the
  half field of view to accelerate), the QP is infeasible and the FoV is dropped altogether.
* ``"progressive"`` (default): points in view keep the paper's ``h_lin >= 0``; a point out of view
  must raise its linearised margin by ``beta`` times the most the trust region allows,
  ``target_k = min(0, h0_k + beta * sum_i |grad_i| r_i)``, so that sequential passes (and the 30 Hz
  replanning) move it into view instead of giving up. ``beta = 0.1``: measured on the 3.5 m and
  7.5 m wall cases, larger shares (0.2 to 0.5) make the coupled targets of neighbouring points
  infeasible together within a few passes, while 0.1 stays feasible for ten passes and raises the
  share of time in view from 58.5 to 60.7 % and from 61.3 to 63.7 %.

With the paper's strict policy a first plan linearised around the FoV-free optimum cannot differ
from it: that optimum satisfies every FoV row (``h_lin = h0 >= 0`` where in view) and its trust
region, so it stays optimal, or the QP is infeasible where a point is out of view. The FoV
constraint of the paper acts through replanning; the progressive policy also makes a one-shot
plan perception-aware.

The
paper bounds 2-norms (0.05 m on position, 0.2 m/s^2 on acceleration, 0.1 rad on yaw); a QP needs
linear rows, so each 2-norm ball is replaced by its *inscribed* box, half-width ``r / sqrt(3)`` per
component, which guarantees the paper's 2-norm bound (the circumscribed box would not).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..models import evaluate_many, fov_hessian_function, fov_linearization_function
from ..scenario import Scenario
from ..trajectory import Trajectory

__all__ = [
    "TRUST_POSITION",
    "TRUST_ACCELERATION",
    "TRUST_YAW",
    "PROGRESS_SHARE",
    "FovLinearization",
    "fov_times",
    "linearize_fov",
    "margin_and_gradient",
    "margin_curvature",
    "view_cone",
    "VIEWS",
    "trust_half_widths",
]

TRUST_POSITION = 0.05
"""Trust-region radius on position, m (eq. "FoV region")."""
TRUST_ACCELERATION = 0.2
"""Trust-region radius on acceleration, m/s^2 (eq. "FoV region")."""
TRUST_YAW = 0.1
"""Trust-region radius on yaw, rad (eq. "FoV region")."""


PROGRESS_SHARE = 0.1
"""``beta`` of the progressive policy: share of the trust region's best improvement demanded."""


def trust_half_widths() -> np.ndarray:
    """Box half-widths for ``xi = (x, y, z, psi, a_x, a_y, a_z)`` inside the paper's balls."""
    p = TRUST_POSITION / math.sqrt(3.0)
    a = TRUST_ACCELERATION / math.sqrt(3.0)
    return np.array([p, p, p, TRUST_YAW, a, a, a])


@dataclass(frozen=True)
class FovLinearization:
    """FoV expansion points of one plan.

    ``times`` are measured from the start of the plan being built (s); ``xi0`` (n_p, 7) the flat
    states expanded around; ``h0`` (n_p,) the margins there (m); ``grad`` (n_p, 7) the gradients;
    ``targets`` (n_p,) the right-hand sides ``h_lin >= target`` (m) set by the policy; ``ids`` the
    points' indices in the full set (row labels ``fov[id]``, ``trust_region[id]``).
    """

    times: np.ndarray
    xi0: np.ndarray
    h0: np.ndarray
    grad: np.ndarray
    targets: np.ndarray
    ids: np.ndarray

    def subset(self, ids: list[int]) -> FovLinearization:
        """The points with the given ids only."""
        idx = np.flatnonzero(np.isin(self.ids, ids))
        return FovLinearization(
            self.times[idx],
            self.xi0[idx],
            self.h0[idx],
            self.grad[idx],
            self.targets[idx],
            self.ids[idx],
        )


def fov_times(total: float, points: int) -> np.ndarray:
    """``n_p`` times spread equally over the plan, excluding its two ends (at the start the state
    is fixed, at touchdown the camera faces the pad's plane from zero distance):
    ``t_k = k T / (n_p + 1)`` for ``k = 1..n_p`` (s from the plan's start)."""
    return total * np.arange(1, points + 1) / (points + 1)


def flat_state(traj: Trajectory, t: np.ndarray) -> np.ndarray:
    """``xi = (x, y, z, psi, a_x, a_y, a_z)`` at absolute times ``t``, shape (K, 7)."""
    pos = traj.evaluate(t, 0)
    acc = traj.evaluate(t, 2)
    return np.column_stack([pos[:, :4], acc[:, :3]])


VIEWS = ("image", "cone")
"""What a planned view keeps the tag inside (:func:`view_cone`)."""


def view_cone(scenario: Scenario, view: str = "cone") -> tuple[float, float]:
    """The cone ratio ``r/h`` and the margin ``c`` (m) that a view asks of the smooth margin,
    ``h >= c``.

    ``"cone"``: the paper's cone of eq. "fov nonlinear", ``r/h = tan(fov/2)``, ``c = 0``: the
    pad *centre* inside a circular cone of the full field of view.

    ``"image"``: what the camera can detect. ``camera.fov_deg`` is the horizontal field of view
    (:class:`avp_opt.sim.camera.Camera`), so a circular cone of that angle leaves the image at
    the top and bottom of a landscape frame (640 x 480 at 70 deg: a vertical half-angle of 27.7
    deg against the cone's 35); and the detector needs the tag's four corners in the image, not
    its centre. The view is the cone inscribed in the image, ``r/h = tan(fov/2) min(W, H) / W``,
    holding the tag's bounding sphere (radius ``rho`` = half the tag's diagonal,
    ``target.size / sqrt 2``): the distance from the centre to the cone's surface,
    ``h / sqrt(1 + (r/h)^2)``, at least ``rho``, i.e. ``c = rho sqrt(1 + (r/h)^2)``. Inside it
    the tag is in the image whatever its orientation (a sufficient condition: conservative by
    the image's corners and the sphere's slack around a flat tag).
    """
    cam = scenario.camera
    ratio = math.tan(math.radians(cam.fov_deg) / 2.0)
    if view == "cone":
        return ratio, 0.0
    if view != "image":
        raise ValueError(f"view must be one of {VIEWS}, got {view!r}")
    w, h = cam.resolution
    ratio *= min(w, h) / w
    rho = scenario.target.size / math.sqrt(2.0)
    return ratio, rho * math.sqrt(1.0 + ratio**2)


def _margin_inputs(scenario: Scenario, xi: np.ndarray, view: str) -> tuple:
    """The inputs of the CasADi margin functions (:mod:`avp_opt.models.fov`) at the flat states
    ``xi`` ((K, 7)) for a ``view``: position, yaw, acceleration, pad, camera offset and tilt,
    cone ratio."""
    cam = scenario.camera
    ratio, _ = view_cone(scenario, view)
    return (
        xi[:, :3],
        xi[:, 3],
        xi[:, 4:],
        np.asarray(scenario.target.position, float),
        np.asarray(cam.offset, float),
        math.radians(cam.tilt_deg),
        ratio,
    )


def margin_and_gradient(
    scenario: Scenario, xi: np.ndarray, view: str = "cone"
) -> tuple[np.ndarray, np.ndarray]:
    """The smooth FoV margin ``h - c`` (m, shape (K,)) of eq. "fov nonlinear" for a ``view``
    (:func:`view_cone`; ``"cone"``: the paper's, ``c = 0``) at the flat states ``xi`` ((K, 7):
    x, y, z, psi, a_x, a_y, a_z) and its gradient in ``xi`` ((K, 7))."""
    _, c = view_cone(scenario, view)
    h, g = evaluate_many(fov_linearization_function(), *_margin_inputs(scenario, xi, view))
    return np.atleast_1d(h) - c, np.atleast_2d(g)


def margin_curvature(scenario: Scenario, xi: np.ndarray, view: str = "cone") -> np.ndarray:
    """The Hessian of the smooth margin in ``xi`` at the flat states ``xi`` ((K, 7) -> (K, 7,
    7), per m, rad and m/s^2 as ``xi``); ``c`` of the view is a constant and drops out."""
    _, _, H = evaluate_many(fov_hessian_function(), *_margin_inputs(scenario, xi, view))
    H = np.asarray(H, float).reshape(-1, 7, 7)
    return 0.5 * (H + np.transpose(H, (0, 2, 1)))


def linearize_fov(
    scenario: Scenario,
    previous: Trajectory,
    times: np.ndarray,
    t_start: float | None = None,
    policy: str = "progressive",
) -> FovLinearization:
    """Expand the FoV margin at ``times`` (from the new plan's start) around ``previous``, the
    new plan starting at absolute time ``t_start`` (default ``previous.t0``); ``policy`` is
    ``"progressive"`` or ``"strict"`` (module docstring)."""
    t_abs = (previous.t0 if t_start is None else t_start) + np.asarray(times, float)
    xi0 = flat_state(previous, t_abs)
    h0, grad = margin_and_gradient(scenario, xi0)
    if policy == "strict":
        targets = np.zeros_like(h0)
    elif policy == "progressive":
        best = np.abs(grad) @ trust_half_widths()
        targets = np.minimum(0.0, h0 + PROGRESS_SHARE * best)
    else:
        raise ValueError(f"unknown FoV policy {policy!r}: use 'progressive' or 'strict'")
    return FovLinearization(
        times=np.asarray(times, float),
        xi0=xi0,
        h0=h0,
        grad=grad,
        targets=targets,
        ids=np.arange(h0.size),
    )
