"""One style for every figure the project writes: sizes, labels with units, legends outside the
data, a layout that never clips, atomic PNG writes, and the check that a figure keeps to it.

Every figure of :mod:`hydrus_pivot.plots`, the validation report, the capability envelope and
the campaign report is made with :func:`subplots` (matplotlib's constrained layout, which makes
room for every label, title and legend) and written with :func:`save`. Legends go beside the
axes (:func:`legend_outside`) or into a figure-level row, never over the data; axis labels carry
their unit (:func:`label`). :func:`layout_problems` renders a figure and lists what breaks
the style: text cut off at the figure's edge, text drawn over other text, a legend over a data
point. The tests run it on every figure the project draws.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from matplotlib.axes import Axes
from matplotlib.collections import Collection
from matplotlib.figure import Figure
from matplotlib.legend import Legend
from matplotlib.text import Text
from matplotlib.transforms import Bbox

from .rundir import atomic_file

__all__ = [
    "DPI",
    "PANEL_HEIGHT",
    "WIDTH",
    "label",
    "layout_problems",
    "legend_outside",
    "save",
    "subplots",
]

#: Width of a figure, in.
WIDTH = 9.0
#: Height of one row of panels, in.
PANEL_HEIGHT = 2.5
#: Resolution of the PNGs, dots per inch.
DPI = 120
#: Font size of legends and annotations, pt.
SMALL = 8


def subplots(
    rows: int = 1,
    cols: int = 1,
    *,
    width: float = WIDTH,
    panel_height: float = PANEL_HEIGHT,
    extra_height: float = 0.6,
    **kw: Any,
) -> tuple[Figure, Any]:
    """A figure of ``rows`` × ``cols`` panels with the constrained layout: ``width`` in wide,
    ``panel_height`` in per row plus ``extra_height`` for the title and a figure legend.
    ``kw`` goes to :func:`matplotlib.pyplot.subplots` (``sharex``, ``squeeze``, ...)."""
    fig, axes = plt.subplots(
        rows,
        cols,
        figsize=(width, panel_height * rows + extra_height),
        layout="constrained",
        **kw,
    )
    return fig, axes


def label(quantity: str, unit: str | None = None) -> str:
    """An axis label: ``"quantity [unit]"``, or the quantity alone for a pure number."""
    return f"{quantity} [{unit}]" if unit else quantity


def legend_outside(ax: Axes, **kw: Any) -> Legend | None:
    """The axes' legend beside it on the right, outside the data (None without labels)."""
    handles, labels = ax.get_legend_handles_labels()
    if not handles:
        return None
    options: dict[str, Any] = {
        "loc": "upper left",
        "bbox_to_anchor": (1.01, 1.0),
        "borderaxespad": 0.0,
        "fontsize": SMALL,
        "frameon": False,
    }
    options.update(kw)
    return ax.legend(handles, labels, **options)


def save(fig: Figure, path: str | Path, dpi: int = DPI) -> Path:
    """Writes ``fig`` to ``path`` atomically and closes it: to a temporary file in the same
    folder, then renamed over ``path`` (the format from the suffix, PNG without one); a failed
    write leaves ``path`` as it was."""
    path = Path(path)
    try:
        with atomic_file(path) as tmp:
            fig.savefig(tmp, dpi=dpi, format=path.suffix.lstrip(".") or "png")
    finally:
        plt.close(fig)
    return path


def _undrawn_tick_labels(fig: Figure) -> set[int]:
    """The ids of the tick labels matplotlib keeps but does not draw: those of ticks outside
    their axis' view interval (the locator's spare ticks beyond the limits)."""
    hidden = set()
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis, getattr(ax, "zaxis", None)):  # a 3-D axes has z
            if axis is None:
                continue
            lo, hi = sorted(axis.get_view_interval())
            slack = 1e-9 * max(abs(lo), abs(hi), 1.0)
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                if not lo - slack <= tick.get_loc() <= hi + slack:
                    hidden.update({id(tick.label1), id(tick.label2)})
    return hidden


def _texts(fig: Figure) -> list[Text]:
    """Every text of ``fig`` that is drawn (titles, labels, tick labels, legends,
    annotations): visible, not empty, not the label of a tick outside the axis limits."""
    undrawn = _undrawn_tick_labels(fig)
    out = []
    for t in fig.findobj(Text):
        if not t.get_visible() or not t.get_text().strip() or id(t) in undrawn:
            continue
        # A tick label of a hidden tick, or of an axis whose labels are switched off.
        axes = t.axes
        if axes is not None and not axes.get_visible():
            continue
        out.append(t)
    return out


def _data_points(ax: Axes) -> Any:
    """The data points of ``ax`` in display coordinates: line vertices and scatter offsets
    (finite ones)."""
    chunks = []
    for line in ax.get_lines():
        if not line.get_visible():
            continue
        xy = np.c_[line.get_xdata(orig=False), line.get_ydata(orig=False)].astype(float)
        chunks.append(line.get_transform().transform(xy))
    for c in ax.collections:
        if isinstance(c, Collection) and c.get_visible():
            offsets = np.asarray(c.get_offsets(), dtype=float)
            if offsets.size:
                chunks.append(c.get_offset_transform().transform(offsets))
    if not chunks:
        return np.zeros((0, 2))
    xy = np.vstack(chunks)
    return xy[np.isfinite(xy).all(axis=1)]


def layout_problems(fig: Figure) -> list[str]:
    """Renders ``fig`` and lists what breaks the style, one line each (empty: none):

    - a text cut off by the figure's edge (beyond it by more than a pixel);
    - a title, axis label or legend text drawn over another of them (tick labels aside);
    - a legend that covers a data point of any axes (a line vertex or a scatter point);
    - an axes with data but no label on its y axis (its unit untold), unless it is a
      picture (equal aspect, no ticks) or shares the y axis of a labelled one;
    - an empty panel: an axes with nothing drawn and no text (a twin axes, which only scales
      its sibling's data, aside).
    """
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()  # type: ignore[attr-defined]
    edge = fig.bbox.padded(1.0)
    problems = []
    texts = _texts(fig)
    for t in texts:
        box = t.get_window_extent(renderer)
        if box.width == 0:
            continue
        if not (
            box.x0 >= edge.x0 and box.x1 <= edge.x1 and box.y0 >= edge.y0 and box.y1 <= edge.y1
        ):
            problems.append(f"text cut off at the figure's edge: {t.get_text()!r}")
    legends: list[Legend] = [leg for a in fig.axes if (leg := a.get_legend()) is not None]
    legends += list(fig.legends)
    labels = [
        t
        for t in texts
        if t is not None
        and not any(t is tl for a in fig.axes for tl in a.get_xticklabels() + a.get_yticklabels())
    ]
    boxes = [(t, t.get_window_extent(renderer).shrunk(0.95, 0.9)) for t in labels]
    for i, (a, ba) in enumerate(boxes):
        for b, bb in boxes[i + 1 :]:
            if ba.width and bb.width and ba.overlaps(bb):
                problems.append(f"text over text: {a.get_text()!r} and {b.get_text()!r}")
    for leg in legends:
        extent: Bbox = leg.get_window_extent(renderer)
        for ax in fig.axes:
            covered = int(extent.count_contains(_data_points(ax)))
            if covered:
                title = ax.get_title() or ax.get_ylabel() or "an axes"
                problems.append(f"a legend covers {covered} data points of {title!r}")
    for ax in fig.axes:
        picture = ax.get_aspect() == 1.0 and not ax.get_yticks().size
        shared = ax.get_shared_y_axes().get_siblings(ax)
        labelled = any(s.get_ylabel() for s in shared)
        if len(_data_points(ax)) and not ax.get_ylabel() and not picture and not labelled:
            problems.append(f"an axes without a y label (its unit): {ax.get_title()!r}")
        twin = len(ax.get_shared_x_axes().get_siblings(ax)) > 1 and any(
            s.has_data() for s in ax.get_shared_x_axes().get_siblings(ax)
        )
        if ax.get_visible() and not ax.has_data() and not ax.texts and not twin:
            problems.append(f"an empty panel: {ax.get_title() or ax.get_ylabel()!r}")
    return problems
