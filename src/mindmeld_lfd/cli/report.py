"""The ``report`` command: the MIND MELD study's statistics, tables and figures from a study folder's store."""

from __future__ import annotations

import sys

from mindmeld_lfd.cli.outputs import add_overwrite_option


def add_commands(sub) -> None:
    p = sub.add_parser(
        "report", help="a study's tests, tables and figures (MIND MELD or Reciprocal; report.md, report.html)"
    )
    p.add_argument("dir", nargs="?", help="study folder holding study.db (the study store; or give --db)")
    p.add_argument("--db", help="the study store itself: a SQLite path or SQLAlchemy URL (the study app's --db)")
    p.add_argument(
        "--out", required=True, help="folder for report.md, report.html, summary.json, report_config.json and figures/"
    )
    p.add_argument("--study", help="which study of the store (default: its only study, or its only MIND MELD study)")
    p.add_argument("--json", action="store_true", help="print the JSON summary instead of the report's path")
    p.add_argument(
        "--questionnaires",
        default=None,
        metavar="FILE",
        help="a lab's item file (as serve's) to score the answers with; default: the package's items",
    )
    p.add_argument(
        "--participants",
        default="all",
        choices=("all", "people", "bots"),
        help="a study app's study with people and bots (mindmeld-lfd bot) in it: analyse only the people, only "
        "the bots, or all of them (default: all; the report warns when it pools both)",
    )
    add_overwrite_option(p, "a report")
    p.set_defaults(handler=_report)


def _report(args) -> int:
    import json
    from pathlib import Path

    from mindmeld_lfd.analysis.participant_kinds import select_participants
    from mindmeld_lfd.analysis.questionnaires import load_item_file
    from mindmeld_lfd.analysis.report import write_report
    from mindmeld_lfd.analysis.report_config import REPORT_CONFIG, report_config, write_report_config
    from mindmeld_lfd.analysis.study import from_store, open_study_store
    from mindmeld_lfd.artifacts import REPORT
    from mindmeld_lfd.cli.outputs import check_output_folder, clear_output_folder
    from mindmeld_lfd.errors import AnalysisError

    out = Path(args.out)
    if out.exists() and not out.is_dir():
        raise AnalysisError(f"--out {out} is a file; give a folder (it is created if missing)")
    check_output_folder(out, REPORT, overwrite=args.overwrite)  # the study folder itself included
    item_set = None if args.questionnaires is None else load_item_file(args.questionnaires)
    with open_study_store(args.dir, args.db, "report") as store:
        tables = from_store(store, args.study)
        url = None if args.db is None else store.url  # its password hidden: never written into the report
    source = args.dir if url is None else f"--db {url}"
    tables = select_participants(tables, args.participants)  # the one place participants enter the analyses
    command = f"mindmeld-lfd report {source} --out {args.out}" + (f" --study {args.study}" if args.study else "")
    command += f" --questionnaires {args.questionnaires}" if args.questionnaires else ""
    command += f" --participants {args.participants}" if args.participants != "all" else ""
    if args.overwrite:  # every check above passed: the old report goes whole, figures/ included
        clear_output_folder(out, REPORT)
    summary = write_report(tables, out, command=command, item_set=item_set)
    config = report_config(study_dir=args.dir, store_url=url,
                           out=out, study=args.study, chosen=tables.name, kind=tables.kind,
                           questionnaires=args.questionnaires, json_output=args.json, command=command,
                           participants=args.participants)  # fmt: skip
    write_report_config(out, config)
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        skipped = next(iter(summary.values()))["could_not_run"]  # mindmeld_study or reciprocal_study
        print(f"wrote {out / 'report.md'}, {out / 'report.html'} and {out / REPORT_CONFIG}", file=sys.stdout)
        if skipped:
            print(
                f"{len(skipped)} part(s) of the analysis could not run; see the report's last section, *What could not run*",
                file=sys.stderr,
            )
    return 0
