"""The MIND MELD study for one person in the study app (or a bot over its socket), resumable at any trial.

The steps of :func:`mindmeld_lfd.study.mindmeld_study.run_test_participant`, in its order and
with its building blocks (the study config, the calibration trials, the embedding, ``pi_0``, the
learners of the three conditions and their trial records), with what a person adds around them:

1. consent (an event), demographics and the prior-experience scales (:mod:`~mindmeld_lfd.study.surveys`);
2. a free practice drive (kind ``demonstration``, task ``practice_drive``: the person drives a
   practice scene, nothing is learned from it);
3. the 4 practice + 12 calibration tasks (:mod:`~mindmeld_lfd.study.calibration`);
4. test group only: the embedding ``w^(p)``; the initial demonstration, driven live by the person
   (-> ``pi_0``); the three conditions in the participant's counterbalanced order, ``N`` iterations
   each (BC: the person drives again; DAgger and MIND MELD-DAgger: the policy drives and the person
   corrects), the policy retrained after each; after each condition its questionnaires
   (``jian_trust``, ``nasa_tlx``, ``godspeed``, named ``BASE:CONDITION``). Oracle-DAgger, which needs
   no person, is left to the simulated study.

Every trial is committed when the person's part of it ends, before the policy is retrained.
**Resume.** The store is the journal: a participant cut off anywhere resumes at the first trial not
recorded. Recorded steps are skipped; for the learning rounds, the policies are rebuilt by running
the same code again with a :class:`Journal` teacher that answers every recorded episode with the
labels stored for it (training and rollouts are seeded, so the rebuilt policy is the one the person
taught), and only the first unrecorded episode reaches the person.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

from mindmeld_lfd.errors import ConfigError, StoreError
from mindmeld_lfd.lfd import Learner, Policy, copy_policy, dagger, demonstration_transitions, mindmeld_dagger
from mindmeld_lfd.lfd.learners import demonstrate
from mindmeld_lfd.store import EmbeddingRecord, ParticipantRecord, StudyStore
from mindmeld_lfd.study import calibration, surveys
from mindmeld_lfd.study.calibration_data import calibration_dataset, corrected_labels
from mindmeld_lfd.study.counterbalance import condition_orders
from mindmeld_lfd.study.study_config import StudyConfig
from mindmeld_lfd.study.trial_records import KeptDemonstrations, lfd_trial, rollout_ticks, save_policy
from mindmeld_lfd.teachers.interface import Episode, Observation, Teacher

PROTOCOL = "mindmeld-study"
PRACTICE_DRIVE = "practice_drive"
PRE_SURVEYS = (surveys.DEMOGRAPHICS, "prior_experience")
POST_SURVEYS = ("jian_trust", "nasa_tlx", "godspeed")
EPISODE_OF_ROUND = {"bc": "demonstration-{n}", "dagger": "dagger-{n}", "mindmeld": "mindmeld-{n}"}
"""The teacher episode of each condition's iteration ``n`` (the names the learners give them)."""


class Declined(Exception):
    """The participant did not consent: the protocol stops, nothing but the answer is stored."""


@dataclass
class Person:
    """A participant as the protocol sees one: a teacher at the wheel, a respondent to forms, and a notice board."""

    teacher: Teacher
    respondent: surveys.Respondent
    notify: Callable[[str, str], None] = lambda step, text: None
    """``notify(step, text)``: what happens now (``training``: the robot is learning), for the person's screen."""
    on_trial: Callable[[str], None] = lambda task: None
    """Called with the task's name after each trial is committed."""
    feedback: Callable[[int, str | None], None] = lambda round, message: None
    """The robot's feedback after a round (Reciprocal MIND MELD; None: the robot says nothing)."""


@dataclass
class PersonStudy:
    """What every participant's run shares: the store, the simulated study's config, tasks, test scene,
    oracle (optimal labels kept beside the person's, for measuring), the MIND MELD model and the policies' folder."""

    store: StudyStore
    config: StudyConfig
    task_set: object
    scene: object
    oracle: object
    model: Callable[[], object]
    """Returns the fitted MIND MELD model (loaded or fitted on first use)."""
    directory: Path
    practice_seconds: float = 30.0
    item_set: Mapping | None = None
    """The questionnaires' instruments (a lab's item file); None: the package's."""

    @property
    def study(self) -> str:
        return self.config.study


def study_config_for_store(config: StudyConfig, task_set) -> dict:
    """The store's study config: the calibration protocol's task list and the simulated study's config."""
    return {**calibration.study_record(task_set, config.study, config.seed).config, **config.to_dict()}


def add_participants(store: StudyStore, config: StudyConfig, names: list[str], group: str) -> None:
    """Add ``names`` to ``group``; test participants get the next orders of the counterbalancing sequence."""
    if group not in ("calibration", "test"):
        raise ConfigError(f"group must be 'calibration' or 'test', got {group!r}")
    people = store.participants(config.study)
    if group == "test":
        before = int((people["group"] == "test").sum())
        orders = condition_orders(before + len(names), config.seed)[before:]
    else:
        orders = [()] * len(names)
    store.add_participants(config.study, [ParticipantRecord(n, group, tuple(o)) for n, o in zip(names, orders)])


def policy_index(participant: str) -> int:
    """A participant's policy seed index (stable under the pseudonym)."""
    return zlib.crc32(participant.encode()) % 10_000


# ---------------------------------------------------------------- the journal
class Journal(Teacher):
    """The person's teacher, except for episodes already recorded: those are answered with the stored labels."""

    def __init__(self, live: Teacher, recorded: dict[str, np.ndarray]):
        self.live, self.recorded = live, recorded
        self._replay: np.ndarray | None = None
        self._asked = 0

    def begin_episode(self, episode: Episode) -> None:
        self._replay, self._asked, self._name = self.recorded.get(episode.name), 0, episode.name
        if self._replay is None:
            self.live.begin_episode(episode)

    def act(self, observation: Observation) -> float:
        if self._replay is None:
            return self.live.act(observation)
        if observation.step >= len(self._replay):
            raise StoreError(f"replaying {self._name!r}: tick {observation.step} beyond the {len(self._replay)} stored")
        self._asked += 1
        return float(self._replay[observation.step])

    def end_episode(self) -> None:
        if self._replay is None:
            self.live.end_episode()
        elif self._asked != len(self._replay):
            raise StoreError(f"replaying {self._name!r}: {self._asked} ticks asked, {len(self._replay)} stored")
        self._replay = None


def recorded_episodes(store: StudyStore, study: str, participant: str, scene: str) -> dict[str, np.ndarray]:
    """The teacher's stored answers per episode name (demonstrations and labelled rollouts)."""
    ticks = store.ticks(study, participant=participant)
    out = {}
    for (kind, condition, iteration, task), rows in ticks.groupby(["kind", "condition", "iteration", "task"]):
        labels = rows.sort_values("tick")["label"].to_numpy(float)
        if kind == "demonstration" and condition == "none":
            out[PRACTICE_DRIVE if task == PRACTICE_DRIVE else "demonstration"] = labels
        elif (kind, condition) in (("demonstration", "bc"), ("rollout", "dagger"), ("rollout", "mindmeld")):
            out[EPISODE_OF_ROUND[condition].format(n=iteration)] = labels
    return out


class _Recording:
    """A learner's collector that commits the round's trials as soon as the person's part ends (before training)."""

    def __init__(self, inner, condition: str, commit: Callable):
        self.inner, self.condition, self.commit = inner, condition, commit

    @property
    def teacher(self):
        return self.inner.teacher

    def collect(self, learner: Learner, run, iteration: int):
        started = datetime.now(UTC)
        new = self.inner.collect(learner, run, iteration)
        condition = self.condition
        # the person's trial first: cut between the two, a resume replays it and only the evaluation is new
        if condition == "bc":
            drive = self.inner.drive_
            ticks = rollout_ticks(drive, new.labels, new.optimal_labels)
            self.commit("demonstration", "bc", iteration, _trial_of("bc", drive, started, ticks, "demonstration"))
        else:
            corrected = new.labels if condition == "mindmeld" else None
            ticks = rollout_ticks(run, new.raw_labels, new.optimal_labels, corrected)
            self.commit("rollout", condition, iteration, _trial_of(condition, run, started, ticks, "rollout"))
        self.commit("evaluation", condition, iteration, _trial_of(condition, run, started, rollout_ticks(run)))
        return new


def _trial_of(condition, run, started, ticks, kind="evaluation"):
    return lambda participant, iteration, scene: lfd_trial(
        participant, kind, condition, iteration, scene, run, started, ticks
    )


# ---------------------------------------------------------------- one person
def begin_person(
    store: StudyStore, study: str, participant: str, respondent, item_set: Mapping | None = None
) -> tuple[ParticipantRecord, str]:
    """Open (or reopen) a person's session: mark them begun, ask consent, then the pre-study surveys not yet
    answered. Returns their record and status as stored before (``complete``: nothing left to do); a person who
    declines raises :class:`Declined`. Both studies for people start here."""
    record, status = store.participant(study, participant)
    if status == "complete":
        return record, status
    if status == "pending":
        store.begin_participant(study, participant)
    else:  # reopened: a server upgraded in between says so in the person's events
        store.note_software(study, participant)
    if not surveys.ask_consent(store, study, participant, respondent):
        raise Declined(f"participant {participant} did not consent")
    for instrument in PRE_SURVEYS:
        surveys.ask(store, study, participant, respondent, instrument, item_set)
    return record, status


def run_person(ctx: PersonStudy, participant: str, person: Person) -> str:
    """Run (or resume) ``participant`` through the study; return its status at the end (``complete``)."""
    store, config, study = ctx.store, ctx.config, ctx.study
    record, status = begin_person(store, study, participant, person.respondent, ctx.item_set)
    if status == "complete":
        return status

    recorded = store.trials(study, participant=participant)
    keys = set(zip(recorded["kind"], recorded["condition"], recorded["iteration"], recorded["task"]))
    teacher = Journal(person.teacher, recorded_episodes(store, study, participant, ctx.scene.name))
    lconfig = config.learner_config()

    def commit(kind, condition, iteration, make, task=None):
        task = task or ctx.scene.name
        if (kind, condition, iteration, task) not in keys:
            store.record_trial(study, make(participant, iteration, task))
            keys.add((kind, condition, iteration, task))
            person.on_trial(task)

    practice_scene = ctx.task_set.practice_tasks[0].scene
    if ("demonstration", "none", 0, PRACTICE_DRIVE) not in keys:
        started = datetime.now(UTC)
        drive = demonstrate(teacher, practice_scene, replace(lconfig, time_limit=ctx.practice_seconds), PRACTICE_DRIVE)
        ticks = rollout_ticks(drive, drive.commands)
        commit("demonstration", "none", 0, _trial_of("none", drive, started, ticks, "demonstration"), PRACTICE_DRIVE)

    for task in ctx.task_set.tasks:
        if ("calibration", "none", 0, task.name) in keys:
            continue
        started = datetime.now(UTC)
        labels = calibration.label_task(teacher, task, config.seed, participant)
        store.record_trial(study, calibration.trial_record(participant, task, labels, started, datetime.now(UTC)))
        keys.add(("calibration", "none", 0, task.name))
        person.on_trial(task.name)
    if record.group == "test":
        _teach(ctx, participant, record.condition_order, person, teacher, commit)
    store.mark_complete(study, participant)
    return "complete"


def _teach(ctx: PersonStudy, participant, order, person: Person, teacher, commit) -> None:
    """The test group's part: embedding, initial demonstration, ``pi_0``, the conditions and their questionnaires."""
    store, config, study, scene, oracle = ctx.store, ctx.config, ctx.study, ctx.scene, ctx.oracle
    model = ctx.model()
    own = calibration_dataset(store, study, ctx.task_set, [participant], what=f"participant {participant}")
    embedding = model.embed(own)
    if store.embeddings(study).query("participant == @participant").empty:
        store.record_embedding(
            study, EmbeddingRecord(participant, "calibration", tuple(np.asarray(embedding.w, float)))
        )
    store.record_corrections(study, participant, corrected_labels(model, own, participant, embedding.w))
    lconfig, policies = config.learner_config(), ctx.directory / "policies"
    started = datetime.now(UTC)
    initial, demo = demonstration_transitions(teacher, scene, lconfig, truth=oracle)
    commit("demonstration", "none", 0, _trial_of("none", demo, started, rollout_ticks(demo, demo.commands,
           initial.optimal_labels), "demonstration"))  # fmt: skip
    saved = store.policies(study)
    saved = set(zip(saved.loc[saved["participant"] == participant, "condition"],
                    saved.loc[saved["participant"] == participant, "iteration"]))  # fmt: skip
    person.notify("training", "The robot is learning from your drive ...")
    index = policy_index(participant)
    pi0 = Policy(config.policy_config(index)).fit(initial)
    if ("none", 0) not in saved:
        _keep_policy(store, config, policies, participant, "none", 0, pi0)
    for condition in order:
        if condition == "bc":
            inner = KeptDemonstrations(teacher)
            learner = Learner(scene, copy_policy(pi0), initial, inner, lconfig, oracle)
        elif condition == "dagger":
            learner = dagger(scene, teacher, copy_policy(pi0), initial, lconfig, truth=oracle)
        else:
            learner = mindmeld_dagger(scene, teacher, model, embedding, copy_policy(pi0), initial, lconfig, oracle)
        learner.collector = _Recording(learner.collector, condition, commit)
        for n in range(1, config.iterations + 1):
            learner.round()
            if n < config.iterations:
                person.notify("training", f"The robot is learning ({condition}, round {n} of {config.iterations}) ...")
        if (condition, config.iterations) not in saved:
            _keep_policy(store, config, policies, participant, condition, config.iterations, learner.policy)
        for base in POST_SURVEYS:
            surveys.ask(store, study, participant, person.respondent, f"{base}:{condition}", ctx.item_set)


def _keep_policy(store, config, policies, participant, condition, iteration, policy) -> None:
    """Save a policy once (a replaced session still finishing its training may have saved the same one)."""
    try:
        save_policy(store, config, policies, participant, condition, iteration, policy)
    except StoreError:
        saved = store.policies(config.study)
        mine = saved[(saved["participant"] == participant) & (saved["condition"] == condition)]
        if iteration not in set(mine["iteration"]):
            raise


def expected_trials(config: StudyConfig, group: str, tasks: int) -> int:
    """How many trials a complete participant of ``group`` has (practice drive, calibration tasks, and for the
    test group the initial demonstration and two trials per iteration of each condition)."""
    return 1 + tasks + (0 if group == "calibration" else 1 + 3 * 2 * config.iterations)
