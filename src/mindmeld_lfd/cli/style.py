"""The ``style`` commands: DTW measures of over/under-correction and delay, and their check against true styles."""

from __future__ import annotations

import sys

from mindmeld_lfd.cli.outputs import add_overwrite_option
from mindmeld_lfd.cli.parser import Parser


def add_commands(sub) -> None:
    p = sub.add_parser("style", help="DTW measures of over/under-correction and delay/anticipation")
    style = p.add_subparsers(dest="style_command", metavar="STYLE_COMMAND", parser_class=Parser, required=True)
    measure = style.add_parser("measure", help="one row per participant: over_under (log gain), delay (s)")
    measure.add_argument("data", help="exchange-format dataset (.parquet or .csv) with truth columns")
    measure.add_argument("--json", action="store_true", help="print a JSON list of objects instead of a table")
    measure.add_argument(
        "--label-limit",
        type=float,
        default=540.0,
        help="where labels saturate, in label units (default: 540, the wheel's lock; 0: no saturation)",
    )
    measure.set_defaults(handler=_style_measure)
    evaluate = style.add_parser(
        "evaluate", help="measured vs true styles of a simulated population (Spearman rho, scatter figure)"
    )
    evaluate.add_argument("dir", help="folder written by 'mindmeld-lfd simulate calibration'")
    evaluate.add_argument("--out", default=None, help="PNG to write (default: DIR/style_evaluation.png)")
    add_overwrite_option(evaluate, "a figure")
    evaluate.set_defaults(handler=_style_evaluate)


def _style_config(label_limit: float):
    from mindmeld_lfd.errors import ConfigError
    from mindmeld_lfd.style.measures import StyleMeasureConfig

    if not label_limit >= 0:  # NaN too
        raise ConfigError(f"--label-limit must be >= 0 (0: no saturation), got {label_limit:g}")
    return StyleMeasureConfig(label_limit=label_limit or None)


def _style_measure(args) -> int:
    import json

    from mindmeld_lfd.cli.datasets import read_checked
    from mindmeld_lfd.style.participants import measure_dataset

    config = _style_config(args.label_limit)  # the option is checked before the data is read
    measured = measure_dataset(read_checked(args.data), config)
    _note_left_out(measured)
    _note_unmeasured(measured)
    if args.json:
        print(
            json.dumps(
                [
                    {
                        "participant": r.participant,
                        "over_under": _json_number(r.over_under),
                        "delay": _json_number(r.delay),
                        "note": measured.attrs.get("notes", {}).get(r.participant, ""),
                    }
                    for r in measured.itertuples()
                ],
                indent=2,
            )
        )
    else:
        width = max(11, int(measured["participant"].str.len().max()))
        print(f"{'participant':<{width}}  {'over_under':>10}  {'delay':>8}")
        for r in measured.itertuples():
            print(f"{r.participant:<{width}}  {r.over_under:>10.4f}  {r.delay:>8.4f}")
    return 0


def _note_left_out(measured) -> None:
    """Say on stderr which participants and tasks the measures left out for want of truth."""
    people, tasks = measured.attrs.get("without_truth", []), measured.attrs.get("tasks_without_truth", 0)
    if tasks:
        names = ", ".join(people[:10]) + (" ..." if len(people) > 10 else "")
        print(
            f"mindmeld-lfd: note: {tasks} task(s) without truth left out"
            + (f", so {len(people)} participant(s) have no measure: {names}" if people else ""),
            file=sys.stderr,
        )


def _note_unmeasured(measured) -> None:
    """Say on stderr why a participant's measure is NaN (style/participants.py; at most ten lines)."""
    notes = measured.attrs.get("notes", {})
    for person, note in list(notes.items())[:10]:
        print(f"mindmeld-lfd: note: {person}: {note}", file=sys.stderr)
    if len(notes) > 10:
        print(f"mindmeld-lfd: note: and {len(notes) - 10} more participant(s) with a measure missing", file=sys.stderr)


def _json_number(value: float):
    import math

    return None if not math.isfinite(value) else round(float(value), 6)


def _style_evaluate(args) -> int:
    from pathlib import Path

    import pandas as pd

    from mindmeld_lfd.cli.outputs import check_output_file
    from mindmeld_lfd.errors import ConfigError, DatasetError
    from mindmeld_lfd.style.evaluate import evaluate_styles, plot_style_evaluation
    from mindmeld_lfd.style.participants import measure_dataset
    from mindmeld_lfd.tasks.dataset import read_dataset

    folder = Path(args.dir)
    styles_path = folder / "styles.parquet"
    if not styles_path.exists():
        raise DatasetError(f"{styles_path}: no such file; give a folder written by 'mindmeld-lfd simulate calibration'")
    out = Path(args.out) if args.out else folder / "style_evaluation.png"
    if out.suffix.lower() != ".png":
        raise ConfigError(f"--out {out}: the figure is a PNG; give a file name ending in .png")
    check_output_file(out, overwrite=args.overwrite)  # before the styles are measured
    measured = measure_dataset(read_dataset(folder / "calibration.parquet"))
    _note_left_out(measured)
    evaluation = evaluate_styles(measured, pd.read_parquet(styles_path), str(styles_path))
    _note_unmeasured(measured)  # after the check, whose one-line refusal names them itself
    figure = plot_style_evaluation(evaluation, out)
    left_out = [
        f"{len(names)} {why}: {', '.join(names[:10])}{' ...' if len(names) > 10 else ''}"
        for names, why in (
            (evaluation.not_measurable, "without a finite measure"),
            (evaluation.not_in_styles, f"not in {styles_path.name}"),
        )
        if names
    ]
    print(f"{evaluation.participants} participants" + (f" (left out {'; '.join(left_out)})" if left_out else ""))
    print(f"Spearman rho(measured over_under, true log gain) = {evaluation.over_under_rho:.3f}")
    print(f"Spearman rho(measured delay, true tau)           = {evaluation.delay_rho:.3f}")
    print(f"wrote {figure}")
    return 0
