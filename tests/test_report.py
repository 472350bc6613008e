"""The summary's text is written from the run's own numbers, and says what they show."""

from __future__ import annotations

import contextlib
import dataclasses
import io
import json

import numpy as np
import pytest

import workbench as wb
from workbench import report
from workbench.cli import main as cli_main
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
            "relative_difference": 700 / 600 - 1,  # relative to the prediction
            "later_moves": 0,
            "candidates": {0.1: 900.0, 0.3: 600.0},
        }
    ]
    text = report.explain(_summary(fair, runs, preds))
    assert "differ by up to 17 %" in text and "agree" not in text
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
        "--strict",
    ]
    stderr = io.StringIO()
    with contextlib.redirect_stderr(stderr):  # capsys is for one test, this is a fixture
        code = main(argv)
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    # --strict: 3 exactly when a closed loop went wrong (20 samples are too few for some)
    assert code == (3 if summary["problems"] else 0)
    err = stderr.getvalue()
    for p in summary["problems"]:
        assert f"warning: {p['run']} {p['message']}" in err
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
    from workbench.cli.parser import build_parser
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


# -- the summary never hides a failure --------------------------------------------------


def _history(l2, status=None, constraint=None, slack=None, fallbacks=0):
    """A History with the given L2 norms (T + 1 samples), for the problem checks."""
    from workbench.loop.run import History

    l2 = np.asarray(l2, dtype=float)
    T = l2.size - 1
    return History(
        t=np.arange(T + 1) * 0.016,
        u=np.zeros(T),
        position=np.full(T, 0.1),
        modes=np.zeros((1, T + 1)),
        constraint_value=np.zeros(T + 1) if constraint is None else np.asarray(constraint),
        slack=np.zeros(T) if slack is None else np.asarray(slack, dtype=float),
        l2_norm=l2,
        z=np.linspace(0, 1, 3),
        profile=np.zeros((T + 1, 3)),
        cost=1.0,
        status=tuple(status or ["optimal"] * T),
        fallbacks=fallbacks,
    )


def _kinds(hist, sc=None):
    return [p["kind"] for p in report.run_problems(hist, sc or wb.paper_scenario())]


@pytest.mark.parametrize("scale", [1.0, 1e-6, 1e6])
def test_the_stabilization_criterion_is_relative(scale):
    t = np.arange(51)
    decaying = 0.7 * np.exp(-0.1 * t)  # ends at 0.7 e^-5: stabilized
    assert _kinds(_history(scale * decaying)) == []
    growing = 0.7 * np.exp(0.02 * t)
    assert _kinds(_history(scale * growing)) == ["not_stabilized", "growing"]
    plateau = np.full(51, 0.7)  # neither halved nor growing
    assert _kinds(_history(scale * plateau)) == ["not_stabilized"]
    slow = 0.7 * np.exp(-0.005 * t)  # still falling at the end, not halved yet
    (problem,) = report.run_problems(_history(scale * slow), wb.paper_scenario())
    assert problem["kind"] == "not_stabilized" and "falling at the end" in problem["message"]
    rebound = decaying.copy()
    rebound[-5:] *= np.linspace(1, 3, 5)  # halved, but rising again over its last samples
    assert _kinds(_history(scale * rebound)) == ["growing"]
    noise = decaying.copy()
    noise[-10:] = 1e-7 * 0.7 * np.linspace(1, 2, 10)  # a rise at the solvers' noise level
    assert _kinds(_history(scale * noise)) == []
    # the boundary: exactly half the start is not "below half"
    assert _kinds(_history(scale * np.array([0.7, 0.35]))) == ["not_stabilized"]
    assert _kinds(_history(scale * np.array([0.7, 0.3499]))) == []


def test_non_optimal_solves_fallbacks_and_violations_beyond_the_slack_are_problems():
    sc = wb.paper_scenario()  # x(ζ_c) in [-1, 2]: the tolerance is 0.02 x 3 = 0.06
    decaying = 0.7 * np.exp(-0.1 * np.arange(11))
    status = ["optimal"] * 8 + ["infeasible", "optimal_inaccurate"]
    (p,) = report.run_problems(_history(decaying, status=status), sc)
    assert p["kind"] == "non_optimal" and "2 of its 10" in p["message"]
    (p,) = report.run_problems(_history(decaying, fallbacks=3), sc)
    assert p["kind"] == "fallbacks" and p["message"].startswith("3 MPC solves")
    below = np.zeros(11)
    below[4] = -1.2  # 0.2 below the bound
    slack = np.zeros(10)
    slack[3] = 0.15  # the plan paid for 0.15 of it
    assert _kinds(_history(decaying, constraint=below, slack=slack), sc) == []  # 0.05 < 0.06
    slack[3] = 0.1
    (p,) = report.run_problems(_history(decaying, constraint=below, slack=slack), sc)
    assert p["kind"] == "violation" and "by 0.2" in p["message"] and "(0.1)" in p["message"]
    # relative to the bounds' width: the same run on bounds 10 times wider is within
    wide = dataclasses.replace(sc, x_bounds=(-1.0, 29.0))
    assert _kinds(_history(decaying, constraint=below, slack=slack), wide) == []


def _md_head(md: str) -> str:
    """The summary's first lines: what comes before the line that counts the samples."""
    before = md[: md.index(" samples (")]  # ... "\n\n250 samples (4 time units)"
    return before.split("\n\n", 1)[1].rsplit("\n\n", 1)[0]  # without the title


def test_a_one_mode_mpc_does_not_stabilize_and_every_output_says_so(tmp_path, capsys):
    """``--n-modes 1``: φ₁ (λ₁ = η - κπ² > 0) is unstable and outside the model.

    The actuator fixed at 0.1 cannot hold it; at 0.5, a node of φ₁, the sine profile has
    none of it, so that loop stabilizes. The summary names the first in its first lines,
    in summary.json and on stderr; --strict exits with 3. The prediction, blind to φ₁,
    is a fraction of the closed loop's cost: the text gives the factor. (The command
    line's wiring of the same is checked on ``small_run``.)
    """
    sc = dataclasses.replace(
        wb.paper_scenario(), n_modes=1, positions=(0.1, 0.5), plant_resolution=61
    )
    assert sc.eta - sc.kappa * np.pi**2 > 0  # φ₁ is unstable: the truth the test rests on
    result = report.run_study(sc, steps=30)
    h = result.fixed[0.1]
    assert h.l2_norm[-1] > h.l2_norm[0]  # the plant's own norm: the loop failed
    report.write_summary(report.comparison(result), tmp_path)
    summary = json.loads((tmp_path / "summary.json").read_text(encoding="utf-8"))
    md = (tmp_path / "summary.md").read_text(encoding="utf-8")
    fixed = summary["runs"]["fixed 0.1"]
    assert fixed["final_l2_norm"] == h.l2_norm[-1] and fixed["initial_l2_norm"] == h.l2_norm[0]
    assert fixed["stabilized"] is False and fixed["problems"][0]["kind"] == "not_stabilized"
    assert summary["runs"]["fixed 0.5"]["stabilized"] is True
    assert summary["runs"]["fixed 0.5"]["problems"] == []
    head = _md_head(md)
    assert head.startswith("**Problems: 2 of the 4 closed loops did not stabilize.**")
    assert "fixed 0.1: does not stabilize in its 30 samples: its L2 norm ends at " in head
    assert f"ends at {h.l2_norm[-1]:.3g}, not below 0.5 x the start's {h.l2_norm[0]:.3g}" in head
    assert "fixed 0.5" not in head
    # the verdict, read on its own (notebook 04 prints it), says so first too
    assert summary["verdict"].startswith(
        "**Read with care.** 2 closed loops did not stabilize (switching, fixed 0.1)"
    )
    assert "n_modes = 1 (paper: 15)" in md and "plant_resolution = 61 (paper: 401)" in md
    assert "positions = (0.1, 0.5) (paper: (0.1, 0.3, 0.5, 0.7, 0.9))" in md
    # predictions against the closed loop, uncapped, and given as a factor
    factors = []
    for start, hist in result.from_start.items():
        d = hist.decisions[0]
        predicted = next(c for c in d.candidates if c.position == d.choice).mpc_cost
        q = next(q for q in summary["predictions"] if q["from"] == start)
        assert q["relative_difference"] == pytest.approx(hist.cost / predicted - 1, rel=1e-12)
        factors.append(hist.cost / predicted)
    assert max(factors) > 2
    assert f"differ by a factor of up to {max(factors):.3g}" in md and "%" not in head
    assert "the closed loop from 0.1 did not stabilize and cost more than predicted" in md
    # stderr: each problem on a line; --strict makes it exit status 3, else 0
    assert cli_main.report_problems(summary["problems"], strict=True) == 3
    err = capsys.readouterr().err
    assert "warning: fixed 0.1 does not stabilize" in err and "(--strict)" in err
    assert "fixed 0.5" not in err
    assert cli_main.report_problems(summary["problems"], strict=False) == 0
    assert "warning: switching does not stabilize" in capsys.readouterr().err
    assert cli_main.report_problems([], strict=True) == 0


def _phi2_content(hist, length=1.0):
    """The plant profile's coordinate in φ₂ = √2 cos(2πz/l), by the trapezoid rule."""
    phi = np.sqrt(2 / length) * np.cos(2 * np.pi * hist.z / length)
    return np.trapezoid(hist.profile * phi, hist.z, axis=1)


def test_an_unstable_mode_outside_the_model_fails_every_loop_and_the_summary_says_so():
    """Our own unstable scenario: η = 7 makes φ₂ unstable (λ₂ = η - 4κπ² ≈ 1.08), and the
    2-mode MPC does not see it. Wide bounds keep every plan feasible."""
    sc = dataclasses.replace(
        wb.paper_scenario(),
        n_modes=2,
        eta=7.0,
        u_bounds=(-100.0, 100.0),
        x_bounds=(-50.0, 50.0),
        positions=(0.1, 0.3),
        plant_resolution=61,
    )
    assert sc.eta - sc.kappa * (2 * np.pi) ** 2 > 1.0
    result = report.run_study(sc, steps=40)
    summary = report.comparison(result)
    md = report.summary_text.markdown(summary)
    histories = {
        "switching": result.switching,
        **{f"fixed {p:g}": h for p, h in result.fixed.items()},
    }
    for name, h in histories.items():
        c = np.abs(_phi2_content(h))
        assert c[-1] > 3 * c[0], name  # the plant's φ₂ grows: the loop is unstable
        assert h.l2_norm[-1] > h.l2_norm[0]
        assert summary["runs"][name]["stabilized"] is False, name
        assert f"- {name}: does not stabilize in its 40 samples" in _md_head(md)
    total = len(summary["runs"]) + 1  # and the switching run from 0.3
    assert _md_head(md).startswith(f"**Problems: {total} of the {total} closed loops")
    assert [p["run"] for p in summary["problems"]].count("switching from 0.3") >= 1


def test_the_papers_story_has_no_problems_and_its_numbers_are_the_runs():
    sc = dataclasses.replace(wb.paper_scenario(), positions=(0.1, 0.5, 0.9), plant_resolution=61)
    result = report.run_study(sc, steps=250)
    summary = report.comparison(result)
    md = report.summary_text.markdown(summary)
    assert summary["problems"] == []
    assert _md_head(md).startswith("**Every closed loop stabilized**")
    assert "Read with care" not in summary["verdict"]
    assert summary["differs_from_paper"] == {
        "positions": {"value": (0.1, 0.5, 0.9), "paper": (0.1, 0.3, 0.5, 0.7, 0.9)},
        "plant_resolution": {"value": 61, "paper": 401},
    }
    # moving pays from 0.1 and 0.9: the ratios of the runs' own costs
    ratios = [result.fixed[p].cost / result.from_start[p].cost for p in (0.1, 0.9)]
    assert f"the cost is {min(ratios):.3g} to {max(ratios):.3g} times lower" in md
    assert "From 0.5 the policy never moves" in md
    # the first decision from 0.1: its predictions, from the recorded candidates
    d = result.switching.decisions[0]
    mpc = {c.position: c.mpc_cost for c in d.candidates}
    assert d.choice == 0.9 and mpc[0.5] > mpc[0.9]
    assert (
        f"going from 0.1 to 0.5 would cost {mpc[0.5]:.4g}, against {mpc[0.9]:.4g} for going "
        "to 0.9, the position it chose: so the MPC's own prediction kept it from going there"
    ) in md
    worst = max(
        abs(
            h.cost
            / next(
                c for c in h.decisions[0].candidates if c.position == h.decisions[0].choice
            ).mpc_cost
            - 1
        )
        for h in result.from_start.values()
    )
    assert f"They agree to {100 * worst:.2g} %" in md


def test_when_staying_wins_the_text_says_the_transfer_cost_decided():
    """w = 1e6: no move pays. Going to 0.5 has the lower MPC cost, the transfer decides."""
    sc = dataclasses.replace(
        wb.paper_scenario(), transfer_weight=1e6, positions=(0.1, 0.5), plant_resolution=61
    )
    result = report.run_study(sc, steps=20)
    summary = report.comparison(result)
    text = summary["verdict"]
    d = result.switching.decisions[0]
    by = {c.position: c for c in d.candidates}
    assert d.choice == 0.1 and by[0.5].mpc_cost < by[0.1].mpc_cost  # the story of the test
    w_going, w_stay = (1e6 * by[p].dmoc_cost for p in (0.5, 0.1))  # holding costs too
    assert "From 0.1, 0.5 the policy never moves" in text
    assert (
        f"would cost {by[0.5].mpc_cost:.4g}, against {by[0.1].mpc_cost:.4g} for staying at "
        "0.1, the position it chose: 0.5 had a lower predicted MPC cost, and the transfer "
        f"cost w J_dmoc decided ({w_going:.4g} to go to 0.5, {w_stay:.4g} for its choice)"
    ) in text
    assert "chose otherwise" not in text and "its choice: yet" not in text
