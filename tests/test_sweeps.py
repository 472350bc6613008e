"""Parameter sweeps (workbench.sweeps): rows equal direct runs, caching, resume, Dask.

The truth for every row is a direct :func:`workbench.simulate` of its scenario on a fresh
Study (nothing cached). The Dask tests start a real ``dask scheduler`` and two ``dask
worker`` processes on 127.0.0.1 (random ports), run sweeps through them, and always tear
them down. Runs are short (20–30 samples) to keep the file fast.
"""

from __future__ import annotations

import dataclasses
import importlib
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

import workbench as wb
from workbench.cli.main import main
from workbench.policy.switching import Study
from workbench.scenario import IGNORED_BY
from workbench.sweeps import worker as sweep_worker

# ``wb.sweep`` is the function; the module of the same name:
sweep_mod = importlib.import_module("workbench.sweeps.runner")
ROOT = Path(__file__).resolve().parents[1]
STEPS = 12
NUMBERS = ["cost", "max_abs_input", "worst_violation", "final_l2_norm", "moves", "mpc_solves"]


def _sync(grid, steps=STEPS, **kw):
    return wb.sweep(wb.paper_scenario(), grid, steps, client="synchronous", progress=False, **kw)


def _same_numbers(a: pd.DataFrame, b: pd.DataFrame, rtol=1e-12):
    assert len(a) == len(b)
    assert list(a["key"]) == list(b["key"])
    for c in NUMBERS:
        np.testing.assert_allclose(
            a[c].astype(float), b[c].astype(float), rtol=rtol, atol=0, err_msg=c
        )


# -- the grid -------------------------------------------------------------------------------
def test_unknown_field_says_did_you_mean():
    with pytest.raises(
        ValueError,
        match=r"'trasnfer_weight' is not a Scenario field; did you "
        r"mean 'transfer_weight'",
    ):
        wb.sweep(wb.paper_scenario(), {"trasnfer_weight": [1e-5]}, 10, client="synchronous")


@pytest.mark.parametrize(
    "grid, match",
    [
        ({}, "at least one"),
        ({"eta": []}, "holds no values"),
        ({"eta": "1.5"}, "sequence of values"),
        ({"eta": [1.5, 1.5]}, "a value twice"),
    ],
)
def test_bad_grids_are_refused(grid, match):
    with pytest.raises(ValueError, match=match):
        wb.sweep(wb.paper_scenario(), grid, 10, client="synchronous")


def test_bad_steps_and_policies_are_refused():
    sc = wb.paper_scenario()
    with pytest.raises(ValueError, match="steps"):
        wb.sweep(sc, {"eta": [1.5]}, 0, client="synchronous")
    with pytest.raises(ValueError, match="policies"):
        wb.sweep(sc, {"eta": [1.5]}, 10, policies=("switching", "stay"), client="synchronous")
    with pytest.raises(TypeError, match="base"):
        wb.sweep({"eta": 1.5}, {"eta": [1.5]}, 10, client="synchronous")


def test_the_grid_is_a_cartesian_product_in_order():
    points = sweep_mod.grid_points({"eta": [1.0, 2.0], "kappa": [0.1, 0.2, 0.3]})
    assert points == [{"eta": e, "kappa": k} for e in (1.0, 2.0) for k in (0.1, 0.2, 0.3)]


# -- rows -------------------------------------------------------------------------------------
GRID = {"transfer_weight": [1e-5, 1e-3], "eta": [1.6631, 1.2]}


@pytest.fixture(scope="module")
def local_rows():
    """GRID run in this process, one row after another (the "one worker" reference)."""
    sweep_worker.clear_cache()
    return _sync(GRID)


def test_each_row_equals_a_direct_simulate(local_rows):
    df = local_rows
    assert list(df.columns[:3]) == ["transfer_weight", "eta", "policy"]
    assert len(df) == 8 and (df["status"] == "ok").all()
    studies = {}  # fresh Study objects, one per scenario: nothing shared with the sweep
    for _, row in df.iterrows():
        sc = dataclasses.replace(
            wb.paper_scenario(), transfer_weight=row.transfer_weight, eta=row.eta
        )
        study = studies.setdefault(sc, Study(sc))
        h = wb.simulate(sc, STEPS, row.policy, study=study)
        assert row.cost == pytest.approx(h.cost, rel=1e-12, abs=0)
        assert row.max_abs_input == pytest.approx(np.max(np.abs(h.u)), rel=1e-12, abs=0)
        low, high = sc.x_bounds
        worst = max(
            0.0, float(np.max(np.maximum(h.constraint_value - high, low - h.constraint_value)))
        )
        assert row.worst_violation == pytest.approx(worst, rel=1e-12, abs=1e-15)
        assert row.final_l2_norm == pytest.approx(h.l2_norm[-1], rel=1e-12, abs=0)
        assert row.moves == sum(d.choice != d.current for d in h.decisions)
        # one MPC solve per sample; a decision scores its candidates (every position, or
        # only staying when pruned) and its winner's plan is the sample's solve, so it adds
        # one solve per candidate but one
        extra = sum(len(d.candidates) - 1 for d in h.decisions)
        assert row.mpc_solves == STEPS + extra
        assert row.fallbacks == getattr(h, "fallbacks", 0)
        assert row.wall_time > 0 and row.message == ""


def test_invalid_combinations_and_infeasible_starts_become_rows():
    df = _sync({"start_position": [0.1, 0.2], "u_bounds": [(-9.0, 9.0), (-0.01, 0.01)]}, steps=5)
    status = {(r.start_position, r.u_bounds, r.policy): r.status for _, r in df.iterrows()}
    assert status[(0.1, (-9.0, 9.0), "switching")] == "ok"
    assert status[(0.1, (-0.01, 0.01), "fixed")] == "infeasible"
    assert status[(0.2, (-9.0, 9.0), "fixed")] == "invalid"
    bad = df[df["start_position"] == 0.2]
    assert bad["message"].str.contains("start_position must be one of positions").all()
    assert bad["cost"].isna().all()
    inf = df[df["status"] == "infeasible"]
    assert inf["message"].str.contains("infeasible").all()


def test_workers_cache_what_the_swept_field_does_not_touch():
    sweep_worker.clear_cache()
    df = _sync({"transfer_weight": [1e-6, 1e-5, 1e-4]})
    built = list(df["built"])
    assert set(built[0].split(",")) == {"model", "mpc", "plant", "table"}
    assert built[1:] == [""] * 5  # nothing rebuilt for a new transfer weight
    info = sweep_worker.cache_info()
    assert info["mpc"]["misses"] == 1 and info["mpc"]["hits"] >= 5
    # a new Q needs a new MPC on the same model; the plant and the transfers are re-used
    df = _sync({"Q": [50.0]}, policies=("switching",))
    assert set(df["built"][0].split(",")) == {"mpc"}
    # a new arm mass needs new transfers only
    df = _sync({"arm_mass": [500.0]}, policies=("switching",))
    assert df["built"][0] == "table"


def test_a_field_nobody_classified_is_part_of_every_key():
    every = {f.name for f in dataclasses.fields(wb.Scenario)}
    for kind, ignored in IGNORED_BY.items():
        assert ignored <= every, kind
    sc = wb.paper_scenario()
    keys = {k: sweep_worker.cache_key(sc, k) for k in IGNORED_BY}
    assert "kappa" in dict(keys["mpc"]) and "transfer_weight" not in dict(keys["mpc"])


def test_resume_computes_only_the_missing_rows(tmp_path):
    cache = tmp_path / "rows"
    first = _sync({"transfer_weight": [1e-5]}, cache=cache)
    assert first.attrs["computed"] == 2 and first.attrs["reused"] == 0
    assert (cache / sweep_mod.CONSOLIDATED).exists() and not list(cache.glob("*.json"))
    grown = _sync({"transfer_weight": [1e-5, 1e-3]}, cache=cache)
    assert grown.attrs["computed"] == 2 and grown.attrs["reused"] == 2
    fresh = _sync({"transfer_weight": [1e-5, 1e-3]})
    _same_numbers(grown, fresh, rtol=0)
    again = _sync({"transfer_weight": [1e-5, 1e-3]}, cache=cache)
    assert again.attrs["computed"] == 0


def test_ctrl_c_loses_nothing_finished(tmp_path):
    out = tmp_path / "run"
    cmd = [
        sys.executable, "-m", "workbench", "sweep", "--grid", "transfer_weight=1e-7:1e-2:8:log",
        "--policies", "switching", "--steps", "10", "--scheduler", "synchronous",
        "--no-progress", "--out", str(out),
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT), "OPENBLAS_NUM_THREADS": "1"}
    proc = subprocess.Popen(
        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        deadline = time.monotonic() + 120
        while len(list((out / "rows").glob("*.json"))) < 2:
            assert proc.poll() is None, proc.communicate()
            assert time.monotonic() < deadline, "no rows after 120 s"
            time.sleep(0.05)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 130, err
    assert "interrupted" in err and "run the same command again" in err
    saved = list((out / "rows").glob("*.json"))
    assert 2 <= len(saved) < 8
    for path in saved:  # whole rows only
        assert json.loads(path.read_text())["status"] == "ok"
    assert not (out / "results.csv").exists()

    rerun = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=300)
    assert rerun.returncode == 0, rerun.stderr
    assert f"reused {len(saved)}" in rerun.stdout
    assert f"computed {8 - len(saved)}" in rerun.stdout
    df = pd.read_csv(out / "results.csv")
    assert len(df) == 8 and (df["status"] == "ok").all()


# -- the command line -----------------------------------------------------------------------
@pytest.mark.parametrize(
    "argv, match",
    [
        (["--grid", "etta=1,2"], "did you mean 'eta'"),
        (["--grid", "eta=1:2"], "cannot read the values of eta"),
        (["--grid", "eta=a,b"], "cannot read the values of eta"),
        (["--grid", "horizon=10:20:4"], "cannot read the values of horizon"),
        (["--grid", "eta=1,2", "--grid", "eta=3"], "given twice"),
        (["--grid", "eta=1,2", "--steps", "0"], "steps"),
        (["--grid", "eta=1,2", "--policies", "switching,stay"], "policies"),
        (["--grid", "eta=1,2", "--workers", "0"], "--workers"),
        (["--grid", "eta=1,2", "--scheduler", "localhost"], "tcp://"),
    ],
)
def test_cli_bad_input_exits_2_with_one_line(tmp_path, capsys, argv, match):
    out = tmp_path / "out"
    assert main(["sweep", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and match in err, err
    assert not out.exists()  # nothing written


def test_cli_out_must_be_a_folder(tmp_path, capsys):
    f = tmp_path / "file"
    f.write_text("x")
    assert main(["sweep", "--grid", "eta=1,2", "--out", str(f)]) == 2
    assert "not a folder" in capsys.readouterr().err


def test_cli_grid_values():
    name, values = sweep_cli().parse_grid_option("transfer_weight=1e-6:1e-4:3:log")
    assert name == "transfer_weight"
    np.testing.assert_allclose(values, [1e-6, 1e-5, 1e-4], rtol=1e-14)
    assert sweep_cli().parse_grid_option("transfer_weight=1e-7:1e-3:5:log")[1] == [
        1e-7,
        1e-6,
        1e-5,
        1e-4,
        1e-3,
    ]  # exactly the values typed by hand
    assert sweep_cli().parse_grid_option("horizon=10:30:3") == ("horizon", [10, 20, 30])
    assert sweep_cli().parse_grid_option("u_bounds=-9/9,-5/5") == (
        "u_bounds",
        [(-9.0, 9.0), (-5.0, 5.0)],
    )
    assert sweep_cli().parse_grid_option("plant=modal,finite_element")[1] == [
        "modal",
        "finite_element",
    ]


def sweep_cli():
    from workbench.cli import sweep as module

    return module


# -- Dask: a real scheduler and two workers ------------------------------------------------------
def _dask_cli() -> list[str]:
    script = Path(sys.executable).with_name("dask")
    return [str(script)] if script.exists() else [sys.executable, "-m", "dask"]


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    """``dask scheduler`` + two ``dask worker`` processes on 127.0.0.1; torn down after."""
    distributed = pytest.importorskip("distributed")
    folder = tmp_path_factory.mktemp("dask")
    scheduler_file = folder / "scheduler.json"
    env = {
        **os.environ,
        "PYTHONPATH": str(ROOT),
        "OPENBLAS_NUM_THREADS": "1",
        # a task that kills its worker is run once more, then reported (KilledWorker)
        "DASK_DISTRIBUTED__SCHEDULER__ALLOWED_FAILURES": "1",
    }
    logs = open(folder / "dask.log", "w")  # noqa: SIM115 - closed in the finally
    common = dict(env=env, stdout=logs, stderr=subprocess.STDOUT, cwd=folder)
    procs = [
        subprocess.Popen(
            [*_dask_cli(), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
             "--scheduler-file", str(scheduler_file)],
            **common,
        )
    ]  # fmt: skip
    client = None
    try:
        deadline = time.monotonic() + 90
        while not scheduler_file.exists():
            assert procs[0].poll() is None, (folder / "dask.log").read_text()
            assert time.monotonic() < deadline, "the scheduler did not start"
            time.sleep(0.1)
        for i in range(2):
            procs.append(
                subprocess.Popen(
                    [*_dask_cli(), "worker", "--scheduler-file", str(scheduler_file),
                     "--nthreads", "1", "--nworkers", "1", "--host", "127.0.0.1",
                     "--no-dashboard", "--name", f"w{i}"],
                    **common,
                )
            )  # fmt: skip
        client = distributed.Client(scheduler_file=str(scheduler_file), timeout="60s")
        client.wait_for_workers(2, timeout=120)
        yield client
    finally:
        if client is not None:
            client.close()
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=30)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()
        logs.close()


def test_a_sweep_through_a_scheduler_and_two_workers_matches_one_process(cluster, local_rows):
    local = local_rows
    remote = wb.sweep(wb.paper_scenario(), GRID, STEPS, client=cluster, progress=False)
    assert (remote["status"] == "ok").all()
    _same_numbers(remote, local)
    # each worker built each MPC (two values of eta) at most once, and some worker built
    # each; which worker ran which task, and so who had a cache hit, is the scheduler's
    infos = list(cluster.run(sweep_worker.cache_info).values())
    builds = sum(info["mpc"]["misses"] for info in infos)
    assert 2 <= builds <= 2 * len(infos)
    assert all(info["mpc"]["misses"] <= 2 for info in infos)


def test_the_cli_through_the_scheduler_writes_everything(cluster, local_rows, tmp_path, capsys):
    out = tmp_path / "out"
    address = cluster.scheduler.address
    argv = [
        "sweep", "--grid", "eta=1.6631,1.2", "--grid", "transfer_weight=1e-3",
        "--steps", str(STEPS), "--scheduler", address, "--no-progress", "--out", str(out),
    ]  # fmt: skip
    assert main(argv) == 0
    names = {p.name for p in out.iterdir()}
    assert {"results.parquet", "results.csv", "sweep.toml", "sweep.json", "cost.png",
            "benefit.png", "rows"} <= names  # fmt: skip
    assert not [n for n in names if n.endswith(".tmp")]
    df = pd.read_parquet(out / "results.parquet")
    expected = local_rows.set_index("key").loc[df["key"]].reset_index()
    _same_numbers(df, expected)
    csv = pd.read_csv(out / "results.csv")
    np.testing.assert_array_equal(csv["cost"], df["cost"])  # CSV keeps every digit
    meta = json.loads((out / "sweep.json").read_text())
    assert meta["workbench"] == wb.__version__ and meta["steps"] == STEPS
    assert meta["rows"]["computed"] == 4
    assert wb.load_scenario(out / "sweep.toml") == wb.paper_scenario()
    # the same command again computes nothing
    assert main(argv) == 0
    assert "computed 0, reused 4" in capsys.readouterr().out


def test_a_task_that_kills_its_worker_becomes_a_row(cluster):
    """The task is retried once on the other worker; when that dies too, a row says so."""
    tasks = sweep_mod.plan(wb.paper_scenario(), {"transfer_weight": [1e-5, 1e-3]}, 10, ["fixed"])

    def crash_on_1e_3(scenario, policy, steps):
        if scenario.transfer_weight == 1e-3:
            os._exit(1)
        return sweep_worker.run_task(scenario, policy, steps)

    rows = {}
    sweep_mod.run_tasks(
        tasks, cluster, lambda t, r: rows.__setitem__(t.key, r), False, crash_on_1e_3
    )
    ok, crashed = (rows[t.key] for t in tasks)
    assert ok["status"] == "ok" and math.isfinite(ok["cost"])
    assert crashed["status"] == "worker_crash" and "KilledWorker" in crashed["message"]
    cluster.wait_for_workers(2, timeout=120)  # the nannies restart the workers


def test_the_default_local_cluster_gives_the_same_numbers(local_rows):
    """client=None: a LocalCluster of one-thread worker processes, closed afterwards."""
    df = wb.sweep(
        wb.paper_scenario(), {"eta": [1.2]}, STEPS, ("switching",), workers=1, progress=False
    )
    expected = local_rows.set_index("key").loc[df["key"]].reset_index()
    _same_numbers(df, expected)


def test_the_row_store_folds_its_files_into_one_every_so_often(tmp_path, monkeypatch):
    monkeypatch.setattr(sweep_mod, "CONSOLIDATE_EVERY", 2)
    store = sweep_mod.RowStore(tmp_path / "rows")
    rows = [{**sweep_worker.empty_result(), "key": f"k{i}", "status": "ok"} for i in range(3)]
    for row in rows:
        store.save(row)
    assert (tmp_path / "rows" / sweep_mod.CONSOLIDATED).exists()
    assert [p.name for p in (tmp_path / "rows").glob("*.json")] == ["k2.json"]
    assert sorted(store.load()) == ["k0", "k1", "k2"]
    store.save({**rows[0], "key": "crash", "status": "worker_crash"})
    assert "crash" not in store.load()  # a crash is computed again next time
