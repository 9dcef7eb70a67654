"""Figures of the MIND MELD embedding space (like MIND MELD Fig. 2): one dot per person,
colour = delay (positive = acts late), size = gain (over/under-correction)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd


def _plane(w: np.ndarray) -> tuple[np.ndarray, str, str]:
    """The embedding itself if 2-D; else its first two principal components (1-D: against zero)."""
    if w.shape[1] == 2:
        return w, "w_0", "w_1"
    if w.shape[1] == 1:
        return np.column_stack([w[:, 0], np.zeros(len(w))]), "w_0", ""
    centred = w - w.mean(0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    return centred @ vt[:2].T, "PC 1 of w", "PC 2 of w"


def plot_embedding_space(
    embeddings: dict,
    path,
    styles: pd.DataFrame | None = None,
    delay_column: str = "tau",
    gain_column: str = "gain",
    title: str = "MIND MELD embedding space",
    highlight: set | None = None,
    footer: str | None = None,
) -> Path:
    """Scatter the embeddings (participant -> w or Embedding) into ``path`` (PNG); ``footer``: whose data it shows,
    stamped under the figure (``figures.save_figure``).

    With ``styles`` (a frame with ``participant`` and the style columns), dots are
    coloured by ``delay_column`` and sized by ``gain_column`` (``log_gain`` is
    exponentiated if there is no ``gain``). ``highlight`` participants (e.g. held-out
    ones) get a black edge.
    """
    from mindmeld_lfd.figures import pyplot, save_figure

    plt = pyplot()

    names = list(embeddings)
    w = np.stack([np.asarray(getattr(embeddings[p], "w", embeddings[p]), float).reshape(-1) for p in names])
    xy, xlabel, ylabel = _plane(w)
    colour, size = None, np.full(len(names), 40.0)
    if styles is not None:
        styles = styles.set_index("participant") if "participant" in styles.columns else styles
        styles.index = styles.index.astype(str)
        styles = styles.reindex(names)
        if gain_column not in styles.columns and "log_gain" in styles.columns:
            styles = styles.assign(gain=np.exp(styles["log_gain"]))
            gain_column = "gain"
        if delay_column in styles.columns:
            colour = styles[delay_column].to_numpy(float)
        if gain_column in styles.columns:
            gain = styles[gain_column].to_numpy(float)
            size = 15 + 160 * (gain - np.nanmin(gain)) / max(np.nanmax(gain) - np.nanmin(gain), 1e-9)
    fig, ax = plt.subplots(figsize=(6, 5), dpi=120)
    marked = np.array([bool(highlight) and p in highlight for p in names])
    points = ax.scatter(
        xy[:, 0],
        xy[:, 1],
        c=colour if colour is not None else "tab:blue",
        s=size,
        cmap="coolwarm",
        linewidths=0,
        alpha=0.85,
    )
    if marked.any():
        ax.scatter(xy[marked, 0], xy[marked, 1], s=size[marked], facecolors="none", edgecolors="black", linewidths=1.0)
    if colour is not None:
        fig.colorbar(points, ax=ax, label=f"{delay_column} (delay, s; > 0 = late)")
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    subtitle = f"size = {gain_column}" if styles is not None and gain_column in styles.columns else ""
    ax.set_title(f"{title}\n{subtitle}" if subtitle else title, fontsize=10)
    ax.grid(alpha=0.3)
    fig.tight_layout()
    return save_figure(fig, path, footer=footer)


def plot_improvement_by_style(
    improvement: pd.DataFrame, styles: pd.DataFrame, path, columns=("tau", "log_gain"), footer: str | None = None
) -> Path:
    """Per-participant MAE improvement against each true style parameter in ``columns`` (one panel each)
    into ``path`` (PNG): in-sample participants grey, held-out ones blue; ``footer`` as in
    :func:`plot_embedding_space`.

    ``improvement`` is the per-participant table of :func:`mindmeld_lfd.meld.evaluate.evaluate` (columns
    ``participant``, ``in_sample``, ``improvement_mae``). It shows where in the style space the model serves
    people well and where it does not (typically where few training people lie).
    """
    from mindmeld_lfd.figures import pyplot, save_figure
    from mindmeld_lfd.meld.evaluate import styles_by_participant

    plt = pyplot()
    styles = styles_by_participant(styles)
    columns = [c for c in columns if c in styles.columns]
    table = improvement.assign(participant=improvement["participant"].astype(str)).set_index("participant")
    table = table.join(styles[columns], how="inner")
    fig, axes = plt.subplots(1, max(len(columns), 1), figsize=(4.2 * max(len(columns), 1), 3.6), dpi=120, squeeze=False)
    labels = {"tau": "true delay tau (s; > 0 = late)", "log_gain": "true log gain (> 0 = over-corrects)"}
    for ax, column in zip(axes[0], columns):
        for in_sample, colour, name in ((True, "0.6", "in-sample"), (False, "tab:blue", "held-out")):
            part = table[table["in_sample"] == in_sample]
            ax.scatter(
                part[column],
                100 * part["improvement_mae"],
                s=18,
                color=colour,
                alpha=0.85,
                label=f"{name} (n = {len(part)})",
                linewidths=0,
            )
        ax.axhline(0, color="black", linewidth=0.6)
        ax.set_xlabel(labels.get(column, column))
        ax.set_ylabel("MAE improvement (%)")
        ax.grid(alpha=0.3)
    axes[0][0].legend(fontsize=8, loc="lower right")
    fig.suptitle("MIND MELD label improvement per participant against the true style", fontsize=10)
    fig.tight_layout()
    return save_figure(fig, path, footer=footer)
