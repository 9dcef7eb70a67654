"""Every figure a report writes says under it whose data it shows: simulated teachers, people, bots, or both pooled
(``participant_kinds.figure_footer``, stamped by ``figures.save_figure``), so a PNG copied out of the report still
says that a bots-only study's figures are no evidence about people."""

from __future__ import annotations

import json
import warnings

import pytest
from synthetic_store import reciprocal_tables, write_calibration_study, write_study

import mindmeld_lfd.figures as plumbing
from mindmeld_lfd.analysis import participant_kinds, reciprocal_report
from mindmeld_lfd.analysis.report import write_report
from mindmeld_lfd.analysis.study import from_store
from mindmeld_lfd.store import StudyStore

SIMULATED_9 = "Data from a study of 9 simulated teachers (synthetic; mindmeld-lfd simulate)"
BOTS_7 = "Data from bots only: a study of 7 bots (mindmeld-lfd bot): not evidence about people"


@pytest.fixture
def stamped(monkeypatch):
    """(footer text, the figure's texts after stamping) of every figure stamped while the test runs."""
    kept = []

    def stamp(figure, text):
        artist = real(figure, text)
        kept.append((text, [t.get_text() for t in figure.texts]))
        return artist

    real = plumbing.stamp_footer
    monkeypatch.setattr(plumbing, "stamp_footer", stamp)
    return kept


def _mindmeld_tables(path, bots, people_study=True):
    write_study(path, n_test=4, iterations=2, tasks=1, bots=bots, people_study=people_study).close()
    with StudyStore.open(path) as store:
        return from_store(store)


def _reciprocal(people: int, linked: bool = True):
    """9 participants, ``people`` of them people, 2 rounds each; ``linked``: a study app's (link events), else a
    simulation's."""
    names = [f"p{i:03d}" for i in range(1, 10)]
    events = [(p, "participant_link", "{}") for p in names] if linked else []
    events += [(p, "reciprocal_round", json.dumps({"round": k, "epsilon_over_under": 0.5 - 0.1 * k * (i % 3) + 0.01 * i,
                                                   "dtw_over_under": 0.1 * k + 0.01 * i, "true_log_gain": None}))
               for i, p in enumerate(names) for k in (1, 2)]  # fmt: skip
    conditions = ("cooperative", "adversarial", "no_feedback")
    participants = {"participant": names, "condition_order": [conditions[i % 3] for i in range(9)],
                    "synthetic": [i >= people for i in range(9)]}  # fmt: skip
    return reciprocal_tables(participants, events)


def test_the_footer_says_whose_data_for_each_kind_of_participants(tmp_path):
    assert participant_kinds.figure_footer(_reciprocal(0, linked=False)) == SIMULATED_9
    assert participant_kinds.figure_footer(_reciprocal(9)) == "Data from a study of 9 people"
    assert participant_kinds.figure_footer(_reciprocal(0)) == BOTS_7.replace("7", "9")
    mixed = _reciprocal(8)
    assert (
        participant_kinds.figure_footer(mixed)
        == "Data from a study of 8 people + 1 bot, pooled (bots: mindmeld-lfd bot)"
    )
    people = participant_kinds.select_participants(mixed, "people")
    assert participant_kinds.figure_footer(people) == "Data from a study of 8 people (1 bot left out)"
    bots = participant_kinds.select_participants(mixed, "bots")
    assert participant_kinds.figure_footer(bots) == BOTS_7.replace("7 bots", "1 bot")


def test_the_stamp_is_a_line_below_the_axes_which_keep_their_size():
    plt = plumbing.pyplot()
    figure, ax = plt.subplots(figsize=(6, 4))
    figure.suptitle("title")
    figure.tight_layout()
    before = ax.get_position().bounds
    text = plumbing.stamp_footer(figure, "Data: 3 people")
    after = ax.get_position().bounds
    assert figure.get_figheight() == pytest.approx(4 + plumbing.FOOTER_INCHES)
    assert after[3] * 4.25 == pytest.approx(before[3] * 4)  # the axes' height in inches
    assert after[1] * 4.25 == pytest.approx(before[1] * 4 + 0.25)  # lifted by the footer, nothing else
    assert text.get_text() == "Data: 3 people" and text.get_position()[1] * 4.25 == pytest.approx(0.125)
    assert figure.texts[0].get_position()[1] * 4.25 == pytest.approx(0.98 * 4 + 0.25)  # the suptitle moves up too
    plt.close(figure)


def _written(out) -> list[str]:
    return sorted(p.name for p in (out / "figures").glob("*.png"))


def test_every_mindmeld_study_figure_is_stamped_per_kind(tmp_path, stamped):
    """A bots-only study app study and a simulated one (the footer's other kinds: the test above)."""
    everyone = tuple(f"p{i:02d}" for i in range(7))
    kinds = {
        "bots": (_mindmeld_tables(tmp_path / "bots.db", everyone), BOTS_7),
        "simulated": (_mindmeld_tables(tmp_path / "sim.db", everyone, people_study=False),
                      "Data from a study of 7 simulated teachers (synthetic; mindmeld-lfd simulate)"),
    }  # fmt: skip
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for kind, (tables, footer) in kinds.items():
            del stamped[:]
            write_report(tables, tmp_path / kind)
            names = _written(tmp_path / kind)
            assert {"fig4_goal_probability.png", "fig5_distance.png", "embedding_space.png"} <= set(names), names
            assert len(stamped) == len(names)  # every figure written, stamped
            assert all(text == footer and footer in texts for text, texts in stamped), (kind, stamped)


def test_the_reciprocal_report_s_fig2_and_fig3_are_stamped(tmp_path, stamped):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        reciprocal_report.write_reciprocal_report(_reciprocal(0), tmp_path / "bots")
        bots = stamped[:]
        del stamped[:]
        reciprocal_report.write_reciprocal_report(_reciprocal(0, linked=False), tmp_path / "simulated")
    assert _written(tmp_path / "bots") == ["fig2_epsilon_change_over_under.png", "fig3_dtw_change_over_under.png"]
    assert [text for text, _ in bots] == [BOTS_7.replace("7", "9")] * 2
    assert all(text in texts for text, texts in bots)
    assert [text for text, _ in stamped] == [SIMULATED_9] * 2


def test_the_calibration_report_s_style_plane_is_stamped(tmp_path, stamped):
    write_calibration_study(tmp_path / "study.db", study="calibration", complete=False)
    with StudyStore.open(tmp_path / "study.db") as store:
        tables = from_store(store)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        write_report(tables, tmp_path / "report")
    assert _written(tmp_path / "report") == ["style_plane.png"]
    assert stamped == [("Data from a study of 2 people + 1 bot, pooled (bots: mindmeld-lfd bot)", stamped[0][1])]
    assert stamped[0][0] in stamped[0][1]


def test_the_mindmeld_figures_of_the_demo_say_simulated(tmp_path, stamped):
    """The demo's and the benchmarks' MIND MELD figures (``meld.figures``) carry the simulated teachers' line."""
    import pandas as pd

    from mindmeld_lfd.meld.figures import plot_embedding_space, plot_improvement_by_style

    footer = participant_kinds.simulated_footer(3)
    assert footer == "Data: 3 simulated teachers (synthetic; mindmeld-lfd simulate)"
    assert participant_kinds.simulated_footer(1).startswith("Data: 1 simulated teacher (")
    styles = pd.DataFrame({"participant": ["a", "b", "c"], "tau": [0.0, 0.2, -0.1], "log_gain": [0.1, -0.2, 0.3]})
    improvement = pd.DataFrame({"participant": ["a", "b", "c"], "in_sample": [True, True, False],
                                "improvement_mae": [0.5, 0.6, 0.4]})  # fmt: skip
    plot_embedding_space({"a": [0.0, 1.0], "b": [1.0, 0.0], "c": [0.5, 0.5]}, tmp_path / "e.png", styles, footer=footer)
    plot_improvement_by_style(improvement, styles, tmp_path / "s.png", footer=footer)
    assert [text for text, _ in stamped] == [footer, footer]
    assert all(footer in texts for _, texts in stamped)
