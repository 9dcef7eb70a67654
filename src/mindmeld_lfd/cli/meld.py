"""The MIND MELD commands: ``train``, ``embed``, ``correct`` and ``evaluate``."""

from __future__ import annotations

import sys

from mindmeld_lfd.cli.outputs import add_overwrite_option, check_output_file, check_output_folder
from mindmeld_lfd.cli.parser import folder_argument, seed_argument


def add_commands(sub) -> None:
    train = sub.add_parser("train", help="MIND MELD: meta-train the networks and embeddings on calibration data")
    train.add_argument("data", help="exchange-format dataset (.parquet/.csv) with truth for every participant")
    train.add_argument(
        "--out", required=True, type=folder_argument, help="model folder to write (config.json + weights.pt)"
    )
    train.add_argument("--seed", type=seed_argument, default=0, help="seed of initialisation and batching (default: 0)")
    train.add_argument(
        "--epochs",
        type=int,
        default=None,
        help="maximum epochs (default: 30, more for a small data set, so it gets about 2.7 million window passes)",
    )
    train.add_argument(
        "--label-scale",
        type=float,
        default=None,
        help="divide labels by this inside the network (default: their std; 540 for wheel degrees)",
    )
    train.add_argument(
        "--virtual-people",
        type=int,
        default=0,
        metavar="N",
        help="N time-shifted, rescaled copies of every training person, used in training only; "
        "multiplies the training time by 1 + N (default 0; see docs/meld_defaults.md)",
    )
    train.add_argument(
        "--style-coupling",
        choices=("auto", "mlp", "affine", "affine_residual", "quadratic"),
        default=None,
        help="how the embedding enters f_theta (default: auto, short pilot fits on held-out tasks choose between "
        "affine_residual and mlp; docs/meld_defaults.md)",
    )
    train.add_argument(
        "--half-width",
        type=_half_width,
        default=None,
        metavar="STEPS",
        help="window a_{t-STEPS..t+STEPS} the encoder reads (default: auto, 2 steps past the longest lag between "
        "a training person's labels and the optimal ones, at most 8; src/mindmeld_lfd/meld/window_width.py)",
    )
    train.add_argument(
        "--preset",
        choices=("default", "paper"),
        default="default",
        help="'paper': exactly Eq. 2 (an MLP over [z, w], L1 + lambda L2, nothing added); default: this package's",
    )
    train.add_argument(
        "--semantic",
        action="store_true",
        help="Reciprocal MIND MELD: add the semantic loss (w predicts each person's DTW over/under and delay) and "
        "write coach.json (w*, boundaries, quartiles) beside the model for `mindmeld-lfd coach`",
    )
    train.add_argument("--quiet", action="store_true", help="no progress bar")
    add_overwrite_option(train, "a model")
    train.set_defaults(handler=_meld_train)

    embed = sub.add_parser("embed", help="MIND MELD: infer each participant's embedding w from their labels")
    embed.add_argument("model", help="model folder written by `mindmeld-lfd train`")
    embed.add_argument("data", help="exchange-format dataset with truth (the participants' calibration tasks)")
    embed.add_argument("--participants", default=None, help="comma-separated participants (default: all)")
    embed.add_argument("--amortized", action="store_true", help="use q_phi alone (no gradient steps)")
    embed.add_argument("--json", action="store_true", help="print JSON: participant -> {w, uncertainty, ...}")
    embed.set_defaults(handler=_meld_embed)

    correct = sub.add_parser("correct", help="MIND MELD: add corrected_* labels (a + d_hat) to a dataset")
    correct.add_argument("model", help="model folder written by `mindmeld-lfd train`")
    correct.add_argument("data", help="exchange-format dataset to correct")
    correct.add_argument("--out", required=True, help="dataset file to write (.parquet or .csv)")
    correct.add_argument(
        "--embeddings",
        default=None,
        help="JSON from `mindmeld-lfd embed --json` (default: training embeddings, or inferred "
        "from the participant's own truth)",
    )
    correct.add_argument("--participants", default=None, help="comma-separated participants (default: all)")
    add_overwrite_option(correct, "a file")
    _add_membership_options(correct)
    correct.set_defaults(handler=_meld_correct)

    evaluate = sub.add_parser("evaluate", help="MIND MELD: label improvement per participant and pooled")
    evaluate.add_argument("model", help="model folder written by `mindmeld-lfd train`")
    evaluate.add_argument("data", help="exchange-format dataset with truth")
    evaluate.add_argument(
        "--embed-tasks",
        default="half",
        help="tasks of a NEW participant used to infer w; the rest are scored: 'half' (first "
        "half in sorted order, default), a count N, or comma-separated task names",
    )
    evaluate.add_argument("--participants", default=None, help="comma-separated participants (default: all)")
    evaluate.add_argument(
        "--exclude-edges",
        type=int,
        default=0,
        help="leave this many steps at each end of a task out of the score (default: 0)",
    )
    evaluate.add_argument(
        "--json", action="store_true", help="print JSON with improvement_mae, improvement_mse and participants"
    )
    _add_membership_options(evaluate)
    evaluate.set_defaults(handler=_meld_evaluate)


def _add_membership_options(parser) -> None:
    group = parser.add_mutually_exclusive_group()
    group.add_argument(
        "--in-sample",
        dest="membership",
        action="store_const",
        const="in-sample",
        default="match",
        help="treat every participant with a training name as that training participant, even when their "
        "data differs (default: only when name and data both match; a name match with other data is an error)",
    )
    group.add_argument(
        "--new",
        dest="membership",
        action="store_const",
        const="new",
        help="treat every participant as new: embed them from their own tasks, even if a name is a training name",
    )


def _half_width(text: str) -> int | str:
    """``--half-width``: ``auto`` or a number of steps >= 0."""
    import argparse

    if text == "auto":
        return text
    if not text.isdigit():
        raise argparse.ArgumentTypeError(f"give 'auto' or a number of steps >= 0, got {text!r}")
    return int(text)


def _meld_train(args) -> int:
    import math

    from mindmeld_lfd.artifacts import MODEL
    from mindmeld_lfd.cli.datasets import read_checked
    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.meld import MindMeld, MindMeldConfig
    from mindmeld_lfd.meld.training import HELD_OUT_TASKS

    check_output_folder(args.out, MODEL, overwrite=args.overwrite)  # before the data is read and the model fitted
    dataset = read_checked(args.data, training=True, half_width=None if args.half_width == "auto" else args.half_width)
    if args.semantic:  # before the slow training: the coach it would end with cannot be fitted
        from mindmeld_lfd.reciprocal.calibration_participants import check_calibration_size

        check_calibration_size(dataset.participants, args.data, "; give more participants or leave out --semantic")
    changes = {"seed": args.seed, "progress": not args.quiet}
    if args.epochs is not None:
        if args.epochs < 1:
            raise ConfigError(f"--epochs must be >= 1, got {args.epochs}")
        changes["max_epochs"] = args.epochs
        changes["min_window_passes"] = 0  # the epochs asked for, not more
        changes["min_epochs"] = min(MindMeldConfig().min_epochs, args.epochs)
    if args.label_scale is not None:
        if not (math.isfinite(args.label_scale) and args.label_scale > 0):
            raise ConfigError(
                f"--label-scale must be a finite number > 0 (540 for wheel degrees), got {args.label_scale}"
            )
        changes["label_scale"] = (args.label_scale,)
    if args.virtual_people:
        if args.virtual_people < 0:
            raise ConfigError(f"--virtual-people must be >= 0 (0: none), got {args.virtual_people}")
        changes["virtual_people"] = args.virtual_people
    if args.style_coupling is not None:
        changes["style_coupling"] = args.style_coupling
    if args.half_width is not None:
        changes["half_width"] = args.half_width
    if args.semantic:
        from mindmeld_lfd.meld.config import SEMANTIC_WEIGHT

        changes["semantic_weight"] = SEMANTIC_WEIGHT
    model = MindMeld(MindMeldConfig.preset(args.preset, **changes)).fit(dataset)
    coach = None
    if args.semantic:  # fitted before anything is written: a coach that cannot be fitted leaves no model behind
        from mindmeld_lfd.reciprocal.coach import Coach

        if not args.quiet:
            print(
                f"fitting the coach (w*, the boundaries, the quartiles) on {len(dataset.participants)} participants...",
                file=sys.stderr,
                flush=True,
            )
        coach = Coach(seed=args.seed).fit(model, dataset)
        for note in coach.notes():
            print(f"mindmeld-lfd: note: {note}", file=sys.stderr)
    model.save(args.out)
    if coach is not None:
        coach.save(args.out)  # replaces the coach of a model trained into this folder before
    else:
        _remove_stale_coach(args.out)
    h = model.history_
    if h.validation == HELD_OUT_TASKS:
        scored = f"held-out L2 {min(h.validation_correction):.4g}"
    else:
        scored = (
            f"training L2 {min(h.validation_correction):.4g}; no held-out tasks, since no participant has two "
            f"tasks, so early stopping watched the training fit"
        )
    if model.window_ is not None:
        print(model.window_.describe())
    if model.selection_ is not None:
        print(model.selection_.describe())
    print(
        f"trained on {len(model.participants_)} participants (k = {model.k_}, {model.coupling_} coupling, window "
        f"half-width {model.half_width_} steps, batch "
        f"{model.schedule_['batch_size']}) for {h.epochs} of up to {model.schedule_['max_epochs']} epochs "
        f"(best {h.best_epoch}, {scored}) in {h.seconds:.1f} s; wrote {args.out}"
        f"{' (with coach.json)' if args.semantic else ''}"
    )
    return 0


def _remove_stale_coach(folder) -> None:
    """A ``coach.json`` left in ``folder`` by an earlier ``train --semantic`` belongs to the model just replaced."""
    from pathlib import Path

    from mindmeld_lfd.reciprocal.coach_files import COACH_FILE

    stale = Path(folder) / COACH_FILE
    if stale.is_file():
        stale.unlink()
        print(
            f"mindmeld-lfd: note: removed {stale}: it was the coach of the model this one replaces (train with "
            f"--semantic to write this model's, or give `coach` --calibration DATA)",
            file=sys.stderr,
        )


def _meld_embed(args) -> int:
    import json

    from mindmeld_lfd.cli.datasets import read_checked
    from mindmeld_lfd.meld.model_files import check_model_directory

    # the paths are checked before torch is imported: a mistake answers at once
    check_model_directory(args.model)
    dataset = read_checked(args.data)

    from mindmeld_lfd.meld import MindMeld
    from mindmeld_lfd.meld.evaluate import embed_participants

    model = MindMeld.load(args.model)
    result = embed_participants(model, dataset, args.participants, "amortized" if args.amortized else "gradient")
    if args.json:
        print(
            json.dumps(
                {
                    p: {
                        "w": e.w.tolist(),
                        "uncertainty": e.uncertainty.tolist(),
                        "loss": e.loss,
                        "n_windows": e.n_windows,
                        "method": e.method,
                    }
                    for p, e in result.items()
                },
                indent=1,
            )
        )
    else:
        for p, e in result.items():
            w = " ".join(f"{v:+.4f}" for v in e.w)
            u = " ".join(f"{v:.4f}" for v in e.uncertainty)
            print(f"{p:<16} w = [{w}]  ± [{u}]  L2 {e.loss:.4g}  ({e.n_windows} windows, {e.method})")
    return 0


def _meld_correct(args) -> int:
    from pathlib import Path

    from mindmeld_lfd.cli.datasets import read_checked
    from mindmeld_lfd.meld.model_files import CONFIG_FILE, WEIGHTS_FILE, check_model_directory
    from mindmeld_lfd.tasks.dataset import write_dataset

    check_model_directory(args.model)  # before torch is imported
    inputs = (args.data, args.embeddings, *(Path(args.model) / name for name in (CONFIG_FILE, WEIGHTS_FILE)))
    check_output_file(args.out, inputs, overwrite=args.overwrite)
    dataset = read_checked(args.data)

    from mindmeld_lfd.meld import MindMeld
    from mindmeld_lfd.meld.evaluate import correct_dataset

    model = MindMeld.load(args.model)
    embeddings = _read_embeddings(args.embeddings, model.config.embedding_dim) if args.embeddings else None
    corrected = correct_dataset(model, dataset, embeddings, args.participants, args.membership)
    write_dataset(corrected, args.out)
    print(f"wrote {len(corrected.table)} corrected rows ({len(corrected.participants)} participants) to {args.out}")
    return 0


def _read_embeddings(path: str, dim: int) -> dict[str, list[float]]:
    """``--embeddings FILE``: a JSON object participant -> ``{"w": [d numbers]}`` (or the list itself)."""
    import json
    import math
    from pathlib import Path

    from mindmeld_lfd.errors import ConfigError

    expected = f'a JSON object participant -> {{"w": [{dim} numbers]}} as written by `mindmeld-lfd embed --json`'
    try:
        raw = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as exc:
        raise ConfigError(f"--embeddings {path}: not readable as JSON ({exc}); expected {expected}") from None
    if not isinstance(raw, dict):
        raise ConfigError(f"--embeddings {path}: a JSON {type(raw).__name__}; expected {expected}")
    embeddings = {}
    for person, value in raw.items():
        w = value.get("w") if isinstance(value, dict) else value
        ok = (
            isinstance(w, list)
            and len(w) == dim
            and all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in w)
        )
        if not ok:
            raise ConfigError(f"--embeddings {path}: participant {person!r} has w = {w!r}; expected {expected}")
        embeddings[str(person)] = [float(v) for v in w]
    return embeddings


def _meld_evaluate(args) -> int:
    import json

    from mindmeld_lfd.cli.datasets import read_checked
    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.meld.model_files import check_model_directory

    if args.exclude_edges < 0:
        raise ConfigError(f"--exclude-edges must be >= 0, got {args.exclude_edges}")
    check_model_directory(args.model)  # before torch is imported
    dataset = read_checked(args.data)

    from mindmeld_lfd.meld import MindMeld
    from mindmeld_lfd.meld.evaluate import evaluate

    model = MindMeld.load(args.model)
    result = evaluate(
        model,
        dataset,
        args.embed_tasks,
        args.participants,
        (args.exclude_edges, args.exclude_edges),
        membership=args.membership,
    )
    if args.json:
        print(json.dumps(result.to_dict(), indent=1))
        return 0
    print(
        f"{'participant':<16} {'sample':<9} {'scored':>6} {'MAE a':>9} {'MAE corr':>9} {'impr MAE':>8} {'impr MSE':>8}"
    )
    for r in result.participants.itertuples():
        print(
            f"{r.participant:<16} {'in' if r.in_sample else 'held-out':<9} {r.n_scored:>6} {r.mae_before:>9.4g} "
            f"{r.mae_after:>9.4g} {r.improvement_mae:>8.1%} {r.improvement_mse:>8.1%}"
        )
    for name, part in (("in-sample", result.in_sample), ("held-out", result.held_out)):
        if part is not None:
            print(
                f"{name}: MAE improvement {part.improvement_mae:.1%}, MSE improvement "
                f"{part.improvement_mse:.1%} over {part.n} steps"
            )
    print(f"pooled: MAE improvement {result.improvement_mae:.1%}, MSE improvement {result.improvement_mse:.1%}")
    return 0
