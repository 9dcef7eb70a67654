"""``python -m bench.bench_web``: the command BENCHMARKS.md and the docs record for the study app benchmark; the
benchmark itself is the package :mod:`bench.web` (this forwards to :func:`bench.web.cli.main`)."""

from __future__ import annotations

import sys

from bench.web.cli import main

__all__ = ["main"]

if __name__ == "__main__":
    sys.exit(main())
