"""Figures of Reciprocal MIND MELD: Fig. 1, the embedding space with both boundaries through ``w*``, and the
design's power plot (:func:`plot_power`).

Fig. 1: one dot per calibration participant, coloured by category (over/under x delayed/anticipatory), sized
by the DTW over/under magnitude; the two boundaries; ``w*``; the quartile bands of ``|epsilon_o/u|``
(lines parallel to the over/under boundary at each quartile edge, both sides); an arrow from each dot
toward ``w*``. Two-dimensional embeddings only (the paper's and this package's default).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from mindmeld_lfd.errors import ConfigError

_COLOURS = {
    (True, True): "tab:blue",  # over-corrects, delayed
    (False, True): "tab:red",  # under-corrects, delayed
    (True, False): "tab:green",  # over-corrects, anticipatory
    (False, False): "tab:orange",  # under-corrects, anticipatory
}
_NAMES = {
    (True, True): "over, delayed",
    (False, True): "under, delayed",
    (True, False): "over, anticipatory",
    (False, False): "under, anticipatory",
}


def plot_semantic_space(axes, embeddings: dict, styles, path, quartile_edges=None, title=None) -> Path:
    """Draw Fig. 1 into ``path`` (PNG).

    ``axes``: a :class:`~mindmeld_lfd.reciprocal.boundaries.SemanticAxes`; ``embeddings``: participant
    -> ``w``; ``styles``: the frame the categories came from; ``quartile_edges``: the three inner edges
    of ``|epsilon_o/u|`` (:class:`~mindmeld_lfd.reciprocal.feedback.QuartileAdvisor.edges_`), default
    the quartiles of these participants.
    """
    from mindmeld_lfd.figures import pyplot, save_figure
    from mindmeld_lfd.reciprocal.boundaries import style_values

    plt = pyplot()
    names = list(embeddings)
    w = np.stack([np.asarray(embeddings[p], float).reshape(-1) for p in names])
    if w.shape[1] != 2:
        raise ConfigError(f"Fig. 1 draws 2-D embeddings; these have {w.shape[1]} dimensions")
    over_under = style_values(styles, "over_under").reindex(names).to_numpy(float)
    delay = style_values(styles, "delay").reindex(names).to_numpy(float)
    star = axes.perfect_embedding
    eps = np.abs(axes.epsilon(w, "over_under"))
    edges = np.quantile(eps, [0.25, 0.5, 0.75]) if quartile_edges is None else np.asarray(quartile_edges, float)

    figure, ax = plt.subplots(figsize=(6.4, 5.6))
    span = max(float(np.abs(w - star).max()) * 1.25, 1e-3)
    ax.set_xlim(star[0] - span, star[0] + span)
    ax.set_ylim(star[1] - span, star[1] + span)
    line = np.linspace(-2 * span, 2 * span, 2)
    for dimension, style in (("over_under", "-"), ("delay", "--")):
        normal = axes.boundaries[dimension].normal_
        along = np.array([-normal[1], normal[0]])
        ends = star + line[:, None] * along
        label = "over/under boundary" if dimension == "over_under" else "delayed/anticipatory boundary"
        ax.plot(ends[:, 0], ends[:, 1], "k" + style, lw=1.4, label=label)
        if dimension == "over_under":
            for i, edge in enumerate(edges):
                for side in (-1, 1):
                    shifted = ends + side * edge * normal
                    ax.plot(shifted[:, 0], shifted[:, 1], color="0.6", lw=0.8, ls=":")
                ax.annotate(f"Q{i + 1}|Q{i + 2}", star + edge * normal, fontsize=7, color="0.4")
    sizes = 20 + 300 * np.nan_to_num(np.abs(over_under)) / max(np.nanmax(np.abs(over_under)), 1e-9)
    for key, colour in _COLOURS.items():
        chosen = ((over_under > 0) == key[0]) & ((delay > 0) == key[1])
        if chosen.any():
            ax.scatter(w[chosen, 0], w[chosen, 1], s=sizes[chosen], c=colour, alpha=0.7, label=_NAMES[key])
    for point in w:
        step = 0.35 * (star - point)
        ax.annotate("", point + step, point, arrowprops={"arrowstyle": "->", "color": "0.5", "lw": 0.7})
    ax.scatter([star[0]], [star[1]], marker="*", s=260, c="gold", edgecolors="k", zorder=5, label="w* (perfect)")
    ax.set_xlabel("w_0")
    ax.set_ylabel("w_1")
    rho = axes.spearman["over_under"]
    ax.set_title(
        title or f"Embedding space, boundaries through w*\nSpearman(|eps_o/u|, |DTW o/u|) = {rho:.2f}", fontsize=10
    )
    ax.legend(fontsize=7, loc="best")
    figure.tight_layout()
    return save_figure(figure, Path(path))


def plot_power(table, path, alpha: float = 0.05) -> Path:
    """The power plot of :func:`~mindmeld_lfd.study.reciprocal_power.power_table`: per dimension, the share of
    replications that found what the paper found against the study size, one line per test, Wilson 95 %
    intervals as bars, 80 % dashed."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    dimensions = list(dict.fromkeys(table["dimension"]))
    fig, axes = plt.subplots(1, len(dimensions), figsize=(8.5 * len(dimensions), 4.2), squeeze=False)
    for ax, dimension in zip(axes[0], dimensions, strict=True):
        part = table[table["dimension"] == dimension]
        sizes = sorted(set(part["participants"]))
        tests = list(dict.fromkeys(part["test"]))
        spread = 0.06 * max(sizes[-1] - sizes[0], 10)  # tests side by side at each size, not on top
        for k, test in enumerate(tests):
            rows = part[part["test"] == test].sort_values("participants")
            error = np.clip(np.vstack([rows["as_paper"] - rows["low"], rows["high"] - rows["as_paper"]]), 0, None)
            x = rows["participants"] + spread * (k / max(len(tests) - 1, 1) - 0.5)
            ax.errorbar(x, rows["as_paper"], yerr=error, marker="o", capsize=3, label=test)
        ax.set_xticks(sizes)
        ax.axhline(0.8, color="grey", linestyle="--", linewidth=1)
        ax.set_ylim(-0.02, 1.02)
        ax.set_xlabel("participants (split over 3 conditions)")
        ax.set_ylabel(f"share of replications as the paper found (alpha {alpha})")
        ax.set_title(
            dimension.replace("_", "/")
            + ": |eps| tests"
            + (", DTW Friedman" if any("friedman" in t for t in tests) else "")
        )
        ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0))  # beside the axes, over no point
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
