"""Slide-sized figures: 16:9, and every text at least 14 pt at 1280 px width.

A lecturer projects these figures. :data:`SLIDE_SIZE` is 12.8 × 7.2 inches, so that a
figure saved at :data:`SLIDE_DPI` = 100 is 1280 × 720 pixels and a font size in points
is its size on a 1280-pixel-wide slide. :func:`slide_figure` makes such a figure and
:func:`finish` sets every text that matplotlib creates lazily (tick labels, legends) to
at least :data:`MIN_FONT` points; ``tests/test_report_figures.py`` checks every text of every
figure of the study against that.
"""

from __future__ import annotations

import math

from matplotlib.figure import Figure
from matplotlib.text import Text

#: 16:9 in inches: 1280 × 720 px at :data:`SLIDE_DPI`.
SLIDE_SIZE = (12.8, 7.2)
#: Resolution at which a slide figure is 1280 px wide.
SLIDE_DPI = 100
#: Smallest font size, in points at 1280 px width.
MIN_FONT = 14.0
#: Sizes of titles, axis labels and everything else.
TITLE_FONT, LABEL_FONT, TEXT_FONT = 18.0, 16.0, 14.0


def slide_figure(size: tuple[float, float] = SLIDE_SIZE) -> Figure:
    """A new figure of slide size with constrained layout."""
    return Figure(figsize=size, layout="constrained")


def finish(fig: Figure) -> Figure:
    """Set every text of ``fig`` to a legible size (at least :data:`MIN_FONT`).

    Titles get :data:`TITLE_FONT`, axis labels :data:`LABEL_FONT`, tick labels, legends
    and annotations at least :data:`TEXT_FONT`. Sizes are scaled with the figure's
    width, so that a figure narrower than a slide stays legible when it is shown at
    1280 px.
    """
    scale = max(1.0, fig.get_figwidth() / SLIDE_SIZE[0])
    title, label, text = TITLE_FONT * scale, LABEL_FONT * scale, TEXT_FONT * scale
    if fig._suptitle is not None:  # noqa: SLF001 - matplotlib has no public getter
        fig._suptitle.set_fontsize(title)  # noqa: SLF001
    for ax in fig.axes:
        ax.title.set_fontsize(title)
        for side in (ax._left_title, ax._right_title):  # noqa: SLF001
            side.set_fontsize(title)
        ax.xaxis.label.set_fontsize(label)
        ax.yaxis.label.set_fontsize(label)
        ax.tick_params(which="both", labelsize=text)
        # the x labels a little lower, clear of the y labels at the corners
        ax.tick_params(axis="x", which="both", pad=6.0 * scale)
        ax.xaxis.get_offset_text().set_fontsize(text)
        ax.yaxis.get_offset_text().set_fontsize(text)
        legend = ax.get_legend()
        if legend is not None:
            for t in legend.get_texts():
                t.set_fontsize(max(t.get_fontsize(), text))
            legend.get_title().set_fontsize(text)
        for child in ax.get_children():
            if isinstance(child, Text) and child.get_text():
                child.set_fontsize(max(child.get_fontsize(), text))
    for legend in fig.legends:
        for t in legend.get_texts():
            t.set_fontsize(max(t.get_fontsize(), text))
    return fig


def texts(fig: Figure) -> list[Text]:
    """Every non-empty text a drawn ``fig`` shows (tick labels included)."""
    fig.canvas.draw()
    found = [t for t in fig.findobj(Text) if t.get_text().strip() and t.get_visible()]
    return found


# -- what each axis shows ---------------------------------------------------------------
# The paper states its PDE, its MPC and its study without units: the bar is [0, l] with
# l = 1, time is the PDE's own time unit, the state and the input are scaled. Its axes
# say so ("dimensionless"). The arm of DMOC is a mechanical system (mass, damping,
# stiffness in consistent units, :class:`~workbench.scenario.definition.Scenario`): its
# position is measured in bar lengths, like ζ.
#: Time of the PDE, the MPC and the arm.
TIME = "time t (dimensionless)"
#: The position along the bar.
ZETA = r"position $\zeta$ on the bar (dimensionless)"
#: The PDE's state.
STATE = r"state $x(\zeta, t)$ (dimensionless)"
#: The input of the PDE (29c).
INPUT = "input u (dimensionless)"
#: The arm's position, on the bar.
ARM = "arm position q (dimensionless, as ζ)"
#: A slack of the point-state constraint, in the state's scale.
SLACK = r"slack $\epsilon$ (dimensionless)"
#: A closed-loop cost (25).
COST = r"closed-loop cost $J_{cl}$ (dimensionless)"


def number_format(values) -> str:
    """One format spec for every number of a figure, chosen from their range.

    Fixed point with thousands separators and as many decimals as the smallest
    nonzero magnitude needs for three significant digits (``",.0f"`` for 480 and
    13 377); scientific (``".3e"``) for all when the values span beyond 1e-3 … 1e7.
    """
    mags = [abs(float(v)) for v in values if math.isfinite(float(v)) and float(v) != 0.0]
    if not mags:
        return ",.0f"
    lo, hi = min(mags), max(mags)
    if lo < 1e-3 or hi >= 1e7:
        return ".3e"
    decimals = max(0, 2 - math.floor(math.log10(lo)))
    return f",.{decimals}f"


# -- layout checks (what a test can see of a figure fit for a slide) ----------------------
def _drawn(fig: Figure):
    """Draw ``fig`` on an Agg canvas (a figure made without pyplot has none); its renderer."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    canvas.draw()
    return canvas.get_renderer()


def text_boxes(fig: Figure, renderer=None) -> list[tuple[str, object]]:
    """Every text ``fig`` shows, with its box in display pixels; a legend is one box.

    Tick labels count only for the ticks inside their axis's view (matplotlib keeps
    labels of the ticks it does not draw). The texts inside a legend are not listed
    one by one: the legend's frame is, named ``"legend: <first entry>"``. ``fig`` is
    drawn first unless the ``renderer`` of a drawing is given.
    """
    renderer = renderer or _drawn(fig)
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None]
    legends += list(fig.legends)
    in_legend = {id(t) for lg in legends for t in lg.findobj(Text)}
    ticks, shown = set(), []
    for ax in fig.axes:
        for axis in (ax.xaxis, ax.yaxis):
            lo, hi = sorted(axis.get_view_interval())
            span = hi - lo
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                for label in (tick.label1, tick.label2):
                    ticks.add(id(label))
                    loc = tick.get_loc()
                    inside = loc is not None and lo - 1e-9 * span <= loc <= hi + 1e-9 * span
                    if inside and tick.get_visible() and label.get_visible():
                        shown.append(label)
    for t in fig.findobj(Text):
        if id(t) not in ticks and id(t) not in in_legend and t.get_visible():
            shown.append(t)
    boxes = [
        (t.get_text(), t.get_window_extent(renderer))
        for t in shown
        if t.get_text().strip() and t.get_visible()
    ]
    for lg in legends:
        if lg.get_visible():
            first = lg.get_texts()[0].get_text() if lg.get_texts() else ""
            boxes.append((f"legend: {first}", lg.get_window_extent(renderer)))
    return boxes


def overlapping_texts(fig: Figure, tolerance: float = 1.0, renderer=None) -> list[tuple[str, str]]:
    """Pairs of texts of ``fig`` (see :func:`text_boxes`) whose boxes overlap.

    Two boxes overlap when they share more than ``tolerance`` pixels in both directions.
    """
    boxes = text_boxes(fig, renderer)
    found = []
    for i, (a, ba) in enumerate(boxes):
        for b, bb in boxes[i + 1 :]:
            dx = min(ba.x1, bb.x1) - max(ba.x0, bb.x0)
            dy = min(ba.y1, bb.y1) - max(ba.y0, bb.y0)
            if dx > tolerance and dy > tolerance:
                found.append((a, b))
    return found


def legends_outside(fig: Figure, tolerance: float = 1.0, renderer=None) -> list[str]:
    """The legends of ``fig`` that stick out of their axes, or out of the figure.

    A legend placed in its axes (the default anchor) must lie inside the axes; one
    anchored elsewhere (beside the axes, say) must lie inside the figure.
    """
    renderer = renderer or _drawn(fig)
    out = []
    fig_box = fig.bbox
    for ax in fig.axes:
        lg = ax.get_legend()
        if lg is None or not lg.get_visible():
            continue
        box = lg.get_window_extent(renderer)
        anchor = lg.get_bbox_to_anchor()
        in_axes = tuple(anchor.bounds) == tuple(ax.bbox.bounds)
        frame = ax.bbox if in_axes else fig_box
        if (
            box.x0 < frame.x0 - tolerance
            or box.y0 < frame.y0 - tolerance
            or box.x1 > frame.x1 + tolerance
            or box.y1 > frame.y1 + tolerance
        ):
            out.append(lg.get_texts()[0].get_text() if lg.get_texts() else repr(lg))
    for lg in fig.legends:
        box = lg.get_window_extent(renderer)
        if box.x0 < -tolerance or box.y0 < -tolerance or box.x1 > fig_box.x1 + tolerance:
            out.append(repr(lg))
    return out


def layout_problems(fig: Figure) -> list[str]:
    """What a test can see wrong in ``fig``'s layout, drawn once: texts that overlap
    (:func:`overlapping_texts`) and legends outside (:func:`legends_outside`)."""
    renderer = _drawn(fig)
    problems = [f"{a!r} overlaps {b!r}" for a, b in overlapping_texts(fig, renderer=renderer)]
    problems += [f"legend outside: {x!r}" for x in legends_outside(fig, renderer=renderer)]
    return problems


def png_size(png: bytes) -> tuple[int, int]:
    """Width and height in pixels of a PNG image, from its header."""
    if png[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("png must be the bytes of a PNG image")
    return int.from_bytes(png[16:20], "big"), int.from_bytes(png[20:24], "big")
