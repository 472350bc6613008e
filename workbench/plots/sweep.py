r"""Heat maps of a sweep: the closed-loop cost, and the benefit of moving the actuator.

These functions only consume the DataFrame of :func:`~workbench.sweeps.sweep`. The maps
are drawn over the first two grid fields; if the grid has more fields, the map shows the
slice at the first value of each of the others (the title says which).

The benefit of moving at a grid point is

.. math::

    b = \frac{J_{cl}^{fixed} - J_{cl}^{switching}}{J_{cl}^{fixed}},

the fraction of the fixed actuator's closed-loop cost that the switching policy (30)
saves, both starting from the same scenario. :math:`b > 0` (blue): moving pays.
"""

from __future__ import annotations

import numpy as np
from matplotlib.colors import LogNorm, TwoSlopeNorm
from matplotlib.figure import Figure

from workbench.plots.style import number_format
from workbench.sweeps.runner import COLUMNS, benefit_of_moving


def grid_fields(df) -> list[str]:
    """The grid fields of a sweep's rows: every column that is not a result column."""
    fields = [c for c in df.columns if c not in COLUMNS]
    if not fields:
        raise ValueError("the DataFrame has no grid fields; is it the result of wb.sweep?")
    return fields


def _slice(df, fields):
    """Rows at the first value of every field after the first two; and a note on it."""
    note = []
    for f in fields[2:]:
        first = df[f].iloc[0]
        df = df[df[f] == first]
        note.append(f"{f} = {first:g}" if isinstance(first, float) else f"{f} = {first}")
    return df, (" (at " + ", ".join(note) + ")") if note else ""


def _axes_values(df, fields):
    x = list(dict.fromkeys(df[fields[0]]))
    y = list(dict.fromkeys(df[fields[1]])) if len(fields) > 1 else [None]
    return x, y


def _grid(df, fields, column, x, y):
    Z = np.full((len(y), len(x)), np.nan)
    for _, r in df.iterrows():
        i = y.index(r[fields[1]]) if len(fields) > 1 else 0
        j = x.index(r[fields[0]])
        v = r[column]
        Z[i, j] = np.nan if v is None else float(v)
    return Z


def _label(v) -> str:
    return f"{v:.5g}" if isinstance(v, float) else str(v)


def _draw(ax, Z, x, y, fields, norm, cmap, label, fig, fmt):
    mesh = ax.imshow(Z, origin="lower", aspect="auto", norm=norm, cmap=cmap)
    ax.set_xticks(range(len(x)), [_label(v) for v in x], rotation=45, ha="right")
    ax.set_xlabel(fields[0])
    if len(fields) > 1:
        ax.set_yticks(range(len(y)), [_label(v) for v in y])
        ax.set_ylabel(fields[1])
    else:
        ax.set_yticks([])
    for i in range(Z.shape[0]):
        for j in range(Z.shape[1]):
            v = Z[i, j]
            if np.isnan(v):
                text, color = "failed", "k"
            else:
                r, g, b, _ = mesh.cmap(mesh.norm(v))
                text, color = (
                    format(v, fmt),
                    "w" if 0.299 * r + 0.587 * g + 0.114 * b < 0.5 else "k",
                )
            ax.text(j, i, text, ha="center", va="center", fontsize=7, color=color)
    fig.colorbar(mesh, ax=ax, label=label)


def plot_map(
    df, column: str = "cost", log: bool | None = None, title: str | None = None
) -> Figure:
    """One heat map of ``column`` per policy over the first two grid fields.

    ``log`` (default: True for the cost) draws the colors on a log scale. Failed runs
    show as "failed".
    """
    fields = grid_fields(df)
    df, note = _slice(df, fields)
    policies = list(dict.fromkeys(df["policy"]))
    x, y = _axes_values(df, fields)
    log = column == "cost" if log is None else log
    ok = df[df["status"] == "ok"]
    values = ok[column].astype(float)
    norm = None
    if log and (values > 0).any():
        pos = values[values > 0]
        norm = LogNorm(pos.min(), pos.max()) if pos.min() < pos.max() else None
    fmt = number_format(values)  # one format for every cell of every map
    fig = Figure(figsize=(5.2 * len(policies), 4.2), layout="constrained")
    for k, policy in enumerate(policies):
        ax = fig.add_subplot(1, len(policies), k + 1)
        Z = _grid(ok[ok["policy"] == policy], fields, column, x, y)
        _draw(ax, Z, x, y, fields, norm, "viridis", column, fig, fmt)
        ax.set_title(policy)
    fig.suptitle((title or column) + note)
    return fig


def plot_cost_map(df, title: str = "Closed-loop cost J_cl") -> Figure:
    """Heat maps of the closed-loop cost :math:`J_{cl}`, one per policy (log colors)."""
    return plot_map(df, "cost", log=True, title=title)


def plot_benefit_map(
    df, title: str = "Benefit of moving: (J_fixed − J_switching) / J_fixed"
) -> Figure:
    """Heat map of the relative benefit of moving over the first two grid fields.

    Blue where switching beats the fixed actuator at the same start, red where it loses;
    "failed" where either run has no result.
    """
    fields = grid_fields(df)
    df, note = _slice(df, fields)
    wide = benefit_of_moving(df)
    x, y = _axes_values(df, fields)
    Z = _grid(wide, fields, "benefit", x, y)
    fig = Figure(figsize=(6.2, 4.6), layout="constrained")
    ax = fig.add_subplot()
    finite = Z[np.isfinite(Z)]
    span = float(np.max(np.abs(finite))) if finite.size else 1.0
    norm = TwoSlopeNorm(0.0, -span or -1.0, span or 1.0)
    _draw(ax, Z, x, y, fields, norm, "RdBu", "benefit b", fig, ".0%")
    ax.set_title(title + note, fontsize=10)
    return fig
