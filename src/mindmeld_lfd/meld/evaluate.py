"""How much MIND MELD improves labels (and, re-exported from :mod:`~mindmeld_lfd.meld.semantics`, how well
its embedding space reflects style).

* Label improvement (MIND MELD Sec. VI, Hypothesis 1):
  ``1 - MAE(corrected, o) / MAE(a, o)`` and the same with MSE, per participant
  and pooled over all scored steps. A participant the model was trained on is
  corrected with the embedding learned in ``fit``; a new participant gets an
  embedding inferred from one part of their tasks (``embed_tasks``, default the
  first half in sorted order) and is scored on the other part only, so nothing
  used to infer ``w`` is scored.
* Embedding semantics: :mod:`mindmeld_lfd.meld.semantics`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from mindmeld_lfd.errors import ModelError
from mindmeld_lfd.meld.identity import in_sample_participants
from mindmeld_lfd.meld.model import Embedding, MindMeld
from mindmeld_lfd.meld.semantics import (  # noqa: F401 - re-exported, callers import them from here
    cross_validated_projection,
    find_styles,
    style_correlation,
    styles_by_participant,
)
from mindmeld_lfd.meld.windows import make_windows
from mindmeld_lfd.tasks.dataset import CalibrationDataset, from_frame


# ------------------------------------------------------------------ pure metrics
@dataclass(frozen=True)
class Improvement:
    """Label improvement of corrected labels over the teacher's own, against the optimal labels."""

    mae_before: float
    mae_after: float
    mse_before: float
    mse_after: float
    n: int

    @property
    def improvement_mae(self) -> float:
        """``1 - MAE(corrected, o) / MAE(a, o)``."""
        return 1.0 - self.mae_after / self.mae_before if self.mae_before > 0 else float("nan")

    @property
    def improvement_mse(self) -> float:
        return 1.0 - self.mse_after / self.mse_before if self.mse_before > 0 else float("nan")


def label_improvement(labels: np.ndarray, corrected: np.ndarray, truth: np.ndarray) -> Improvement:
    """Improvement over arrays ``(N, k)`` (or ``(N,)``) of labels ``a``, corrected labels and truth ``o``."""
    before = np.asarray(labels, float) - np.asarray(truth, float)
    after = np.asarray(corrected, float) - np.asarray(truth, float)
    return Improvement(
        float(np.abs(before).mean()) if before.size else float("nan"),
        float(np.abs(after).mean()) if after.size else float("nan"),
        float((before**2).mean()) if before.size else float("nan"),
        float((after**2).mean()) if after.size else float("nan"),
        int(before.shape[0]),
    )


def percent_better(labels: np.ndarray, corrected: np.ndarray, truth: np.ndarray) -> float:
    """The MIND MELD authors' toy metric ``mean_i (|d_i| - |a_i + d_hat_i - o_i|) / |d_i|`` (steps with d = 0 skipped)."""
    d = np.abs(np.asarray(truth, float) - np.asarray(labels, float)).ravel()
    after = np.abs(np.asarray(corrected, float) - np.asarray(truth, float)).ravel()
    keep = d > 0
    return float(np.mean((d[keep] - after[keep]) / d[keep]))


# ------------------------------------------------------------------ embedding and splitting
def split_tasks(tasks: list[str], embed_tasks=None) -> tuple[list[str], list[str]]:
    """Split one participant's sorted tasks into (embed, score) parts.

    ``embed_tasks``: None or ``"half"`` = the first half (at least one task, and at
    least one left to score); an int N = the first N; a list (or comma-separated
    string) of task names = those tasks.
    """
    tasks = sorted(tasks)
    if isinstance(embed_tasks, str) and embed_tasks not in ("half", ""):
        embed_tasks = (
            int(embed_tasks)
            if embed_tasks.strip().isdigit()
            else [t.strip() for t in embed_tasks.split(",") if t.strip()]
        )
    if embed_tasks is None or embed_tasks in ("half", ""):
        n = max(1, len(tasks) // 2)
        chosen = tasks[:n]
    elif isinstance(embed_tasks, (int, np.integer)):
        if not 1 <= embed_tasks < len(tasks):
            raise ModelError(
                f"embed_tasks (--embed-tasks) = {embed_tasks}: need at least 1 task to embed and 1 to score, "
                f"but the participant has {len(tasks)} task(s)"
            )
        chosen = tasks[: int(embed_tasks)]
    else:
        chosen = [str(t) for t in embed_tasks]
        unknown = sorted(set(chosen) - set(tasks))
        if unknown:
            raise ModelError(
                f"embed_tasks (--embed-tasks): unknown task(s) {', '.join(unknown)}; known: {', '.join(tasks)}"
            )
    scored = [t for t in tasks if t not in set(chosen)]
    if not scored:
        raise ModelError(
            f"a new participant needs at least 2 tasks (one to infer the embedding, one to "
            f"score), got {len(tasks)}: {', '.join(tasks)}"
        )
    return chosen, scored


def _select_participants(dataset: CalibrationDataset, participants) -> CalibrationDataset:
    if participants is None:
        return dataset
    if isinstance(participants, str):
        participants = [p.strip() for p in participants.split(",") if p.strip()]
    return dataset.subset(participants=participants)


def embed_participants(
    model: MindMeld, dataset: CalibrationDataset, participants=None, method: str = "gradient"
) -> dict[str, Embedding]:
    """Infer one embedding per participant of ``dataset`` from all their tasks (``method`` 'gradient' =
    Alg. 1 lines 5-7, 'amortized' = q_phi alone)."""
    if method not in ("gradient", "amortized"):
        raise ModelError(f"method {method!r}: expected 'gradient' or 'amortized'")
    dataset = _select_participants(dataset, participants)
    infer = model.embed if method == "gradient" else model.embed_amortized
    return {p: infer(dataset.subset(participants=[p])) for p in dataset.participants}


@dataclass(frozen=True)
class Evaluation:
    """Result of :func:`evaluate`: pooled improvements, a per-participant table and the embeddings used."""

    improvement_mae: float
    improvement_mse: float
    participants: pd.DataFrame
    embeddings: dict[str, Embedding] = field(repr=False)
    in_sample: Improvement | None = None
    held_out: Improvement | None = None

    def to_dict(self) -> dict:
        def clean(v):
            if isinstance(v, (np.floating, float)):
                return None if np.isnan(v) else float(v)
            if isinstance(v, (np.integer,)):
                return int(v)
            if isinstance(v, (np.bool_,)):
                return bool(v)
            if isinstance(v, np.ndarray):
                return [clean(x) for x in v]
            if isinstance(v, list):
                return [clean(x) for x in v]
            return v

        out = {
            "improvement_mae": clean(self.improvement_mae),
            "improvement_mse": clean(self.improvement_mse),
            "participants": [
                {k: clean(v) for k, v in row.items()} for row in self.participants.to_dict(orient="records")
            ],
        }
        for name, part in (("in_sample", self.in_sample), ("held_out", self.held_out)):
            if part is not None:
                out[name] = {
                    "improvement_mae": clean(part.improvement_mae),
                    "improvement_mse": clean(part.improvement_mse),
                    "n": part.n,
                }
        return out


def evaluate(
    model: MindMeld,
    dataset: CalibrationDataset,
    embed_tasks=None,
    participants=None,
    exclude_edges: tuple[int, int] = (0, 0),
    method: str = "gradient",
    membership: str = "match",
) -> Evaluation:
    """Label improvement of ``model`` on ``dataset`` (which needs truth), per participant and pooled.

    Participants the model was trained on keep their learned embedding and are
    scored on all their tasks here; new participants are embedded from
    ``embed_tasks`` (see :func:`split_tasks`) with ``method`` and scored on the rest.
    Who counts as trained on is decided by ``membership``
    (:func:`mindmeld_lfd.meld.identity.in_sample_participants`: by default name and data
    must both match). ``exclude_edges = (first, last)`` leaves that many steps at the
    start and end of each task out of the score (the MIND MELD authors scored window
    centres only); it must leave at least one step of every scored task.
    """
    model._check_fitted()
    dataset = _select_participants(dataset, participants)
    model._check_dataset(dataset, need_truth=True, what="evaluate")
    if method not in ("gradient", "amortized"):
        raise ModelError(f"method {method!r}: expected 'gradient' or 'amortized'")
    first, last = (int(v) for v in exclude_edges)
    if first < 0 or last < 0:
        raise ModelError(f"exclude_edges = {exclude_edges}: must be >= 0")
    trained = in_sample_participants(getattr(model, "fingerprints_", None), model.participants_, dataset, membership)
    _check_new_have_two_tasks(dataset, [p for p in dataset.participants if p not in trained])
    windows = make_windows(dataset, model.half_width_, model.state_columns_)
    w_rows = np.zeros((len(windows), model.config.embedding_dim))
    scored = np.zeros(len(windows), dtype=bool)
    info = {}  # person -> (in sample, tasks used to embed, scored tasks)
    for person in dataset.participants:
        if person in trained:
            info[person] = (True, [], dataset.tasks(person))
        else:
            info[person] = (False, *split_tasks(dataset.tasks(person), embed_tasks))
    _check_edges(windows, {p: score_tasks for p, (_, _, score_tasks) in info.items()}, first, last)
    embeddings = {}
    for person in dataset.participants:
        rows = windows.participant == person
        in_sample, used, score_tasks = info[person]
        if in_sample:
            embedding = model.training_embedding(person)
        else:
            part = dataset.subset(participants=[person], tasks=used)
            embedding = model.embed(part) if method == "gradient" else model.embed_amortized(part)
        embeddings[person] = embedding
        w_rows[rows] = embedding.w
        scored |= rows & np.isin(windows.task, score_tasks)
    scored &= (windows.position >= first) & (windows.position <= windows.length - 1 - last)
    corrected = model.correct_windows(windows, w_rows)

    records = []
    for person in dataset.participants:
        rows = scored & (windows.participant == person)
        result = label_improvement(windows.centre[rows], corrected[rows], windows.truth[rows])
        in_sample, used, score_tasks = info[person]
        record = {
            "participant": person,
            "in_sample": in_sample,
            "n_scored": result.n,
            "mae_before": result.mae_before,
            "mae_after": result.mae_after,
            "mse_before": result.mse_before,
            "mse_after": result.mse_after,
            "improvement_mae": result.improvement_mae,
            "improvement_mse": result.improvement_mse,
            "embed_tasks": ",".join(used),
            "scored_tasks": ",".join(score_tasks),
        }
        for i, value in enumerate(embeddings[person].w):
            record[f"w_{i}"] = float(value)
        records.append(record)
    table = pd.DataFrame(records)
    pooled = label_improvement(windows.centre[scored], corrected[scored], windows.truth[scored])

    def part(mask):
        rows = scored & mask
        return label_improvement(windows.centre[rows], corrected[rows], windows.truth[rows]) if rows.any() else None

    in_train = np.isin(windows.participant, sorted(trained))
    return Evaluation(
        pooled.improvement_mae, pooled.improvement_mse, table, embeddings, part(in_train), part(~in_train)
    )


def _check_new_have_two_tasks(dataset: CalibrationDataset, new: list[str]) -> None:
    """Every new participant (one the model was not trained on) needs a task to embed from and one to score:
    all those with a single task are named in one refusal, with the file and how to go on."""
    single = [p for p in new if len(dataset.tasks(p)) < 2]
    if not single:
        return
    named = ", ".join(f"{p} ({dataset.tasks(p)[0]})" for p in single)
    raise ModelError(
        f"{dataset.source}: a new participant (one the model was not trained on) needs at least 2 tasks, one to "
        f"infer the embedding and one to score, but {len(single)} of {len(new)} ha{'s' if len(single) == 1 else 've'}"
        f" 1: {named}; leave {'them' if len(single) > 1 else 'that participant'} out of the file (or name the others "
        f"with --participants), or give them a second task (`embed` works from a single task)"
    )


def _check_edges(windows, score_tasks: dict[str, list[str]], first: int, last: int) -> None:
    """Every scored task (``score_tasks``: participant -> tasks) must keep at least one step after leaving out
    ``first`` + ``last`` edge steps; the error names the shortest scored task, the one that limits them."""
    shortest = None  # (length, participant, task), the first of the shortest in participant and task order
    for person, tasks in score_tasks.items():
        rows = windows.participant == person
        for task in tasks:
            length = int(windows.length[rows & (windows.task == task)][0])
            if shortest is None or length < shortest[0]:
                shortest = (length, person, task)
    if shortest is not None and first + last >= shortest[0]:
        length, person, task = shortest
        raise ModelError(
            f"exclude_edges = ({first}, {last}) leaves no step of task {task!r} of participant {person!r} "
            f"({length} steps) to score; it is the shortest scored task, so leave out fewer than {length} steps "
            f"in all (--exclude-edges at most {(length - 1) // 2})"
        )


def _embedding_vector(model: MindMeld, person, w) -> np.ndarray:
    """A given embedding as a finite vector of the model's dimension (a ModelError naming the person if not)."""
    raw = w.w if isinstance(w, Embedding) else w
    try:
        vector = np.asarray(raw, dtype=float)
    except (TypeError, ValueError):
        vector = None
    dim = model.config.embedding_dim
    if vector is None or vector.shape != (dim,) or not np.all(np.isfinite(vector)):
        raise ModelError(
            f"embedding of participant {person!r} is {raw!r}; expected a list of {dim} finite numbers "
            f"(the model's embedding dimension)"
        )
    return vector


def correct_dataset(
    model: MindMeld,
    dataset: CalibrationDataset,
    embeddings: dict | None = None,
    participants=None,
    membership: str = "match",
) -> CalibrationDataset:
    """``dataset`` with ``corrected_0..corrected_{k-1}`` columns (``a + d_hat``, clipped).

    Each participant is corrected with, in order of preference: the embedding
    given in ``embeddings`` (participant -> w or :class:`Embedding`; ``d`` finite
    numbers), their learned training embedding (when they count as a training
    participant under ``membership``, see :mod:`mindmeld_lfd.meld.identity`), or one
    inferred from their own rows (which then need truth).
    """
    model._check_fitted()
    dataset = _select_participants(dataset, participants)
    model._check_dataset(dataset, need_truth=False, what="correct")
    embeddings = {str(p): _embedding_vector(model, p, w) for p, w in (embeddings or {}).items()}
    # a given embedding wins, so only the others are matched against the training names (and data)
    others = dataset.subset(participants=[p for p in dataset.participants if p not in embeddings])
    trained = in_sample_participants(getattr(model, "fingerprints_", None), model.participants_, others, membership)
    windows = make_windows(dataset, model.half_width_, model.state_columns_)
    w_rows = np.zeros((len(windows), model.config.embedding_dim))
    for person in dataset.participants:
        if person in embeddings:
            w = embeddings[person]
        elif person in trained:
            w = model.embeddings_[person]
        elif dataset.participant_has_truth(person):
            w = model.embed(dataset.subset(participants=[person])).w
        else:
            raise ModelError(
                f"participant {person!r} is neither in the model's training data nor has truth "
                f"to infer an embedding from; give their embedding (mindmeld-lfd embed ... --json)"
            )
        w_rows[windows.participant == person] = w
    corrected = model.correct_windows(windows, w_rows)
    table = dataset.table.copy()
    for i in range(dataset.k):
        table[f"corrected_{i}"] = corrected[:, i]
    return from_frame(table, dataset.source)
