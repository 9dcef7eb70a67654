"""Linear SVM boundaries constrained through w*, and the signed distance epsilon to them."""

import numpy as np
import pandas as pd
import pytest

from mindmeld_lfd.errors import ConfigError, ModelError
from mindmeld_lfd.reciprocal.boundaries import StyleBoundary, style_categories
from mindmeld_lfd.reciprocal.figures import plot_semantic_space
from mindmeld_lfd.style.participants import measure_dataset


@pytest.fixture(scope="module")
def semantic(styled_coach, styled_dataset):
    return styled_coach.axes_, measure_dataset(styled_dataset)


def test_boundary_passes_through_w_star_exactly():
    rng = np.random.default_rng(0)
    star = np.array([0.7, -1.3])
    w = star + rng.normal(size=(40, 2))
    positive = (w - star) @ np.array([1.0, 2.0]) + 0.3 * rng.normal(size=40) > 0
    boundary = StyleBoundary().fit(w, positive, star)
    assert abs(boundary.signed_distance(star)) < 1e-9
    # the learned normal is the generating direction (1, 2)/sqrt(5) to within 10 degrees
    assert boundary.normal_ @ (np.array([1.0, 2.0]) / np.sqrt(5)) > np.cos(np.radians(10))
    # a point one unit along the normal is at distance one
    assert boundary.signed_distance(star + boundary.normal_) == pytest.approx(1.0, abs=1e-12)
    assert boundary.training_accuracy_ >= 0.85


def test_distance_tracks_dtw_magnitude_on_the_fixture(semantic):
    axes, measures = semantic
    for boundary in axes.boundaries.values():
        assert abs(boundary.signed_distance(axes.perfect_embedding)) < 1e-9
    assert axes.signed_spearman["over_under"] >= 0.9
    assert axes.spearman["over_under"] >= 0.8
    assert axes.signed_spearman["delay"] >= 0.8
    assert axes.boundaries["over_under"].training_accuracy_ >= 0.85


def test_categories_from_dtw_or_true_styles():
    measured = pd.DataFrame({"participant": ["a", "b"], "over_under": [0.2, -0.1], "delay": [-0.1, 0.3]})
    true = pd.DataFrame({"participant": ["a", "b"], "gain": [1.3, 0.8], "delay": [-0.1, 0.3]})
    assert style_categories(measured, "over_under").tolist() == [True, False]
    assert style_categories(true, "over_under").tolist() == [True, False]
    assert style_categories(true, "delay").tolist() == [False, True]
    with pytest.raises(ConfigError, match="no 'delay' column"):
        style_categories(measured.drop(columns="delay"), "delay")


def test_one_category_only_is_refused():
    with pytest.raises(ModelError, match="one category"):
        StyleBoundary().fit(np.zeros((3, 2)), [True, True, True], np.zeros(2))


def test_figure_one_is_written(semantic, styled_model, tmp_path):
    axes, measures = semantic
    path = plot_semantic_space(axes, styled_model.embeddings_, measures, tmp_path / "fig1.png")
    assert path.stat().st_size > 10_000
