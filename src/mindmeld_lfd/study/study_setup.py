"""Before the test group: the study and its participants added to the store, MIND MELD trained on the
calibration group's labels (saved beside the store) and the calibration group's labels corrected with it.

:mod:`~mindmeld_lfd.study.runner` calls these in that order, around the participants' runs of
:mod:`~mindmeld_lfd.study.mindmeld_study`.
"""

from __future__ import annotations

import json
import shutil
import time
from pathlib import Path

from mindmeld_lfd.store import ParticipantRecord, StudyRecord, StudyStore
from mindmeld_lfd.study import calibration
from mindmeld_lfd.study.calibration_data import calibration_dataset, record_mindmeld_derivations
from mindmeld_lfd.study.counterbalance import condition_orders
from mindmeld_lfd.study.study_config import StudyConfig, meld_config
from mindmeld_lfd.study.teachers import true_style
from mindmeld_lfd.tasks.calibration import CalibrationTaskSet


def ensure_study(store: StudyStore, config: StudyConfig, task_set: CalibrationTaskSet) -> None:
    """Add the study and every participant (test participants with their counterbalanced order); a no-op when
    they are already there with the same config."""
    record = calibration.study_record(task_set, config.study, config.seed)
    store.add_study(StudyRecord(config.study, "mindmeld", {**record.config, **config.to_dict()}, config.seed))
    builtin = config.teacher_factory is None
    records = []
    for group in ("calibration", "test"):
        n = config.group_size(group)
        orders = condition_orders(n, config.seed) if group == "test" else [()] * n
        for i, (name, order) in enumerate(zip(config.participants(group), orders, strict=True)):
            style = true_style(group, n, config.seed, i) if builtin else None
            records.append(ParticipantRecord(name, group, tuple(order), style, synthetic=True))
    store.add_participants(config.study, records)


def fit_mindmeld(store: StudyStore, config: StudyConfig, task_set: CalibrationTaskSet, directory: Path):
    """MIND MELD trained on the calibration group's trials, saved in ``directory`` (loaded from there when a
    previous run saved it: the fit is deterministic under the seed, so a resumed run gets the same model)."""
    from mindmeld_lfd.meld import MindMeld

    directory = Path(directory)
    if (directory / "complete").is_file():
        return MindMeld.load(directory)
    wall, cpu = time.perf_counter(), time.process_time()
    dataset = calibration_dataset(store, config.study, task_set, config.participants("calibration"))
    model = MindMeld(meld_config(config)).fit(dataset)
    cost = {"wall_s": round(time.perf_counter() - wall, 3), "cpu_s": round(time.process_time() - cpu, 3)}
    partial = directory.with_name(directory.name + ".partial")
    shutil.rmtree(partial, ignore_errors=True)
    model.save(partial)
    (partial / "complete").write_text(json.dumps({"participants": len(dataset.participants), **cost}) + "\n")
    shutil.rmtree(directory, ignore_errors=True)
    partial.rename(directory)
    return model


def correct_calibration_labels(store: StudyStore, config: StudyConfig, task_set: CalibrationTaskSet, model) -> int:
    """After the fit: the calibration group's learned embeddings recorded (source ``training``), and MIND MELD's
    corrections of the calibration labels of every participant whose embedding is recorded and whose trials
    lack them; return how many trials were filled. A test participant's own run fills theirs when embedded."""
    calibration_group, test_group = config.participants("calibration"), config.participants("test")
    return record_mindmeld_derivations(store, config.study, task_set, model, calibration_group, test_group)
