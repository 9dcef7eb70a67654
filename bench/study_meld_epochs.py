"""Probe: MIND MELD's epoch budget on a simulated study's own data (what ``--meld-epochs`` buys).

Fits MIND MELD on the calibration group of a study folder (``simulate mindmeld-study --out DIR``) as the study
does (``study.study_config.meld_config``) with each ``--epochs`` budget, then scores each fit and the study's
saved model on the calibration-task labels of up to ``--held-out`` complete test participants (held out:
embedded from their embedding tasks, scored on the rest; ``meld.evaluate``). Prints the held-out MAE improvement
and the fit's CPU seconds per budget. Run: ``.venv/bin/python -m bench.study_meld_epochs DIR --epochs 30,50``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import torch

from mindmeld_lfd.meld import MindMeld
from mindmeld_lfd.meld.evaluate import evaluate
from mindmeld_lfd.store import StudyStore
from mindmeld_lfd.study.calibration_data import calibration_dataset
from mindmeld_lfd.study.study_config import StudyConfig, meld_config
from mindmeld_lfd.tasks.io import load_task_set


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", help="a study folder (config.json, study.db, tasks/, meld/)")
    parser.add_argument("--epochs", default="30,50", help="MIND MELD max_epochs budgets, comma-separated")
    parser.add_argument("--held-out", type=int, default=20, help="at most this many complete test participants")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    directory = Path(args.study)
    config = StudyConfig.from_dict(json.loads((directory / "config.json").read_text()))
    store = StudyStore.open(directory / "study.db")
    tasks = load_task_set(directory / "tasks")
    people = store.participants(config.study)
    done = people[(people["group"] == "test") & (people["status"] == "complete")]["participant"]
    held_out = list(done)[: args.held_out]
    calibration = calibration_dataset(store, config.study, tasks, config.participants("calibration"))
    test = calibration_dataset(store, config.study, tasks, held_out, what="the held-out test participants")
    print(f"{len(config.participants('calibration'))} calibration participants, {len(held_out)} held out")
    for epochs in (int(e) for e in args.epochs.split(",")):
        started = time.process_time()
        model = MindMeld(meld_config(StudyConfig(seed=config.seed, meld_epochs=epochs))).fit(calibration)
        cpu = time.process_time() - started
        print(
            f"meld_epochs {epochs}: held-out MAE improvement {evaluate(model, test).improvement_mae:.3f}, fit {cpu:.0f} CPU s"
        )
    saved = evaluate(MindMeld.load(directory / "meld"), test).improvement_mae
    print(f"the study's saved model (meld_epochs {config.meld_epochs}): held-out MAE improvement {saved:.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
