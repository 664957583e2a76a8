"""The pinhole camera of the simulator: intrinsics from the FoV, extrinsics from the tilt."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from avp_opt.errors import ScenarioError
from avp_opt.scenario import Camera
from avp_opt.sim.camera import PinholeCamera, camera_axis_body

RNG = np.random.default_rng(7)


def _random_pose() -> tuple[np.ndarray, np.ndarray]:
    return RNG.normal(0.0, 2.0, 3), Rotation.random(random_state=RNG).as_matrix()


def test_focal_length_from_horizontal_fov() -> None:
    cam = PinholeCamera.from_scenario(Camera(fov_deg=70.0, resolution=(640, 480)))
    assert cam.fx == cam.fy == pytest.approx(320.0 / math.tan(math.radians(35.0)))
    assert (cam.cx, cam.cy) == (320.0, 240.0)
    np.testing.assert_array_equal(cam.K, [[cam.fx, 0, 320], [0, cam.fy, 240], [0, 0, 1]])


@pytest.mark.parametrize("tilt_deg", [0.0, 20.0, -10.0])
def test_optical_axis_projects_to_principal_point(tilt_deg: float) -> None:
    cam = PinholeCamera.from_scenario(Camera(tilt_deg=tilt_deg, offset=(0.05, -0.02, 0.03)))
    np.testing.assert_allclose(cam.R_body_cam[:, 2], camera_axis_body(math.radians(tilt_deg)))
    for _ in range(5):
        x, R = _random_pose()
        centre = x + R @ cam.offset
        pts = centre + np.outer([0.5, 2.0, 10.0], R @ camera_axis_body(cam.tilt))
        uv, depth = cam.project(pts, x, R)
        np.testing.assert_allclose(uv, np.tile([cam.cx, cam.cy], (3, 1)), atol=1e-9)
        np.testing.assert_allclose(depth, [0.5, 2.0, 10.0], atol=1e-12)


def test_horizontal_fov_edge_projects_to_image_border() -> None:
    cam = PinholeCamera.from_scenario(Camera(fov_deg=70.0))
    half = math.radians(35.0)
    x, R = np.zeros(3), np.eye(3)
    # Left of the body (+y) is the image's left (u = 0); right (-y) is u = w.
    left = np.array([[math.cos(half), math.sin(half), 0.0]]) * 3.0
    right = np.array([[math.cos(half), -math.sin(half), 0.0]]) * 3.0
    up = np.array([[math.cos(half), 0.0, math.sin(half)]]) * 3.0
    assert cam.project(left, x, R)[0][0] == pytest.approx([0.0, 240.0])
    assert cam.project(right, x, R)[0][0] == pytest.approx([640.0, 240.0])
    # The circular cone r/h = tan(fov/2) is inscribed horizontally: straight up it leaves the image.
    v_up = cam.project(up, x, R)[0][0, 1]
    assert v_up == pytest.approx(240.0 - 320.0) and v_up < 0.0


def test_tilt_down_centres_a_point_below_the_body_axis() -> None:
    beta = math.radians(20.0)
    cam = PinholeCamera.from_scenario(Camera(tilt_deg=20.0))
    x, R = np.zeros(3), np.eye(3)
    below = np.array([[math.cos(beta), 0.0, -math.sin(beta)]]) * 4.0
    ahead = np.array([[4.0, 0.0, 0.0]])
    assert cam.project(below, x, R)[0][0] == pytest.approx([320.0, 240.0])
    uv_ahead = cam.project(ahead, x, R)[0][0]
    # The body x-axis is above the tilted optical axis: above the centre (v smaller).
    assert uv_ahead[0] == pytest.approx(320.0)
    assert uv_ahead[1] == pytest.approx(240.0 - cam.fy * math.tan(beta))


def test_projection_matches_independent_construction() -> None:
    """Camera frame from scipy rotations (FLU body to OpenCV camera, then a pitch by the tilt)
    and projection by cv2.projectPoints."""
    for tilt_deg in (0.0, 15.0, 40.0):
        cam = PinholeCamera.from_scenario(
            Camera(tilt_deg=tilt_deg, offset=(0.1, 0.02, -0.03), resolution=(800, 600))
        )
        flu_to_cv = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])  # columns
        pitch_down = Rotation.from_rotvec([0.0, math.radians(tilt_deg), 0.0]).as_matrix()
        R_bc = pitch_down @ flu_to_cv
        np.testing.assert_allclose(cam.R_body_cam, R_bc, atol=1e-12)
        assert np.linalg.det(cam.R_body_cam) == pytest.approx(1.0)
        for _ in range(3):
            x, R = _random_pose()
            R_wc, p_c = cam.pose_world(x, R)
            np.testing.assert_allclose(R_wc, R @ R_bc, atol=1e-12)
            np.testing.assert_allclose(p_c, x + R @ np.array([0.1, 0.02, -0.03]), atol=1e-12)
            dirs = RNG.normal(0.0, 0.3, (20, 3)) + np.array([0.0, 0.0, 1.0])
            pts = p_c + (R_wc @ (dirs * RNG.uniform(0.5, 8.0, (20, 1))).T).T
            uv, depth = cam.project(pts, x, R)
            rvec, _ = cv2.Rodrigues(R_wc.T)
            tvec = -R_wc.T @ p_c
            ref, _ = cv2.projectPoints(pts, rvec, tvec, cam.K, np.zeros(5))
            np.testing.assert_allclose(uv, ref.reshape(-1, 2), atol=1e-6)
            np.testing.assert_allclose(depth, ((pts - p_c) @ R_wc)[:, 2], atol=1e-12)


def test_points_behind_have_no_pixel() -> None:
    cam = PinholeCamera.from_scenario(Camera())
    uv, depth = cam.project(np.array([[-1.0, 0.0, 0.0], [2.0, 0.1, 0.0]]), np.zeros(3), np.eye(3))
    assert depth[0] < 0 and np.all(np.isnan(uv[0])) and np.all(np.isfinite(uv[1]))
    assert cam.in_image(uv).tolist() == [False, True]


@pytest.mark.parametrize(
    "camera", [Camera(fov_deg=0.0), Camera(fov_deg=180.0), Camera(resolution=(0, 480))]
)
def test_bad_camera_is_a_scenario_error(camera: Camera) -> None:
    with pytest.raises(ScenarioError):
        PinholeCamera.from_scenario(camera)
