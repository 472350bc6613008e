r"""The open-loop convergence study: modal models and finite-element plants side by side.

One open-loop experiment (:func:`sweep_inputs`: a bounded input, the actuator sweeping
the bar) is run on the modal models (§II-B, II-C) with N modes, on the finite-element
plants with n nodes, and on a many-mode series. :func:`open_loop_study` measures the
:math:`L^2` and point-value errors between them,

.. math::

    \|x_a - x_b\|_{L^2}^2 = \|x_a\|^2 - 2\,(x_a, x_b) + \|x_b\|^2,

and :class:`ConvergenceStudy` holds the errors and their observed orders in N and in the
element size h.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from workbench.core import paper
from workbench.core import validate as check
from workbench.modal.galerkin import modal_model
from workbench.modal.pde import ReactionDiffusion
from workbench.plant.plants import FiniteElementPlant, ModalPlant


def sweep_inputs(
    steps: int = 150,
    dt: float = paper.SAMPLE_TIME,
    amplitude: float = 9.0,
    start: float = 0.1,
    end: float = 0.9,
) -> tuple[np.ndarray, np.ndarray]:
    r"""An open-loop test signal: a smooth bounded input and an actuator sweeping the bar.

    .. math::

        u_i = a \sin\!\big(3\pi\, i / T\big), \qquad
        q_i = q_\text{start} + (q_\text{end} - q_\text{start})\, \frac{i}{T - 1},
        \qquad i = 0, \dots, T - 1,

    so :math:`|u_i| \le a` (the paper's bound is 9) and the actuator moves every step.
    Returns ``(u, positions)``, each of shape (steps,).
    """
    T = check.integer_at_least("steps", steps, 2)
    check.positive("dt", dt)
    check.finite("amplitude", amplitude)
    check.finite("start", start)
    check.finite("end", end)
    i = np.arange(T)
    return amplitude * np.sin(3 * np.pi * i / T), start + (end - start) * i / (T - 1)


def _fit_rate(x: np.ndarray, err: np.ndarray) -> float:
    """Least-squares slope of log(err) against log(x) (the observed convergence order)."""
    return float(np.polyfit(np.log(x), np.log(err), 1)[0])


@dataclass(frozen=True)
class ConvergenceStudy:
    r"""Open-loop agreement of the modal models and the finite-element plant.

    All errors are the maximum over the sample times :math:`t_0, \dots, t_T`.

    Attributes
    ----------
    t : ndarray, shape (T+1,)
        Sample times, in time units.
    u, positions : ndarray, shape (T,)
        The input and actuator path used.
    scale : float
        :math:`\max_i \|x(\cdot, t_i)\|_{L^2}` of the reference, to read errors relatively.
    mode_counts : ndarray of int
        Numbers of modes N of the modal models compared.
    mode_l2_error : ndarray
        :math:`\|x_N - x_\text{FE}\|_{L^2}` against the finest finite-element plant.
    mode_tail : ndarray
        :math:`\|x_N - x_\text{ref}\|_{L^2}` against the ``reference_modes``-mode series
        (Parseval: the norm of the neglected coordinates; it shares the eigenfunctions).
    mode_point_error : ndarray
        :math:`|x_N(\zeta_c) - x_\text{FE}(\zeta_c)|` at the constraint point.
    node_counts : ndarray of int
        Grids of the finite-element plants compared.
    node_modal_error : ndarray
        Euclidean error of the first ``n_compare`` modal coordinates of the plant against
        the exact ones (those of the ``n_compare``-mode model, exact in open loop).
    node_l2_error : ndarray
        :math:`\|x_h - x_\text{ref}\|_{L^2}` against the ``reference_modes``-mode series.
    n_compare, reference_modes : int
        The controller's number of modes, and the size of the series reference.
    constraint_point : float
        :math:`\zeta_c`, in length units.
    z : ndarray, shape (n_z,)
        Grid of the stored profiles, in length units.
    reference_profile, model_profile : ndarray, shape (n_z, T+1)
        Profiles of the finest finite-element plant and of the ``n_compare``-mode model.
    """

    t: np.ndarray
    u: np.ndarray
    positions: np.ndarray
    scale: float
    mode_counts: np.ndarray
    mode_l2_error: np.ndarray
    mode_tail: np.ndarray
    mode_point_error: np.ndarray
    node_counts: np.ndarray
    node_modal_error: np.ndarray
    node_l2_error: np.ndarray
    n_compare: int
    reference_modes: int
    constraint_point: float
    z: np.ndarray
    reference_profile: np.ndarray
    model_profile: np.ndarray

    @property
    def mode_rate(self) -> float:
        """Observed order of the truncation error in N (about -1.5 for a point actuator)."""
        return _fit_rate(self.mode_counts, self.mode_tail)

    @property
    def spacing(self) -> np.ndarray:
        """Element sizes h of the finite-element grids, in length units."""
        return self.z[-1] / (self.node_counts - 1)

    @property
    def node_modal_rate(self) -> float:
        """Observed order in the element size h of the modal-coordinate error (about 2)."""
        return _fit_rate(self.spacing, self.node_modal_error)

    @property
    def node_l2_rate(self) -> float:
        """Observed order in h of the L2 profile error (1.5 with the actuator off the nodes)."""
        return _fit_rate(self.spacing, self.node_l2_error)

    def table(self) -> str:
        """The two convergence tables as plain text (modes, then grids)."""
        nodes = int(self.node_counts[-1])
        lines = [
            f"Modal models vs the finite-element plant ({nodes} nodes) and the "
            f"{self.reference_modes}-mode series; max over t, max ||x|| = {self.scale:.4g}",
            f"{'modes':>6} {'L2 vs FE':>11} {'L2 vs series':>13} {'relative':>10} "
            f"{'|x(zc)| err':>12}",
        ]
        for row in zip(
            self.mode_counts,
            self.mode_l2_error,
            self.mode_tail,
            self.mode_point_error,
            strict=True,
        ):
            N, e, tail, pe = row
            lines.append(
                f"{N:>6d} {e:>11.3e} {tail:>13.3e} {tail / self.scale:>10.2e} {pe:>12.3e}"
            )
        lines.append(f"observed order in N: {self.mode_rate:.2f}")
        lines.append("")
        lines.append(
            f"Finite-element plants vs the exact first {self.n_compare} modal coordinates "
            f"and the {self.reference_modes}-mode series"
        )
        lines.append(f"{'nodes':>6} {'h':>9} {'modal err':>11} {'L2 err':>11}")
        for N, h, em, el in zip(
            self.node_counts, self.spacing, self.node_modal_error, self.node_l2_error, strict=True
        ):
            lines.append(f"{N:>6d} {h:>9.2e} {em:>11.3e} {el:>11.3e}")
        lines.append(
            f"observed order in h: modal {self.node_modal_rate:.2f}, L2 {self.node_l2_rate:.2f}"
        )
        return "\n".join(lines)


def open_loop_study(
    pde: ReactionDiffusion,
    dt: float = paper.SAMPLE_TIME,
    steps: int = 150,
    f: Callable | None = None,
    mode_counts: tuple[int, ...] = (5, 10, 15, 30, 60, 120, 200),
    node_counts: tuple[int, ...] = (51, 101, 201, 401, 801),
    n_compare: int = 15,
    reference_modes: int = 2000,
    constraint_point: float = 0.41,
    n_z: int = 201,
) -> ConvergenceStudy:
    r"""Run the modal models and the finite-element plants on one open-loop experiment.

    The input and the sweeping actuator come from :func:`sweep_inputs`; the initial
    profile ``f`` defaults to the paper's :math:`\sin(\pi\zeta)`. Errors are measured as

    .. math::

        \|x_a - x_b\|_{L^2}^2 = \|x_a\|^2 - 2\,(x_a, x_b) + \|x_b\|^2,

    with the exact P1 norms and projections of :class:`FiniteElementPlant`, and
    Parseval's identity for modal states. The largest ``node_counts`` entry is the
    finite-element reference. With many nodes this takes a few seconds (the dense
    precomputation is :math:`O(n^3)`).
    """
    l = pde.length
    f = (lambda z: np.sin(np.pi * z / l)) if f is None else f
    u, q = sweep_inputs(steps, dt, start=0.1 * l, end=0.9 * l)
    zeta_c = float(pde.check_position("constraint_point", constraint_point))
    mode_counts = np.array(sorted(mode_counts), dtype=int)
    node_counts = np.array(sorted(node_counts), dtype=int)
    if reference_modes < max(mode_counts[-1], n_compare):
        raise ValueError(
            f"reference_modes must be >= the largest mode count {mode_counts[-1]} "
            f"and n_compare {n_compare}, got {reference_modes}"
        )

    series = ModalPlant(pde, dt, reference_modes).run(f, u, q).states.T  # (R, T+1)
    fe = {int(N): FiniteElementPlant(pde, dt, int(N)).run(f, u, q) for N in node_counts}
    ref = fe[int(node_counts[-1])]
    ref_norm2 = ref.l2_norms() ** 2

    mode_l2, mode_tail, mode_point = [], [], []
    for N in mode_counts:
        model = modal_model(pde, int(N), dt)
        X = model.simulate(model.project(f), u, q)
        cross = np.sum(ref.modal_coordinates(int(N)) * X, axis=0)
        mode_l2.append(np.sqrt(np.maximum(ref_norm2 - 2 * cross + np.sum(X**2, 0), 0)).max())
        tail2 = np.sum((X - series[:N]) ** 2, 0) + np.sum(series[N:] ** 2, 0)
        mode_tail.append(np.sqrt(tail2).max())
        mode_point.append(
            np.abs(model.point_functional(zeta_c) @ X - ref.point_values(zeta_c)).max()
        )

    compare = modal_model(pde, n_compare, dt)
    exact = compare.simulate(compare.project(f), u, q)
    node_modal, node_l2 = [], []
    for N in node_counts:
        run = fe[int(N)]
        node_modal.append(np.linalg.norm(run.modal_coordinates(n_compare) - exact, axis=0).max())
        cross = np.sum(run.modal_coordinates(reference_modes) * series, axis=0)
        sq = run.l2_norms() ** 2 - 2 * cross + np.sum(series**2, 0)
        node_l2.append(np.sqrt(np.maximum(sq, 0.0)).max())

    z = np.linspace(0.0, l, n_z)
    return ConvergenceStudy(
        t=ref.t,
        u=ref.u,
        positions=ref.positions,
        scale=float(np.sqrt(ref_norm2.max())),
        mode_counts=mode_counts,
        mode_l2_error=np.array(mode_l2),
        mode_tail=np.array(mode_tail),
        mode_point_error=np.array(mode_point),
        node_counts=node_counts,
        node_modal_error=np.array(node_modal),
        node_l2_error=np.array(node_l2),
        n_compare=int(n_compare),
        reference_modes=int(reference_modes),
        constraint_point=zeta_c,
        z=z,
        reference_profile=ref.profile(z),
        model_profile=compare.profile(exact, z),
    )
