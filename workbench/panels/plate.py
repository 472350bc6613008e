r"""The plate panel of ``notebooks/08_plate.ipynb``: the policy (30) on a rectangle.

:func:`plate_panel` re-runs a short plate study on every slider release: the spectrum
and its nodal lines, the first decision of the policy (30) over the grid of candidates
(the infeasible ones with their reason, Remark 1) and the closed loop on the Q1
finite-element plant. It holds no model code: the study is built by
:mod:`workbench.sweeps.plate` from a :class:`~workbench.scenario.plate.PlateScenario`,
the figures are drawn by :mod:`workbench.plots.plate`.

What does not change is kept: the MPC and the plant are rebuilt only when the PDE, the
plate or the actuator change (not for the transfer weight, which enters only the
scores), the gantry's transfer table only when the candidates move (with the aspect
ratio).

Built on :class:`workbench.panels.Panel`; see :mod:`workbench.panels`.
"""

from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

from workbench.panels.panel import Panel, float_slider, log_slider
from workbench.plots.plate import plot_plate_decision, plot_plate_snapshots, plot_plate_spectrum
from workbench.policy.nodes import NodalLineWarning
from workbench.policy.plate import simulate_plate
from workbench.scenario.plate import PlateScenario
from workbench.sweeps.plate import plate_mpc, plate_plant, plate_study, plate_variant

#: Closed-loop samples of each update (2.4 time units at h = 0.016).
PLATE_PANEL_STEPS = 150


@dataclass
class PlateRun:
    """What one update of the plate panel computed.

    Attributes
    ----------
    scenario : PlateScenario
        The scenario of the sliders' values.
    indices, eigenvalues, nodal_lines
        The modes :math:`(j, k)` of the model, their eigenvalues and nodal lines
        (:class:`~workbench.modal.rectangle.Rectangle`).
    decision : Decision
        The first decision (30), from the scenario's start.
    infeasible : dict
        Candidate -> the reason its MPC is infeasible (Remark 1), for the first decision.
    warnings : tuple of str
        The study's warnings (candidates on a nodal line of an unstable mode).
    history : History
        The closed loop of the policy (30) on the Q1 plant.
    """

    scenario: PlateScenario
    indices: object
    eigenvalues: object
    nodal_lines: tuple
    decision: object
    infeasible: dict
    warnings: tuple
    history: object

    def nodal_line_of(self, j: int, k: int) -> tuple:
        """The nodal lines of mode :math:`(j, k)` (empty if the model lacks it)."""
        for n, (a, b) in enumerate(self.indices.tolist()):
            if (a, b) == (j, k):
                return self.nodal_lines[n]
        return ()


def _point(p) -> str:
    return "(" + ", ".join(f"{float(c):.3g}" for c in p) + ")"


def plate_panel(scenario: PlateScenario | None = None, steps: int = PLATE_PANEL_STEPS) -> Panel:
    r"""An Explore panel of the plate study: κ, η, aspect ratio, transfer weight, width.

    Controls: the diffusivity κ, the reaction rate η, the aspect ratio :math:`L_2/L_1`
    (the candidates, the start and :math:`\zeta_c` keep their place relative to the plate,
    :func:`~workbench.sweeps.plate.plate_variant`), the transfer weight w and the
    actuator's width (0: a point actuator; otherwise a square box of that side).

    Readout: the unstable modes, the nodal line of mode (0, 1), the first decision's
    choice and its infeasible candidates, and the closed loop's cost, moves and final
    norm. Figures: the spectrum with its nodal lines, the first decision over the plate,
    and the closed loop's state with the arm's path. :attr:`Panel.result` is a
    :class:`PlateRun`.
    """
    base = scenario if scenario is not None else PlateScenario()
    controls = {
        "kappa": float_slider("κ", base.kappa, 0.02, 0.3, 0.005, ".3"),
        "eta": float_slider("η", base.eta, 0.0, 4.0, 1e-4, ".5"),
        "aspect": float_slider(
            "aspect L₂/L₁", base.length_2 / base.length_1, 0.3, 1.5, 0.05, ".3"
        ),
        "transfer_weight": log_slider("transfer weight w", base.transfer_weight, -9, 0, 0.25),
        "width": float_slider("actuator width", max(base.width), 0.0, 0.3, 0.01, ".2"),
    }
    built: dict = {}  # what does not depend on the transfer weight, by its key

    def cached(name, key, make):
        entry = built.get(name)
        if entry is None or entry[0] != key:
            built[name] = entry = (key, make())
        return entry[1]

    def compute(kappa, eta, aspect, transfer_weight, width):
        actuator = "point" if width == 0 else "box"
        psc = plate_variant(
            base,
            aspect=float(aspect),
            kappa=kappa,
            eta=eta,
            transfer_weight=transfer_weight,
            actuator=actuator,
            width=(width, width) if width else (0.0, 0.0),
        )
        # the transfer weight enters only the scores (30): the rest is kept across it
        fixed = dataclasses.replace(psc, transfer_weight=base.transfer_weight)
        mpc = cached("mpc", fixed, lambda: plate_mpc(psc))
        plant = cached("plant", (psc.plate, kappa, eta), lambda: plate_plant(psc))
        table = cached("table", psc.positions, lambda: None)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", NodalLineWarning)
            study = plate_study(psc, mpc, table=table)
        if table is None:
            built["table"] = (psc.positions, study.table)
        hist = simulate_plate(study, plant, psc.initial_condition, steps)
        decision = hist.decisions[0]
        plate, n = psc.plate, psc.n_modes
        run = PlateRun(
            scenario=psc,
            indices=plate.mode_indices(n),
            eigenvalues=plate.eigenvalues(n, psc.kappa, psc.eta),
            nodal_lines=plate.nodal_lines(n),
            decision=decision,
            infeasible={c.position: c.reason for c in decision.candidates if not c.feasible},
            warnings=tuple(str(w.message) for w in caught) or study.warnings,
            history=hist,
        )
        unstable = [
            f"({j},{k})"
            for (j, k), lam in zip(run.indices.tolist(), run.eigenvalues, strict=True)
            if lam >= 0
        ]
        line = run.nodal_line_of(0, 1)
        moving = int((hist.position[1:] != hist.position[:-1]).any(axis=1).sum())
        numbers = {
            "unstable modes": " ".join(unstable),
            "nodal line of (0,1)": f"ζ{line[0].axis} = {line[0].position:.3g}" if line else "-",
            "choice p*": _point(decision.choice),
            "infeasible candidates": len(run.infeasible),
            "closed-loop cost": float(hist.cost),
            "samples moving": moving,
            "arm ends at": _point(hist.position[-1]),
            "final ||x||": float(hist.l2_norm[-1]),
        }
        blind = [
            ln
            for n_, lines in enumerate(run.nodal_lines)
            if run.eigenvalues[n_] >= 0
            for ln in lines
        ]
        figs = [
            plot_plate_spectrum(
                plate.lengths, run.indices, run.eigenvalues, run.nodal_lines, psc.positions
            ),
            plot_plate_decision(
                decision,
                plate.lengths,
                blind,
                title=f"First decision (30), w = {transfer_weight:.3g}",
            ),
            plot_plate_snapshots(
                hist,
                psc.positions,
                psc.constraint_point,
                title=f"Closed loop on the Q1 plant from {_point(psc.start_position)}",
            ),
        ]
        return numbers, figs, run

    return Panel("A plate and a gantry: the policy (30)", controls, compute)
