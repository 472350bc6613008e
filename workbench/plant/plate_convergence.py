r"""The plate's open-loop spillover study: the modal model against the Q1 plant.

The bar's study (:mod:`workbench.plant.convergence`) on the rectangle (issue 25). One
open-loop experiment, the bar's :func:`~workbench.plant.convergence.sweep_inputs` (a
bounded input :math:`u_i = a\sin(3\pi i/T)`) with the actuator's point sweeping the plate
on a straight line (each axis as the bar's sweep), runs on

* the plate's modal model with n modes (:func:`~workbench.modal.galerkin.modal_model`),
* the Q1 plant :class:`~workbench.plant.plate.PlateFiniteElementPlant` on refining
  grids :math:`(n_1, n_2)`,

and :func:`plate_open_loop_study` measures, at every sample time,

* the model's :math:`L^2` distance to the finest plant's field, exactly from the plant's
  projections and its mass matrix,
  :math:`\|x_n - x_h\|^2 = \|x_h\|^2 - 2\,(x_n, x_h) + \|x_n\|^2` (Parseval for the modal
  state): what the n modes miss (spillover) plus the finest grid's error;
* the model's point-value error at the constraint point;
* each grid's error in the first ``n_compare`` modal coordinates against the
  ``n_compare``-mode model, which is exact for them in open loop (the modes are decoupled
  and the zero-order hold is exact): the plant's own discretization error, of order
  :math:`h^2`.

:class:`PlateConvergenceStudy` holds the errors (maxima over the run) and their orders.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from workbench.core import paper
from workbench.core import validate as check
from workbench.modal.galerkin import modal_model
from workbench.modal.pde import ReactionDiffusion
from workbench.modal.rectangle import Rectangle
from workbench.plant.convergence import sweep_inputs
from workbench.plant.plate import PlateFiniteElementPlant


def _rate(x: np.ndarray, err: np.ndarray) -> float:
    """Least-squares slope of log(err) against log(x), as the bar's study fits it."""
    return float(np.polyfit(np.log(x), np.log(err), 1)[0])


@dataclass(frozen=True)
class PlateConvergenceStudy:
    r"""Open-loop agreement of the plate's modal models and its Q1 plants.

    All errors are the maximum over the sample times :math:`t_0, \dots, t_T`.

    Attributes
    ----------
    t : ndarray, shape (T+1,)
        Sample times.
    u : ndarray, shape (T,)
        The input.
    positions : ndarray, shape (T, 2)
        The actuator's point over each step.
    scale : float
        :math:`\max_i \|x(\cdot, t_i)\|_{L^2}` of the finest plant, to read errors relatively.
    mode_counts : ndarray of int
        Numbers of modes n of the modal models compared.
    mode_l2_error : ndarray
        :math:`\|x_n - x_h\|_{L^2}` against the finest Q1 plant.
    mode_point_error : ndarray
        :math:`|x_n(\zeta_c) - x_h(\zeta_c)|` at the constraint point, against the finest.
    grids : ndarray of int, shape (k, 2)
        The grids :math:`(n_1, n_2)` of the Q1 plants, coarsest first.
    node_modal_error : ndarray
        Euclidean error of each plant's first ``n_compare`` modal coordinates against the
        ``n_compare``-mode model's (exact for them).
    n_compare : int
        Modes of that comparison.
    constraint_point : tuple of float
        :math:`\zeta_c`.
    lengths : tuple of float
        :math:`(L_1, L_2)`.
    """

    t: np.ndarray
    u: np.ndarray
    positions: np.ndarray
    scale: float
    mode_counts: np.ndarray
    mode_l2_error: np.ndarray
    mode_point_error: np.ndarray
    grids: np.ndarray
    node_modal_error: np.ndarray
    n_compare: int
    constraint_point: tuple[float, float]
    lengths: tuple[float, float]

    @property
    def spacing(self) -> np.ndarray:
        """Element size :math:`h_1 = L_1/(n_1 - 1)` of each grid (the grids refine both axes
        together)."""
        return self.lengths[0] / (self.grids[:, 0] - 1)

    @property
    def node_modal_rate(self) -> float:
        """Observed order in h of the modal-coordinate error (about 2)."""
        return _rate(self.spacing, self.node_modal_error)

    @property
    def node_modal_rates(self) -> np.ndarray:
        """The orders between successive grids, :math:`\\log(e_k/e_{k+1})/\\log(h_k/h_{k+1})`."""
        e, h = self.node_modal_error, self.spacing
        return np.log(e[:-1] / e[1:]) / np.log(h[:-1] / h[1:])

    @property
    def mode_rate(self) -> float:
        """Observed order in n of the model's L2 error against the finest plant."""
        return _rate(self.mode_counts, self.mode_l2_error)

    def table(self) -> str:
        """The two tables as plain text (modes, then grids)."""
        n1, n2 = (int(v) for v in self.grids[-1])
        lines = [
            f"Plate modal models vs the Q1 plant ({n1} x {n2} nodes); max over t, "
            f"max ||x|| = {self.scale:.4g}",
            f"{'modes':>6} {'L2 vs Q1':>11} {'relative':>10} {'|x(zc)| err':>12}",
        ]
        for n, e, pe in zip(
            self.mode_counts, self.mode_l2_error, self.mode_point_error, strict=True
        ):
            lines.append(f"{n:>6d} {e:>11.3e} {e / self.scale:>10.2e} {pe:>12.3e}")
        lines.append(f"observed order in n: {self.mode_rate:.2f}")
        lines.append("")
        lines.append(f"Q1 plants vs the exact first {self.n_compare} modal coordinates")
        lines.append(f"{'grid':>9} {'h1':>9} {'modal err':>11}")
        for (a, b), h, e in zip(self.grids, self.spacing, self.node_modal_error, strict=True):
            lines.append(f"{f'{a}x{b}':>9} {h:>9.2e} {e:>11.3e}")
        lines.append(f"observed order in h: {self.node_modal_rate:.2f}")
        return "\n".join(lines)


def plate_sweep_inputs(
    plate: Rectangle, steps: int = 150, dt: float = paper.SAMPLE_TIME, amplitude: float = 9.0
) -> tuple[np.ndarray, np.ndarray]:
    r"""The bar's :func:`~workbench.plant.convergence.sweep_inputs` on the plate.

    The input is the bar's; the point moves on a straight line, :math:`\zeta_1` from
    :math:`0.1 L_1` to :math:`0.9 L_1` (the bar's sweep) and :math:`\zeta_2` from
    :math:`0.25 L_2` to :math:`0.75 L_2`. Returns ``(u, positions)``, shapes (T,), (T, 2).
    """
    L1, L2 = plate.length_1, plate.length_2
    u, q1 = sweep_inputs(steps, dt, amplitude, start=0.1 * L1, end=0.9 * L1)
    _, q2 = sweep_inputs(steps, dt, amplitude, start=0.25 * L2, end=0.75 * L2)
    return u, np.column_stack([q1, q2])


def plate_open_loop_study(
    pde: ReactionDiffusion,
    dt: float = paper.SAMPLE_TIME,
    steps: int = 60,
    f: Callable | None = None,
    mode_counts: tuple[int, ...] = (5, 10, 20, 40, 80),
    grids: tuple = ((11, 7), (21, 13), (41, 25), (81, 49)),
    n_compare: int = 6,
    constraint_point=None,
) -> PlateConvergenceStudy:
    r"""Run the plate's modal models and Q1 plants on one open-loop experiment.

    ``pde`` is a :class:`~workbench.modal.pde.ReactionDiffusion` on a
    :class:`~workbench.modal.rectangle.Rectangle`. The input and path are
    :func:`plate_sweep_inputs`'; the initial profile ``f(zeta_1, zeta_2)`` defaults to
    :math:`\sin(\pi\zeta_1/L_1)\,(1 + \zeta_2/L_2)`, and ``constraint_point`` to
    :math:`(0.41 L_1, L_2/2)`. The last of ``grids`` is the reference. Errors as in the
    module docstring.
    """
    plate = pde.domain
    if not isinstance(plate, Rectangle):
        raise ValueError(
            "pde must be a ReactionDiffusion on a Rectangle (domain=Rectangle(...)), "
            f"got domain {plate!r}; for the bar use open_loop_study"
        )
    L1, L2 = plate.length_1, plate.length_2
    if f is None:

        def f(z1, z2):
            return np.sin(np.pi * z1 / L1) * (1.0 + z2 / L2)

    u, q = plate_sweep_inputs(plate, steps, dt)
    zc = (0.41 * L1, 0.5 * L2) if constraint_point is None else constraint_point
    zc = plate.check_position("constraint_point", zc)
    if zc.shape != (2,):
        raise ValueError(f"constraint_point must be one point (2,), got shape {zc.shape}")
    mode_counts = np.array(sorted(int(n) for n in mode_counts), dtype=int)
    grid_arr = np.array([np.broadcast_to(g, (2,)) for g in grids], dtype=int)
    grid_arr = grid_arr[np.argsort(grid_arr[:, 0], kind="stable")]
    n_compare = check.integer_at_least("n_compare", n_compare, 1)
    if len(grid_arr) < 1 or len(mode_counts) < 1:
        raise ValueError("mode_counts and grids must each hold at least one entry")

    runs = [
        PlateFiniteElementPlant(plate, pde.kappa, pde.eta, dt, tuple(int(v) for v in g)).run(
            f, u, q
        )
        for g in grid_arr
    ]
    ref = runs[-1]
    ref_norm2 = ref.l2_norms() ** 2
    ref_point = ref.point_values(zc)

    mode_l2, mode_point = [], []
    for n in mode_counts:
        model = modal_model(pde, int(n), dt)
        X = model.simulate(model.project(f), u, q)  # (n, T+1)
        cross = np.sum(ref.modal_coordinates(int(n)) * X, axis=0)
        mode_l2.append(np.sqrt(np.maximum(ref_norm2 - 2 * cross + np.sum(X**2, 0), 0)).max())
        mode_point.append(np.abs(model.point_functional(zc) @ X - ref_point).max())

    compare = modal_model(pde, n_compare, dt)
    exact = compare.simulate(compare.project(f), u, q)
    node_modal = [
        np.linalg.norm(run.modal_coordinates(n_compare) - exact, axis=0).max() for run in runs
    ]
    return PlateConvergenceStudy(
        t=ref.t,
        u=ref.u,
        positions=ref.positions,
        scale=float(np.sqrt(ref_norm2.max())),
        mode_counts=mode_counts,
        mode_l2_error=np.array(mode_l2),
        mode_point_error=np.array(mode_point),
        grids=grid_arr,
        node_modal_error=np.array(node_modal),
        n_compare=int(n_compare),
        constraint_point=(float(zc[0]), float(zc[1])),
        lengths=(float(L1), float(L2)),
    )


__all__ = ["PlateConvergenceStudy", "plate_open_loop_study", "plate_sweep_inputs"]
