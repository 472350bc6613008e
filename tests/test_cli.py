"""The command line: help text, scenario overrides, TOML loading and the main job."""

import json
import subprocess
import sys
from dataclasses import fields

import pytest

import workbench as wb
from workbench.__main__ import build_parser, main, scenario_from_args
from workbench.scenario import Scenario


def _args(*argv):
    return build_parser().parse_args(["reproduce", *argv])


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


def test_reproduce_writes_figures_and_summary(tmp_path):
    out = tmp_path / "out"
    assert main(["reproduce", "--out", str(out), "--steps", "12", "--no-progress"]) == 0
    for name in (
        "fig2_dmoc_transfer.png",
        "dmoc_energy.png",
        "fig3_profile.png",
        "fig4_input.png",
        "fig5_arm.png",
        "constraint.png",
        "summary.md",
        "summary.json",
    ):
        assert (out / name).stat().st_size > 0, name
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary["runs"]) == {
        "switching",
        *(f"fixed {p:g}" for p in wb.paper_scenario().positions),
    }
    for run in summary["runs"].values():
        assert run["max_abs_input"] <= 9.0 + 1e-7
