"""Regenerate the README thumbnails of the notebooks' main figures.

    .venv/bin/python tools/make_thumbnails.py [--out docs/thumbnails] [--width 360]

One small PNG per notebook, drawn with the same workbench calls the notebook makes:

* ``01_dmoc.png`` — Fig. 2, the DMOC transfer 0.1 → 0.3 with the continuous optimum;
* ``02_galerkin.png`` — the modal models converging to the finite-element plant;
* ``03_mmpc.png`` — one MMPC plan from sin(πζ), actuator at 0.1;
* ``04_switching_policy.png`` — Fig. 5, the arm moved by the activation policy (30);
* ``05_paper_study.png`` — Fig. 3, the state of the PDE in the closed loop;
* ``06_output_feedback.png`` — the Kalman filter's estimate against the true modes;
* ``07_sweeps.png`` — the benefit of moving over transfer weight × arm mass (cached grid);
* ``08_plate.png`` — the closed loop on the plate's Q1 plant, with the gantry's path.

It takes about half a minute (one 250-sample switching run, one 150-sample one with
output feedback, one 150-sample plate run).
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import warnings
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import pandas as pd  # noqa: E402

import workbench as wb  # noqa: E402
from workbench.plant import open_loop_study  # noqa: E402
from workbench.plots.galerkin import plot_convergence  # noqa: E402
from workbench.plots.mmpc import plot_plan  # noqa: E402
from workbench.plots.observer import plot_estimate  # noqa: E402
from workbench.plots.plate import plot_plate_snapshots  # noqa: E402
from workbench.plots.study import plot_arm, plot_profile  # noqa: E402
from workbench.plots.sweep import plot_benefit_map  # noqa: E402
from workbench.policy import Study, simulate  # noqa: E402
from workbench.report.figures import fig2_transfer  # noqa: E402
from workbench.report.plate import plate_plant, plate_study  # noqa: E402
from workbench.scenario import load_plate_scenario  # noqa: E402


def figures(steps: int = 250) -> dict:
    """The main figure of each notebook, by thumbnail file name."""
    sc = wb.paper_scenario()
    fig2 = fig2_transfer(sc)
    convergence = plot_convergence(open_loop_study(sc.pde, dt=sc.dt))
    study = Study(sc)
    plan = study.mpc.solve(study.model.project(sc.initial_condition), sc.start_position)
    plan_fig = plot_plan(plan, title="MMPC plan from sin(πζ), actuator at 0.1")

    hist = simulate(sc, steps, "switching", study=study)
    of = dataclasses.replace(sc, sensors=(0.2, 0.45, 0.8), measurement_noise=1e-3)
    estimate = plot_estimate(simulate(of, 150, "switching"))
    psc = load_plate_scenario(ROOT / "examples" / "plate.toml")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the candidates on the nodal line (notebook 08)
        plate = wb.simulate_plate(plate_study(psc), plate_plant(psc), psc.initial_condition, 150)
    return {
        "01_dmoc.png": fig2,
        "02_galerkin.png": convergence,
        "03_mmpc.png": plan_fig,
        "04_switching_policy.png": plot_arm(hist, sc.positions),
        "05_paper_study.png": plot_profile(hist),
        "06_output_feedback.png": estimate,
        "07_sweeps.png": plot_benefit_map(
            pd.read_parquet(ROOT / "notebooks" / "data" / "07_sweep" / "results.parquet")
        ),
        "08_plate.png": plot_plate_snapshots(plate, psc.positions, psc.constraint_point),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "thumbnails")
    parser.add_argument("--width", type=int, default=360, help="thumbnail width in pixels")
    args = parser.parse_args(argv)
    args.out.mkdir(parents=True, exist_ok=True)
    for name, fig in figures().items():
        width_inches = fig.get_size_inches()[0]
        path = args.out / name
        fig.savefig(path, dpi=args.width / width_inches)
        print(path)
    return 0


if __name__ == "__main__":
    sys.exit(main())
