r"""The interface both plants of :mod:`workbench.plant` share, and the record of a run.

``Plant`` holds the argument checks, the point value
:math:`x(\zeta) = \int_0^l \delta(\zeta - z)\,x(z)\,dz`, one exact zero-order-hold
step and a whole simulation (:meth:`Plant.run`); :class:`PlantRun` stores a simulation
and reads its states through the plant that made it.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from workbench.core import validate as check
from workbench.core.errors import ArgumentTypeError
from workbench.modal.pde import ReactionDiffusion

if TYPE_CHECKING:
    from workbench.plant.plants import FiniteElementPlant, ModalPlant


class Plant:
    """What every plant offers: argument checks and :meth:`run`; subclass it for your own."""

    pde: ReactionDiffusion
    dt: float
    dim: int

    def _check_state(self, s) -> np.ndarray:
        s = check.array("s", s, np.shape(s))
        if s.ndim not in (1, 2) or s.shape[-1] != self.dim:
            raise ValueError(f"s must have shape ({self.dim},) or (T, {self.dim}), got {s.shape}")
        return s

    def _check_modes(self, n_modes) -> int:
        return check.integer_at_least("n_modes", n_modes, 1)

    def _sample(self, f: Callable, z: np.ndarray) -> np.ndarray:
        if not callable(f):
            raise ArgumentTypeError("f must be a callable profile f(z)")
        return check.array("f(z)", f(z), z.shape, allow_scalar=True)

    def point_value(self, s, zeta: float):
        r"""The point-state value :math:`x(\zeta) = \int_0^l \delta(\zeta - z)\,x(z)\,dz`.

        A float for a single state (dim,), shape (T,) for stacked states (T, dim). On a
        domain (the plate) ``zeta`` is one point (dimension,).
        """
        zeta = self.pde.check_position("zeta", zeta)
        if zeta.ndim != self._point_ndim:
            raise ValueError(f"zeta must be a single position, got shape {zeta.shape}")
        v = self.profile(s, zeta[None])
        return float(v[0]) if v.ndim == 1 else v[0]

    def step(self, s: np.ndarray, u: float, q: float) -> np.ndarray:
        """One exact zero-order-hold step of length ``dt``: input ``u`` held, actuator at ``q``.

        ``q`` is a float on the bar, one point (dimension,) on a domain (the plate's
        :class:`~workbench.plant.plants.ModalPlant`).
        """
        s = self._check_state(s)
        if s.ndim != 1:
            raise ValueError(f"s must be one state of shape ({self.dim},), got {s.shape}")
        u = check.finite("u", u)
        q = self.pde.check_position("q", q)
        if q.ndim != self._point_ndim:
            raise ValueError(f"q must be a single position, got shape {q.shape}")
        return self._step(s, u, float(q) if q.ndim == 0 else q)

    @property
    def _point_ndim(self) -> int:
        """0 on the bar (a position is a float), 1 on a domain (a point (dimension,))."""
        return 0 if self.pde.dimension == 1 else 1

    def run(self, f: Callable, u, positions) -> PlantRun:
        r"""Simulate from the profile ``f`` with inputs ``u`` (T,) held over each step.

        ``positions`` is the actuator position during each step, shape (T,), or a float
        for a fixed actuator. Returns a :class:`PlantRun` with the states at
        :math:`t_i = i h`, :math:`i = 0, \dots, T`.
        """
        u = np.atleast_1d(check.array("u", u, np.shape(u)))
        if u.ndim != 1 or u.size == 0:
            raise ValueError(f"u must be a non-empty 1-D sequence of finite inputs, got {u!r}")
        q = self.pde.check_position("positions", positions)
        if q.ndim > 0 and q.shape != u.shape:
            raise ValueError(
                f"positions must be a float or have the shape of u {u.shape}, got {q.shape}"
            )
        q = np.broadcast_to(q, u.shape)
        states = np.empty((u.size + 1, self.dim))
        states[0] = self.initial_state(f)
        for i in range(u.size):
            states[i + 1] = self._step(states[i], float(u[i]), float(q[i]))
        return PlantRun(
            plant=self,
            t=readonly(np.arange(u.size + 1) * self.dt),
            u=readonly(u.copy()),
            positions=readonly(np.array(q)),
            states=readonly(states),
        )


def readonly(a: np.ndarray) -> np.ndarray:
    """Mark ``a`` read-only and return it (a run's records are never changed in place)."""
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class PlantRun:
    """A plant simulation of ``T`` steps.

    Attributes
    ----------
    plant : FiniteElementPlant or ModalPlant
        The plant that produced the run (used to read the states).
    t : ndarray, shape (T+1,)
        Sample times :math:`t_i = i h`, in time units.
    u : ndarray, shape (T,)
        Input held over step i (source strength, state × length / time).
    positions : ndarray, shape (T,)
        Actuator position held over step i, in length units.
    states : ndarray, shape (T+1, dim)
        Plant states at the sample times: nodal values or modal coordinates.
    """

    plant: FiniteElementPlant | ModalPlant
    t: np.ndarray
    u: np.ndarray
    positions: np.ndarray
    states: np.ndarray

    def modal_coordinates(self, n_modes: int) -> np.ndarray:
        """L2 projections onto the first ``n_modes`` eigenfunctions, shape (n_modes, T+1)."""
        return self.plant.modal_coordinates(self.states, n_modes)

    def profile(self, z) -> np.ndarray:
        """Profile values on the points ``z``, shape (len(z), T+1)."""
        return self.plant.profile(self.states, z)

    def point_values(self, zeta: float) -> np.ndarray:
        r"""Point values :math:`x(\zeta, t_i)`, shape (T+1,)."""
        return self.plant.point_value(self.states, zeta)

    def l2_norms(self) -> np.ndarray:
        r""":math:`\|x(\cdot, t_i)\|_{L^2(0,l)}`, shape (T+1,)."""
        return self.plant.l2_norm(self.states)
