"""Figure construction and saving, without pyplot: the one style of every nanotune figure.

Plot functions build a :class:`matplotlib.figure.Figure` with :func:`subplots`
and return it; :func:`save_figure` writes it. No global pyplot state and no
backend selection happens in library code (the CLI picks the backend).
"""

from __future__ import annotations

from pathlib import Path

from matplotlib.figure import Figure

DPI = 130


def subplots(nrows: int = 1, ncols: int = 1, figsize: tuple = (8.0, 4.5), **kw):
    """A new figure and its axes (as ``pyplot.subplots``, but without pyplot).

    Parameters
    ----------
    nrows, ncols : int
        Grid of axes.
    figsize : tuple
        Width and height in inches.
    **kw
        Passed to :meth:`matplotlib.figure.Figure.subplots`.

    Returns
    -------
    fig : matplotlib.figure.Figure
        The figure (laid out tightly when saved).
    axes : matplotlib.axes.Axes or numpy.ndarray
        The axes.
    """
    fig = Figure(figsize=figsize, layout="tight")
    return fig, fig.subplots(nrows, ncols, **kw)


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
