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
    p.add_argument("--participants", type=int, default=None, help="how many new bots (default: 1)")
    p.add_argument(
        "--protocol",
        default=None,
        choices=PROTOCOLS,
        help="what they take part in (default: the protocol the server runs; given, it must be that one)",
    )
    p.add_argument(
        "--token",
        required=True,
        help="the experimenter token (bots create their participants with it, stored as synthetic)",
    )
    p.add_argument(
        "--seed",
        type=seed_argument,
        default=0,
        help="seed of the synthetic population: the bot of participant pNNN is its person NNN (default: 0)",
    )
    p.add_argument(
        "--resume",
        default=None,
        metavar="P[,P...]",
        help="instead of new bots, finish these participants of the server's study (say p004,p005: a killed bot "
        "run's, or created on the experimenter page): each gets a new link and the person its pseudonym and --seed "
        "give; give the --seed they were started with: the store records each bot's seed, and a participant "
        "recorded with another one is refused (status 2, before any link; one with none recorded gets this one)",
    )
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
    from mindmeld_lfd.web.bot import PROTOCOLS, Experimenter, run_bots, scene_oracles

    # every option is checked before a request is sent: a mistake creates no participant on the server
    resumed = None if args.resume is None else _resume_names(args.resume)
    if resumed is not None and args.participants is not None:
        raise ConfigError("give --participants (new bots) or --resume (existing participants), not both")
    if resumed is not None and args.calibration_participants is not None:
        raise ConfigError("--calibration-participants creates participants; --resume keeps each one's stored group")
    participants = 1 if args.participants is None else args.participants
    if not 1 <= participants <= 200:
        raise ConfigError(f"--participants must be in 1..200, got {participants}")
    for option, value in (("--timeout", args.timeout), ("--reconnect-for", args.reconnect_for)):
        if not (math.isfinite(value) and value > 0):
            raise ConfigError(f"{option} must be a positive, finite number of seconds, got {value}")
    if args.protocol is not None:  # else checked once the server says its protocol (a read: nothing is created)
        _calibrators(args.protocol, args.calibration_participants)
    experimenter = Experimenter(args.url, args.token)
    try:
        study = experimenter.study()
        protocol = study["protocol"] if args.protocol is None else args.protocol
        if protocol not in PROTOCOLS:  # a newer server's protocol: these bots would not know its steps
            raise ConfigError(f"the server runs --protocol {protocol}, which this bot cannot take part in "
                              f"({', '.join(PROTOCOLS)}); use the mindmeld-lfd of the server")  # fmt: skip
        if study["protocol"] != protocol:
            raise ConfigError(f"the server runs --protocol {study['protocol']}, not {protocol}")
        calibrators = _calibrators(protocol, args.calibration_participants)
        if args.tasks is not None:
            from mindmeld_lfd.tasks.io import load_task_set

            task_set = load_task_set(args.tasks)
        else:
            from mindmeld_lfd.tasks.calibration import CalibrationConfig, build_task_set

            task_set = build_task_set(CalibrationConfig(seed=study["task_seed"]), cache_dir=args.cache_dir)
        if [t.name for t in task_set.tasks] != study["tasks"] or task_set.config.seed != study["task_seed"]:
            raise ConfigError(f"the task set does not match the server's (task seed {study['task_seed']})")
        if resumed is not None:
            groups = _resume(experimenter, study["study"], resumed, args.seed)
        # the participants are stored as synthetic teachers, with their population's seed: a study that people take
        # part in too tells them apart, and a later --resume with another --seed is refused
        elif protocol != "mindmeld-study":
            groups = [experimenter.create_participants(participants, synthetic=True, population_seed=args.seed)]
        else:
            groups = [
                experimenter.create_participants(n, group, synthetic=True, population_seed=args.seed)
                for n, group in ((calibrators, "calibration"), (participants, "test"))
                if n
            ]
    finally:
        experimenter.close()
    made = [link["participant"] for links in groups for link in links]
    # at once, before the bots run: which participants to give --resume if this run is cut off (killed, a lost machine)
    print(f"mindmeld-lfd: bots {', '.join(made)} (population seed {args.seed}); if this run is cut off, "
          f"`{_resume_command(args, made)}` finishes them (those already complete are skipped)",
          file=sys.stderr, flush=True)  # fmt: skip
    started = time.monotonic()
    results, oracle = [], scene_oracles()
    for links in groups:  # the calibration group first: MIND MELD is fitted on it
        options = dict(reconnect_for=args.reconnect_for, deadline=started + args.timeout)
        # each bot is the person of its participant's pseudonym in the population --seed (web/bot.py: bot_person)
        results += asyncio.run(run_bots(args.url, links, args.seed, task_set, oracle=oracle, **options))
    summary = {
        "participants": len(results),
        "complete": sum(r.complete for r in results),
        "trials_saved": sum(r.trials_saved for r in results),
        "surveys": sum(r.surveys for r in results),
        "ticks": sum(r.ticks for r in results),
        "connections": sum(r.connections for r in results),
        "seconds": round(time.monotonic() - started, 2),
        "seed": args.seed,
        "resumed": resumed is not None,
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


def _resume_command(args, names: list[str]) -> str:
    """The ``bot --resume`` command line that finishes ``names`` as this run would have (the token left out: T)."""
    import shlex

    words = ["mindmeld-lfd", "bot", "--url", args.url, "--token", "T"]
    for option, value in (("--tasks", args.tasks), ("--cache-dir", args.cache_dir)):
        words += [option, str(value)] if value is not None else []
    words += ["--resume", ",".join(names), "--seed", str(args.seed)]
    return " ".join(w if w == "T" else shlex.quote(w) for w in words)


def _calibrators(protocol: str, given: int | None) -> int:
    """How many calibration-group bots to create: ``--calibration-participants`` (default 2) in the MIND MELD study,
    none in the other protocols (a ConfigError when given there or outside 0..200)."""
    from mindmeld_lfd.errors import ConfigError

    if protocol != "mindmeld-study":
        if given:
            raise ConfigError(f"--calibration-participants is for --protocol mindmeld-study, not {protocol}")
        return 0
    calibrators = 2 if given is None else given
    if not 0 <= calibrators <= 200:
        raise ConfigError(f"--calibration-participants must be in 0..200, got {calibrators}")
    return calibrators


def _resume_names(text: str) -> list[str]:
    """``--resume``'s pseudonyms, in order: each a study app pseudonym (``p004``), none twice, 1..400 of them (what
    one MIND MELD study run makes at most: 200 calibration and 200 test bots)."""
    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.web.bot import person_index

    names = [name.strip() for name in text.split(",")]
    if not 1 <= len(names) <= 400 or "" in names:
        raise ConfigError(f"--resume takes 1..400 pseudonyms separated by commas (p004,p005), got {text!r}")
    for name in names:
        try:
            person_index(name)
        except ConfigError:
            raise ConfigError(f"--resume: {name!r} is not a study app pseudonym (p001, p002, ...)") from None
    twice = sorted({name for name in names if names.count(name) > 1})
    if twice:
        raise ConfigError(f"--resume names {', '.join(twice)} more than once")
    return names


def _resume(experimenter, study: str, names: list[str], seed: int) -> list[list[dict]]:
    """New links for the participants of ``--resume``, in groups to run one after the other (the MIND MELD study's
    calibration group first, as each participant is stored). Every participant is checked before any link is made:
    one unknown to the study, a person who has begun, or a bot whose recorded population seed (the listing's
    ``population_seed``) is not ``seed`` is one ConfigError naming each such, nothing changed; a complete one is
    skipped, said on stderr (a ConfigError when all are). Each link request carries ``--seed`` (``population_seed``): the server refuses a bot recorded with
    another seed (a 409 naming it, that participant unchanged) and records the seed where none is; a person who has
    not begun (the experimenter page's) is stored as a bot in the transaction that makes the link. The bots are asked
    for first, the people after, so a seed recorded between the listing and the requests (another client) is
    refused for a bot before any person is taken over; the links given before a refusal are not taken back (the
    error names them)."""
    from mindmeld_lfd.errors import ConfigError

    rows = {row["participant"]: row for row in experimenter.progress()["participants"]}
    problems, other_seed, complete = [], {}, []
    for name in names:
        row = rows.get(name)
        if row is None:
            problems.append(f"{name} is not a participant of study {study!r}")
        elif row["status"] == "complete":
            complete.append(name)
        elif not row.get("synthetic", False) and row["status"] != "pending":
            problems.append(f"{name} is a person who has begun ({row['status']}); a bot does not take over their data")
        elif (recorded := row.get("population_seed")) is not None and recorded != seed:
            other_seed.setdefault(recorded, []).append(name)
    for recorded, them in other_seed.items():  # one clause per seed: "p001, p002 are bots of population seed 7"
        what = f"{them[0]} is the bot" if len(them) == 1 else f"{', '.join(them)} are bots"
        problems.append(f"{what} of population seed {recorded}, not {seed} (rerun with --seed {recorded})")
    if complete and len(complete) == len(names):
        problems.append(f"{', '.join(complete)} {'is' if len(complete) == 1 else 'are'} complete: nothing to resume")
    if problems:
        raise ConfigError(f"--resume: {'; '.join(problems)}; nothing was changed")
    if complete:  # a bot run cut off after some of its bots finished: its printed --resume line names them all
        print(f"mindmeld-lfd: --resume: {', '.join(complete)} already complete, skipped", file=sys.stderr)
        names = [name for name in names if name not in complete]
    links: dict[str, dict] = {}
    for name in sorted(names, key=lambda name: not rows[name].get("synthetic", False)):  # bots first, then people
        try:
            links[name] = experimenter.new_link(name, synthetic=True, population_seed=seed)
        except ConfigError as error:
            if not links:
                raise
            given = ", ".join(links)
            raise ConfigError(f"{error}; {given} had been given a new link first (the old one stops working)") from None
    order = {"calibration": 0}  # MIND MELD is fitted on the calibration group: it runs first, then the rest
    groups: dict[int, list[dict]] = {}
    for name in names:
        groups.setdefault(order.get(rows[name]["group"], 1), []).append(links[name])
    return [groups[key] for key in sorted(groups)]
