"""The MIND MELD study commands: ``simulate mindmeld-study`` runs it; ``study status|summary|export|dataset`` read it."""

from __future__ import annotations

import json
import sys

from mindmeld_lfd.cli.outputs import add_overwrite_option, check_output_file, check_output_folder
from mindmeld_lfd.cli.parser import Parser, count_argument, folder_argument, seed_argument


def add_simulate_command(simulate) -> None:
    """Register ``simulate mindmeld-study`` under the ``simulate`` group's sub-parsers (its options are added
    when it is asked for: their defaults are ``StudyConfig``'s, whose module imports torch)."""
    simulate.add_parser(
        "mindmeld-study",
        help="the simulated MIND MELD study: calibration group, MIND MELD, test group x BC/DAgger/MIND MELD-DAgger",
        build=_simulate_study_options,
    )


def _simulate_study_options(p: Parser) -> None:
    from mindmeld_lfd.lfd.policy import WARM_TRAINABLE
    from mindmeld_lfd.study.study_config import StudyConfig

    d = StudyConfig()
    p.add_argument(
        "--out",
        required=True,
        type=folder_argument,
        help="study folder: study.db, config.json, tasks/, meld/, policies/",
    )
    p.add_argument(
        "--participants",
        default=f"{d.calibration_participants},{d.test_participants}",
        help="CALIBRATION,TEST participants (default: 76,42)",
    )
    p.add_argument("--iterations", type=int, default=d.iterations, help="iterations per condition (default: 12)")
    p.add_argument("--scene", default=d.scene, help="test scene (default: test_1)")
    p.add_argument(
        "--workers", type=count_argument, default=1, help="processes (default: 1); with ray: a local cluster's CPUs"
    )
    p.add_argument(
        "--backend", choices=("local", "ray"), default="local", help="local processes or Ray (the [ray] extra)"
    )
    p.add_argument("--seed", type=seed_argument, default=d.seed, help="study seed (default: 0)")
    p.add_argument("--teacher-factory", default=None, help="FILE.py:NAME, NAME(participant_id, seed) -> Teacher")
    p.add_argument(
        "--policy-epochs",
        type=int,
        default=d.policy_epochs,
        help=f"policy epochs of a cold round (default: {d.policy_epochs})",
    )
    p.add_argument(
        "--policy-min-updates",
        type=int,
        default=d.policy_min_updates,
        help=f"min Adam steps of a cold round; warm rounds take PolicyConfig.warm_updates (default: {d.policy_min_updates})",
    )
    p.add_argument(
        "--meld-epochs", type=int, default=d.meld_epochs, help=f"MIND MELD max epochs (default: {d.meld_epochs})"
    )
    p.add_argument("--time-limit", type=float, default=None, help="seconds per drive (default: the scene's)")
    p.add_argument(
        "--correction-gate",
        action="store_true",
        help="MIND MELD-DAgger trains on the uncertainty-gated corrections (meld/gating.py), not the paper's plain ones",
    )
    p.add_argument(
        "--censored-corrections",
        action="store_true",
        help="MIND MELD-DAgger's policy reads a correction of a teacher label at the lock as a bound, not a target",
    )
    p.add_argument(
        "--warm-trainable",
        choices=WARM_TRAINABLE,
        default=d.warm_trainable,
        help="what a warm policy round trains: above the first two convolutions (last_conv, the default), all "
        "layers (the former default: a study begun with it resumes with --warm-trainable all), or above every "
        "convolution (head)",
    )
    p.add_argument(
        "--no-oracle-dagger",
        action="store_true",
        help="leave out oracle-DAgger, the report's upper bound (not a study condition; ~20%% of the CPU time)",
    )
    p.add_argument("--tasks", default=None, help="calibration task-set folder (default: build the default set)")
    p.add_argument(
        "--cache-dir",
        type=folder_argument,
        default=None,
        help="label-oracle cache (default: the oracle's own cache folder)",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.set_defaults(handler=_simulate_study, resumes=True)  # interrupted: says how to resume in --out


def add_commands(sub) -> None:
    p = sub.add_parser(
        "study", help="a MIND MELD study folder: status, summary per condition, Parquet export, dataset for train"
    )
    study = p.add_subparsers(dest="study_command", metavar="STUDY_COMMAND", parser_class=Parser, required=True)
    status = study.add_parser("status", help="participants by status, trials by kind (JSON)")
    status.add_argument("dir", nargs="?", help="study folder holding study.db (or give --db)")
    status.add_argument("--db", help="the study store itself: a SQLite path or SQLAlchemy URL (the study app's --db)")
    status.add_argument("--study", help="which study of the store (default: its only MIND MELD study)")
    status.set_defaults(handler=_status)
    summary = study.add_parser("summary", help="goal count, last-iteration goal rate, final distance per condition")
    summary.add_argument("dir", nargs="?", help="study folder holding study.db (or give --db)")
    summary.add_argument("--db", help="the study store itself: a SQLite path or SQLAlchemy URL (the study app's --db)")
    summary.add_argument("--study", help="which study of the store (default: its only MIND MELD study)")
    summary.add_argument("--json", action="store_true", help="print JSON (default: a table)")
    _participants_option(summary)
    summary.set_defaults(handler=_summary)
    export = study.add_parser("export", help="write the study's tables as Parquet (trials.parquet, ...)")
    export.add_argument("dir", nargs="?", help="study folder holding study.db (or give --db)")
    export.add_argument("--db", help="the study store itself: a SQLite path or SQLAlchemy URL (the study app's --db)")
    export.add_argument("--out", required=True, help="folder for the Parquet files and study.json")
    export.add_argument("--study", help="which study of the store (default: its only MIND MELD study)")
    add_overwrite_option(export, "an export")
    export.set_defaults(handler=_export)
    dataset = study.add_parser(
        "dataset", help="the calibration trials as an exchange-format dataset for `mindmeld-lfd train` (.parquet/.csv)"
    )
    dataset.add_argument("dir", nargs="?", help="study folder holding study.db (or give --db)")
    dataset.add_argument("--db", help="the study store itself: a SQLite path or SQLAlchemy URL (the study app's --db)")
    dataset.add_argument("--out", required=True, help="the dataset file to write (.parquet or .csv)")
    dataset.add_argument("--study", help="which study of the store (default: its only MIND MELD study)")
    dataset.add_argument(
        "--all-participants",
        action="store_true",
        help="every participant with calibration trials (default: the complete calibration-group participants)",
    )
    dataset.add_argument(
        "--round",
        type=count_argument,
        default=None,
        metavar="K",
        help="a Reciprocal study: the labels of round K of everyone who finished it, what their embedding was "
        "re-estimated from (`mindmeld-lfd coach MODEL FILE` gives that round's epsilon and quartile)",
    )
    _participants_option(dataset)
    add_overwrite_option(dataset, "a file")
    dataset.set_defaults(handler=_dataset)


def _participants_option(parser) -> None:
    parser.add_argument(
        "--participants",
        choices=("all", "people", "bots"),
        default="all",
        help="only the people or only the bots (`mindmeld-lfd bot`) of a study app's study (default: all, with a "
        "warning when that pools both)",
    )


SYNTHETIC = {"all": None, "people": False, "bots": True}
"""``--participants`` -> the ``synthetic`` flag of the participants taken (None: all)."""


def _warn_if_pooled(taken: set, bots: set, what: str) -> None:
    """One warning line on stderr when ``taken`` participants pool people and ``bots``."""
    pooled = bots & taken
    if pooled and len(pooled) < len(taken):
        print(
            f"mindmeld-lfd: warning: the {what} pools {len(taken) - len(pooled)} people and {len(pooled)} bots "
            f"({', '.join(sorted(pooled))}); --participants people takes only the people",
            file=sys.stderr,
        )


def _participants(text: str) -> tuple[int, int]:
    from mindmeld_lfd.errors import ConfigError

    parts = str(text).split(",")
    try:
        values = [int(p) for p in parts]
    except ValueError:
        values = []
    if len(values) != 2 or min(values) < 1:
        raise ConfigError(f"--participants must be CALIBRATION,TEST, two integers >= 1 (e.g. 76,42), got {text!r}")
    return values[0], values[1]


def option_names(message: str) -> str:
    """``StudyConfig.time_limit`` -> ``--time-limit`` (and both group sizes -> ``--participants``) in a message."""
    import re

    message = re.sub(r"StudyConfig\.(calibration|test)_participants", "--participants", message)
    return re.sub(r"StudyConfig\.(\w+)", lambda m: "--" + m.group(1).replace("_", "-"), message)


def _simulate_study(args) -> int:
    import time

    from mindmeld_lfd.artifacts import MINDMELD_STUDY
    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.sim.scene import get_scene
    from mindmeld_lfd.study.runner import run_study
    from mindmeld_lfd.study.study_config import StudyConfig

    calibration, test = _participants(args.participants)
    check_output_folder(args.out, MINDMELD_STUDY, resume=True)  # a study's own folder resumes; nothing else is
    get_scene(args.scene)  # an unknown scene fails here, naming the known ones
    try:
        config = StudyConfig(
            calibration_participants=calibration,
            test_participants=test,
            iterations=args.iterations,
            scene=args.scene,
            seed=args.seed,
            teacher_factory=args.teacher_factory,
            policy_epochs=args.policy_epochs,
            policy_min_updates=args.policy_min_updates,
            meld_epochs=args.meld_epochs,
            time_limit=args.time_limit,
            correction_gate=args.correction_gate,
            censored_corrections=args.censored_corrections,
            oracle_dagger=not args.no_oracle_dagger,
            warm_trainable=args.warm_trainable,
        )
    except ConfigError as error:  # StudyConfig names its field; the user typed the option
        raise ConfigError(option_names(str(error))) from None
    started = time.perf_counter()
    status = run_study(
        args.out,
        config,
        workers=args.workers,
        progress=not args.no_progress,
        tasks=args.tasks,
        cache_dir=args.cache_dir,
        backend=args.backend,
    )
    people = status["participants"]
    print(
        f"{people['complete']} of {people['total']} participants complete in {args.out}/study.db "
        f"({time.perf_counter() - started:.1f} s)"
    )
    return 0


def _costs(store, name: str, directory) -> dict:
    from pathlib import Path

    from mindmeld_lfd.study.costs import cost_summary
    from mindmeld_lfd.study.runner import MELD_DIR

    marker = Path(directory) / MELD_DIR / "complete" if directory is not None else None
    meld_fit = None
    if marker is not None and marker.is_file():
        fit = json.loads(marker.read_text(encoding="utf-8"))
        meld_fit = {k: fit[k] for k in ("wall_s", "cpu_s") if k in fit} or None
    return cost_summary(store.events(name), meld_fit)


def _open(args):
    """The store of ``DIR`` or ``--db`` (exactly one of them)."""
    from mindmeld_lfd.analysis.study import open_study_store

    return open_study_store(args.dir, args.db, f"study {args.study_command}")


def _status(args) -> int:
    from mindmeld_lfd.analysis.study import choose_study
    from mindmeld_lfd.store import status_summary

    with _open(args) as store:
        name = choose_study(store, args.study)
        status = status_summary(store, name)
        status["costs"] = _costs(store, name, args.dir)
    print(json.dumps(status, indent=2))
    return 0


def _summary(args) -> int:
    from mindmeld_lfd.analysis.study import choose_study
    from mindmeld_lfd.errors import AnalysisError
    from mindmeld_lfd.study.calibration import PROTOCOL as CALIBRATION
    from mindmeld_lfd.study.summary import condition_summary

    with _open(args) as store:
        name = choose_study(store, args.study)
        kind = store.study(name).kind
        config = store.study(name).config
        if kind != "mindmeld" or config.get("protocol") == CALIBRATION:  # empty rows of conditions never run
            what = "calibration-protocol" if kind == "mindmeld" else kind
            raise AnalysisError(
                f"study {name!r} of {store.url} is a {what} study; `study summary` reads a MIND MELD study's "
                "conditions (`mindmeld-lfd report DIR` reads every kind)"
            )
        with store.snapshot():
            trials, people = store.trials(name, kind="evaluation"), store.participants(name)
            if SYNTHETIC[args.participants] is not None:
                everyone = people
                people = people[people["synthetic"] == SYNTHETIC[args.participants]]
                if people.empty:
                    bots = int(everyone["synthetic"].sum())
                    raise AnalysisError(
                        f"--participants {args.participants}: study {name!r} has no {args.participants} "
                        f"({len(everyone) - bots} people and {bots} bots or simulated teachers); give another kind"
                    )
                trials = trials[trials["participant"].isin(set(people["participant"]))]
            summary = condition_summary(trials, people)
            summary["costs"] = _costs(store, name, args.dir)
    if args.participants == "all":  # the people the summary counts: complete test participants with evaluations
        done = people[(people["group"] == "test") & (people["status"] == "complete")]
        tested = set(done["participant"]) & set(trials["participant"])
        _warn_if_pooled(tested, set(people.loc[people["synthetic"], "participant"]), "summary")
    if args.json:
        print(json.dumps(summary, indent=2))
        return 0
    # a study with people (the study app's) or without oracle-DAgger never has its row or compute costs to show
    simulated = "calibration_participants" in config
    print(f"{'condition':<10} {'people':>6} {'goal count':>10} {'goal@last':>9} {'final dist m':>12}")
    for condition, row in summary["conditions"].items():
        if not row["participants"] and condition == "oracle" and not (simulated and config.get("oracle_dagger")):
            continue
        if not row["participants"]:
            print(f"{condition:<10} {0:>6} {'-':>10} {'-':>9} {'-':>12}")
            continue
        print(
            f"{condition:<10} {row['participants']:>6} {row['goal_count_mean']:>10.2f} "
            f"{row['goal_rate_last']:>9.2f} {row['final_distance_mean']:>12.1f}"
        )
    from mindmeld_lfd.study.costs import cost_table

    if simulated or summary["costs"].get("groups"):
        print()
        print("\n".join(cost_table(summary["costs"])))
    return 0


def _export(args) -> int:
    from mindmeld_lfd.analysis.study import choose_study
    from mindmeld_lfd.artifacts import EXPORT
    from mindmeld_lfd.store import export_study

    check_output_folder(args.out, EXPORT, overwrite=args.overwrite)  # the study folder itself included
    with _open(args) as store:
        paths = export_study(store, choose_study(store, args.study), args.out)
    print(f"wrote {len(paths)} files to {args.out}")
    return 0


def _store_files(args) -> list:
    """The store file a study command reads: ``DIR/study.db``, or ``--db`` when it is a path (not a server URL)."""
    from pathlib import Path

    from mindmeld_lfd.artifacts import STORE_FILE

    files = [Path(args.dir) / STORE_FILE] if args.dir else []
    if args.db:
        path = args.db.removeprefix("sqlite:///") if args.db.startswith("sqlite:///") else args.db
        files += [] if "://" in path else [path]
    return files


def _dataset(args) -> int:
    from pathlib import Path

    from mindmeld_lfd.analysis.study import choose_study
    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.study.calibration_data import study_dataset
    from mindmeld_lfd.tasks.dataset import write_dataset

    out = Path(args.out)
    if out.suffix.lower() not in (".parquet", ".csv"):  # before the store is read: nothing written
        raise ConfigError(f"--out {out}: give a .parquet or .csv file (the exchange format `train` reads)")
    check_output_file(out, _store_files(args), overwrite=args.overwrite)
    synthetic = SYNTHETIC[args.participants]
    with _open(args) as store:
        name = choose_study(store, args.study)
        dataset = study_dataset(store, name, everyone=args.all_participants, synthetic=synthetic, round_=args.round)
        practice = store.study(name).config.get("practice_tasks") or []
        people = store.participants(name)
    write_dataset(dataset, out)
    table = dataset.table
    _warn_if_pooled(set(dataset.participants), set(people.loc[people["synthetic"], "participant"]), "dataset")
    print(
        f"wrote {out}: {len(dataset.participants)} participants, {table['task'].nunique()} tasks, {len(table)} rows"
        + (f" (practice tasks {', '.join(practice)} left out)" if practice else "")
        + (
            f"; train MIND MELD on it with `mindmeld-lfd train {out} --out MODEL`"
            if args.round is None
            else f"; each one's epsilon and quartile of round {args.round}: `mindmeld-lfd coach MODEL {out} --json`"
        )
    )
    return 0
