"""Figure construction and saving, without pyplot: the one style of every nanotune figure.

Plot functions build a :class:`matplotlib.figure.Figure` with :func:`subplots`
and return it; :func:`save_figure` writes it. No global pyplot state and no
backend selection happens in library code (the CLI picks the backend).
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

DPI = 130


#: the fixed layout's margins, inches (room for one line of tick labels and an axis label)
MARGIN_IN = {"left": 0.95, "right": 0.25, "bottom": 0.6, "top": 0.45, "gap_x": 0.85, "gap_y": 0.7}


def subplots(nrows: int = 1, ncols: int = 1, figsize: tuple = (8.0, 4.5), layout: str = "tight", **kw):
    """A new figure and its axes (as ``pyplot.subplots``, but without pyplot).

    Parameters
    ----------
    nrows, ncols : int
        Grid of axes.
    figsize : tuple
        Width and height in inches.
    layout : {"tight", "fixed"}
        ``tight``: matplotlib's tight layout when saved (a second draw to measure the labels);
        ``fixed``: margins of :data:`MARGIN_IN` set once (the figures of ``budget``, whose labels
        fit them: a third less drawing time).
    **kw
        Passed to :meth:`matplotlib.figure.Figure.subplots`.

    Returns
    -------
    fig : matplotlib.figure.Figure
        The figure.
    axes : matplotlib.axes.Axes or numpy.ndarray
        The axes.
    """
    if layout != "fixed":
        fig = Figure(figsize=figsize, layout="tight")
        return fig, fig.subplots(nrows, ncols, **kw)
    w, h = figsize
    m = MARGIN_IN
    fig = Figure(figsize=figsize)
    axes = fig.subplots(nrows, ncols, **kw)
    cell_w = (w - m["left"] - m["right"] - (ncols - 1) * m["gap_x"]) / ncols
    cell_h = (h - m["bottom"] - m["top"] - (nrows - 1) * m["gap_y"]) / nrows
    fig.subplots_adjust(left=m["left"] / w, right=1 - m["right"] / w, bottom=m["bottom"] / h, top=1 - m["top"] / h,
                        wspace=m["gap_x"] / cell_w if ncols > 1 else 0.2, hspace=m["gap_y"] / cell_h if nrows > 1 else 0.2)
    return fig, axes


def save_figure(fig: Figure, path: Path, dpi: int = DPI) -> None:
    """Write a figure as PNG.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : pathlib.Path
        PNG file.
    dpi : int
        Resolution in dots per inch.
    """
    fig.savefig(path, dpi=dpi)
