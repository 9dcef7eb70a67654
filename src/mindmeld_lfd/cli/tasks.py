"""The ``tasks`` commands: build, show and render the calibration task set."""

from __future__ import annotations

import sys

from mindmeld_lfd.cli.outputs import add_overwrite_option
from mindmeld_lfd.cli.parser import Parser, folder_argument, seed_argument


def add_commands(sub) -> None:
    p = sub.add_parser("tasks", help="the calibration task set: build, show, render")
    tasks = p.add_subparsers(dest="tasks_command", metavar="TASKS_COMMAND", parser_class=Parser, required=True)
    build = tasks.add_parser("build", help="generate the 16 calibration rollouts and their optimal labels")
    build.add_argument(
        "--out", type=folder_argument, default="runs/tasks", help="task-set folder to write (default: runs/tasks)"
    )
    build.add_argument("--seed", type=seed_argument, default=0, help="seed of the rollout perturbations (default: 0)")
    build.add_argument(
        "--cache-dir",
        type=folder_argument,
        default=None,
        help="label-oracle cache (default: $MINDMELD_LFD_CACHE/oracle or ~/.cache/mindmeld-lfd/oracle)",
    )
    add_overwrite_option(build, "a task set")
    build.set_defaults(handler=_tasks_build)
    show = tasks.add_parser("show", help="print a table of the tasks in a task-set folder")
    show.add_argument("dir", nargs="?", default="runs/tasks", help="task-set folder (default: runs/tasks)")
    show.set_defaults(handler=_tasks_show)
    render = tasks.add_parser("render", help="write a contact sheet (PNG) of every rollout and its labels")
    render.add_argument("dir", nargs="?", default="runs/tasks", help="task-set folder (default: runs/tasks)")
    render.add_argument("--out", default=None, help="PNG to write (default: DIR/contact_sheet.png)")
    add_overwrite_option(render, "a contact sheet")
    render.set_defaults(handler=_tasks_render)


def _tasks_build(args) -> int:
    import time

    from tqdm import tqdm

    from mindmeld_lfd.artifacts import TASK_SET
    from mindmeld_lfd.cli.outputs import check_output_folder, clear_output_folder
    from mindmeld_lfd.tasks.calibration import CalibrationConfig, build_task_set
    from mindmeld_lfd.tasks.io import write_task_set

    check_output_folder(args.out, TASK_SET, overwrite=args.overwrite)  # before the rollouts are built
    config = CalibrationConfig(seed=args.seed)
    started = time.perf_counter()
    total = len(config.plan) + len({p.scene for p in config.plan})
    with tqdm(total=total, desc="tasks build", unit="step", file=sys.stderr) as bar:

        def progress(what: str) -> None:
            bar.set_postfix_str(what)
            bar.update(1)

        task_set = build_task_set(config, cache_dir=args.cache_dir, progress=progress)
    if args.overwrite:  # the set is built: the old one goes whole, rollouts of tasks this set lacks included
        clear_output_folder(args.out, TASK_SET)
    index = write_task_set(task_set, args.out)
    outcomes = {o: sum(t.outcome == o for t in task_set.tasks) for o in ("goal", "collision", "timeout")}
    print(
        f"wrote {len(task_set.tasks)} calibration tasks ({len(task_set.practice_tasks)} practice; "
        + ", ".join(f"{n} {o}" for o, n in outcomes.items() if n)
        + f") and {len(task_set.test_tasks)} test task(s) to {index.parent} "
        f"in {time.perf_counter() - started:.1f} s"
    )
    return 0


def _tasks_show(args) -> int:
    from mindmeld_lfd.tasks.io import load_task_set

    task_set = load_task_set(args.dir)
    rows = [("task", "scene", "behaviour", "steps", "seconds", "outcome", "practice")]
    rows += [
        (
            t.name,
            t.scene.name,
            t.behaviour,
            str(t.rollout.length),
            f"{t.rollout.duration:.1f}",
            t.outcome,
            "yes" if t.practice else "no",
        )
        for t in task_set.tasks
    ]
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    numeric = {3, 4}
    for r in rows:
        print("  ".join(c.rjust(w) if i in numeric else c.ljust(w) for i, (c, w) in enumerate(zip(r, widths))).rstrip())
    for t in task_set.test_tasks:
        print(
            f"test task {t.name}: scene {t.scene_name}, start ({t.start.x:g}, {t.start.y:g}, "
            f"{t.start.heading:.3g} rad), time limit {t.time_limit:g} s"
        )
    return 0


def _tasks_render(args) -> int:
    from pathlib import Path

    from mindmeld_lfd.cli.outputs import check_output_file
    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.tasks.io import load_task_set
    from mindmeld_lfd.tasks.render import render_contact_sheet

    task_set = load_task_set(args.dir)
    out = Path(args.out) if args.out else Path(args.dir) / "contact_sheet.png"
    if out.suffix.lower() != ".png":
        raise ConfigError(f"--out {out}: the contact sheet is a PNG; give a file name ending in .png")
    check_output_file(out, overwrite=args.overwrite)  # before the rollouts are drawn
    print(f"wrote {render_contact_sheet(task_set, out)}")
    return 0
