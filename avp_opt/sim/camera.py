"""Pinhole model of the front camera (conventions.md, "Front camera").

Frames. The camera frame follows OpenCV: ``x`` to the right of the image, ``y`` down, ``z`` along
the optical axis. In the body frame (x forward, y left, z up) the optical axis is
``c_B = (cos beta, 0, -sin beta)`` for a downward tilt ``beta``; the image's right is ``-b2``, so

    R_body_cam = [x_c | y_c | z_c] = [(0, -1, 0) | (-sin beta, 0, -cos beta) | c_B].

A body pose ``(x, R)`` (``R`` body to world) places the camera centre at ``x + R offset`` with the
orientation ``R_world_cam = R R_body_cam``.

Image coordinates are continuous: the image spans ``[0, width] x [0, height]`` and the centre of
pixel ``(col j, row i)`` sits at ``(j + 0.5, i + 0.5)``. The principal point is the image centre,
``(cx, cy) = (width/2, height/2)``.

Focal length. The scenario's ``fov_deg`` is the *full* field of view; we take it as the
*horizontal* one, ``f = (width/2) / tan(fov/2)`` with square pixels (``fx = fy``). The planner's
FoV cone is circular with ``r/h = tan(fov/2)`` (eq. "fov nonlinear"), so that cone is inscribed in
the image horizontally: a direction on the cone's boundary projects to the left or right image
edge at mid-height, and outside the image vertically (a 4:3 image sees less than the cone above
and below the axis, more in the corners).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import ScenarioError
from ..scenario import Camera

__all__ = ["PinholeCamera", "camera_axis_body"]


def camera_axis_body(tilt: float) -> np.ndarray:
    """Optical axis ``c_B = (cos beta, 0, -sin beta)`` in the body frame for a downward tilt
    ``beta`` (rad)."""
    return np.array([math.cos(tilt), 0.0, -math.sin(tilt)])


@dataclass(frozen=True, eq=False)
class PinholeCamera:
    """An ideal pinhole camera rigidly mounted on the body.

    Attributes
    ----------
    width, height : int
        Image size, px.
    fx, fy : float
        Focal lengths, px (equal for the scenario's square pixels).
    cx, cy : float
        Principal point, px, in the continuous convention of the module docstring.
    tilt : float
        Downward tilt ``beta`` of the optical axis, rad.
    offset : numpy.ndarray
        Camera centre in the body frame, m, shape (3,) (stored read-only).

    Instances compare by identity (``eq=False``): the array field has no useful ``==``.
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float
    tilt: float = 0.0
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        if self.width <= 0 or self.height <= 0:
            raise ScenarioError(
                f"camera resolution must be positive, got {self.width}x{self.height}"
            )
        if not (self.fx > 0.0 and self.fy > 0.0):
            raise ScenarioError(f"focal lengths must be positive, got fx={self.fx}, fy={self.fy}")
        off = np.array(self.offset, dtype=float).reshape(3)
        off.setflags(write=False)
        object.__setattr__(self, "offset", off)
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))
        for name in ("fx", "fy", "cx", "cy", "tilt"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @classmethod
    def from_scenario(cls, camera: Camera) -> PinholeCamera:
        """The pinhole model of a scenario's :class:`~avp_opt.scenario.Camera`.

        ``fov_deg`` is taken as the horizontal full FoV: ``f = (w/2) / tan(fov/2)`` px, so the
        planner's circular cone ``r/h = tan(fov/2)`` is inscribed in the image horizontally (see
        the module docstring). The principal point is the image centre.

        Raises
        ------
        ScenarioError
            FoV outside (0, 180) deg or a non-positive resolution.
        """
        if not 0.0 < camera.fov_deg < 180.0:
            raise ScenarioError(f"camera.fov_deg must be in (0, 180), got {camera.fov_deg}")
        w, h = int(camera.resolution[0]), int(camera.resolution[1])
        if w <= 0 or h <= 0:
            raise ScenarioError(f"camera.resolution must be positive, got {camera.resolution}")
        f = 0.5 * w / math.tan(0.5 * math.radians(camera.fov_deg))
        return cls(
            width=w,
            height=h,
            fx=f,
            fy=f,
            cx=0.5 * w,
            cy=0.5 * h,
            tilt=math.radians(camera.tilt_deg),
            offset=np.asarray(camera.offset, dtype=float),
        )

    # -- intrinsics ----------------------------------------------------------------------------
    @property
    def K(self) -> np.ndarray:
        """Intrinsic matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``, px."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def params(self) -> tuple[float, float, float, float]:
        """``(fx, fy, cx, cy)``, px."""
        return (self.fx, self.fy, self.cx, self.cy)

    # -- extrinsics ----------------------------------------------------------------------------
    @property
    def R_body_cam(self) -> np.ndarray:
        """Rotation camera to body: columns are the camera's ``x`` (right), ``y`` (down) and
        ``z`` (optical axis ``c_B``) in the body frame."""
        sb, cb = math.sin(self.tilt), math.cos(self.tilt)
        return np.array(
            [
                [0.0, -sb, cb],
                [-1.0, 0.0, 0.0],
                [0.0, -cb, -sb],
            ]
        )

    def pose_world(self, x: np.ndarray, R: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Camera pose for the body pose ``(x, R)``.

        Parameters
        ----------
        x : numpy.ndarray
            Body position in the world, m, shape (3,).
        R : numpy.ndarray
            Body to world rotation, shape (3, 3).

        Returns
        -------
        R_world_cam : numpy.ndarray
            Camera to world rotation ``R R_body_cam``, shape (3, 3).
        p_cam_world : numpy.ndarray
            Camera centre in the world ``x + R offset``, m, shape (3,).
        """
        R = np.asarray(R, dtype=float).reshape(3, 3)
        x = np.asarray(x, dtype=float).reshape(3)
        return R @ self.R_body_cam, x + R @ self.offset

    # -- projection ----------------------------------------------------------------------------
    def project_camera(self, points_cam: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Project points given in the camera frame.

        Parameters
        ----------
        points_cam : numpy.ndarray
            Points in the camera frame, m, shape (N, 3).

        Returns
        -------
        uv : numpy.ndarray
            Image coordinates, px, shape (N, 2); NaN for points with depth <= 0.
        depth : numpy.ndarray
            Depth ``z`` along the optical axis, m, shape (N,).
        """
        P = np.asarray(points_cam, dtype=float).reshape(-1, 3)
        z = P[:, 2]
        uv = np.full((P.shape[0], 2), np.nan)
        ok = z > 0.0
        uv[ok, 0] = self.fx * P[ok, 0] / z[ok] + self.cx
        uv[ok, 1] = self.fy * P[ok, 1] / z[ok] + self.cy
        return uv, z.copy()

    def to_camera(self, points_world: np.ndarray, x: np.ndarray, R: np.ndarray) -> np.ndarray:
        """World points (m, shape (N, 3)) in the camera frame of the body pose ``(x, R)``."""
        R_wc, p_c = self.pose_world(x, R)
        P = np.asarray(points_world, dtype=float).reshape(-1, 3)
        return np.asarray((P - p_c) @ R_wc)

    def project(
        self, points_world: np.ndarray, x: np.ndarray, R: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Project world points seen from the body pose ``(x, R)``.

        Parameters
        ----------
        points_world : numpy.ndarray
            Points in the world frame, m, shape (N, 3).
        x : numpy.ndarray
            Body position, m, shape (3,).
        R : numpy.ndarray
            Body to world rotation, shape (3, 3).

        Returns
        -------
        uv : numpy.ndarray
            Image coordinates, px, shape (N, 2); NaN for points with depth <= 0.
        depth : numpy.ndarray
            Depth along the optical axis, m, shape (N,).
        """
        return self.project_camera(self.to_camera(points_world, x, R))

    def in_image(self, uv: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """Which image points (px, shape (N, 2)) lie inside the image shrunk by ``margin`` px;
        NaN points are outside."""
        uv = np.asarray(uv, dtype=float).reshape(-1, 2)
        with np.errstate(invalid="ignore"):
            return np.asarray(
                (uv[:, 0] >= margin)
                & (uv[:, 0] <= self.width - margin)
                & (uv[:, 1] >= margin)
                & (uv[:, 1] <= self.height - margin)
            )
