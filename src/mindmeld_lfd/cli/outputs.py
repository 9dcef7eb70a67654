"""What a command may write where: the one check every writing command makes before it does any work.

An output folder holding another kind of artifact (:mod:`mindmeld_lfd.artifacts`), or files of no artifact, is
refused; one holding an artifact of the command's own kind is replaced only with ``--overwrite`` (a command that
resumes, like ``simulate mindmeld-study``, goes on into it: its own config check decides). An output file that is
one of the command's inputs is refused, ``--overwrite`` or not; an existing output file is replaced only with
``--overwrite``. Each refusal is a :class:`~mindmeld_lfd.errors.ConfigError` (one line, exit status 2) raised
before anything is written. What ``--overwrite`` replaces goes whole: :func:`clear_output_folder` removes every
file and sub-folder the old artifact's writer left, once the command's other checks have passed, so that none of
them stays behind the new one looking current.
"""

from __future__ import annotations

import os
from pathlib import Path

from mindmeld_lfd.artifacts import DESCRIPTIONS, LEFTOVERS, SUBFOLDERS, describe, folder_kind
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


def clear_output_folder(out, kind: str, *, option: str = "--out") -> list[Path]:
    """``--overwrite``: remove from ``out``, when it holds ``kind``, every file that kind's writer leaves
    (:data:`~mindmeld_lfd.artifacts.LEFTOVERS`) and, in its sub-folders, the files of the writer's type
    (:data:`~mindmeld_lfd.artifacts.SUBFOLDERS`: an old report's ``figures/*.png`` with a figure the new report does
    not draw, a task set's ``rollouts/*.parquet`` with a task the new set lacks); a sub-folder left empty goes too,
    every other name stays. Call it after every
    other check of the command has passed, just before it writes, so that a refused command leaves the folder as
    it was; never for a folder the command resumes. A name of the wrong type (a file where the writer keeps a
    folder, a folder where it writes a file, a link) or a folder that may not be changed is refused before
    anything is removed. Returns the paths removed."""
    out = Path(out)
    if not check_output_folder(out, kind, overwrite=True, option=option):
        return []
    what = DESCRIPTIONS[kind].split(" (")[0]
    owned = [out / name for name in sorted(LEFTOVERS[kind]) if os.path.lexists(out / name)]
    for path in owned:
        folder = path.name in SUBFOLDERS
        found = "a link" if path.is_symlink() else "a folder" if path.is_dir() else "a file" if path.is_file() else None
        if found != ("a folder" if folder else "a file"):
            raise ConfigError(
                f"{path}: is {found or 'not a regular file'}, but {what} keeps {'a folder' if folder else 'a file'} "
                "there; move it away or give another folder (nothing was removed or written)"
            )
    folders = [out, *(path for path in owned if path.is_dir())]
    for folder in folders:
        if not os.access(folder, os.W_OK | os.X_OK):
            raise ConfigError(
                f"{option} {out}: {folder} may not be changed (no write permission), so {what} there cannot be "
                "replaced; give another folder (nothing was removed or written)"
            )
    removed = []
    try:
        for path in owned:
            if path.is_dir():
                suffix = SUBFOLDERS[path.name]
                written = [p for p in path.iterdir() if p.suffix == suffix and p.is_file() and not p.is_symlink()]
                for file in written:
                    file.unlink()
                    removed.append(file)
                if not any(path.iterdir()):
                    path.rmdir()
                    removed.append(path)
            else:
                path.unlink()
                removed.append(path)
    except OSError as exc:
        raise ConfigError(
            f"{option} {out}: could not remove {exc.filename or path} ({exc.strerror or exc}) while replacing {what}; "
            "what was removed is gone, rerun with --overwrite once it can be removed"
        ) from exc
    return removed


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
