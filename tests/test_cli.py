"""The command line: help text, scenario overrides, TOML loading and the main job.

What a whole run of the main job writes is checked in ``test_report.py``, on the run
its summary tests share.
"""

import json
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
from workbench.cli.main import main
from workbench.cli.parser import build_parser, normalize_argv
from workbench.cli.preflight import scenario_from_args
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


@pytest.mark.parametrize(
    ("argv", "suggestion"),
    [
        (["--step", "100"], "--steps"),  # an abbreviation is refused, not taken as --steps
        (["--etaa", "2"], "--eta"),
        (["--no-prog"], "--no-progress"),
        (["--start-positon=0.5"], "--start-position"),
    ],
)
def test_an_unknown_or_abbreviated_option_gets_reproduces_usage_and_a_suggestion(
    tmp_path, capsys, argv, suggestion
):
    line = _refused(capsys, "--out", str(tmp_path / "o"), *argv)
    assert f"unrecognized arguments: {' '.join(argv)} (did you mean {suggestion}?)" in line
    assert not (tmp_path / "o").exists()


def test_no_parser_accepts_abbreviations(capsys):
    parser = build_parser()
    subs = parser._subparsers._group_actions[0].choices
    assert not parser.allow_abbrev and set(subs) == {"reproduce", "sweep"}
    assert not any(sub.allow_abbrev for sub in subs.values())
    with pytest.raises(SystemExit) as info:
        main(["sweep", "--grid", "eta=1,2", "--out", "o", "--step", "3"])
    err = capsys.readouterr().err
    assert info.value.code == 2 and err.startswith("usage: python -m workbench sweep")
    assert "unrecognized arguments: --step 3 (did you mean --steps?)" in err


def test_positions_without_their_start_say_which_option_to_add(tmp_path, capsys):
    line = _refused(capsys, "--out", str(tmp_path / "o"), "--positions", "0.2,0.5,0.8")
    assert "--start-position must be one of positions (0.2, 0.5, 0.8), got 0.1" in line
    assert line.endswith("give --start-position too, e.g. --start-position 0.2")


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
    assert list(out.iterdir()) == []  # nothing half-written, no lock left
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
    assert proc.returncode == 128 + signum and b"Traceback" not in err  # 130 or 143
    after = {p.name: p.read_bytes() for p in out.iterdir()}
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
    assert proc.returncode == 143, proc.stderr  # 128 + SIGTERM
    after = {p.name: p.read_bytes() for p in out.iterdir()}
    assert after == before


# -- budgets, paths, a full disk and signals (issue 21) ---------------------------------

_MANY_SENSORS = ",".join(f"{(i + 1) / 100_001:.8f}" for i in range(100_000))
_MANY_POSITIONS = ",".join(f"{(i + 1) / 2001:.6f}" for i in range(2000))


@pytest.mark.parametrize(
    ("argv", "expected"),
    [
        (["--jobs", "100000"], "--jobs must be a whole number from 1 to"),
        (["--positions", "0.1,,0.3", "--start-position", "0.1"], "item 2 is empty"),
        (["--positions", "0.1,0.3,"], "item 3 is empty"),
        (["--kappa", "1e308"], "--kappa must be at most 1e+06"),
        (["--u-bounds=-1e308,1e308"], "--u-bounds must be at most 1e+06"),
        (["--transfer-weight", "1e308"], "--transfer-weight must be at most 1e+06"),
        (
            ["--arm-mass", "1e6", "--transfer-weight", "1e3"],
            "--transfer-weight: transfer_weight x",
        ),
        (["--dmoc-steps", "100000"], "--dmoc-steps must be an integer in [2, 5000]"),
        (["--sensors", _MANY_SENSORS], "--sensors must hold at most 100"),
        (["--positions", _MANY_POSITIONS, "--start-position", "0.0005"], "--positions must hold"),
        (["--save-scenario", "/nonexistent/x.toml"], "--save-scenario '/nonexistent/x.toml'"),
    ],
)
def test_every_budget_and_range_is_checked_first_naming_the_option(
    tmp_path, capsys, argv, expected
):
    assert expected in _refused(capsys, "--out", str(tmp_path / "o"), *argv)
    assert not (tmp_path / "o").exists()


def test_the_help_documents_the_ranges_and_the_jobs_cap():
    from workbench.core.parallel import MAX_JOBS_PER_CORE

    text = " ".join(_reproduce_help().split())
    assert f"1 to {MAX_JOBS_PER_CORE} x the cores" in text
    assert "|value| <= 1e+06 (default 0.15)" in text  # --kappa
    assert "at most 20 entries" in text and "at most 1e+15" in text


def _reproduce_help() -> str:
    return build_parser()._subparsers._group_actions[0].choices["reproduce"].format_help()


def _earlier_run(out: Path) -> dict:
    out.mkdir()
    (out / "fig3_profile.png").write_bytes(b"from an earlier run")
    (out / "summary.json").write_text('{"earlier": true}')
    return {p.name: p.read_bytes() for p in out.iterdir()}


def _as_it_was(out: Path, before: dict) -> bool:
    return {p.name: p.read_bytes() for p in out.iterdir()} == before


_SMALL = ["--steps", "2", "--no-progress", "--jobs", "1", "--positions", "0.1"]


def test_a_full_disk_ends_with_one_line_naming_the_folder_and_the_cause(
    tmp_path, capsys, monkeypatch
):
    """ENOSPC at the first write into the output folder: exit 1, no "internal error"."""
    import errno

    from workbench.core import outputs

    out = tmp_path / "o"
    before = _earlier_run(out)
    real_fsync = os.fsync

    def full(fd):  # the disk of --out is full: fsync is where a write reports it
        if os.readlink(f"/proc/self/fd/{fd}").startswith(str(out)):
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        real_fsync(fd)

    monkeypatch.setattr(outputs.os, "fsync", full)
    assert main(["reproduce", "--out", str(out), *_SMALL]) == 1
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1, err
    assert f"cannot write into {str(out)!r}" in err and "(ENOSPC)" in err
    assert "internal error" not in err and "Traceback" not in err
    assert _as_it_was(out, before)


@pytest.mark.parametrize(("signum", "code"), [(signal.SIGTERM, 143)])  # SIGINT: see above
def test_a_signal_during_the_loops_exits_128_plus_the_signal(
    tmp_path, capsys, monkeypatch, signum, code
):
    from workbench import report

    real = report.study_run

    def first_loop_signalled(run, steps):
        signal.raise_signal(signum)  # the handler raises here, in the first closed loop
        return real(run, steps)

    monkeypatch.setattr(report, "study_run", first_loop_signalled)
    saved = signal.signal(signal.SIGINT, signal.default_int_handler)  # as in a terminal
    try:
        out = tmp_path / "o"
        before = _earlier_run(out)
        assert main(["reproduce", "--out", str(out), *_SMALL]) == code
    finally:
        signal.signal(signal.SIGINT, saved)
    err = capsys.readouterr().err
    assert "interrupted" in err and "Traceback" not in err
    assert _as_it_was(out, before)


def test_a_sigterm_right_after_the_commit_still_exits_0(tmp_path, capsys, monkeypatch):
    """The signal arrives while the commit still holds signals: it is delivered once the
    new run is in place, and only remembered."""
    import workbench.cli.main as cli

    real = cli._committed

    def committed_then_signalled():
        real()
        signal.raise_signal(signal.SIGTERM)  # pending: SIGTERM is blocked until the commit ends

    monkeypatch.setattr(cli, "_committed", committed_then_signalled)
    out = tmp_path / "o"
    _earlier_run(out)
    save = tmp_path / "o" / "scenario.toml"
    assert main(["reproduce", "--out", str(out), *_SMALL, "--save-scenario", str(save)]) == 0
    assert cli._SIGNALLED == [signal.SIGTERM]  # it did arrive
    summary = json.loads((out / "summary.json").read_text())
    assert "run" in summary and not (out / "fig3_profile.png").read_bytes().startswith(b"from")
    assert wb.load_scenario(save).positions == (0.1,)
    assert str(out / "summary.json") in capsys.readouterr().out


def test_the_command_line_leaves_signals_ignored_once_its_status_is_decided(tmp_path):
    saved = signal.getsignal(signal.SIGTERM), signal.getsignal(signal.SIGINT)
    try:
        with pytest.raises(SystemExit):
            main(
                ["reproduce", "--out", str(tmp_path / "o"), "--kappa", "x"], restore_signals=False
            )
        assert signal.getsignal(signal.SIGTERM) is signal.SIG_IGN
        assert signal.getsignal(signal.SIGINT) is signal.SIG_IGN
    finally:
        signal.signal(signal.SIGTERM, saved[0])
        signal.signal(signal.SIGINT, saved[1])


_AT_IMPORT = """
import importlib.abc, signal, sys

class Signal(importlib.abc.MetaPathFinder):
    def find_spec(self, name, path=None, target=None):
        if name == "cvxpy":  # the imports of the first second of a run
            signal.raise_signal(signal.{signame})
        return None

sys.meta_path.insert(0, Signal())
"""


@pytest.mark.parametrize(("signame", "code"), [("SIGINT", 130), ("SIGTERM", 143)])
def test_a_signal_during_the_imports_exits_128_plus_the_signal(tmp_path, signame, code):
    hook = tmp_path / "hook"
    hook.mkdir()
    (hook / "sitecustomize.py").write_text(_AT_IMPORT.format(signame=signame))
    env = dict(os.environ, PYTHONPATH=f"{hook}{os.pathsep}{ROOT}")
    out = tmp_path / "o"
    proc = subprocess.run(
        [sys.executable, "-m", "workbench", "reproduce", "--out", str(out), "--steps", "1"],
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),  # as in a terminal
    )
    assert proc.returncode == code, proc.stderr
    assert "Traceback" not in proc.stderr and "interrupted while starting" in proc.stderr
    assert not out.exists()


def test_the_sweep_refuses_empty_grid_items_and_too_many_workers(tmp_path, capsys):
    out = tmp_path / "s"
    for argv, expected in [
        (["--grid", "arm_mass=10,,100"], "an item of arm_mass is empty"),
        (["--grid", "arm_mass=10,100", "--workers", "100000"], "--workers must be from 1 to"),
    ]:
        assert main(["sweep", "--out", str(out), "--steps", "2", *argv]) == 2
        assert expected in capsys.readouterr().err
    assert not out.exists()


def test_a_full_disk_ends_the_sweep_with_one_line(tmp_path, capsys, monkeypatch):
    import errno

    from workbench.cli import sweep as sweep_cli

    def full(path, text):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(path))

    monkeypatch.setattr(sweep_cli, "_write_text", full)
    out = tmp_path / "s"
    argv = ["sweep", "--grid", "arm_mass=10", "--steps", "2", "--scheduler", "synchronous"]
    assert main([*argv, "--out", str(out)]) == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "(ENOSPC)" in err and str(out / "sweep.toml") in err


def test_a_sigterm_stops_the_sweep_with_143_and_keeps_its_rows(tmp_path, capsys, monkeypatch):
    from workbench.cli import sweep as sweep_cli

    def signalled(*args, **kwargs):
        signal.raise_signal(signal.SIGTERM)  # while the rows are computed

    monkeypatch.setattr(sweep_cli, "sweep", signalled)
    out = tmp_path / "s"
    argv = ["sweep", "--grid", "arm_mass=10", "--steps", "2", "--scheduler", "synchronous"]
    assert main([*argv, "--out", str(out)]) == 143
    err = capsys.readouterr().err
    assert "finished rows are saved" in err and "Traceback" not in err
    assert signal.getsignal(signal.SIGTERM) is not sweep_cli._stop  # restored
