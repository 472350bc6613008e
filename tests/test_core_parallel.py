"""The worker pool (workbench.core.parallel) and the study run on it.

Truth: the same study run in this process (``jobs=1``), whose results the workers must
reproduce; and the pool's contract (inherited objects, errors and dead workers reach the
caller, bad ``jobs`` is refused).
"""

from __future__ import annotations

import dataclasses
import os
from concurrent.futures.process import BrokenProcessPool

import numpy as np
import pytest

import workbench as wb
from workbench.cli.main import main
from workbench.core.parallel import WorkerPool, can_fork, inherited
from workbench.report.results import run_study

needs_fork = pytest.mark.skipif(not can_fork(), reason="worker processes need fork")


def _pid_and(name):
    return os.getpid(), inherited(name)


def _type_name(name):
    return type(inherited(name)).__name__


def _fail():
    raise ValueError("a task failed")


def _die():
    os._exit(3)


@needs_fork
def test_workers_inherit_objects_and_run_in_other_processes():
    marker = object.__new__(type("Unpicklable", (), {"__reduce__": None}))
    with WorkerPool(2, thing=marker, number=41) as pool:
        assert pool.parallel
        pid, number = pool.submit(_pid_and, "number").result()
        assert pool.submit(_type_name, "thing").result() == "Unpicklable"  # never pickled
    assert pid != os.getpid() and number == 41


def test_one_job_runs_here_with_the_same_inherited_objects():
    with WorkerPool(1, number=7) as pool:
        assert not pool.parallel
        assert pool.submit(_pid_and, "number").result() == (os.getpid(), 7)


@needs_fork
def test_a_background_pool_of_one_runs_in_another_process():
    with WorkerPool(1, background=True, number=5) as pool:
        assert pool.parallel
        pid, number = pool.submit(_pid_and, "number").result()
    assert pid != os.getpid() and number == 5
    with pytest.raises(TypeError, match="background"):
        WorkerPool(1, background="yes")


@needs_fork
def test_the_dmoc_figures_rendered_in_the_background_are_the_ones_rendered_here():
    from workbench import report

    sc = wb.paper_scenario()
    with WorkerPool(1, background=True) as pool:
        there = pool.submit(report.dmoc_png, "fig2_dmoc_transfer.png", sc).result()
    assert there == report.dmoc_png("fig2_dmoc_transfer.png", sc)
    assert there.startswith(b"\x89PNG")


@needs_fork
def test_a_transfer_table_solved_in_the_background_is_the_one_solved_here():
    from workbench.policy.switching import Study, transfer_table

    sc = wb.paper_scenario()
    with WorkerPool(1, background=True) as pool:
        there = pool.submit(transfer_table, sc).result()
    here = transfer_table(sc)
    assert there.positions == here.positions
    np.testing.assert_array_equal(there.cost, here.cost)
    for row_there, row_here in zip(there.trajectory, here.trajectory, strict=True):
        for q_there, q_here in zip(row_there, row_here, strict=True):
            np.testing.assert_array_equal(q_there, q_here)
    study = Study(sc)
    assert study.with_table(there) is study and study.table is there
    with pytest.raises(ValueError, match="positions"):
        Study(dataclasses.replace(sc, positions=(0.2, 0.8))).with_table(there)
    with pytest.raises(TypeError, match="TransferTable"):
        Study(sc).with_table({"cost": here.cost})


@pytest.mark.parametrize("jobs", [1, 2])
def test_a_failing_task_raises_for_the_caller(jobs):
    with WorkerPool(jobs) as pool:
        with pytest.raises(ValueError, match="a task failed"):
            pool.submit(_fail).result()


@needs_fork
def test_a_dead_worker_is_reported_not_waited_for():
    with WorkerPool(2) as pool, pytest.raises(BrokenProcessPool):
        pool.submit(_die).result(timeout=60)


@pytest.mark.parametrize("jobs", [0, -1, 1.5, True])
def test_bad_jobs_are_refused_naming_the_argument(jobs):
    with pytest.raises((ValueError, TypeError), match="jobs"):
        WorkerPool(jobs)


def test_the_cli_refuses_bad_jobs(tmp_path, capsys):
    with pytest.raises(SystemExit) as exit_info:
        main(["reproduce", "--out", str(tmp_path / "o"), "--jobs", "0"])
    assert exit_info.value.code == 2
    assert "--jobs" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


@needs_fork
def test_the_study_on_two_workers_equals_the_study_here():
    sc = wb.paper_scenario()
    here, there = run_study(sc, steps=12, jobs=1), run_study(sc, steps=12, jobs=2)
    pairs = [(here.switching, there.switching)]
    pairs += [(here.fixed[p], there.fixed[p]) for p in sc.positions]
    pairs += [(here.from_start[p], there.from_start[p]) for p in sc.positions]
    for a, b in pairs:
        np.testing.assert_allclose(b.u, a.u, rtol=1e-9, atol=1e-9)
        np.testing.assert_array_equal(b.position, a.position)
        assert b.cost == pytest.approx(a.cost, rel=1e-9)
        assert b.status == a.status


def test_a_pool_has_at_most_four_workers_per_core():
    from workbench.core.parallel import MAX_JOBS_PER_CORE, max_jobs

    assert MAX_JOBS_PER_CORE == 4 and max_jobs() == 4 * (os.cpu_count() or 1)
    with pytest.raises(ValueError, match=rf"jobs must be an integer in \[1, {max_jobs()}\]"):
        WorkerPool(max_jobs() + 1)
    assert WorkerPool(max_jobs()).jobs == max_jobs()  # nothing is forked before `with`
