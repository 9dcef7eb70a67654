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
    monkeypatch.setattr(figures, "save_figure", lambda figure, path: kept.append(figure) or path)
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
