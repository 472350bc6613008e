r"""Remark 1 for the policy: candidates on a node (or a nodal line) of an unstable mode.

A point actuator at :math:`p` cannot steer mode :math:`n` where its input-vector entry
:math:`B_n(p) = (\phi_n, b_p)` vanishes. On the bar that is a node of :math:`\phi_n`
(:math:`\phi_1(0.5) = 0` under Neumann conditions); on the plate
:math:`B_{jk}(p) = B^{(1)}_j(p_1) B^{(2)}_k(p_2)` vanishes on the mode's nodal lines
(:meth:`~workbench.modal.rectangle.Rectangle.nodal_lines`), and for a box or bump
footprint wherever one factor vanishes by symmetry. Where that mode is unstable
(:math:`\lambda_n \ge 0`, one of the slow modes of the terminal equality (29f)),

.. math::

    x_n(N) = e^{\lambda_n (N - N_d) h}\, x_n(N_d) = 0 \iff x_n(N_d) = 0,

so an actuator resting there meets (29f) only if the mode is already zero when it
arrives. Staying there with that mode's content is infeasible, and the policy (30)
records such a candidate as infeasible, with the reason, and never scores it as a cost.

:func:`blind_modes` finds the modes, :func:`describe_blind` names them (and on the plate
the line), :func:`infeasible_reason` is what the policy's
:class:`~workbench.policy.switching.Candidate` records (on the plate with the MPC's
hint's modes named by :math:`(j, k)`, :func:`name_hint_modes`), and :func:`warn_blind_candidates`
warns, once per candidate, when a study is set up.
"""

from __future__ import annotations

import re
import warnings

import numpy as np

from workbench.modal.galerkin import ModalModel

#: The MPC's hint names the blind modes by model index: "mode(s) [1, 2]".
_HINT_MODES = re.compile(r"mode\(s\) \[([\d,\s]*)\]")

#: |B_n(p)| below this fraction of max |B(p)| is a structural zero (as the MPC's hint).
BLIND_TOLERANCE = 1e-9


class NodalLineWarning(UserWarning):
    """A candidate position on a node or nodal line of an unstable mode (Remark 1)."""


def blind_modes(model: ModalModel, position) -> list[int]:
    r"""Indices of the unstable modes whose input-vector entry vanishes at ``position``.

    .. math::

        \{\, n < n_s : |B_n(p)| < 10^{-9} \max(\max_m |B_m(p)|, 1) \,\}

    (the model's actuator and footprint; :math:`n_s` the number of unstable modes).
    ``position`` is a float on the bar, a point (2,) on the plate.
    """
    b = np.abs(np.asarray(model.input_vector(position), dtype=float))
    scale = max(float(b.max()), 1.0)
    return [n for n in range(model.n_unstable) if b[n] < BLIND_TOLERANCE * scale]


def _format(position) -> str:
    if np.ndim(position) == 0:
        return f"{float(position):g}"
    return "(" + ", ".join(f"{float(c):g}" for c in position) + ")"


def describe_blind(model: ModalModel, position) -> str:
    """Which unstable modes the actuator at ``position`` cannot steer, and why; "" if none.

    On the plate each mode is named by its :math:`(j, k)` and the nodal line through the
    point (:meth:`~workbench.modal.rectangle.Rectangle.nodal_lines`), or, for a finite
    footprint centred off every line, by its vanishing input-vector entry.
    """
    modes = blind_modes(model, position)
    if not modes:
        return ""
    pde, where = model.pde, _format(position)
    if pde.dimension == 1:
        names = ", ".join(f"phi_{int(pde.wavenumbers(model.n_modes)[n])}" for n in modes)
        return (
            f"at {where} the actuator sits on a node of the unstable mode(s) {names} "
            "(B_n = 0), so it cannot steer them"
        )
    jk = pde.wavenumbers(model.n_modes)
    lines = pde.domain.nodal_lines(model.n_modes)
    p = np.asarray(position, dtype=float)
    parts = []
    for n in modes:
        on = [
            ln
            for ln in lines[n]
            if abs(p[ln.axis - 1] - ln.position)
            <= 1e-12 * max(pde.domain.lengths[ln.axis - 1], 1.0)
        ]
        mode = f"({int(jk[n, 0])}, {int(jk[n, 1])})"
        if on:
            text = " and ".join(f"zeta_{ln.axis} = {ln.position:g}" for ln in on)
            parts.append(f"mode {mode} (on its nodal line {text})")
        else:
            parts.append(f"mode {mode} (its input-vector entry B_jk(p) is 0)")
    return f"at {where} the actuator cannot steer the unstable " + ", ".join(parts)


def infeasible_reason(model: ModalModel, position, sol) -> str:
    """Why the MPC of the candidate ``position`` is infeasible, for the policy's record.

    Remark 1 where the actuator rests blind to an unstable mode (:func:`describe_blind`):
    the terminal equality (29f) cannot be met. Otherwise the MPC's status and hint.
    """
    blind = describe_blind(model, position)
    if blind:
        return (
            f"Remark 1: {blind}; resting there, the terminal equality (29f) on the unstable "
            f"modes cannot be met (the MPC is {sol.status})"
        )
    hint = name_hint_modes(model, getattr(sol, "hint", ""))
    return f"the MPC is {sol.status}" + (f": {hint}" if hint else "")


def name_hint_modes(model: ModalModel, hint: str) -> str:
    """The MPC's ``hint`` with its blind modes named as :func:`describe_blind` names them.

    The MPC (:func:`workbench.mpc.checks.hint`) names the modes by their index in the
    model ("mode(s) [1, 2]"); on the plate that index says little, and this gives their
    :math:`(j, k)` instead ("mode(s) (1, 0), (0, 1)"). On the bar the hint is returned
    unchanged.
    """
    if not hint or model.pde.dimension == 1:
        return hint
    jk = model.pde.wavenumbers(model.n_modes)

    def name(match: re.Match) -> str:
        idx = [int(v) for v in match.group(1).split(",") if v.strip()]
        if not idx or max(idx) >= len(jk):
            return match.group(0)
        return "mode(s) " + ", ".join(f"({int(jk[n, 0])}, {int(jk[n, 1])})" for n in idx)

    return _HINT_MODES.sub(name, hint)


def warn_blind_candidates(model: ModalModel, positions) -> list[str]:
    """Warn (:class:`NodalLineWarning`) for every candidate blind to an unstable mode.

    Returns the warnings' texts, one per such candidate, in the order of ``positions``.
    """
    texts = []
    for p in positions:
        blind = describe_blind(model, p)
        if blind:
            text = (
                f"candidate {_format(p)}: {blind} (Remark 1). The MPC's terminal equality "
                "(29f) cannot hold while the actuator rests there with that mode's content: "
                "the policy reports such a candidate infeasible, with this reason"
            )
            # 4: past this function, PlateStudy.__post_init__ and its dataclass __init__
            warnings.warn(text, NodalLineWarning, stacklevel=4)
            texts.append(text)
    return texts


__all__ = [
    "BLIND_TOLERANCE",
    "NodalLineWarning",
    "blind_modes",
    "describe_blind",
    "infeasible_reason",
    "name_hint_modes",
    "warn_blind_candidates",
]
