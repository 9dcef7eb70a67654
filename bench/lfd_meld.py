"""The MIND MELD model of the LfD benchmark: the benchmark population's (bench_meld, seed 0) participants
1-76 meta-trained with the default config, fitted once and cached under ``runs/bench_lfd`` (keyed by the
labels' code version and the config), with its correction gate; the held-out participants 77-118 are the
LfD benchmark's test teachers (their calibration labels give their embeddings)."""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

from bench.bench_meld import _labels_version, population

CACHE = Path(__file__).resolve().parents[1] / "runs" / "bench_lfd"
CALIBRATION_PEOPLE = 76


def calibrated_meld(seed: int = 0, cache: Path = CACHE):
    """``(model, gate, test, styles, fit_seconds)``: MIND MELD on participants 1-76 of population ``seed``,
    its :class:`~mindmeld_lfd.meld.gating.CorrectionGate`, the held-out people's calibration data and every
    person's true style. The model is read from the cache when its key matches (``fit_seconds`` is then
    the time of the fit that made it)."""
    from mindmeld_lfd.meld import MindMeld, MindMeldConfig
    from mindmeld_lfd.meld.gating import CorrectionGate

    dataset, styles, tasks = population(seed)
    people = dataset.participants
    train = dataset.subset(participants=people[:CALIBRATION_PEOPLE], tasks=tasks)
    test = dataset.subset(participants=people[CALIBRATION_PEOPLE:], tasks=tasks)
    config = MindMeldConfig(seed=seed, progress=False)
    key = hashlib.sha256(json.dumps(config.to_dict(), sort_keys=True, default=str).encode()).hexdigest()[:10]
    folder = Path(cache) / f"meld_seed{seed}_{_labels_version()}_{key}"
    if (folder / "model" / "weights.pt").exists():
        model = MindMeld.load(folder / "model")
        fit_seconds = json.loads((folder / "fit.json").read_text())["fit_seconds"]
    else:
        started = time.perf_counter()
        model = MindMeld(config).fit(train)
        fit_seconds = time.perf_counter() - started
        model.save(folder / "model")
        (folder / "fit.json").write_text(json.dumps({"fit_seconds": fit_seconds}) + "\n")
    gate = CorrectionGate().fit(model, train)
    return model, gate, test, styles, fit_seconds


if __name__ == "__main__":
    started = time.process_time()
    model, gate, test, styles, seconds = calibrated_meld()
    print(f"fit {seconds:.0f} s; gate threshold {gate.threshold_:.2f}; cpu {time.process_time() - started:.0f} s")
