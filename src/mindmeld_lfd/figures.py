"""Figure plumbing every layer's plots share: an off-screen pyplot, one way to write a PNG, and the footer line a
report's figure carries to say whose data it shows (:func:`stamp_footer`)."""

from __future__ import annotations

from pathlib import Path

FOOTER_INCHES = 0.25
"""How much taller a figure grows at its bottom to hold its footer line."""
FOOTER_STYLE = {"fontsize": 7, "color": "0.3", "ha": "left", "va": "center"}
"""The footer line: small, grey, left-aligned."""


def pyplot():
    """``matplotlib.pyplot`` on the off-screen Agg backend (figures are files here, never windows)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def stamp_footer(figure, text: str):
    """Write ``text`` as one small grey line under everything drawn on ``figure`` and return its text artist.

    The figure grows by :data:`FOOTER_INCHES` at its bottom; its axes (colour bars included) and its figure-level
    texts (a suptitle) keep their size and their place above the footer, so a laid-out figure stays laid out."""
    height = figure.get_figheight()
    grown = height + FOOTER_INCHES
    base, scale = FOOTER_INCHES / grown, height / grown
    for ax in figure.axes:
        x0, y0, width, tall = ax.get_position().bounds
        ax.set_position([x0, base + y0 * scale, width, tall * scale])
    for label in figure.texts:
        if label.get_transform() == figure.transFigure:
            label.set_y(base + label.get_position()[1] * scale)
    figure.set_figheight(grown)
    return figure.text(0.01, base / 2, text, **FOOTER_STYLE)


def save_figure(figure, path, dpi: int = 110, footer: str | None = None) -> Path:
    """Write ``figure`` to ``path`` (its folder is created), close it, and return the path; ``footer``: a line
    stamped under the figure first (:func:`stamp_footer`), a report's word on whose data it shows."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if footer:
        stamp_footer(figure, footer)
    figure.savefig(path, dpi=dpi)
    pyplot().close(figure)
    return path
