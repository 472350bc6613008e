"""The summary's text is written from the run's own numbers, and says what they show."""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

import workbench as wb
from workbench import report
from workbench.cli.main import main
from workbench.core.outputs import INCOMPLETE_NAME, sha256
from workbench.policy import Study


def _summary(fair, runs, predictions=(), nodes=(), n_modes=15, start=0.1):
    """A hand-made summary, as :func:`report.comparison` builds it."""
    return {
        "scenario": {"n_modes": n_modes, "start_position": start, "initial_profile": "sine"},
        "steps": 250,
        "runs": {name: {"cost": c} for name, c in runs.items()},
        "best_fixed_position": min(
            (float(k.split()[1]) for k in runs if k.startswith("fixed")),
            key=lambda p: runs[f"fixed {p:g}"],
        ),
        "fair": fair,
        "predictions": list(predictions),
        "unstable_nodes": list(nodes),
    }


def _row(start, sw, fx, path):
    moves = [{"from": a, "to": b, "time": 0.0} for a, b in zip(path, path[1:], strict=False)]
    return {
        "start": start,
        "switching_cost": sw,
        "fixed_cost": fx,
        "ratio": fx / sw,
        "path": path,
        "moves": moves,
    }


def test_explain_says_what_the_numbers_show():
    fair = [
        _row(0.1, 778.0, 13377.0, [0.1, 0.9]),
        _row(0.5, 480.0, 480.0, [0.5]),
        _row(0.9, 900.0, 600.0, [0.9, 0.1]),
    ]
    runs = {"switching": 778.0, "fixed 0.1": 13377.0, "fixed 0.5": 480.0, "fixed 0.9": 600.0}
    preds = [
        {
            "time": 0.0,
            "from": 0.1,
            "to": 0.9,
            "predicted": 777.0,
            "closed_loop": 778.0,
            "relative_difference": 1 / 778,
            "later_moves": 0,
            "candidates": {0.1: 7.6e5, 0.5: 3921.0, 0.9: 777.0},
        }
    ]
    nodes = [{"position": 0.5, "mode": 1, "content": 0.0}]
    text = report.explain(_summary(fair, runs, preds, nodes, n_modes=7))
    assert "Moving pays from 1 of 3 start positions (0.1)" in text
    assert f"{13377 / 778:.3g} times lower" in text
    assert "From 0.5 the policy never moves" in text
    assert "From 0.9 moving does not pay" in text and "50 % more" in text
    # the start-position effect, with the first decision's prediction for going to 0.5
    assert "fixed at 0.5 (480)" in text and "would cost 3921" in text
    assert "777 → 778 (0.1 to 0.9)" in text and "agree to 0.13 %" in text
    assert "7-mode MPC" in text and "15" not in text.replace("0.15", "")
    assert "φ₁(0.5) = 0" in text and "no φ₁ content" in text
    assert "must get there" not in text


def test_explain_does_not_claim_a_match_it_does_not_have():
    fair = [_row(0.1, 700.0, 900.0, [0.1, 0.3])]
    runs = {"switching": 700.0, "fixed 0.1": 900.0, "fixed 0.3": 800.0}
    preds = [
        {
            "time": 0.0,
            "from": 0.1,
            "to": 0.3,
            "predicted": 600.0,
            "closed_loop": 700.0,
            "relative_difference": 100 / 700,
            "later_moves": 0,
            "candidates": {0.1: 900.0, 0.3: 600.0},
        }
    ]
    text = report.explain(_summary(fair, runs, preds))
    assert "differ by up to 14 %" in text and "agree" not in text
    assert "at or below every fixed position" in text
    assert "Remark 1" not in text


def test_unstable_nodes_are_remark_1():
    rows = report.unstable_nodes(wb.paper_scenario())
    # Neumann: phi_1 = sqrt(2) cos(pi z) vanishes at 0.5, and sin(pi z) is even about 0.5
    assert [(r["position"], r["mode"]) for r in rows] == [(0.5, 1)]
    assert abs(rows[0]["content"]) < 1e-12
    shifted = dataclasses.replace(wb.paper_scenario(), initial_profile="cosine")
    (row,) = report.unstable_nodes(shifted)
    # cos(pi z) = phi_1 / sqrt(2): all of its content is in phi_1
    assert row["content"] == pytest.approx(1.0)


@pytest.fixture(scope="module")
def small_run(tmp_path_factory):
    """The main job on a scenario far from the paper's: 6 modes, three positions.

    The bounds are the paper's, given as the negative values the help shows.
    """
    out = tmp_path_factory.mktemp("out")
    argv = [
        "reproduce",
        "--out",
        str(out),
        "--steps",
        "20",
        "--no-progress",
        "--n-modes",
        "6",
        "--positions",
        "0.2,0.5,0.8",
        "--start-position",
        "0.8",
        "--plant-resolution",
        "61",
        "--u-bounds",
        "-9,9",
        "--x-bounds",
        "-1,2",
    ]
    assert main(argv) == 0
    return out


def test_reproduce_writes_figures_and_summary(small_run):
    out = small_run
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
    assert set(summary["runs"]) == {"switching", "fixed 0.2", "fixed 0.5", "fixed 0.8"}
    for run in summary["runs"].values():
        assert run["max_abs_input"] <= 9.0 + 1e-7
    # The manifest: every other file of the run with its SHA-256, the version, the time.
    manifest = summary["run"]
    on_disk = {p.name for p in out.iterdir() if not p.name.startswith(".")}
    assert {f["name"] for f in manifest["files"]} == on_disk - {"summary.json"}
    for f in manifest["files"]:
        assert f["sha256"] == sha256(out / f["name"]), f["name"]
    assert manifest["version"] == wb.__version__ and manifest["time"].endswith("+00:00")
    assert summary["scenario"]["u_bounds"] == [-9.0, 9.0]
    assert summary["scenario"]["x_bounds"] == [-1.0, 2.0]
    assert "fig3_profile.png" in (out / "summary.md").read_text()
    assert not (out / INCOMPLETE_NAME).exists()


def test_the_summary_follows_n_modes_and_positions(small_run):
    md = (small_run / "summary.md").read_text(encoding="utf-8")
    summary = json.loads((small_run / "summary.json").read_text(encoding="utf-8"))
    assert "6-mode MPC" in md and "15-mode" not in md and "must get there" not in md
    assert [r["start"] for r in summary["fair"]] == [0.2, 0.5, 0.8]
    for r in summary["fair"]:
        assert f"| {r['start']:g} | " in md
        assert r["fixed_cost"] == summary["runs"][f"fixed {r['start']:g}"]["cost"]
    # the scenario's own switching run is its start position's row
    row = next(r for r in summary["fair"] if r["start"] == 0.8)
    assert row["switching_cost"] == summary["runs"]["switching"]["cost"]
    assert "the switching run starts at 0.8" in md
    # every paragraph of the verdict is in the Markdown, and its numbers are the run's
    for paragraph in summary["verdict"].split("\n\n"):
        assert paragraph in md
    best = summary["best_fixed_position"]
    assert best == min((r["fixed_cost"], r["start"]) for r in summary["fair"])[1]
    # Fig. 2 follows --positions: its transfer is 0.2 -> 0.5
    assert (small_run / "fig2_dmoc_transfer.png").stat().st_size > 0


def test_a_run_that_never_moves_is_the_fixed_run():
    """Two code paths, one trajectory: the policy that stays is the fixed actuator."""
    sc = dataclasses.replace(  # w J_dmoc >> J_mmpc: no move pays
        wb.paper_scenario(), transfer_weight=1.0, positions=(0.1, 0.5), plant_resolution=101
    )
    result = report.run_study(sc, steps=10)
    s = report.comparison(result)
    for r in s["fair"]:
        assert r["path"] == [r["start"]]
        assert r["switching_cost"] == pytest.approx(r["fixed_cost"], rel=1e-9)
        np.testing.assert_allclose(
            result.from_start[r["start"]].u, result.fixed[r["start"]].u, rtol=1e-9, atol=1e-12
        )
    assert "never moves" in s["verdict"]


def test_help_says_where_each_default_comes_from():
    from workbench.cli.main import build_parser
    from workbench.scenario.help import FIELD_HELP

    for name, text in FIELD_HELP.items():
        assert "paper's" in text or "workbench's" in text, name
    for name in ("slack_weight", "transfer_weight", "mpc_solver", "plant_resolution"):
        assert "workbench's choice" in FIELD_HELP[name], name
    rep = build_parser()._subparsers._group_actions[0].choices["reproduce"]
    assert "(paper:" not in rep.format_help()


def test_the_pruned_policy_runs_exactly_the_full_policy():
    """Skipping candidates that cannot win changes no choice and no input.

    Against ``prune=False``, the policy (30) that scores every candidate at every
    decision: 40 samples cover the paper's first move (25 samples in transit) and
    15 decisions at rest after it, where the bound lets the policy skip the moves.
    """
    sc = dataclasses.replace(wb.paper_scenario(), plant_resolution=101)
    study = Study(sc)
    plain = wb.simulate(sc, 40, "switching", study=study, prune=False)
    bounded = wb.simulate(sc, 40, "switching", study=study)
    np.testing.assert_allclose(bounded.u, plain.u, rtol=1e-9, atol=1e-12)
    np.testing.assert_array_equal(bounded.position, plain.position)
    assert bounded.cost == pytest.approx(plain.cost, rel=1e-12)
    assert [d.choice for d in bounded.decisions] == [d.choice for d in plain.decisions]
    assert bounded.decisions[0].candidates == plain.decisions[0].candidates  # scored in full
    skipped = [d for d in bounded.decisions if len(d.candidates) == 1]
    assert len(skipped) >= 10  # the bound does bite once the arm is at rest
    for d in skipped:  # and where it does, the full scoring agrees that no move pays
        full = next(e for e in plain.decisions if e.step == d.step)
        stay = next(c for c in full.candidates if c.position == d.current)
        assert all(c.score >= stay.score for c in full.candidates)
        assert d.candidates[0].mpc_cost == pytest.approx(stay.mpc_cost, rel=1e-9)
