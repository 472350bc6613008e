"""The command line: help text, scenario overrides, TOML loading and the main job.

What a whole run of the main job writes is checked in ``test_report.py``, on the run
its summary tests share.
"""

import os
import signal
import subprocess
import sys
import textwrap
import time
from dataclasses import fields
from pathlib import Path

import pytest

import workbench as wb
from workbench.cli.main import build_parser, main, normalize_argv, scenario_from_args
from workbench.core.outputs import RunFolder
from workbench.scenario.definition import Scenario

ROOT = Path(__file__).resolve().parents[1]


def _args(*argv):
    return build_parser().parse_args(normalize_argv(["reproduce", *argv]))


def test_help_lists_every_scenario_field():
    text = build_parser()._subparsers._group_actions[0].choices["reproduce"].format_help()
    for f in fields(Scenario):
        assert f"--{f.name.replace('_', '-')}" in text
    for option in ("--out", "--steps", "--scenario", "--no-progress"):
        assert option in text


def test_module_help_runs():
    out = subprocess.run(
        [sys.executable, "-m", "workbench", "--help"], capture_output=True, text=True, check=True
    )
    assert "reproduce" in out.stdout


def test_overrides_and_toml(tmp_path):
    path = wb.paper_scenario().save(tmp_path / "s.toml")
    sc = scenario_from_args(
        _args(
            "--scenario",
            str(path),
            "--kappa",
            "0.2",
            "--positions",
            "0.2,0.6",
            "--start-position",
            "0.6",
        )
    )
    assert sc.kappa == 0.2 and sc.positions == (0.2, 0.6) and sc.start_position == 0.6
    assert sc.eta == wb.paper_scenario().eta


@pytest.mark.parametrize(
    ("argv", "field"),
    [(["--kappa", "abc"], "kappa"), (["--positions", "0.1,1.5"], "positions")],
)
def test_bad_overrides_name_the_field(argv, field, capsys):
    with pytest.raises(SystemExit):
        main(["reproduce", *argv])
    assert field in capsys.readouterr().err


def test_negative_values_work_as_the_help_shows_them():
    sc = scenario_from_args(_args("--u-bounds", "-9,9", "--x-bounds", "-1,2", "--eta", "-0.5"))
    assert sc.u_bounds == (-9.0, 9.0) and sc.x_bounds == (-1.0, 2.0) and sc.eta == -0.5
    help_text = build_parser()._subparsers._group_actions[0].choices["reproduce"].format_help()
    assert "-9,9" in help_text


def _refused(capsys, *argv):
    with pytest.raises(SystemExit) as info:
        main(["reproduce", "--no-progress", "--steps", "2", *argv])
    err = capsys.readouterr().err
    assert info.value.code == 2
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert lines[0].startswith("usage: python -m workbench reproduce")  # reproduce's own
    assert len(lines) == 2 and lines[1].startswith("python -m workbench reproduce: error:")
    return lines[1]


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--mpc-solver", "GUROBI"], "--mpc-solver"),
        (["--plant-resolution", "100000"], "--plant-resolution"),
        (["--u-bounds", "-inf,inf"], "--u-bounds"),
        (["--u-bounds=inf,inf"], "--u-bounds"),
        (["--kappa", "True"], "--kappa"),
        (["--steps", "0"], "--steps"),
        (["--steps", "10000000"], "--steps"),
        (["--out", ""], "--out must name a folder"),
        (["--scenario", "no-such-file.toml"], "does not exist"),
    ],
)
def test_bad_input_exits_2_with_one_line_naming_the_flag(tmp_path, capsys, argv, expected):
    assert expected in _refused(capsys, "--out", str(tmp_path / "o"), *argv)
    assert not (tmp_path / "o").exists()


@pytest.mark.parametrize("argv", [["--eta", "20"], ["--u-bounds=0,0"], ["--horizon", "1"]])
def test_an_infeasible_start_is_refused_before_any_file(tmp_path, capsys, argv):
    line = _refused(capsys, "--out", str(tmp_path / "o"), *argv)
    assert "infeasible from the start" in line and "Hint" in line
    assert not (tmp_path / "o").exists()


def test_output_folder_problems_are_refused_before_any_file(tmp_path, capsys):
    (tmp_path / "file").write_text("x")
    assert "is a file" in _refused(capsys, "--out", str(tmp_path / "file"))
    assert "not a file" in _refused(capsys, "--scenario", str(tmp_path))


def test_an_unknown_toml_field_gets_a_suggestion(tmp_path, capsys):
    path = tmp_path / "s.toml"
    path.write_text("u_bound = [-9.0, 9.0]\n")
    assert "did you mean 'u_bounds'" in _refused(capsys, "--scenario", str(path))


def test_an_internal_error_prints_one_line_and_points_at_debug(tmp_path, capsys, monkeypatch):
    from workbench import report

    def broken(*args, **kwargs):
        raise RuntimeError("something inside broke")

    monkeypatch.setattr(report, "assemble", broken)  # after the loops and the DMOC figures
    out = tmp_path / "o"
    argv = ["reproduce", "--out", str(out), "--steps", "2", "--no-progress"]
    assert main(argv) == 1
    err = capsys.readouterr().err
    assert "--debug" in err and "Traceback" not in err and len(err.strip().splitlines()) == 1
    assert [p.name for p in out.iterdir()] == [".workbench.lock"]  # nothing half-written
    monkeypatch.setattr(report, "prepared", broken)  # fail sooner this time
    assert main([*argv, "--debug"]) == 1
    assert "Traceback" in capsys.readouterr().err


def test_a_second_run_into_a_locked_folder_is_refused(tmp_path, capsys):
    out = tmp_path / "o"
    with RunFolder(out):
        code = main(["reproduce", "--out", str(out), "--steps", "2", "--no-progress"])
    assert code == 2
    assert "in use by another run" in capsys.readouterr().err


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_an_interrupted_run_leaves_the_folder_as_it_was(tmp_path, signum):
    out = tmp_path / "o"
    out.mkdir()
    (out / "fig3_profile.png").write_bytes(b"from an earlier run")
    (out / "summary.json").write_text('{"earlier": true}')
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    proc = subprocess.Popen(
        [sys.executable, "-m", "workbench", "reproduce", "--out", str(out), "--no-progress"],
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        # Ctrl-C as in a terminal: a test run started in the background (`&`) ignores
        # SIGINT, and its children would inherit that
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    deadline = time.monotonic() + 120
    # mid-run: the staging folder exists from the start of the loops, several seconds
    # before the end (the figures are written into it only after the loops); a second
    # later the workers are forked and the loops run
    while not list(out.glob(".staging-*")):
        assert proc.poll() is None and time.monotonic() < deadline, proc.stderr.read()
        time.sleep(0.05)
    time.sleep(1.0)
    assert proc.poll() is None, "the run ended before it could be interrupted"
    proc.send_signal(signum)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode != 0 and b"Traceback" not in err
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.name != ".workbench.lock"}
    assert after == before


def test_a_signal_lost_while_the_workers_fork_still_stops_the_run(tmp_path):
    """A SIGTERM whose KeyboardInterrupt Python drops in an at-fork hook stops the run.

    Python reports and ignores an exception raised in an at-fork hook, which is where
    the handler runs when a signal arrives while a pool forks a worker. Here a hook of
    the test's own raises SIGTERM right after the first fork, every time.
    """
    out = tmp_path / "o"
    out.mkdir()
    (out / "summary.json").write_text('{"earlier": true}')
    before = {p.name: p.read_bytes() for p in out.iterdir()}
    code = textwrap.dedent(f"""
        import os, signal, sys
        fired = []
        def hook():
            if not fired:
                fired.append(True)
                signal.raise_signal(signal.SIGTERM)
        os.register_at_fork(after_in_parent=hook)
        from workbench.cli.main import main
        argv = ["reproduce", "--out", {str(out)!r}, "--no-progress", "--jobs", "2"]
        sys.exit(main(argv + ["--steps", "20"]))
        """)
    env = dict(os.environ, PYTHONPATH=str(ROOT), OPENBLAS_NUM_THREADS="1")
    proc = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300
    )
    assert "Exception ignored" in proc.stderr, proc.stderr  # where the signal was lost
    assert proc.returncode == 130, proc.stderr
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.name != ".workbench.lock"}
    assert after == before
