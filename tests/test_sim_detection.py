"""Tag rendering and the two detection modes of the simulator."""

from __future__ import annotations

import math

import numpy as np
import pupil_apriltags
import pytest
from scipy.spatial.transform import Rotation

from avp_opt.errors import ScenarioError
from avp_opt.scenario import Camera, Scenario, Target
from avp_opt.sim.apriltag_detector import RenderedDetector
from avp_opt.sim.camera import PinholeCamera
from avp_opt.sim.detection import (
    DEFAULT_ERROR_MODEL,
    MODES,
    AnalyticDetector,
    ErrorModel,
    calibration_samples,
    fit_error_model,
    make_detector,
    pooled_spreads,
    visible_tag_corners,
)
from avp_opt.sim.tag_render import (
    BACKGROUND_LEVEL,
    BLACK_LEVEL,
    WHITE_LEVEL,
    motion_blur_kernel,
    render_frame,
    tag_bitmap,
    tag_corners_world,
)
from benchmarks import detection as detection_bench

CAM = PinholeCamera.from_scenario(Camera())


def _scenario(incl: float = 90.0, azimuth: float = 0.0) -> Scenario:
    return Scenario(
        target=Target(position=(3.5, 0.0, 1.5), inclination_deg=incl, azimuth_deg=azimuth)
    )


def _yaw(psi: float) -> np.ndarray:
    return Rotation.from_rotvec([0.0, 0.0, psi]).as_matrix()


def _facing(
    sc: Scenario, d: float, extra: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Body level, yaw = azimuth, at distance d from the pad centre along the approach."""
    R = _yaw(math.radians(sc.target.azimuth_deg))
    if extra is not None:
        R = R @ Rotation.from_rotvec(extra).as_matrix()
    return np.asarray(sc.target.position) - d * sc.pad.approach, R


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(
        math.acos(float(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))
    )


# -- the bitmap and the pose convention of pupil-apriltags ----------------------------------------
def test_bitmap_is_tag36h11_and_fixes_the_detector_conventions() -> None:
    """The flat bitmap, upright in an image: the detector decodes id 0, returns the corners
    top-right, top-left, bottom-left, bottom-right, uses continuous pixel coordinates (pixel
    centres at half-integers), and its tag frame has x to the left, y up, z into the tag."""
    img = np.full((300, 300), 255, np.uint8)
    img[70:230, 70:230] = tag_bitmap(0, 20)
    det = pupil_apriltags.Detector(families="tag36h11", quad_decimate=1.0)
    (found,) = det.detect(img, True, (500.0, 500.0, 150.0, 150.0), 0.3)
    assert found.tag_id == 0
    expected = [[230, 70], [70, 70], [70, 230], [230, 230]]  # TR, TL, BL, BR, edges at 70, 230
    np.testing.assert_allclose(found.corners, expected, atol=0.3)
    np.testing.assert_allclose(found.pose_R, np.diag([-1.0, -1.0, 1.0]), atol=0.02)
    assert found.pose_t.ravel()[2] == pytest.approx(0.3 * 500 / 160, rel=0.01)


def test_bad_tag_arguments_are_scenario_errors() -> None:
    with pytest.raises(ScenarioError):
        tag_bitmap(587)
    sc = _scenario()
    x, R = _facing(sc, 2.0)
    s = np.asarray(sc.target.position)
    with pytest.raises(ScenarioError, match="rng"):
        render_frame(CAM, s, sc.pad, 0.3, x, R, noise_std=2.0)
    with pytest.raises(ScenarioError, match="pad_scale"):
        render_frame(CAM, s, sc.pad, 0.3, x, R, noise_std=0.0, pad_scale=1.1)


# -- rendering ------------------------------------------------------------------------------------
def _darkness_centroid_expected(
    cam: PinholeCamera, sc: Scenario, x: np.ndarray, R: np.ndarray, bits: np.ndarray
) -> np.ndarray:
    """Area centroid of the black cells in the image, by projecting fine sub-cells one by one
    (independent of the homography and of cv2.warpPerspective). Bitmap columns run along -l,
    rows along -u, the top-left corner at s + h (l + u)."""
    s, size, n_sub = np.asarray(sc.target.position), sc.target.size, 6
    rows, cols = np.nonzero(bits)
    a = np.arange(n_sub) / n_sub
    shape = (rows.size, n_sub, n_sub)
    c0 = np.broadcast_to(cols[:, None, None] + a[None, :, None], shape).ravel()
    r0 = np.broadcast_to(rows[:, None, None] + a[None, None, :], shape).ravel()
    h = 1.0 / n_sub
    quads = []
    for dc, dr in ((0, 0), (h, 0), (h, h), (0, h)):
        bc, br = (c0 + dc) / 8.0 - 0.5, (r0 + dr) / 8.0 - 0.5
        world = s + size * (-bc[:, None] * sc.pad.lateral - br[:, None] * sc.pad.upslope)
        quads.append(cam.project(world, x, R)[0])
    P = np.stack(quads, axis=1)  # (N, 4, 2)
    xs, ys = P[..., 0], P[..., 1]
    xn, yn = np.roll(xs, -1, axis=1), np.roll(ys, -1, axis=1)
    cross = xs * yn - xn * ys
    area = 0.5 * cross.sum(axis=1)
    cx = ((xs + xn) * cross).sum(axis=1) / (6 * area)
    cy = ((ys + yn) * cross).sum(axis=1) / (6 * area)
    return np.array([np.sum(area * cx), np.sum(area * cy)]) / np.sum(area)


def _darkness_centroid_image(img: np.ndarray, quad: np.ndarray) -> np.ndarray:
    """Centroid of (white - I) over the pixels whose centres are inside the convex quad."""
    h, w = img.shape
    jj, ii = np.meshgrid(np.arange(w) + 0.5, np.arange(h) + 0.5)
    inside = np.ones_like(jj, dtype=bool)
    e0, e1 = quad[1] - quad[0], quad[2] - quad[1]
    sign = np.sign(e0[0] * e1[1] - e0[1] * e1[0])
    for k in range(4):
        p, q = quad[k], quad[(k + 1) % 4]
        inside &= sign * ((q[0] - p[0]) * (ii - p[1]) - (q[1] - p[1]) * (jj - p[0])) > 0
    wgt = np.where(inside, (WHITE_LEVEL - img.astype(float)) / (WHITE_LEVEL - BLACK_LEVEL), 0.0)
    return np.array([np.sum(wgt * jj), np.sum(wgt * ii)]) / np.sum(wgt)


@pytest.mark.parametrize(
    ("incl", "d", "roll"), [(90.0, 1.5, 0.0), (60.0, 2.0, 0.4), (30.0, 1.2, -0.3)]
)
def test_black_cells_land_where_the_geometry_puts_them(incl: float, d: float, roll: float) -> None:
    """Upright, not mirrored, centred on s: the image's darkness centroid equals the projected
    area centroid of the bitmap's black cells (and not of a rotated or mirrored bitmap)."""
    sc = _scenario(incl)
    x, R = _facing(sc, d, np.array([roll, 0.05, -0.04]))
    s = np.asarray(sc.target.position)
    img = render_frame(CAM, s, sc.pad, sc.target.size, x, R, noise_std=0.0)
    quad = CAM.project(tag_corners_world(s, sc.pad, 1.25 * sc.target.size), x, R)[0]
    got = _darkness_centroid_image(img, quad)
    bits = tag_bitmap(0, 1) < 128
    want = _darkness_centroid_expected(CAM, sc, x, R, bits)
    assert np.linalg.norm(got - want) < 0.02
    for wrong in (np.rot90(bits), np.fliplr(bits), np.flipud(bits)):
        assert np.linalg.norm(got - _darkness_centroid_expected(CAM, sc, x, R, wrong)) > 0.5


def test_pad_behind_the_camera_renders_background_only() -> None:
    sc = _scenario(90.0)
    s = np.asarray(sc.target.position)
    # Camera 0.1 m in front of the pad centre looking along the pad: half of it is behind.
    x = s + 0.1 * sc.pad.normal
    R = _yaw(math.pi / 2)
    assert np.all(CAM.project(tag_corners_world(s, sc.pad, 0.48), x, R)[1] < 0.3)
    img = render_frame(CAM, s, sc.pad, 0.3, x, R, noise_std=0.0)
    assert np.all(img == BACKGROUND_LEVEL)
    img = render_frame(
        CAM, s, sc.pad, 0.3, *_facing(sc, 3.0, np.array([0, 0, math.pi])), noise_std=0
    )
    assert np.all(img == BACKGROUND_LEVEL)


def test_motion_blur_kernel_follows_the_image_motion() -> None:
    L = 5.0 * 0.004 * CAM.fx  # yaw rate 5 rad/s, 4 ms
    k = motion_blur_kernel(CAM, np.array([0.0, 0.0, 5.0]), 0.004)
    assert k is not None and k.sum() == pytest.approx(1.0, abs=1e-6)
    yy, xx = np.mgrid[: k.shape[0], : k.shape[1]] - (k.shape[0] // 2)
    var_x, var_y = float(np.sum(k * xx**2)), float(np.sum(k * yy**2))
    assert math.sqrt(12 * var_x) == pytest.approx(L, rel=0.1) and var_y < 0.3
    k = motion_blur_kernel(CAM, np.array([0.0, -5.0, 0.0]), 0.004)  # pitch: vertical
    assert k is not None
    assert float(np.sum(k * yy**2)) == pytest.approx(var_x, rel=0.05) and np.sum(k * xx**2) < 0.3
    assert motion_blur_kernel(CAM, np.array([30.0, 0.0, 0.0]), 0.004) is None  # optical axis
    # The blurred frame's vertical edges spread over about L px; horizontal ones stay sharp.
    sc = _scenario()
    x, R = _facing(sc, 1.5)
    s = np.asarray(sc.target.position)
    sharp = render_frame(CAM, s, sc.pad, 0.3, x, R, noise_std=0.0, blur=False).astype(float)
    blurred = render_frame(
        CAM, s, sc.pad, 0.3, x, R, omega=np.array([0.0, 0.0, 5.0]), noise_std=0.0
    ).astype(float)
    gx_s = np.abs(np.diff(sharp, axis=1)).max()
    gx_b = np.abs(np.diff(blurred, axis=1)).max()
    assert gx_b < 0.25 * gx_s
    assert np.abs(np.diff(blurred, axis=0)).max() > 0.8 * np.abs(np.diff(sharp, axis=0)).max()


# -- rendered detection ---------------------------------------------------------------------------
@pytest.mark.parametrize("incl", [90.0, 60.0, 30.0])
def test_rendered_detection_is_accurate_at_short_range(incl: float) -> None:
    sc = _scenario(incl, azimuth=25.0)
    det = RenderedDetector(sc, 0, noise_std=0.0, blur=False)
    s = np.asarray(sc.target.position)
    rng = np.random.default_rng(11)
    for d in (1.0, 1.5, 2.0):
        x, R = _facing(sc, d, rng.normal(0.0, 0.05, 3))
        x = x + rng.normal(0.0, 0.05, 3)
        img = det.render(x, R, np.zeros(3))
        found = det.detect(img)
        assert found is not None
        # Pose convention: the tag axes (x, y, z) are (l, u, -n) in the world.
        R_wc, _ = CAM.pose_world(x, R)
        axes = R_wc @ found.pose_R
        for k, ref in enumerate((sc.pad.lateral, sc.pad.upslope, -sc.pad.normal)):
            assert _angle_deg(axes[:, k], ref) < 2.0
        obs = det.observe(0.0, x, R, np.zeros(3))
        assert obs is not None and obs.mode == "rendered"
        assert np.linalg.norm(obs.position - s) < 5e-3
        assert _angle_deg(obs.normal, sc.pad.normal) < 2.0
        assert obs.distance == pytest.approx(np.linalg.norm(s - x))
        # Upright, not mirrored: the detector's corners are the projections in the documented
        # order (top-right, top-left, bottom-left, bottom-right of the bitmap), and its centre
        # is the projection of s.
        corners = visible_tag_corners(CAM, sc.target, sc.pad, x, R)
        assert corners is not None and obs.corners_px is not None
        np.testing.assert_allclose(obs.corners_px, corners, atol=0.5)
        np.testing.assert_allclose(found.center, CAM.project(s[None], x, R)[0][0], atol=0.3)
        assert obs.decision_margin > 50.0


def test_rendered_detection_with_noise_and_blur_at_the_paper_ranges() -> None:
    sc = _scenario(90.0)
    det = RenderedDetector(sc, 1)
    s = np.asarray(sc.target.position)
    for d, tol in ((1.5, 0.01), (3.5, 0.05), (7.5, 0.3)):
        x, R = _facing(sc, d)
        obs = det.observe(0.0, x, R, np.array([0.0, 0.5, 1.0]))
        assert obs is not None
        assert np.linalg.norm(obs.position - s) < tol


@pytest.mark.parametrize("mode", MODES)
def test_estimate_error_propagates_into_the_pad_estimate(mode: str) -> None:
    sc = _scenario(60.0)
    x, R = _facing(sc, 2.0, np.array([0.02, -0.03, 0.05]))
    omega = np.array([0.1, 0.2, -0.1])
    delta = np.array([0.12, -0.07, 0.05])
    ref = make_detector(sc, mode, 4).observe(0.0, x, R, omega)
    moved = make_detector(sc, mode, 4).observe(0.0, x, R, omega, x + delta, R)
    assert ref is not None and moved is not None
    np.testing.assert_allclose(moved.position - ref.position, delta, atol=1e-9)
    np.testing.assert_allclose(moved.normal, ref.normal, atol=1e-12)
    assert moved.distance == ref.distance  # the true distance
    # An attitude error turns the estimate about the camera centre (offset zero here).
    turn = Rotation.from_rotvec([0.0, 0.0, 0.1]).as_matrix()
    turned = make_detector(sc, mode, 4).observe(0.0, x, R, omega, x, turn @ R)
    assert turned is not None
    np.testing.assert_allclose(turned.position - x, turn @ (ref.position - x), atol=1e-9)
    np.testing.assert_allclose(turned.normal, turn @ ref.normal, atol=1e-9)


def test_analytic_mode_without_error_is_the_truth() -> None:
    sc = _scenario(30.0, azimuth=-40.0).replace(camera=Camera(tilt_deg=15.0, offset=(0.05, 0, 0)))
    zero = ErrorModel(0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    det = AnalyticDetector(sc, 0, zero)
    x, R = _facing(sc, 2.5, np.array([0.0, -0.2, 0.0]))  # nose up, against the tilt
    obs = det.observe(0.3, x, R, np.zeros(3))
    assert obs is not None and obs.mode == "analytic" and math.isnan(obs.decision_margin)
    np.testing.assert_allclose(obs.position, sc.target.position, atol=1e-12)
    np.testing.assert_allclose(obs.normal, sc.pad.normal, atol=1e-12)
    assert obs.t == 0.3


@pytest.mark.parametrize("mode", MODES)
def test_invisible_tags_give_no_observation(mode: str) -> None:
    sc = _scenario(90.0)
    det = make_detector(sc, mode, 0)
    cases = {
        "behind": _facing(sc, 3.0, np.array([0.0, 0.0, math.pi])),
        "outside": _facing(sc, 3.0, np.array([0.0, 0.0, math.radians(50.0)])),
        "cut by the border": _facing(sc, 3.0, np.array([0.0, 0.0, math.radians(34.0)])),
        "too small": _facing(sc, 20.0),  # 0.3 m at 20 m: 6.9 px < 8 px
    }
    for name, (x, R) in cases.items():
        assert det.observe(0.0, x, R, np.zeros(3)) is None, name
    assert det.observe(0.0, *_facing(sc, 3.0, np.array([0, 0, 0.3])), np.zeros(3)) is not None


def test_keep_frames_stores_every_frame() -> None:
    sc = _scenario(90.0)
    det = RenderedDetector(sc, 0, keep_frames=True)
    assert det.threshold_tuned  # the C struct layout of the installed library was recognised
    det.observe(0.0, *_facing(sc, 2.0), np.zeros(3))
    det.observe(0.1, *_facing(sc, 2.0, np.array([0.0, 0.0, math.pi])), np.zeros(3))
    assert [f[0] for f in det.frames] == [0.0, 0.1]
    (_, img0, c0), (_, img1, c1) = det.frames
    assert img0.shape == (480, 640) and img0.dtype == np.uint8
    assert c0 is not None and c0.shape == (4, 2) and c1 is None
    assert abs(float(img1.mean()) - BACKGROUND_LEVEL) < 0.5


@pytest.mark.parametrize("mode", MODES)
def test_same_seed_same_observations(mode: str) -> None:
    sc = _scenario(60.0)

    def run(seed: int) -> list[np.ndarray]:
        det = make_detector(sc, mode, seed)
        out = []
        for k, d in enumerate((1.5, 3.0, 5.0)):
            obs = det.observe(0.1 * k, *_facing(sc, d), np.array([0.0, 1.0, 0.5]))
            assert obs is not None
            out.append(np.concatenate([obs.position, obs.normal]))
        return out

    a, b, c = run(5), run(5), run(6)
    for u, v in zip(a, b, strict=True):
        np.testing.assert_array_equal(u, v)
    assert any(not np.array_equal(u, w) for u, w in zip(a, c, strict=True))


def test_make_detector_rejects_unknown_modes() -> None:
    assert isinstance(make_detector(_scenario(), "analytic"), AnalyticDetector)
    with pytest.raises(ScenarioError, match="rendered, analytic"):
        make_detector(_scenario(), "magic")


# -- the error model ------------------------------------------------------------------------------
def test_analytic_spread_follows_the_error_model() -> None:
    model = DEFAULT_ERROR_MODEL
    cells = calibration_samples(
        _scenario(), (2.0, 6.0), (60.0,), 600, seed=2, mode="analytic", error_model=model
    )
    previous = None
    for cell in cells:
        ax, lat, tilt = pooled_spreads([cell])
        d = cell.distance
        assert ax == pytest.approx(model.axial_std(d), rel=0.12)
        assert lat == pytest.approx(model.lateral_std(d), rel=0.12)
        assert tilt == pytest.approx(model.angle_std(d), rel=0.12)
        assert abs(float(cell.axial.mean())) < 4 * model.axial_std(d) / math.sqrt(600)
        assert abs(np.corrcoef(cell.lateral.T)[0, 1]) < 0.15  # independent lateral components
        if previous is not None:
            assert ax > 2 * previous[0] and lat > 2 * previous[1] and tilt > 1.5 * previous[2]
        previous = (ax, lat, tilt)


def test_default_error_model_matches_a_fresh_calibration() -> None:
    """A small calibration (other seed) agrees with DEFAULT_ERROR_MODEL within a factor 2.5 at
    3.5 m and at 7.5 m, the largest distance detectable at all three inclinations."""
    cells = calibration_samples(Scenario(), (3.5, 7.5), (90.0, 60.0, 30.0), 12, seed=3)
    fitted = fit_error_model(cells)
    m = DEFAULT_ERROR_MODEL
    for d in (3.5, 7.5):
        group = [c for c in cells if c.distance == d]
        assert all(c.detection_rate >= 0.75 for c in group)
        measured = pooled_spreads(group)
        model = (m.axial_std(d), m.lateral_std(d), m.angle_std(d))
        refit = (fitted.axial_std(d), fitted.lateral_std(d), fitted.angle_std(d))
        for got, ref, new in zip(measured, model, refit, strict=True):
            assert 1 / 2.5 < got / ref < 2.5
            assert 1 / 2.5 < new / ref < 2.5


def test_error_model_rejects_negative_coefficients() -> None:
    with pytest.raises(ScenarioError):
        ErrorModel(-1.0, 0.0, 0.0, 0.0, 0.0, 0.0)


# -- the benchmark --------------------------------------------------------------------------------
def test_benchmark_quick(capsys: pytest.CaptureFixture[str]) -> None:
    assert detection_bench.main(["--quick"]) == 0
    out = capsys.readouterr().out
    assert "render + detection" in out and "calibrate_error_model(" in out
    lines = [ln.split() for ln in out.splitlines() if ln[:5].strip() in ("90", "60", "30")]
    assert len(lines) == 9
    for parts in lines:
        assert float(parts[3]) >= 0.8  # rendered detection rate
    wall = {float(p[1]): float(p[4]) for p in lines if p[0] == "90"}
    assert wall[1.5] < wall[3.5] < wall[7.5] and wall[1.5] < 5.0


def test_apriltag_detector_is_freed_before_its_families() -> None:
    """pupil-apriltags frees the tag families first and the detector then reads them (a heap
    corruption that aborted our suite); our subclass frees the detector first, exactly once."""
    from avp_opt.sim.apriltag_detector import _Detector

    calls: list[tuple[str, object]] = []

    class FakeLibc:
        def __getattr__(self, name: str):
            def fn(arg: object) -> None:
                calls.append((name, arg))

            return fn

    det = _Detector.__new__(_Detector)
    det.libc = FakeLibc()
    det.tag_detector_ptr = "detector"
    det.tag_families = {"tag36h11": "family"}
    det.__del__()
    assert calls == [("apriltag_detector_destroy", "detector"), ("tag36h11_destroy", "family")]
    det.__del__()  # nothing left to free
    assert len(calls) == 2
    # and a real one is created and freed without error
    real = _Detector(families="tag36h11", nthreads=1)
    real.__del__()
    assert real.tag_detector_ptr is None
