"""How well a MIND MELD embedding space reflects style (MIND MELD Sec. VI, embedding semantics).

The best linear projection of ``w`` onto each true style parameter (or DTW style
measure), fitted with k-fold cross-validation over participants, and the Spearman
correlation of the cross-validated prediction with the truth.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd


def cross_validated_projection(embeddings: np.ndarray, target: np.ndarray, folds: int = 5, seed: int = 0) -> np.ndarray:
    """Predictions of ``target`` from the best linear projection of ``embeddings`` ``(n, d)``, each made by a
    least-squares fit (with intercept, scikit-learn's ``LinearRegression``) on the other folds.

    Fold ``f`` holds the participants at positions ``f, f + folds, ...`` of a seeded permutation (at least 2
    folds, at most ``n``).
    """
    from sklearn.linear_model import LinearRegression
    from sklearn.model_selection import PredefinedSplit, cross_val_predict

    embeddings = np.asarray(embeddings, float)
    target = np.asarray(target, float)
    n = len(target)
    folds = max(2, min(folds, n))
    order = np.random.default_rng(seed).permutation(n)
    fold_of = np.empty(n, dtype=int)
    fold_of[order] = np.arange(n) % folds
    return cross_val_predict(LinearRegression(), embeddings, target, cv=PredefinedSplit(fold_of))


def styles_by_participant(styles: pd.DataFrame) -> pd.DataFrame:
    """A copy of a styles frame indexed by participant name (str), with ``log_gain`` added when only
    ``gain`` is there."""
    styles = (styles.set_index("participant") if "participant" in styles.columns else styles).copy()
    styles.index = styles.index.astype(str)
    if "log_gain" not in styles.columns and "gain" in styles.columns:
        styles["log_gain"] = np.log(styles["gain"].clip(lower=1e-12))
    return styles


def style_correlation(
    embeddings: dict[str, np.ndarray], styles: pd.DataFrame, columns=None, folds: int = 5, seed: int = 0
) -> pd.DataFrame:
    """Spearman (and Pearson) correlation between each style parameter and its cross-validated linear
    projection of the embedding; one row per style column (tidy frame)."""
    from scipy.stats import pearsonr, spearmanr

    styles = styles_by_participant(styles)
    names = [p for p in embeddings if p in styles.index]
    if columns is None:
        columns = [c for c in styles.columns if pd.api.types.is_numeric_dtype(styles[c])]
    rows = []
    if len(names) < 4:
        return pd.DataFrame(columns=["style", "spearman", "spearman_p", "pearson", "n"])
    w = np.stack([np.asarray(embeddings[p], float) for p in names])
    for column in columns:
        target = styles.loc[names, column].to_numpy(float)
        if np.nanstd(target) == 0 or np.isnan(target).any():
            continue
        predicted = cross_validated_projection(w, target, folds, seed)
        rho, p_value = spearmanr(predicted, target)
        rows.append(
            {
                "style": column,
                "spearman": float(rho),
                "spearman_p": float(p_value),
                "pearson": float(pearsonr(predicted, target)[0]),
                "n": len(names),
            }
        )
    return pd.DataFrame(rows, columns=["style", "spearman", "spearman_p", "pearson", "n"])


def semantic_targets(dataset, names: list[str]) -> np.ndarray:
    """``(len(names), 2)`` targets of the semantic loss: each person's DTW over/under and delay
    (:func:`mindmeld_lfd.style.participants.measure_dataset`), standardized per column over these people; NaN where
    a person has no measure."""
    from mindmeld_lfd.style.participants import measure_dataset

    measured = measure_dataset(dataset).set_index("participant").reindex(names)
    values = measured[["over_under", "delay"]].to_numpy(float)
    mean, sd = np.nanmean(values, 0), np.nanstd(values, 0)
    return (values - mean) / np.where(sd > 0, sd, 1.0)


def find_styles(data_path) -> pd.DataFrame | None:
    """The ground-truth styles kept beside a dataset: ``styles.parquet`` in its folder, else the one
    ``*styles.parquet`` there; None if there is none."""
    folder = Path(data_path).parent
    candidates = (
        [folder / "styles.parquet"] if (folder / "styles.parquet").exists() else sorted(folder.glob("*styles.parquet"))
    )
    if len(candidates) != 1:
        return None
    return pd.read_parquet(candidates[0])
