"""What a command may write where: the one check every writing command makes before it does any work.

An output folder holding another kind of artifact (:mod:`mindmeld_lfd.artifacts`), or files of no artifact, is
refused; one holding an artifact of the command's own kind is replaced only with ``--overwrite`` (a command that
resumes, like ``simulate mindmeld-study``, goes on into it: its own config check decides). An output file that is
one of the command's inputs is refused, ``--overwrite`` or not; an existing output file is replaced only with
``--overwrite``. Each refusal is a :class:`~mindmeld_lfd.errors.ConfigError` (one line, exit status 2) raised
before anything is written.
"""

from __future__ import annotations

from pathlib import Path

from mindmeld_lfd.artifacts import DESCRIPTIONS, describe, folder_kind
from mindmeld_lfd.errors import ConfigError


def add_overwrite_option(parser, what: str) -> None:
    """``--overwrite``: replace ``what`` (e.g. "a model") already at ``--out``."""
    parser.add_argument(
        "--overwrite", action="store_true", help=f"replace {what} already at --out (default: refuse, writing nothing)"
    )


def check_output_folder(out, kind: str, *, overwrite: bool = False, resume: bool = False, option: str = "--out"):
    """Refuse writing ``kind`` (an :mod:`mindmeld_lfd.artifacts` kind) into the folder ``out`` when it holds
    something else, or the same kind without ``overwrite``; ``resume``: the same kind is where the command goes on.
    Returns whether ``out`` already holds ``kind``."""
    held = folder_kind(out)
    if held is None:
        return False
    if held != kind:
        raise ConfigError(
            f"{option} {out} holds {describe(out, held)}, not {DESCRIPTIONS[kind].split(' (')[0]}: give an empty or "
            "new folder (nothing was written)"
        )
    if not (resume or overwrite):
        raise ConfigError(
            f"{option} {out} already holds {DESCRIPTIONS[kind]}; pass --overwrite to replace it, or give another "
            "folder (nothing was written)"
        )
    return True


def check_output_file(out, inputs=(), *, overwrite: bool = False, option: str = "--out") -> None:
    """Refuse the output file ``out`` when it is one of ``inputs`` (paths; None skipped), always, or when it exists
    and ``overwrite`` is not given, or when it is a folder."""
    out = Path(out)
    for given in inputs:
        if given is not None and _same_file(out, Path(given)):
            raise ConfigError(
                f"{option} {out} is this command's input {given}: write to another file (the input was left as it was)"
            )
    if out.is_dir():
        raise ConfigError(f"{option} {out} is a folder; give a file name (nothing was written)")
    if out.exists() and not overwrite:
        raise ConfigError(
            f"{option} {out} already exists; pass --overwrite to replace it, or give another file (nothing was written)"
        )


def _same_file(a: Path, b: Path) -> bool:
    """Whether ``a`` and ``b`` name one file (through links and relative paths too)."""
    try:
        if a.exists() and b.exists():
            return a.samefile(b)
    except OSError:
        pass
    return a.expanduser().resolve() == b.expanduser().resolve()
