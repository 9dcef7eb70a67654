"""The learners: DAgger's aggregation, MIND MELD-DAgger's corrected labels, BC's demonstrations, evaluation."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch

from mindmeld_lfd.lfd import (
    LearnerConfig,
    Policy,
    PolicyConfig,
    TeacherLabels,
    bc,
    copy_policy,
    dagger,
    demonstration_transitions,
    evaluate,
    kept_steps,
    mindmeld_dagger,
    optimal_labels,
    oracle_dagger,
)
from mindmeld_lfd.meld import MindMeld, MindMeldConfig
from mindmeld_lfd.tasks.dataset import from_frame
from mindmeld_lfd.teachers import Observation, SyntheticTeacher, Teacher, TeacherStyle, Truth

QUICK = PolicyConfig(epochs=3, min_updates=0, warm_updates=0)
ONE_ROUND = LearnerConfig(rounds=1, time_limit=4.0)


def teacher_with_gain(gain, oracle, seed=0):
    return SyntheticTeacher(TeacherStyle(gain=gain), seed=seed, truth=Truth(oracle=oracle))


def test_dagger_dataset_grows_by_exactly_the_rolled_out_states(bend_scene, bend_oracle, bend_demonstration):
    teacher = teacher_with_gain(1.3, bend_oracle)
    policy = Policy(QUICK).fit(bend_demonstration)
    learner = dagger(bend_scene, teacher, policy, bend_demonstration, LearnerConfig(rounds=2, time_limit=4.0))
    sizes = [len(learner.dataset_)]
    for _ in range(2):
        record = learner.round()
        run = learner.trajectories_[-1]
        sizes.append(len(learner.dataset_))
        assert record.labels_added == run.steps == sizes[-1] - sizes[-2] > 0
        new = learner.dataset_.select(learner.dataset_.rounds == record.iteration)
        # the new rows are the rolled-out acting states (not the terminal one), in order
        np.testing.assert_array_equal(new.kinematics, run.kinematics[:-1])
        # ... labelled by the teacher through the interface: the gain times the optimal label along the rollout
        # (the oracle read at the actual wheel, with hysteresis: the o_t a study keeps beside the labels), saturated
        np.testing.assert_allclose(new.labels, np.clip(1.3 * optimal_labels(bend_oracle, run), -540, 540))
        assert record.evaluation.steps == run.steps
    # the initial demonstration is still there, first
    np.testing.assert_array_equal(learner.dataset_.labels[: sizes[0]], bend_demonstration.labels)
    assert [r.iteration for r in learner.records_] == [1, 2]
    assert policy.rounds_ == 3  # pi_0 and one retraining per round


def fit_gain_model() -> MindMeld:
    """A small MIND MELD meta-trained on pure-gain people (labels = gain * optimal, wheel degrees)."""
    rows = []
    for person, gain in {"a": 0.5, "b": 0.8, "c": 1.0, "d": 1.4, "e": 1.8}.items():
        for task in range(6):
            rng = np.random.default_rng(task)
            t = np.arange(60) * 0.1
            o = 400.0 * np.sin(t * rng.uniform(0.4, 1.2) + rng.uniform(0, 6))
            rows.append(
                pd.DataFrame(
                    {
                        "participant": person,
                        "task": f"task_{task}",
                        "step": np.arange(60),
                        "time": t,
                        "label_0": np.clip(gain * o, -540, 540),
                        "truth_0": o,
                    }
                )
            )
    config = MindMeldConfig(
        hidden_size=8,
        head_size=32,
        half_width=3,
        max_epochs=60,
        min_epochs=60,
        patience=60,
        batch_size=128,
        learning_rate=1e-2,
        embedding_learning_rate=5e-2,
        label_scale=(540.0,),
        action_low=(-540.0,),
        action_high=(540.0,),
        progress=False,
        seed=0,
        min_window_passes=0,  # the 60 epochs above (the default stretches a set this small to 4 x 60 epochs)
    )
    return MindMeld(config).fit(from_frame(pd.concat(rows, ignore_index=True), "gain people"))


@pytest.mark.slow
def test_mindmeld_dagger_aggregates_the_corrected_labels(bend_scene, bend_oracle, bend_demonstration):
    model = fit_gain_model()
    w = model.training_embedding("d").w  # the gain-1.4 person's embedding
    teacher = teacher_with_gain(1.4, bend_oracle)
    policy = Policy(QUICK).fit(bend_demonstration)
    learner = mindmeld_dagger(bend_scene, teacher, model, w, policy, bend_demonstration, ONE_ROUND, truth=bend_oracle)
    record = learner.round()
    run = learner.trajectories_[-1]
    new = learner.dataset_.select(learner.dataset_.rounds == 1)
    raw = np.clip(1.4 * optimal_labels(bend_oracle, run), -540, 540)  # o_t along the rollout
    np.testing.assert_allclose(new.raw_labels, raw)
    # the aggregated labels are exactly MIND MELD's a + d_hat of the teacher's labels ...
    np.testing.assert_array_equal(new.labels, model.correct(raw[:, None], w)[:, 0])
    # ... and closer to optimal than the teacher's own
    assert record.raw_mae > 25.0
    assert record.label_mae < 0.5 * record.raw_mae
    assert record.raw_bias > 20.0 and abs(record.label_bias) < 0.5 * record.raw_bias
    # the embedding matters: the gain-0.5 person's would push the labels the wrong way
    wrong = model.correct(raw[:, None], model.training_embedding("a").w)[:, 0]
    assert np.abs(wrong - new.optimal_labels).mean() > 2 * record.raw_mae


def test_oracle_dagger_labels_are_the_optimal_ones(bend_scene, bend_oracle, bend_demonstration):
    policy = Policy(QUICK).fit(bend_demonstration)
    learner = oracle_dagger(bend_scene, bend_oracle, policy, bend_demonstration, ONE_ROUND)
    record = learner.round()
    run = learner.trajectories_[-1]
    new = learner.dataset_.select(learner.dataset_.rounds == 1)
    s = run.states[:-1]
    np.testing.assert_array_equal(new.labels, bend_oracle.rollout_labels(s[:, :3], s[:, 3], s[:, 4]))
    assert record.label_mae == 0.0 and record.raw_mae == 0.0


def test_bc_adds_a_new_demonstration_each_round(bend_scene, bend_oracle, bend_demonstration):
    teacher = teacher_with_gain(0.9, bend_oracle)
    config = LearnerConfig(rounds=1, time_limit=8.0, seed=2)
    initial, first = demonstration_transitions(teacher, bend_scene, config, truth=bend_oracle)
    np.testing.assert_array_equal(initial.labels, first.commands)
    policy = Policy(QUICK).fit(initial)
    learner = bc(bend_scene, teacher, policy, initial, config, truth=bend_oracle)
    record = learner.round()
    added = learner.dataset_.select(learner.dataset_.rounds == 1)
    again, second = demonstration_transitions(teacher, bend_scene, config, truth=bend_oracle, round=1)
    # the round's data is the teacher's second drive (not the policy's rollout), labelled with its commands
    np.testing.assert_array_equal(added.labels, second.commands)
    np.testing.assert_array_equal(added.kinematics, second.kinematics[:-1])
    assert record.labels_added == second.steps
    assert record.raw_mae == pytest.approx(np.abs(again.labels - again.optimal_labels).mean())


class Recorder(Teacher):
    """A teacher that answers 100 deg and remembers what it was shown."""

    def __init__(self):
        self.calls: list = []

    def begin_episode(self, episode):
        self.calls.append(("begin", episode.mode, episode.name))

    def act(self, observation: Observation) -> float:
        self.calls.append(observation)
        return 100.0

    def end_episode(self):
        self.calls.append(("end",))


def test_labels_come_through_the_teacher_interface(bend_scene, bend_demonstration):
    policy = Policy(QUICK).fit(bend_demonstration)
    teacher = Recorder()
    learner = dagger(bend_scene, teacher, policy, bend_demonstration, ONE_ROUND)
    learner.round()
    run = learner.trajectories_[-1]
    assert teacher.calls[0] == ("begin", "live", "dagger-1") and teacher.calls[-1] == ("end",)
    shown = teacher.calls[1:-1]
    assert len(shown) == run.steps
    np.testing.assert_array_equal([o.wheel_command for o in shown], run.commands)  # the robot's own commands
    np.testing.assert_array_equal([o.pose for o in shown], run.poses[:-1])
    np.testing.assert_array_equal(learner.dataset_.labels[len(bend_demonstration) :], 100.0)
    assert TeacherLabels(teacher, bend_scene).labels(run, "again", 0)[0].shape == (run.steps,)


def test_evaluating_policies_together_equals_one_by_one(bend_scene, bend_demonstration):
    policies = [
        Policy(PolicyConfig(epochs=e, seed=s, min_updates=0)).fit(bend_demonstration)
        for e, s in ((1, 0), (20, 1), (40, 2))
    ]
    together = evaluate(policies, bend_scene)
    alone = [evaluate([p], bend_scene)[0] for p in policies]
    for (a, run_a), (b, run_b) in zip(together, alone, strict=True):
        assert a.outcome == b.outcome and a.steps == b.steps
        assert a.final_distance == pytest.approx(b.final_distance, abs=1e-6)
        np.testing.assert_allclose(run_a.commands, run_b.commands, atol=1e-3)
    assert {e.outcome for e, _ in together} >= {"goal"}
    copy = copy_policy(policies[0])
    copy.fit(bend_demonstration)
    assert policies[0].rounds_ == 1 and copy.rounds_ == 2


def test_crash_trim_drops_the_labels_before_a_collision(bend_scene, bend_oracle, bend_demonstration):
    policy = Policy(QUICK).fit(bend_demonstration)
    with torch.no_grad():
        policy.network_.head[-1].bias.fill_(-3.0)  # hard right: into the arena's wall
    config = LearnerConfig(rounds=1, time_limit=6.0, crash_trim=0.3)
    learner = oracle_dagger(bend_scene, bend_oracle, policy, bend_demonstration, config)
    record = learner.round()
    run = learner.trajectories_[-1]
    assert run.outcome == "collision" and run.steps > 5
    assert record.labels_added == run.steps - 3
    assert kept_steps(run, 0.0) == run.steps
    kept = learner.dataset_.select(learner.dataset_.rounds == 1)
    np.testing.assert_array_equal(kept.kinematics, run.kinematics[: run.steps - 3])


def test_exploring_rollouts_add_their_labelled_states(bend_scene, bend_oracle, bend_demonstration):
    policy = Policy(QUICK).fit(bend_demonstration)
    config = LearnerConfig(rounds=1, time_limit=4.0, explorations=2, exploration_noise=60.0)
    learner = oracle_dagger(bend_scene, bend_oracle, copy_policy(policy), bend_demonstration, config)
    extra = learner.explore(1)
    record = learner.round()
    run = learner.trajectories_[-1]
    assert len(extra) == 2 and record.labels_added == run.steps + sum(e.steps for e in extra)
    # the exploring cars were driven with noise: they differ from the evaluation rollout
    assert not np.allclose(extra[0].commands[:5], run.commands[:5])
    # every added state carries the oracle's label
    new = learner.dataset_.select(learner.dataset_.rounds == 1)
    np.testing.assert_allclose(new.labels, new.optimal_labels)
    assert record.collect_seconds > 0 and record.fit_seconds > 0
