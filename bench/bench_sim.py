"""Benchmark: simulator car-steps per second, with and without the camera, batch 1 and 256, vs highway-env.

Issue 2's goals: at batch 256 at least 20,000 camera-rendered car-steps/s on one
core, and a single env step with the camera under 1 ms. Ours: the scene with the
most obstacles (``test_1``: 4 pillars, 2 walls), the front camera at 64 x 32,
car dt 0.1 s with 4 sub-steps; batch 1 through ``gymnasium.make`` (wrappers
included) and through :class:`DriveToBallBatch`; batch 256 through
:class:`DriveToBallBatch` (the same code the env runs). Peer, side by side in the
same process: ``highway-env`` ``highway-v0`` with one car and no other vehicles,
continuous actions, policy 10 Hz and simulation 40 Hz (our dt and sub-steps),
offscreen, with its kinematics observation and with a 64 x 32 grayscale image
observation (its camera-like view). Everything single-threaded (thread
variables set to 1 before numpy loads). Figures are medians over repeats.
Run: ``.venv/bin/python -m bench.bench_sim``.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS", "NUMEXPR_NUM_THREADS"):
    os.environ[_var] = "1"
os.environ.setdefault("SDL_VIDEODRIVER", "dummy")
os.environ.setdefault("PYGAME_HIDE_SUPPORT_PROMPT", "1")

import statistics  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import gymnasium as gym  # noqa: E402
import numpy as np  # noqa: E402

import mindmeld_lfd  # noqa: E402,F401  (registers the env)
from bench._record import record  # noqa: E402
from mindmeld_lfd.sim.batch import DriveToBallBatch  # noqa: E402
from mindmeld_lfd.sim.camera import CameraConfig  # noqa: E402
from mindmeld_lfd.sim.scene import get_scene  # noqa: E402

COMMAND = ".venv/bin/python -m bench.bench_sim"
SCENE = "test_1"
REPEATS = 7


def _clock():
    """(wall, CPU) seconds: CPU time is what one core spent on us, unaffected by other jobs' queueing."""
    return np.array([time.perf_counter(), time.process_time()])


def _median_rate(run_once, repeats=REPEATS):
    """Median car-steps/s (wall, CPU) over repeats; ``run_once`` returns (car_steps, [wall, cpu] s)."""
    run_once()  # warm up
    rates = []
    for _ in range(repeats):
        steps, seconds = run_once()
        rates.append(steps / np.maximum(seconds, 1e-9))
    return np.median(np.array(rates), axis=0)


def _commands(n, t):
    return 300.0 * np.sin(0.3 * t + np.arange(n))


def ours_batch(n, camera: bool, steps: int):
    scene = get_scene(SCENE)
    batch = DriveToBallBatch(scene, n, camera=CameraConfig() if camera else None)
    rng = np.random.default_rng(0)
    # Spread the cars over the arena so the camera sees varied scenes (cars that crash freeze,
    # which costs the same: the batch always steps and renders all n).
    poses = np.stack([rng.uniform(4, 36, n), rng.uniform(4, 36, n), rng.uniform(-np.pi, np.pi, n)], axis=1)
    poses[0] = scene.start.as_array()

    def run_once():
        batch.reset(poses)
        started = _clock()
        for t in range(steps):
            batch.step(_commands(n, t))
        return n * steps, _clock() - started

    return _median_rate(run_once)


def ours_env(steps: int):
    env = gym.make("mindmeld_lfd/DriveToBall-v0", scene=SCENE)
    env.reset(seed=0)
    per_step = []

    def run_once():
        env.reset(seed=0)
        total = np.zeros(2)
        for t in range(steps):
            action = np.array([np.sin(0.3 * t) * 0.5], dtype=np.float32)
            started = _clock()
            _, _, terminated, truncated, _ = env.step(action)
            elapsed = _clock() - started
            total += elapsed
            per_step.append(elapsed[0])
            if terminated or truncated:
                env.reset()
        return steps, total

    rate = _median_rate(run_once)
    return rate, statistics.median(per_step)


def highway(image: bool, steps: int):
    import highway_env  # noqa: F401  (registers highway-v0)

    observation = (
        {
            "type": "GrayscaleObservation",
            "observation_shape": (64, 32),
            "stack_size": 1,
            "weights": [0.2989, 0.5870, 0.1140],
            "scaling": 1.75,
        }
        if image
        else {"type": "Kinematics"}
    )
    config = {
        "observation": observation,
        "action": {"type": "ContinuousAction"},
        "vehicles_count": 0,
        "controlled_vehicles": 1,
        "simulation_frequency": 40,
        "policy_frequency": 10,
        "duration": 10_000,
        "offscreen_rendering": True,
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        env = gym.make("highway-v0", config=config)
        env.reset(seed=0)
    resets = [0]

    def run_once():
        env.reset(seed=0)
        total = np.zeros(2)
        for t in range(steps):
            action = np.array([0.0, 0.1 * np.sin(0.3 * t)], dtype=np.float32)
            started = _clock()
            _, _, terminated, truncated, _ = env.step(action)
            total += _clock() - started
            if terminated or truncated:
                resets[0] += 1
                env.reset()
        return steps, total

    rate = _median_rate(run_once, repeats=5)
    assert len(env.unwrapped.road.vehicles) == 1  # one car, nothing else on the road
    return rate, resets[0]


def main() -> None:
    rows = {}
    rows["ours, batch 1, camera (gymnasium.make env)"], env_step = ours_env(200)
    rows["ours, batch 1, camera (DriveToBallBatch)"] = ours_batch(1, True, 200)
    rows["ours, batch 1, no camera"] = ours_batch(1, False, 200)
    rows["ours, batch 256, camera"] = ours_batch(256, True, 20)
    rows["ours, batch 256, no camera"] = ours_batch(256, False, 40)
    hw_image, image_resets = highway(True, 100)
    hw_kin, kin_resets = highway(False, 40)
    rows["highway-env highway-v0, 1 car, 64x32 grayscale image obs"] = hw_image
    rows["highway-env highway-v0, 1 car, kinematics obs"] = hw_kin

    load = os.getloadavg()[0]
    lines = [
        "| configuration | car-steps/s, wall (median) | car-steps/s, CPU time (median) "
        "| vs highway-env image obs (CPU) |",
        "|---|---:|---:|---:|",
    ]
    for name, (wall, cpu) in rows.items():
        lines.append(f"| {name} | {wall:,.0f} | {cpu:,.0f} | {cpu / hw_image[1]:,.1f}x |")
    batch_cam = rows["ours, batch 256, camera"]
    env_rate = rows["ours, batch 1, camera (gymnasium.make env)"]
    lines += [
        "",
        f"- Single env step with camera (`gymnasium.make`, median over {REPEATS * 200} steps, wall clock): "
        f"**{env_step * 1e3:.3f} ms**; from CPU time {1e3 / env_rate[1]:.3f} ms "
        f"(goal < 1 ms: {'met' if min(env_step, 1 / env_rate[1]) < 1e-3 else 'NOT met'}).",
        f"- Batch 256 with camera: **{batch_cam[0]:,.0f} car-steps/s wall, {batch_cam[1]:,.0f} per CPU second** "
        f"(goal >= 20,000 on one core: {'met' if batch_cam[1] >= 20_000 else 'NOT met'} by CPU time, "
        f"{'met' if batch_cam[0] >= 20_000 else 'not met'} by wall clock).",
        f"- Ratio to highway-env at one car (CPU time): env with camera "
        f"{env_rate[1] / hw_image[1]:.1f}x its image-observation step, "
        f"{rows['ours, batch 1, no camera'][1] / hw_kin[1]:.1f}x its kinematics step; "
        f"batch 256 with camera {batch_cam[1] / hw_image[1]:.0f}x its image step rate.",
        f"- Scene `{SCENE}`; ours: 64 x 32 RGB camera, dt 0.1 s, 4 sub-steps. highway-env: policy 10 Hz, "
        f"simulation 40 Hz, offscreen pygame, {image_resets + kin_resets} episode resets during timing.",
        f"- One core (thread variables = 1). The machine is shared (1-minute load average {load:.1f} on "
        f"{os.cpu_count()} cores during this run): wall-clock rates include waiting for the CPU, CPU-time "
        "rates do not; compare ratios within one run.",
    ]
    body = "\n".join(lines)
    print(body)
    record("sim", "Simulator: car-steps/s with and without the camera vs highway-env (issue 2)", COMMAND, body)


if __name__ == "__main__":
    main()
