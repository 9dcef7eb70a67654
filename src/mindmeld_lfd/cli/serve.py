"""The ``serve`` command: run the study app for real participants (``mindmeld-lfd serve``)."""

from __future__ import annotations

import sys

from mindmeld_lfd.cli.parser import folder_argument, seed_argument


def add_commands(sub) -> None:
    p = sub.add_parser("serve", help="run the study app (browser client, participant sockets, experimenter API)")
    p.add_argument("--db", default="runs/study/study.db", help="study store: SQLite path or SQLAlchemy URL")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default: 127.0.0.1, this machine only)")
    p.add_argument("--port", type=int, default=8000, help="port (default: 8000)")
    p.add_argument(
        "--experimenter-token", default=None, help="secret of the experimenter pages (default: a random one, printed)"
    )
    p.add_argument(
        "--time-scale", type=float, default=1.0, help="simulated seconds per wall second; != 1 is lock-step (bots)"
    )
    p.add_argument("--tasks", default=None, help="task-set folder (tasks build); default: build it from --task-seed")
    p.add_argument(
        "--task-seed", type=seed_argument, default=None, help="seed of the calibration task set built (default: 0)"
    )
    p.add_argument("--seed", type=seed_argument, default=0, help="the study's seed (default: 0)")
    p.add_argument("--study", default=None, help="study name in the store (default: the protocol's name)")
    p.add_argument("--countdown", type=float, default=3.0, help="seconds of countdown before each trial")
    p.add_argument(
        "--cache-dir", type=folder_argument, default=None, help="label-oracle cache used when building the task set"
    )
    p.add_argument(
        "--protocol",
        default="mindmeld-calibration",
        choices=("mindmeld-calibration", "mindmeld-study", "reciprocal-study"),
        help="what participants take part in (default: mindmeld-calibration)",
    )
    p.add_argument(
        "--meld-model",
        default=None,
        metavar="DIR",
        help="a saved MIND MELD model (mindmeld-lfd train), for both studies: --protocol mindmeld-study uses it "
        "instead of fitting the calibration group (the default); --protocol reciprocal-study needs it",
    )
    g = p.add_argument_group("the MIND MELD study (--protocol mindmeld-study)")
    g.add_argument("--iterations", type=int, default=None, help="iterations per condition (default: 12)")
    g.add_argument("--policy-epochs", type=int, default=None, help="policy training epochs per round")
    g.add_argument("--policy-min-updates", type=int, default=None, help="policy training minimum Adam steps per round")
    g.add_argument("--meld-epochs", type=int, default=None, help="MIND MELD training epochs (default: 50)")
    g.add_argument("--time-limit", type=float, default=None, help="seconds per drive of the test scene")
    g.add_argument(
        "--practice-seconds", type=float, default=None, help="seconds of the free practice drive (default: 60)"
    )
    p.add_argument(
        "--questionnaires",
        default=None,
        metavar="FILE",
        help="a lab's item file (the package's format); its instruments replace the package's of the same name",
    )
    r = p.add_argument_group("the Reciprocal study (--protocol reciprocal-study; with --meld-model)")
    r.add_argument(
        "--coach",
        default=None,
        help="the coach file of --meld-model (default: its coach.json, which train --semantic writes there)",
    )
    r.add_argument("--rounds", type=int, default=None, help="rounds of calibration tasks (default: 4)")
    r.add_argument(
        "--dimensions",
        default=None,
        choices=("over_under", "delay", "both"),
        help="what the robot talks about (default: over_under)",
    )
    p.set_defaults(handler=_serve)


_PROTOCOL_OPTIONS = {
    "mindmeld-study": (
        "iterations", "policy_epochs", "policy_min_updates", "meld_epochs", "time_limit", "practice_seconds"
    ),
    "reciprocal-study": ("coach", "rounds", "dimensions"),
}  # fmt: skip
"""The options only one protocol reads (their defaults are StudyOptions'); ``--meld-model`` is read by both."""


def _given(args, names) -> dict:
    return {name: getattr(args, name) for name in names if getattr(args, name) is not None}


def check_protocol_options(args) -> None:
    """Refuse an option of another protocol than ``--protocol``'s: it would be ignored, and a study run with
    settings it does not have."""
    from mindmeld_lfd.errors import ConfigError

    if args.meld_model is not None and args.protocol == "mindmeld-calibration":
        raise ConfigError("--meld-model is for --protocol mindmeld-study or reciprocal-study")
    for protocol, names in _PROTOCOL_OPTIONS.items():
        given = [name for name in names if getattr(args, name) is not None]
        if given and args.protocol != protocol:
            options = ", ".join("--" + name.replace("_", "-") for name in given)
            raise ConfigError(f"{options}: for --protocol {protocol}, and this app runs --protocol {args.protocol}")


_NUMBERS = {
    # option: (smallest, largest, whether the smallest is allowed, what to give)
    "time_scale": (0.0, 10_000.0, False, "a finite number in (0, 10000]: 1 is real time (people), other values lock-step"),
    "countdown": (0.0, 600.0, True, "a finite number of seconds in [0, 600]"),
    "practice_seconds": (0.0, 3600.0, False, "a finite number of seconds > 0 (at most 3600)"),
    "time_limit": (0.0, 3600.0, False, "a finite number of seconds > 0 (at most 3600), or leave it out: the scene's"),
    "iterations": (1, None, True, "an integer >= 1"),
    "meld_epochs": (1, None, True, "an integer >= 1"),
    "rounds": (2, None, True, "an integer >= 2 (feedback comes between rounds)"),
}  # fmt: skip
"""The numeric options checked at start, before a socket is bound or a store opened (``--policy-epochs`` and
``--policy-min-updates`` are checked by the study's config, built at start too)."""


def check_numbers(args) -> None:
    """Refuse a numeric option out of its range (NaN and infinity included), naming the option and what is right:
    ``--practice-seconds inf: give a finite number of seconds > 0``. A value let through would stop every
    participant's session later instead."""
    import math

    from mindmeld_lfd.errors import ConfigError

    for name, (low, high, closed, what) in _NUMBERS.items():
        value = getattr(args, name)
        if value is None:
            continue
        ok = math.isfinite(value) and (value >= low if closed else value > low) and (high is None or value <= high)
        if not ok:
            raise ConfigError(f"--{name.replace('_', '-')} {value:g}: give {what}")


def listen(host: str, port: int):
    """A TCP socket bound to ``host:port`` and listening, for uvicorn to serve on (``run_server``).

    Bound before the store is opened: an address in use (another server on the port) is a ConfigError, one
    line, and no database is created. The socket is then handed to uvicorn as it is, so no other process can
    take the port in between (a check that binds and lets go would leave that gap)."""
    import errno
    import socket

    from mindmeld_lfd.errors import ConfigError

    family = socket.AF_INET6 if ":" in host else socket.AF_INET
    where = f"[{host}]:{port}" if family == socket.AF_INET6 else f"{host}:{port}"
    sock = socket.socket(family, socket.SOCK_STREAM)
    try:
        sock.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)  # as uvicorn: a restart right after a stop
        sock.bind((host, port))
        sock.listen(2048)
    except OSError as error:
        sock.close()
        if error.errno == errno.EADDRINUSE:
            raise ConfigError(f"{where} is in use (another server runs there?); give another --port") from None
        raise ConfigError(f"cannot listen on {where} (--host, --port): {error.strerror or error}") from None
    sock.set_inheritable(True)
    return sock


def run_server(app, sock) -> None:
    """Serve ``app`` with uvicorn on the listening socket ``sock`` until the server is stopped (SIGINT, SIGTERM)."""
    import uvicorn

    from mindmeld_lfd.web.messages import MAX_MESSAGE_BYTES

    config = uvicorn.Config(
        app,
        log_level="warning",
        ws_max_size=MAX_MESSAGE_BYTES * 4,
        ws_ping_interval=20.0,
        ws_ping_timeout=20.0,
    )
    uvicorn.Server(config).run(sockets=[sock])


def _serve(args) -> int:
    from mindmeld_lfd.analysis.questionnaires import load_item_file
    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.web.app import create_app
    from mindmeld_lfd.web.state import ServerConfig
    from mindmeld_lfd.web.tokens import new_token

    if not 0 <= args.port <= 65535:
        raise ConfigError(f"--port must be in 0..65535, got {args.port}")
    check_protocol_options(args)
    check_numbers(args)
    if args.questionnaires is not None:
        load_item_file(args.questionnaires)  # a bad file stops here, before the task set is built
    task_set, task_seed = None, 0 if args.task_seed is None else args.task_seed
    if args.tasks is not None:
        from mindmeld_lfd.tasks.io import load_task_set

        task_set = load_task_set(args.tasks)
        task_seed = task_set.config.seed
        if args.task_seed is not None and args.task_seed != task_seed:  # the folder's tasks would be served
            raise ConfigError(
                f"--task-seed {args.task_seed}: the task set in --tasks {args.tasks} was built with seed {task_seed}; "
                "leave out --task-seed (the folder's tasks are served) or give the folder built with it"
            )
    token = args.experimenter_token or new_token()
    options = None
    study = args.protocol if args.study is None else args.study  # a name typed is kept, the default's too
    if args.protocol == "mindmeld-study":
        from mindmeld_lfd.web.protocol_inputs import StudyOptions

        # the study's and its drives' configs are built from these at start (web/protocol_inputs.load_inputs)
        options = StudyOptions(**_given(args, _PROTOCOL_OPTIONS["mindmeld-study"]), meld_model=args.meld_model)
    elif args.protocol == "reciprocal-study":
        from mindmeld_lfd.web.protocol_inputs import StudyOptions

        # checked, with the files they name, when the app is made (web/protocol_inputs.load_inputs)
        options = StudyOptions(**_given(args, _PROTOCOL_OPTIONS["reciprocal-study"]), meld_model=args.meld_model)
    config = ServerConfig(
        db=args.db,
        experimenter_token=token,
        study=study,
        task_seed=task_seed,
        seed=args.seed,
        time_scale=args.time_scale,
        countdown=args.countdown,
        cache_dir=args.cache_dir,
        protocol=args.protocol,
        study_options=options,
        questionnaires=args.questionnaires,
    )
    sock = listen(args.host, args.port)  # the address first: one in use stops here, before the store is made
    try:
        try:
            app = create_app(config, task_set)  # checks --meld-model / --coach before it makes the store
        except ConfigError as error:  # StudyConfig names its field; the user typed the option
            from mindmeld_lfd.cli.study import option_names

            raise ConfigError(option_names(str(error))) from None
        warning = placeholder_warning(app.state.study.protocol, app.state.study.item_set)
        if warning:
            print(f"mindmeld-lfd: warning: {warning}", file=sys.stderr, flush=True)
        shown = token if args.experimenter_token is None else "(as given)"
        host, port = sock.getsockname()[:2]  # the port bound (--port 0: one the system chose)
        address = f"[{host}]:{port}" if ":" in host else f"{host}:{port}"
        print(f"study app on http://{address}/  experimenter token: {shown}", file=sys.stderr, flush=True)
        print(f"experimenter page: http://{address}/experimenter.html", file=sys.stderr, flush=True)
        run_server(app, sock)
    finally:
        sock.close()
    return 0


def placeholder_warning(protocol, item_set) -> str | None:
    """One line saying how many placeholder items (no verified wording) ``protocol`` shows, or None if none."""
    from mindmeld_lfd.analysis.questionnaires import placeholder_items

    counts = placeholder_items(item_set, protocol.surveys)
    if not counts:
        return None
    listed = ", ".join(f"{name} {n}" for name, n in counts.items())
    return (
        f"the {protocol.name} protocol shows {sum(counts.values())} placeholder questionnaire item(s) ({listed}); "
        "give their wording with --questionnaires FILE before running people"
    )
