r"""Interactive ipywidgets panels for the notebooks: sliders → workbench → redraw.

Each panel function builds a :class:`Panel`: a column of controls, a readout of the
numbers that matter (the optimal cost, the largest input, …) and the figures. Moving a
control re-solves through the public workbench API and redraws; sliders fire when they
are released (``continuous_update=False``), and the expensive closed-loop panels wait
for their *Run* button. This module holds **no model code**: every number comes from
:mod:`workbench.dmoc`, :mod:`workbench.modal.galerkin`, :mod:`workbench.plant`,
:mod:`workbench.mpc`, :mod:`workbench.policy` or :mod:`workbench.report`, and every
figure from :mod:`workbench.plots` (plus two small plotting helpers here:
:class:`PlanFigure`, which redraws an MMPC plan in place for the 150 ms slider target,
and :func:`plot_decision`).

Every panel computes and draws its default result when it is built. Displayed in a
notebook it shows as the live widget, and carries the default figure as a static
``image/png`` too, so that an executed notebook shows the figures where no widget
manager runs (GitHub, nbviewer, an HTML export without widget state).

==========================  ===============================================  ===========
panel                        controls                                          re-solve
==========================  ===============================================  ===========
:func:`dmoc_panel`           α, M, C, K, start, end, N_d                       DMOC (10)
:func:`galerkin_panel`       κ, η, n_modes                                     open loop
:func:`mpc_panel`            κ, η, n_modes, N, Q, R, u and x bounds, ζ_c,      MMPC (26)
                             slack weights ρ, σ, actuator position, cost modes
:func:`decision_panel`       w, arm mass, α, start position, Q                 policy (30)
:func:`closed_loop_panel`    w, arm mass, κ, η, steps (*Run* button)           closed loop
:func:`study_panel`          κ, η, w, Q, R, n_modes, steps (*Run* button)      paper study
==========================  ===============================================  ===========

Programmatic use (what the tests do)::

    panel = mpc_panel()
    panel.numbers["cost"]                    # the default optimal cost
    panel.controls["eta"].value = 2.0        # re-solves, as a slider release would
    panel.set(R=0.1, horizon=30)             # several values, one re-solve
    panel.run()                              # what the Run button does
"""

from __future__ import annotations

import base64
import html
import io
import math
import struct
import time
import zlib
from collections.abc import Callable, Mapping
from contextlib import contextmanager

import ipywidgets as W
import numpy as np
from matplotlib.figure import Figure

from workbench.core.errors import InfeasibleError, SolveError

#: Size at which a panel's figure is shown, in CSS pixels per inch of the figure.
DISPLAY_DPI = 72
#: Resolution of the panels' PNG figures (dots per inch): twice :data:`DISPLAY_DPI`, so
#: that a figure is sharp on a high-resolution screen (two device pixels per CSS pixel).
DPI = 2 * DISPLAY_DPI

_SLIDER = {"continuous_update": False, "style": {"description_width": "9em"}}
_LAYOUT = W.Layout(width="28em")
#: A range slider shows two values: a wider slider, so that its readout is not clipped.
_RANGE_LAYOUT = W.Layout(width="34em")


# -- the panel --------------------------------------------------------------------------
class Panel:
    """Controls, a readout and figures, kept in step by one compute function.

    Parameters
    ----------
    title : str
        Heading shown above the controls.
    controls : mapping of str to ipywidgets.ValueWidget
        The inputs, by the keyword name ``compute`` takes.
    compute : callable
        ``compute(**values) -> (numbers, figures, result)``: ``numbers`` is a dict of the
        reported values (floats or short strings), ``figures`` a list of matplotlib
        Figures, ``result`` whatever the panel's user may want to inspect.
    button : str, optional
        If given, the panel re-computes only when this button is pressed (or
        :meth:`run` is called), not on every control change.

    Attributes
    ----------
    controls : dict
        The control widgets by name.
    numbers : dict
        The numbers of the last successful compute.
    result : object
        The last result returned by ``compute``.
    figures : list of Figure
        The last figures.
    error : str or None
        The message of the last failed compute (the readout shows it), else None.
    updates : int
        Number of computes so far (the default one included).
    elapsed : float
        Wall time of the last compute plus redraw, in seconds.
    widget : ipywidgets.VBox
        The whole panel, for embedding in a larger layout.
    alt : str or None
        Alt text of the static figure; by default the title and the readout's numbers.
    """

    def __init__(
        self,
        title: str,
        controls: Mapping[str, W.ValueWidget],
        compute: Callable,
        button: str | None = None,
    ) -> None:
        self.title = title
        self.alt: str | None = None
        self.controls = dict(controls)
        self._compute = compute
        self.numbers: dict = {}
        self.result = None
        self.figures: list[Figure] = []
        self.error: str | None = None
        self.updates = 0
        self.elapsed = math.nan
        self._png: list[bytes] = []
        self._widths: list[int] = []
        self._hold = False
        self.readout = W.HTML(layout=W.Layout(min_width="20em"))
        self.images = W.VBox()
        self.button = None
        self._button_text = button
        items = list(self.controls.values())
        if button is not None:
            self.button = W.Button(description=button, button_style="primary", icon="play")
            self.button.on_click(lambda _: self.run())
            items.append(self.button)
        else:
            for control in self.controls.values():
                control.observe(self._changed, names="value")
        header = W.HTML(f"<b>{html.escape(title)}</b>")
        self.widget = W.VBox(
            [header, W.HBox([W.VBox(items), self.readout]), self.images],
            layout=W.Layout(border="1px solid #ddd", padding="6px"),
        )
        self.widget.add_class("workbench-panel")
        self.run()

    # -- computing ------------------------------------------------------------------------
    @property
    def values(self) -> dict:
        """The current control values by name."""
        return {name: c.value for name, c in self.controls.items()}

    def _changed(self, change) -> None:
        if not self._hold:
            self.run()

    @contextmanager
    def hold(self):
        """Change several controls with one compute at the end."""
        self._hold = True
        try:
            yield self
        finally:
            self._hold = False
        self.run()

    def set(self, **values) -> Panel:
        """Set controls by name and compute once. Returns the panel."""
        unknown = sorted(set(values) - set(self.controls))
        if unknown:
            raise ValueError(f"unknown control(s) {unknown}; this panel has {list(self.controls)}")
        with self.hold():
            for name, value in values.items():
                self.controls[name].value = value
        return self

    def run(self):
        """Compute with the current values and redraw; returns the result.

        A bad combination of values (a :class:`ValueError`, an infeasible or failed
        solve) does not raise: the readout shows the message and :attr:`error` holds it,
        and the figures stay as they were.
        """
        t0 = time.perf_counter()
        if self.button is not None:
            self.button.disabled = True
            self.button.description = "running…"
        try:
            numbers, figures, result = self._compute(**self.values)
        except (ValueError, SolveError, InfeasibleError) as exc:
            self.error = f"{type(exc).__name__}: {exc}"
            self.readout.value = (
                f"<span style='color:#b00'>{html.escape(self.error)}</span>"
                "<br><i>(figures show the last valid result)</i>"
            )
        else:
            self.error = None
            self.numbers, self.figures, self.result = dict(numbers), list(figures), result
            self._png = [figure_png(f) for f in self.figures]
            self._widths = [display_width(f) for f in self.figures]
            self._draw()
        finally:
            if self.button is not None:
                self.button.disabled = False
                self.button.description = self._button_text
        self.updates += 1
        self.elapsed = time.perf_counter() - t0
        return self.result

    def _draw(self) -> None:
        self.readout.value = readout_html(self.numbers)
        old = list(self.images.children)
        if len(old) == len(self._png):
            for img, png, width in zip(old, self._png, self._widths, strict=True):
                img.value = png
                img.width = str(width)
        else:
            self.images.children = [
                W.Image(value=png, format="png", width=str(width), layout=_IMAGE_LAYOUT)
                for png, width in zip(self._png, self._widths, strict=True)
            ]

    # -- display ---------------------------------------------------------------------------
    def _repr_mimebundle_(self, include=None, exclude=None):
        bundle = self.widget._repr_mimebundle_(include=include, exclude=exclude) or {}
        bundle = dict(bundle)
        text = ", ".join(f"{k} = {_fmt(v)}" for k, v in self.numbers.items())
        bundle["text/plain"] = f"{self.title}: {text}"
        if self._png:
            bundle["image/png"] = base64.b64encode(stack_png(self._png)).decode("ascii")
            alt = self.alt or f"{self.title}, figures of the default result: {text}"
            # shown at DISPLAY_DPI: the PNG's pixels are twice as dense as the screen's
            return bundle, {"image/png": {"alt": alt, "width": max(self._widths)}}
        return bundle

    def __repr__(self) -> str:
        return f"<Panel {self.title!r}: {len(self.controls)} controls, {self.updates} updates>"


# -- rendering helpers ------------------------------------------------------------------
class AltImage:
    """A figure shown as a PNG with alt text, for screen readers and text-only exports.

    Displayed in a notebook it is an ``<img alt=...>`` (``text/html``), with the same PNG
    as ``image/png`` (its metadata carries the alt text too) and the alt text as
    ``text/plain``. Build it with :func:`image`.
    """

    def __init__(self, png: bytes, alt: str) -> None:
        if not isinstance(alt, str) or not alt.strip():
            raise ValueError("alt must be a non-empty description of the figure")
        self.png, self.alt = png, alt.strip()

    def _repr_mimebundle_(self, include=None, exclude=None):
        data = base64.b64encode(self.png).decode("ascii")
        tag = (
            f'<img src="data:image/png;base64,{data}" alt="{html.escape(self.alt)}" '
            'style="max-width: 100%; height: auto;">'
        )
        bundle = {"image/png": data, "text/html": tag, "text/plain": self.alt}
        return bundle, {"image/png": {"alt": self.alt}}


def image(fig: Figure, alt: str, dpi: int = 100) -> AltImage:
    """``fig`` as a PNG with the alt text ``alt`` (a sentence saying what it shows)."""
    return AltImage(figure_png(fig, dpi=dpi), alt)


_IMAGE_LAYOUT = {"max_width": "100%", "height": "auto"}


def display_width(fig: Figure) -> int:
    """The width, in CSS pixels, at which a panel shows ``fig``: :data:`DISPLAY_DPI` per inch.

    Its PNG (:func:`figure_png`, :data:`DPI`) has twice as many pixels.
    """
    return round(fig.get_figwidth() * DISPLAY_DPI)


#: zlib level of the panels' PNGs. Level 1 takes about a third of the encoding time of
#: Pillow's default 6, for about 15 % more bytes: most of a slider release was the encoding
#: (``benchmarks/panels.py``).
PNG_COMPRESS_LEVEL = 1


def figure_png(fig: Figure, dpi: int = DPI) -> bytes:
    """The figure as PNG bytes, by default at :data:`DPI` (twice the display density),
    compressed at :data:`PNG_COMPRESS_LEVEL`.

    A figure that renders itself (a ``panel_png()`` method on the figure, as the
    :class:`~workbench.panels.PlanFigure`'s has: it blits) is asked to, at its own dpi.
    """
    render = getattr(fig, "panel_png", None)
    if render is not None and dpi == fig.dpi:
        return render()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, pil_kwargs={"compress_level": PNG_COMPRESS_LEVEL})
    return buf.getvalue()


def rgba_png(rgba) -> bytes:
    """An RGBA image (an ``(h, w, 4)`` uint8 buffer, as an Agg canvas's ``buffer_rgba()``)
    as PNG bytes: no row filter, zlib at :data:`PNG_COMPRESS_LEVEL`.

    Written here with :mod:`zlib` rather than Pillow: Pillow's encoder filters every
    row (about three quarters of its time for a panel's figure), which the mostly flat
    white of a plot does not need: a quarter of the time for about the same bytes.
    """
    rgba = np.ascontiguousarray(rgba, dtype=np.uint8)
    height, width, channels = rgba.shape
    if channels != 4:
        raise ValueError(f"rgba must have 4 channels, not {channels}")
    rows = np.empty((height, 1 + 4 * width), dtype=np.uint8)
    rows[:, 0] = 0  # filter type None on every row
    rows[:, 1:] = rgba.reshape(height, 4 * width)
    header = struct.pack(">IIBBBBB", width, height, 8, 6, 0, 0, 0)  # 8-bit RGBA
    data = zlib.compress(rows.data, PNG_COMPRESS_LEVEL)
    return b"".join(
        [b"\x89PNG\r\n\x1a\n", _chunk(b"IHDR", header), _chunk(b"IDAT", data), _chunk(b"IEND")]
    )


def _chunk(kind: bytes, data: bytes = b"") -> bytes:
    crc = zlib.crc32(data, zlib.crc32(kind))
    return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", crc)


def stack_png(images: list[bytes]) -> bytes:
    """Several PNG images stacked vertically into one (the static fallback of a panel)."""
    if len(images) == 1:
        return images[0]
    import matplotlib.image as mpimg

    arrays = [mpimg.imread(io.BytesIO(b), format="png") for b in images]
    width = max(a.shape[1] for a in arrays)
    padded = []
    for a in arrays:
        rgba = a if a.shape[2] == 4 else np.dstack([a, np.ones(a.shape[:2])])
        pad = np.ones((rgba.shape[0], width - rgba.shape[1], 4))
        padded.append(np.hstack([rgba, pad]))
    buf = io.BytesIO()
    mpimg.imsave(buf, np.vstack(padded), format="png")
    return buf.getvalue()


def _fmt(v) -> str:
    if isinstance(v, float | np.floating):
        return f"{v:.6g}"
    return str(v)


def readout_html(numbers: Mapping) -> str:
    """The numbers of a panel as a small HTML table."""
    rows = "".join(
        f"<tr><td style='padding-right:1em'>{html.escape(str(k))}</td>"
        f"<td style='font-family:monospace' class='wb-{html.escape(_slug(k))}'>"
        f"{html.escape(_fmt(v))}</td></tr>"
        for k, v in numbers.items()
    )
    return f"<table class='wb-readout'>{rows}</table>"


def _slug(name) -> str:
    return "".join(ch if ch.isalnum() else "-" for ch in str(name))


def problem_summary(problem) -> str:
    """Size of a CVXPY problem: scalar variables, constraints and parameters, one per line."""
    m = problem.size_metrics
    params = problem.parameters()
    lines = [
        f"variables     {len(problem.variables()):4d}  ({m.num_scalar_variables} scalars)",
        f"constraints   {len(problem.constraints):4d}  ({m.num_scalar_eq_constr} scalar "
        f"equalities, {m.num_scalar_leq_constr} scalar inequalities)",
        f"parameters    {len(params):4d}  ({sum(int(np.prod(p.shape)) for p in params)} "
        f"scalars: {', '.join(p.name() for p in params)})",
        f"is DPP        {problem.is_dpp()}",
    ]
    return "\n".join(lines)


def float_slider(description: str, value: float, lo: float, hi: float, step: float, fmt=".3"):
    """A slider of a real value in [lo, hi], shown with ``fmt``.

    ``fmt`` is a d3-format spec (the browser formats the readout). Without a type
    letter (``".3"``) it is ``~g``: significant digits with the insignificant zeros
    trimmed ("−9", not "−9.00", so that a range's readout fits). The minimum is moved
    up by less than a step if need be (:func:`on_grid`), so that ``value`` is on the
    slider's grid ``lo + k step`` and a slider released at the default lands on it again.
    """
    lo = on_grid(value, lo, step)
    return W.FloatSlider(
        value=value,
        min=lo,
        max=hi,
        step=step,
        description=description,
        readout_format=fmt,
        layout=_LAYOUT,
        **_SLIDER,
    )


def log_slider(description: str, value: float, lo: int, hi: int, step: float = 0.1):
    """A slider of a positive value from 10**lo to 10**hi, on a log scale.

    ``log10(value)`` is put on the grid ``lo + k step`` (see :func:`float_slider`).
    """
    lo = on_grid(math.log10(value), lo, step)
    return W.FloatLogSlider(
        value=value,
        base=10,
        min=lo,
        max=hi,
        step=step,
        description=description,
        readout_format=".3",
        layout=_LAYOUT,
        **_SLIDER,
    )


def int_slider(description: str, value: int, lo: int, hi: int, step: int = 1):
    """A slider of an integer in [lo, hi]."""
    return W.IntSlider(
        value=value, min=lo, max=hi, step=step, description=description, layout=_LAYOUT, **_SLIDER
    )


def range_slider(description: str, value: tuple[float, float], lo: float, hi: float, step: float):
    """A slider of a (low, high) pair within [lo, hi], the low value on its grid."""
    lo = on_grid(value[0], lo, step)
    return W.FloatRangeSlider(
        value=tuple(value),
        min=lo,
        max=hi,
        step=step,
        description=description,
        readout_format=".3",
        layout=_RANGE_LAYOUT,
        **_SLIDER,
    )


def on_grid(value: float, lo: float, step: float) -> float:
    """The slider minimum nearest ``lo`` (not below it) whose grid holds ``value``.

    A slider moves in steps from its minimum, ``lo + k step``; a default off that grid
    (the paper's η = 1.6631 on a 0.01 grid from 0) cannot be returned to once the
    slider has moved. Returns ``lo`` when ``value`` is on its grid (to 1e-9 of a step),
    else ``lo`` shifted up by less than a step so that it is.
    """
    k = (value - lo) / step
    if not math.isfinite(k) or k < 0 or abs(k - round(k)) <= 1e-9:
        return lo  # on the grid already, or below the slider's range (which clamps it)
    return value - math.floor(k) * step


__all__ = [
    "DISPLAY_DPI",
    "DPI",
    "AltImage",
    "float_slider",
    "int_slider",
    "log_slider",
    "range_slider",
    "Panel",
    "figure_png",
    "image",
    "problem_summary",
    "display_width",
    "on_grid",
    "readout_html",
    "rgba_png",
    "stack_png",
]
