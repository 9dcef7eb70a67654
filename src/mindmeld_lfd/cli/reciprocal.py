"""The Reciprocal MIND MELD commands: ``coach`` (Table I advice for each participant of a dataset) and, under
``simulate``, ``reciprocal-study`` (one simulated study into a study store) and ``reciprocal-power`` (many
replications of it: how often the design finds what the paper found)."""

from __future__ import annotations

from mindmeld_lfd.cli.outputs import check_output_folder
from mindmeld_lfd.cli.parser import count_argument, folder_argument, seed_argument


def add_commands(sub) -> None:
    coach = sub.add_parser(
        "coach", help="Reciprocal MIND MELD: advice for each participant from their distance to the boundaries"
    )
    coach.add_argument("model", help="model folder written by `mindmeld-lfd train` (with coach.json if --semantic)")
    coach.add_argument("data", help="exchange-format dataset with truth: the participants' calibration tasks")
    coach.add_argument(
        "--calibration",
        default=None,
        help="the model's calibration (training) dataset, to fit w*, the boundaries and the quartiles instead of "
        "using the model folder's coach.json",
    )
    coach.add_argument(
        "--condition", choices=("cooperative", "adversarial"), default="cooperative", help="robot (default cooperative)"
    )
    coach.add_argument(
        "--dimensions",
        choices=("over_under", "delay", "both"),
        default="over_under",
        help="what the message is about (default over_under, the paper's)",
    )
    coach.add_argument("--participants", default=None, help="comma-separated participants (default: all)")
    coach.add_argument("--seed", type=seed_argument, default=0, help="seed of the w* search when fitting (default: 0)")
    coach.add_argument("--json", action="store_true", help="print one JSON object per participant (a JSON list)")
    coach.set_defaults(handler=_coach)


def _coach(args) -> int:
    import json

    from mindmeld_lfd.errors import DatasetError

    model, coach = _model_and_coach(args)
    from mindmeld_lfd.cli.datasets import read_checked

    dataset = read_checked(args.data)
    people = dataset.participants
    if args.participants:
        wanted = [p.strip() for p in args.participants.split(",") if p.strip()]
        unknown = [p for p in wanted if p not in people]
        if unknown:
            raise DatasetError(f"{args.data}: no participant {unknown[0]!r}; it has {', '.join(people[:10])}")
        people = wanted
    rows = coach.advise_participants(model, dataset, people, args.condition, args.dimensions)
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    for row in rows:
        over = (
            "no measure"
            if row["quartile"] is None
            else f"{row['epsilon_over_under']:+.3f} (Q{row['quartile']}, {row['direction']})"
        )
        delay = (
            "no timing" if row["delay_quartile"] is None else f"{row['epsilon_delay']:+.3f} ({row['delay_direction']})"
        )
        note = f"  [{row['note']}]" if row["note"] else ""
        print(f"{row['participant']:<14} eps_o/u {over}  eps_delay {delay}  {row['message']}{note}")
    return 0


def add_simulate_commands(simulate) -> None:
    """``simulate reciprocal-study`` and ``simulate reciprocal-power`` (registered under the ``simulate`` group;
    their options are added when one is asked for: the learners' defaults come from ``teachers/``)."""
    simulate.add_parser(
        "reciprocal-study",
        help="simulated Reciprocal MIND MELD study: learning teachers, 3 conditions, rounds",
        build=_study_options,
    )
    simulate.add_parser(
        "reciprocal-power",
        help="power of the Reciprocal study's design: the simulated study replicated with new people each time",
        build=_power_options,
    )


def _study_options(study) -> None:
    _add_study_options(
        study,
        out="study folder: study.db (the study store) and config.json; rerun to resume",
        seed="seed of people, assignment and noise (default 0)",
    )
    study.add_argument(
        "--participants",
        type=int,
        default=27,
        help="people (default 27), split over the 3 conditions as evenly as possible: when the count is not a "
        "multiple of 3, the 1 or 2 left over go to different conditions drawn by --seed (10: 4/3/3)",
    )
    study.add_argument(
        "--teacher-factory", default=None, metavar="FILE.py:NAME", help="NAME(index, truth) -> teacher replaces ours"
    )
    study.set_defaults(handler=_simulate_study, resumes=True)  # interrupted: says how to resume in --out


def _power_options(power) -> None:
    _add_study_options(
        power,
        out="folder: replications.csv, power.csv, power.md, power.png; rerun to resume",
        seed="replication r uses seed + r (default 0)",
    )
    power.add_argument(
        "--participants",
        default="27",
        help="comma-separated study sizes (default 27), each split over the 3 conditions as evenly as possible "
        "(as in reciprocal-study: 10 gives 4/3/3)",
    )
    power.add_argument("--replications", type=int, default=20, help="studies per size (default 20)")
    power.add_argument("--alpha", type=float, default=0.05, help="significance level (default 0.05)")
    power.add_argument(
        "--dtw",
        action="store_true",
        help="also measure every round's DTW style and add Friedman's test of its magnitude (slower)",
    )
    power.set_defaults(handler=_simulate_power, resumes=True)  # interrupted: says how to resume in --out


def _add_study_options(parser, out: str, seed: str) -> None:
    """What both simulated-study commands take: the folder, the model and its coach, the tasks, the protocol,
    the seed, the processes and the learning teachers."""
    parser.add_argument("--out", required=True, type=folder_argument, help=out)
    parser.add_argument("--model", required=True, help="model folder with coach.json (`train --semantic`)")
    parser.add_argument(
        "--calibration",
        default=None,
        help="the model's training data, to fit the coach instead of using the model's coach.json",
    )
    parser.add_argument("--tasks", required=True, help="task-set folder (mindmeld-lfd tasks build)")
    parser.add_argument("--rounds", type=int, default=4, help="rounds of calibration tasks (default 4)")
    parser.add_argument("--dimensions", choices=("over_under", "delay", "both"), default="over_under")
    parser.add_argument("--seed", type=seed_argument, default=0, help=seed)
    parser.add_argument("--jobs", type=count_argument, default=1, help="processes to fan people out over (default 1)")
    _add_learner_options(parser)


def _add_learner_options(parser) -> None:
    """How the built-in learning teachers respond to advice (:class:`~mindmeld_lfd.teachers.learning.LearnerDistribution`)."""
    from mindmeld_lfd.teachers.learning import LearnerDistribution

    default = LearnerDistribution()
    group = parser.add_argument_group("learning teachers (the built-in synthetic people)")
    group.add_argument(
        "--learner-step",
        type=float,
        default=default.log_gain_step_median,
        help=f"median move of log gain for a plain 'turn more/less' (default {default.log_gain_step_median})",
    )
    group.add_argument(
        "--delay-step",
        type=float,
        default=default.delay_step_median,
        help=f"median move of the delay for a plain 'react earlier/later', s (default {default.delay_step_median})",
    )
    group.add_argument(
        "--learner-drift",
        type=float,
        default=default.log_gain_drift,
        help="sd of the per-round random walk of log gain of a person told nothing about over/under (the None "
        f"condition; default {default.log_gain_drift}; docs/reciprocal.md: 0.08 with --learner-step 0.18 matches the "
        "paper's people)",
    )
    group.add_argument(
        "--compliance",
        default=f"{default.compliance_low},{default.compliance_high}",
        metavar="LOW,HIGH",
        help="each person acts on advice with a probability drawn uniformly from [LOW, HIGH] "
        f"(default {default.compliance_low},{default.compliance_high})",
    )


def _learners(args):
    """The learner distribution of ``--learner-step``, ``--delay-step``, ``--learner-drift`` and ``--compliance``,
    each checked here so
    that a mistake names the option (before the model is loaded or anything is written)."""
    import math
    from dataclasses import replace

    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.teachers.learning import MAX_STEP, LearnerDistribution

    for option, value, largest, what in (
        ("--learner-step", args.learner_step, MAX_STEP["log_gain_step"], "log gain units, e.g. 0.12"),
        ("--delay-step", args.delay_step, MAX_STEP["delay_step"], "seconds, e.g. 0.08"),
        ("--learner-drift", args.learner_drift, MAX_STEP["log_gain_step"], "log gain units per round, e.g. 0.02"),
    ):
        if not (math.isfinite(value) and 0 <= value <= largest):
            raise ConfigError(f"{option} must be a number in [0, {largest:g}] ({what}), got {value!r}")
    try:
        low, high = (float(v) for v in args.compliance.split(","))
    except ValueError:
        raise ConfigError(f"--compliance {args.compliance!r}: give LOW,HIGH, two numbers in [0, 1]") from None
    if not 0 <= low <= high <= 1:  # also refuses nan and inf
        raise ConfigError(f"--compliance {args.compliance!r}: give LOW,HIGH with 0 <= LOW <= HIGH <= 1, e.g. 0.6,1.0")
    return replace(
        LearnerDistribution(),
        log_gain_step_median=args.learner_step,
        delay_step_median=args.delay_step,
        log_gain_drift=args.learner_drift,
        compliance_low=low,
        compliance_high=high,
    )


def _check_model_and_tasks(args) -> list:
    """The training tasks of ``--tasks``, once ``--model`` is known to be a model folder: both answered before
    torch and the analysis layer are imported."""
    from mindmeld_lfd.meld.model_files import check_model_directory
    from mindmeld_lfd.tasks.io import load_task_set

    check_model_directory(args.model)
    return list(load_task_set(args.tasks).training_tasks)


def _model_and_coach(args):
    """The model of ``--model`` and its coach: the folder's ``coach.json``, or fitted on ``--calibration`` (which
    then replaces it, said on stderr, as are the people the fit left out of a dimension)."""
    import sys
    from pathlib import Path

    from mindmeld_lfd.errors import DatasetError
    from mindmeld_lfd.meld.model_files import check_model_directory

    check_model_directory(args.model)  # before torch is imported: a wrong path answers at once

    from mindmeld_lfd.cli.datasets import read_checked
    from mindmeld_lfd.meld import MindMeld
    from mindmeld_lfd.reciprocal.coach import Coach
    from mindmeld_lfd.reciprocal.coach_files import COACH_FILE

    saved = Path(args.model) / COACH_FILE
    if args.calibration is None and not saved.exists():
        raise DatasetError(
            f"{args.model}: no {COACH_FILE}; give --calibration DATA (the model's training data) or train the "
            f"model with `mindmeld-lfd train DATA --out MODEL --semantic`"
        )
    model = MindMeld.load(args.model)
    if args.calibration is None:
        return model, Coach.load(args.model)
    if saved.exists():
        print(f"mindmeld-lfd: note: {saved} is not used: the coach is fitted on {args.calibration}", file=sys.stderr)
    coach = Coach(seed=args.seed).fit(model, read_checked(args.calibration))
    for note in coach.notes():
        print(f"mindmeld-lfd: note: {note}", file=sys.stderr)
    return model, coach


def _simulate_study(args) -> int:
    import time
    from pathlib import Path

    from mindmeld_lfd.artifacts import RECIPROCAL_STUDY
    from mindmeld_lfd.study.reciprocal_study import (
        COMPARED_INSTEAD,
        ReciprocalStudyConfig,
        check_design,
        check_teacher_factory,
        input_identity,
        study_options,
    )
    from mindmeld_lfd.study.teachers import load_teacher_factory

    started = time.perf_counter()
    # the options are checked first, before torch and the analysis layer are imported: a mistake answers at once
    check_design(args.participants, args.rounds, "--participants", "--rounds")
    check_output_folder(args.out, RECIPROCAL_STUDY, resume=True)  # its own folder resumes; nothing else is
    config = ReciprocalStudyConfig(
        participants=args.participants,
        rounds=args.rounds,
        dimensions=args.dimensions,
        seed=args.seed,
        learners=_learners(args),
    )
    if args.teacher_factory:
        load_teacher_factory(args.teacher_factory)  # a file that is missing or does not import answers at once
    tasks = _check_model_and_tasks(args)
    if args.teacher_factory:  # made once for the first participant, before the model is loaded or a file written
        check_teacher_factory(args.teacher_factory, config, tasks)
    # a folder holding another study is refused before the model is loaded (the coach's part is checked after)
    inputs = input_identity(args.model, tasks, teacher_factory=args.teacher_factory)
    stored = study_options(config, args.model, args.tasks, args.teacher_factory, inputs)
    from mindmeld_lfd.study.study_folder import check_config

    added = {"inputs": inputs}  # before the model loads
    check_config(args.out, stored, "reciprocal study", added, ignore=("coach",), instead=COMPARED_INSTEAD)

    from mindmeld_lfd.analysis.reciprocal import delta_epsilon, rounds_frame
    from mindmeld_lfd.analysis.reciprocal_report import spoken_dimensions
    from mindmeld_lfd.store import StudyStore
    from mindmeld_lfd.study.reciprocal_runner import STORE_FILE, STUDY, run_reciprocal_study

    model, coach = _model_and_coach(args)
    status = run_reciprocal_study(
        args.out,
        model,
        coach,
        tasks,
        config,
        model_dir=args.model,
        tasks_dir=args.tasks,
        teacher_factory=args.teacher_factory,  # FILE.py:NAME, loaded again in each process that runs people
        jobs=args.jobs,
    )
    with StudyStore.open(Path(args.out) / STORE_FILE) as store, store.snapshot():
        rounds = rounds_frame(store.participants(STUDY), store.events(STUDY), store.embeddings(STUDY))
    parts = []
    for dimension in spoken_dimensions({"dimensions": args.dimensions}):  # what the robot spoke about
        deltas = delta_epsilon(rounds, dimension).groupby("condition")["delta_epsilon"].mean()
        parts.append(f"{dimension.replace('_', '/')}: " + ", ".join(f"{c} {v:+.3f}" for c, v in deltas.items()))
    people = status["participants"]
    print(
        f"{people['complete']} of {people['total']} participants complete in {args.out}/{STORE_FILE} "
        f"({time.perf_counter() - started:.1f} s); delta epsilon {'; '.join(parts)}"
    )
    return 0


def _simulate_power(args) -> int:
    import time

    from mindmeld_lfd.artifacts import POWER
    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.study.reciprocal_power import (
        check_power_inputs,
        check_replication_seeds,
        power_config,
        run_power,
        sizes_held,
    )
    from mindmeld_lfd.study.reciprocal_study import (
        COMPARED_INSTEAD,
        ReciprocalStudyConfig,
        check_design,
        coach_identity,
        input_identity,
    )
    from mindmeld_lfd.study.study_folder import check_config

    started = time.perf_counter()
    try:
        sizes = [int(v) for v in args.participants.split(",")]
    except ValueError:
        raise ConfigError(f"--participants {args.participants!r}: give study sizes like 27 or 27,54") from None
    # every option is checked before the model is loaded and anything is written: a mistake costs nothing
    sizes = sorted(check_power_inputs(args.replications, sizes, args.alpha))
    check_replication_seeds(args.seed, args.replications)
    check_design(max(sizes), args.rounds, "--participants", "--rounds")
    check_output_folder(args.out, POWER, resume=True)  # its own folder resumes; nothing else is
    config = ReciprocalStudyConfig(
        participants=max(sizes),
        rounds=args.rounds,
        dimensions=args.dimensions,
        seed=args.seed,
        learners=_learners(args),
        measure_style=args.dtw,
    )
    tasks = _check_model_and_tasks(args)
    # the coach by what it is built from (--calibration's data, else coach.json), before it is loaded or fitted
    inputs = input_identity(args.model, tasks, coach=coach_identity(args.model, args.calibration))
    stored = power_config(config, args.model, args.tasks, inputs)
    check_config(args.out, stored, "power simulation", added={"inputs": inputs}, instead=COMPARED_INSTEAD)
    model, coach = _model_and_coach(args)
    command = (
        f"mindmeld-lfd simulate reciprocal-power --model {args.model} --tasks {args.tasks} --out {args.out} "
        f"--replications {args.replications} --participants {','.join(map(str, sizes))} --rounds {args.rounds} "
        f"--dimensions {args.dimensions} --alpha {args.alpha} --seed {args.seed} --learner-step {args.learner_step} "
        f"--delay-step {args.delay_step} --learner-drift {args.learner_drift} --compliance {args.compliance}"
        + (f" --calibration {args.calibration}" if args.calibration else "")
        + (" --dtw" if args.dtw else "")
    )
    table = run_power(
        args.out,
        model,
        coach,
        tasks,
        config,
        args.replications,
        sizes,
        alpha=args.alpha,
        jobs=args.jobs,
        model_dir=args.model,
        tasks_dir=args.tasks,
        calibration=args.calibration,
        command=command,
    )
    held = ", ".join(f"{n} people x {r} replications" for n, r in sizes_held(table).items())
    print(f"{args.out}: {held} ({time.perf_counter() - started:.1f} s)")
    for row in table.itertuples(index=False):
        print(
            f"  n={row.participants:<3} {row.dimension:<10} {row.test:<33} as paper {row.as_paper:5.0%} "
            f"[{row.low:.0%}, {row.high:.0%}]  median p {row.median_p:.3g}"
        )
    return 0
