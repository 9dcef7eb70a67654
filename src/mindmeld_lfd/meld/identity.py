"""Who is a training participant: a name is not enough.

A fitted model keeps a fingerprint of each training person's data, one per task
(a hash of the task's steps, times and labels). When a dataset is evaluated or
corrected, a participant counts as *in-sample* (and is corrected with the
embedding learned for them in ``fit``) only when their name is a training name
**and** every one of their tasks matches a fingerprint kept for that name. A
name that matches with different data is never silently taken for the training
person: the caller must say what they mean, with ``membership='new'`` (embed
same-name people from their own tasks, like any new person) or
``membership='in-sample'`` (use the training embedding of the name anyway, for
instance to score training people on new tasks).
"""

from __future__ import annotations

import hashlib

import numpy as np

from mindmeld_lfd.errors import ModelError
from mindmeld_lfd.tasks.dataset import CalibrationDataset

MEMBERSHIPS = ("match", "in-sample", "new")
"""'match' (name and data, the default), 'in-sample' (name only), 'new' (nobody is in-sample)."""


def task_fingerprint(step: np.ndarray, time: np.ndarray, labels: np.ndarray) -> str:
    """A short hash (16 hex digits) of one task's steps, times and labels, bit for bit."""
    digest = hashlib.sha256()
    for array in (np.asarray(step, np.int64), np.asarray(time, np.float64), np.asarray(labels, np.float64)):
        digest.update(np.ascontiguousarray(array).tobytes())
        digest.update(b"|")
    return digest.hexdigest()[:16]


def dataset_fingerprints(dataset: CalibrationDataset) -> dict[str, dict[str, str]]:
    """Participant -> task -> :func:`task_fingerprint` of every task in ``dataset``."""
    out: dict[str, dict[str, str]] = {}
    for sequence in dataset.sequences():
        out.setdefault(sequence.participant, {})[sequence.task] = task_fingerprint(
            sequence.step, sequence.time, sequence.labels
        )
    return out


def in_sample_participants(
    trained: dict[str, dict[str, str]] | None,
    training_names: list[str],
    dataset: CalibrationDataset,
    membership: str = "match",
) -> set[str]:
    """The participants of ``dataset`` to treat as the model's training people (see the module docstring).

    ``trained`` is the model's fingerprints (None for a model saved before they were kept: then any name
    match needs an explicit ``membership``). Raises :class:`ModelError` for a training name whose data
    differs, under ``membership='match'``.
    """
    if membership not in MEMBERSHIPS:
        raise ModelError(f"membership {membership!r}: expected one of {', '.join(MEMBERSHIPS)}")
    same_name = [p for p in dataset.participants if p in set(training_names)]
    if membership == "new" or not same_name:
        return set()
    if membership == "in-sample":
        return set(same_name)
    hint = (
        "pass --new (library: membership='new') to embed them as new people, or --in-sample "
        "(membership='in-sample') to use the training embeddings of these names anyway"
    )
    if trained is None:
        raise ModelError(
            f"{dataset.source}: participant {same_name[0]!r} has the name of a training participant, but this "
            f"model was saved without fingerprints of its training data, so the data cannot be matched; {hint}"
        )
    given = dataset_fingerprints(dataset.subset(participants=same_name))
    for person in same_name:
        known = trained.get(person, {})
        differing = [t for t, f in sorted(given[person].items()) if known.get(t) != f]
        if differing:
            raise ModelError(
                f"{dataset.source}: participant {person!r} has the name of a training participant but "
                f"different data (task {differing[0]!r}{f' and {len(differing) - 1} more' if len(differing) > 1 else ''}"
                f" is not the one trained on); {hint}"
            )
    return set(same_name)


def without_untrained_tasks(
    trained: dict[str, dict[str, str]] | None, dataset: CalibrationDataset
) -> tuple[CalibrationDataset, list[str]]:
    """``dataset`` less the tasks no training person of the model was trained on, and those tasks' names.

    A fit may leave tasks of its data out (the practice tasks: ``mindmeld-lfd demo`` trains on the other twelve),
    so the data a model was trained on can be a dataset's training tasks only; ``trained`` is the model's
    fingerprints (None: nothing is known, nothing left out). If no task of ``dataset`` was trained on, it is
    returned whole (the membership rule then says what is wrong)."""
    if not trained:
        return dataset, []
    known = {task for tasks in trained.values() for task in tasks}
    untrained = [task for task in dataset.tasks() if task not in known]
    if not untrained or len(untrained) == len(dataset.tasks()):
        return dataset, []
    return dataset.subset(tasks=[task for task in dataset.tasks() if task in known]), untrained
