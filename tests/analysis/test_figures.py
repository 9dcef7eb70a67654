"""The figures' axes: iterations are whole numbers even when a study ran one of them."""

from __future__ import annotations

import pandas as pd
import pytest

from mindmeld_lfd.analysis import figures
from mindmeld_lfd.analysis.distance import distance_per_iteration
from mindmeld_lfd.analysis.survival import goal_curves


@pytest.fixture
def drawn(monkeypatch):
    """The figures a drawing function saves, kept open for the test to read."""
    kept = []
    monkeypatch.setattr(figures, "save_figure", lambda figure, path, **_: kept.append(figure) or path)
    yield kept
    figures.pyplot().close("all")


def _one_iteration() -> pd.DataFrame:
    rows = [(f"p{i}", c, 1, False, 30.0 + i) for i in (1, 2) for c in ("mindmeld", "dagger", "bc")]
    return pd.DataFrame(rows, columns=["participant", "condition", "iteration", "goal_reached", "final_distance"])


def test_fig4_and_fig5_of_a_one_iteration_study_tick_whole_iterations(drawn, tmp_path):
    trials = _one_iteration()
    figures.goal_probability_figure(goal_curves(trials), tmp_path / "fig4.png")
    figures.distance_figure(distance_per_iteration(trials), tmp_path / "fig5.png")
    fig4, fig5 = drawn
    for ax in [*fig4.axes, *fig5.axes]:
        low, high = ax.get_xlim()
        ticks = [t for t in ax.get_xticks() if low <= t <= high]
        assert ticks and all(float(t).is_integer() for t in ticks), ticks  # was 0.0, 0.2, ... 1.0
    assert [t for t in fig4.axes[0].get_xticks() if 0 <= t <= 1] == [0, 1]


def _with_oracle() -> tuple[pd.DataFrame, pd.DataFrame]:
    """Three conditions and oracle-DAgger over 3 iterations: 2 participants; the oracle reaches the goal at once."""
    rows = [(f"p{i}", c, it, c == "mindmeld" and it == 3, 10.0 - it + i) for i in (1, 2)
            for c in ("mindmeld", "dagger", "bc") for it in (1, 2, 3)]  # fmt: skip
    oracle = [(f"p{i}", "oracle", it, True, 0.5 * it + 0.1 * i) for i in (1, 2) for it in (1, 2, 3)]
    columns = ["participant", "condition", "iteration", "goal_reached", "final_distance"]
    return pd.DataFrame(rows, columns=columns), pd.DataFrame(oracle, columns=columns)


def _lines(figure, label: str) -> list:
    return [line for ax in figure.axes for line in ax.get_lines() if line.get_label() == label]


def test_fig4_and_fig5_draw_oracle_dagger_as_a_grey_dashed_upper_bound(drawn, tmp_path):
    from matplotlib.colors import to_rgba

    trials, oracle = _with_oracle()
    reference = goal_curves(oracle, wanted=("oracle",))
    figures.goal_probability_figure(goal_curves(trials), tmp_path / "fig4.png", reference=reference)
    figures.distance_figure(
        distance_per_iteration(trials), tmp_path / "fig5.png", reference=distance_per_iteration(oracle)
    )
    fig4, fig5 = drawn
    upper = _lines(fig4, "oracle-DAgger (upper bound)")
    assert len(upper) == 4  # one per panel, k = 1..4
    for k, line in enumerate(upper, start=1):
        assert line.get_linestyle() == "--" and to_rgba(line.get_color()) == to_rgba("grey")
        expected = reference[reference["k"] == k]["probability"].to_numpy()
        assert list(line.get_ydata()) == list(expected)
    # every oracle agent reached the goal at iteration 1, 2, 3: P(k times) jumps to 1 at iteration k
    for k in (1, 3):
        assert list(upper[k - 1].get_xdata()) == [0, k] and list(upper[k - 1].get_ydata()) == [0.0, 1.0]
    (line,) = _lines(fig5, "oracle-DAgger (upper bound)")
    assert line.get_linestyle() == "--" and to_rgba(line.get_color()) == to_rgba("grey")
    assert list(line.get_xdata()) == [1, 2, 3]
    assert list(line.get_ydata()) == pytest.approx([0.65, 1.15, 1.65])  # mean of 0.5 it + 0.1 i over i = 1, 2
    labels = [t.get_text() for t in fig4.axes[0].get_legend().get_texts()]
    assert labels == ["MIND MELD", "DAgger", "BC", "oracle-DAgger (upper bound)"]
    assert "oracle-DAgger (upper bound)" in [t.get_text() for t in fig5.axes[0].get_legend().get_texts()]


def test_fig4_and_fig5_without_oracle_dagger_draw_the_three_conditions_only(drawn, tmp_path):
    trials, _ = _with_oracle()
    figures.goal_probability_figure(goal_curves(trials), tmp_path / "fig4.png")
    figures.distance_figure(distance_per_iteration(trials), tmp_path / "fig5.png")
    for figure in drawn:
        labels = {line.get_label() for ax in figure.axes for line in ax.get_lines()}
        assert labels == {"MIND MELD", "DAgger", "BC"}
        assert {line.get_linestyle() for ax in figure.axes for line in ax.get_lines()} == {"-"}
