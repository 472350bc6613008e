"""Sweeps with a plate scenario (issue 25): over the aspect ratio L2/L1 and the weight w.

Each row equals a direct closed loop of its point's scenario (built independently,
from plate_variant), J_cl recomputed from the run's norms and inputs; ``aspect`` scales
the plate's second side and the zeta_2 of the candidates, the start and zeta_c with it;
a fixed actuator on a nodal line is an "infeasible" row with the reason, never a cost.
On Dask (``wb.sweep`` with a plate scenario: a LocalCluster of two workers, the row
cache, ``python -m workbench sweep --workers 2``) the rows are those of ``sweep_plate``
in this process, in the same order; a rerun with the cache computes nothing.
"""

from __future__ import annotations

import dataclasses
import warnings
from pathlib import Path

import numpy as np
import pytest

from workbench.plant.plate import PlateFiniteElementPlant
from workbench.policy.plate import simulate_plate
from workbench.scenario.plate import PlateScenario
from workbench.sweeps import plate as plate_mod
from workbench.sweeps.plate import plate_study, plate_variant, sweep_plate

pytest.importorskip("daqp")
ROOT = Path(__file__).resolve().parents[1]

BASE = dataclasses.replace(
    PlateScenario(),
    n_modes=8,
    plant_nodes=(9, 7),
    steps=15,
    positions=((0.25, 0.15), (0.5, 0.3)),
    start_position=(0.25, 0.15),
)


def test_aspect_scales_the_second_side_and_the_points_on_it():
    sc = plate_variant(BASE, aspect=0.8)
    assert sc.length_2 == pytest.approx(0.8)
    np.testing.assert_allclose(sc.positions, ((0.25, 0.2), (0.5, 0.4)), rtol=1e-15)
    assert sc.start_position == pytest.approx((0.25, 0.2))
    assert sc.constraint_point == pytest.approx((0.41, 0.55 * 0.8 / 0.6))
    with pytest.raises(ValueError, match="aspect must be a number > 0"):
        plate_variant(BASE, aspect=-1.0)
    with pytest.raises(ValueError, match=r"unknown plate scenario field 'aspekt'.*'aspect'"):
        sweep_plate(BASE, {"aspekt": [1.0]})


def test_each_row_is_a_direct_run_of_its_point():
    # aspect <= 0.6 keeps (0, 1) stable (at 0.8 it is unstable too: three unstable modes)
    grid = {"aspect": [0.5, 0.6], "transfer_weight": [1e-5, 1e-3]}
    rows = sweep_plate(BASE, grid)
    assert len(rows) == 8
    assert [(r["aspect"], r["transfer_weight"], r["policy"]) for r in rows[:4]] == [
        (0.5, 1e-5, "switching"),
        (0.5, 1e-5, "fixed"),
        (0.5, 1e-3, "switching"),
        (0.5, 1e-3, "fixed"),
    ]
    for r in rows:
        sc = dataclasses.replace(
            BASE,
            length_2=r["aspect"],
            positions=tuple((a, b * r["aspect"] / 0.6) for a, b in BASE.positions),
            start_position=(0.25, 0.15 * r["aspect"] / 0.6),
            constraint_point=(0.41, 0.55 * r["aspect"] / 0.6),
            transfer_weight=r["transfer_weight"],
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            study = plate_study(sc)
        plant = PlateFiniteElementPlant(sc.plate, sc.kappa, sc.eta, sc.dt, n_nodes=(9, 7))
        h = simulate_plate(study, plant, sc.initial_condition, sc.steps, r["policy"])
        j = float(np.sum(sc.Q * h.l2_norm[:-1] ** 2 + sc.R * h.u**2))
        assert r["status"] == "ok" and r["cost"] == pytest.approx(j, rel=1e-9)
        assert r["final_l2_norm"] == pytest.approx(h.l2_norm[-1], rel=1e-12)


def test_a_fixed_actuator_on_a_nodal_line_is_an_infeasible_row():
    base = dataclasses.replace(BASE, start_position=(0.5, 0.3))
    rows = sweep_plate(base, {"transfer_weight": [1e-5]})
    fixed = next(r for r in rows if r["policy"] == "fixed")
    assert fixed["status"] == "infeasible" and np.isnan(fixed["cost"])
    assert "infeasible" in fixed["message"]
    moving = next(r for r in rows if r["policy"] == "switching")
    assert moving["status"] == "ok" and moving["moves"] > 0


def test_wb_sweep_takes_a_plate_scenario():
    pytest.importorskip("pandas")
    pytest.importorskip("dask")
    from workbench.sweeps import sweep

    df = sweep(BASE, {"aspect": [0.6]}, 5, ("fixed",), client="synchronous", progress=False)
    assert list(df["aspect"]) == [0.6] and list(df["status"]) == ["ok"]
    assert df.attrs["steps"] == 5
    with pytest.raises(ValueError, match="unknown plate scenario field 'aspekt'"):
        sweep(BASE, {"aspekt": [0.6]}, 5, client="synchronous")


def test_the_sweep_command_takes_a_plate_scenario(tmp_path, capsys):
    pytest.importorskip("pandas")
    pytest.importorskip("dask")
    import pandas as pd

    from workbench.cli.main import main

    path = BASE.save(tmp_path / "plate.toml")
    out = tmp_path / "sweep"
    argv = ["sweep", "--scenario", str(path), "--grid", "aspect=0.5,0.6", "--steps", "5"]
    assert main([*argv, "--scheduler", "synchronous", "--out", str(out), "--no-progress"]) == 0
    df = pd.read_csv(out / "results.csv")
    assert list(df["aspect"]) == [0.5, 0.5, 0.6, 0.6] and set(df["status"]) == {"ok"}
    assert (out / "cost.png").exists() and (out / "benefit.png").exists()
    capsys.readouterr()
    bad = ["sweep", "--scenario", str(path), "--grid", "aspekt=1", "--out", str(tmp_path / "x")]
    assert main(bad) == 2
    assert "did you mean 'aspect'" in capsys.readouterr().err
    assert main([*argv, "--workers", "0", "--out", str(tmp_path / "y")]) == 2
    assert "--workers must be from 1" in capsys.readouterr().err
    assert not (tmp_path / "x").exists() and not (tmp_path / "y").exists()


# -- on Dask, with the row cache ---------------------------------------------------------
SMALL = dataclasses.replace(BASE, n_modes=6, plant_nodes=(7, 5))
SMALL_GRID = {"aspect": [0.5, 0.6], "transfer_weight": [1e-5, 1e-3]}
SMALL_STEPS = 20
NUMBERS = ["cost", "final_l2_norm", "max_abs_input", "worst_violation", "moves"]


@pytest.fixture(scope="module")
def reference():
    """SMALL_GRID by sweep_plate in this process: fresh objects for every point."""
    pytest.importorskip("pandas")
    import pandas as pd

    from workbench.sweeps.plate import PLATE_COLUMNS

    rows = sweep_plate(SMALL, SMALL_GRID, SMALL_STEPS)
    return pd.DataFrame.from_records(rows, columns=[*SMALL_GRID, *PLATE_COLUMNS])


def _same_rows(df, ref):
    assert list(df.columns) == list(ref.columns)
    assert len(df) == len(ref)
    for c in ["aspect", "transfer_weight", "policy", "status"]:
        assert list(df[c]) == list(ref[c]), c
    for c in [*NUMBERS, "non_optimal_steps"]:
        np.testing.assert_allclose(
            df[c].astype(float), ref[c].astype(float), rtol=1e-12, atol=0, err_msg=c
        )


def _workbench_file():
    import workbench

    return workbench.__file__


def test_a_plate_sweep_on_two_local_workers_matches_one_process(reference, tmp_path):
    pytest.importorskip("distributed")
    from workbench.sweeps import sweep
    from workbench.sweeps.runner import local_client

    cache = tmp_path / "rows"
    with local_client(2) as client:
        files = client.run(_workbench_file).values()
        assert all(Path(f).resolve().is_relative_to(ROOT) for f in files), files
        df = sweep(SMALL, SMALL_GRID, SMALL_STEPS, client=client, cache=cache, progress=False)
        infos = list(client.run(plate_mod.plate_cache_info).values())
    assert (df["status"] == "ok").all()
    _same_rows(df, reference)
    assert df.attrs["computed"] == 8 and df.attrs["reused"] == 0
    # each worker built each MPC (two aspects) at most once, and some worker built each
    builds = sum(info["mpc"]["misses"] for info in infos)
    assert 2 <= builds <= 4 and all(info["mpc"]["misses"] <= 2 for info in infos)

    # the rerun finds every row in the cache: nothing is built or computed
    plate_mod.clear_plate_cache()
    again = sweep(SMALL, SMALL_GRID, SMALL_STEPS, client="synchronous", cache=cache)
    assert again.attrs["computed"] == 0 and again.attrs["reused"] == 8
    assert all(info["misses"] == 0 for info in plate_mod.plate_cache_info().values())
    _same_rows(again, reference)
    # a grown grid computes only its new rows
    grown = dict(SMALL_GRID, transfer_weight=[1e-5, 1e-3, 1e-1])
    more = sweep(SMALL, grown, SMALL_STEPS, ("fixed",), client="synchronous", cache=cache)
    assert more.attrs["computed"] == 2 and more.attrs["reused"] == 4


def test_the_sweep_command_on_two_workers_writes_the_in_process_rows(reference, tmp_path, capsys):
    pytest.importorskip("distributed")
    import pandas as pd

    from workbench.cli.main import main

    path = SMALL.save(tmp_path / "plate.toml")
    out = tmp_path / "out"
    argv = [
        "sweep", "--scenario", str(path), "--grid", "aspect=0.5,0.6",
        "--grid", "transfer_weight=1e-5,1e-3", "--steps", str(SMALL_STEPS),
        "--workers", "2", "--no-progress", "--out", str(out),
    ]  # fmt: skip
    assert main(argv) == 0
    assert "computed 8, reused 0" in capsys.readouterr().out
    parquet = pd.read_parquet(out / "results.parquet")
    _same_rows(parquet, reference)
    csv = pd.read_csv(out / "results.csv", keep_default_na=False, na_values=[""])
    _same_rows(csv, reference)
    np.testing.assert_array_equal(csv["cost"], parquet["cost"])  # CSV keeps every digit
    assert (out / "rows" / "rows.parquet").exists()
