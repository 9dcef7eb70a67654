"""Questionnaire scoring: the data file's keys, reversed items, incomplete sets, and alpha against pingouin."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pingouin as pg
import pytest

from mindmeld_lfd.analysis.questionnaires import instruments, scale_reliability, scale_scores, scored_items


def _surveys(rows) -> pd.DataFrame:
    return pd.DataFrame(
        [(p, i, item, str(v), float(v)) for p, i, item, v in rows],
        columns=["participant", "instrument", "item", "response", "value"],
    )


def test_data_file_has_the_papers_instruments_and_marks_unknown_wording():
    known = instruments()
    counts = {name: len(spec["items"]) for name, spec in known.items()}
    assert counts == {"jian_trust": 12, "nasa_tlx": 6, "godspeed": 10, "prior_experience": 16, "fluency": 3}
    assert [i["id"] for i in known["jian_trust"]["items"] if i["reversed"]] == ["t1", "t2", "t3", "t4", "t5"]
    assert (known["jian_trust"]["response"]["min"], known["jian_trust"]["response"]["max"]) == (1, 7)
    assert (known["nasa_tlx"]["response"]["min"], known["nasa_tlx"]["response"]["max"]) == (0, 100)
    assert {s: len(v["items"]) for s, v in known["godspeed"]["scales"].items()} == {"likeability": 5, "intelligence": 5}
    assert {s: len(v["items"]) for s, v in known["prior_experience"]["scales"].items()} == {
        "video_games": 8,
        "driving": 8,
    }
    # the ad hoc prior-experience wording is not known here: every item says so, none is invented
    assert all(i["placeholder"] and "PLACEHOLDER" in i["text"] for i in known["prior_experience"]["items"])
    assert not any(
        i["placeholder"] for name in ("jian_trust", "nasa_tlx", "godspeed", "fluency") for i in known[name]["items"]
    )
    assert all(spec["citation"] for spec in known.values())
    # Hoffman's fluency items: 7-point agreement, entered from the published scale and marked to be checked
    fluency = known["fluency"]
    assert (fluency["response"]["min"], fluency["response"]["max"]) == (1, 7) and "Hoffman" in fluency["citation"]
    assert fluency["scales"] == {"fluency": {"items": ["f1", "f2", "f3"], "score": "mean", "paper_alpha": None}}
    assert all("check" in i["wording"] and not i["reversed"] for i in fluency["items"])


def test_trust_score_reverses_items_one_to_five():
    answers = [("p1", "jian_trust:mindmeld", f"t{i}", 7 if i <= 5 else 6) for i in range(1, 13)]
    answers += [("p2", "jian_trust:mindmeld", f"t{i}", 2) for i in range(1, 13)]
    scores = scale_scores(_surveys(answers)).set_index("participant")
    # p1: items 1-5 answered 7 score 1 (1 + 7 - 7), items 6-12 score 6 -> (5 * 1 + 7 * 6) / 12
    assert scores.loc["p1", "score"] == pytest.approx((5 * 1 + 7 * 6) / 12, abs=1e-12)
    assert scores.loc["p2", "score"] == pytest.approx((5 * 6 + 7 * 2) / 12, abs=1e-12)
    assert scores.loc["p1", "condition"] == "mindmeld" and scores.loc["p1", "scale"] == "trust"


def test_incomplete_or_out_of_range_answers_give_no_score_and_say_why():
    answers = [("p1", "nasa_tlx:bc", item["id"], 50) for item in instruments()["nasa_tlx"]["items"][:5]]
    answers += [("p2", "nasa_tlx:bc", item["id"], 40) for item in instruments()["nasa_tlx"]["items"][:5]]
    answers += [("p2", "nasa_tlx:bc", "frustration", 140), ("p3", "nasa_tlx:bc", "nonsense", 3)]
    surveys = _surveys(answers)
    scores = scale_scores(surveys).set_index("participant")
    assert np.isnan(scores.loc["p1", "score"]) and scores.loc["p1", "answered"] == 5 and scores.loc["p1", "items"] == 6
    assert np.isnan(scores.loc["p2", "score"])
    _, problems = scored_items(surveys)
    assert any("frustration" in p and "0 to 100" in p and "p2" in p for p in problems)
    assert any("unknown item 'nonsense'" in p for p in problems)


def test_alpha_per_scale_equals_pingouin_on_the_reversed_items():
    rng = np.random.default_rng(3)
    answers, matrix = [], []
    for p in range(12):
        level = rng.uniform(1, 7)
        row = {}
        for i in range(1, 13):
            scored = float(np.clip(round(level + rng.normal(0, 0.8)), 1, 7))
            raw = 8 - scored if i <= 5 else scored  # a trusting person disagrees with the negative items
            answers.append((f"p{p:02d}", "jian_trust:dagger", f"t{i}", raw))
            row[f"t{i}"] = scored
        matrix.append(row)
    reliability = scale_reliability(_surveys(answers)).set_index("groups")
    alpha, ci = pg.cronbach_alpha(pd.DataFrame(matrix))
    assert reliability.loc["jian_trust/trust", "statistic"] == pytest.approx(alpha, abs=1e-12)
    assert (reliability.loc["jian_trust/trust", "ci_low"], reliability.loc["jian_trust/trust", "ci_high"]) == tuple(ci)
    assert alpha > 0.9  # reversed items scored back: a consistent scale
    unreversed = pd.DataFrame(matrix)
    unreversed[[f"t{i}" for i in range(1, 6)]] = 8 - unreversed[[f"t{i}" for i in range(1, 6)]]
    assert pg.cronbach_alpha(unreversed)[0] < alpha - 0.5  # had the key not been applied, alpha would collapse


def test_fluency_round_scores_are_the_item_means():
    answers = [("p1", "fluency:round1", "f1", 2), ("p1", "fluency:round1", "f2", 3), ("p1", "fluency:round1", "f3", 7)]
    answers += [("p1", "fluency:round4", f"f{i}", 6) for i in (1, 2, 3)]
    scores = scale_scores(_surveys(answers)).set_index("condition")
    assert scores.loc["round1", "score"] == pytest.approx(4.0, abs=1e-12)
    assert scores.loc["round4", "score"] == pytest.approx(6.0, abs=1e-12)
    assert set(scores["scale"]) == {"fluency"}


def test_too_few_participants_for_a_subjective_row_reach_table_one_with_their_counts():
    from mindmeld_lfd.analysis.paper import table_one
    from mindmeld_lfd.analysis.questionnaires import subjective_comparisons
    from mindmeld_lfd.analysis.repeated import TooFewParticipants

    items = [i["id"] for i in instruments()["nasa_tlx"]["items"]]
    conditions = ("mindmeld", "dagger", "bc")
    surveys = _surveys([(p, f"nasa_tlx:{c}", item, 50) for p in ("p1", "p2") for c in conditions for item in items])
    result = subjective_comparisons(surveys, conditions)
    assert isinstance(result["workload"], TooFewParticipants)
    assert (result["workload"].have, result["workload"].need) == (2, 4)
    _, rows = table_one(None, result)
    assert next(r for r in rows if r[0] == "workload")[1:4] == ["too few participants (2; the test needs 4)"] * 3
    # no trust answers at all: the reason says so, and the cell does not claim a count
    assert "no complete jian_trust answers" in str(result["trust"])
    assert next(r for r in rows if r[0] == "trust")[1] == "could not run (see What could not run)"
