"""Choosing the style coupling by itself (``style_coupling = "auto"``, the default): pilot fits on held-out tasks.

Which form of f_theta fits a data set best depends on the data (docs/meld_defaults.md has the measurements),
and a user cannot know which, so the fit decides:

1. every candidate in :data:`COUPLING_CANDIDATES` starts the same training run (same seed, same held-out
   tasks, same batches) and runs :data:`PILOT_EPOCHS` epochs;
2. the candidate with the lowest held-out L2 (Eq. 4 on the held-out calibration tasks of the training people)
   wins; the first candidate (the one with the straighter embedding space) keeps the choice unless another
   is better by more than :data:`MARGIN` (relative), so a near tie does not trade the layout for noise;
3. the winner's run continues to the end (it is not restarted), so choosing costs only the losers' pilot
   epochs, and a fit that chose ``c`` is the very model ``style_coupling = c`` gives with the same seed.

With ``parallel`` (``MindMeldConfig.parallel_pilot``, the default) the later candidates' pilots run at the same
time in forked processes, one each, and send their run's state back (:meth:`Training.state`): on a machine with
a core per candidate the choice then costs no wall time, and the fit is bit for bit the one of a sequential
pilot (tested). It falls back to one candidate after the other where the platform cannot fork, where other
threads are running in this process (a fork copies only the calling thread; a server fitting in a worker thread
stays sequential), or where a pilot process fails.

The choice and every candidate's score are kept in :class:`CouplingSelection`, saved with the model and
printed by ``mindmeld-lfd train``. An explicit ``style_coupling`` skips the selection.
"""

from __future__ import annotations

import multiprocessing
import pickle
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass

from mindmeld_lfd.meld.training import Training

AUTO = "auto"
COUPLING_CANDIDATES = ("affine_residual", "mlp")
"""Candidates of ``style_coupling = "auto"``, the preferred (straighter embedding space) first."""
PILOT_EPOCHS = 6
"""Epochs every candidate trains before the held-out scores are compared."""
MARGIN = 0.15
"""A later candidate wins only if its held-out L2 is below ``(1 - MARGIN)`` times the first's. The mlp coupling
bends the embedding's axes (log-gain Spearman 0.26 / 0.83 on population draws 0 / 3 against 0.96-0.97 with
affine_residual), which Reciprocal MIND MELD and every reading of w rely on, so it must be clearly better: its
pilot L2 was 2.8-10.8 % lower on the three population draws and 33.5 % lower on the authors' toy data
(docs/meld_defaults.md; the margin was set after those measurements)."""


@dataclass(frozen=True)
class CouplingSelection:
    """What ``style_coupling = "auto"`` chose: candidates, their held-out L2 after the pilot, the winner."""

    candidates: tuple[str, ...]
    scores: tuple[float, ...]
    """Best held-out L2 (normalized units) of each candidate within the pilot epochs."""
    pilot_epochs: int
    chosen: str
    validation: str
    """What the scores were taken on ('held-out tasks', or 'training rows' when no one had two tasks)."""
    margin: float = MARGIN

    def describe(self) -> str:
        """One line for the user: what was chosen and why."""
        scores = ", ".join(f"{c} {s:.4g}" for c, s in zip(self.candidates, self.scores, strict=True))
        return (
            f"style coupling {self.chosen!r} chosen by {self.validation} L2 after {self.pilot_epochs} pilot epochs "
            f"({scores}; a later candidate must be {self.margin:.0%} better than {self.candidates[0]!r})"
        )

    def to_dict(self) -> dict:
        return {
            "candidates": list(self.candidates),
            "scores": list(self.scores),
            "pilot_epochs": self.pilot_epochs,
            "chosen": self.chosen,
            "validation": self.validation,
            "margin": self.margin,
        }

    @classmethod
    def from_dict(cls, data: dict) -> CouplingSelection:
        return cls(
            tuple(str(c) for c in data["candidates"]),
            tuple(float(s) for s in data["scores"]),
            int(data["pilot_epochs"]),
            str(data["chosen"]),
            str(data["validation"]),
            float(data.get("margin", MARGIN)),
        )


def preferred(candidates: tuple[str, ...], scores: tuple[float, ...], margin: float = MARGIN) -> str:
    """The first candidate unless the best-scoring one is more than ``margin`` (relative) below it."""
    best = min(range(len(scores)), key=lambda i: scores[i])
    return candidates[best] if scores[best] < (1 - margin) * scores[0] else candidates[0]


def select_coupling(
    start: Callable[[str], Training],
    validation: str,
    candidates: tuple[str, ...] = COUPLING_CANDIDATES,
    pilot_epochs: int = PILOT_EPOCHS,
    margin: float = MARGIN,
    parallel: bool = False,
) -> tuple[CouplingSelection, Training]:
    """Pilot-fit each candidate (``start(coupling)`` gives its fresh :class:`Training`) for ``pilot_epochs``
    epochs, pick by held-out L2 (:func:`preferred`); returns the record and the winner's run, ready to continue.
    ``parallel``: the candidates after the first train in forked processes meanwhile (the same result)."""
    forked = {c: _ForkedPilot(start, c, pilot_epochs) for c in candidates[1:]} if parallel and can_fork() else {}
    runs, began = {}, time.perf_counter()
    for c in candidates:
        state = None
        if c in forked:
            state = forked[c].result(max(PILOT_WAIT_MIN_S, PILOT_WAIT_FACTOR * (time.perf_counter() - began)))
        runs[c] = start(c).run(pilot_epochs) if state is None else start(c).load_state(state)
    scores = tuple(runs[c].best_score for c in candidates)
    chosen = preferred(candidates, scores, margin)
    ran = max(len(r.train_losses) for r in runs.values())  # fewer than pilot_epochs when max_epochs is smaller
    return CouplingSelection(candidates, scores, ran, chosen, validation, margin), runs[chosen]


PILOT_WAIT_FACTOR = 10.0
PILOT_WAIT_MIN_S = 120.0
"""A forked pilot that has not sent its state after ``max(PILOT_WAIT_MIN_S, PILOT_WAIT_FACTOR x`` the time this
process took for its own pilot) is taken for hung (a lock held at the fork, say): it is killed and rerun here."""

SAFE_THREADS = ("tqdm_monitor",)
"""Threads that may run while a pilot forks: tqdm's monitor touches only tqdm's lock, and a pilot process makes no
progress bar (a lock another thread held at the fork would stay held in the child)."""


def can_fork() -> bool:
    """True where a pilot may run in a forked process: the platform forks and no other thread than the main one
    (and :data:`SAFE_THREADS`) is running."""
    others = [t for t in threading.enumerate() if t is not threading.main_thread() and t.name not in SAFE_THREADS]
    return (
        "fork" in multiprocessing.get_all_start_methods()
        and threading.current_thread() is threading.main_thread()
        and not others
    )


class _ForkedPilot:
    """One candidate's pilot in a forked process; :meth:`result` is its run's state (None if the process failed)."""

    def __init__(self, start: Callable[[str], Training], coupling: str, pilot_epochs: int):
        context = multiprocessing.get_context("fork")
        self.receive, send = context.Pipe(duplex=False)
        self.process = context.Process(target=_pilot, args=(start, coupling, pilot_epochs, send), daemon=True)
        self.process.start()
        send.close()

    def result(self, wait: float) -> dict | None:
        """The pilot's state, waiting up to ``wait`` seconds for it; None if the process died or hung."""
        state = None
        try:
            if self.receive.poll(wait):
                state = pickle.loads(self.receive.recv_bytes())
        except (EOFError, OSError, pickle.UnpicklingError):
            pass  # the process died before sending: the caller reruns the pilot here
        self.receive.close()
        if state is None and self.process.is_alive():
            self.process.kill()
        self.process.join()
        return state if self.process.exitcode == 0 else None


def _pilot(start: Callable[[str], Training], coupling: str, pilot_epochs: int, send) -> None:
    """The forked pilot's body: fit, send the run's state. Ctrl-C reaches the whole process group: the pilot then
    ends quietly (the parent, interrupted as well, says so in one line) instead of printing its own traceback."""
    try:
        run = start(coupling).run(pilot_epochs, progress=False)
    except KeyboardInterrupt:
        return
    send.send_bytes(pickle.dumps(run.state(), protocol=pickle.HIGHEST_PROTOCOL))
    send.close()
