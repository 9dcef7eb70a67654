"""Scoring the MIND MELD study's questionnaires (Sec. V-D) and their reliability (Cronbach's alpha).

The instruments (Jian et al.'s trust in automation, raw NASA-TLX, Godspeed likeability and
perceived intelligence, the two prior-experience scales), their items, response ranges,
reversed items and citations live in one data file shipped with the package,
``analysis/data/questionnaires.json``. Answers come from the store's ``surveys`` frame
(``participant, instrument, item, response, value``); a questionnaire given after each
condition names the condition after a colon: ``jian_trust:mindmeld``.

A scale score is the mean of its items after reversing (``min + max - x``); a response set
with an item missing or out of range gets no score (NaN) and is counted as incomplete.

A lab supplies its own wording (the MIND MELD appendix's prior-experience items, say) in an item
file of the same format (``serve --questionnaires FILE``, ``report --questionnaires FILE``):
:func:`load_item_file` checks it field by field and puts each instrument it names in place of the
package's; the others stay. Every function here that needs the instruments takes that result as
``item_set`` (default: the package's file).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from functools import cache
from importlib import resources
from pathlib import Path

import numpy as np
import pandas as pd
import pingouin as pg

from mindmeld_lfd.analysis.results import result_frame, result_row
from mindmeld_lfd.errors import AnalysisError, ConfigError

SCORE_COLUMNS = ("participant", "instrument", "condition", "scale", "score", "answered", "items")
ITEM_FILE_FORMAT = "mindmeld-lfd questionnaires 1"
RESERVED_NAMES = ("demographics",)
"""Instrument names the study app uses for its own forms."""
_NAME = re.compile(r"^[a-z][a-z0-9_]*$")


@cache
def instruments() -> dict:
    """The instruments of the package's ``questionnaires.json`` by name (items, response range, scales, citation)."""
    text = resources.files("mindmeld_lfd.analysis").joinpath("data/questionnaires.json").read_text(encoding="utf-8")
    return check_item_file(json.loads(text), "the package's questionnaires.json")


def _known(item_set: Mapping | None) -> Mapping:
    return instruments() if item_set is None else item_set


def check_item_file(data, source: str) -> dict:
    """The ``instruments`` of an item file's parsed JSON, checked field by field; :class:`ConfigError` naming
    ``source``, the instrument, the item and the field otherwise."""

    def fail(where: str, message: str):
        raise ConfigError(f"{source}: {where}{message}")

    if not isinstance(data, dict):
        fail("", f"must be a JSON object with 'format' and 'instruments', got {type(data).__name__}")
    if data.get("format") != ITEM_FILE_FORMAT:
        fail("", f"field 'format' must be {ITEM_FILE_FORMAT!r}, got {data.get('format')!r}")
    found = data.get("instruments")
    if not isinstance(found, dict) or not found:
        fail("", "field 'instruments' must be a non-empty object: instrument name -> instrument")
    for name, spec in found.items():
        _check_instrument(name, spec, fail)
    return found


def _check_instrument(name, spec, fail) -> None:
    at = f"instrument {name!r}: "
    if not _NAME.match(str(name)) or name in RESERVED_NAMES:
        fail(at, f"the name must be lower-case letters, digits and '_' (no ':'), not one of {list(RESERVED_NAMES)}")
    if not isinstance(spec, dict):
        fail(at, f"must be an object, got {type(spec).__name__}")
    for field in ("title",):
        if not isinstance(spec.get(field), str) or not spec[field].strip():
            fail(at, f"field {field!r} must be a non-empty string, got {spec.get(field)!r}")
    for field in ("citation", "when", "wording"):
        if field in spec and not isinstance(spec[field], str):
            fail(at, f"field {field!r} must be a string, got {spec[field]!r}")
    response = spec.get("response")
    if not isinstance(response, dict):
        fail(at, f"field 'response' must be an object with 'min' and 'max', got {response!r}")
    for field in ("min", "max"):
        value = response.get(field)
        if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
            fail(at, f"field 'response.{field}' must be a number, got {value!r}")
    if not response["min"] < response["max"]:
        fail(at, f"field 'response.min' ({response['min']}) must be below 'response.max' ({response['max']})")
    if "anchors" in response and not isinstance(response["anchors"], str):
        fail(at, f"field 'response.anchors' must be a string, got {response['anchors']!r}")
    items = spec.get("items")
    if not isinstance(items, list) or not items:
        fail(at, f"field 'items' must be a non-empty list of items, got {items!r}")
    ids = set()
    for index, item in enumerate(items):
        where = f"{at}item {index + 1}: "
        if not isinstance(item, dict):
            fail(where, f"must be an object with 'id', 'text' and 'reversed', got {item!r}")
        if not isinstance(item.get("id"), str) or not _NAME.match(item["id"]):
            fail(where, f"field 'id' must be lower-case letters, digits and '_', got {item.get('id')!r}")
        where = f"{at}item {item['id']!r}: "
        if item["id"] in ids:
            fail(where, "field 'id' is used by an earlier item of this instrument")
        ids.add(item["id"])
        if not isinstance(item.get("text"), str) or not item["text"].strip():
            fail(where, f"field 'text' must be a non-empty string, got {item.get('text')!r}")
        for field, required in (("reversed", True), ("placeholder", False)):
            if (required or field in item) and not isinstance(item.get(field), bool):
                fail(where, f"field {field!r} must be true or false, got {item.get(field)!r}")
        if "wording" in item and not isinstance(item["wording"], str):
            fail(where, f"field 'wording' must be a string, got {item['wording']!r}")
    scales = spec.get("scales")
    if not isinstance(scales, dict) or not scales:
        fail(at, f"field 'scales' must be a non-empty object: scale name -> {{'items': [...]}}, got {scales!r}")
    for scale, body in scales.items():
        where = f"{at}scale {scale!r}: "
        members = body.get("items") if isinstance(body, dict) else None
        if not isinstance(members, list) or not members:
            fail(where, f"field 'items' must be a non-empty list of item ids, got {members!r}")
        unknown = [m for m in members if m not in ids]
        if unknown:
            fail(where, f"field 'items' names {unknown}, which are not items of the instrument ({sorted(ids)})")
        if len(set(members)) != len(members):
            fail(where, "field 'items' names an item twice")
        alpha = body.get("paper_alpha")
        if alpha is not None and (isinstance(alpha, bool) or not isinstance(alpha, (int, float))):
            fail(where, f"field 'paper_alpha' must be a number or null, got {alpha!r}")


def load_item_file(path) -> dict:
    """The package's instruments with those of the item file ``path`` in their place (checked field by field)."""
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise ConfigError(f"--questionnaires {path}: no such file") from None
    except (OSError, UnicodeDecodeError) as error:
        raise ConfigError(f"--questionnaires {path}: cannot be read ({error})") from None
    try:
        data = json.loads(text)
    except json.JSONDecodeError as error:
        raise ConfigError(f"{path}: not JSON ({error.msg} at line {error.lineno}, column {error.colno})") from None
    return {**instruments(), **check_item_file(data, str(path))}


def placeholder_items(item_set: Mapping | None, names) -> dict[str, int]:
    """Instrument -> how many of its items are placeholders (no verified wording), for the instruments ``names``
    that have any."""
    known = _known(item_set)
    counts = {name: sum(bool(i.get("placeholder")) for i in known[name]["items"]) for name in names if name in known}
    return {name: n for name, n in counts.items() if n}


def split_instrument(name: str) -> tuple[str, str | None]:
    """``"jian_trust:mindmeld"`` -> ``("jian_trust", "mindmeld")``; ``"nasa_tlx"`` -> ``("nasa_tlx", None)``."""
    base, _, condition = str(name).partition(":")
    return base, condition or None


def scored_items(surveys: pd.DataFrame, item_set: Mapping | None = None) -> tuple[pd.DataFrame, list[str]]:
    """The answers to known items with ``scored`` (reversed where the key says) and the problems found
    (unknown instruments or items, out-of-range or non-numeric responses: those answers are left out).
    The study app's own forms (:data:`RESERVED_NAMES`: demographics) are no instrument and not a problem:
    they are skipped here and summarised by :func:`demographics`."""
    known = _known(item_set)
    rows, problems = [], []
    for answer in surveys.itertuples(index=False):
        base, condition = split_instrument(answer.instrument)
        if base in RESERVED_NAMES:  # the study app's own forms (demographics): not a scored instrument
            continue
        spec = known.get(base)
        if spec is None:
            problems.append(f"unknown instrument {answer.instrument!r} (participant {answer.participant})")
            continue
        item = next((i for i in spec["items"] if i["id"] == answer.item), None)
        if item is None:
            problems.append(f"{answer.instrument}: unknown item {answer.item!r} (participant {answer.participant})")
            continue
        low, high = spec["response"]["min"], spec["response"]["max"]
        value = answer.value
        if value is None or not np.isfinite(value) or not low <= value <= high:
            problems.append(
                f"{answer.instrument}/{answer.item}: response {answer.response!r} of participant {answer.participant} "
                f"is not a number from {low} to {high}; left out"
            )
            continue
        scored = low + high - value if item["reversed"] else value
        rows.append((answer.participant, base, condition, answer.item, float(value), float(scored)))
    frame = pd.DataFrame(rows, columns=["participant", "instrument", "condition", "item", "value", "scored"])
    return frame, problems


DEMOGRAPHICS = RESERVED_NAMES[0]
"""The study app's demographics form (``study/surveys.py``): items ``age`` (whole years, 18-99) and ``gender``
(one of its choices, stored as text)."""


def demographics(surveys: pd.DataFrame) -> dict:
    """What the stored demographics answers say: ``{"n": participants who answered, "age": {"n", "mean", "sd",
    "min", "max"}, "gender": {answer: count}}`` (``age`` None when nobody gave a numeric age; ``sd`` None for one).

    Each participant counts once (their last answer to an item); the genders are whatever text was stored,
    sorted by count, then name."""
    if surveys.empty:
        return {"n": 0, "age": None, "gender": {}}
    rows = surveys[[split_instrument(name)[0] == DEMOGRAPHICS for name in surveys["instrument"]]]
    rows = rows.drop_duplicates(["participant", "item"], keep="last")
    ages = pd.to_numeric(rows.loc[rows["item"] == "age", "response"], errors="coerce").dropna().astype(float)
    age = None
    if len(ages):
        age = {"n": int(len(ages)), "mean": float(ages.mean()), "sd": float(ages.std(ddof=1)) if len(ages) > 1 else None,
               "min": float(ages.min()), "max": float(ages.max())}  # fmt: skip
    genders = rows.loc[rows["item"] == "gender", "response"].astype(str).value_counts()
    gender = dict(sorted(((str(g), int(n)) for g, n in genders.items()), key=lambda e: (-e[1], e[0])))
    return {"n": int(rows["participant"].nunique()), "age": age, "gender": gender}


def scale_scores(surveys: pd.DataFrame, item_set: Mapping | None = None) -> pd.DataFrame:
    """One row per (participant, instrument, condition, scale): mean of the scored items, NaN if incomplete."""
    known = _known(item_set)
    items, _ = scored_items(surveys, known)
    rows = []
    for (participant, base, condition), answers in items.groupby(
        ["participant", "instrument", "condition"], dropna=False, sort=True
    ):
        by_item = dict(zip(answers["item"], answers["scored"]))
        for scale, spec in known[base]["scales"].items():
            values = [by_item[i] for i in spec["items"] if i in by_item]
            complete = len(values) == len(spec["items"])
            score = float(np.mean(values)) if complete else float("nan")
            condition = None if pd.isna(condition) else condition
            rows.append((participant, base, condition, scale, score, len(values), len(spec["items"])))
    return pd.DataFrame(rows, columns=list(SCORE_COLUMNS))


def item_matrix(surveys: pd.DataFrame, instrument: str, scale: str, item_set: Mapping | None = None) -> pd.DataFrame:
    """Response sets (participant, condition) x the scale's items, scored (reversed items reversed); NaN = missing."""
    items, _ = scored_items(surveys, item_set)
    spec = _known(item_set)[instrument]["scales"][scale]
    chosen = items[(items["instrument"] == instrument) & items["item"].isin(spec["items"])]
    wide = chosen.pivot_table(
        index=["participant", "condition"], columns="item", values="scored", aggfunc="first", dropna=False
    )
    return wide.reindex(columns=spec["items"])


def cronbach_alpha(items: pd.DataFrame) -> tuple[float, tuple[float, float]]:
    """Cronbach's alpha of response sets x items after listwise deletion (pingouin), with its 95 % CI."""
    complete = items.dropna()
    if len(complete) < 2 or complete.shape[1] < 2:
        raise AnalysisError(f"Cronbach's alpha needs 2 items and 2 complete response sets, got {complete.shape}")
    alpha, ci = pg.cronbach_alpha(data=items.reset_index(drop=True), nan_policy="listwise")
    return float(alpha), (float(ci[0]), float(ci[1]))


def scale_reliability(surveys: pd.DataFrame, item_set: Mapping | None = None) -> pd.DataFrame:
    """Cronbach's alpha of each scale with answers (pingouin, complete response sets), with its 95 % CI."""
    known = _known(item_set)
    items, _ = scored_items(surveys.fillna({"value": np.nan}), known)
    rows = []
    for base in sorted(items["instrument"].unique()):
        for scale, spec in known[base]["scales"].items():
            wide = item_matrix(surveys, base, scale, known)
            complete = wide.dropna()
            incomplete = len(wide) - len(complete)
            note = f"{incomplete} incomplete response set(s) left out" if incomplete else ""
            paper = spec.get("paper_alpha")
            note = "; ".join(filter(None, [note, f"paper alpha {paper}" if paper is not None else ""]))
            if len(complete) < 2 or len(spec["items"]) < 2:
                rows.append(
                    result_row("Cronbach alpha", f"{base}/{scale}", n=len(complete),
                               note=f"could not run: needs 2 complete response sets, has {len(complete)}; {note}")
                )  # fmt: skip
                continue
            alpha, ci = cronbach_alpha(wide)
            items_note = f"{len(spec['items'])} items"  # the item count, not a df: its own text in the note
            rows.append(
                result_row("Cronbach alpha", f"{base}/{scale}", alpha, None, None, effect_size=alpha,
                           effect_size_name="alpha", ci_low=ci[0], ci_high=ci[1], n=len(complete),
                           note="; ".join(filter(None, [items_note, note])))
            )  # fmt: skip
    return result_frame(rows)


def require_surveys(surveys: pd.DataFrame) -> None:
    """:class:`AnalysisError` when the store has no questionnaire answers (a simulated study has none)."""
    if surveys.empty:
        raise AnalysisError(
            "no questionnaire answers in the store (a simulated study has none: synthetic teachers fill in no surveys)"
        )


SUBJECTIVE_SCALES = (
    ("nasa_tlx", "workload"),
    ("godspeed", "likeability"),
    ("godspeed", "intelligence"),
    ("jian_trust", "trust"),
)
"""Table I's subjective rows, in the paper's order."""


def subjective_comparisons(
    surveys: pd.DataFrame, conditions, item_set: Mapping | None = None
) -> dict[str, pd.DataFrame | AnalysisError]:
    """Table I's subjective rows: per scale, the within-subjects comparison of its score by condition
    (:func:`~mindmeld_lfd.analysis.repeated.repeated_measures`), or the :class:`AnalysisError` saying why it could
    not run (a :class:`~mindmeld_lfd.analysis.repeated.TooFewParticipants` carries how many it had and needs)."""
    from mindmeld_lfd.analysis.repeated import repeated_measures

    scores = scale_scores(surveys, item_set)
    out: dict[str, pd.DataFrame | AnalysisError] = {}
    for base, scale in SUBJECTIVE_SCALES:
        rows = scores[
            (scores["instrument"] == base) & (scores["scale"] == scale) & scores["condition"].isin(conditions)
        ]
        incomplete = int(rows["score"].isna().sum())
        rows = rows.dropna(subset=["score"])
        try:
            if rows.empty:
                raise AnalysisError(f"no complete {base} answers given after a condition ({base}:CONDITION)")
            frame = repeated_measures(rows, "score", "condition", "participant", list(conditions), what=scale)
            if incomplete:
                extra = f"{incomplete} incomplete response set(s) left out"
                frame["note"] = [f"{note}; {extra}" if note else extra for note in frame["note"]]
            out[scale] = frame
        except AnalysisError as exc:
            if incomplete:
                exc.args = (f"{exc} ({incomplete} incomplete response set(s))",)
            out[scale] = exc
    return out
