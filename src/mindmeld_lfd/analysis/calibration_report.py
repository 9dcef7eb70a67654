"""The report of a calibration study (``serve --protocol mindmeld-calibration``): each person's style, not a study.

A calibration study has people label the calibration tasks and nothing else: the data a lab collects to train
MIND MELD on its own people. It has no conditions, iterations or embeddings, so none of the MIND MELD study's
analyses (H1-H4, Figs. 4-6, Table I) applies; :func:`write_calibration_report` reports what such a study is
for instead:

* the study: participants by status, trials, the software, demographics and questionnaires when any were stored;
* data quality per person: tasks recorded, ticks, tasks whose wheel never moved, the labels' MAE and bias against
  the optimal labels (wheel degrees);
* each person's DTW style (:func:`mindmeld_lfd.style.participants.measure_dataset`, MIND MELD Sec. V-D): over/under
  as a log gain (+ = over-correcting) and delay in seconds (+ = delayed, - = anticipatory), on the calibration
  tasks (practice tasks left out) -- the same numbers ``mindmeld-lfd style measure`` gives on the file
  ``mindmeld-lfd study dataset`` writes -- and a figure of the people in that plane.

``report DIR`` chooses this report by the study's stored protocol (:func:`is_calibration_study`).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

from mindmeld_lfd.analysis import figures, participant_kinds, participant_status, questionnaires
from mindmeld_lfd.analysis.render import number, to_html, to_markdown
from mindmeld_lfd.analysis.report_run import ReportRun, demographics_table
from mindmeld_lfd.analysis.software import software_record, software_text
from mindmeld_lfd.store.records import PARTICIPANT_STATUSES
from mindmeld_lfd.study.calibration import PROTOCOL
from mindmeld_lfd.study.calibration_data import stored_calibration_frame

NOT_APPLICABLE = (
    f"This is a calibration study (protocol {PROTOCOL}): its people label the calibration tasks and nothing else, "
    "so the MIND MELD study's analyses (H1-H4, Figs. 4-6, Table I: conditions, iterations, embeddings) do not apply "
    "and are not run."
)
"""The one line that stands for the MIND MELD study's analyses in a calibration study's report."""
STYLE_UNITS = (
    "DTW against the optimal labels on the calibration tasks (practice tasks left out), as `mindmeld-lfd style "
    "measure` computes it: over/under = log of the gain of the person's labels on the optimal ones (0 = optimal, "
    "+ = over-correcting, - = under-correcting; gain = exp(over/under)); delay in seconds (+ = delayed, acts late; "
    "- = anticipatory). tasks = the tasks that carried information."
)
QUALITY_HEADERS = ("participant", "status", "calibration tasks", "practice tasks", "ticks",
                   "tasks with the wheel never moved", "label MAE (deg)", "label bias (deg)")  # fmt: skip
STYLE_HEADERS = ("participant", "over/under (log gain)", "gain", "delay (s)", "tasks", "note")


def is_calibration_study(tables) -> bool:
    """Whether ``tables`` are a study of the calibration protocol (its stored config's ``protocol``)."""
    return isinstance(tables.config, dict) and tables.config.get("protocol") == PROTOCOL


def person_styles(tables) -> pd.DataFrame:
    """Each person's DTW style on the stored calibration tasks: ``participant, over_under, gain, delay, tasks,
    note`` (over/under a log gain, delay in s; NaN where it cannot be measured, ``note`` says why)."""
    from mindmeld_lfd.style.participants import measure_dataset
    from mindmeld_lfd.tasks.dataset import from_frame

    frame = stored_calibration_frame(tables.ticks, tables.config)
    measured = measure_dataset(from_frame(frame, f"study {tables.name!r}, calibration tasks"))
    notes = measured.attrs.get("notes", {})
    measured = measured.assign(gain=np.exp(measured["over_under"].to_numpy(float)))
    measured["note"] = [notes.get(p, "") for p in measured["participant"]]
    missing = sorted(set(tables.participants["participant"]) - set(measured["participant"]))
    if missing:  # a participant with no calibration task (practice aside) is listed, not left out unsaid
        nothing = pd.DataFrame({"participant": missing, "over_under": np.nan, "gain": np.nan, "delay": np.nan,
                                "tasks": 0, "note": "no calibration task recorded yet"})  # fmt: skip
        measured = pd.concat([measured, nothing], ignore_index=True).sort_values("participant", ignore_index=True)
    return measured[["participant", "over_under", "gain", "delay", "tasks", "note"]]


def data_quality(tables) -> pd.DataFrame:
    """Per participant: status, calibration and practice tasks recorded (of the study's), ticks, tasks whose
    labels never changed (the wheel never moved), and the labels' MAE and bias (mean label - optimal) against the
    optimal labels over the calibration tasks, wheel degrees."""
    practice = list(tables.config.get("practice_tasks") or [])
    tasks = [t for t in tables.config.get("tasks") or [] if t not in practice]
    ticks = tables.ticks
    rows = []
    for person in tables.participants.itertuples(index=False):
        mine = ticks[ticks["participant"] == person.participant]
        scored = mine[~mine["task"].isin(practice)]
        still = sum(float(np.ptp(part["label"].to_numpy(float))) == 0.0 for _, part in scored.groupby("task"))
        error = (scored["label"] - scored["optimal"]).to_numpy(float)
        rows.append({
            "participant": person.participant, "status": person.status,
            "calibration_tasks": int(scored["task"].nunique()), "calibration_total": len(tasks),
            "practice_tasks": int(mine.loc[mine["task"].isin(practice), "task"].nunique()),
            "practice_total": len(practice), "ticks": int(len(mine)), "still_tasks": int(still),
            "label_mae": float(np.abs(error).mean()) if len(error) else float("nan"),
            "label_bias": float(error.mean()) if len(error) else float("nan"),
        })  # fmt: skip
    return pd.DataFrame(rows)


def _study_section(run, tables, software: dict, item_set) -> None:
    s = run.section("Calibration study")
    p = tables.participants
    statuses = p["status"].value_counts().to_dict() if len(p) else {}
    trials = tables.ticks.drop_duplicates(["participant", "task"]) if len(tables.ticks) else tables.ticks
    practice = set(tables.config.get("practice_tasks") or ())
    n_practice = int(trials["task"].isin(practice).sum()) if len(trials) else 0
    s.text(
        f"Study {tables.name!r} (the calibration protocol, {len(practice)} practice + "
        f"{len(tables.config.get('tasks') or []) - len(practice)} calibration tasks; seed {tables.seed}): "
        f"{len(p)} participants ({', '.join(f'{n} {k}' for k, n in sorted(statuses.items())) or 'none'}), "
        f"{len(trials) - n_practice} calibration trials and {n_practice} practice trials."
        + (f" {text}" if (text := participant_status.calibration_text(p)) else "")
    )
    if text := participant_kinds.study_text(tables):  # how many people, how many bots (mindmeld-lfd bot)
        s.text(text)
    if text := software_text(software["software"], software["software_changes"]):
        s.text(text)
    if tables.surveys.empty:
        s.text("No questionnaire answers stored (the calibration protocol asks none).")
        return
    demographics_table(s, questionnaires.demographics(tables.surveys))
    scores = run.attempt(s, "questionnaire scale scores", lambda: questionnaires.scale_scores(tables.surveys, item_set))
    if scores is not None and len(scores):
        summary = scores.groupby(["instrument", "scale"])["score"].agg(["count", "mean", "std"]).reset_index()
        s.text("Questionnaires: scale scores (the mean of a scale's items; complete answer sets only):")
        s.table(("instrument", "scale", "n", "M", "SD"),
                [[r.instrument, r.scale, r.count, number(r.mean, 3), number(r.std, 3)] for r in summary.itertuples()])  # fmt: skip


def _quality_section(run, quality: pd.DataFrame, styles: pd.DataFrame | None) -> None:
    s = run.section("Data quality")
    s.text("Per person, on the tasks recorded so far: the labels' MAE and bias (mean label - optimal) against the "
           "optimal labels over the calibration tasks, wheel degrees; a task whose wheel never moved reads as the "
           "floor of under-correction and shows no timing.")  # fmt: skip
    s.table(QUALITY_HEADERS, [
        [r.participant, r.status, f"{r.calibration_tasks} / {r.calibration_total}",
         f"{r.practice_tasks} / {r.practice_total}", r.ticks, r.still_tasks, number(r.label_mae, 4),
         number(r.label_bias, 4)] for r in quality.itertuples(index=False)])  # fmt: skip
    unfinished = quality[quality["status"] != "complete"]["participant"].tolist() if len(quality) else []
    if unfinished:
        s.text(f"Not complete: {', '.join(unfinished)} (measured on the tasks they recorded; `study dataset` leaves "
               "them out unless given --all-participants).")  # fmt: skip
    if styles is not None and (noted := styles[styles["note"] != ""]).shape[0]:
        s.text("Measures that could not be taken: "
               + "; ".join(f"{r.participant}: {r.note}" for r in noted.itertuples(index=False)) + ".")  # fmt: skip


def _style_section(run, tables, styles: pd.DataFrame | None) -> None:
    s = run.section("Each person's style (DTW over/under-correction and delay)")
    if styles is None:
        return
    s.text(STYLE_UNITS)
    s.table(STYLE_HEADERS, [[r.participant, number(r.over_under, 4), number(r.gain, 4), number(r.delay, 4), r.tasks,
                             r.note or "-"] for r in styles.itertuples(index=False)])  # fmt: skip
    run.frames["styles"] = styles
    run.figure(s, "style_plane", "The people in the style plane: DTW delay (s, + = delayed) against over/under "
               "(log gain, + = over-correcting); the star is the optimal teacher. People with a NaN measure are "
               "not drawn (the table says why).", lambda path: figures.style_plane_figure(styles, path, footer=run.footer))  # fmt: skip


def _records(frame: pd.DataFrame | None) -> list[dict]:
    return [] if frame is None else json.loads(frame.to_json(orient="records", double_precision=15))


def write_calibration_report(tables, out_dir, *, command: str = "mindmeld-lfd report", item_set=None) -> dict:
    """The calibration study's report (module docstring) into ``out_dir``; return the JSON summary
    (``{"calibration_study": {...}}``)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    run = ReportRun(out, command, participant_kinds.figure_footer(tables))
    software = software_record(tables.events)
    quality = data_quality(tables)
    participant_kinds.warn(run, tables)  # first: above every section (people and bots pooled, or bots only)
    _study_section(run, tables, software, item_set)
    styles = None
    s = run.sections[-1]
    if stored_calibration_frame(tables.ticks, tables.config).empty:
        run.skip(s, "DTW style measures: no calibration trials stored yet (practice tasks aside)")
    else:
        styles = run.attempt(s, "DTW style measures", lambda: person_styles(tables))
    _quality_section(run, quality, styles)
    _style_section(run, tables, styles)
    s = run.section("The MIND MELD study's analyses")
    s.text(NOT_APPLICABLE)
    found = participant_kinds.counts(tables)
    only = ""
    if found and found["bots"] and found["people"]:  # a model for people is trained on people, not the bots too
        only = f" --participants {'people' if found['analysed'] == 'all' else found['analysed']}"
    s.text(f"To train MIND MELD on these people: `mindmeld-lfd study dataset DIR --out people.parquet{only}` (the "
           "complete participants' calibration tasks in the exchange format), then `mindmeld-lfd train "
           "people.parquet --out MODEL` (docs/study_app.md).")  # fmt: skip
    if run.skipped:
        s = run.section("What could not run")
        for message in run.skipped:
            s.text(f"- {message}")
    title = f"MIND MELD calibration study report: {tables.name}"
    (out / "report.md").write_text(to_markdown(title, run.sections, run.footer), encoding="utf-8")
    (out / "report.html").write_text(to_html(title, run.sections, run.footer), encoding="utf-8")
    p = tables.participants
    summary = {
        "calibration_study": {
            "study": tables.name,
            "seed": tables.seed,
            "protocol": PROTOCOL,
            "data": run.footer,  # whose data: the line under the title and under every figure
            "people_and_bots": participant_kinds.counts(tables),
            **software,
            "participants": {"total": int(len(p)), **{k: int((p["status"] == k).sum()) for k in PARTICIPANT_STATUSES}},
            "demographics": questionnaires.demographics(tables.surveys),
            "data_quality": _records(quality),
            "styles": _records(styles),
            "mindmeld_study_analyses": NOT_APPLICABLE,
            "could_not_run": run.skipped,
        }
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    return summary
