"""The top-down view: the scene seen from above, as a person watching a rollout sees it.

Pure numpy rasterization with anti-aliased edges (each shape's coverage of a
pixel comes from its signed distance to the pixel centre): the arena floor with
a 5 m grid, walls, obstacles, the orange ball, the car body with its heading
(windscreen) and its four wheels, the front pair turned by the actual front-wheel
angle, and optional overlays: a planned path, a driven trajectory, the camera's
field of view. Shapes are drawn only inside their bounding boxes, so a frame
costs a few milliseconds. :func:`side_by_side` puts the top-down view and the
(upscaled) front camera image into one picture; :func:`save_png` writes one.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.sim.car import CarConfig, CarState, front_wheel_angle
from mindmeld_lfd.sim.scene import Scene

FLOOR_RGB = (238, 236, 230)
GRID_RGB = (222, 219, 211)
WALL_RGB = (62, 64, 72)
PILLAR_RGB = (70, 118, 178)
BLOCK_RGB = (118, 124, 150)
OUTLINE_RGB = (38, 44, 60)
BALL_RGB = (255, 128, 16)
BALL_DARK_RGB = (196, 84, 0)
CAR_RGB = (214, 40, 57)
CAR_DARK_RGB = (120, 18, 30)
GLASS_RGB = (200, 226, 245)
WHEEL_RGB = (25, 25, 28)
PATH_RGB = (40, 150, 90)
TRAJECTORY_RGB = (120, 60, 170)
FOV_RGB = (255, 230, 120)


MAX_IMAGE_SIDE = 5_000
"""The largest top-down image :func:`render_top_down` draws: 5,000 pixels a side (its float canvas is then 0.6 GB;
``scene render`` at 100 px/m, 4,200 px, took 33 s and 2.3 GB). A ``pixels_per_meter`` that would need more is
refused with the largest one that fits, so a mistyped option cannot ask for gigapixels."""


def top_down_size(scene: Scene, pixels_per_meter: float, margin: float = 1.0) -> tuple[int, int]:
    """``(height, width)`` in pixels of the top-down image of ``scene`` (the arena plus ``margin`` each side)."""
    ppm = float(pixels_per_meter)
    extent = (scene.height + margin) - (-margin), (scene.width + margin) - (-margin)  # as _Canvas computes them
    return int(round(extent[0] * ppm)), int(round(extent[1] * ppm))


def check_pixels_per_meter(
    scene: Scene, pixels_per_meter, margin: float = 1.0, name: str = "pixels_per_meter", max_side: int = MAX_IMAGE_SIDE
) -> float:
    """``pixels_per_meter`` as a float if it is finite, > 0 and gives a top-down image of ``scene`` of at most
    ``max_side`` pixels a side; else :class:`ConfigError` naming ``name`` (an option's name, say) and the largest
    value that fits."""
    try:
        ppm = float(pixels_per_meter)
    except (TypeError, ValueError):
        ppm = float("nan")
    if not (np.isfinite(ppm) and ppm > 0):
        raise ConfigError(f"{name} must be a finite number > 0, got {pixels_per_meter!r}")
    height, width = top_down_size(scene, ppm, margin)
    if max(height, width) > max_side:
        meters = max(scene.height, scene.width) + 2 * margin
        raise ConfigError(
            f"{name} {ppm:g} would make the top-down view {width:,} x {height:,} px, but at most {max_side:,} px "
            f"a side is drawn; give {name} <= {np.floor(100 * max_side / meters) / 100:g} "
            f"for this {meters:g} m view of {scene.name!r}"
        )
    return ppm


class _Canvas:
    """A float RGB image over a world rectangle; y grows upward in the world, downward in rows."""

    def __init__(self, x_min, y_min, x_max, y_max, pixels_per_meter, background):
        self.ppm = float(pixels_per_meter)
        self.x_min, self.y_max = x_min, y_max
        self.width = int(round((x_max - x_min) * self.ppm))
        self.height = int(round((y_max - y_min) * self.ppm))
        self.image = np.empty((self.height, self.width, 3), dtype=np.float32)
        self.image[:] = np.asarray(background, dtype=np.float32)

    def window(self, x0, y0, x1, y1):
        """Pixel window covering world box [x0, x1] x [y0, y1], with world coordinates of pixel centres."""
        c0 = max(int(np.floor((x0 - self.x_min) * self.ppm)) - 1, 0)
        c1 = min(int(np.ceil((x1 - self.x_min) * self.ppm)) + 1, self.width)
        r0 = max(int(np.floor((self.y_max - y1) * self.ppm)) - 1, 0)
        r1 = min(int(np.ceil((self.y_max - y0) * self.ppm)) + 1, self.height)
        if c0 >= c1 or r0 >= r1:
            return None
        xs = self.x_min + (np.arange(c0, c1) + 0.5) / self.ppm
        ys = self.y_max - (np.arange(r0, r1) + 0.5) / self.ppm
        return (slice(r0, r1), slice(c0, c1)), xs[None, :], ys[:, None]

    def paint(self, region, signed_distance, color, alpha=1.0):
        """Blend ``color`` where the signed distance (m, negative inside) covers pixels, anti-aliased."""
        coverage = np.clip(0.5 - signed_distance * self.ppm, 0.0, 1.0) * alpha
        target = self.image[region]
        target += (np.asarray(color, dtype=np.float32) - target) * coverage[..., None]

    def to_uint8(self):
        return np.clip(np.rint(self.image), 0, 255).astype(np.uint8)


def _box_distance(xs, ys, cx, cy, hx, hy):
    qx, qy = np.abs(xs - cx) - hx, np.abs(ys - cy) - hy
    return np.hypot(np.maximum(qx, 0), np.maximum(qy, 0)) + np.minimum(np.maximum(qx, qy), 0)


def _oriented_box(canvas, cx, cy, heading, half_length, half_width, color, alpha=1.0, outline=None, outline_width=0.0):
    c, s = np.cos(heading), np.sin(heading)
    reach = np.hypot(half_length, half_width) + outline_width
    win = canvas.window(cx - reach, cy - reach, cx + reach, cy + reach)
    if win is None:
        return
    region, xs, ys = win
    u = (xs - cx) * c + (ys - cy) * s
    v = -(xs - cx) * s + (ys - cy) * c
    d = _box_distance(u, v, 0.0, 0.0, half_length, half_width)
    if outline is not None:
        canvas.paint(region, d - outline_width, outline, alpha)
    canvas.paint(region, d, color, alpha)


def _disc(canvas, cx, cy, radius, color, alpha=1.0):
    win = canvas.window(cx - radius, cy - radius, cx + radius, cy + radius)
    if win is not None:
        region, xs, ys = win
        canvas.paint(region, np.hypot(xs - cx, ys - cy) - radius, color, alpha)


def _polyline(canvas, points, color, width_m, alpha=1.0, dash_m=None):
    """A polyline of world points ``(k, 2)`` as a stroke of the given width (optionally dashed)."""
    points = np.asarray(points, dtype=float).reshape(-1, 2)
    if len(points) < 2:
        return
    # Densify to half-pixel steps and take the distance to the nearest sample: a stroke without
    # per-segment loops, exact to a quarter pixel.
    seg = np.diff(points, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    step = 0.5 / canvas.ppm
    along = np.concatenate([[0.0], np.cumsum(lengths)])
    samples_at = np.arange(0.0, along[-1] + step, step)
    if dash_m is not None:
        samples_at = samples_at[(samples_at // dash_m) % 2 == 0]
    xs = np.interp(samples_at, along, points[:, 0])
    ys = np.interp(samples_at, along, points[:, 1])
    half = width_m / 2.0
    stamp = int(np.ceil((half + 1.0 / canvas.ppm) * canvas.ppm))
    cols = np.floor((xs - canvas.x_min) * canvas.ppm).astype(int)
    rows = np.floor((canvas.y_max - ys) * canvas.ppm).astype(int)
    offsets = np.arange(-stamp, stamp + 1)
    rr = (rows[:, None, None] + offsets[None, :, None]).repeat(len(offsets), axis=2)
    cc = (cols[:, None, None] + offsets[None, None, :]).repeat(len(offsets), axis=1)
    inside = (rr >= 0) & (rr < canvas.height) & (cc >= 0) & (cc < canvas.width)
    px = canvas.x_min + (cc + 0.5) / canvas.ppm
    py = canvas.y_max - (rr + 0.5) / canvas.ppm
    dist = np.hypot(px - xs[:, None, None], py - ys[:, None, None]) - half
    coverage = np.clip(0.5 - dist * canvas.ppm, 0.0, 1.0) * alpha
    flat = np.zeros(canvas.height * canvas.width, dtype=np.float32)
    np.maximum.at(flat, (rr * canvas.width + cc)[inside], coverage[inside])
    cov = flat.reshape(canvas.height, canvas.width)
    canvas.image += (np.asarray(color, dtype=np.float32) - canvas.image) * cov[..., None]


def _wedge(canvas, origin, heading, half_angle, reach, color, alpha):
    ox, oy = origin
    win = canvas.window(ox - reach, oy - reach, ox + reach, oy + reach)
    if win is None:
        return
    region, xs, ys = win
    dx, dy = xs - ox, ys - oy
    r = np.hypot(dx, dy)
    bearing = np.angle(np.exp(1j * (np.arctan2(dy, dx) - heading)))
    # Soft radial fade so the wedge reads as "what the camera sees", not as an object.
    inside = (np.abs(bearing) <= half_angle) & (r <= reach)
    fade = np.clip(1.0 - r / reach, 0.0, 1.0) ** 0.7
    coverage = np.where(inside, fade * alpha, 0.0)
    target = canvas.image[region]
    target += (np.asarray(color, dtype=np.float32) - target) * coverage[..., None].astype(np.float32)


def _pose_and_wheel(state_or_pose, wheel_deg):
    if isinstance(state_or_pose, CarState):
        pose = state_or_pose.pose()[0]
        wheel = float(state_or_pose.wheel[0]) if wheel_deg is None else float(wheel_deg)
        return pose, wheel
    pose = np.asarray(state_or_pose, dtype=float).reshape(-1)
    if pose.shape != (3,):
        raise ConfigError(f"a pose is [x, y, heading], got shape {np.shape(state_or_pose)}")
    return pose, 0.0 if wheel_deg is None else float(wheel_deg)


def render_top_down(
    scene: Scene,
    state_or_pose=None,
    wheel_deg: float | None = None,
    path=None,
    trajectory=None,
    pixels_per_meter: float = 12.0,
    car: CarConfig = CarConfig(),
    camera=None,
    margin: float = 1.0,
) -> np.ndarray:
    """The scene from above as ``(H, W, 3)`` uint8, north up.

    ``state_or_pose``: a :class:`CarState` (its first car; the wheel drawn is its
    actual wheel) or a rear-axle pose ``[x, y, heading]``; ``None`` draws no car.
    ``wheel_deg`` overrides the steering wheel angle (degrees) the front wheels show.
    ``path``: planned points ``(k, 2)`` drawn dashed green; ``trajectory``: driven
    poses or points ``(k, >=2)`` drawn purple. ``camera``: a ``CameraConfig`` whose
    field of view is shaded in front of the car. ``pixels_per_meter`` must be finite and > 0, and the
    image at most :data:`MAX_IMAGE_SIDE` pixels a side (:func:`check_pixels_per_meter`).
    """
    pixels_per_meter = check_pixels_per_meter(scene, pixels_per_meter, margin)
    # The margin around the arena, in the wall colour, is the wall.
    canvas = _Canvas(-margin, -margin, scene.width + margin, scene.height + margin, pixels_per_meter, WALL_RGB)
    win = canvas.window(0, 0, scene.width, scene.height)
    region, xs, ys = win
    canvas.paint(
        region, _box_distance(xs, ys, scene.width / 2, scene.height / 2, scene.width / 2, scene.height / 2), FLOOR_RGB
    )
    # 5 m grid lines: a sense of scale without text.
    grid = np.minimum(np.abs((xs + 2.5) % 5.0 - 2.5), np.abs((ys + 2.5) % 5.0 - 2.5))
    canvas.paint(
        region,
        np.where(
            _box_distance(xs, ys, scene.width / 2, scene.height / 2, scene.width / 2, scene.height / 2) < 0,
            grid - 0.04,
            1.0,
        ),
        GRID_RGB,
    )

    pose, wheel = (None, 0.0) if state_or_pose is None else _pose_and_wheel(state_or_pose, wheel_deg)
    if camera is not None and pose is not None:
        mount = camera.mount(car)
        origin = (pose[0] + mount * np.cos(pose[2]), pose[1] + mount * np.sin(pose[2]))
        _wedge(canvas, origin, pose[2], np.radians(camera.fov_deg) / 2, 14.0, FOV_RGB, 0.55)

    for c in scene.circles:
        _disc(canvas, c.x, c.y, c.radius, OUTLINE_RGB)
        _disc(canvas, c.x, c.y, c.radius - 1.5 / canvas.ppm, PILLAR_RGB)
    for b in scene.boxes:
        cx, cy, hx, hy = (
            (b.x_min + b.x_max) / 2,
            (b.y_min + b.y_max) / 2,
            (b.x_max - b.x_min) / 2,
            (b.y_max - b.y_min) / 2,
        )
        win = canvas.window(b.x_min, b.y_min, b.x_max, b.y_max)
        if win is not None:
            region, xs, ys = win
            d = _box_distance(xs, ys, cx, cy, hx, hy)
            canvas.paint(region, d, OUTLINE_RGB)
            canvas.paint(region, d + 1.5 / canvas.ppm, BLOCK_RGB)

    g = scene.goal
    _disc(canvas, g.x, g.y, g.radius + g.reach_margin, BALL_RGB, alpha=0.18)
    _disc(canvas, g.x, g.y, g.radius, BALL_DARK_RGB)
    _disc(canvas, g.x, g.y, g.radius - 1.5 / canvas.ppm, BALL_RGB)
    _disc(canvas, g.x - 0.35 * g.radius, g.y + 0.35 * g.radius, 0.3 * g.radius, (255, 200, 140), 0.8)

    if path is not None:
        _polyline(canvas, np.asarray(path, dtype=float)[:, :2], PATH_RGB, 0.25, alpha=0.9, dash_m=0.8)
    if trajectory is not None:
        _polyline(canvas, np.asarray(trajectory, dtype=float)[:, :2], TRAJECTORY_RGB, 0.3, alpha=0.9)

    if pose is not None:
        _draw_car(canvas, pose, wheel, car)
    return canvas.to_uint8()


def _draw_car(canvas, pose, wheel_deg, car: CarConfig):
    x, y, heading = pose
    c, s = np.cos(heading), np.sin(heading)

    def at(forward, left):
        return x + forward * c - left * s, y + forward * s + left * c

    delta = float(front_wheel_angle(wheel_deg, car))
    cx, cy = at(car.footprint_center_offset, 0.0)
    _oriented_box(
        canvas,
        cx,
        cy,
        heading,
        car.length / 2.0,
        car.width / 2.0 - 0.12,
        CAR_RGB,
        outline=CAR_DARK_RGB,
        outline_width=1.5 / canvas.ppm,
    )
    # Windscreen toward the front: the heading at a glance.
    wx, wy = at(car.wheelbase - 0.45, 0.0)
    _oriented_box(canvas, wx, wy, heading, 0.3, car.width / 2.0 - 0.4, GLASS_RGB)
    # Wheels over the body's edges, the front pair turned by the actual front-wheel angle.
    track = car.width / 2.0 - 0.1
    for forward, turn in ((0.0, 0.0), (car.wheelbase, delta)):
        for side in (-track, track):
            wx, wy = at(forward, side)
            _oriented_box(canvas, wx, wy, heading + turn, 0.38, 0.14, WHEEL_RGB)


def side_by_side(
    top_down: np.ndarray, camera_image: np.ndarray, gap: int = 12, background=(255, 255, 255)
) -> np.ndarray:
    """The top-down view and the camera image (upscaled by an integer factor, nearest) side by side."""
    top_down = np.asarray(top_down, dtype=np.uint8)
    cam = np.asarray(camera_image, dtype=np.uint8)
    height = top_down.shape[0]
    scale = max(1, min(height // cam.shape[0], int(round(1.1 * top_down.shape[1] / cam.shape[1]))))
    big = cam.repeat(scale, axis=0).repeat(scale, axis=1)
    width = top_down.shape[1] + gap + big.shape[1]
    out = np.empty((max(height, big.shape[0]), width, 3), dtype=np.uint8)
    out[:] = np.asarray(background, dtype=np.uint8)
    out[:height, : top_down.shape[1]] = top_down
    row = (out.shape[0] - big.shape[0]) // 2
    out[row : row + big.shape[0], top_down.shape[1] + gap :] = big
    return out


def save_png(image: np.ndarray, path) -> Path:
    """Write an ``(H, W, 3)`` uint8 image as PNG; creates the parent folder."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise ConfigError(f"image file must end in .png, got {str(path)!r}")
    path.parent.mkdir(parents=True, exist_ok=True)
    import matplotlib.image

    matplotlib.image.imsave(path, np.asarray(image, dtype=np.uint8))
    return path
