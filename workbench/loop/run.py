r"""The closed loop: a modal MPC acting on the high-fidelity plant.

At every sample :math:`t_i = i h` the controller reads the plant's state as modal
coordinates (full state feedback, as in the paper), solves the MPC for the actuator path
it is given over the horizon, applies the first input :math:`u(i \mid i)` for one sample
with the actuator at the path's first position, and repeats:

.. math::

    x_{\text{model}}(i) = \mathcal{P}_n x_{\text{plant}}(t_i), \qquad
    u_i = u^\star(i \mid i), \qquad
    x_{\text{plant}}(t_{i+1}) = \text{plant step}(x_{\text{plant}}(t_i), u_i, q_i).

The recorded closed-loop cost uses the MPC's stage cost on the plant's true state,

.. math::

    J_{\text{cl}} = \sum_{i=0}^{T-1} Q\,\|x(\cdot, t_i)\|_{L^2}^2 + R\,u_i^2,

so that it is comparable between policies and with the MPC's own predicted cost.

If an MPC problem is infeasible at some step (it should not be when the loop is
stabilized, but a student can set bounds that make it so), the loop applies the next
input of the last feasible plan, shifted by one step, and records the status; it
raises :class:`~workbench.core.errors.SolveError` only when no feasible plan exists at all.

With a ``feedback`` (:class:`~workbench.loop.output_feedback.OutputFeedback`) the loop runs
output feedback instead: the plant is read at the sensors and the MPC and the schedule
get the Kalman filter's estimate :math:`\hat x(i|i)` in place of
:math:`\mathcal{P}_n x_{\text{plant}}(t_i)`; the record keeps both.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from tqdm.auto import tqdm

from workbench.core import validate as check
from workbench.core.errors import SolveError
from workbench.core.threads import blas_threads

#: A schedule maps (step i, modal state x, previous input) to the actuator positions
#: over the horizon. A schedule that has already solved this step's MPC for exactly the
#: path it returns (the policy, for its chosen candidate) may hand the solution over in
#: an attribute ``plan``; it must set ``plan = None`` otherwise.
Schedule = Callable[[int, np.ndarray, float], np.ndarray]


@dataclass(frozen=True)
class History:
    """Record of a closed-loop run of ``T`` steps.

    Attributes
    ----------
    t : ndarray, shape (T+1,)
        Sample times, in time units.
    u : ndarray, shape (T,)
        Applied inputs, held over each sample.
    position : ndarray, shape (T,) or (T, 2)
        Actuator position held over each sample, in length units; on the plate one
        point :math:`(q_1, q_2)` per sample.
    modes : ndarray, shape (n, T+1)
        The plant's state projected onto the controller model's n modes.
    constraint_value : ndarray, shape (T+1,)
        The plant's true :math:`x(\\zeta_c, t_i)` at the constraint point (a point of the
        plane on the plate).
    slack : ndarray, shape (T,)
        The slack of the first constrained step of each MPC plan.
    l2_norm : ndarray, shape (T+1,)
        :math:`\\|x(\\cdot, t_i)\\|_{L^2}` of the plant state.
    z : ndarray, shape (Z,) or (Z, 2)
        Grid on which the plant's profile is recorded; on the plate the points of an
        :math:`n_1 \\times n_2` tensor grid, :math:`\\zeta_1` slow (``Z = n_1 n_2``).
    profile : ndarray, shape (T+1, Z)
        The plant's profile :math:`x(z, t_i)`.
    cost : float
        Closed-loop cost :math:`J_{cl}` (see the module docstring).
    status : tuple of str, length T
        The MPC status at each step.
    decisions : tuple
        Decisions of the actuator activation policy, empty for a fixed actuator.
    estimate : ndarray, shape (n, T+1)
        The modal state the controller was given: the filter's :math:`\\hat x(i|i)` under
        output feedback, equal to ``modes`` under full-state feedback.
    measurements : ndarray, shape (m, T+1)
        The sensor readings :math:`y(i)` (m = 0 under full-state feedback).
    fallbacks : int
        MPC solves of the run (the policy's candidates included) whose first answer was
        not certified optimal and that the certified solve decided instead
        (:attr:`~workbench.mpc.MMPCProblem.fallbacks`).
    """

    t: np.ndarray
    u: np.ndarray
    position: np.ndarray
    modes: np.ndarray
    constraint_value: np.ndarray
    slack: np.ndarray
    l2_norm: np.ndarray
    z: np.ndarray
    profile: np.ndarray
    cost: float
    status: tuple[str, ...]
    decisions: tuple = field(default=())
    estimate: np.ndarray | None = None
    measurements: np.ndarray | None = None
    fallbacks: int = 0

    @property
    def max_abs_input(self) -> float:
        """Largest applied :math:`|u_i|`."""
        return float(np.max(np.abs(self.u))) if self.u.size else 0.0

    def worst_violation(self, x_bounds: tuple[float, float]) -> float:
        """Largest violation of ``x_bounds`` by the plant's constraint value (0 if none)."""
        low, high = x_bounds
        v = np.maximum(self.constraint_value - high, low - self.constraint_value)
        return float(max(0.0, np.max(v)))

    @property
    def estimation_error(self) -> np.ndarray:
        r""":math:`\|\hat x(i|i) - \mathcal{P}_n x_{plant}(t_i)\|` at each sample, shape (T+1,).

        The Euclidean norm over the model's n modes, which by Parseval is the L2 norm of
        the profile error within those modes. Zeros under full-state feedback.
        """
        if self.estimate is None:
            return np.zeros(self.t.size)
        return np.linalg.norm(self.estimate - self.modes, axis=0)


def closed_loop(
    mpc,
    plant,
    x0_profile: Callable[[np.ndarray], np.ndarray],
    steps: int,
    schedule: Schedule,
    progress: bool = False,
    decisions: Callable[[], tuple] | None = None,
    n_grid: int | None = None,
    fast: bool = False,
    feedback=None,
) -> History:
    """Run the MPC ``mpc`` in closed loop with ``plant`` for ``steps`` samples.

    ``schedule(i, x, u_prev)`` returns the actuator positions over the horizon as seen at
    step ``i``; its first entry is where the actuator sits during step ``i``.
    ``decisions`` is called once at the end to collect the policy's record. The plant's
    profile is recorded on ``n_grid`` equispaced points (default 101); on the plate on
    ``n_grid`` equispaced points along each side (default 21, so 441 points). ``fast``
    is passed on to ``mpc.solve`` (the condensed formulation's direct solver path).

    On the plate (the model's PDE on a :class:`~workbench.modal.rectangle.Rectangle`)
    the positions are points: ``schedule`` returns an (N, 2) path, the plant is a
    :class:`~workbench.plant.plate.PlateFiniteElementPlant` or a
    :class:`~workbench.plant.plants.ModalPlant` of the plate's PDE (any object with the
    methods the loop calls: ``dt``, ``dim``, ``initial_state``, ``step``,
    ``modal_coordinates``, ``point_value``, ``l2_norm``, ``profile``), ``x0_profile``
    is called as ``f(zeta_1, zeta_2)``, and :attr:`History.position` has shape (T, 2).

    ``mpc`` is an :class:`~workbench.mpc.MMPCProblem`: the loop uses its ``model``,
    ``horizon``, ``constraint_point``, the current weights ``Q`` and ``R`` (floats), and
    ``solve(x0, positions, u_prev=...)``.

    ``feedback``, an :class:`~workbench.loop.output_feedback.OutputFeedback`, makes it an
    output-feedback loop (see the module docstring); None (default) is full state.
    """
    T = check.integer_at_least("steps", steps, 1)
    model = mpc.model
    if abs(plant.dt - model.dt) > 1e-12 * model.dt:
        raise ValueError(f"plant.dt ({plant.dt}) must equal the model's dt ({model.dt})")
    zeta_c = mpc.constraint_point
    if zeta_c is None:
        raise ValueError("mpc must have a constraint_point: the loop records x(zeta_c)")
    _check_plant_domain(model, plant)
    n_grid = 101 if n_grid is None and model.pde.dimension == 1 else n_grid
    n_grid = check.integer_at_least("n_grid", 21 if n_grid is None else n_grid, 2)
    # BLAS limited to one thread around the loop's small dense work (see _threads).
    with blas_threads():
        return _run(
            mpc, plant, x0_profile, T, schedule, progress, decisions, n_grid, fast, feedback
        )


def _run(mpc, plant, x0_profile, T, schedule, progress, decisions, n_grid, fast, feedback):
    """The loop of :func:`closed_loop`, on arguments it has checked."""
    model, zeta_c = mpc.model, mpc.constraint_point
    Q, R = mpc.Q, mpc.R
    n = model.n_modes
    fallbacks_before = getattr(mpc, "fallbacks", 0)

    modes = np.empty((n, T + 1))
    estimate = np.empty((n, T + 1))
    states = np.empty((T + 1, plant.dim))  # read out after the loop, all at once
    u = np.empty(T)
    dimension = model.pde.dimension
    position = np.empty(T) if dimension == 1 else np.empty((T, dimension))
    slack = np.zeros(T)
    status: list[str] = []

    s = plant.initial_state(x0_profile)
    u_prev, plan, plan_age = 0.0, None, 0
    for i in tqdm(range(T), desc="closed loop", disable=not progress, leave=False):
        states[i] = s
        x = modes[:, i] = plant.modal_coordinates(s, n)
        if feedback is not None:  # output feedback: the controller gets the estimate
            x = feedback.estimate(plant, s, u_prev, position[i - 1] if i else None)
        estimate[:, i] = x
        path = np.asarray(schedule(i, x, u_prev), dtype=float)
        sol = getattr(schedule, "plan", None)  # see Schedule
        if sol is None:
            sol = mpc.solve(x, path, u_prev=u_prev, fast=fast)
        status.append(sol.status)
        if sol.ok:
            plan, plan_age = sol, 0
            u[i] = sol.first_input
            slack[i] = float(sol.slack[0])
        elif plan is not None and plan_age + 1 < plan.u.size:
            plan_age += 1
            u[i] = plan.u[plan_age]
        else:
            sol.raise_for_status()
            raise SolveError("no feasible MPC plan to fall back on", sol.status)
        position[i] = path[0]
        s = plant.step(s, u[i], position[i])
        u_prev = u[i]
    states[T] = s
    modes[:, T] = plant.modal_coordinates(s, n)
    if feedback is None:
        estimate[:, T] = modes[:, T]
        measurements = np.empty((0, T + 1))
    else:
        estimate[:, T] = feedback.estimate(plant, s, u[T - 1], position[T - 1])
        measurements = np.array(feedback.measurements).T
    z = _profile_grid(model.pde, n_grid)
    value, norm = plant.point_value(states, zeta_c), plant.l2_norm(states)
    profile = plant.profile(states, z).T
    cost = float(np.sum(Q * norm[:T] ** 2 + R * u**2))
    return History(
        t=np.arange(T + 1) * model.dt,
        u=u,
        position=position,
        modes=modes,
        constraint_value=value,
        slack=slack,
        l2_norm=norm,
        z=z,
        profile=profile,
        cost=cost,
        status=tuple(status),
        decisions=decisions() if decisions is not None else (),
        estimate=estimate,
        measurements=measurements,
        fallbacks=int(getattr(mpc, "fallbacks", 0) - fallbacks_before),
    )


def _check_plant_domain(model, plant) -> None:
    """Refuse a plant of another domain than the model's (a bar plant for a plate MPC)."""
    pde = getattr(plant, "pde", None)
    domain = plant.plate if hasattr(plant, "plate") else getattr(pde, "domain", None)
    if domain != model.pde.domain:
        raise ValueError(
            f"plant must be on the MPC model's domain ({model.pde.domain or 'the bar'}), "
            f"got a plant on {domain or 'the bar'}"
        )


def _profile_grid(pde, n_grid: int) -> np.ndarray:
    """The points where the loop records the profile: (n_grid,) on the bar, the
    (n_grid * n_grid, 2) tensor grid of the plate (zeta_1 slow)."""
    if pde.dimension == 1:
        return np.linspace(0.0, pde.length, n_grid)
    sides = [np.linspace(0.0, length, n_grid) for length in pde.domain.lengths]
    z1, z2 = np.meshgrid(*sides, indexing="ij")
    return np.column_stack([z1.ravel(), z2.ravel()])


def simulate_fixed(
    mpc,
    plant,
    x0_profile: Callable[[np.ndarray], np.ndarray],
    position: float,
    steps: int,
    progress: bool = False,
    fast: bool = False,
    feedback=None,
) -> History:
    """Closed loop with the actuator held at ``position`` throughout.

    ``position`` is a float on the bar, one point (2,) on the plate.
    """
    p = mpc.model.pde.check_position("position", position)
    if p.ndim != (0 if mpc.model.pde.dimension == 1 else 1):
        raise ValueError(f"position must be a single position, got shape {p.shape}")
    path = np.full(mpc.horizon, float(p)) if p.ndim == 0 else np.tile(p, (mpc.horizon, 1))
    return closed_loop(
        mpc,
        plant,
        x0_profile,
        steps,
        lambda i, x, u: path,
        progress=progress,
        fast=fast,
        feedback=feedback,
    )
