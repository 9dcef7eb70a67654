"""Semantic boundaries through the perfect demonstrator (Reciprocal MIND MELD, Sec. III-A).

A linear SVM separates the calibration participants into two style categories
(over- vs under-correctors; delayed vs anticipatory) in the embedding space, with
the constraint that its boundary passes through ``w*``: it is fitted on
``w - w*`` with no intercept, so ``w*`` lies on it exactly. The signed distance of
an embedding to the boundary,

    epsilon(w) = n . (w - w*) / ||n||,

is positive on the side of the positive category (over-correcting, delayed), and
its size is how suboptimal the person is along that dimension (``epsilon_o/u`` of
Sec. III-B for the over/under boundary).

Labels of the categories come from the DTW style measures (:mod:`mindmeld_lfd.style`,
``over_under > 0`` = over-corrects, ``delay > 0`` = delayed) or, for synthetic people,
from their true style (``log_gain``, ``delay``); :func:`style_categories` takes either frame.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pandas as pd

from mindmeld_lfd.errors import ConfigError, ModelError
from mindmeld_lfd.teachers.population import check_seed

DIMENSIONS = ("over_under", "delay")
"""The two semantic dimensions: over/under-correction and delay/anticipation."""

_TRUE_STYLE_COLUMNS = {"over_under": "log_gain", "delay": "delay"}


class StyleBoundary:
    """A linear SVM boundary through ``w*`` (scikit-learn ``LinearSVC`` on ``w - w*``, ``fit_intercept=False``).

    ``StyleBoundary(C).fit(embeddings (n, d), positive (n,) bool, perfect_embedding (d,))`` learns
    ``normal_`` (the unit normal, pointing to the positive category), ``perfect_embedding_`` and
    ``training_accuracy_``; :meth:`signed_distance` gives ``epsilon``.
    """

    def __init__(self, C: float = 1.0, class_weight: str | None = "balanced", seed: int = 0):
        if not C > 0:
            raise ConfigError(f"StyleBoundary.C must be > 0, got {C!r}")
        self.C, self.class_weight, self.seed = C, class_weight, check_seed(seed, "StyleBoundary seed")

    def fit(self, embeddings, positive, perfect_embedding) -> StyleBoundary:
        from sklearn.svm import LinearSVC

        w = np.asarray(embeddings, float)
        y = np.asarray(positive, bool)
        star = np.asarray(perfect_embedding, float).reshape(-1)
        if w.ndim != 2 or w.shape[0] != y.shape[0] or w.shape[1] != star.shape[0]:
            raise ModelError(
                f"StyleBoundary.fit: embeddings {w.shape}, labels {y.shape} and w* {star.shape} do not match; "
                f"give (n, d), (n,) and (d,)"
            )
        if y.all() or not y.any():
            raise ModelError(
                f"StyleBoundary.fit: all {len(y)} participants fall in one category; a boundary needs people "
                f"on both sides"
            )
        svm = LinearSVC(
            C=self.C, fit_intercept=False, class_weight=self.class_weight, random_state=self.seed, max_iter=100_000
        )
        svm.fit(w - star, y.astype(int))
        coef = svm.coef_.reshape(-1).astype(float)
        norm = float(np.linalg.norm(coef))
        if norm == 0:
            raise ModelError("StyleBoundary.fit: the SVM found no direction separating the categories")
        self.normal_ = coef / norm
        self.perfect_embedding_ = star
        self.training_accuracy_ = float(np.mean((self.signed_distance(w) > 0) == y))
        return self

    @classmethod
    def from_normal(cls, normal, perfect_embedding) -> StyleBoundary:
        """A fitted boundary from a saved unit normal and ``w*`` (what :meth:`fit` learned)."""
        boundary = cls()
        normal = np.asarray(normal, float).reshape(-1)
        star = np.asarray(perfect_embedding, float).reshape(-1)
        if normal.shape != star.shape or not np.isfinite(normal).all() or not np.isfinite(star).all():
            raise ModelError(f"a boundary needs a finite normal and w* of one size, got {normal} and {star}")
        boundary.normal_ = normal / np.linalg.norm(normal)
        boundary.perfect_embedding_ = star
        return boundary

    def signed_distance(self, embeddings) -> np.ndarray:
        """``epsilon = n . (w - w*)`` for each row of ``embeddings`` ``(n, d)`` (or one ``(d,)``)."""
        if not hasattr(self, "normal_"):
            raise ModelError("this StyleBoundary is not fitted yet; call fit(embeddings, positive, w*)")
        w = np.asarray(embeddings, float)
        return (w - self.perfect_embedding_) @ self.normal_


def style_categories(styles: pd.DataFrame, dimension: str) -> pd.Series:
    """Participant -> True for the positive category (over-corrects / delayed).

    ``styles`` is a DTW style-measure frame (``participant``, ``over_under``, ``delay``) or a true-styles
    frame of synthetic people (``participant``, ``log_gain`` or ``gain``, ``delay``).
    """
    return style_values(styles, dimension) > 0


def style_values(styles: pd.DataFrame, dimension: str) -> pd.Series:
    """Participant -> the signed style value along ``dimension`` (log gain or DTW over/under; delay, s)."""
    if dimension not in DIMENSIONS:
        raise ConfigError(f"unknown style dimension {dimension!r}; use one of {DIMENSIONS}")
    frame = styles.set_index("participant") if "participant" in styles.columns else styles
    if dimension in frame.columns:
        column = dimension
    elif _TRUE_STYLE_COLUMNS[dimension] in frame.columns:
        column = _TRUE_STYLE_COLUMNS[dimension]
    elif dimension == "over_under" and "gain" in frame.columns:
        return pd.Series(np.log(frame["gain"].to_numpy(float)), index=frame.index.astype(str))
    else:
        raise ConfigError(
            f"the styles frame has no {dimension!r} column (nor {_TRUE_STYLE_COLUMNS[dimension]!r}); "
            f"give DTW measures (mindmeld-lfd style) or true styles"
        )
    values = frame[column].astype(float)
    values.index = values.index.astype(str)
    return values


@dataclass(frozen=True)
class SemanticAxes:
    """Both boundaries through ``w*`` and how well each distance tracks the style it stands for."""

    perfect_embedding: np.ndarray
    boundaries: dict[str, StyleBoundary]
    spearman: dict[str, float]
    """Spearman(|epsilon|, |style value|) per dimension: distance against magnitude (the paper's rho = .84)."""
    signed_spearman: dict[str, float]
    """Spearman(epsilon, style value) per dimension (sign included)."""

    def epsilon(self, embeddings, dimension: str) -> np.ndarray:
        """Signed distances of ``embeddings`` to the boundary of ``dimension``."""
        if dimension not in self.boundaries:
            raise ConfigError(f"no boundary for {dimension!r}; fitted: {sorted(self.boundaries)}")
        return self.boundaries[dimension].signed_distance(embeddings)


def fit_semantic_axes(
    embeddings: dict[str, np.ndarray], styles: pd.DataFrame, perfect_embedding, C: float = 1.0, seed: int = 0
) -> SemanticAxes:
    """Fit both boundaries through ``w*`` on the participants of ``embeddings`` found in ``styles``."""
    from scipy.stats import spearmanr

    boundaries, spearman, signed = {}, {}, {}
    for dimension in DIMENSIONS:
        values = style_values(styles, dimension)
        names = [p for p in embeddings if p in values.index and np.isfinite(values[p])]
        if len(names) < 3:
            raise ModelError(
                f"only {len(names)} participant(s) have both an embedding and a {dimension!r} style value; need 3+"
            )
        w = np.stack([np.asarray(embeddings[p], float) for p in names])
        v = values.loc[names].to_numpy(float)
        boundary = StyleBoundary(C=C, seed=seed).fit(w, v > 0, perfect_embedding)
        eps = boundary.signed_distance(w)
        boundaries[dimension] = boundary
        spearman[dimension] = float(spearmanr(np.abs(eps), np.abs(v))[0])
        signed[dimension] = float(spearmanr(eps, v)[0])
    return SemanticAxes(np.asarray(perfect_embedding, float), boundaries, spearman, signed)
