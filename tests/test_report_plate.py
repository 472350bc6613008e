"""``reproduce --scenario`` on a plate scenario (issue 25): files, numbers, Remark 1.

A small copy of examples/plate.toml (fewer modes, nodes and steps; three candidates, one
on the nodal line zeta_1 = 0.5 of the unstable mode (1, 0)) runs through the command
line once. Then:

* every figure of PLATE_FIGURES and the summary are written, and summary.json lists
  them with their SHA-256;
* the summary's numbers equal a recomputation from independent runs of the same
  scenario: each closed-loop cost J_cl = sum_i Q |x_i|^2 + R u_i^2 from the run's norms
  and inputs, and the ratios "moving / fixed";
* the candidate on the nodal line is reported infeasible with its reason (Remark 1) and
  zero controllability; the others are feasible;
* a bar field's option and a bad plate file are refused, named, with exit code 2;
* the bar's reproduce is held unchanged by tests/test_cli.py and tests/test_report*.py.
"""

from __future__ import annotations

import hashlib
import json
import re
import warnings
from pathlib import Path

import numpy as np
import pytest

from workbench.cli.main import main
from workbench.plots.style import layout_problems
from workbench.report.plate import PLATE_FIGURES, plate_comparison, plate_figure, run_plate
from workbench.scenario.plate import load_plate_scenario

pytest.importorskip("daqp")

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "plate.toml"
BLIND = (0.5, 0.3)


def small_copy(folder: Path) -> Path:
    text = EXAMPLE.read_text()
    text = re.sub(
        r"(?ms)^positions = \[.*?^\]", "positions = [[0.25, 0.15], [0.5, 0.3], [0.75, 0.45]]", text
    )
    for old, new in (
        ("n_modes = 16", "n_modes = 10"),
        ("plant_nodes = [21, 13]", "plant_nodes = [11, 7]"),
        ("steps = 200", "steps = 40"),
    ):
        assert old in text
        text = text.replace(old, new)
    path = folder / "plate_small.toml"
    path.write_text(text)
    return path


@pytest.fixture(scope="module")
def plate_run(tmp_path_factory):
    folder = tmp_path_factory.mktemp("plate")
    scenario = small_copy(folder)
    out = folder / "out"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        status = main(
            ["reproduce", "--scenario", str(scenario), "--out", str(out), "--no-progress"]
        )
    assert status == 0
    return scenario, out


def test_every_figure_and_the_summary_are_written(plate_run):
    _, out = plate_run
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted([*PLATE_FIGURES, "summary.md", "summary.json"])
    summary = json.loads((out / "summary.json").read_text())
    listed = {f["name"]: f["sha256"] for f in summary["run"]["files"]}
    assert set(listed) == {*PLATE_FIGURES, "summary.md"}
    for name, digest in listed.items():
        assert hashlib.sha256((out / name).read_bytes()).hexdigest() == digest
    for name in PLATE_FIGURES:
        assert (out / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_the_summarys_numbers_are_recomputed_from_the_runs(plate_run):
    scenario, out = plate_run
    psc = load_plate_scenario(scenario)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_plate(psc)  # an independent run of the same scenario
    summary = json.loads((out / "summary.json").read_text())
    md = (out / "summary.md").read_text()
    assert [tuple(r["start"]) for r in summary["starts"]] == list(psc.positions)
    for row in summary["starts"]:
        runs = result.runs[tuple(row["start"])]
        sw = runs.switching
        j_sw = float(np.sum(psc.Q * sw.l2_norm[:-1] ** 2 + psc.R * sw.u**2))
        assert row["switching"]["cost"] == pytest.approx(j_sw, rel=1e-9)
        point = f"({row['start'][0]:g}, {row['start'][1]:g})"
        if tuple(row["start"]) == BLIND:
            assert runs.fixed is None and row["fixed"] is None and row["ratio"] is None
            assert re.search(rf"\| {re.escape(point)} \| [\d,.]+ \| infeasible \| - \|", md)
            continue
        fx = runs.fixed
        j_fx = float(np.sum(psc.Q * fx.l2_norm[:-1] ** 2 + psc.R * fx.u**2))
        assert row["fixed"]["cost"] == pytest.approx(j_fx, rel=1e-9)
        assert row["ratio"] == pytest.approx(j_sw / j_fx, rel=1e-9)
        assert row["moving_pays"] == (j_sw < j_fx)
        line = f"| {point} | {j_sw:,.1f} | {j_fx:,.1f} | {j_sw / j_fx:.3f} |"
        assert line in md


def test_the_candidate_on_the_nodal_line_is_reported_with_its_reason(plate_run):
    _, out = plate_run
    md = (out / "summary.md").read_text()
    section = md.split("## Infeasible candidates")[1].split("##")[0]
    assert (
        "- (0.5, 0.3): Remark 1: at (0.5, 0.3) the actuator cannot steer the unstable mode "
        "(1, 0) (on its nodal line zeta_1 = 0.5)"
    ) in section
    assert section.count("\n- ") == 1
    summary = json.loads((out / "summary.json").read_text())
    ctrl = {tuple(c["position"]): c["controllability"] for c in summary["candidates"]}
    assert ctrl[BLIND] == 0.0 and all(v > 0 for p, v in ctrl.items() if p != BLIND)
    first = {tuple(c["position"]): c for c in summary["first_decision"]}
    assert not first[BLIND]["feasible"] and "Remark 1" in first[BLIND]["reason"]
    assert summary["starts"][1]["switching"]["stabilized"]  # the policy leaves the line


def test_the_figures_fit_a_slide():
    psc = load_plate_scenario(EXAMPLE)
    import dataclasses

    psc = dataclasses.replace(
        psc,
        steps=8,
        n_modes=6,
        plant_nodes=(9, 5),
        positions=((0.25, 0.15), BLIND),
        start_position=BLIND,
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = run_plate(psc)
    summary = plate_comparison(result)
    for name in PLATE_FIGURES:
        assert layout_problems(plate_figure(name, result, summary)) == [], name


def _refused(capsys, *argv) -> str:
    with pytest.raises(SystemExit) as info:
        main(["reproduce", "--no-progress", *argv])
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert "Traceback" not in err
    return err.strip().splitlines()[-1]


def test_a_bar_option_and_a_bad_plate_file_are_refused_by_name(tmp_path, capsys):
    line = _refused(
        capsys, "--scenario", str(EXAMPLE), "--kappa", "0.2", "--out", str(tmp_path / "o")
    )
    assert "--kappa does not apply to a plate scenario" in line
    bad = tmp_path / "bad.toml"
    bad.write_text(
        EXAMPLE.read_text().replace("start_position = [0.5, 0.3]", "start_position = [0.5, 0.9]")
    )
    line = _refused(capsys, "--scenario", str(bad), "--out", str(tmp_path / "o"))
    assert "--scenario:" in line and "start_position" in line
    assert not (tmp_path / "o").exists()  # nothing written
