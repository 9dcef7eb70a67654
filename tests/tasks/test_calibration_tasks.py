"""The calibration task set: 16 seeded rollouts, their optimal labels, the folder format and the CLI."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from mindmeld_lfd.cli import main
from mindmeld_lfd.errors import ConfigError, DatasetError
from mindmeld_lfd.expert.oracle import LabelOracle
from mindmeld_lfd.sim.car import CarConfig
from mindmeld_lfd.sim.scene import CALIBRATION_SCENES, TEST_SCENES, get_scene
from mindmeld_lfd.tasks.calibration import (
    BEHAVIOURS,
    CalibrationConfig,
    TaskPlan,
    build_task_set,
    draw_parameters,
    generate_rollout,
    obstacle_center,
    pure_pursuit_command,
    reference_path,
    simulate_rollout,
)
from mindmeld_lfd.tasks.io import FORMAT_VERSION, ROLLOUT_COLUMNS, load_task_set, write_task_set

ROLLOUT_ARRAYS = (
    "step",
    "time",
    "pose",
    "speed",
    "acceleration",
    "yaw_rate",
    "wheel",
    "command",
    "optimal_label",
    "final_pose",
)


@pytest.fixture(scope="module")
def cache_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("oracle_cache")


@pytest.fixture(scope="module")
def task_set(cache_dir):
    return build_task_set(CalibrationConfig(seed=0), cache_dir=cache_dir)


@pytest.fixture(scope="module")
def task_dir(task_set, tmp_path_factory):
    folder = tmp_path_factory.mktemp("tasks")
    write_task_set(task_set, folder)
    return folder


# ------------------------------------------------------------ the set
def test_sixteen_tasks_four_practice_one_per_scene(task_set):
    assert len(task_set.tasks) == 16
    assert [t.name for t in task_set.tasks] == [f"task_{i:02d}" for i in range(1, 17)]
    assert [t.practice for t in task_set.tasks] == [True] * 4 + [False] * 12
    assert sorted(t.scene.name for t in task_set.practice_tasks) == sorted(CALIBRATION_SCENES)
    assert len(task_set.training_tasks) == 12
    for scene in CALIBRATION_SCENES:
        assert sum(t.scene.name == scene for t in task_set.tasks) == 4
    assert {t.behaviour for t in task_set.tasks} == set(BEHAVIOURS)


def test_outcomes_are_mixed_and_true_to_the_physics(task_set):
    outcomes = [t.outcome for t in task_set.tasks]
    assert outcomes.count("goal") >= 5 and outcomes.count("collision") >= 5
    car = task_set.config.car_config()
    for t in task_set.tasks:
        r, scene = t.rollout, t.scene
        assert t.outcome == task_set.config.plan[t.index].outcome
        # Every shown state is free; the state after the last command is what ended the rollout.
        assert not scene.collides(r.pose, car).any(), t.name
        assert not scene.goal_reached(r.pose, car).any(), t.name
        assert bool(scene.collides(r.final_pose, car)[0]) is (t.outcome == "collision"), t.name
        assert bool(scene.goal_reached(r.final_pose, car)[0]) is (t.outcome == "goal"), t.name


def test_each_rollout_lasts_8_to_20_seconds_at_dt_01(task_set):
    for t in task_set.tasks:
        r = t.rollout
        assert r.dt == pytest.approx(0.1)
        assert 8.0 - 1e-9 <= r.duration <= 20.0 + 1e-9, (t.name, r.duration)
        np.testing.assert_array_equal(r.step, np.arange(r.length))
        np.testing.assert_allclose(r.time, 0.1 * np.arange(r.length), atol=1e-12)
        np.testing.assert_allclose(r.speed, task_set.config.speed)
        assert r.pose.shape == (r.length, 3) and r.optimal_label.shape == (r.length,)
        assert np.all(np.abs(r.command) <= 540.0) and np.all(np.abs(r.optimal_label) <= 540.0)
        np.testing.assert_array_equal(r.pose[0], t.scene.start.as_array())


def test_wheel_follows_command_within_the_rate_limit(task_set):
    limit = CarConfig().max_wheel_rate_deg * 0.1
    for t in task_set.tasks:
        r = t.rollout
        assert np.all(np.abs(np.diff(r.wheel)) <= limit + 1e-9)
        # The wheel moves toward the previous command each step.
        moved = np.diff(r.wheel)
        toward = np.sign(r.command[:-1] - r.wheel[:-1])
        assert np.all(moved * toward >= -1e-9)


def _distance_to_path(poses: np.ndarray, path: np.ndarray) -> np.ndarray:
    return np.min(np.hypot(poses[:, None, 0] - path[None, :, 0], poses[:, None, 1] - path[None, :, 1]), axis=1)


def _pursue_path(rollout, path, lookahead: float, car, spacing: float = 0.25) -> np.ndarray:
    """The unperturbed robot's wheel command at each shown pose: pure pursuit of the path point a
    look-ahead beyond the nearest one."""
    out = []
    for pose in rollout.pose:
        nearest = int(np.argmin(np.hypot(path[:, 0] - pose[0], path[:, 1] - pose[1])))
        out.append(pure_pursuit_command(pose, path[min(nearest + int(round(lookahead / spacing)), len(path) - 1)], car))
    return np.array(out)


def test_each_behaviour_shows_on_its_rollouts(task_set):
    """What the person sees: a drift drifts, a late turn turns late, a wrong way steers against the path, a
    switch to an obstacle steers at it; measured on the rollouts against the unperturbed pursuit of the path."""
    car = task_set.config.car_config()
    seen = set()
    for t in task_set.tasks:
        r, p = t.rollout, t.parameters
        path = reference_path(t.scene, task_set.config.path_clearance)
        pursuit = _pursue_path(r, path, p["lookahead"], car)
        off_path = _distance_to_path(r.pose, path)
        seen.add(t.behaviour)
        if t.behaviour == "reaches_ball":
            assert t.outcome == "goal" and off_path.max() < 0.6, t.name
        elif t.behaviour == "drifts_wide":
            # the robot gives a fraction of the pursuit command and ends up off the path
            slope = float(np.dot(r.command, pursuit) / np.dot(pursuit, pursuit))
            assert slope < 0.65 and slope == pytest.approx(p["gain"], abs=0.05), t.name
            assert off_path.mean() > 0.5, t.name
        elif t.behaviour == "turns_late":
            # its command is the pursuit command of `delay` seconds before: the best-matching lag is the delay
            lags = np.arange(0, 31)
            match = [np.corrcoef(r.command[lag:], pursuit[: len(pursuit) - lag])[0, 1] for lag in lags]
            assert lags[int(np.argmax(match))] * r.dt == pytest.approx(p["delay"], abs=0.15), t.name
            assert p["delay"] >= 0.6
        elif t.behaviour == "wrong_way":
            mirrored = (r.time >= p["mirror_start"]) & (r.time < p["mirror_start"] + p["mirror_duration"])
            before = r.time < p["mirror_start"]
            assert mirrored.sum() >= 10 and np.corrcoef(r.command[mirrored], pursuit[mirrored])[0, 1] < -0.8, t.name
            if before.sum() >= 5:
                assert np.corrcoef(r.command[before], pursuit[before])[0, 1] > 0.8, t.name
        elif t.behaviour == "heads_for_obstacle":
            centre = obstacle_center(t.scene, int(p["obstacle"]))
            at_obstacle = np.clip(
                p["gain"] * np.array([pure_pursuit_command(q, centre, car) for q in r.pose]), -540, 540
            )
            along_path = np.clip(p["gain"] * pursuit, -540, 540)
            after = r.time >= p["switch_time"]
            miss_obstacle, miss_path = np.abs(r.command - at_obstacle), np.abs(r.command - along_path)
            # after the switch it steers at the obstacle, before it at the path
            assert np.median(miss_obstacle[after]) * 3 < np.median(miss_path[after]), t.name
            assert np.median(miss_path[~after]) * 3 < np.median(miss_obstacle[~after]), t.name
            assert t.outcome == "collision"
    assert seen == set(BEHAVIOURS)


def test_optimal_labels_are_the_oracles_labels(task_set, cache_dir):
    for scene_name in CALIBRATION_SCENES:
        oracle = LabelOracle(get_scene(scene_name), config=task_set.oracle_config, cache_dir=cache_dir)
        for t in (t for t in task_set.tasks if t.scene.name == scene_name):
            np.testing.assert_array_equal(
                t.rollout.optimal_label, oracle.rollout_labels(t.rollout.pose, t.rollout.speed, t.rollout.wheel)
            )


def test_optimal_labels_match_a_fresh_oracle_without_cache(task_set):
    """Not only what the cache returns: a fresh in-memory oracle computes the same labels."""
    task = task_set.tasks[0]
    oracle = LabelOracle(task.scene, config=task_set.oracle_config, persist=False)
    rollout = task.rollout
    fresh = oracle.rollout_labels(rollout.pose, rollout.speed, rollout.wheel)
    np.testing.assert_array_equal(rollout.optimal_label, fresh)


def test_same_seed_gives_bit_identical_rollouts(task_set, cache_dir):
    again = build_task_set(CalibrationConfig(seed=0), cache_dir=cache_dir)
    for a, b in zip(task_set.tasks, again.tasks):
        assert a.parameters == b.parameters and a.outcome == b.outcome
        for name in ROLLOUT_ARRAYS:
            x, y = getattr(a.rollout, name), getattr(b.rollout, name)
            assert x.dtype == y.dtype and x.tobytes() == y.tobytes(), (a.name, name)


def test_another_seed_gives_other_rollouts_with_the_same_plan():
    config = CalibrationConfig(seed=5)
    rollout0, outcome0, params0 = generate_rollout(1, CalibrationConfig(seed=0))
    rollout5, outcome5, params5 = generate_rollout(1, config)
    assert outcome0 == outcome5 == config.plan[1].outcome
    assert params0 != params5
    assert rollout0.length != rollout5.length or not np.array_equal(rollout0.command, rollout5.command)


# ------------------------------------------------------------ the scripted robot
def test_pure_pursuit_steers_toward_the_target():
    car = CarConfig()
    pose = np.array([0.0, 0.0, 0.0])
    assert pure_pursuit_command(pose, np.array([5.0, 2.0]), car) > 0  # target on the left -> left
    assert pure_pursuit_command(pose, np.array([5.0, -2.0]), car) < 0
    assert pure_pursuit_command(pose, np.array([5.0, 0.0]), car) == pytest.approx(0.0)
    # delta = atan(2 L sin(alpha) / l_d), wheel = 15 delta
    target = np.array([3.0, 4.0])
    alpha, distance = np.arctan2(4.0, 3.0), 5.0
    expected = np.degrees(np.arctan(2 * 2.5 * np.sin(alpha) / distance)) * 15.0
    assert pure_pursuit_command(pose, target, car) == pytest.approx(expected)


def test_reference_path_is_smooth_clear_and_joins_start_to_goal():
    for name in CALIBRATION_SCENES:
        scene = get_scene(name)
        path = reference_path(scene, 2.6)
        np.testing.assert_allclose(path[0], [scene.start.x, scene.start.y])
        np.testing.assert_allclose(path[-1], [scene.goal.x, scene.goal.y])
        steps = np.hypot(*np.diff(path, axis=0).T)
        assert steps.max() <= 0.26
        # Away from the ball the followed path keeps more than half the car's width from obstacles.
        far = np.hypot(path[:, 0] - scene.goal.x, path[:, 1] - scene.goal.y) > 4.0
        assert scene.signed_distance(path[far]).min() > 1.2


def test_unperturbed_robot_stays_near_its_path():
    config = CalibrationConfig()
    scene = get_scene("calibration_2")
    path = reference_path(scene, config.path_clearance)
    params = draw_parameters("reaches_ball", np.random.default_rng(0), scene, config.lookahead)
    params.update(gain=1.0, noise_deg=0.0)
    rollout, outcome = simulate_rollout(scene, path, params, config)
    assert outcome == "goal"
    offsets = [np.hypot(*(path - p[:2]).T).min() for p in rollout.pose]
    assert max(offsets) < 1.0


def test_impossible_plan_raises_config_error_naming_the_task():
    config = CalibrationConfig(
        plan=(TaskPlan("calibration_1", "heads_for_obstacle", "timeout"),), practice_tasks=1, max_attempts=3
    )
    with pytest.raises(ConfigError, match=r"task_01 \(heads_for_obstacle in calibration_1\)"):
        generate_rollout(0, config)


@pytest.mark.parametrize(
    "overrides, field",
    [
        (dict(plan=(TaskPlan("calibration_1", "dance", "goal"),), practice_tasks=0), "behaviour"),
        (dict(plan=(TaskPlan("calibration_1", "wrong_way", "lost"),), practice_tasks=0), "outcome"),
        (dict(practice_tasks=17), "practice_tasks"),
        (dict(min_duration=25.0), "min_duration"),
        (dict(speed=0.0), "speed"),
    ],
)
def test_bad_config_names_the_field(overrides, field):
    with pytest.raises(ConfigError, match=field):
        CalibrationConfig(**overrides)


def test_test_tasks_are_the_harder_scenes(task_set):
    assert [t.scene_name for t in task_set.test_tasks] == list(TEST_SCENES)
    for t in task_set.test_tasks:
        assert t.start == get_scene(t.scene_name).start
        assert t.time_limit == get_scene(t.scene_name).time_limit > 20.0


# ------------------------------------------------------------ the folder
def test_write_then_load_round_trip(task_set, task_dir):
    back = load_task_set(task_dir)
    assert back.config == task_set.config
    assert back.oracle_config == task_set.oracle_config
    assert back.test_tasks == task_set.test_tasks
    for a, b in zip(task_set.tasks, back.tasks):
        assert (a.name, a.index, a.behaviour, a.outcome, a.practice) == (
            b.name,
            b.index,
            b.behaviour,
            b.outcome,
            b.practice,
        )
        assert a.scene == b.scene and a.parameters == b.parameters
        for name in ROLLOUT_ARRAYS:
            assert getattr(a.rollout, name).tobytes() == getattr(b.rollout, name).tobytes(), (a.name, name)


def test_folder_layout(task_dir):
    index = json.loads((task_dir / "tasks.json").read_text())
    assert index["format_version"] == FORMAT_VERSION
    assert index["config"]["seed"] == 0 and len(index["config"]["plan"]) == 16
    assert index["car"]["cruise_speed"] == 3.0
    assert {"cost_to_go", "horizon", "car", "switch_margin"} <= set(index["oracle_config"])
    assert len(index["tasks"]) == 16 and index["tasks"][0]["scene"]["name"] == "calibration_1"
    frame = pd.read_parquet(task_dir / "rollouts" / "task_01.parquet")
    assert list(frame.columns) == list(ROLLOUT_COLUMNS)
    assert len(frame) == index["tasks"][0]["steps"]


def _copy(task_dir, tmp_path):
    import shutil

    target = tmp_path / "copy"
    shutil.copytree(task_dir, target)
    return target


def test_load_refuses_missing_folder_and_index(tmp_path):
    with pytest.raises(DatasetError, match="no such folder"):
        load_task_set(tmp_path / "nothing")
    (tmp_path / "tasks.parquet").write_text("a file")
    with pytest.raises(DatasetError, match="tasks.parquet: a file, not a task-set folder"):
        load_task_set(tmp_path / "tasks.parquet")
    with pytest.raises(DatasetError, match=r"tasks\.json: missing"):
        load_task_set(tmp_path)


def test_load_refuses_another_format_version(task_dir, tmp_path):
    folder = _copy(task_dir, tmp_path)
    index = json.loads((folder / "tasks.json").read_text())
    index["format_version"] = 99
    (folder / "tasks.json").write_text(json.dumps(index))
    with pytest.raises(DatasetError, match=r"format version 99.*reads version 1"):
        load_task_set(folder)


def test_load_refuses_missing_rollout_table(task_dir, tmp_path):
    folder = _copy(task_dir, tmp_path)
    (folder / "rollouts" / "task_07.parquet").unlink()
    with pytest.raises(DatasetError, match=r"task_07\.parquet: missing rollout table of task 'task_07'"):
        load_task_set(folder)


def test_load_refuses_missing_column_and_wrong_length(task_dir, tmp_path):
    folder = _copy(task_dir, tmp_path)
    path = folder / "rollouts" / "task_03.parquet"
    frame = pd.read_parquet(path)
    frame.drop(columns=["optimal_label"]).to_parquet(path, index=False)
    with pytest.raises(DatasetError, match=r"task_03\.parquet: missing column 'optimal_label'"):
        load_task_set(folder)
    frame.iloc[:-1].to_parquet(path, index=False)
    with pytest.raises(DatasetError, match=r"task_03\.parquet: \d+ rows, but .* has \d+ steps"):
        load_task_set(folder)
    bad = frame.copy()
    bad.loc[5, "command"] = np.nan
    bad.to_parquet(path, index=False)
    with pytest.raises(DatasetError, match=r"row 6, column 'command'"):
        load_task_set(folder)


def test_interrupted_rebuild_is_refused(task_set, task_dir, tmp_path, monkeypatch):
    folder = _copy(task_dir, tmp_path)
    import mindmeld_lfd.tasks.io as io

    def fail(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(io, "rollout_frame", fail)
    with pytest.raises(OSError):
        write_task_set(task_set, folder)
    with pytest.raises(DatasetError, match="not a .*complete.* task set"):
        load_task_set(folder)


# ------------------------------------------------------------ the command line
def test_cli_show_prints_every_task(task_dir, task_set, capsys):
    assert main(["tasks", "show", str(task_dir)]) == 0
    out = capsys.readouterr().out.splitlines()
    assert out[0].split() == ["task", "scene", "behaviour", "steps", "seconds", "outcome", "practice"]
    rows = [line.split() for line in out[1:17]]
    assert [r[0] for r in rows] == [t.name for t in task_set.tasks]
    assert [int(r[3]) for r in rows] == [t.rollout.length for t in task_set.tasks]
    assert [r[6] for r in rows] == ["yes"] * 4 + ["no"] * 12
    assert "test_1" in out[17]


def test_cli_errors_exit_2_with_one_line(tmp_path, capsys):
    assert main(["tasks", "show", str(tmp_path / "none")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "no such folder" in err[0]


def test_cli_render_writes_a_contact_sheet(task_dir, tmp_path, capsys):
    import matplotlib.image

    out = tmp_path / "sheet.png"
    assert main(["tasks", "render", str(task_dir), "--out", str(out)]) == 0
    image = matplotlib.image.imread(out)
    assert image.shape[0] > 2000 and image.shape[1] > 1500
    # Not a blank page: the ball's orange appears.
    orange = (image[..., 0] > 0.9) & (image[..., 1] > 0.4) & (image[..., 1] < 0.6) & (image[..., 2] < 0.2)
    assert orange.sum() > 1000
    assert main(["tasks", "render", str(task_dir), "--out", str(tmp_path / "sheet.jpg")]) == 2


def test_cli_build_writes_a_loadable_folder(tmp_path, cache_dir, task_set, capsys):
    out = tmp_path / "built"
    assert main(["tasks", "build", "--out", str(out), "--seed", "0", "--cache-dir", str(cache_dir)]) == 0
    assert "wrote 16 calibration tasks" in capsys.readouterr().out
    back = load_task_set(out)
    assert [t.rollout.command.tobytes() for t in back.tasks] == [t.rollout.command.tobytes() for t in task_set.tasks]


# ------------------------------------------------------------ a refused or failed write loses nothing
def _snapshot(folder):
    """Every file under ``folder`` (hidden ones included) with its bytes; folders as None."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None) for p in sorted(folder.rglob("*"))}


@pytest.mark.parametrize(
    "obstacle, named",
    [
        ("rollouts-file", "rollouts: is a file"),
        ("index-folder", "tasks.json: is a folder"),
        ("table-folder", "task_05.parquet: is a folder"),
        ("index-tmp-folder", "tasks.json.tmp: is a folder"),
    ],
)
def test_write_task_set_refused_leaves_the_old_set_as_it_was(task_set, task_dir, tmp_path, obstacle, named):
    folder = _copy(task_dir, tmp_path)
    if obstacle == "rollouts-file":
        import shutil

        shutil.rmtree(folder / "rollouts")
        (folder / "rollouts").write_text("in the way")
    elif obstacle == "index-folder":
        (folder / "tasks.json").unlink()
        (folder / "tasks.json").mkdir()
    elif obstacle == "table-folder":
        (folder / "rollouts" / "task_05.parquet").unlink()
        (folder / "rollouts" / "task_05.parquet").mkdir()
    else:
        (folder / "tasks.json.tmp").mkdir()
    before = _snapshot(folder)
    with pytest.raises((DatasetError, OSError)) as refused:
        write_task_set(task_set, folder)
    assert _snapshot(folder) == before  # every old file still there, byte for byte
    assert isinstance(refused.value, DatasetError) and named in str(refused.value)
    if obstacle != "index-folder":
        assert before["tasks.json"] == (task_dir / "tasks.json").read_bytes()


def test_cli_build_refused_keeps_the_old_index(tmp_path, task_dir, cache_dir, capsys):
    folder = tmp_path / "T1"
    folder.mkdir()
    index = (task_dir / "tasks.json").read_bytes()
    (folder / "tasks.json").write_bytes(index)
    (folder / "rollouts").touch()
    assert main(["tasks", "build", "--out", str(folder), "--seed", "0", "--cache-dir", str(cache_dir)]) == 2
    assert sorted(p.name for p in folder.iterdir()) == ["rollouts", "tasks.json"]
    assert (folder / "tasks.json").read_bytes() == index
    err = capsys.readouterr().err.strip().splitlines()
    assert err[-1].startswith("mindmeld-lfd: error: ") and f"{folder / 'rollouts'}: is a file" in err[-1]
    assert "Traceback" not in "\n".join(err)


def test_rebuild_over_an_old_set_replaces_every_file(task_set, task_dir, tmp_path):
    folder = _copy(task_dir, tmp_path)
    index = json.loads((folder / "tasks.json").read_text())
    index["test_tasks"] = []
    (folder / "tasks.json").write_text(json.dumps(index))
    stale = folder / "rollouts" / "task_09.parquet"
    pd.read_parquet(stale).iloc[:3].to_parquet(stale, index=False)
    write_task_set(task_set, folder)
    assert _snapshot(folder) == _snapshot(task_dir)  # no .tmp left, every table and the index as a fresh write
    assert len(load_task_set(folder).test_tasks) == len(task_set.test_tasks) == 1


# ------------------------------------------------------------ simulate calibration writes all four files or none
SIMULATE_OUTPUTS = ("calibration.parquet", "styles.parquet", "config.json", "teachers.png")


def _simulate(task_dir, out, seed=0):
    return main(
        ["simulate", "calibration", "--participants", "2", "--seed", str(seed), "--tasks", str(task_dir)]
        + ["--out", str(out)]
    )


@pytest.mark.parametrize("in_the_way", SIMULATE_OUTPUTS)
def test_cli_simulate_calibration_refuses_a_folder_in_the_way_and_writes_nothing(
    task_dir, tmp_path, capsys, in_the_way
):
    out = tmp_path / "OUT"
    out.mkdir()
    for name in SIMULATE_OUTPUTS:  # a previous run's files, and a folder where one of them goes
        if name == in_the_way:
            (out / name).mkdir()
        else:
            (out / name).write_bytes(b"previous run: " + name.encode())
    before = _snapshot(out)
    assert _simulate(task_dir, out) == 2
    assert _snapshot(out) == before  # 3 old files byte for byte, no new or temporary file
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"{out / in_the_way} is a folder" in err[0] and "nothing was written" in err[0]


def test_cli_simulate_calibration_failed_write_keeps_the_previous_run(task_dir, tmp_path, capsys, monkeypatch):
    import errno

    import mindmeld_lfd.teachers.figures as figures

    out = tmp_path / "OUT"
    assert _simulate(task_dir, out, seed=0) == 0
    first = _snapshot(out)
    assert sorted(first) == sorted(SIMULATE_OUTPUTS)
    plot = figures.plot_teachers

    def refused(frame, styles, path, **kwargs):  # the last of the four files fails, half written
        plot(frame, styles, path, **kwargs)
        raise PermissionError(errno.EACCES, "Permission denied", str(path))

    monkeypatch.setattr(figures, "plot_teachers", refused)
    capsys.readouterr()
    assert _simulate(task_dir, out, seed=1) == 2
    assert "Permission denied" in capsys.readouterr().err
    assert _snapshot(out) == first  # seed 0's labels and styles, together; no temporary file left
    fresh = tmp_path / "new" / "run"
    assert _simulate(task_dir, fresh, seed=1) == 2
    assert not (tmp_path / "new").exists()  # the folders it created are gone again
    monkeypatch.setattr(figures, "plot_teachers", plot)
    assert _simulate(task_dir, out, seed=1) == 0
    second = _snapshot(out)
    assert sorted(second) == sorted(SIMULATE_OUTPUTS)
    assert all(second[name] != first[name] for name in ("calibration.parquet", "styles.parquet", "config.json"))
    assert json.loads(second["config.json"])["seed"] == 1
