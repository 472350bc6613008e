r"""The actuator arm (2) of the paper (§II-A): :math:`M\ddot q + C\dot q + Kq = u`.

:class:`Arm` holds the arm's physical constants. Its Lagrangian and non-conservative force

.. math::

    L(q, v) = \tfrac12 M v^2 - \tfrac12 K q^2, \qquad f = u - C v

are what DMOC (:mod:`workbench.dmoc`) discretizes and what the variational integrator
(:mod:`workbench.dmoc.integrator`) steps forward.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from workbench.core import validate as check


@dataclass(frozen=True)
class Arm:
    r"""The linear actuator arm (2), :math:`M\ddot q + C\dot q + Kq = u`.

    The paper writes the motor force of (2) as f; its DMOC example calls it u and
    keeps f = u − C v for the whole non-conservative force. This module follows the
    example.

    Parameters
    ----------
    mass : float
        Inertia :math:`M` > 0, in kg.
    damping : float
        Viscous damping :math:`C` ≥ 0, in N·s/m.
    stiffness : float
        Spring constant :math:`K` ≥ 0, in N/m.

    Any consistent set of units works; positions are then in the length unit of the
    PDE domain (the paper's bar has length 1) and forces in mass·length/time².
    """

    mass: float
    damping: float = 0.0
    stiffness: float = 0.0

    def __post_init__(self) -> None:
        # Store plain floats: a numpy scalar or an int is a number, a bool or str is not.
        object.__setattr__(self, "mass", check.positive("mass", self.mass))
        object.__setattr__(self, "damping", check.nonnegative("damping", self.damping))
        object.__setattr__(self, "stiffness", check.nonnegative("stiffness", self.stiffness))

    @classmethod
    def scaled(cls, L: float = 10.0) -> Arm:
        r"""The scaled arm of Fig. 2: :math:`M = 10L^2`, :math:`C = 10^{-3}L`, :math:`K = 2L`."""
        L = check.positive("L", L)
        return cls(mass=10.0 * L**2, damping=1e-3 * L, stiffness=2.0 * L)

    @property
    def natural_frequency(self) -> float:
        r"""Undamped natural frequency :math:`\omega = \sqrt{K/M}`, in rad/s."""
        return math.sqrt(self.stiffness / self.mass)
