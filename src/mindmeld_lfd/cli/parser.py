"""The argument parser every command group builds on: a usage mistake is one line and status 2."""

from __future__ import annotations

import argparse
from collections.abc import Callable

USAGE_ERROR = 2
"""Exit status of every user mistake (a bad option, file, row or column)."""
INTERNAL_ERROR = 1
"""Exit status of a bug of ours (the traceback goes to a file, see :func:`mindmeld_lfd.cli.main`)."""


def _integer_argument(text: str, low: int, high: int | None, what: str) -> int:
    """``text`` as an integer in ``low..high`` (None: no upper end), else argparse's one-line refusal."""
    try:
        value = int(text)
    except ValueError:
        value = None
    if value is None or value < low or (high is not None and value > high):
        raise argparse.ArgumentTypeError(f"{what}, got {text!r}" if value is None else f"{what}, got {value}")
    return value


def seed_argument(text: str) -> int:
    """The argparse ``type`` of every ``--seed``: a whole number in 0..2**32-1 (numpy's generators take no negative
    seed, and the seeds are drawn from 32-bit words: a larger one would alias a smaller one, and the seeds derived
    from it could overflow torch's)."""
    return _integer_argument(text, 0, 2**32 - 1, "a seed is an integer in 0..2**32-1 (4294967295)")


def count_argument(text: str) -> int:
    """The argparse ``type`` of a count of processes (``--jobs``, ``--workers``): an integer >= 1."""
    return _integer_argument(text, 1, None, "an integer >= 1")


def folder_argument(text: str) -> str:
    """The argparse ``type`` of a folder the command writes into (``--cache-dir``): refused at once when it is
    an existing file, before any work whose result would have nowhere to go."""
    from pathlib import Path

    if Path(text).expanduser().exists() and not Path(text).expanduser().is_dir():
        raise argparse.ArgumentTypeError(f"{text} is a file, not a folder")
    return text


class Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one readable line and status 2, no usage dump.

    ``build``: a function that adds this parser's arguments, called the first time the parser parses (its ``--help``
    included). A command whose options read their defaults from a layer (``StudyConfig``, the bots' protocols)
    passes one, so the layer, and torch or pandas with it, is imported only when that command is asked for:
    ``mindmeld-lfd --help`` and every other command start without them.
    """

    def __init__(self, *args, build: Callable[[Parser], None] | None = None, **kwargs):
        super().__init__(*args, **kwargs)
        self._build = build

    def parse_known_args(self, args=None, namespace=None):
        build, self._build = self._build, None
        if build is not None:
            build(self)
        return super().parse_known_args(args, namespace)

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(USAGE_ERROR, f"{self.prog}: error: {message} (see {self.prog} --help)\n")
