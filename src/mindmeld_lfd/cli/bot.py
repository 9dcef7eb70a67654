"""The ``bot`` command: synthetic participants join a running study app over its participant socket."""

from __future__ import annotations

import json
import sys

from mindmeld_lfd.cli.parser import folder_argument, seed_argument


def add_commands(sub) -> None:
    sub.add_parser("bot", help="synthetic teachers take part in a running study app, like browsers", build=_options)


def _options(p) -> None:
    """``bot``'s options (added when it is asked for: the protocols' module imports pandas)."""
    from mindmeld_lfd.web.bot import PROTOCOLS

    p.add_argument("--url", required=True, help="the server, e.g. http://127.0.0.1:8000")
    p.add_argument("--participants", type=int, default=1, help="how many bots (default: 1)")
    p.add_argument("--protocol", default=PROTOCOLS[0], choices=PROTOCOLS, help="what they take part in")
    p.add_argument(
        "--token",
        required=True,
        help="the experimenter token (bots create their own participants, stored as synthetic)",
    )
    p.add_argument("--seed", type=seed_argument, default=0, help="seed of the synthetic population (default: 0)")
    p.add_argument("--tasks", default=None, help="task-set folder (default: build it from the server's task seed)")
    p.add_argument(
        "--cache-dir", type=folder_argument, default=None, help="label-oracle cache used when building the task set"
    )
    p.add_argument("--reconnect-for", type=float, default=60.0, help="seconds a bot keeps reconnecting (default: 60)")
    p.add_argument("--timeout", type=float, default=3600.0, help="seconds before the bots give up (default: 3600)")
    p.add_argument(
        "--calibration-participants",
        type=int,
        default=None,
        help="mindmeld-study: calibration-group bots run first, MIND MELD is fitted on them (default: 2)",
    )
    p.set_defaults(handler=_bot)


def _bot(args) -> int:
    import asyncio
    import math
    import time

    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.web.bot import Experimenter, bot_teachers, run_bots, scene_oracles

    # every option is checked before a request is sent: a mistake creates no participant on the server
    if not 1 <= args.participants <= 200:
        raise ConfigError(f"--participants must be in 1..200, got {args.participants}")
    for option, value in (("--timeout", args.timeout), ("--reconnect-for", args.reconnect_for)):
        if not (math.isfinite(value) and value > 0):
            raise ConfigError(f"{option} must be a positive, finite number of seconds, got {value}")
    calibrators = args.calibration_participants
    if args.protocol != "mindmeld-study":
        if calibrators:
            raise ConfigError("--calibration-participants is for --protocol mindmeld-study")
        calibrators = 0
    elif calibrators is None:
        calibrators = 2
    if not 0 <= calibrators <= 200:
        raise ConfigError(f"--calibration-participants must be in 0..200, got {calibrators}")
    experimenter = Experimenter(args.url, args.token)
    try:
        study = experimenter.study()
        if args.tasks is not None:
            from mindmeld_lfd.tasks.io import load_task_set

            task_set = load_task_set(args.tasks)
        else:
            from mindmeld_lfd.tasks.calibration import CalibrationConfig, build_task_set

            task_set = build_task_set(CalibrationConfig(seed=study["task_seed"]), cache_dir=args.cache_dir)
        if [t.name for t in task_set.tasks] != study["tasks"] or task_set.config.seed != study["task_seed"]:
            raise ConfigError(f"the task set does not match the server's (task seed {study['task_seed']})")
        if study["protocol"] != args.protocol:
            raise ConfigError(f"the server runs --protocol {study['protocol']}, not {args.protocol}")
        # the participants are stored as synthetic teachers: a study that people take part in too tells them apart
        if args.protocol != "mindmeld-study":
            groups = [experimenter.create_participants(args.participants, synthetic=True)]
        else:
            groups = (
                [experimenter.create_participants(calibrators, "calibration", synthetic=True)] if calibrators else []
            )
            groups.append(experimenter.create_participants(args.participants, "test", synthetic=True))
    finally:
        experimenter.close()
    everyone = [link for links in groups for link in links]
    teachers = bot_teachers(len(everyone), args.seed, task_set, oracle=scene_oracles())
    started = time.monotonic()
    results, offset = [], 0
    for links in groups:  # the calibration group first: MIND MELD is fitted on it
        options = dict(reconnect_for=args.reconnect_for, deadline=started + args.timeout)
        mine = teachers[offset : offset + len(links)]
        results += asyncio.run(run_bots(args.url, links, mine, first=offset, **options))
        offset += len(links)
    summary = {
        "participants": len(results),
        "complete": sum(r.complete for r in results),
        "trials_saved": sum(r.trials_saved for r in results),
        "surveys": sum(r.surveys for r in results),
        "ticks": sum(r.ticks for r in results),
        "connections": sum(r.connections for r in results),
        "seconds": round(time.monotonic() - started, 2),
        "bots": [
            {
                "participant": r.participant,
                "complete": r.complete,
                "connections": r.connections,
                "closes": r.closes,
                "feedback": r.feedback,
                "gave_up": r.gave_up,
            }  # fmt: skip
            for r in results
        ],
    }
    print(json.dumps(summary, indent=2))
    for r in results:  # after the summary: the last lines a person reads say why
        if r.gave_up is not None:
            print(f"mindmeld-lfd: bot {r.participant} gave up: {r.gave_up}", file=sys.stderr)
    if summary["complete"] != len(results) and not any(r.gave_up for r in results):
        print(f"mindmeld-lfd: {len(results) - summary['complete']} bot(s) not complete within --timeout "
              f"{args.timeout:g} s", file=sys.stderr)  # fmt: skip
    return 0 if summary["complete"] == len(results) else 1
