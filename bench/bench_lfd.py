"""Probe: BC, DAgger, MIND MELD-DAgger and oracle-DAgger on ``test_1`` with a few synthetic teachers.

Issue 11's first question: is oracle-DAgger an upper bound (it should reach the goal for >= 90 % of
participants by iteration 8, and no teacher's plain DAgger should beat it)? And how good are MIND MELD's
corrected labels on the LfD rollouts themselves (MAE and signed bias against optimal, per iteration)?

Protocol (MIND MELD Sec. V-C, Alg. 1 lines 1-11, shortened): MIND MELD with the default config is
meta-trained on participants 1-76 of the benchmark population (bench_meld, seed 0; fitted once and cached,
``bench/lfd_meld.py``); the test teachers are held-out participants 77.. of the same population, whose
calibration labels give their embedding ``w``; each drives one initial demonstration of ``test_1`` (-> ``pi_0``, shared by
its conditions; oracle-DAgger's ``pi_0`` is trained on the oracle's own drive of ``test_1``), then
each condition runs ``--iterations`` rounds. Evaluation at iteration ``n`` is the rollout of
``pi_{n-1}`` (what the person watches). Run: ``.venv/bin/python -m bench.bench_lfd``.
"""

from __future__ import annotations

import argparse
import json
import os
import time

import numpy as np
import torch

from bench._record import record
from bench.lfd_meld import CALIBRATION_PEOPLE, calibrated_meld
from mindmeld_lfd.expert.closed_loop import oracle_controller
from mindmeld_lfd.expert.oracle import LabelOracle
from mindmeld_lfd.lfd import (
    LearnerConfig,
    Policy,
    PolicyConfig,
    Transitions,
    bc,
    copy_policy,
    dagger,
    demonstration_transitions,
    mindmeld_dagger,
    oracle_dagger,
)
from mindmeld_lfd.sim.rollout import rollout
from mindmeld_lfd.sim.scene import get_scene
from mindmeld_lfd.teachers import Population, Truth

COMMAND = ".venv/bin/python -m bench.bench_lfd"
CONDITIONS = ("bc", "dagger", "mindmeld", "oracle")


def _gated_quality(learner, model, embedding, gate) -> list[dict]:
    """Per round of a MIND MELD-DAgger learner: MAE / bias of the raw, plainly corrected and gated labels
    against optimal, all recomputed from the same raw labels (the learner trained on one of them)."""
    from mindmeld_lfd.lfd.labels import CorrectedLabels

    source = CorrectedLabels(None, model, embedding)
    out = []
    for entry, run in zip(learner.records_, learner.trajectories_, strict=True):
        rows = learner.dataset_.select(learner.dataset_.rounds == entry.iteration)
        raw, optimal = rows.raw_labels, rows.optimal_labels
        if len(raw) == 0:
            out.append({})
            continue
        states = source.states(run)
        states = None if states is None else states[: len(raw)]
        plain = model.correct(raw[:, None], embedding, states)[:, 0]
        gated = gate.correct(model, raw[:, None], embedding, states)[:, 0]
        out.append(
            {
                f"{name}_{stat}": value
                for name, labels in (("raw", raw), ("plain", plain), ("gated", gated))
                for stat, value in zip(("mae", "bias"), _error(labels, optimal), strict=True)
            }
            | {"gate_mean": float(np.mean(gate.gate(model, raw[:, None], states))), "steps": len(raw)}
        )
    return out


def _error(labels, optimal):
    d = labels - optimal
    return float(np.mean(np.abs(d))), float(np.mean(d))


def _teacher_runs(index, population, oracle, scene, model, embedding, gate, use_gate, policy_config, config):
    teacher = population.teacher(index, Truth(oracle=oracle))
    initial, demo = demonstration_transitions(teacher, scene, config, truth=oracle)
    pi0 = Policy(policy_config).fit(initial)
    # the upper bound's initial demonstration is the oracle's own drive (the optimal demonstrator)
    (own,) = rollout(scene, oracle_controller(oracle), car=config.car, camera=config.camera)
    optimal_initial = Transitions.from_trajectory(own, own.commands, 0, optimal_labels=own.commands)
    learners = {
        "bc": bc(scene, teacher, copy_policy(pi0), initial, config, truth=oracle),
        "dagger": dagger(scene, teacher, copy_policy(pi0), initial, config, truth=oracle),
        "mindmeld": mindmeld_dagger(
            scene, teacher, model, embedding, copy_policy(pi0), initial, config, oracle, gate if use_gate else None
        ),
        "oracle": oracle_dagger(scene, oracle, Policy(policy_config).fit(optimal_initial), optimal_initial, config),
    }
    out = {"demonstration": demo.outcome, "demonstration_steps": demo.steps}
    for name, learner in learners.items():
        started = time.perf_counter()
        out[name] = [r.to_dict() for r in learner.run()]
        out[f"{name}_seconds"] = time.perf_counter() - started
    out["gating"] = _gated_quality(learners["mindmeld"], model, embedding, gate)
    return out


def _table(rows, header) -> list[str]:
    return ["| " + " | ".join(header) + " |", "|" + "---|" * len(header), *("| " + " | ".join(r) + " |" for r in rows)]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--teachers", type=int, default=4)
    parser.add_argument("--iterations", type=int, default=8)
    parser.add_argument("--no-gate", action="store_true", help="MIND MELD-DAgger trains on the ungated corrections")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-record", action="store_true", help="print, do not write BENCHMARKS.md")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    started = time.perf_counter()
    scene = get_scene("test_1")
    oracle = LabelOracle(scene)
    model, gate, calibration, styles_all, fit_seconds = calibrated_meld(0)
    population = Population(CALIBRATION_PEOPLE + len(calibration.participants), 0)
    people = calibration.participants[: args.teachers]
    embeddings = {p: model.embed(calibration.subset(participants=[p])) for p in people}
    meld_seconds = time.perf_counter() - started
    config = LearnerConfig(rounds=args.iterations, seed=args.seed)
    styles = population.styles_frame().iloc[CALIBRATION_PEOPLE:].reset_index(drop=True)
    runs = []
    for i, person in enumerate(people):
        policy_config = PolicyConfig(seed=args.seed * 100 + i)  # one policy seed per person
        index = CALIBRATION_PEOPLE + i
        runs.append(
            _teacher_runs(
                index,
                population,
                oracle,
                scene,
                model,
                embeddings[person],
                gate,
                not args.no_gate,
                policy_config,
                config,
            )
        )
        print(person, {c: sum(r["evaluation"]["goal_reached"] for r in runs[-1][c]) for c in CONDITIONS}, flush=True)
    total = time.perf_counter() - started

    n, iterations = len(runs), args.iterations
    goal = {c: np.array([[r["evaluation"]["goal_reached"] for r in run[c]] for run in runs]) for c in CONDITIONS}
    distance = {c: np.array([[r["evaluation"]["final_distance"] for r in run[c]] for run in runs]) for c in CONDITIONS}
    lines = [
        f"{n} held-out synthetic test teachers (benchmark population, seed 0, participants 77..) x {iterations} "
        f"iterations on `test_1`; MIND MELD with the default config meta-trained on participants 1-76 (fit "
        f"{fit_seconds:.0f} s, cached); MIND MELD-DAgger trains on the {'ungated' if args.no_gate else 'gated'} "
        f"corrections; policy `PolicyConfig()` defaults, seed 100 * seed + teacher; "
        f"LearnerConfig defaults (oracle-DAgger: `oracle_dagger`'s). Wall time {total:.0f} s (model, gate, "
        f"embeddings {meld_seconds:.0f} s), one thread, load average {os.getloadavg()[0]:.1f} at the end.",
        "",
        "Goal rate per iteration (fraction of teachers whose policy reached the ball at that iteration):",
        "",
    ]
    header = ["condition", *(str(k + 1) for k in range(iterations)), "goal count (mean)", "final distance m (mean)"]
    rows = [
        [
            c,
            *(f"{goal[c][:, k].mean():.2f}" for k in range(iterations)),
            f"{goal[c].sum(1).mean():.2f}",
            f"{distance[c].mean():.1f}",
        ]
        for c in CONDITIONS
    ]
    lines += _table(rows, header)
    by_eight = goal["oracle"].any(1).mean()
    beaten = [people[i] for i in range(n) if goal["dagger"][i].sum() > goal["oracle"][i].sum()]
    lines += [
        "",
        f"Upper bound: oracle-DAgger reached the goal at least once by iteration {iterations} for "
        f"{by_eight:.0%} of teachers (target >= 90 %: {'met' if by_eight >= 0.9 else 'NOT met'}); plain DAgger "
        f"reached it more often than oracle-DAgger for {len(beaten)} teacher(s){': ' + ', '.join(beaten) if beaten else ''}"
        f" (target: none).",
        "",
        "Label quality on the rollouts (degrees, against the optimal labels; mean over teachers per iteration; "
        "bias = mean(label - optimal)):",
        "",
    ]
    quality = []
    for k in range(iterations):

        def mean(key, k=k):
            values = [run["gating"][k][key] for run in runs if run["gating"][k]]
            return f"{np.mean(values):+.0f}" if "bias" in key else f"{np.mean(values):.0f}" if values else "-"

        gates = [run["gating"][k]["gate_mean"] for run in runs if run["gating"][k]]
        quality.append(
            [
                str(k + 1),
                *(mean(f"{n}_{s}") for n in ("raw", "plain", "gated") for s in ("mae", "bias")),
                f"{np.mean(gates):.2f}" if gates else "-",
                mean("steps"),
            ]
        )
    header = ["iteration", "teacher MAE", "teacher bias", "corrected MAE", "corrected bias", "gated MAE"]
    lines += _table(quality, [*header, "gated bias", "mean gate", "labels (mean)"])
    pooled = {n: [] for n in ("raw", "plain", "gated")}
    for run in runs:
        for entry in run["gating"]:
            for n in pooled:
                if entry:
                    pooled[n].append((entry[f"{n}_mae"], entry["steps"]))
    weighted = {n: sum(m * w for m, w in v) / max(sum(w for _, w in v), 1) for n, v in pooled.items()}
    lines += [
        "",
        f"All MIND MELD-DAgger rounds pooled (weighted by labels): teacher MAE {weighted['raw']:.1f}, "
        f"corrected {weighted['plain']:.1f}, gated {weighted['gated']:.1f} degrees.",
        "",
        "CPU seconds per round (mean over teachers and iterations; collect = rollouts + labels, fit = training):",
        "",
    ]
    cost = []
    for c in CONDITIONS:
        col = np.mean([r["collect_seconds"] for run in runs for r in run[c]])
        fit = np.mean([r["fit_seconds"] for run in runs for r in run[c]])
        cost.append([c, f"{col:.2f}", f"{fit:.2f}", f"{col + fit:.2f}"])
    lines += _table(cost, ["condition", "collect", "fit", "round"])
    lines += ["", "Per teacher (true style; goal count per condition over the iterations):", ""]
    per = []
    for i, run in enumerate(runs):
        s = styles.iloc[i]
        per.append(
            [
                people[i],
                f"{s['log_gain']:+.2f}",
                f"{s['tau']:+.2f}",
                f"{run['demonstration']} ({run['demonstration_steps']} steps)",
                *(str(int(goal[c][i].sum())) for c in CONDITIONS),
            ]
        )
    lines += _table(per, ["teacher", "log gain", "delay s", "own demonstration", *CONDITIONS])
    body = "\n".join(lines)
    print(body)
    print(json.dumps({c: goal[c].sum(1).tolist() for c in CONDITIONS}))
    if not args.no_record:
        record("lfd_learners", "Learners on test_1: BC, DAgger, MIND MELD-DAgger, oracle-DAgger", COMMAND, body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
