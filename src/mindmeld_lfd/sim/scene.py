"""Scenes: a walled arena, obstacles (circles and axis-aligned boxes), the goal ball, a start pose.

Geometry is vectorized over poses / points. Collision uses the car's exact
body rectangle against circles (closest point), boxes (separating axes) and
walls (corners inside the arena). ``signed_distance`` gives the clearance of
points, the field a planner inflates by the car's footprint.

Named scenes: four calibration scenes (``calibration_1`` .. ``calibration_4``)
and one harder test scene (``test_1``). Seeded procedural scenes, proven
solvable by a grid search, are :mod:`mindmeld_lfd.sim.procedural`'s.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import NamedTuple

import numpy as np

from mindmeld_lfd.errors import ConfigError, UnknownSceneError
from mindmeld_lfd.sim.car import CarConfig, footprint_centers


@dataclass(frozen=True)
class Pose:
    """A planar pose: position in m, heading in radians counter-clockwise from +x."""

    x: float
    y: float
    heading: float

    def as_array(self) -> np.ndarray:
        return np.array([self.x, self.y, self.heading], dtype=float)


@dataclass(frozen=True)
class CircleObstacle:
    x: float
    y: float
    radius: float


@dataclass(frozen=True)
class BoxObstacle:
    """Axis-aligned box ``[x_min, x_max] x [y_min, y_max]``."""

    x_min: float
    y_min: float
    x_max: float
    y_max: float


@dataclass(frozen=True)
class Goal:
    """The large orange ball. Reached when the car's body comes within ``reach_margin`` of it."""

    x: float
    y: float
    radius: float = 1.5
    reach_margin: float = 0.5


class Contacts(NamedTuple):
    """Per pose: the body touches an obstacle or a wall; it reached the ball; metres to the ball."""

    collision: np.ndarray
    goal_reached: np.ndarray
    distance_to_goal: np.ndarray


@dataclass(frozen=True)
class Scene:
    """A walled arena ``[0, width] x [0, height]`` with obstacles, a goal and a start pose."""

    name: str
    width: float
    height: float
    start: Pose
    goal: Goal
    circles: tuple[CircleObstacle, ...] = ()
    boxes: tuple[BoxObstacle, ...] = ()
    time_limit: float = 30.0
    """Seconds before an episode is truncated."""
    description: str = ""

    # Packed arrays for the vectorized geometry (derived, not part of equality).
    _circle_array: np.ndarray = field(init=False, repr=False, compare=False)
    _box_array: np.ndarray = field(init=False, repr=False, compare=False)
    _goal_center: np.ndarray = field(init=False, repr=False, compare=False)
    _goal_reach: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(
            self, "_circle_array", np.array([[c.x, c.y, c.radius] for c in self.circles], dtype=float).reshape(-1, 3)
        )
        object.__setattr__(
            self,
            "_box_array",
            np.array([[b.x_min, b.y_min, b.x_max, b.y_max] for b in self.boxes], dtype=float).reshape(-1, 4),
        )
        object.__setattr__(self, "_goal_center", np.array([[self.goal.x, self.goal.y]]))
        object.__setattr__(self, "_goal_reach", np.array([self.goal.radius + self.goal.reach_margin]))

    @property
    def circle_array(self) -> np.ndarray:
        """``(m, 3)`` rows ``[x, y, radius]``."""
        return self._circle_array

    @property
    def box_array(self) -> np.ndarray:
        """``(m, 4)`` rows ``[x_min, y_min, x_max, y_max]``."""
        return self._box_array

    # ---------------------------------------------------------------- geometry
    def signed_distance(self, points) -> np.ndarray:
        """Clearance of points ``(..., 2)`` to the nearest obstacle or wall (negative inside)."""
        p = np.asarray(points, dtype=float)
        px, py = p[..., 0], p[..., 1]
        best = np.minimum(np.minimum(px, self.width - px), np.minimum(py, self.height - py))
        if len(self._circle_array):
            c = self._circle_array
            d = np.hypot(px[..., None] - c[:, 0], py[..., None] - c[:, 1]) - c[:, 2]
            best = np.minimum(best, d.min(axis=-1))
        if len(self._box_array):
            b = self._box_array
            cx, cy = (b[:, 0] + b[:, 2]) / 2, (b[:, 1] + b[:, 3]) / 2
            hx, hy = (b[:, 2] - b[:, 0]) / 2, (b[:, 3] - b[:, 1]) / 2
            qx = np.abs(px[..., None] - cx) - hx
            qy = np.abs(py[..., None] - cy) - hy
            outside = np.hypot(np.maximum(qx, 0), np.maximum(qy, 0))
            inside = np.minimum(np.maximum(qx, qy), 0)
            best = np.minimum(best, (outside + inside).min(axis=-1))
        return best

    def collides(self, poses, car: CarConfig = CarConfig()) -> np.ndarray:
        """Whether the car body at each pose ``(n, 3)`` touches an obstacle or leaves the arena."""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        return self._collision(_Body(poses, car))

    def _collision(self, body: _Body) -> np.ndarray:
        # The rectangle's extent along x and y: its corners leave the arena exactly when these do.
        hit = (
            (body.x - body.extent_x < 0)
            | (body.x + body.extent_x > self.width)
            | (body.y - body.extent_y < 0)
            | (body.y + body.extent_y > self.height)
        )
        if len(self._circle_array):
            c = self._circle_array
            hit |= _rectangle_circle_overlap(body, c[:, :2], c[:, 2]).any(axis=1)
        if len(self._box_array):
            hit |= _rectangle_box_overlap(body, self._box_array).any(axis=1)
        return hit

    def goal_reached(self, poses, car: CarConfig = CarConfig()) -> np.ndarray:
        """Whether the car body at each pose is within ``reach_margin`` of the ball."""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        return _rectangle_circle_overlap(_Body(poses, car), self._goal_center, self._goal_reach)[:, 0]

    def contacts(self, poses, car: CarConfig = CarConfig()) -> Contacts:
        """Collision, goal reached and distance to goal at once (shares the body geometry)."""
        poses = np.atleast_2d(np.asarray(poses, dtype=float))
        body = _Body(poses, car)
        hit = self._collision(body)
        g = self.goal
        reached = _rectangle_circle_overlap(body, self._goal_center, self._goal_reach)[:, 0]
        distance = np.maximum(np.hypot(body.x - g.x, body.y - g.y) - g.radius, 0.0)
        return Contacts(hit, reached, distance)

    def distance_to_goal(self, poses, car: CarConfig = CarConfig()) -> np.ndarray:
        """Distance in m from the centre of the car body to the surface of the ball (>= 0)."""
        centers = footprint_centers(poses, car)
        d = np.hypot(centers[:, 0] - self.goal.x, centers[:, 1] - self.goal.y) - self.goal.radius
        return np.maximum(d, 0.0)

    # ---------------------------------------------------------- serialization
    def to_dict(self) -> dict:
        """Plain JSON-able description; :meth:`from_dict` inverts it exactly."""
        return {
            "name": self.name,
            "width": self.width,
            "height": self.height,
            "start": asdict(self.start),
            "goal": asdict(self.goal),
            "circles": [asdict(c) for c in self.circles],
            "boxes": [asdict(b) for b in self.boxes],
            "time_limit": self.time_limit,
            "description": self.description,
        }

    @classmethod
    def from_dict(cls, data: dict) -> Scene:
        try:
            return cls(
                name=data["name"],
                width=float(data["width"]),
                height=float(data["height"]),
                start=Pose(**data["start"]),
                goal=Goal(**data["goal"]),
                circles=tuple(CircleObstacle(**c) for c in data.get("circles", ())),
                boxes=tuple(BoxObstacle(**b) for b in data.get("boxes", ())),
                time_limit=float(data.get("time_limit", 30.0)),
                description=data.get("description", ""),
            )
        except (KeyError, TypeError) as exc:
            raise ConfigError(f"scene description is missing or has a bad field: {exc}") from exc


class _Body:
    """The car's body rectangle at a batch of poses: centre, heading cosines, half sizes, x/y extents."""

    __slots__ = ("x", "y", "c", "s", "half_length", "half_width", "extent_x", "extent_y")

    def __init__(self, poses, car: CarConfig) -> None:
        self.c, self.s = np.cos(poses[:, 2]), np.sin(poses[:, 2])
        off = car.footprint_center_offset
        self.x, self.y = poses[:, 0] + off * self.c, poses[:, 1] + off * self.s
        self.half_length, self.half_width = car.length / 2.0, car.width / 2.0
        ac, as_ = np.abs(self.c), np.abs(self.s)
        self.extent_x = self.half_length * ac + self.half_width * as_
        self.extent_y = self.half_length * as_ + self.half_width * ac


def _rectangle_circle_overlap(body: _Body, centers, radii) -> np.ndarray:
    """``(n, m)``: body rectangle at each pose overlaps circle j (closest point test)."""
    c, s = body.c[:, None], body.s[:, None]
    dx = centers[None, :, 0] - body.x[:, None]
    dy = centers[None, :, 1] - body.y[:, None]
    u, v = dx * c + dy * s, -dx * s + dy * c  # circle centre in the car frame
    hl, hw = body.half_length, body.half_width
    # Distance from the circle centre to the rectangle, per axis (np.clip's wrapper is slow at n = 1).
    nu = u - np.minimum(np.maximum(u, -hl), hl)
    nv = v - np.minimum(np.maximum(v, -hw), hw)
    return nu * nu + nv * nv <= radii[None, :] ** 2


def _rectangle_box_overlap(body: _Body, boxes) -> np.ndarray:
    """``(n, m)``: body rectangle overlaps axis-aligned box j (separating axis theorem).

    The four candidate axes are x, y (the box's) and the car's length and width
    axes; on each, the two shapes are separated when the distance between their
    centres exceeds the sum of their half extents.
    """
    bx, by = (boxes[:, 0] + boxes[:, 2]) / 2.0, (boxes[:, 1] + boxes[:, 3]) / 2.0
    hx, hy = (boxes[:, 2] - boxes[:, 0]) / 2.0, (boxes[:, 3] - boxes[:, 1]) / 2.0
    dx = bx[None, :] - body.x[:, None]
    dy = by[None, :] - body.y[:, None]
    c, s = body.c[:, None], body.s[:, None]
    ac, as_ = np.abs(c), np.abs(s)
    separated = (np.abs(dx) > hx + body.extent_x[:, None]) | (np.abs(dy) > hy + body.extent_y[:, None])
    separated |= np.abs(dx * c + dy * s) > body.half_length + hx * ac + hy * as_
    separated |= np.abs(dy * c - dx * s) > body.half_width + hx * as_ + hy * ac
    return ~separated


# --------------------------------------------------------------- named scenes
def _named_scenes() -> dict[str, Scene]:
    arena = dict(width=40.0, height=40.0)
    scenes = [
        Scene(
            "calibration_1",
            **arena,
            start=Pose(4.0, 20.0, 0.0),
            goal=Goal(35.0, 21.0),
            circles=(CircleObstacle(19.0, 19.0, 3.5),),
            time_limit=20.0,
            description="swerve around one pillar to a ball straight ahead",
        ),
        Scene(
            "calibration_2",
            **arena,
            start=Pose(6.0, 4.0, np.pi / 2),
            goal=Goal(33.0, 33.0),
            circles=(CircleObstacle(10.0, 30.0, 3.0),),
            boxes=(BoxObstacle(17.0, 4.0, 26.0, 16.0),),
            time_limit=22.0,
            description="drive north, then turn right toward the ball",
        ),
        Scene(
            "calibration_3",
            **arena,
            start=Pose(35.0, 6.0, np.pi),
            goal=Goal(7.0, 32.0),
            circles=(CircleObstacle(20.0, 10.0, 3.0), CircleObstacle(16.0, 25.0, 3.0)),
            time_limit=22.0,
            description="drive west, then turn right between two pillars",
        ),
        Scene(
            "calibration_4",
            **arena,
            start=Pose(20.0, 4.0, np.pi / 2),
            goal=Goal(21.0, 35.0),
            circles=(CircleObstacle(31.0, 27.0, 2.5),),
            boxes=(BoxObstacle(14.0, 15.0, 24.0, 21.0),),
            time_limit=22.0,
            description="go around a wall straight ahead",
        ),
        Scene(
            "test_1",
            **arena,
            start=Pose(3.0, 5.0, 0.0),
            goal=Goal(35.0, 35.0),
            circles=(
                CircleObstacle(20.0, 31.0, 2.0),
                CircleObstacle(33.0, 12.0, 2.5),
                CircleObstacle(6.0, 34.0, 2.0),
                CircleObstacle(19.0, 8.0, 2.0),
            ),
            boxes=(BoxObstacle(10.0, 0.0, 13.0, 21.0), BoxObstacle(26.0, 19.0, 29.0, 40.0)),
            time_limit=45.0,
            description="harder: an S through two walls and four pillars",
        ),
    ]
    return {s.name: s for s in scenes}


NAMED_SCENES: dict[str, Scene] = _named_scenes()
CALIBRATION_SCENES: tuple[str, ...] = ("calibration_1", "calibration_2", "calibration_3", "calibration_4")
TEST_SCENES: tuple[str, ...] = ("test_1",)


def get_scene(name: str) -> Scene:
    """A named scene; unknown names raise :class:`UnknownSceneError` listing the known ones."""
    try:
        return NAMED_SCENES[name]
    except KeyError:
        raise UnknownSceneError(f"unknown scene {name!r}; known scenes: {', '.join(NAMED_SCENES)}") from None
