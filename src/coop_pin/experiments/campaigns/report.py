"""What every kind's report is made of: a fixed-width table over grid points, and figures that
read at a glance.

Figures follow one set of conventions: constrained layout, a unit on every axis, a histogram
on a log axis (non-negative data spanning at least :data:`LOG_SPAN`) with log-spaced bins and
its axis clipped to the range the data occupy, legends outside the axes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

LOG_SPAN = 100.0      # max / min of positive data from which a histogram goes on a log axis
LOG_FLOOR = 1e-6      # a log axis starts no lower than this times the largest value
BINS = 40             # most bins of a histogram (fewer for few values: 2 sqrt(n), at least 5)


def grid_table(title: str, spec, rows: list[dict], columns: list[tuple[str, object]]) -> str:
    """``rows`` (one per grid point, with its axis values, ``done`` and ``runs``) as fixed-width
    text under ``title``: the grid axes, ``done/runs``, then each ``(head, cell)`` of ``columns``,
    ``cell(row) -> str``."""
    head = [*spec.grid, "done", *(h for h, _ in columns)]
    width = [max(len(h), 10) for h in head]
    lines = [title, "  ".join(f"{h:>{w}s}" for h, w in zip(head, width))]
    for row in rows:
        cells = [f"{row[k]:.4g}" for k in spec.grid] + [f"{row['done']}/{row['runs']}"] + [c(row) for _, c in columns]
        lines.append("  ".join(f"{c:>{w}s}" for c, w in zip(cells, width)))
    return "\n".join(lines)


def pyplot():
    """matplotlib's pyplot on the non-interactive Agg backend (reports are written to files)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def histograms(panels: list[tuple[np.ndarray, str]], counted: str, marks: dict | None = None):
    """A figure of one row of histograms.

    Parameters
    ----------
    panels : list of (ndarray, str)
        Each panel's values (non-finite ones are left out and counted in its title) and its
        x label with unit (``"final |e_p|, m"``).
    counted : str
        What the bars count (``"runs"``): the y label.
    marks : dict of int -> (float, str), optional
        A vertical line at a value in panel ``i`` and its legend label (the legend sits above
        the axes).
    """
    plt = pyplot()
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.4), layout="constrained", squeeze=False)
    for i, (ax, (x, label)) in enumerate(zip(axes[0], panels)):
        histogram(ax, np.asarray(x, dtype=np.float64).ravel(), label, counted)
        if marks and i in marks:
            value, text = marks[i]
            ax.axvline(value, color="C3", linestyle="--", label=text)
            ax.legend(loc="lower left", bbox_to_anchor=(0.0, 1.08), frameon=False, borderaxespad=0.0)
    return fig


def histogram(ax, x: np.ndarray, label: str, counted: str) -> None:
    """Histogram of the finite values of ``x`` on ``ax``.

    Non-negative values whose positive part spans at least :data:`LOG_SPAN` go on a log axis
    with log-spaced bins, clipped to the positive values from ``LOG_FLOOR * max`` up; what is
    left out (non-finite, zero, below the floor) is counted in the axes' title.
    """
    finite = x[np.isfinite(x)]
    left_out = [f"{len(x) - len(finite)} not finite"] if len(finite) < len(x) else []
    ax.set_xlabel(label)
    ax.set_ylabel(f"{counted} (count)")
    ax.yaxis.get_major_locator().set_params(integer=True)
    positive = finite[finite > 0]
    if len(positive) and finite.min() >= 0 and positive.max() / positive.min() >= LOG_SPAN:
        shown = positive[positive >= LOG_FLOOR * positive.max()]
        left_out += [f"{n} {what}" for n, what in ((len(finite) - len(positive), "zero"),
                                                   (len(positive) - len(shown), "below 1e-6 x max")) if n]
        ax.hist(shown, bins=np.geomspace(shown.min(), shown.max(), _bins(len(shown)) + 1))
        ax.set_xscale("log")
        ax.set_xlim(shown.min(), shown.max())
    elif len(finite):
        ax.hist(finite, bins=_bins(len(finite)))
        ax.locator_params(axis="x", nbins=4)                  # short tick labels, apart
        ax.xaxis.set_major_formatter(lambda value, _: f"{value:.3g}")
    if left_out or not len(finite):
        ax.set_title(", ".join(left_out) + " (not shown)" if len(finite) else "no finite values", fontsize="small")


def _bins(n: int) -> int:
    return int(np.clip(np.ceil(2 * np.sqrt(n)), 5, BINS))


def save(figures: dict, out: Path) -> list[Path]:
    """Write each figure of ``figures`` (name -> Figure) to ``out / NAME.png`` (100 dpi) and close it."""
    paths = []
    for name, fig in figures.items():
        paths.append(out / f"{name}.png")
        fig.savefig(paths[-1], dpi=100)
        pyplot().close(fig)
    return paths
