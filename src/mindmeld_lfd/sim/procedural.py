"""Procedural scenes, and the grid search that proves a scene solvable.

:func:`generate_scene` makes seeded scenes (:class:`~mindmeld_lfd.sim.scene.Scene`)
whose difficulty is a knob in [0, 1]; it only returns scenes that a grid search
(:func:`grid_path_exists`) proves solvable with a safety clearance around the car.
:func:`grid_shortest_path` is that search's path, which the scripted driver
(:mod:`mindmeld_lfd.sim.scripted`) and the calibration tasks' robot
(:mod:`mindmeld_lfd.tasks.robot`) smooth and follow.
"""

from __future__ import annotations

from collections import deque

import numpy as np

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.sim.car import CarConfig
from mindmeld_lfd.sim.scene import BoxObstacle, CircleObstacle, Goal, Pose, Scene


def grid_path_exists(scene: Scene, clearance: float, resolution: float = 0.5) -> bool:
    """Whether a 4-connected grid path with the given clearance joins start and goal."""
    return grid_shortest_path(scene, clearance, resolution) is not None


def grid_shortest_path(scene: Scene, clearance: float, resolution: float = 0.5):
    """Breadth-first 8-connected grid path (``(k, 2)`` points) from start to the goal region, or None.

    Cells are free when their clearance is at least ``clearance``. The goal region is
    every free cell within ``goal.radius + clearance`` of the ball centre.
    """
    nx, ny = int(np.ceil(scene.width / resolution)), int(np.ceil(scene.height / resolution))
    xs = (np.arange(nx) + 0.5) * resolution
    ys = (np.arange(ny) + 0.5) * resolution
    gx, gy = np.meshgrid(xs, ys, indexing="ij")
    points = np.stack([gx, gy], axis=-1)
    free = scene.signed_distance(points) >= clearance
    goal_zone = np.hypot(gx - scene.goal.x, gy - scene.goal.y) <= scene.goal.radius + clearance + resolution
    si = min(max(int(scene.start.x / resolution), 0), nx - 1)
    sj = min(max(int(scene.start.y / resolution), 0), ny - 1)
    free[si, sj] = True
    goal_zone &= free | (np.hypot(gx - scene.goal.x, gy - scene.goal.y) <= scene.goal.radius + resolution)
    free |= goal_zone
    parent = -np.ones((nx, ny), dtype=np.int64)
    parent[si, sj] = si * ny + sj
    queue = deque([(si, sj)])
    steps = [(1, 0), (-1, 0), (0, 1), (0, -1), (1, 1), (1, -1), (-1, 1), (-1, -1)]
    while queue:
        i, j = queue.popleft()
        if goal_zone[i, j]:
            path = [(i, j)]
            while parent[path[-1]] != path[-1][0] * ny + path[-1][1]:
                k = parent[path[-1]]
                path.append((int(k // ny), int(k % ny)))
            cells = np.array(path[::-1])
            return (cells + 0.5) * resolution
        for di, dj in steps:
            a, b = i + di, j + dj
            if 0 <= a < nx and 0 <= b < ny and free[a, b] and parent[a, b] < 0:
                parent[a, b] = i * ny + j
                queue.append((a, b))
    return None


def generate_scene(
    seed: int,
    difficulty: float = 0.5,
    car: CarConfig = CarConfig(),
    width: float = 40.0,
    height: float = 40.0,
    max_tries: int = 200,
) -> Scene:
    """A seeded procedural scene the car can solve.

    ``difficulty`` in [0, 1] sets the number of obstacles (2 at 0, 12 at 1), their
    size, and how far off the straight line the goal lies. A candidate is kept
    only if a grid path with clearance ``car.width / 2 + 1.3`` m joins start and
    goal (room for the body plus a margin for turning), the start has free road
    ahead, and the goal ball is clear of obstacles. The same seed gives the same scene.
    """
    if not 0.0 <= difficulty <= 1.0:
        raise ConfigError(f"difficulty must be in [0, 1], got {difficulty!r}")
    rng = np.random.default_rng(seed)
    clearance = car.width / 2.0 + 1.3
    for _ in range(max_tries):
        start = Pose(float(rng.uniform(3.0, 7.0)), float(rng.uniform(6.0, height - 6.0)), float(rng.uniform(-0.5, 0.5)))
        goal = Goal(float(rng.uniform(width - 9.0, width - 5.0)), float(rng.uniform(6.0, height - 6.0)))
        n_obstacles = int(round(2 + 10 * difficulty))
        circles, boxes = [], []
        for _ in range(n_obstacles):
            cx, cy = rng.uniform(10.0, width - 10.0), rng.uniform(3.0, height - 3.0)
            if rng.random() < 0.6:
                circles.append(CircleObstacle(float(cx), float(cy), float(rng.uniform(1.2, 2.0 + 1.5 * difficulty))))
            else:
                hx, hy = rng.uniform(0.8, 1.5 + 2.5 * difficulty, size=2)
                boxes.append(BoxObstacle(float(cx - hx), float(cy - hy), float(cx + hx), float(cy + hy)))
        scene = Scene(
            f"generated_{seed}_{difficulty:g}",
            width,
            height,
            start,
            goal,
            tuple(circles),
            tuple(boxes),
            time_limit=30.0,
            description=f"procedural scene, seed {seed}, difficulty {difficulty:g}",
        )
        ahead = start.as_array()[:2] + np.outer(np.linspace(0, 6.0, 7), [np.cos(start.heading), np.sin(start.heading)])
        if (scene.signed_distance(ahead) < clearance).any():
            continue
        if scene.signed_distance(np.array([goal.x, goal.y])) < goal.radius + clearance:
            continue
        if scene.collides(start.as_array(), car)[0]:
            continue
        if grid_path_exists(scene, clearance):
            return scene
    raise ConfigError(
        f"could not generate a solvable scene for seed {seed} at difficulty {difficulty}"
        f" in {max_tries} tries; lower the difficulty"
    )
