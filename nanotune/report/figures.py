"""Figure construction and saving, without pyplot: the one style of every nanotune figure.

Plot functions build a :class:`matplotlib.figure.Figure` with :func:`subplots`
and return it; :func:`save_figure` writes it (a command names its figures to
:class:`nanotune.report.drawing.Figures`, which draws them). No global pyplot state and no
backend selection happens in library code (the CLI picks the backend).
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.collections import LineCollection
from matplotlib.figure import Figure
from matplotlib.ticker import LogFormatter, LogFormatterSciNotation, NullLocator

from nanotune.io.text import clean

DPI = 130
#: zlib level of the PNGs (1: a quarter less saving time than the default 6 on a 4-axes figure, files ~1.5x as large)
PNG_COMPRESS_LEVEL = 1
#: a line of more than this many points per pixel column of its axes is decimated before it is drawn
DECIMATE_ABOVE = 8
#: columns per pixel at which a long line keeps its extreme points (two: antialiased edges as drawn in full)
SUBCOLUMNS = 2
#: a log axis over at most this many decades gets a minor grid line at 2..9 of each decade
MINOR_GRID_MAX_DECADES = 8
_SUPERSCRIPT = str.maketrans("0123456789-", "\u2070\u00b9\u00b2\u00b3\u2074\u2075\u2076\u2077\u2078\u2079\u207b")


#: the fixed layout's margins, inches (room for one line of tick labels and an axis label)
MARGIN_IN = {"left": 0.95, "right": 0.25, "bottom": 0.6, "top": 0.45, "gap_x": 0.85, "gap_y": 0.7}


def subplots(nrows: int = 1, ncols: int = 1, figsize: tuple = (8.0, 4.5), layout: str = "tight",
             margins: dict | None = None, **kw):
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
    margins : dict, optional
        With ``fixed``: margins in inches that differ from :data:`MARGIN_IN` (two-line labels).
    **kw
        Passed to :meth:`matplotlib.figure.Figure.subplots`.

    Returns
    -------
    fig : matplotlib.figure.Figure
        The figure.
    axes : matplotlib.axes.Axes or numpy.ndarray
        The axes.
    """
    # titles at a fixed height (no top tick labels here to avoid): matplotlib's automatic title
    # placement measures every axis' tick labels once more at each draw
    with matplotlib.rc_context({"axes.titley": 1.0}):
        if layout != "fixed":
            fig = Figure(figsize=figsize, layout="tight")
            return fig, fig.subplots(nrows, ncols, **kw)
        fig = Figure(figsize=figsize)
        axes = fig.subplots(nrows, ncols, **kw)
    w, h = figsize
    m = {**MARGIN_IN, **(margins or {})}
    cell_w = (w - m["left"] - m["right"] - (ncols - 1) * m["gap_x"]) / ncols
    cell_h = (h - m["bottom"] - m["top"] - (nrows - 1) * m["gap_y"]) / nrows
    fig.subplots_adjust(left=m["left"] / w, right=1 - m["right"] / w, bottom=m["bottom"] / h, top=1 - m["top"] / h,
                        wspace=m["gap_x"] / cell_w if ncols > 1 else 0.2, hspace=m["gap_y"] / cell_h if nrows > 1 else 0.2)
    return fig, axes


class PlainLogFormatter(LogFormatter):
    """Log-axis labels as plain text: ``0.01`` ... ``1000``, beyond that ``10\u2074``, ``10\u207b\u2075``.

    Matplotlib's default renders every label through mathtext (``$10^{4}$``), whose parser took a
    fifth of a figure's drawing time; the glyphs here are in the default font.
    """

    def _num_to_string(self, x: float, vmin: float, vmax: float) -> str:
        e = math.log10(x)
        if abs(e - round(e)) < 1e-9 and abs(round(e)) > 3:
            return "10" + str(int(round(e))).translate(_SUPERSCRIPT)
        return f"{x:g}"


class _MinorGrid(LineCollection):
    """The minor grid of a log axis as one collection, placed at draw time from the view limits.

    One artist instead of a tick object (two lines, two labels) per minor tick: minor ticks were
    about a third of a figure's drawing time.
    """

    def __init__(self, ax, which: str, **kw):
        tr = ax.get_xaxis_transform() if which == "x" else ax.get_yaxis_transform()
        super().__init__([], transform=tr, **kw)
        self._nt_ax, self._nt_which = ax, which

    def draw(self, renderer) -> None:
        lo, hi = sorted(self._nt_ax.get_xlim() if self._nt_which == "x" else self._nt_ax.get_ylim())
        segs = []
        if lo > 0 and math.log10(hi / lo) <= MINOR_GRID_MAX_DECADES:
            for d in range(math.floor(math.log10(lo)), math.ceil(math.log10(hi)) + 1):
                for m in range(2, 10):
                    v = m * 10.0**d
                    if lo < v < hi:
                        segs.append([(v, 0.0), (v, 1.0)] if self._nt_which == "x" else [(0.0, v), (1.0, v)])
        self.set_segments(segs)
        super().draw(renderer)


def grid(ax) -> None:
    """The grid of every nanotune axes: major lines, and minor ones on each log axis of a few decades.

    Minor tick marks on log axes are dropped (the minor grid is one collection, see
    :class:`_MinorGrid`).

    Parameters
    ----------
    ax : matplotlib.axes.Axes
        The axes.
    """
    ax.grid(True, which="major", alpha=0.3)
    for which, ax_axis in (("x", ax.xaxis), ("y", ax.yaxis)):
        if ax_axis.get_scale() != "log":
            continue
        ax_axis.set_minor_locator(NullLocator())
        ax.add_collection(_MinorGrid(ax, which, colors="0.5", linewidths=0.6, alpha=0.3, zorder=0.9), autolim=False)


def _plain_log_labels(fig: Figure) -> None:
    """Replace the mathtext log formatters left at matplotlib's default by :class:`PlainLogFormatter`."""
    for ax in fig.axes:
        for ax_axis in (ax.xaxis, ax.yaxis):
            if ax_axis.get_scale() != "log":
                continue
            for get, put in ((ax_axis.get_major_formatter, ax_axis.set_major_formatter),
                             (ax_axis.get_minor_formatter, ax_axis.set_minor_formatter)):
                old = get()
                if type(old) is LogFormatterSciNotation:
                    put(PlainLogFormatter(old._base, labelOnlyBase=old.labelOnlyBase,
                                          minor_thresholds=old.minor_thresholds))


def decimate(px: np.ndarray, y: np.ndarray) -> np.ndarray:
    """The points of a line that its drawing needs at a resolution of one column (indices, ascending).

    Per column (``floor(px)``: a pixel, or a fraction of one) the first, the last, the lowest and the
    highest point, in their order (the M4 reduction): the line then covers the same pixels of every
    column, and joins neighbouring columns from the same points.

    Parameters
    ----------
    px : numpy.ndarray
        The points' horizontal positions in columns, non-decreasing.
    y : numpy.ndarray
        Their vertical positions (any monotonic scale of them, e.g. data or pixels).

    Returns
    -------
    numpy.ndarray
        Indices of the points kept.
    """
    col = np.floor(px).astype(np.int64)
    first = np.flatnonzero(np.r_[True, col[1:] != col[:-1]])
    last = np.r_[first[1:] - 1, col.size - 1]
    by_y = np.lexsort((y, col))  # per column, its points from the lowest to the highest
    return np.unique(np.concatenate([first, last, by_y[first], by_y[last]]))


def _decimate_lines(fig: Figure, dpi: int) -> None:
    """Reduce every long line of a figure to :func:`decimate`'s points at the resolution it is saved at.

    Only plain lines (no markers, no steps) whose points run left to right (a frequency axis), all finite,
    are reduced: a Nyquist curve, a staircase or a line with markers is drawn as it is.
    """
    width_in = fig.get_figwidth()
    for ax in fig.axes:
        ax.get_xlim(), ax.get_ylim()  # the view limits, autoscaled now if pending (the transform reads them)
        columns = ax.get_position().width * width_in * dpi
        for line in ax.get_lines():
            xy = line.get_xydata()
            if (len(xy) <= DECIMATE_ABOVE * columns or line.get_marker() not in ("None", "", " ", None)
                    or line.get_linestyle() in ("None", "", " ") or line.get_drawstyle() != "default"):
                continue
            disp = line.get_transform().transform(xy)
            if not np.all(np.isfinite(disp)) or np.any(np.diff(disp[:, 0]) < 0):
                continue
            keep = decimate(disp[:, 0] * (SUBCOLUMNS * dpi / fig.dpi), disp[:, 1])
            line.set_data(xy[keep, 0], xy[keep, 1])


def branch_phase_deg(H: np.ndarray, inside: np.ndarray | None = None, like: np.ndarray | None = None) -> np.ndarray:
    """The phase of a response in degrees, unwrapped only where it is trusted, on the branch of a reference.

    Parameters
    ----------
    H : numpy.ndarray
        The response.
    inside : numpy.ndarray, optional
        Boolean mask of the lines to unwrap through (a measurement's trusted band); the others are put
        on the branch nearest the band's end value next to them (noise is never unwrapped through).
    like : numpy.ndarray, optional
        A phase (deg) at the same frequencies to put this one on the branch of: the whole curve is moved
        by the multiple of 360 deg that brings its median difference nearest zero (a model drawn over its
        measurement).

    Returns
    -------
    numpy.ndarray
        Phase, deg.
    """
    ph = np.angle(np.asarray(H))
    if inside is None or not np.any(inside):
        out = np.unwrap(ph)
    else:
        idx = np.nonzero(inside)[0]
        i0, i1 = int(idx[0]), int(idx[-1])
        out = ph.copy()
        out[i0:i1 + 1] = np.unwrap(ph[i0:i1 + 1])
        out[:i0] = ph[:i0] + 2 * np.pi * np.round((out[i0] - ph[:i0]) / (2 * np.pi))
        out[i1 + 1:] = ph[i1 + 1:] + 2 * np.pi * np.round((out[i1] - ph[i1 + 1:]) / (2 * np.pi))
    deg = np.degrees(out)
    if like is not None and np.size(like) == deg.size and deg.size:
        deg = deg - 360.0 * np.round(np.median(deg - np.asarray(like)) / 360.0)
    return deg


def plain_texts(fig: Figure) -> Figure:
    r"""Every text of a figure drawn as written: no mathtext, and control characters as their escapes.

    A name from a config (``$\frac{...}$``) is data, not a formula for matplotlib's mathtext parser;
    units are written with Unicode (``m²``).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure (changed in place).

    Returns
    -------
    matplotlib.figure.Figure
        The same figure.
    """
    from matplotlib.text import Text

    for t in fig.findobj(Text):
        t.set_parse_math(False)
        s = t.get_text()
        if (c := clean(s)) != s:
            t.set_text(c)
    return fig


def save_figure(fig: Figure, path: Path, dpi: int = DPI) -> None:
    """Write a figure as PNG.

    Texts plain (:func:`plain_texts`), log-axis labels as plain text, long lines decimated to the pixel
    columns (:func:`decimate`), zlib level :data:`PNG_COMPRESS_LEVEL`.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : pathlib.Path
        PNG file.
    dpi : int
        Resolution in dots per inch.
    """
    plain_texts(fig)
    _plain_log_labels(fig)
    _decimate_lines(fig, dpi)
    fig.savefig(path, dpi=dpi, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
