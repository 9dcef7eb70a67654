"""The protocols the study app runs (``serve --protocol``): the MIND MELD calibration protocol and the full study.

Each names its study in the store, adds participants, says how far a participant is, and runs (or
resumes) one participant with a :class:`~mindmeld_lfd.study.person_study.Person` -- the same protocol
code a simulation runs, with the person's socket as its teacher and respondent. ``surveys`` names the
instruments of the item set it asks (``item_set``: the server's ``--questionnaires`` file, or the package's).
"""

from __future__ import annotations

import json
import logging
import shutil
import threading
from pathlib import Path

from mindmeld_lfd.errors import ConfigError
from mindmeld_lfd.store import StudyRecord, StudyStore
from mindmeld_lfd.study import calibration, person_study, reciprocal_person
from mindmeld_lfd.study.meld_record import ModelRecord, record_model, recorded_model
from mindmeld_lfd.tasks.calibration import CalibrationTaskSet
from mindmeld_lfd.web.protocol_inputs import PROTOCOLS, ProtocolInputs, StudyOptions, load_inputs
from mindmeld_lfd.web.study_records import (
    NOT_RECORDED,
    PEOPLE_FILES,
    SIMULATED_ONLY,
    add_study_checked,
    model_identity,
    people_files,
    people_study_config,
)

log = logging.getLogger("mindmeld_lfd.web")
OLD_PRACTICE_SECONDS = 60.0
"""The free practice drive's length of a study stored before ``practice_seconds`` was part of its config."""


class NotReady(ConfigError):
    """The study cannot run this participant yet (MIND MELD is fitted on a calibration group not yet run, or the
    study's recorded model is not this server's): the one refusal whose text the participant's page shows (1013,
    try again later). ``page``: what the page shows instead of the message, where the message names what the
    participant should not read (another server's host and folders); the log keeps the message."""

    def __init__(self, message: str, page: str | None = None):
        super().__init__(message)
        self.page = message if page is None else page


MODEL_ELSEWHERE = "this server does not have the study's MIND MELD model yet; the experimenter's log says what to do"
"""What a participant's page shows when the study's model is another server's (:meth:`StudyProtocol._not_the_model`)."""


class CalibrationProtocol:
    """4 practice + 12 calibration tasks (:mod:`mindmeld_lfd.study.calibration`)."""

    name = calibration.PROTOCOL
    groups = ("calibration",)
    surveys = ()

    def __init__(self, store: StudyStore, study: str, task_set: CalibrationTaskSet, seed: int):
        self.store, self.study, self.task_set, self.seed = store, study, task_set, seed
        add_study_checked(store, calibration.study_record(task_set, study, seed))

    def add(self, names: list[str], group: str | None) -> None:
        if group not in (None, "calibration"):
            raise ConfigError(f"the {self.name} protocol has only the calibration group, not {group!r}")
        calibration.add_participants(self.store, self.study, names)

    def totals(self) -> dict[str, tuple[int, int]]:
        """participant -> (trials done, trials in all)."""
        people = self.store.participants(self.study)
        done = self.store.trials(self.study, kind="calibration").groupby("participant").size().to_dict()
        n = len(self.task_set.tasks)
        return {p: (int(done.get(p, 0)), n) for p in people["participant"]}

    def progress(self, participant: str) -> tuple[int, int, str]:
        now = calibration.progress(self.store, self.study, participant, self.task_set)
        return len(now.done), now.total, now.status

    def run(self, participant: str, person: person_study.Person) -> None:
        calibration.run_calibration(
            self.store,
            self.study,
            participant,
            person.teacher,
            self.task_set,
            seed=self.seed,
            on_trial=lambda task, trial_id: person.on_trial(task),
        )


class StudyProtocol:
    """The MIND MELD study for people (:mod:`mindmeld_lfd.study.person_study`)."""

    name = person_study.PROTOCOL
    groups = ("calibration", "test")
    surveys = (*person_study.PRE_SURVEYS, *person_study.POST_SURVEYS)

    def __init__(
        self,
        store: StudyStore,
        study: str,
        task_set,
        seed: int,
        options: StudyOptions,
        directory: Path,
        item_set=None,
        *,
        inputs: ProtocolInputs,
    ):
        from mindmeld_lfd.expert.oracle import LabelOracle
        from mindmeld_lfd.sim.scene import get_scene

        self.options = options
        self.config = inputs.study_config
        self._given = inputs.model
        stored = people_study_config(self.config, task_set, options, item_set)
        defaults = {
            "practice_seconds": OLD_PRACTICE_SECONDS,
            "model_identity": NOT_RECORDED,
            "questionnaires": NOT_RECORDED,
        }
        add_study_checked(store, StudyRecord(study, "mindmeld", stored, seed), defaults, PEOPLE_FILES + SIMULATED_ONLY)
        scene = get_scene(self.config.scene)
        self.ctx = person_study.PersonStudy(
            store, self.config, task_set, scene, LabelOracle(scene), self._model, Path(directory),
            options.practice_seconds, item_set,
        )  # fmt: skip
        self.store, self.study, self.task_set = store, study, task_set
        self._lock = threading.Lock()
        self._meld = None
        self._trained_on: list[str] = []
        self._bots: list[str] = []  # the bots among the participants the fitted or saved model was trained on
        self._warned = False

    def add(self, names: list[str], group: str | None) -> None:
        person_study.add_participants(self.store, self.config, names, group or "test")

    def totals(self) -> dict[str, tuple[int, int]]:
        people = self.store.participants(self.study)
        done = self.store.trials(self.study).groupby("participant").size().to_dict()
        n = len(self.task_set.tasks)
        return {
            row.participant: (
                int(done.get(row.participant, 0)),
                person_study.expected_trials(self.config, row.group, n),
            )
            for row in people.itertuples()
        }

    def progress(self, participant: str) -> tuple[int, int, str]:
        record, status = self.store.participant(self.study, participant)
        done = len(self.store.trials(self.study, participant=participant))
        return done, person_study.expected_trials(self.config, record.group, len(self.task_set.tasks)), status

    def run(self, participant: str, person: person_study.Person) -> None:
        person_study.run_person(self.ctx, participant, person)

    def _model(self):
        """MIND MELD: loaded from ``--meld-model``, or fitted once on the complete calibration-group people, or its
        bots when it has no person (:meth:`_fit_group`; saved beside the store; a restarted server loads it) -- the
        study's one model, recorded in the store by whichever server first fitted or was given it
        (:mod:`~mindmeld_lfd.study.meld_record`); a server without that model refuses (:class:`NotReady`). Kept
        for the next participants only once its derivations are recorded: a failure is tried again with the next."""
        with self._lock:
            if self._meld is None:
                model, trained_on, bots = self._load_or_fit()
                self._correct_calibration_group(model, trained_on)
                self._meld, self._trained_on, self._bots = model, trained_on, bots
            if self._bots and not self._warned:
                self._warn_of_bots()
            return self._meld

    def _correct_calibration_group(self, model, trained_on: list[str]) -> None:
        """The learned embeddings of the calibration participants ``model`` was trained on and MIND MELD's
        corrections of their labels, recorded once (H1 and H2 read them from the store)."""
        from mindmeld_lfd.study.calibration_data import record_mindmeld_derivations

        record_mindmeld_derivations(self.store, self.study, self.task_set, model, trained_on)

    def _fit_group(self) -> tuple[list[str], bool, int, int]:
        """Whom MIND MELD is fitted on: the complete calibration-group people, never pooled with bots; the bots
        only when the calibration group has no person at all (a dry run, or a lab's synthetic calibration
        population). Returns (those participants, whether they are bots, complete people, complete bots)."""
        people = self.store.participants(self.study)
        group = people[people["group"] == "calibration"]
        done = group[group["status"] == "complete"]
        humans = list(done.loc[~done["synthetic"], "participant"])
        bots = list(done.loc[done["synthetic"], "participant"])
        if bool((~group["synthetic"]).any()):
            return humans, False, len(humans), len(bots)
        return bots, True, 0, len(bots)

    def _load_or_fit(self) -> tuple[object, list[str], list[str]]:
        """The MIND MELD model of the study, the calibration participants it was trained on and the bots among them:
        ``--meld-model``, else the one saved beside the store, else fitted (:meth:`_fit_group`)."""
        from mindmeld_lfd.meld import MindMeld
        from mindmeld_lfd.study.calibration_data import calibration_dataset
        from mindmeld_lfd.study.study_config import meld_config

        if self._given is not None:  # --meld-model, loaded (and checked) before the server started
            # its training people are another study's: none of theirs is recorded here as this study's, even where
            # a pseudonym is the same (p001 there is not p001 here)
            self._served(Path(self.options.meld_model), [], [], given=True)
            return self._given, [], []
        directory = self.ctx.directory / "meld"
        if (directory / "complete").is_file():
            trained_on, bots = self._fitted_before(directory)
            self._served(directory, trained_on, bots)
            return MindMeld.load(directory), trained_on, bots
        recorded = recorded_model(self.store, self.study)
        if recorded is not None:  # fitted by another server: this one fits no other
            raise NotReady(self._not_the_model(recorded, directory, None), MODEL_ELSEWHERE)
        done, synthetic, humans, bots = self._fit_group()
        if len(done) < 2:
            which, who = f"the calibration group, which has {len(done)} complete participant(s)", "participants"
            if bots and not synthetic:
                which = (
                    f"the calibration group's people, {humans} of them complete; its {bots} complete bot(s) are not "
                    "pooled with them"
                )
                who = "people"
            elif bots:
                which += ", all bots"
            raise NotReady(
                f"MIND MELD is fitted on {which}; run at least 2 calibration {who} first, or start the server with "
                "--meld-model DIR"
            )
        model = MindMeld(meld_config(self.config)).fit(calibration_dataset(self.store, self.study, self.task_set, done))
        partial = directory.with_name(directory.name + ".partial")
        shutil.rmtree(partial, ignore_errors=True)
        model.save(partial)
        marker = {"participants": sorted(done), "synthetic": synthetic}
        (partial / "complete").write_text(json.dumps(marker) + "\n")
        shutil.rmtree(directory, ignore_errors=True)
        partial.rename(directory)
        try:
            self._served(directory, sorted(done), sorted(done) if synthetic else [])
        except NotReady:  # another server's fit was recorded first: this one is discarded
            shutil.rmtree(directory, ignore_errors=True)
            raise
        return model, sorted(done), sorted(done) if synthetic else []

    def _served(self, folder: Path, trained_on: list[str], bots: list[str], *, given: bool = False) -> None:
        """Record the model saved in ``folder`` as the study's (:func:`~mindmeld_lfd.study.meld_record.record_model`:
        the first record wins), or refuse it (:class:`NotReady`) when another model was recorded first."""
        from mindmeld_lfd.meld.model_files import model_identity

        identity = model_identity(folder)
        recorded = record_model(self.store, self.study, identity, trained_on, bots, folder, given=given)
        if recorded.identity != identity:
            raise NotReady(self._not_the_model(recorded, folder, identity, given=given), MODEL_ELSEWHERE)

    def _not_the_model(self, recorded: ModelRecord, folder: Path, identity: dict | None, *, given=False) -> str:
        """One line: the study is served with the model of ``recorded``, not the one in ``folder`` (``identity``;
        None: there is none), and what to do."""
        if identity is None:
            mine = f"has no MIND MELD model in {folder}"
            if folder.is_dir():  # a copy without the marker the fit writes last
                mine += " (no `complete` marker: copy the whole folder, marker included)"
        else:
            where = f"--meld-model {folder}" if given else str(folder)
            mine = f"has another one ({where}, weights.pt SHA-256 {identity.get('weights.pt', '')[:12]}...)"
        if recorded.given:
            todo = f"start this server with --meld-model DIR holding that model ({recorded.folder} on {recorded.host})"
        else:
            todo = (
                f"copy the fitting server's STUDY-files/meld ({recorded.host}:{recorded.folder}) to "
                f"{self.ctx.directory / 'meld'}, or start this server with --meld-model DIR holding a copy of it"
            )
        return (
            f"study {self.study!r} is served with the MIND MELD model recorded in the store ({recorded.describe()}); "
            f"this server {mine} and fits no other: {todo}"
        )

    def _fitted_before(self, directory: Path) -> tuple[list[str], list[str]]:
        """The participants the model saved in ``directory`` was fitted on (its ``complete`` marker) and the bots
        among them; a marker written before it said whether they were bots (a fit that pooled both): the store's
        flags say which were."""
        marker = json.loads((directory / "complete").read_text(encoding="utf-8"))
        trained_on = list(marker["participants"])
        if "synthetic" in marker:
            return trained_on, trained_on if marker["synthetic"] else []
        flags = self.store.participants(self.study).set_index("participant")["synthetic"]
        return trained_on, [p for p in trained_on if bool(flags.get(p, False))]

    def _warn_of_bots(self) -> None:
        """A model fitted on bots while the calibration group now has 2 complete people is kept, not refitted
        (people may have been served by it already): one warning line saying so and what to do."""
        _, _, humans, _ = self._fit_group()
        if humans < 2:
            return
        self._warned = True
        pooled = len(self._trained_on) - len(self._bots)
        log.warning(
            "%s: the MIND MELD model in %s was fitted on %d bot(s) (%s)%s and is kept, though the calibration group "
            "now has %d complete people: every later person's MIND MELD-DAgger condition is driven by it; run the "
            "people in a study of their own (serve --study NAME) or give the model to use (--meld-model DIR)",
            self.study, self.ctx.directory / "meld", len(self._bots), ", ".join(self._bots),
            f" pooled with {pooled} people" if pooled else "", humans,
        )  # fmt: skip


class ReciprocalProtocol:
    """The Reciprocal MIND MELD study for people (:mod:`mindmeld_lfd.study.reciprocal_person`)."""

    name = reciprocal_person.PROTOCOL
    groups = ("test",)
    surveys = (*person_study.PRE_SURVEYS, *reciprocal_person.ROUND_SURVEYS, *reciprocal_person.FINAL_SURVEYS)

    def __init__(
        self,
        store: StudyStore,
        study: str,
        task_set,
        seed: int,
        options: StudyOptions,
        item_set=None,
        *,
        inputs: ProtocolInputs,
    ):
        record = reciprocal_person.study_record(
            task_set, study, seed, options.rounds, options.dimensions,
            people_files(options, item_set, model_identity(options.meld_model), inputs.coach, inputs.coach_file),
        )  # fmt: skip
        # a restart with other settings: one line naming them; a study stored before the model and coach were
        # recorded is not checked on them
        older = {"model_identity": NOT_RECORDED, "coach": NOT_RECORDED, "questionnaires": NOT_RECORDED}
        add_study_checked(store, record, older, PEOPLE_FILES)
        self.study_ = reciprocal_person.ReciprocalStudy(
            store, study, task_set, inputs.model, inputs.coach, seed, options.rounds, options.dimensions, item_set
        )
        self.store, self.study, self.seed = store, study, seed

    def add(self, names: list[str], group: str | None) -> None:
        if group not in (None, "test"):
            raise ConfigError(f"the {self.name} protocol has one group (conditions between subjects), not {group!r}")
        reciprocal_person.add_participants(self.store, self.study, self.seed, names)

    def totals(self) -> dict[str, tuple[int, int]]:
        people = self.store.participants(self.study)
        done = self.store.trials(self.study).groupby("participant").size().to_dict()
        n = self.study_.expected_trials()
        return {p: (int(done.get(p, 0)), n) for p in people["participant"]}

    def progress(self, participant: str) -> tuple[int, int, str]:
        _, status = self.store.participant(self.study, participant)
        return len(self.store.trials(self.study, participant=participant)), self.study_.expected_trials(), status

    def run(self, participant: str, person: person_study.Person) -> None:
        self.study_.run(participant, person)


def make_protocol(
    name: str,
    store,
    study,
    task_set,
    seed,
    options: StudyOptions | None,
    directory: Path,
    item_set=None,
    inputs: ProtocolInputs | None = None,
):
    """Protocol ``name`` over ``store``; ``inputs``: what :func:`~mindmeld_lfd.web.protocol_inputs.load_inputs`
    gave for the same settings (loaded here when None)."""
    if name == calibration.PROTOCOL:
        return CalibrationProtocol(store, study, task_set, seed)
    options = options or StudyOptions()
    inputs = inputs or load_inputs(name, study, task_set.config.seed, seed, options)
    if name == person_study.PROTOCOL:
        return StudyProtocol(store, study, task_set, seed, options, directory, item_set, inputs=inputs)
    if name == reciprocal_person.PROTOCOL:
        return ReciprocalProtocol(store, study, task_set, seed, options, item_set, inputs=inputs)
    raise ConfigError(f"--protocol must be one of {', '.join(PROTOCOLS)}, got {name!r}")
