"""The ``mindmeld-lfd`` command: the one edge where arguments, files and screens meet the layers.

Each command group has an ``_add_<group>_commands(subparsers)`` function that
registers its sub-commands with ``set_defaults(handler=...)``; a handler takes the
parsed arguments and returns an exit status. Every :class:`MindMeldError` (a user
mistake) prints one line, ``mindmeld-lfd: error: ...``, and exits with status 2.
"""

from __future__ import annotations

import argparse
import sys

from mindmeld_lfd import __version__
from mindmeld_lfd.errors import MindMeldError

USAGE_ERROR = 2


class _Parser(argparse.ArgumentParser):
    """argparse, but a usage mistake is one readable line and status 2, no usage dump."""

    def error(self, message: str):  # noqa: D401 - argparse API
        self.exit(USAGE_ERROR, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="mindmeld-lfd",
                     description="MIND MELD and Reciprocal MIND MELD: learn from, correct and coach "
                                 "suboptimal human teachers.")
    parser.add_argument("--version", action="version", version=f"mindmeld-lfd {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for add in _COMMAND_GROUPS:
        add(sub)
    return parser


_COMMAND_GROUPS: list = []


def command_group(function):
    """Register a function that adds one group of sub-commands."""
    _COMMAND_GROUPS.append(function)
    return function


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return USAGE_ERROR if args.command is None else 0
    try:
        return int(handler(args) or 0)
    except MindMeldError as exc:
        print(f"mindmeld-lfd: error: {exc}", file=sys.stderr)
        return USAGE_ERROR
    except KeyboardInterrupt:
        print("mindmeld-lfd: interrupted", file=sys.stderr)
        return 130


# ------------------------------------------------------------------ commands
# Each group below: one `@command_group` function. Keep them in layer order.


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
