r"""The main job's figures: Fig. 2 and the energy of DMOC, Figs. 3–5, the constraint and
the comparison, each built by name and saved as a slide-sized PNG.

Each figure has a builder (:func:`study_figure`, :func:`dmoc_figure`) and a pool task
that builds and saves it (:func:`render_study_figure`, :func:`render_dmoc_figure`), so
that ``python -m workbench reproduce`` can render them on worker processes
(:mod:`workbench.core.parallel`). The plots themselves are in :mod:`workbench.plots`; this
module only chooses what they show. Everything here is importable from
:mod:`workbench.report` too.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from workbench.core.outputs import atomic_write_bytes, figure_bytes
from workbench.dmoc.arm import Arm
from workbench.dmoc.build import build_dmoc
from workbench.dmoc.integrator import energy, integrate
from workbench.plots.style import SLIDE_DPI
from workbench.reference.arm import euler, min_energy_transfer
from workbench.report.results import StudyResult, binding_run
from workbench.scenario.definition import Scenario

#: The study's figures, by file name (:func:`study_figure`).
STUDY_FIGURES = (
    "fig3_profile.png", "fig4_input.png", "fig5_arm.png", "constraint.png", "comparison.png"
)  # fmt: skip
#: The figures of the DMOC part, by file name (:func:`dmoc_figure`).
DMOC_FIGURES = ("fig2_dmoc_transfer.png", "dmoc_energy.png")


def import_plotting() -> None:
    """Import Matplotlib and the figures' plot modules now (about a second).

    Called before forking workers, so that they all inherit the imported modules
    instead of each importing them again.
    """
    import matplotlib.pyplot  # noqa: F401 - save_figure closes figures through it

    from workbench.plots import dmoc, study  # noqa: F401


def study_figure(name: str, result: StudyResult, summary: dict, log: bool = True):
    """One of :data:`STUDY_FIGURES` (Figs. 3–5, the constraint, the comparison) of a study."""
    from workbench.plots import study as plots

    sc, h = result.scenario, result.switching
    if name == "fig3_profile.png":
        return plots.plot_profile(h)
    if name == "fig4_input.png":
        return plots.plot_input(h, sc.u_bounds)
    if name == "fig5_arm.png":
        return plots.plot_arm(h, sc.positions)
    if name == "constraint.png":
        binding = binding_run(result)
        return plots.plot_constraint(
            h,
            sc.x_bounds,
            sc.constraint_point,
            label=f"switching policy from {sc.start_position:g}",
            binding=binding[1] if binding else None,
            binding_label=binding[0] if binding else "",
        )
    if name == "comparison.png":
        return plots.plot_comparison(summary, log=log)
    raise ValueError(f"name must be one of {STUDY_FIGURES}, got {name!r}")


def study_figures(result: StudyResult, summary: dict, log: bool = True) -> dict:
    """Figs. 3–5, the constraint and the comparison of a study, by their file names."""
    return {name: study_figure(name, result, summary, log) for name in STUDY_FIGURES}


def dmoc_figure(name: str, scenario: Scenario):
    """One of :data:`DMOC_FIGURES`: :func:`fig2_transfer` or :func:`energy_figure`."""
    if name == "fig2_dmoc_transfer.png":
        return fig2_transfer(scenario)
    if name == "dmoc_energy.png":
        return energy_figure()
    raise ValueError(f"name must be one of {DMOC_FIGURES}, got {name!r}")


def png_bytes(fig) -> bytes:
    """``fig`` as a slide-sized PNG (1280 px wide), in memory; the figure is closed."""
    # zlib level 1: a third of the default's time for files about 25 % larger
    return figure_bytes(fig, "png", dpi=SLIDE_DPI, pil_kwargs={"compress_level": 1})


def save_png(fig, path: Path) -> Path:
    """Write ``fig`` as a slide-sized PNG (1280 px wide), atomically; close it."""
    return atomic_write_bytes(path, png_bytes(fig))


def render_study_figure(name: str, path: Path, result: StudyResult, summary: dict) -> Path:
    """Build :func:`study_figure` ``name`` and :func:`save_png` it (a pool task)."""
    return save_png(study_figure(name, result, summary), path)


def render_dmoc_figure(name: str, path: Path, scenario: Scenario) -> Path:
    """Build :func:`dmoc_figure` ``name`` and :func:`save_png` it (a pool task)."""
    return save_png(dmoc_figure(name, scenario), path)


def dmoc_png(name: str, scenario: Scenario) -> bytes:
    """:func:`dmoc_figure` ``name`` as PNG bytes: a pool task that writes no file, so it
    may run while the main job's checks are still going on."""
    return png_bytes(dmoc_figure(name, scenario))


def fig2_transfer(scenario: Scenario):
    """Fig. 2: a DMOC transfer of the scenario's arm between its first two positions.

    From ``positions[0]`` to ``positions[1]`` (0.1 → 0.3 in the paper's study; a single
    position is held), rest to rest in :math:`N_d h`, with the continuous minimum-energy
    optimum (:mod:`workbench.reference.arm`) overlaid.
    """
    from workbench.plots import dmoc as plots

    sc = scenario
    arm = Arm(mass=sc.arm_mass, damping=sc.arm_damping, stiffness=sc.arm_stiffness)
    start, end = transfer_positions(sc)
    sol = build_dmoc(arm, start, end, steps=sc.dmoc_steps, dt=sc.dt, alpha=sc.alpha).solve()
    exact = min_energy_transfer(arm, start, 0.0, end, 0.0, sc.transfer_time)
    t = np.linspace(0.0, sc.transfer_time, 101)
    x = exact.state(t)
    reference = {"t": t, "q": x[:, 0], "v": x[:, 1], "u": exact.control(t)}
    title = (
        f"Fig. 2: DMOC transfer {start:g} → {end:g}, $N_d$ = {sc.dmoc_steps}, "
        f"h = {sc.dt:g}, α = {sc.alpha:g}\narm M = {arm.mass:g}, C = {arm.damping:g}, "
        f"K = {arm.stiffness:g}"
    )
    return plots.plot_transfer(sol, reference=reference, title=title)


def transfer_positions(scenario: Scenario) -> tuple[float, float]:
    """The transfer Fig. 2 shows: the scenario's first position to its second."""
    p = scenario.positions
    return (p[0], p[1]) if len(p) > 1 else (p[0], p[0])


#: The oscillator of :func:`energy_figure`: unit mass, ω = 2π, undamped; step and steps.
ENERGY_OSCILLATOR = {"mass": 1.0, "stiffness": (2 * np.pi) ** 2, "dt": 0.005, "steps": 10_000}


def energy_figure():
    """Why DMOC: the energy error of the free flow of a unit oscillator.

    Not the actuator arm (whose ωT ≈ 0.06 shows nothing in a transfer): a unit mass with
    K = (2π)², so ω = 2π, undamped, h = 0.005 (ωh = 0.031), 10⁴ steps (50 periods);
    variational integrators against explicit Euler.
    """
    from workbench.plots import dmoc as plots

    o = ENERGY_OSCILLATOR
    osc, h, n = Arm(mass=o["mass"], stiffness=o["stiffness"]), o["dt"], o["steps"]
    t_free, q_vi, v_vi = integrate(osc, 1.0, 0.0, h, n, alpha=0.5)
    _, q_se, v_se = integrate(osc, 1.0, 0.0, h, n, alpha=0.0)
    _, q_eu, v_eu = euler(osc, 1.0, 0.0, h, n)
    energies = {
        "variational, α = ½": energy(osc, q_vi, v_vi),
        "variational, α = 0": energy(osc, q_se, v_se),
        "explicit Euler": energy(osc, q_eu, v_eu),
    }
    omega = np.sqrt(osc.stiffness / osc.mass)
    title = (
        "Why DMOC: energy error of the free flow of a unit oscillator, not the arm\n"
        f"M = 1, K = (2π)², ω = 2π, undamped; h = {h:g}, ωh = {omega * h:.3f}, {n:,} steps"
    )
    return plots.plot_energy(t_free, energies, title=title)


def write_dmoc_figures(scenario: Scenario, out: Path) -> list[Path]:
    """Write :func:`fig2_transfer` and :func:`energy_figure` as PNGs into ``out``, atomically."""
    return [render_dmoc_figure(name, out / name, scenario) for name in DMOC_FIGURES]
