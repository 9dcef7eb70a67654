"""The Reciprocal MIND MELD commands: ``coach`` (Table I advice for each participant of a dataset)."""

from __future__ import annotations


def add_commands(sub) -> None:
    coach = sub.add_parser(
        "coach", help="Reciprocal MIND MELD: advice for each participant from their distance to the boundaries"
    )
    coach.add_argument("model", help="model folder written by `mindmeld-lfd train` (with coach.json if --semantic)")
    coach.add_argument("data", help="exchange-format dataset with truth: the participants' calibration tasks")
    coach.add_argument(
        "--calibration",
        default=None,
        help="the model's calibration (training) dataset, to fit w*, the boundaries and the quartiles when the "
        "model folder has no coach.json",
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
    coach.add_argument("--seed", type=int, default=0, help="seed of the w* search when fitting (default: 0)")
    coach.add_argument("--json", action="store_true", help="print one JSON object per participant (a JSON list)")
    coach.set_defaults(handler=_coach)


def _coach(args) -> int:
    import json
    from pathlib import Path

    from mindmeld_lfd.errors import DatasetError
    from mindmeld_lfd.meld import MindMeld
    from mindmeld_lfd.reciprocal.coach import COACH_FILE, Coach
    from mindmeld_lfd.tasks.dataset import read_dataset

    model = MindMeld.load(args.model)
    if args.calibration is not None:
        coach = Coach(seed=args.seed).fit(model, read_dataset(args.calibration))
    elif (Path(args.model) / COACH_FILE).exists():
        coach = Coach.load(args.model)
    else:
        raise DatasetError(
            f"{args.model}: no {COACH_FILE}; give --calibration DATA (the model's training data) or train the "
            f"model with `mindmeld-lfd train DATA --out MODEL --semantic`"
        )
    dataset = read_dataset(args.data)
    people = dataset.participants
    if args.participants:
        wanted = [p.strip() for p in args.participants.split(",") if p.strip()]
        unknown = [p for p in wanted if p not in people]
        if unknown:
            raise DatasetError(f"{args.data}: no participant {unknown[0]!r}; it has {', '.join(people[:10])}")
        people = wanted
    rows = []
    for person in people:
        embedding = model.embed(dataset.subset(participants=[person]))
        advice = coach.advise(embedding.w, condition=args.condition, dimensions=args.dimensions)
        epsilon = coach.epsilon(embedding.w)
        both = coach.advisor(args.condition, "both").advise(epsilon).dimensions
        over, delay = both["over_under"], both["delay"]
        rows.append(
            {
                "participant": person,
                "epsilon_over_under": over.epsilon,
                "quartile": over.quartile,
                "direction": over.direction,
                "message": advice.message,
                "epsilon_delay": delay.epsilon,
                "delay_quartile": delay.quartile,
                "delay_direction": delay.direction,
            }
        )
    if args.json:
        print(json.dumps(rows, indent=1))
        return 0
    for row in rows:
        print(
            f"{row['participant']:<14} eps_o/u {row['epsilon_over_under']:+.3f} (Q{row['quartile']}, {row['direction']})"
            f"  eps_delay {row['epsilon_delay']:+.3f} ({row['delay_direction']})  {row['message']}"
        )
    return 0


def add_simulate_commands(simulate) -> None:
    """``simulate reciprocal-study`` (registered under the ``simulate`` group)."""
    study = simulate.add_parser(
        "reciprocal-study", help="simulated Reciprocal MIND MELD study: learning teachers, 3 conditions, rounds"
    )
    study.add_argument(
        "--out", required=True, help="study folder: study.db (the study store) and config.json; rerun to resume"
    )
    study.add_argument("--model", required=True, help="model folder with coach.json (`train --semantic`)")
    study.add_argument("--calibration", default=None, help="the model's training data, when it has no coach.json")
    study.add_argument("--tasks", required=True, help="task-set folder (mindmeld-lfd tasks build)")
    study.add_argument("--participants", type=int, default=27, help="people, split evenly over conditions (27)")
    study.add_argument("--rounds", type=int, default=4, help="rounds of calibration tasks (default 4)")
    study.add_argument("--dimensions", choices=("over_under", "delay", "both"), default="over_under")
    study.add_argument("--seed", type=int, default=0, help="seed of people, assignment and noise (default 0)")
    study.add_argument("--jobs", type=int, default=1, help="processes to fan people out over (default 1)")
    study.add_argument(
        "--teacher-factory", default=None, metavar="FILE.py:NAME", help="NAME(index, truth) -> teacher replaces ours"
    )
    study.set_defaults(handler=_simulate_study)


def _load_factory(spec: str):
    import importlib.util
    from pathlib import Path

    from mindmeld_lfd.errors import ConfigError

    path, _, name = spec.rpartition(":")
    if not path or not name or not Path(path).is_file():
        raise ConfigError(f"--teacher-factory {spec!r}: give FILE.py:NAME with an existing file")
    module_spec = importlib.util.spec_from_file_location("teacher_factory", path)
    module = importlib.util.module_from_spec(module_spec)
    module_spec.loader.exec_module(module)
    factory = getattr(module, name, None)
    if not callable(factory):
        raise ConfigError(f"--teacher-factory {spec!r}: {path} has no callable {name!r}")
    return factory


def _simulate_study(args) -> int:
    import time
    from pathlib import Path

    from mindmeld_lfd.analysis.reciprocal import delta_epsilon, rounds_frame
    from mindmeld_lfd.errors import DatasetError
    from mindmeld_lfd.meld import MindMeld
    from mindmeld_lfd.reciprocal.coach import COACH_FILE, Coach
    from mindmeld_lfd.reciprocal.runner import STORE_FILE, STUDY, run_reciprocal_study
    from mindmeld_lfd.reciprocal.study import ReciprocalStudyConfig
    from mindmeld_lfd.store import StudyStore
    from mindmeld_lfd.tasks.dataset import read_dataset
    from mindmeld_lfd.tasks.io import load_task_set

    started = time.perf_counter()
    config = ReciprocalStudyConfig(
        participants=args.participants, rounds=args.rounds, dimensions=args.dimensions, seed=args.seed
    )
    factory = _load_factory(args.teacher_factory) if args.teacher_factory else None
    model = MindMeld.load(args.model)
    if args.calibration is None and not (Path(args.model) / COACH_FILE).exists():
        raise DatasetError(f"{args.model}: no {COACH_FILE}; give --calibration DATA or train with --semantic")
    coach = (
        Coach(seed=args.seed).fit(model, read_dataset(args.calibration)) if args.calibration else Coach.load(args.model)
    )
    tasks = list(load_task_set(args.tasks).training_tasks)
    status = run_reciprocal_study(
        args.out,
        model,
        coach,
        tasks,
        config,
        model_dir=args.model,
        tasks_dir=args.tasks,
        teacher_factory=factory,
        teacher_factory_spec=args.teacher_factory,
        jobs=args.jobs,
    )
    with StudyStore.open(Path(args.out) / STORE_FILE) as store, store.snapshot():
        rounds = rounds_frame(store.participants(STUDY), store.events(STUDY), store.embeddings(STUDY))
    deltas = delta_epsilon(rounds).groupby("condition")["delta_epsilon"].mean()
    line = ", ".join(f"{c} {v:+.3f}" for c, v in deltas.items())
    people = status["participants"]
    print(
        f"{people['complete']} of {people['total']} participants complete in {args.out}/{STORE_FILE} "
        f"({time.perf_counter() - started:.1f} s); delta epsilon over/under: {line}"
    )
    return 0
