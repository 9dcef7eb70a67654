"""Run every benchmark in turn (``make bench``); each records its own section of BENCHMARKS.md."""

from __future__ import annotations

import importlib
import sys

MODULES = (
    "bench.bench_sim",
    "bench.bench_oracle",
    "bench.bench_tasks",
    "bench.bench_style",
    "bench.bench_meld",
    "bench.bench_meld_pilot",
    "bench.bench_lfd",
)


def main() -> int:
    failed = []
    for name in MODULES:
        print(f"== {name}", flush=True)
        module = importlib.import_module(name)
        try:
            status = module.main()
            if status not in (0, None):
                failed.append(name)
        except SystemExit as exc:
            if exc.code not in (0, None):
                failed.append(name)
    if failed:
        print("failed: " + ", ".join(failed), file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
