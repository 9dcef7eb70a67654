"""The MIND MELD experiment as the demo and the benchmarks run it: train, embed, evaluate, figure, report.

``train_model`` fits on calibration participants; ``evaluate_population``
scores them in-sample and a disjoint set of new participants held out (embedded
from the first half of their tasks, scored on the rest), with the gradient-based
and the amortized embedding, and correlates the embedding space with true styles
and DTW style measures; ``write_meld_report`` writes the figure, the tables and a
Markdown section.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from mindmeld_lfd.meld.evaluate import Evaluation, evaluate, style_correlation
from mindmeld_lfd.meld.model import MindMeld, MindMeldConfig
from mindmeld_lfd.tasks.dataset import CalibrationDataset


def train_model(dataset: CalibrationDataset, config: MindMeldConfig | None = None, **changes) -> MindMeld:
    """``MindMeld(config with changes).fit(dataset)``."""
    config = (config or MindMeldConfig()).replace(**changes) if changes else (config or MindMeldConfig())
    return MindMeld(config).fit(dataset)


@dataclass(frozen=True)
class MeldReport:
    """Everything :func:`evaluate_population` measured."""

    in_sample: Evaluation
    held_out: Evaluation
    held_out_amortized: Evaluation | None
    style_in_sample: pd.DataFrame
    """Spearman of CV linear projections of the training embeddings vs true styles (empty without styles)."""
    style_held_out: pd.DataFrame
    dtw_in_sample: pd.DataFrame
    """The same against DTW style measures (over_under, delay) of the training participants."""
    amortized_gap: float
    """Median distance between amortized and gradient-based held-out embeddings, in units of the std of the
    training embeddings (0 = identical)."""
    seconds: dict = field(default_factory=dict)
    training_embeddings: dict = field(default_factory=dict, repr=False)


def evaluate_population(
    model: MindMeld,
    train: CalibrationDataset,
    test: CalibrationDataset,
    styles: pd.DataFrame | None = None,
    embed_tasks=None,
    amortized: bool = True,
    dtw: bool = True,
    style_columns=("log_gain", "tau"),
) -> MeldReport:
    """In-sample (``train``) and held-out (``test``, new people) label improvement and embedding semantics."""
    seconds = {}
    started = time.perf_counter()
    in_sample = evaluate(model, train)
    seconds["evaluate_in_sample"] = time.perf_counter() - started
    started = time.perf_counter()
    held_out = evaluate(model, test, embed_tasks)
    seconds["evaluate_held_out"] = time.perf_counter() - started
    held_out_amortized, gap = None, float("nan")
    if amortized:
        started = time.perf_counter()
        held_out_amortized = evaluate(model, test, embed_tasks, method="amortized")
        seconds["evaluate_held_out_amortized"] = time.perf_counter() - started
        spread = np.stack(list(model.embeddings_.values())).std(0).mean()
        gap = float(
            np.median(
                [
                    np.linalg.norm(held_out_amortized.embeddings[p].w - held_out.embeddings[p].w)
                    for p in held_out.embeddings
                ]
            )
            / max(spread, 1e-12)
        )
    training = model.embeddings_
    empty = pd.DataFrame(columns=["style", "spearman", "spearman_p", "pearson", "n"])
    style_in, style_out = empty, empty
    if styles is not None:
        columns = [c for c in style_columns if c in styles.columns or (c == "log_gain" and "gain" in styles)]
        style_in = style_correlation(training, styles, columns)
        style_out = style_correlation({p: e.w for p, e in held_out.embeddings.items()}, styles, columns)
    dtw_in = empty
    if dtw:
        from mindmeld_lfd.style import measure_dataset

        started = time.perf_counter()
        measures = measure_dataset(train)
        seconds["dtw_measures"] = time.perf_counter() - started
        dtw_in = style_correlation(training, measures, ["over_under", "delay"])
    return MeldReport(in_sample, held_out, held_out_amortized, style_in, style_out, dtw_in, gap, seconds, training)


def write_meld_report(
    report: MeldReport, out_dir, styles: pd.DataFrame | None = None, footer: str | None = None
) -> dict[str, Path]:
    """Write ``embedding_space.png``, ``improvement.csv`` (per participant), with ``styles`` also
    ``improvement_by_style.png``, and ``meld.md`` into ``out_dir``; ``footer``: the line on whose data it all is
    (``participant_kinds.simulated_footer``), under each figure (``figures.save_figure``) and under meld.md's
    heading."""
    from mindmeld_lfd.meld.figures import plot_embedding_space, plot_improvement_by_style

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    everyone = {**report.training_embeddings, **{p: e.w for p, e in report.held_out.embeddings.items()}}
    figure = plot_embedding_space(
        everyone,
        out / "embedding_space.png",
        styles,
        title="MIND MELD embeddings (black edge: held-out)",
        highlight=set(report.held_out.embeddings),
        footer=footer,
    )
    table = pd.concat([report.in_sample.participants, report.held_out.participants], ignore_index=True)
    table.to_csv(out / "improvement.csv", index=False)
    paths = {"figure": figure, "table": out / "improvement.csv", "markdown": out / "meld.md"}
    by_style = None
    if styles is not None:
        by_style = paths["by_style"] = plot_improvement_by_style(
            table, styles, out / "improvement_by_style.png", footer=footer
        )
    markdown = report_markdown(report, figure.name, by_style and by_style.name, data=footer)
    (out / "meld.md").write_text(markdown, encoding="utf-8")
    return paths


def _correlation_lines(frame: pd.DataFrame, label: str) -> list[str]:
    return [f"| {label} | {r.style} | {r.spearman:+.3f} | {r.spearman_p:.2g} | {r.n} |" for r in frame.itertuples()]


def report_markdown(
    report: MeldReport,
    figure_name: str | None = "embedding_space.png",
    by_style_name: str | None = None,
    data: str | None = None,
) -> str:
    """A Markdown section: improvement table, embedding correlations, amortized vs gradient, figures; ``data``:
    whose data it is (the figures' footer), the first line under its heading."""
    lines = [
        "## MIND MELD label correction",
        "",
        *([data, ""] if data else []),
        "| participants | n | MAE improvement | MSE improvement |",
        "|---|---|---|---|",
        f"| in-sample (learned embedding) | {len(report.in_sample.participants)} | "
        f"{report.in_sample.improvement_mae:.1%} | {report.in_sample.improvement_mse:.1%} |",
        f"| held-out (embedded from first half of tasks, scored on the rest) | "
        f"{len(report.held_out.participants)} | {report.held_out.improvement_mae:.1%} | "
        f"{report.held_out.improvement_mse:.1%} |",
    ]
    if report.held_out_amortized is not None:
        lines.append(
            f"| held-out, amortized embedding (q_phi only) | {len(report.held_out.participants)} | "
            f"{report.held_out_amortized.improvement_mae:.1%} | "
            f"{report.held_out_amortized.improvement_mse:.1%} |"
        )
    lines += ["", "Improvement = 1 - MAE(corrected, optimal) / MAE(teacher, optimal), pooled over scored steps.", ""]
    rows = (
        _correlation_lines(report.style_in_sample, "true style, training embeddings")
        + _correlation_lines(report.style_held_out, "true style, held-out embeddings")
        + _correlation_lines(report.dtw_in_sample, "DTW measure, training embeddings")
    )
    if rows:
        lines += [
            "Embedding semantics: Spearman of the cross-validated (5-fold) linear projection of w with:",
            "",
            "| embeddings | style | Spearman | p | n |",
            "|---|---|---|---|---|",
            *rows,
            "",
        ]
    if report.held_out_amortized is not None:
        lines += [
            f"Amortized vs gradient-based held-out embeddings: median distance "
            f"{report.amortized_gap:.2f} training-embedding std.",
            "",
        ]
    if figure_name:
        lines += [f"![embedding space]({figure_name})", ""]
    if by_style_name:
        lines += [
            "Per-participant improvement against the true style (where in the style space the model "
            "serves people well; sparse regions of the training population are served worst):",
            "",
            f"![improvement by style]({by_style_name})",
            "",
        ]
    return "\n".join(lines)
