"""``wb.show``: a CVXPY problem as the paper writes it, each constraint under its tag.

The text of a small problem is compared with what a person writes by hand for it; the
problems of the workbench are checked for what must hold whatever the expressions are:
every constraint of the problem is shown exactly once, under its tag, and the shapes
shown are the variables' own.
"""

from __future__ import annotations

import re

import cvxpy as cp
import numpy as np
import pytest

import workbench as wb


def small_problem():
    x = cp.Variable(3, name="x")
    p = cp.Parameter(name="p", value=2.0)
    big = cp.Parameter((4, 4), name="W", value=np.eye(4))
    groups = {"1": [x[0:2] + 1 <= p], "2": [cp.abs(x) <= 3, x[2] == 0]}
    objective = cp.Minimize(cp.sum_squares(x) - 2 * cp.sum(x) + cp.sum(big) * 0)
    problem = cp.Problem(objective, [c for g in groups.values() for c in g])
    return problem, groups


def test_a_small_problem_reads_as_written_by_hand():
    problem, groups = small_problem()
    text = str(wb.show(problem, groups))
    assert text.splitlines() == [
        "minimize sum_squares(x) - 2 * sum(x) + sum(W) * 0",
        "  over x (3)",
        "subject to",
        "  (1)  x[0:2] + 1 ≤ p",
        "  (2)  |x| ≤ 3",
        "  (2)  x[2] = 0",
        "parameters",  # in the order they appear: the objective first
        "  W (4, 4)",  # 16 entries: too many to show
        "  p scalar = 2",
    ]


def test_named_intermediates_are_shown_by_name_and_defined_once():
    q = cp.Variable(5, name="q")
    v = (q[1:] - q[:-1]) / 0.5
    c = [v <= 1]
    view = wb.show(cp.Problem(cp.Minimize(cp.sum_squares(v)), c), {"7": c}, {"v": v})
    text = str(view)
    assert "  (7)  v ≤ 1" in text.splitlines()
    assert "minimize sum_squares(v)" in text
    assert "  v = (q[1:] - q[:-1]) / 0.5" in text.splitlines()
    assert r"v = \frac{{q}_{[1:]} - {q}_{[:-1]}}{0.5}" in view._repr_latex_()


def test_latex_is_one_balanced_display_block():
    problem, groups = small_problem()
    tex = wb.show(problem, groups)._repr_latex_()
    assert tex.startswith("$$\\begin{aligned}") and tex.endswith("\\end{aligned}$$")
    depth = 0
    for ch in re.sub(r"\\[{}]", "", tex):
        depth += {"{": 1, "}": -1}.get(ch, 0)
        assert depth >= 0
    assert depth == 0
    assert tex.count(r"\text{(2)}") == 2 and tex.count(r"\text{(1)}") == 1


def test_untagged_constraints_are_listed_under_other():
    problem, groups = small_problem()
    text = str(wb.show(problem, {"1": groups["1"]}))
    assert lines_by_tag(text) == {"(1)": 1, "other": 2}
    assert text.index("(1)") < text.index("other")


def test_bad_groups_are_refused():
    problem, groups = small_problem()
    stray = cp.Variable(name="y") >= 0
    with pytest.raises(ValueError, match=r"groups\['3'\].*not in problem"):
        wb.show(problem, {**groups, "3": [stray]})
    with pytest.raises(ValueError, match="listed twice"):
        wb.show(problem, {**groups, "3": groups["1"]})
    with pytest.raises(ValueError, match="problem must be a cvxpy.Problem"):
        wb.show(42)


def lines_by_tag(text: str) -> dict[str, int]:
    body = text.split("subject to\n", 1)[1].split("\nwhere", 1)[0].split("\nparameters")[0]
    counts: dict[str, int] = {}
    for line in body.splitlines():
        tag = line.split()[0]
        counts[tag] = counts.get(tag, 0) + 1
    return counts


def check_every_constraint_once(obj) -> str:
    view = wb.show(obj)
    text = str(view)
    groups = {k: list(v) for k, v in obj.constraints.items() if len(v)}
    expected = {f"({k})" if k[0].isdigit() else k: len(v) for k, v in groups.items()}
    assert lines_by_tag(text) == expected
    ids = [c.id for g in groups.values() for c in g]
    assert sorted(ids) == sorted(c.id for c in obj.problem.constraints)
    shown = dict(view.variables)
    assert shown == {v.name(): v.shape for v in obj.problem.variables()}
    over = text.splitlines()[1]
    for name, shape in shown.items():
        assert f"{name} ({', '.join(map(str, shape))})" in over
    return text


def test_the_dmoc_qp_shows_every_constraint_once_under_its_tag():
    tr = wb.build_dmoc(wb.Arm.scaled(), start=0.1, end=0.3, steps=25, dt=0.016, force_bounds=9e4)
    text = check_every_constraint_once(tr)
    assert {"(10a)", "(10b)", "(10c)", "(10d)", "boundary"} <= set(lines_by_tag(text))
    assert "Promote" not in text


def test_the_sparse_mpc_shows_every_constraint_once_under_its_tag():
    model = wb.modal_model(wb.ReactionDiffusion(kappa=0.15, eta=1.6631), n_modes=6, dt=0.016)
    mpc = wb.build_mmpc(
        model,
        horizon=20,
        Q=100.0,
        R=0.01,
        u_bounds=(-9, 9),
        x_bounds=(-1, 2),
        constraint_point=0.41,
        du_max=3.0,
    )
    text = check_every_constraint_once(mpc)
    tags = set(lines_by_tag(text))
    assert {"(29a-29b)", "(25)", "(29c)", "(26)", "(29d)", "(29e)", "(29f)", "initial"} == tags
    assert "epsilon (20)" in text.splitlines()[1]  # the slack of the soft constraint
    # a parameter's value is shown where it has at most 6 entries
    lines = text.splitlines()
    assert "  u_max scalar = 9" in lines and "  B (6, 20)" in lines
    assert "  x0 (6) = [0, 0, 0, 0, 0, 0]" in lines


def test_the_condensed_mpc_has_no_paper_tags_and_says_so():
    model = wb.modal_model(wb.ReactionDiffusion(kappa=0.15, eta=1.6631), n_modes=4, dt=0.016)
    mpc = wb.build_mmpc(
        model,
        horizon=10,
        Q=100.0,
        R=0.01,
        u_bounds=(-9, 9),
        x_bounds=(-1, 2),
        constraint_point=0.41,
        formulation="condensed",
    )
    text = str(wb.show(mpc))
    assert set(lines_by_tag(text)) == {"other"}
    assert len(mpc.problem.constraints) == lines_by_tag(text)["other"]
