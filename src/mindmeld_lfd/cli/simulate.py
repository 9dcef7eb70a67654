"""The ``simulate`` command: a population of synthetic teachers labels the calibration tasks, or takes part in
the simulated MIND MELD study (``simulate mindmeld-study``, in :mod:`mindmeld_lfd.cli.study`)."""

from __future__ import annotations

from mindmeld_lfd.cli.outputs import add_overwrite_option
from mindmeld_lfd.cli.parser import Parser, folder_argument, seed_argument


def add_commands(sub) -> None:
    p = sub.add_parser("simulate", help="simulated people: record synthetic teachers with known styles")
    simulate = p.add_subparsers(dest="simulate_command", metavar="SIMULATE_COMMAND", parser_class=Parser, required=True)
    calibration = simulate.add_parser(
        "calibration", help="a population labels the calibration tasks (dataset + true styles)"
    )
    calibration.add_argument("--participants", type=int, default=76, help="number of people (default: 76)")
    calibration.add_argument(
        "--seed", type=seed_argument, default=0, help="seed of the styles and the noise (default: 0)"
    )
    calibration.add_argument(
        "--out",
        required=True,
        type=folder_argument,
        help="folder to write calibration.parquet, styles.parquet, config.json and teachers.png into",
    )
    calibration.add_argument(
        "--tasks", default=None, help="task-set folder (mindmeld-lfd tasks build); default: build the default set"
    )
    calibration.add_argument(
        "--cache-dir", type=folder_argument, default=None, help="label-oracle cache when building the task set"
    )
    add_overwrite_option(calibration, "a calibration simulation")
    calibration.set_defaults(handler=_simulate_calibration)
    from mindmeld_lfd.cli.study import add_simulate_command

    add_simulate_command(simulate)

    from mindmeld_lfd.cli.reciprocal import add_simulate_commands

    add_simulate_commands(simulate)


CALIBRATION_OUTPUTS = ("calibration.parquet", "styles.parquet", "config.json", "teachers.png")
"""The files ``simulate calibration`` writes into ``--out``: written together or not at all."""


def _check_outputs(out, names) -> None:
    """Refuse, before any work, an ``--out`` whose files could not all be written: a folder (or other non-file)
    where one of them goes, or a folder this process may not write into."""
    import os

    from mindmeld_lfd.errors import ConfigError

    for name in names:
        path = out / name
        if path.exists() and not path.is_file():
            what = "a folder" if path.is_dir() else "not a regular file"
            raise ConfigError(
                f"--out {out}: {path} is {what}, so {name} cannot be written there; "
                f"move it away or give another --out (nothing was written)"
            )
    existing = out  # out, or the nearest folder above it that exists (out is created in it)
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    if not existing.is_dir():
        raise ConfigError(f"--out {out}: {existing} is a file, not a folder; give a folder path (nothing was written)")
    if not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(
            f"--out {out}: {existing} is not writable; give a folder you may write into (nothing was written)"
        )


def _write_together(out, writers: dict) -> None:
    """Write every file of ``writers`` (name -> function writing that file at a given path) into ``out``, or none.

    Each file is first written to a hidden temporary name in ``out`` (same folder, so the move is a rename); only
    when all of them are written are they renamed into place. A failure while writing (a full disk, a refused
    path) removes the temporary files and leaves ``out`` as it was, old files included, and a folder this call
    created is removed again. Each rename is atomic, the set of them is not: the renames are the only window
    in which old and new files can be mixed, and they happen after every file was written successfully.
    """
    import os
    import secrets

    missing = []  # the folders this call creates, deepest first, to remove again on failure
    folder = out
    while not folder.exists() and folder != folder.parent:
        missing.append(folder)
        folder = folder.parent
    token = f"{os.getpid()}-{secrets.token_hex(4)}"
    out.mkdir(parents=True, exist_ok=True)
    staged = []
    try:
        for name, write in writers.items():
            target = out / name
            # keep the suffix: the writers choose the file type by it (.parquet, .png)
            tmp = out / f".{target.stem}.{token}.partial{target.suffix}"
            write(tmp)
            staged.append((tmp, target))
    except BaseException:
        for leftover in out.glob(f".*.{token}.partial*"):  # a writer's own temporary file included
            leftover.unlink(missing_ok=True)
        for folder in missing:
            try:
                folder.rmdir()
            except OSError:
                break
        raise
    try:
        for tmp, target in staged:
            os.replace(tmp, target)
    finally:  # a rename refused (a folder made there meanwhile): no temporary file is left behind
        for tmp, _ in staged:
            tmp.unlink(missing_ok=True)


def _simulate_calibration(args) -> int:
    import json
    import time
    from dataclasses import asdict
    from pathlib import Path

    from mindmeld_lfd.artifacts import CALIBRATION
    from mindmeld_lfd.cli.outputs import check_output_folder
    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.tasks.dataset import write_dataset
    from mindmeld_lfd.teachers.figures import plot_teachers
    from mindmeld_lfd.teachers.population import Population, record_calibration

    if args.participants < 1:
        raise ConfigError(f"--participants must be >= 1, got {args.participants}")
    out = Path(args.out)
    check_output_folder(out, CALIBRATION, overwrite=args.overwrite)
    _check_outputs(out, CALIBRATION_OUTPUTS)  # before the task set is built and the population simulated
    started = time.perf_counter()
    if args.tasks is not None:
        from mindmeld_lfd.tasks.io import load_task_set

        task_set, tasks_source = load_task_set(args.tasks), str(args.tasks)
    else:
        from mindmeld_lfd.tasks.calibration import build_task_set

        task_set, tasks_source = build_task_set(cache_dir=args.cache_dir), "built: CalibrationConfig()"
    population = Population(args.participants, args.seed)
    frame, styles = record_calibration(population, task_set, seed=args.seed)
    config = {
        "command": "simulate calibration",
        "participants": args.participants,
        "seed": args.seed,
        "tasks": tasks_source,
        "task_names": [t.name for t in task_set.tasks],
        "practice_tasks": [t.name for t in task_set.practice_tasks],
        "population_distribution": asdict(population.distribution),
    }
    # The labels (calibration.parquet) and their truth (styles.parquet) must never come from different runs.
    _write_together(
        out,
        {
            "calibration.parquet": lambda path: write_dataset(frame, path),
            "styles.parquet": lambda path: styles.to_parquet(path, index=False),
            "config.json": lambda path: path.write_text(json.dumps(config, indent=2) + "\n", encoding="utf-8"),
            "teachers.png": lambda path: plot_teachers(frame, styles, path),
        },
    )
    print(
        f"wrote {args.participants} participants x {len(task_set.tasks)} tasks ({len(frame)} rows) to {out}/"
        f"calibration.parquet, styles.parquet, config.json, teachers.png in {time.perf_counter() - started:.1f} s"
    )
    return 0
