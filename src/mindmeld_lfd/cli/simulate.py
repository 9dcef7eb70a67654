"""The ``simulate`` command: a population of synthetic teachers labels the calibration tasks, or takes part in
the simulated MIND MELD study (``simulate mindmeld-study``, in :mod:`mindmeld_lfd.cli.study`)."""

from __future__ import annotations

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
    calibration.set_defaults(handler=_simulate_calibration)
    from mindmeld_lfd.cli.study import add_simulate_command

    add_simulate_command(simulate)

    from mindmeld_lfd.cli.reciprocal import add_simulate_commands

    add_simulate_commands(simulate)


def _simulate_calibration(args) -> int:
    import json
    import time
    from dataclasses import asdict
    from pathlib import Path

    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.tasks.dataset import write_dataset
    from mindmeld_lfd.teachers.figures import plot_teachers
    from mindmeld_lfd.teachers.population import Population, record_calibration

    if args.participants < 1:
        raise ConfigError(f"--participants must be >= 1, got {args.participants}")
    started = time.perf_counter()
    if args.tasks is not None:
        from mindmeld_lfd.tasks.io import load_task_set

        task_set, tasks_source = load_task_set(args.tasks), str(args.tasks)
    else:
        from mindmeld_lfd.tasks.calibration import build_task_set

        task_set, tasks_source = build_task_set(cache_dir=args.cache_dir), "built: CalibrationConfig()"
    population = Population(args.participants, args.seed)
    frame, styles = record_calibration(population, task_set, seed=args.seed)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_dataset(frame, out / "calibration.parquet")
    styles.to_parquet(out / "styles.parquet", index=False)
    config = {
        "command": "simulate calibration",
        "participants": args.participants,
        "seed": args.seed,
        "tasks": tasks_source,
        "task_names": [t.name for t in task_set.tasks],
        "practice_tasks": [t.name for t in task_set.practice_tasks],
        "population_distribution": asdict(population.distribution),
    }
    (out / "config.json").write_text(json.dumps(config, indent=2) + "\n", encoding="utf-8")
    plot_teachers(frame, styles, out / "teachers.png")
    print(
        f"wrote {args.participants} participants x {len(task_set.tasks)} tasks ({len(frame)} rows) to {out}/"
        f"calibration.parquet, styles.parquet, config.json, teachers.png in {time.perf_counter() - started:.1f} s"
    )
    return 0
