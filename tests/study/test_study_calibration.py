"""The calibration protocol: 16 replayed tasks labelled through the teacher interface, committed, resumable."""

import numpy as np
import pytest

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.study import calibration
from mindmeld_lfd.teachers import Population, Teacher, Truth, record_calibration


def _store(tmp_path, task_set, participants):
    store = StudyStore.create(tmp_path / "study.db")
    calibration.ensure_study(store, task_set, seed=2)
    calibration.add_participants(store, calibration.DEFAULT_STUDY, participants)
    return store


def _truth(task_set):
    return Truth(recorded={t.name: t.rollout.optimal_label for t in task_set.tasks})


class CutOff(Teacher):
    """A person whose connection drops after ``ticks`` ticks of task ``task``."""

    def __init__(self, inner, task, ticks):
        self.inner, self.task, self.ticks, self.current, self.seen = inner, task, ticks, None, 0

    def begin_episode(self, episode):
        self.current, self.seen = episode.name, 0
        self.inner.begin_episode(episode)

    def act(self, observation):
        if self.current == self.task and self.seen == self.ticks:
            raise ConnectionError("socket closed")
        self.seen += 1
        return self.inner.act(observation)

    def end_episode(self):
        self.inner.end_episode()


def test_a_synthetic_teacher_labels_all_16_tasks_as_the_simulation_does(tmp_path, task_set):
    store = _store(tmp_path, task_set, ["p001"])
    population = Population(1, seed=5)
    committed = []
    result = calibration.run_calibration(
        store,
        "mindmeld-calibration",
        "p001",
        population.teacher(0, _truth(task_set)),
        task_set,
        seed=2,
        on_trial=lambda task, trial_id: committed.append(task),
    )
    assert result.status == "complete" and len(result.done) == 16 and result.remaining == ()
    assert committed == [t.name for t in task_set.tasks]
    trials = store.trials("mindmeld-calibration", kind="calibration")
    assert len(trials) == 16 and set(trials["condition"]) == {"none"}
    expected, _ = record_calibration(population, task_set, seed=2)  # the simulated study's own recorder
    ticks = store.ticks("mindmeld-calibration", kind="calibration")
    assert len(ticks) == sum(t.rollout.length for t in task_set.tasks) == len(expected)
    merged = ticks.merge(expected, left_on=["task", "tick"], right_on=["task", "step"])
    assert len(merged) == len(expected)
    np.testing.assert_array_equal(merged["label"], merged["label_0"])
    np.testing.assert_array_equal(merged["optimal"], merged["truth_0"])
    np.testing.assert_array_equal(merged["x"], merged["state_x"])
    np.testing.assert_array_equal(merged["wheel"], merged["state_wheel"])
    for task in task_set.tasks:
        row = trials[trials["task"] == task.name].iloc[0]
        assert row["steps"] == task.rollout.length
        assert row["goal_reached"] == (task.outcome == "goal") and row["collided"] == (task.outcome == "collision")
        assert row["duration"] == pytest.approx(task.rollout.duration)


def test_a_participant_cut_off_mid_task_resumes_there_without_loss_or_duplicate(tmp_path, task_set, monkeypatch):
    from mindmeld_lfd.analysis.software import software_changes
    from mindmeld_lfd.provenance import software_versions

    store = _store(tmp_path, task_set, ["p001"])
    population = Population(1, seed=5)
    cut = CutOff(population.teacher(0, _truth(task_set)), "task_07", ticks=30)
    with pytest.raises(ConnectionError):
        calibration.run_calibration(store, "mindmeld-calibration", "p001", cut, task_set, seed=2)
    now = calibration.progress(store, "mindmeld-calibration", "p001", task_set)
    assert now.status == "in_progress" and len(now.done) == 6 and now.remaining[0] == "task_07"
    assert len(store.trials("mindmeld-calibration")) == 6
    resumed = CutOff(population.teacher(0, _truth(task_set)), "none", ticks=0)
    import mindmeld_lfd.store.store as store_module  # resumed by a server upgraded in between

    monkeypatch.setattr(store_module, "software_versions", lambda: {**software_versions(), "numpy": "99.0"})
    shown = []
    resumed.begin_episode = lambda episode: (shown.append(episode.name), CutOff.begin_episode(resumed, episode))
    result = calibration.run_calibration(store, "mindmeld-calibration", "p001", resumed, task_set, seed=2)
    assert result.status == "complete"
    assert shown == [t.name for t in task_set.tasks][6:]  # resumed at task_07, the one cut off
    assert software_changes(store.events("mindmeld-calibration")) == {"p001": [f"numpy {np.__version__} -> 99.0"]}
    trials = store.trials("mindmeld-calibration")
    assert len(trials) == 16 and trials["task"].is_unique
    expected, _ = record_calibration(population, task_set, seed=2)
    got = store.ticks("mindmeld-calibration", kind="calibration")
    for task in ("task_06", "task_07", "task_08"):
        np.testing.assert_array_equal(
            got[got["task"] == task]["label"].to_numpy(), expected[expected["task"] == task]["label_0"].to_numpy()
        )
    again = calibration.run_calibration(store, "mindmeld-calibration", "p001", cut, task_set, seed=2)
    assert again.status == "complete" and len(store.trials("mindmeld-calibration")) == 16


class Constant(Teacher):
    def __init__(self, value):
        self.value = value

    def act(self, observation):
        return self.value


@pytest.mark.parametrize("value", [float("nan"), float("inf"), 540.5, -1e9, "12"])
def test_a_label_that_is_no_wheel_angle_is_refused_and_nothing_is_recorded(tmp_path, task_set, value):
    store = _store(tmp_path, task_set, ["p001"])
    with pytest.raises(ConfigError, match="task_01 tick 0: the teacher's label"):
        calibration.run_calibration(store, "mindmeld-calibration", "p001", Constant(value), task_set)
    assert len(store.trials("mindmeld-calibration")) == 0


def test_the_edge_of_the_wheel_range_is_a_label(tmp_path, task_set):
    store = _store(tmp_path, task_set, ["p001"])
    calibration.run_calibration(store, "mindmeld-calibration", "p001", Constant(-540.0), task_set)
    assert set(store.ticks("mindmeld-calibration")["label"]) == {-540.0}
