"""The ``mindmeld-lfd`` command: the one edge where arguments, files and screens meet the layers.

One module per command group (:mod:`~mindmeld_lfd.cli.scene`, ``expert``, ``tasks``,
``simulate``, ``style``, ``meld``, ``reciprocal``, ``study``, ``report``, ``serve``, ``bot``, ``demo``), each with an ``add_commands(subparsers)``
that registers its sub-commands with ``set_defaults(handler=...)``; a handler takes
the parsed arguments and returns an exit status. This module owns the error
contract of the command line:

* a user mistake (any :class:`~mindmeld_lfd.errors.MindMeldError`, or a file the
  operating system refuses) prints one line, ``mindmeld-lfd: error: ...``, and exits
  with status 2;
* a full disk or quota, or a read-only file system, is one such line too (status 2);
* anything else is a bug of ours: one line naming the exception and the file the
  full traceback was written to (``$MINDMELD_LFD_CACHE/crash/`` or
  ``~/.cache/mindmeld-lfd/crash/``, else the system temp folder), exit status 1.
"""

from __future__ import annotations

import argparse
import errno
import os
import sys
import traceback
from datetime import UTC, datetime
from pathlib import Path

from mindmeld_lfd import __version__
from mindmeld_lfd.cli import bot, demo, expert, meld, reciprocal, report, scene, serve, simulate, study, style, tasks
from mindmeld_lfd.cli.parser import INTERNAL_ERROR, USAGE_ERROR, Parser
from mindmeld_lfd.errors import MindMeldError, hide_url_passwords
from mindmeld_lfd.provenance import software_versions, versions_line

__all__ = ["INTERNAL_ERROR", "USAGE_ERROR", "build_parser", "crash_directory", "main"]

# in layer order (DESIGN.md): the order of `mindmeld-lfd --help`
COMMAND_GROUPS = (scene, expert, tasks, simulate, style, meld, reciprocal, study, report, serve, bot, demo)


def build_parser() -> Parser:
    parser = Parser(
        prog="mindmeld-lfd",
        description="MIND MELD and Reciprocal MIND MELD: learn from, correct and coach suboptimal human teachers.",
    )
    parser.add_argument(
        "--version",
        action=_Version,
        nargs=0,
        help="print this package's version and the numerical libraries' (for a bug report)",
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=Parser)
    for group in COMMAND_GROUPS:
        group.add_commands(sub)
    return parser


class _Version(argparse.Action):
    """``--version``: this package's and the numerical libraries' versions on one line (argparse's own wraps it)."""

    def __call__(self, parser, namespace, values, option_string=None):
        software = software_versions()
        print(f"mindmeld-lfd {__version__} (Python {software['python']}; {versions_line(software)})")
        parser.exit()


def crash_directory() -> Path:
    """Where the traceback of an internal error is written: ``$MINDMELD_LFD_CACHE/crash``, else
    ``~/.cache/mindmeld-lfd/crash``."""
    root = os.environ.get("MINDMELD_LFD_CACHE")
    return (Path(root) if root else Path.home() / ".cache" / "mindmeld-lfd") / "crash"


def _write_traceback(argv: list[str]) -> Path | None:
    """Write the current exception's traceback (with the command line) to a new file; None if nowhere can."""
    import tempfile

    stamp = datetime.now(UTC).strftime("%Y%m%d-%H%M%S")
    software = software_versions()
    text = f"{versions_line(software, names=tuple(software))}\nargv: {argv!r}\n\n{traceback.format_exc()}"
    text = hide_url_passwords(text)  # a --db URL's password never lands in a file
    for folder in (crash_directory(), Path(tempfile.gettempdir())):
        try:
            folder.mkdir(parents=True, exist_ok=True)
            path = folder / f"mindmeld-lfd-crash-{stamp}-{os.getpid()}.txt"
            path.write_text(text, encoding="utf-8")
            return path
        except OSError:
            continue
    return None


def _one_line(exc: BaseException) -> str:
    return " ".join(str(exc).split()) or type(exc).__name__


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    handler = getattr(args, "handler", None)
    if handler is None:
        parser.print_help()
        return USAGE_ERROR if args.command is None else 0
    try:
        return int(handler(args) or 0)
    except MindMeldError as exc:
        print(f"mindmeld-lfd: error: {_one_line(exc)}", file=sys.stderr)
        return USAGE_ERROR
    except KeyboardInterrupt:
        # a command that resumes in its --out folder says so in its parser: set_defaults(resumes=True)
        resume = getattr(args, "resumes", False)
        how = f"; run the same command again to resume in {args.out} (finished work is kept)" if resume else ""
        print(f"mindmeld-lfd: interrupted{how}", file=sys.stderr)
        return 130
    except BrokenPipeError:  # output piped into `head` and closed early: not an error of ours
        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 0
    except (FileNotFoundError, PermissionError, IsADirectoryError, NotADirectoryError, FileExistsError) as exc:
        # the operating system refused a path the user gave (an output folder that is a file, say)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"mindmeld-lfd: error: {where}{exc.strerror or _one_line(exc)}; check the path given", file=sys.stderr)
        return USAGE_ERROR
    except OSError as exc:
        if exc.errno not in _FULL_OR_READ_ONLY:
            return _internal_error(exc, argv)
        # the machine, not the program: a full disk or quota, a read-only file system
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"mindmeld-lfd: error: {where}{exc.strerror}; free some space or write elsewhere", file=sys.stderr)
        return USAGE_ERROR
    except Exception as exc:
        return _internal_error(exc, argv)


_FULL_OR_READ_ONLY = (errno.ENOSPC, errno.EDQUOT, errno.EROFS)


def _internal_error(exc: BaseException, argv: list[str]) -> int:
    """A bug of ours: one line here, the whole traceback in a file (called while ``exc`` is being handled)."""
    path = _write_traceback(argv)
    where = f"full traceback in {path}" if path else "no traceback file could be written"
    print(
        f"mindmeld-lfd: internal error: {type(exc).__name__}: {_one_line(exc)} ({where}; please report it)",
        file=sys.stderr,
    )
    return INTERNAL_ERROR
