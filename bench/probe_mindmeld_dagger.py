"""Probe: MIND MELD-DAgger (or DAgger) alone for a finished study's test participants, policy options side by side.

Reads a study folder written by ``simulate mindmeld-study`` (its config, MIND MELD model and each test
participant's stored embedding), rebuilds each participant's teacher, initial demonstration and ``pi_0``
exactly as the study did, then runs MIND MELD-DAgger for ``--rounds`` rounds once per ``--variant`` (JSON
``PolicyConfig`` overrides; ``{"gate": true}`` adds the uncertainty gate), all from the same ``pi_0``. Prints
per participant and variant the outcome string (G goal, c collision, t timeout), the goal count and the
label MAE against the optimal labels, then a table beside the study's own goals per condition and each
participant's true style, with a paired Wilcoxon test of each variant against the study's DAgger;
nothing is written to the study (``--record NAME``: the table goes into BENCHMARKS.md). ``--condition dagger``
reruns the DAgger condition the same way (the same teacher's plain labels, from the same ``pi_0``). Run e.g.
``.venv/bin/python -m bench.probe_mindmeld_dagger DIR --participants 0-11 --variant '{}' --variant
'{"censored_corrections": true}'``.
"""

from __future__ import annotations

import argparse
import json
import shlex
import sys
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch
from scipy.stats import wilcoxon

from bench._record import record
from bench.study_teachers import teacher_rows
from mindmeld_lfd.lfd import Policy
from mindmeld_lfd.lfd.learners import copy_policy, dagger, demonstration_transitions, mindmeld_dagger
from mindmeld_lfd.study.mindmeld_study import correction_gate
from mindmeld_lfd.study.runner import study_context
from mindmeld_lfd.study.study_config import StudyConfig
from mindmeld_lfd.study.teachers import participant_name


def _indices(text: str) -> list[int]:
    if "-" in text:
        first, last = (int(v) for v in text.split("-"))
        return list(range(first, last + 1))
    return [int(v) for v in text.split(",")]


LABELS = {"mindmeld": "MM", "dagger": "DAgger"}


def table(store, study: str, goals: dict[str, list[int]], variants: list[dict], condition: str = "mindmeld") -> str:
    """Markdown: per participant its true style, the study's goals per condition and each variant's goals;
    a row of means and one of the paired Wilcoxon p of each variant against the study's DAgger."""
    stored = teacher_rows(store, study).set_index("participant").loc[list(goals)]
    conditions = [c for c in ("bc", "dagger", "mindmeld", "oracle") if f"goals {c}" in stored]
    names = [f"{LABELS[condition]} {json.dumps(v)}" for v in variants]
    header = ["participant", "log gain", "delay s", *[f"study {c}" for c in conditions], *names]
    rows = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for person, row in stored.iterrows():
        cells = [person, f"{row['log gain']:+.2f}", f"{row['delay s']:+.2f}"]
        cells += [str(int(row[f"goals {c}"])) for c in conditions] + [str(g) for g in goals[person]]
        rows.append("| " + " | ".join(cells) + " |")
    per_variant = np.array([goals[p] for p in stored.index])
    means = [f"{stored[f'goals {c}'].mean():.2f}" for c in conditions] + [f"{m:.2f}" for m in per_variant.mean(0)]
    rows.append("| **mean goals** | | | " + " | ".join(means) + " |")
    dagger = stored["goals dagger"].to_numpy()
    p_values = []
    for column in per_variant.T:
        differs = np.any(column != dagger)
        p_values.append(f"{wilcoxon(column, dagger).pvalue:.3f}" if differs else "-")
    rows.append("| Wilcoxon p vs study DAgger | | | " + " | ".join([""] * len(conditions) + p_values) + " |")
    return "\n".join(rows)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("study", help="a study folder with its calibration group, MIND MELD model and embeddings")
    parser.add_argument("--participants", default="0-11", help="test participant indices: 0-11 or 0,3,5")
    parser.add_argument("--variant", action="append", default=None, help="PolicyConfig overrides, JSON (repeat)")
    parser.add_argument("--rounds", type=int, default=None, help="rounds (default: the study's iterations)")
    parser.add_argument("--record", default=None, help="write the table into BENCHMARKS.md under this name")
    parser.add_argument("--condition", choices=tuple(LABELS), default="mindmeld", help="the condition rerun")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    directory = Path(args.study)
    config_json = (directory / "config.json").read_text()
    config = StudyConfig.from_dict(json.loads(config_json))
    ctx = study_context(str(directory), config_json, "test", None)
    variants = [json.loads(v) for v in (args.variant or ["{}"])]
    if args.condition != "mindmeld" and any(v.get("gate") for v in variants):
        parser.error("the variant option 'gate' is MIND MELD's correction gate; use it with --condition mindmeld")
    embeddings = ctx.store.embeddings(config.study).set_index("participant")["vector"]
    lconfig = replace(config.learner_config(), rounds=args.rounds or config.iterations)
    totals = {i: {"error": [], "cpu": 0.0} for i in range(len(variants))}
    goals: dict[str, list[int]] = {}
    for index in _indices(args.participants):
        name = participant_name("test", index)
        teacher = ctx.teacher("test", index)
        w = np.asarray(embeddings[name], float)
        initial, _ = demonstration_transitions(teacher, ctx.scene, lconfig, truth=ctx.oracle)
        pi0 = Policy(config.policy_config(index)).fit(initial)
        for i, overrides in enumerate(variants):
            overrides = dict(overrides)
            gate = correction_gate(ctx) if overrides.pop("gate", False) else None
            policy = copy_policy(pi0)
            policy.config = replace(policy.config, **overrides)
            started = time.process_time()
            if args.condition == "dagger":
                learner = dagger(ctx.scene, teacher, policy, initial, lconfig, truth=ctx.oracle)
            else:
                learner = mindmeld_dagger(ctx.scene, teacher, ctx.model, w, policy, initial, lconfig, ctx.oracle, gate)
            records = learner.run()
            totals[i]["cpu"] += time.process_time() - started
            outcome = "".join("G" if r.evaluation.goal_reached else r.evaluation.outcome[0] for r in records)
            new = learner.dataset_.select(learner.dataset_.rounds > 0)
            error = np.abs(new.labels - new.optimal_labels)
            goals.setdefault(name, []).append(outcome.count("G"))
            totals[i]["error"].append(error)
            print(
                f"{name} {json.dumps(variants[i])}: {outcome} goals {outcome.count('G')} label MAE {error.mean():.0f}",
                flush=True,
            )
    lines = [
        f"TOTAL {json.dumps(v)}: goals {sum(g[i] for g in goals.values())} label MAE "
        f"{np.concatenate(totals[i]['error']).mean():.1f} CPU s {totals[i]['cpu']:.0f}"
        for i, v in enumerate(variants)
    ]
    body = "\n".join([table(ctx.store, config.study, goals, variants, args.condition), "", *lines])
    print(body)
    if args.record:
        record(
            args.record,
            f"{'DAgger' if args.condition == 'dagger' else 'MIND MELD-DAgger'} under policy variants, "
            f"on the study {directory.name}",
            "python -m bench.probe_mindmeld_dagger " + shlex.join(argv if argv is not None else sys.argv[1:]),
            body,
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
