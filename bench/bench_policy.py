"""Benchmark: CPU seconds per Adam step of the policy's training, network and batch options side by side.

The policy's training is ~95 % of a simulated study's CPU seconds (``bench_study``), so its step cost sets
the study's scale. Each variant fits the same labelled states (the oracle's own drive of ``test_1`` with its
camera images, repeated to at least 512 states) for ``--steps`` Adam steps, one thread; the variants run interleaved
``--repeats`` times (A B C A B C ...) so a change in the machine's load falls on all of them, and the table
gives each one's median CPU ms per step and its ratio to the first (the default).

``--warm`` measures warm-started rounds instead (``PolicyConfig.warm_trainable``: every layer, or the
convolutions fixed): from a policy fitted once (cold, untimed), a first warm round of ``--steps`` Adam steps
on every state (each state's conv features computed inside it) and a second on those states and one more
drive's (only the new ones computed), CPU ms per Adam step of each round, all costs of ``fit`` included.

Run: ``.venv/bin/python -m bench.bench_policy [--steps 200] [--repeats 5] [--warm]``.
"""

from __future__ import annotations

import argparse
import os
import time
from dataclasses import replace

import numpy as np
import torch

from bench._record import record
from mindmeld_lfd.expert.closed_loop import oracle_controller
from mindmeld_lfd.expert.oracle import LabelOracle
from mindmeld_lfd.lfd import Policy, PolicyConfig, Transitions
from mindmeld_lfd.lfd.policy import kinematic_features, one_sided_rows
from mindmeld_lfd.sim.camera import CameraConfig
from mindmeld_lfd.sim.car import wheel_to_action
from mindmeld_lfd.sim.rollout import rollout
from mindmeld_lfd.sim.scene import get_scene

VARIANTS = {
    "default (first stride 2, batch 64)": {},
    "first stride 4": {"first_stride": 4},
    "batch 32": {"batch_size": 32},
    "first stride 4, batch 32": {"first_stride": 4, "batch_size": 32},
    "kinematics only (no image)": {"use_image": False},
}


def labelled_states(n: int = 512) -> Transitions:
    """The oracle's own drive of ``test_1`` (images and labels), repeated to at least ``n`` states."""
    scene = get_scene("test_1")
    (own,) = rollout(scene, oracle_controller(LabelOracle(scene)), camera=CameraConfig())
    one = Transitions.from_trajectory(own, own.commands, 0, optimal_labels=own.commands)
    states = one
    while len(states) < n:
        states = states.extend(one)
    return states


def step_cost(config: PolicyConfig, states: Transitions, steps: int) -> float:
    """CPU seconds per Adam step of one cold fit of exactly ``steps`` steps."""
    batches = -(-len(states) // config.batch_size)
    epochs = -(-steps // batches)
    config = replace(config, epochs=epochs, min_updates=0, warm_updates=0, num_threads=1)
    Policy(replace(config, epochs=1)).fit(states)  # warm-up: allocator, kernels
    started = time.process_time()
    Policy(config).fit(states)
    return (time.process_time() - started) / (epochs * batches)


WARM_VARIANTS = {
    "warm round, every layer": {"warm_trainable": "all"},
    "warm round, last convolution and above (default)": {"warm_trainable": "last_conv"},
    "warm round, above the convolutions": {"warm_trainable": "head"},
}


def warm_round_costs(config: PolicyConfig, states: Transitions, more: Transitions, steps: int) -> tuple[float, float]:
    """CPU seconds per Adam step of two warm rounds of ``steps`` steps after a cold fit on ``states``: the first
    on ``states`` (every state new to a feature cache), the second on ``states`` + ``more``."""
    config = replace(config, epochs=1, min_updates=0, warm_updates=steps, num_threads=1)
    Policy(replace(config, warm_updates=10)).fit(states).fit(states)  # warm-up: allocator, kernels
    policy = Policy(config).fit(states)
    started = time.process_time()
    policy.fit(states)
    first = time.process_time() - started
    bigger = states.extend(more)
    started = time.process_time()
    policy.fit(bigger)
    return first / steps, (time.process_time() - started) / steps


def warm_main(args, states: Transitions) -> int:
    """The ``--warm`` table: each warm variant's two rounds, interleaved ``args.repeats`` times."""
    more = labelled_states(1)
    load_before = os.getloadavg()
    costs = {name: ([], []) for name in WARM_VARIANTS}
    for _ in range(args.repeats):
        for name, options in WARM_VARIANTS.items():
            first, later = warm_round_costs(PolicyConfig(**options), states, more, args.steps)
            costs[name][0].append(first)
            costs[name][1].append(later)
    load_after = os.getloadavg()
    base = [float(np.median(c)) for c in costs[next(iter(WARM_VARIANTS))]]
    rows = [
        f"| {name} | `{WARM_VARIANTS[name]}` | {np.median(first) * 1e3:.2f} | {np.median(first) / base[0]:.2f} | "
        f"{np.median(later) * 1e3:.2f} | {min(later) * 1e3:.2f}-{max(later) * 1e3:.2f} | {np.median(later) / base[1]:.2f} |"
        for name, (first, later) in costs.items()
    ]
    body = "\n".join(
        [
            f"Warm rounds of {args.steps} Adam steps after a cold fit: the first on {len(states)} labelled states of "
            f"`test_1` (the oracle's drive repeated; every state's conv features computed in the round), the "
            f"second with one more drive's {len(more)} states (only theirs computed); one thread, {args.repeats} "
            f"interleaved repeats; load average {load_before[0]:.1f} before, {load_after[0]:.1f} after.",
            "",
            "| warm round | PolicyConfig options | first round, CPU ms per Adam step | ratio | later round, CPU ms "
            "per Adam step | range | ratio to default |",
            "|---|---|---:|---:|---:|---:|---:|",
            *rows,
        ]
    )
    print(body)
    if not args.no_record:
        record(
            "policy_warm_head_step", "CPU per Adam step of a warm round", "python -m bench.bench_policy --warm", body
        )
    return 0


FORMER = "former step (NCHW batches, for-loop Adam), default network"


def former_step_cost(config: PolicyConfig, states: Transitions, steps: int) -> float:
    """CPU seconds per Adam step of the default network trained as ``Policy.fit`` did before this session's
    change: NCHW mini-batches (contiguous after the gather) into NCHW convolutions, the for-loop Adam, the
    same loss and schedule. Kept here only to measure the change side by side in one run."""
    config = replace(config, num_threads=1)
    n = len(states)
    images = torch.as_tensor(np.ascontiguousarray(states.images)).permute(0, 3, 1, 2).float().div_(255.0)
    kinematics = torch.as_tensor(kinematic_features(states.kinematics, config))
    targets = torch.as_tensor(wheel_to_action(states.labels), dtype=torch.float32)
    upper, lower = one_sided_rows(states, config)

    def fit(count: int) -> None:
        network = Policy(config).network_.to(memory_format=torch.contiguous_format).train()
        optimizer = torch.optim.Adam(network.parameters(), lr=config.learning_rate)
        schedule = torch.optim.lr_scheduler.LambdaLR(
            optimizer, lambda step: 0.5 * (1.0 + np.cos(np.pi * min(step, count) / count))
        )
        generator = torch.Generator().manual_seed(0)
        done = 0
        while done < count:
            order = torch.randperm(n, generator=generator)
            for start in range(0, n, config.batch_size):
                rows = order[start : start + config.batch_size]
                error = network(images.index_select(0, rows), kinematics.index_select(0, rows))
                error = error - targets.index_select(0, rows)
                error = torch.where(upper.index_select(0, rows), torch.clamp(error, max=0.0), error)
                error = torch.where(lower.index_select(0, rows), torch.clamp(error, min=0.0), error)
                loss = torch.mean(error**2)
                optimizer.zero_grad(set_to_none=True)
                loss.backward()
                optimizer.step()
                schedule.step()
                float(loss.detach())
                done += 1
                if done >= count:
                    break

    fit(10)  # warm-up
    started = time.process_time()
    fit(steps)
    return (time.process_time() - started) / steps


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=200, help="Adam steps per measured fit")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--no-record", action="store_true", help="print only; leave BENCHMARKS.md alone")
    parser.add_argument("--warm", action="store_true", help="warm rounds, every layer or the convolutions fixed")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    states = labelled_states()
    if args.warm:
        return warm_main(args, states)
    load_before = os.getloadavg()
    costs: dict[str, list[float]] = {name: [] for name in VARIANTS} | {FORMER: []}
    for _ in range(args.repeats):
        for name, options in VARIANTS.items():
            costs[name].append(step_cost(PolicyConfig(**options), states, args.steps))
        costs[FORMER].append(former_step_cost(PolicyConfig(), states, args.steps))
    load_after = os.getloadavg()
    base = float(np.median(costs[next(iter(VARIANTS))]))
    rows = [
        f"| {name} | `{VARIANTS.get(name, {})}` | {np.median(c) * 1e3:.2f} | {min(c) * 1e3:.2f}-{max(c) * 1e3:.2f} | "
        f"{np.median(c) / base:.2f} |"
        for name, c in costs.items()
    ]
    body = "\n".join(
        [
            f"{len(states)} labelled states of `test_1` (the oracle's drive, 64 x 32 camera), {args.steps} Adam steps "
            f"per fit, one thread, {args.repeats} interleaved repeats; load average "
            f"{load_before[0]:.1f} before, {load_after[0]:.1f} after.",
            "",
            "| policy variant | PolicyConfig options | median CPU ms per Adam step | range | ratio to default |",
            "|---|---|---:|---:|---:|",
            *rows,
        ]
    )
    print(body)
    if not args.no_record:
        record("policy_step", "The policy's training step (issue 11)", "python -m bench.bench_policy", body)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
