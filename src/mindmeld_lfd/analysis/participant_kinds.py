"""People and bots in one study: how many of each, a warning when a report pools them, and ``--participants``.

A study run with the study app (``mindmeld-lfd serve``) can have people and bots (``mindmeld-lfd bot``, synthetic
teachers over the same socket) in it: a lab tries its study out with bots, then runs people in the same study. The
store marks each participant (``synthetic``, ``docs/store.md``); the reports say how many of each there are, warn
at the top when they pool both, and :func:`select_participants` restricts every analysis to one kind. It is the
one place where participants enter a report: every frame of :class:`~mindmeld_lfd.analysis.study.StudyTables`
(evaluations, participants, embeddings, surveys, ticks, events) keeps only the chosen participants' rows.

A *people study* is one the study app ran: its participants have a ``participant_link`` event (the link each
person, or bot, was given). A simulated study (``simulate mindmeld-study``, ``simulate reciprocal-study``) has
none: its participants are all synthetic by construction, and its reports give no people/bot counts.

A report whose analysed participants are all bots (a dry run of the study app with ``mindmeld-lfd bot``) has a
warning box at its top saying that none of its results is evidence about people (:func:`warn_if_only_bots`); a
simulated study's report has none, its teachers being synthetic by design. Every figure a report writes carries
a footer line saying whose data it shows (:func:`figure_footer`): simulated teachers, people, bots, or both pooled;
the same line is the first under the title of report.md and report.html, and ``data`` in summary.json.
"""

from __future__ import annotations

import dataclasses

import pandas as pd

from mindmeld_lfd.errors import AnalysisError

PARTICIPANT_KINDS = ("all", "people", "bots")
"""``report --participants``: every participant (the default), only the people, only the bots."""
LINK_EVENT = "participant_link"
"""The event the study app logs when it gives a participant a link (``web.tokens.LINK_EVENT``; analysis sits above
the web layer and does not import it)."""


def synthetic_flags(participants: pd.DataFrame) -> pd.Series:
    """participant -> True for a synthetic teacher; an export written before the flag has no column: people."""
    if "synthetic" not in participants.columns:
        return pd.Series(False, index=participants["participant"], dtype=bool)
    return pd.Series(participants["synthetic"].astype(bool).to_numpy(), index=participants["participant"])


STUDY_APP_KEY = "model_identity"
"""A key only the study app writes into a study's config (``web.study_records.people_files``, None without a
``--meld-model``): a study app's study before anyone was given a link (analysis does not import the web layer)."""


def is_people_study(tables) -> bool:
    """Whether the study app ran ``tables``' study, not a simulation: a participant was given a link, or, before
    anyone was, its config has the study app's :data:`STUDY_APP_KEY`."""
    events = tables.events
    linked = events is not None and len(events) > 0 and bool((events["kind"] == LINK_EVENT).any())
    return linked or STUDY_APP_KEY in (tables.config or {})


def counts(tables) -> dict | None:
    """``{"people": n, "bots": m, "analysed": "all"}`` of a people study (None for a simulated one); after
    :func:`select_participants`, the whole study's counts and the kind analysed."""
    if tables.participant_kinds is not None:
        return dict(tables.participant_kinds)
    if not is_people_study(tables):
        return None
    flags = synthetic_flags(tables.participants)
    return {"people": int((~flags).sum()), "bots": int(flags.sum()), "analysed": "all"}


def select_participants(tables, kind: str = "all"):
    """``tables`` with only the participants of ``kind`` (:data:`PARTICIPANT_KINDS`) in every frame, and the whole
    study's counts kept (:func:`counts`). A kind the study has none of is an :class:`AnalysisError`."""
    if kind not in PARTICIPANT_KINDS:
        raise AnalysisError(f"--participants {kind!r}: give one of {', '.join(PARTICIPANT_KINDS)}")
    found = counts(tables)
    if found is not None:
        found["analysed"] = kind
    if kind == "all":
        return dataclasses.replace(tables, participant_kinds=found)
    flags = synthetic_flags(tables.participants)
    keep = set(flags.index[flags if kind == "bots" else ~flags])
    if not keep:
        if found is not None:
            what = f"{found['people']} people and {found['bots']} bots"
        elif len(flags):
            what = f"{len(flags)} participants, all synthetic teachers of a simulation"
        else:
            what = "no participants yet"
        raise AnalysisError(f"--participants {kind}: study {tables.name!r} has no {kind} ({what}); give another kind")

    def only(frame):
        if frame is None or "participant" not in frame.columns:
            return frame
        return frame[frame["participant"].isin(keep)].reset_index(drop=True)

    frames = {
        field.name: only(getattr(tables, field.name))
        for field in dataclasses.fields(tables)
        if isinstance(getattr(tables, field.name), pd.DataFrame)
    }
    return dataclasses.replace(tables, **frames, participant_kinds=found)


def _bots(n: int) -> str:
    return f"{n} bot{'' if n == 1 else 's'}"


def _people(n: int) -> str:
    return f"{n} {'person' if n == 1 else 'people'}"


def study_text(tables) -> str | None:
    """The Study section's line: "N people, M bots" and, after ``--participants``, who was analysed."""
    found = counts(tables)
    if found is None:
        return None
    text = (
        f"Participants: {_people(found['people'])}, {_bots(found['bots'])} (synthetic teachers of `mindmeld-lfd bot`, "
        "marked so in the store)."
    )
    if found["analysed"] != "all":
        n = found["bots"] if found["analysed"] == "people" else found["people"]
        left = _bots(n) if found["analysed"] == "people" else _people(n)
        text += (
            f" This report analyses only the {found['analysed']} (`--participants {found['analysed']}`): the "
            f"{left} {'is' if n == 1 else 'are'} left out of every table, test and figure. What the study app computed "
            "while the study ran (MIND MELD fitted on the calibration group, its corrections and embeddings) is "
            "read as stored."
        )
    return text


SIMULATE = "synthetic; mindmeld-lfd simulate"
"""What a simulated study's figure footer says of its teachers (:func:`figure_footer`)."""
NOT_PEOPLE = "not evidence about people"
"""What the figure footer of a report on bots only says of its figures (:func:`figure_footer`)."""


def figure_footer(tables) -> str:
    """The line each figure of ``tables``' report carries under it (``figures.save_figure``'s ``footer``), and the
    report's first line under its title (report.md, report.html) and its summary's ``data``: whose data it shows,
    the participants it analyses (after :func:`select_participants`), so that a figure copied out of the report, or
    the report read without its figures, still says so. The counts are the study's analysed participants (a figure may show some of them: Fig.
    4 the test group): "Data from a study of 12 simulated teachers (synthetic; mindmeld-lfd simulate)" for a
    simulated study; for a study app study "Data from a study of 12 people", "Data from a study of 10 people + 2
    bots, pooled (bots: mindmeld-lfd bot)" or "Data from bots only: a study of 4 bots (mindmeld-lfd bot): not
    evidence about people"; "Data from a study of 10 people (2 bots left out)" after ``--participants people`` of
    a study with bots."""
    found = counts(tables)
    if found is None:
        return simulated_footer(len(tables.participants), study=True)
    people = found["people"] if found["analysed"] != "bots" else 0
    bots = found["bots"] if found["analysed"] != "people" else 0
    if people and bots:
        return f"Data from a study of {_people(people)} + {_bots(bots)}, pooled (bots: mindmeld-lfd bot)"
    if bots:
        return f"Data from bots only: a study of {_bots(bots)} (mindmeld-lfd bot): {NOT_PEOPLE}"
    if not people:
        return "Data: a study app study with no participants yet"
    left_out = f" ({_bots(found['bots'])} left out)" if found["bots"] else ""
    return f"Data from a study of {_people(people)}{left_out}"


def simulated_footer(teachers: int, study: bool = False) -> str:
    """The figure footer of figures drawn from ``teachers`` simulated (synthetic) teachers (the demo's figures);
    ``study``: the teachers are the study's, not necessarily all in the figure (a simulated study's report)."""
    count = f"{teachers} simulated teacher{'' if teachers == 1 else 's'} ({SIMULATE})"
    return f"Data from a study of {count}" if study else f"Data: {count}"


def warn_if_mixed(run, tables) -> None:
    """A warning box at the top of a report (call it before the first section) when it pools people and bots."""
    found = counts(tables)
    if found is None or found["analysed"] != "all" or not (found["people"] and found["bots"]):
        return
    s = run.section("Warning: people and bots in one analysis")
    s.warning(
        f"This study has {_people(found['people'])} and {_bots(found['bots'])} (synthetic teachers of "
        "`mindmeld-lfd bot`), and every table, test and figure below pools them. To analyse only the people: "
        "`mindmeld-lfd report DIR --out REPORT_DIR --participants people` (the export's participants.parquet "
        "says who is which in its `synthetic` column)."
    )


def only_bots(tables, found: dict | None = None) -> bool:
    """Whether every participant ``tables``' report analyses is a bot of a people study (``mindmeld-lfd bot``):
    a study app's study with bots and no person, or ``--participants bots``. False for a simulated study.
    ``found``: :func:`counts` of ``tables`` when the caller has it."""
    found = counts(tables) if found is None else found
    if found is None:
        return False
    return found["analysed"] == "bots" or (found["analysed"] == "all" and found["bots"] > 0 and not found["people"])


def warn_if_only_bots(run, tables) -> None:
    """A warning box at the top of a report (call it before the first section) when every participant it analyses
    is a bot: a dry run of the pipeline, whose tests and questionnaire figures say nothing about people."""
    found = counts(tables)
    if not only_bots(tables, found):
        return
    n = found["bots"]
    feedback = (
        " Bots do not act on the Reciprocal feedback (a bot's style does not learn from what the robot says)."
        if tables.kind == "reciprocal"
        else ""
    )
    s = run.section("Warning: bots only, no evidence about people")
    s.warning(
        f"Every participant analysed here is a bot: {_bots(n)} (synthetic teachers of `mindmeld-lfd bot`), so this "
        f"report is a dry run of the pipeline, not a study of people.{feedback} Bots answer every questionnaire, "
        "the demographics form included, with seeded random draws over each item's range, so no test, questionnaire "
        "or demographic figure here is evidence about people."
    )


def warn(run, tables) -> None:
    """The report's warning boxes on who it analyses (call it before the first section): people and bots pooled
    (:func:`warn_if_mixed`), or bots only (:func:`warn_if_only_bots`); at most one of them applies."""
    warn_if_mixed(run, tables)
    warn_if_only_bots(run, tables)


def why_no_true_style(tables) -> str:
    """Why ``tables``' participants have no true style to compare the estimates with: a person has none, the study
    app does not store a bot's (the bot keeps it to itself), a simulation's ``--teacher-factory`` gave none."""
    found = counts(tables)
    if found is None:
        return "a simulated study whose --teacher-factory gave its teachers none"
    bots = "the study app does not store a bot's true style, which the bot keeps to itself"
    if only_bots(tables, found):
        return bots
    if found["analysed"] == "people" or not found["bots"]:
        return "people have none"
    return f"people have none, and {bots}"
