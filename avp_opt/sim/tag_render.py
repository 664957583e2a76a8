"""Rendering of the tag36h11 fiducial on the inclined pad, as the front camera sees it.

The scene. The tag's black square (side ``tag_size``, the :attr:`avp_opt.scenario.Target.size`)
is centred on the pad centre ``s``: the paper mounts the tag at a known offset from the pad
centre; we set that offset to zero, so the detected tag centre *is* the pad centre. Around the
black square is a white square of side ``pad_scale * tag_size`` (default 1.6, i.e. a white quiet
zone of 2.4 cells of the 8-cell black square; at least one cell is required), on a uniform
mid-grey background that fills the rest of the view.

Orientation. The tag lies in the pad plane with its in-plane axes along the pad's lateral ``l``
and up-slope ``u`` axes, printed so that a camera on the ``+n`` side, looking at the pad, sees it
upright (the bitmap's "up" is ``u``) and not mirrored. Facing the pad (looking along ``-n`` with
``u`` up) the image's right is ``-l``, hence the corners of the bitmap (top-left, top-right,
bottom-right, bottom-left) sit at ``s + h (l + u)``, ``s + h (-l + u)``, ``s + h (-l - u)``,
``s + h (l - u)`` with ``h`` the half side (:func:`tag_corners_world`).

The bitmap comes from OpenCV's aruco dictionary ``DICT_APRILTAG_36h11`` (the same codes as the
AprilTag library's tag36h11).

The image. A ``uint8`` grayscale frame: the white pad's texture is mapped by the homography of
its four projected corners (``cv2.warpPerspective``); the region of interest is supersampled
(2 to 4 times, area-averaged) and the texture resolution is matched to the projected cell size,
so that edges are anti-aliased and sub-pixel positions are rendered faithfully. Then, in this
order: motion blur from the body rate, Gaussian sensor noise, rounding and clipping to 0..255.

Motion blur. During the exposure ``T`` the camera turns by ``Omega T``; the component of the
rate perpendicular to the optical axis sweeps the image by ``|Omega_perp| T f`` px (at the
principal point) in the direction ``(-omega_y, omega_x)`` (camera-frame rate). We convolve with a
centred line kernel of that length and direction (the render is the mid-exposure pose); at the
default 4 ms and f = 457 px, 1 rad/s sweeps 1.8 px. Neglected: the roll about the optical axis (a
rotational blur), the variation of the sweep across the image, and the blur from translation,
``|v_perp| T f / depth`` px sideways plus a looming of ``v_axial T / depth`` in scale (1.8 px and
0.4 % at 1 m/s and 1 m: it matters only in the last metre of a fast approach).

Nothing behind the camera is rendered: if any pad corner has depth <= ``MIN_DEPTH`` (0.05 m) the
frame holds only the background (and noise).
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

from ..errors import ScenarioError
from ..scenario import PadFrame
from .camera import PinholeCamera
from .tag_geometry import DEFAULT_EXPOSURE_S, MIN_DEPTH, tag_corners_world

__all__ = [
    "TAG_DICTIONARY",
    "TAG_CELLS",
    "MIN_DEPTH",
    "BACKGROUND_LEVEL",
    "WHITE_LEVEL",
    "BLACK_LEVEL",
    "DEFAULT_PAD_SCALE",
    "DEFAULT_EXPOSURE_S",
    "tag_bitmap",
    "tag_corners_world",
    "pad_texture",
    "motion_blur_kernel",
    "render_frame",
]

TAG_DICTIONARY = cv2.aruco.DICT_APRILTAG_36h11
"""OpenCV's aruco dictionary of the AprilTag 36h11 family."""
TAG_CELLS = 8
"""Cells across the black square (6 data cells and a one-cell black border)."""
BACKGROUND_LEVEL = 128.0
"""Grey level of the background."""
WHITE_LEVEL = 230.0
"""Grey level of the white pad and quiet zone (below 255 so that noise is not clipped)."""
BLACK_LEVEL = 20.0
"""Grey level of the tag's black cells."""
DEFAULT_PAD_SCALE = 1.6
"""Side of the white pad over the side of the black square."""

_TEXTURE_CELL_PX = (2, 3, 4, 6, 8, 12, 16, 24, 32, 48, 64)
_SUPERSAMPLE_BUDGET = 4.0  # supersampled ROI area at most this many frames
_MAX_SUPERSAMPLE = 4


def tag_bitmap(tag_id: int = 0, cell_px: int = 1) -> np.ndarray:
    """The black square of tag36h11 ``tag_id`` upright, ``cell_px`` px per cell.

    Returns
    -------
    numpy.ndarray
        ``uint8`` image of shape ``(8 cell_px, 8 cell_px)``: 0 black, 255 white; no quiet zone.

    Raises
    ------
    ScenarioError
        ``tag_id`` outside the family (0..586) or ``cell_px < 1``.
    """
    dictionary = cv2.aruco.getPredefinedDictionary(TAG_DICTIONARY)
    n_codes = int(dictionary.bytesList.shape[0])
    if not 0 <= tag_id < n_codes:
        raise ScenarioError(f"tag id must be in 0..{n_codes - 1} for tag36h11, got {tag_id}")
    if cell_px < 1:
        raise ScenarioError(f"cell_px must be >= 1, got {cell_px}")
    img = cv2.aruco.generateImageMarker(
        dictionary, int(tag_id), TAG_CELLS * int(cell_px), borderBits=1
    )
    return np.asarray(img, dtype=np.uint8)


def _texture_layout(cell_px: int, pad_scale: float) -> tuple[int, int]:
    """``(margin, side)`` of the pad texture in px: margin of white around the black square."""
    if pad_scale < 1.25:
        raise ScenarioError(
            f"pad_scale = {pad_scale:g} leaves less than one white cell around the tag; "
            "it must be >= 1.25"
        )
    black = TAG_CELLS * cell_px
    margin = int(round(0.5 * (pad_scale - 1.0) * black))
    return margin, black + 2 * margin


@functools.lru_cache(maxsize=64)
def pad_texture(
    tag_id: int = 0, cell_px: int = 8, pad_scale: float = DEFAULT_PAD_SCALE
) -> np.ndarray:
    """The white pad with the tag in its centre, as grey levels.

    Parameters
    ----------
    tag_id : int
        Tag id in tag36h11.
    cell_px : int
        Texture px per tag cell.
    pad_scale : float
        Nominal pad side over the black square's side (the margin is rounded to whole px; the
        exact scale is ``side / (8 cell_px)``).

    Returns
    -------
    numpy.ndarray
        Read-only ``float32`` square image with :data:`BLACK_LEVEL` and :data:`WHITE_LEVEL`.
    """
    margin, side = _texture_layout(cell_px, pad_scale)
    bits = tag_bitmap(tag_id, cell_px) > 127
    tex = np.full((side, side), WHITE_LEVEL, dtype=np.float32)
    inner = tex[margin : side - margin, margin : side - margin]
    inner[~bits] = BLACK_LEVEL
    tex.setflags(write=False)
    return tex


def motion_blur_kernel(
    cam: PinholeCamera, omega_body: np.ndarray, exposure_s: float = DEFAULT_EXPOSURE_S
) -> np.ndarray | None:
    """Line kernel of the image motion during the exposure, or ``None`` below 0.5 px.

    Parameters
    ----------
    cam : PinholeCamera
        The camera (its tilt and focal length).
    omega_body : numpy.ndarray
        Body rate ``Omega``, rad/s, body frame, shape (3,).
    exposure_s : float
        Exposure time, s.

    Returns
    -------
    numpy.ndarray or None
        Normalised ``float32`` kernel of odd size, a centred anti-aliased segment of length
        ``|Omega_perp| exposure f`` px along ``(-omega_y, omega_x)`` (camera frame).
    """
    w_c = cam.R_body_cam.T @ np.asarray(omega_body, dtype=float).reshape(3)
    direction = np.array([-w_c[1], w_c[0]])
    rate_perp = float(np.hypot(w_c[0], w_c[1]))
    length = rate_perp * float(exposure_s) * cam.fx
    if not length >= 0.5:
        return None
    direction /= rate_perp
    r = int(math.ceil(0.5 * length)) + 1
    k = np.zeros((2 * r + 1, 2 * r + 1), dtype=np.float64)
    n = max(2, int(math.ceil(4.0 * length)) + 1)
    for t in np.linspace(-0.5 * length, 0.5 * length, n):
        px, py = r + t * direction[0], r + t * direction[1]
        j, i = int(math.floor(px)), int(math.floor(py))
        a, b = px - j, py - i
        k[i, j] += (1 - a) * (1 - b)
        k[i, j + 1] += a * (1 - b)
        k[i + 1, j] += (1 - a) * b
        k[i + 1, j + 1] += a * b
    return np.asarray(k / k.sum(), dtype=np.float32)


def _shift(dx: float, dy: float) -> np.ndarray:
    return np.array([[1.0, 0.0, dx], [0.0, 1.0, dy], [0.0, 0.0, 1.0]])


def _roi(corners_uv: np.ndarray, w_img: int, h_img: int) -> tuple[int, int, int, int] | None:
    """Bounding box ``(j0, i0, j1, i1)`` (px) of a projected quad with a 1 px margin, clipped to
    the image; ``None`` when it misses the image."""
    lo = np.floor(corners_uv.min(axis=0)) - 1.0
    hi = np.ceil(corners_uv.max(axis=0)) + 1.0
    j0, i0 = int(max(0.0, lo[0])), int(max(0.0, lo[1]))
    j1, i1 = int(min(float(w_img), hi[0])), int(min(float(h_img), hi[1]))
    if j1 <= j0 or i1 <= i0:
        return None
    return j0, i0, j1, i1


def _sampling(
    corners_uv: np.ndarray, roi: tuple[int, int, int, int], n_px: int, pad_scale: float
) -> tuple[int, int]:
    """Supersampling factor (the supersampled ROI stays within a budget of frames) and texture
    px per cell (about one texel per supersampled px) for a projected pad."""
    j0, i0, j1, i1 = roi
    area = float((j1 - j0) * (i1 - i0))
    ss = _MAX_SUPERSAMPLE
    while ss > 1 and ss * ss * area > _SUPERSAMPLE_BUDGET * n_px:
        ss -= 1
    edges = np.linalg.norm(corners_uv - np.roll(corners_uv, 1, axis=0), axis=1)
    want = float(edges.max()) / (pad_scale * TAG_CELLS) * ss
    cell_px = next((c for c in _TEXTURE_CELL_PX if c >= want), _TEXTURE_CELL_PX[-1])
    return ss, cell_px


def _warp_pad(
    frame: np.ndarray,
    tex: np.ndarray,
    corners_uv: np.ndarray,
    roi: tuple[int, int, int, int],
    ss: int,
) -> None:
    """Map the texture onto the quad ``corners_uv`` (TL, TR, BR, BL; px, continuous) inside
    ``roi``, supersampled ``ss`` times and area-averaged, in place."""
    j0, i0, j1, i1 = roi
    roi_w, roi_h = j1 - j0, i1 - i0
    side = float(tex.shape[0])
    src = np.array([[0.0, 0.0], [side, 0.0], [side, side], [0.0, side]], dtype=np.float32)
    dst = ((corners_uv - np.array([j0, i0], dtype=float)) * ss).astype(np.float32)
    H = cv2.getPerspectiveTransform(src, dst)
    # Continuous coordinates to OpenCV's pixel-centre-at-integer convention on both sides.
    H_px = _shift(-0.5, -0.5) @ H @ _shift(0.5, 0.5)
    sup = cv2.warpPerspective(
        tex,
        H_px,
        (roi_w * ss, roi_h * ss),
        flags=cv2.INTER_LINEAR,
        borderMode=cv2.BORDER_CONSTANT,
        borderValue=BACKGROUND_LEVEL,
    )
    if ss > 1:
        sup = cv2.resize(sup, (roi_w, roi_h), interpolation=cv2.INTER_AREA)
    frame[i0:i1, j0:j1] = sup


def render_frame(
    cam: PinholeCamera,
    target_position: np.ndarray,
    pad: PadFrame,
    tag_size: float,
    x: np.ndarray,
    R: np.ndarray,
    *,
    omega: np.ndarray | None = None,
    rng: np.random.Generator | None = None,
    noise_std: float = 2.0,
    blur: bool = True,
    exposure_s: float = DEFAULT_EXPOSURE_S,
    tag_id: int = 0,
    pad_scale: float = DEFAULT_PAD_SCALE,
) -> np.ndarray:
    """Render the camera frame seen from the body pose ``(x, R)``.

    Parameters
    ----------
    cam : PinholeCamera
        The camera model.
    target_position : numpy.ndarray
        Pad centre ``s``, world, m, shape (3,).
    pad : PadFrame
        Pad axes (:attr:`avp_opt.scenario.Scenario.pad`).
    tag_size : float
        Side of the tag's black square, m.
    x : numpy.ndarray
        True body position, world, m, shape (3,).
    R : numpy.ndarray
        True body to world rotation, shape (3, 3).
    omega : numpy.ndarray, optional
        True body rate, rad/s, body frame; ``None`` (or ``blur=False``) renders no motion blur.
    rng : numpy.random.Generator, optional
        Source of the sensor noise; required when ``noise_std > 0``.
    noise_std : float
        Standard deviation of the additive Gaussian sensor noise, grey levels.
    blur : bool
        Apply the motion blur of the body rate.
    exposure_s : float
        Exposure time, s.
    tag_id : int
        Tag id in tag36h11.
    pad_scale : float
        Side of the white pad over the side of the black square (>= 1.25).

    Returns
    -------
    numpy.ndarray
        ``uint8`` image of shape ``(cam.height, cam.width)``.

    Raises
    ------
    ScenarioError
        Non-positive tag size, negative noise or exposure, or noise without a generator.
    """
    if not tag_size > 0.0:
        raise ScenarioError(f"tag size must be positive, got {tag_size}")
    if not noise_std >= 0.0:
        raise ScenarioError(f"noise_std must be >= 0 grey levels, got {noise_std}")
    if not exposure_s >= 0.0:
        raise ScenarioError(f"exposure must be >= 0 s, got {exposure_s}")
    if noise_std > 0.0 and rng is None:
        raise ScenarioError("render_frame needs an rng (numpy Generator) when noise_std > 0")
    frame = np.full((cam.height, cam.width), BACKGROUND_LEVEL, dtype=np.float32)
    _texture_layout(1, pad_scale)  # validates pad_scale
    nominal = tag_corners_world(target_position, pad, pad_scale * tag_size)
    uv, depth = cam.project(nominal, x, R)
    roi0 = _roi(uv, cam.width, cam.height) if bool(np.all(depth > MIN_DEPTH)) else None
    if roi0 is not None:
        ss, cell_px = _sampling(uv, roi0, cam.width * cam.height, pad_scale)
        tex = pad_texture(tag_id, cell_px, pad_scale)
        # The texture's margin is whole px: its exact pad side is side / (8 cell_px) tags.
        exact = tag_corners_world(
            target_position, pad, tag_size * tex.shape[0] / (TAG_CELLS * cell_px)
        )
        uv_exact, _ = cam.project(exact, x, R)
        roi = _roi(uv_exact, cam.width, cam.height)
        if roi is not None:
            _warp_pad(frame, tex, uv_exact, roi, ss)
            if blur and omega is not None:
                kernel = motion_blur_kernel(cam, omega, exposure_s)
                if kernel is not None:
                    frame = np.asarray(
                        cv2.filter2D(frame, -1, kernel, borderType=cv2.BORDER_REPLICATE),
                        dtype=np.float32,
                    )
    if noise_std > 0.0:
        assert rng is not None
        frame += noise_std * rng.standard_normal(frame.shape, dtype=np.float32)
    return np.asarray(np.clip(np.rint(frame), 0.0, 255.0).astype(np.uint8))
