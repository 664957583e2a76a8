"""Symbolic CasADi models: the single source of the vehicle's and the camera's physics.

* :mod:`.flatness` -- flat outputs to rotation, thrust, thrust rate, body rates, angular
  acceleration and moments (paper eqs. "thrust", "b3", "R_des", "w12b12 def", "moment det").
* :mod:`.fov` -- the camera's field-of-view cone (eq. "fov nonlinear") and its first-order
  expansion (eq. "FoV linear").
* :func:`evaluate_many` -- evaluate any of them on many samples in one mapped call.
"""

from .evaluate import evaluate_many
from .flatness import (
    body_rate_function,
    flatness_function,
    rotation_function,
    thrust_function,
)
from .fov import (
    fov_function,
    fov_hessian_function,
    fov_linearization_function,
    fov_margin_function,
    fov_margin_of_rotation,
    fov_rotation_function,
)

__all__ = [
    "evaluate_many",
    "body_rate_function",
    "flatness_function",
    "rotation_function",
    "thrust_function",
    "fov_function",
    "fov_margin_function",
    "fov_margin_of_rotation",
    "fov_rotation_function",
    "fov_hessian_function",
    "fov_linearization_function",
]
