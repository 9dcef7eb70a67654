"""What every study report shares (the MIND MELD study's, the Reciprocal study's, the calibration study's): the run
that collects a report's sections, tests, figures and what could not run (:class:`ReportRun`), and the Study
section's demographics table (:func:`demographics_table`)."""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pandas as pd

from mindmeld_lfd.analysis.render import Section, number, test_records
from mindmeld_lfd.analysis.results import not_run_reason
from mindmeld_lfd.errors import AnalysisError

LIBRARY_REFUSALS = (AnalysisError, ValueError, ZeroDivisionError, FloatingPointError, np.linalg.LinAlgError)
"""What a library raises on data it cannot fit (a singular matrix, a constant column): reported, not raised."""


class ReportRun:
    """Collects sections, the JSON test records and the figures of one report.

    ``skipped`` is the one list of what could not run, with the reason: a computation that raised
    (:meth:`attempt`), a row of a result frame whose note says ``could not run:`` (:meth:`record`) and what
    a section adds by hand. The report's last section, ``could_not_run`` of the JSON and the command's count
    on stderr are all this list. ``footer``: the line every figure of the report carries under it, whose data it
    shows (``participant_kinds.figure_footer``); a figure's ``draw`` passes it to its figure function, and the
    report writes it under its title (``render.to_markdown``'s ``data``) and as its summary's ``data``."""

    def __init__(self, out: Path, command: str, footer: str | None = None) -> None:
        self.out = out
        self.command = command
        self.footer = footer
        self.sections: list[Section] = []
        self.tests: list[dict] = []
        self.frames: dict[str, pd.DataFrame] = {}
        self.skipped: list[str] = []
        self.failures: dict[str, Exception] = {}

    def section(self, title: str) -> Section:
        self.sections.append(Section(title))
        return self.sections[-1]

    def skip(self, section: Section, message: str) -> None:
        """A "could not run" box in ``section`` that is also an entry of :attr:`skipped` (the same text)."""
        section.skip(message)
        self.skipped.append(message)

    def attempt(self, section: Section, what: str, compute):
        """``compute()``, or a "could not run" note in ``section`` naming ``what`` and the reason."""
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                return compute()
        except LIBRARY_REFUSALS as exc:
            message = f"{what}: {' '.join(str(exc).split()) or type(exc).__name__}"
            self.skip(section, message)
            self.failures[what] = exc
            return None

    def record(self, section: Section, key: str, frame: pd.DataFrame | None) -> None:
        """A result frame as the section's table and the JSON's tests; each row that could not run is listed."""
        if frame is None:
            return
        section.tests(frame)
        self.frames[key] = frame
        self.tests += test_records(key, frame)
        for r in frame.itertuples(index=False):
            if (reason := not_run_reason(r.note)) is not None:
                self.skipped.append(f"{r.test}: {r.groups}: {reason}")

    def figure(self, section: Section, name: str, caption: str, draw) -> None:
        """``draw(path)`` writes ``figures/NAME.png`` (stamped with :attr:`footer`), shown in ``section`` with
        ``caption``; a refusal is a "could not run" note instead."""
        path = self.out / "figures" / f"{name}.png"
        made = self.attempt(section, f"figure {name}", lambda: draw(path))
        if made is not None:
            section.figure(path, f"{caption} Made by: {self.command}")


def demographics_table(s: Section, found: dict, stored_surveys: bool = True) -> None:
    """The Study section's demographics (the study app's form: age, gender), or a line saying there are none."""
    if not found["n"]:
        if not stored_surveys:
            return  # a simulated study: no person, no form
        s.text("Demographics: none stored (the study app asks each person's age and gender before the study).")
        return
    age = found["age"]
    rows = [["participants who answered", found["n"]]]
    if age is None:
        rows.append(["age", "not answered"])
    else:
        sd = f" ({number(age['sd'], 3)})" if age["sd"] is not None else ""
        rows += [[f"age, M (SD), n = {age['n']}", f"{number(age['mean'], 3)}{sd}"],
                 ["age, range", f"{number(age['min'])}-{number(age['max'])}"]]  # fmt: skip
    rows += [[f"gender: {gender}", count] for gender, count in found["gender"].items()]
    s.text("Demographics (the study app's form):")
    s.table(("demographics", "value"), rows)
