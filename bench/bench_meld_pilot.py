"""The coupling pilot in forked processes against the sequential pilot, side by side in one run (issue 15).

Fits MIND MELD on the population benchmark's training people (76 x 12, seed 0, ``bench_meld --population``'s
data) with ``MindMeldConfig.parallel_pilot`` True and False, alternated, and records the fit's wall and CPU
seconds (CPU includes the pilot processes), the held-out MAE improvement, and whether the two fits are bit for
bit the same model. ``.venv/bin/python -m bench.bench_meld_pilot [--repeats 2]``.
"""

from __future__ import annotations

import argparse
import os
import statistics

import torch

from bench._record import record
from bench.bench_meld import fit_population

COMMAND = ".venv/bin/python -m bench.bench_meld_pilot"


def same_model(a, b) -> bool:
    left, right = a.network_.state_dict(), b.network_.state_dict()
    return left.keys() == right.keys() and all(torch.equal(left[k], right[k]) for k in left)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=2, help="fits of each variant, alternated (default 2)")
    args = parser.parse_args(argv)
    variants = {"forked pilot (default)": {}, "sequential pilot": {"parallel_pilot": False}}
    runs: dict[str, list] = {name: [] for name in variants}
    load_before = os.getloadavg()
    for _ in range(args.repeats):
        for name, overrides in variants.items():
            model, wall, cpu, *_ = fit_population(0, overrides)
            runs[name].append((model, wall, cpu))
            print(f"{name}: {wall:.1f} s wall, {cpu:.1f} CPU s", flush=True)
    load_after = os.getloadavg()
    rows = []
    for name, fits in runs.items():
        model = fits[0][0]
        rows.append(
            f"| {name} | {statistics.median(f[1] for f in fits):.1f} | {statistics.median(f[2] for f in fits):.1f} "
            f"| {model.coupling_} | {model.history_.epochs} + {model.selection_.pilot_epochs} |"
        )
    first = runs["forked pilot (default)"][0][0]
    identical = all(same_model(first, fit[0]) for fits in runs.values() for fit in fits)
    walls = [statistics.median(f[1] for f in fits) for fits in runs.values()]
    body = (
        f"Population benchmark data (76 training people x 12 tasks, seed 0), {args.repeats} fits of each variant "
        f"alternated, one torch thread each; load average {'/'.join(f'{v:.1f}' for v in load_before)} before, "
        f"{'/'.join(f'{v:.1f}' for v in load_after)} after.\n\n"
        "| pilot | fit wall s (median) | fit CPU s, pilot processes included (median) | coupling chosen "
        "| epochs + the other candidate's pilot epochs |\n|---|---:|---:|---|---|\n" + "\n".join(rows) + "\n\n"
        f"Wall ratio forked / sequential: **{walls[0] / walls[1]:.2f}x**; the fits are "
        + (
            "bit for bit the same model (so the same held-out improvement: `bench_meld --population`)."
            if identical
            else "NOT the same model."
        )
    )
    print(body)
    record(
        "meld_pilot", "MIND MELD's coupling pilot in forked processes vs one after the other (issue 15)", COMMAND, body
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
