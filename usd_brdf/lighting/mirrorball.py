"""Mirror-ball photographs to lat-long light probes, and back.

**Geometry.** The camera looks at a mirror sphere from far away (orthographic
projection: the ball is small in the frame). In the camera frame (x right, y up,
z toward the camera), the ball pixel at normalised offsets ``(u, w)`` from its centre
(``u = (x - cx) / R``, ``w = (cy - y) / R``, image rows down) sees the sphere normal
``n = (u, w, sqrt(1 - u^2 - w^2))``. The view ray ``d = (0, 0, -1)`` reflects to
``r = d - 2 (d.n) n``: the world direction whose light that pixel shows. Conversely
the light from direction ``omega`` appears where ``n`` is parallel to
``omega - d``. Straight behind the ball (``omega = d``) maps onto the rim. That
is the blind spot, where one ball shows nothing usable.

**World frame.** ``view_dir`` is the direction the camera looks (world), ``up`` the
world up (+Y, UsdLux's pole). The lat-long probe follows UsdLux DomeLight's
convention, the OpenEXR lat-long map (:mod:`usd_brdf.latlong`): +Y up;
longitude 0 at +Z and +pi/2 at +X. So a probe unwrapped here and put on a DomeLight
lights the scene from where the light really was.

**Finding the ball.** :func:`detect_ball` finds the centre and radius when they are
not given.

**Blind spot.** Directions within ``blind_spot_deg`` of ``view_dir`` and pixels beyond
``rim`` of the radius are masked. They are filled from a second ball (``merge``, shot
from another direction) or by diffusion from their neighbours.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..color.luminance import LUMA_REC709
from ..latlong import directions as latlong_directions
from ..latlong import lookup
from . import LightingError

DEFAULT_RIM = 0.985            # usable fraction of the ball's radius (the rim is compressed and soft)
DEFAULT_BLIND_SPOT_DEG = 25.0   # cone around the view direction that one ball cannot see well


@dataclass(frozen=True)
class Ball:
    """Where the ball is in its photograph and how it was seen."""

    center: tuple[float, float]          # pixels (x right, y down), the ball's centre
    radius: float                        # pixels
    view_dir: tuple[float, float, float] = (0.0, 0.0, -1.0)   # world direction the camera looks along
    up: tuple[float, float, float] = (0.0, 1.0, 0.0)

    def camera_frame(self) -> np.ndarray:
        """Rows: the camera's x (right), y (up) and z (toward the camera) in world space."""
        back = -np.asarray(self.view_dir, dtype=np.float64)
        back /= np.linalg.norm(back)
        up = np.asarray(self.up, dtype=np.float64)
        right = np.cross(up, back)
        if np.linalg.norm(right) < 1e-9:
            raise LightingError(f"view direction {self.view_dir} is parallel to up {self.up}")
        right /= np.linalg.norm(right)
        return np.stack([right, np.cross(back, right), back])


def _to_frame_edge(x0: float, y0: float, angle: float, w: int, h: int, margin: float = 2.0) -> float:
    """Distance from (x0, y0) along ``angle`` to ``margin`` pixels inside the frame's edge."""
    c, s = np.cos(angle), np.sin(angle)
    limits = [((w - margin) - x0) / c if c > 1e-12 else (margin - x0) / c if c < -1e-12 else np.inf,
              ((h - margin) - y0) / s if s > 1e-12 else (margin - y0) / s if s < -1e-12 else np.inf]
    return float(min(limits))


#: Hough's circle search runs on the photograph reduced to at most this many pixels a side (at full
#: size it took 25 s to 4 min on a 1024 px frame); the edge is then refined at full resolution.
HOUGH_SIDE = 256


def detect_ball(photo: np.ndarray) -> tuple[tuple[float, float], float]:
    """The ball's centre (x, y) and radius in pixels, found in a linear photograph.

    First OpenCV's Hough circle transform on the log luminance (8-bit, blurred, reduced
    to :data:`HOUGH_SIDE` px a side: at full size it took 25 s to 4 min on a 1024 px
    frame) gives a rough circle (within about 1%). Then, along 720 radial lines, the outermost
    strong edge within +/-10% of that radius is taken: the background outside a ball is
    smoother than the reflection inside. A circle is fitted to those points (algebraic
    fit, three rounds that drop outliers). Measured on synthetic frames: the centre is
    within 1.5 px and the radius within 0.5%. Where the background is noisier than the
    reflection, the outermost edge can lie in the background: on the demo's merged 8-bit
    brackets of a 500 px ball over colour noise, one view is found 3.4% too large, the
    other 0.2% (so the demo gives ``--center``/``--radius``, as a set photographer who
    framed the ball would).
    """
    import cv2
    from scipy.ndimage import map_coordinates

    h, w = photo.shape[:2]
    lum = np.asarray(photo[:, :, :3], dtype=np.float64) @ LUMA_REC709
    log = np.log(np.maximum(lum, 1e-4))
    x0, y0, r0 = _hough_circle(log)
    grad = np.hypot(*np.gradient(cv2.GaussianBlur(log.astype(np.float32), (0, 0), 1.0)))
    points = []
    for a in np.linspace(0.0, 2.0 * np.pi, 720, endpoint=False):
        outer = min(1.1 * r0, _to_frame_edge(x0, y0, a, w, h))     # a ball near the frame: search up to its edge
        if outer < 0.95 * r0:
            continue
        radii = np.linspace(outer, 0.9 * r0, 240)                   # from outside in
        xs, ys = x0 + radii * np.cos(a), y0 + radii * np.sin(a)
        profile = map_coordinates(grad, [ys - 0.5, xs - 0.5], order=1)
        k = int(np.argmax(profile > 0.5 * profile.max()))          # the outermost strong edge
        k += int(np.argmax(profile[k:k + 8]))                       # its peak
        points.append((xs[min(k, len(xs) - 1)], ys[min(k, len(ys) - 1)]))
    points = np.array(points)
    if len(points) < 30:
        raise LightingError("mirror ball: the ball's edge is too close to the frame; give --center and --radius")
    for _ in range(3):
        a = np.c_[2.0 * points[:, 0], 2.0 * points[:, 1], np.ones(len(points))]
        cx, cy, c = np.linalg.lstsq(a, (points ** 2).sum(axis=1), rcond=None)[0]
        r = float(np.sqrt(c + cx * cx + cy * cy))
        off = np.abs(np.hypot(points[:, 0] - cx, points[:, 1] - cy) - r)
        points = points[off < max(1.0, 3.0 * float(np.median(off)))]
    return (float(cx), float(cy)), r


def _hough_circle(log: np.ndarray) -> tuple[float, float, float]:
    """Hough's strongest circle (x, y, r) in full-resolution pixels, found on a reduced copy."""
    import cv2

    h, w = log.shape
    lo, hi = np.percentile(log, [1.0, 99.5])
    u8 = np.clip((log - lo) / max(hi - lo, 1e-9) * 255.0, 0, 255).astype(np.uint8)
    k = max(1, int(np.ceil(max(h, w) / HOUGH_SIDE)))
    small = cv2.resize(u8, (max(1, w // k), max(1, h // k)), interpolation=cv2.INTER_AREA) if k > 1 else u8
    side = min(small.shape)
    circles = cv2.HoughCircles(cv2.GaussianBlur(small, (5, 5), 1.5), cv2.HOUGH_GRADIENT, dp=1, minDist=side,
                               param1=80, param2=30, minRadius=max(4, side // 8), maxRadius=side // 2)
    if circles is None:
        raise LightingError("mirror ball: no circle found; give --center X,Y and --radius R")
    x, y, r = (float(v) for v in circles[0][0])
    sx, sy = w / small.shape[1], h / small.shape[0]
    return x * sx, y * sy, r * (sx + sy) / 2.0


def ball_pixels(ball: Ball, directions: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Image positions (x, y) showing world ``directions`` (..., 3), and their ball radius fraction."""
    frame = ball.camera_frame()
    omega = directions @ frame.T                        # camera frame
    n = omega + np.array([0.0, 0.0, 1.0])               # omega - d, d = (0, 0, -1)
    norm = np.linalg.norm(n, axis=-1, keepdims=True)
    n = np.where(norm > 1e-12, n / np.maximum(norm, 1e-300), np.array([1.0, 0.0, 0.0]))
    x = ball.center[0] + n[..., 0] * ball.radius
    y = ball.center[1] - n[..., 1] * ball.radius
    return x, y, np.hypot(n[..., 0], n[..., 1])


def reflected_directions(ball: Ball, shape: tuple[int, int]) -> tuple[np.ndarray, np.ndarray]:
    """For an image of ``shape`` (H, W): the world direction each ball pixel reflects, and
    a mask of the pixels on the ball."""
    h, w = shape
    x = (np.arange(w) + 0.5 - ball.center[0]) / ball.radius
    y = (ball.center[1] - (np.arange(h) + 0.5)) / ball.radius
    u, v = np.meshgrid(x, y)
    r2 = u * u + v * v
    on = r2 < 1.0
    nz = np.sqrt(np.maximum(1.0 - r2, 0.0))
    n = np.stack([u, v, nz], axis=-1)
    d = np.array([0.0, 0.0, -1.0])
    refl = d - 2.0 * (n @ d)[..., None] * n
    return refl @ ball.camera_frame(), on


def _bilinear(image: np.ndarray, x: np.ndarray, y: np.ndarray) -> np.ndarray:
    h, w = image.shape[:2]
    fx, fy = np.clip(x - 0.5, 0, w - 1), np.clip(y - 0.5, 0, h - 1)
    x0, y0 = np.floor(fx).astype(int), np.floor(fy).astype(int)
    x1, y1 = np.minimum(x0 + 1, w - 1), np.minimum(y0 + 1, h - 1)
    ax, ay = (fx - x0)[..., None], (fy - y0)[..., None]
    top = (1 - ax) * image[y0, x0] + ax * image[y0, x1]
    bottom = (1 - ax) * image[y1, x0] + ax * image[y1, x1]
    return (1 - ay) * top + ay * bottom


@dataclass
class Unwrapped:
    image: np.ndarray       # (H, W, 3) float32 radiance, lat-long
    valid: np.ndarray       # (H, W) bool: seen by a ball (False: filled)
    weight: np.ndarray      # (H, W) how far from the nearest blind spot (0..1)


def unwrap(photo: np.ndarray, ball: Ball, width: int = 1024, rim: float = DEFAULT_RIM,
           blind_spot_deg: float = DEFAULT_BLIND_SPOT_DEG, reflectance: float = 1.0) -> Unwrapped:
    """The lat-long probe one ball shows (``width`` x ``width/2``), before filling.

    ``reflectance`` is the ball's (a chrome ball reflects about 0.6-0.8 of the light):
    the probe is the photograph divided by it.
    """
    if photo.ndim != 3 or photo.shape[2] < 3:
        raise LightingError(f"mirror ball: expected an RGB image, found shape {photo.shape}")
    h_img, w_img = photo.shape[:2]
    cx, cy = ball.center
    if ball.radius < 4 or cx - ball.radius < -1 or cy - ball.radius < -1 or cx + ball.radius > w_img + 1 \
            or cy + ball.radius > h_img + 1:
        raise LightingError(f"mirror ball: centre {cx:g},{cy:g} radius {ball.radius:g} does not fit the "
                            f"{w_img}x{h_img} image; give the ball's --center X,Y and --radius R (pixels)")
    height = width // 2
    directions = latlong_directions(width, height)
    x, y, frac = ball_pixels(ball, directions)
    image = _bilinear(photo[:, :, :3].astype(np.float64), x, y) / reflectance
    cos_view = directions @ -np.asarray(ball.view_dir, dtype=np.float64) / np.linalg.norm(ball.view_dir)
    blind = cos_view < -np.cos(np.radians(blind_spot_deg))        # within the cone behind the ball
    valid = (frac <= rim) & ~blind
    # How much to trust a direction: 1 toward the camera, 0 at the edge of the blind spot.
    weight = np.clip((cos_view + np.cos(np.radians(blind_spot_deg))) / (1 + np.cos(np.radians(blind_spot_deg))),
                     0.0, 1.0) * valid
    return Unwrapped(image.astype(np.float32), valid, weight)


def merge(parts: list[Unwrapped]) -> Unwrapped:
    """Two or more unwrapped balls (shot from different directions) blended by their weights."""
    total = sum(p.weight for p in parts)
    image = sum(p.image.astype(np.float64) * p.weight[..., None] for p in parts) / np.maximum(total, 1e-12)[..., None]
    valid = total > 0
    return Unwrapped(np.where(valid[..., None], image, 0.0).astype(np.float32), valid, np.clip(total, 0, 1))


def fill(unwrapped: Unwrapped, iterations: int = 400) -> np.ndarray:
    """The probe with its masked directions filled by diffusion from the valid ones
    (Jacobi iterations of the Laplace equation, wrapping in longitude); float32 (H, W, 3)."""
    image = unwrapped.image.astype(np.float64).copy()
    valid = unwrapped.valid
    if valid.all():
        return image.astype(np.float32)
    if not valid.any():
        raise LightingError("mirror ball: no direction was seen")
    mean = image[valid].mean(axis=0)
    image[~valid] = mean
    hole = ~valid
    for _ in range(iterations):
        up = np.concatenate([image[:1], image[:-1]], axis=0)
        down = np.concatenate([image[1:], image[-1:]], axis=0)
        left, right = np.roll(image, 1, axis=1), np.roll(image, -1, axis=1)
        image[hole] = 0.25 * (up + down + left + right)[hole]
    return image.astype(np.float32)


def render_ball(probe_radiance, ball: Ball, size: int, reflectance: float = 1.0) -> np.ndarray:
    """A photograph (size x size, float32 linear) of a mirror ball under a probe: what the
    set photographer's camera records (ground truth for tests)."""
    refl, on = reflected_directions(ball, (size, size))
    out = np.zeros((size, size, 3))
    out[on] = lookup(probe_radiance, refl[on].reshape(-1, 3)) * reflectance
    return out.astype(np.float32)
