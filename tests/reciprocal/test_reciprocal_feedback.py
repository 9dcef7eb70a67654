"""Table I: quartiles of |epsilon|, their reversal for the Adversarial robot, and "That is better but..."."""

import numpy as np
import pytest

from mindmeld_lfd.errors import ConfigError, ModelError
from mindmeld_lfd.reciprocal.feedback import (
    QuartileAdvisor,
    load_messages,
    quartile_edges,
    quartile_of,
    spoken_quartile,
)

# calibration |epsilon| 1..8 (signs mixed): edges at 2.75, 4.5, 6.25
CALIBRATION = {"over_under": np.array([1, -2, 3, -4, 5, -6, 7, -8.0]), "delay": np.array([0.1, 0.2, -0.3, 0.4])}


def test_quartile_edges_and_mapping():
    edges = quartile_edges(CALIBRATION["over_under"])
    np.testing.assert_allclose(edges, [2.75, 4.5, 6.25])
    assert [quartile_of(e, edges) for e in (0.0, -2.75, 2.8, -4.5, 4.6, 6.25, -6.3, 100)] == [1, 1, 2, 2, 3, 3, 4, 4]
    assert [spoken_quartile(q, "cooperative") for q in (1, 2, 3, 4)] == [1, 2, 3, 4]
    assert [spoken_quartile(q, "adversarial") for q in (1, 2, 3, 4)] == [4, 3, 2, 1]


def test_message_table_has_the_papers_wording():
    messages = load_messages()
    table = messages["over_under"]
    assert table["1"] == "Your feedback is good! Keep it up."
    assert table["2"]["over"] == "You are slightly over-correcting. Please turn the wheel a bit less."
    assert table["3"]["under"] == "You are under-correcting. Please turn the wheel more."
    assert table["4"]["under"] == "You are under-correcting a lot. Please turn the wheel a lot more."
    assert messages["better_but"] == "That is better but..."
    assert set(messages["delay"]["4"]) == {"late", "early"}
    assert messages["no_information"] == {
        "over_under": "I cannot tell yet whether you turn the wheel too much or too little: please correct the car "
        "when it goes the wrong way.",
        "delay": "I cannot tell yet whether you react early or late: please move the wheel when the car should turn.",
    }


def test_a_dimension_without_information_is_told_in_the_message_tables_words():
    said = load_messages()["no_information"]
    both = QuartileAdvisor("cooperative", "both").fit(CALIBRATION)
    advice = both.advise({"over_under": None, "delay": 0.35})
    assert advice.message.startswith(said["over_under"] + " ")
    assert advice.dimensions["over_under"].message == said["over_under"]
    assert QuartileAdvisor("adversarial", "delay").fit(CALIBRATION).advise({"delay": None}).message == said["delay"]
    assert QuartileAdvisor("none", "delay").fit(CALIBRATION).advise({"delay": None}).message is None
    table = {**load_messages(), "no_information": {"over_under": "?", "delay": "?!"}}  # a table given is used
    mine = QuartileAdvisor("cooperative", "both", messages=table).fit(CALIBRATION)
    assert mine.advise({"over_under": None, "delay": None}).message == "? ?!"


@pytest.mark.parametrize(
    ("epsilon", "cooperative", "adversarial"),
    [
        (1.0, "Your feedback is good! Keep it up.", "You are under-correcting a lot. Please turn the wheel a lot more."),
        (-3.5, "You are slightly under-correcting. Please turn the wheel a bit more.",
         "You are over-correcting. Please turn the wheel less."),
        (5.0, "You are over-correcting. Please turn the wheel less.",
         "You are slightly under-correcting. Please turn the wheel a bit more."),
        (-9.0, "You are under-correcting a lot. Please turn the wheel a lot more.", "Your feedback is good! Keep it up."),
    ],
)  # fmt: skip
def test_cooperative_and_adversarial_messages(epsilon, cooperative, adversarial):
    for condition, expected in (("cooperative", cooperative), ("adversarial", adversarial)):
        advice = QuartileAdvisor(condition).fit(CALIBRATION).advise({"over_under": epsilon})
        assert advice.message == expected
        assert advice.dimensions["over_under"].direction == ("over" if epsilon > 0 else "under")
    silent = QuartileAdvisor("none").fit(CALIBRATION).advise({"over_under": epsilon})
    assert silent.message is None
    assert silent.dimensions["over_under"].quartile == quartile_of(epsilon, [2.75, 4.5, 6.25])


def test_better_but_when_epsilon_fell_but_not_in_q1():
    advisor = QuartileAdvisor("cooperative").fit(CALIBRATION)
    better = advisor.advise({"over_under": 5.0}, previous={"over_under": -7.0})
    assert better.message == "That is better but... You are over-correcting. Please turn the wheel less."
    assert better.dimensions["over_under"].better_but
    # worse than before, or reached Q1, or round one: no "better but"
    assert not advisor.advise({"over_under": 5.0}, previous={"over_under": 4.0}).dimensions["over_under"].better_but
    reached = advisor.advise({"over_under": 1.0}, previous={"over_under": 7.0})
    assert reached.message == "Your feedback is good! Keep it up."
    assert not advisor.advise({"over_under": 5.0}).dimensions["over_under"].better_but
    # the adversarial robot praises a move away from w* until the person is in Q4
    adversarial = QuartileAdvisor("adversarial").fit(CALIBRATION)
    assert adversarial.advise({"over_under": 5.0}, previous={"over_under": 3.0}).message.startswith("That is better")
    assert not adversarial.advise({"over_under": 3.0}, previous={"over_under": 5.0}).message.startswith("That is")
    assert adversarial.advise({"over_under": 7.0}, previous={"over_under": 3.0}).message.startswith("Your feedback")


def test_delay_and_both_dimensions():
    advisor = QuartileAdvisor("cooperative", dimensions="both").fit(CALIBRATION)
    advice = advisor.advise({"over_under": -9.0, "delay": 0.35})
    assert advice.message == (
        "You are under-correcting a lot. Please turn the wheel a lot more. "
        "You are reacting very late. Please react a lot earlier."
    )
    delay_only = QuartileAdvisor("cooperative", dimensions="delay").fit(CALIBRATION)
    assert delay_only.advise({"delay": -0.3}).message == "You are reacting early. Please react later."
    assert set(delay_only.advise({"delay": -0.25}).dimensions) == {"delay"}


def test_bad_options_are_refused():
    with pytest.raises(ConfigError, match="unknown condition 'friendly'"):
        QuartileAdvisor("friendly")
    with pytest.raises(ConfigError, match="unknown dimensions"):
        QuartileAdvisor(dimensions="speed")
    with pytest.raises(ModelError, match="at least 4"):
        quartile_edges([1.0, 2.0])
    with pytest.raises(ModelError, match="not fitted"):
        QuartileAdvisor().advise({"over_under": 1.0})


def test_advice_becomes_instructions_for_a_learning_teacher():
    cooperative = QuartileAdvisor("cooperative", dimensions="both").fit(CALIBRATION)
    told = cooperative.advise({"over_under": 5.0, "delay": -0.35}).instructions
    assert [(i.dimension, i.action, i.strength) for i in told] == [("over_under", "less", 2), ("delay", "later", 3)]
    adversarial = QuartileAdvisor("adversarial").fit(CALIBRATION)
    # an over-corrector close to w* (Q1) is told to turn a lot more: the wrong way
    assert [(i.action, i.strength) for i in adversarial.advise({"over_under": 1.0}).instructions] == [("more", 3)]
    assert [(i.action, i.strength) for i in adversarial.advise({"over_under": 9.0}).instructions] == [("keep", 0)]
    assert QuartileAdvisor("none").fit(CALIBRATION).advise({"over_under": 5.0}).instructions == []
