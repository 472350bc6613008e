"""Every public constructor and ``solve``, fed arbitrary input: accepted and right, or
refused with a TypeError/ValueError that names the argument. No numpy or cvxpy
exception escapes.

The MPC cases (``build_mmpc``, ``MMPCProblem.solve``) are written against the documented
contract; their validation lives in ``workbench/mpc/build.py``.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

import workbench as wb
from workbench.core import validate as check
from workbench.core.errors import ArgumentTypeError

PDE = wb.ReactionDiffusion(0.15, 1.6631)
MODEL = wb.modal_model(PDE, 6, 0.016)

#: Anything a user might type where a number is meant.
junk = st.one_of(
    st.booleans(),
    st.none(),
    st.text(max_size=4),
    st.sampled_from(["1", "0.016", "1e3", "inf", "nan"]),
    st.floats(allow_nan=True, allow_infinity=True),
    st.integers(-(10**6), 10**6),
    st.lists(st.floats(-2, 2), max_size=3),
    st.complex_numbers(max_magnitude=2),
)
FAST = settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def outcome(call, name):
    """Run ``call``: return ("ok", value) or ("refused", message); any other exception
    fails the test, and a refusal must name ``name``."""
    try:
        return "ok", call()
    except (TypeError, ValueError) as err:
        assert name in str(err), f"{type(err).__name__} does not name {name!r}: {err}"
        return "refused", str(err)


def is_real(v) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool)


# -- the checks themselves --------------------------------------------------------------
@FAST
@given(value=junk)
def test_positive_accepts_exactly_the_positive_finite_reals(value):
    kind, result = outcome(lambda: check.positive("mass", value), "mass")
    good = is_real(value) and math.isfinite(value) and value > 0
    assert (kind == "ok") == good
    if good:
        assert result == float(value)


@FAST
@given(value=junk)
def test_a_bool_or_string_is_a_type_error(value):
    if isinstance(value, bool | str):
        with pytest.raises(TypeError, match="mass"):
            check.finite("mass", value)
        with pytest.raises(ArgumentTypeError):
            check.integer_at_least("steps", value, 1)


@FAST
@given(low=junk, high=junk)
def test_bounds_never_accept_both_sides_infinite(low, high):
    kind, result = outcome(lambda: check.bounds("u_bounds", (low, high)), "u_bounds")
    if kind == "ok":
        lo, hi = result
        assert lo <= hi and (math.isfinite(lo) or math.isfinite(hi))
        assert is_real(low) and is_real(high)


# -- DMOC -------------------------------------------------------------------------------
@FAST
@given(field=st.sampled_from(["mass", "damping", "stiffness"]), value=junk)
def test_arm(field, value):
    kwargs = {"mass": 1.0, "damping": 0.1, "stiffness": 2.0, field: value}
    kind, arm = outcome(lambda: wb.Arm(**kwargs), field)
    if kind == "ok":
        assert getattr(arm, field) == float(value) and isinstance(getattr(arm, field), float)


DMOC_ARGS = ["start", "end", "steps", "dt", "alpha", "v_start", "v_end"]


@FAST
@given(argument=st.sampled_from([*DMOC_ARGS, "force_bounds", "velocity_bounds"]), value=junk)
@example(argument="dt", value=2.6338134806513746e-197)  # T**2 underflowed: ZeroDivisionError
def test_build_dmoc_and_solve(argument, value):
    kwargs = dict(arm=wb.Arm(1.0, 0.1, 2.0), start=0.1, end=0.3, steps=6, dt=0.1)
    kwargs[argument] = value
    kind, tr = outcome(lambda: wb.build_dmoc(**kwargs), argument)
    if kind != "ok":
        return
    try:
        sol = tr.solve()
    except wb.InfeasibleError as err:  # a bound may be too tight: it must be named
        assert argument in str(err)
        return
    # Accepted and solved: the readable (physical) constraints hold at the solution.
    for group in ("10a", "10b", "10c"):
        for c in tr.constraints[group]:
            assert np.max(np.abs(c.violation())) < 1e-6 * (1 + np.max(np.abs(sol.u)))
    assert np.all(np.isfinite(sol.q)) and sol.cost >= 0


# -- Galerkin model --------------------------------------------------------------------
@FAST
@given(argument=st.sampled_from(["kappa", "eta", "length", "boundary"]), value=junk)
def test_reaction_diffusion(argument, value):
    kwargs = dict(kappa=0.15, eta=1.0, length=1.0, boundary="neumann") | {argument: value}
    outcome(lambda: wb.ReactionDiffusion(**kwargs), argument)


@FAST
@given(argument=st.sampled_from(["n_modes", "dt", "actuator", "actuator_width"]), value=junk)
def test_modal_model(argument, value):
    kwargs = dict(n_modes=4, dt=0.016, actuator="box", actuator_width=0.1) | {argument: value}
    kind, model = outcome(lambda: wb.modal_model(PDE, **kwargs), argument)
    if kind == "ok" and model.n_modes <= 2048:
        x = model.project(lambda z: np.cos(np.pi * z))
        assert x.shape == (model.n_modes,) and np.all(np.isfinite(x))


arrays = st.one_of(
    junk,
    st.integers(0, 9).map(lambda n: np.linspace(0.0, 0.5, n)),
    st.just(np.zeros(6)),
    st.just(np.array(["a"] * 6)),
    st.just(np.ones(6, dtype=bool)),
    st.just(np.full(6, np.nan)),
)


@FAST
@given(argument=st.sampled_from(["x", "u", "q"]), value=arrays)
def test_model_step(argument, value):
    args = dict(x=np.linspace(0, 1, 6), u=0.5, q=0.3) | {argument: value}
    kind, x1 = outcome(lambda: MODEL.step(**args), argument)
    if kind == "ok":  # the exact ZOH step, from the written-out formulas
        lam = 1.6631 - 0.15 * (np.arange(6) * np.pi) ** 2
        phi = np.where(
            np.arange(6) == 0, 1.0, np.sqrt(2) * np.cos(np.arange(6) * np.pi * args["q"])
        )
        gain = np.where(lam == 0, 0.016, np.expm1(lam * 0.016) / np.where(lam == 0, 1, lam))
        expected = np.exp(lam * 0.016) * args["x"] + gain * phi * float(args["u"])
        scale = np.abs(np.exp(lam * 0.016) * args["x"]) + np.abs(gain * phi * float(args["u"]))
        # (a node of phi_n, e.g. cos(1.5 pi) = -1.8e-16, is exactly 0 in the model)
        assert np.all(np.abs(x1 - expected) <= 1e-13 * (scale + np.max(scale)) + 1e-300)


@FAST
@given(argument=st.sampled_from(["x0", "u", "positions"]), value=arrays)
def test_model_simulate(argument, value):
    args = dict(x0=np.zeros(6), u=np.ones(3), positions=0.3) | {argument: value}
    outcome(lambda: MODEL.simulate(**args), argument)


@FAST
@given(value=arrays)
def test_model_profile_and_input_vector(value):
    outcome(lambda: MODEL.profile(value, [0.1, 0.2]), "x")
    outcome(lambda: MODEL.input_vector(value), "position")
    outcome(lambda: MODEL.point_functional(value), "zeta")


def test_projection_over_the_memory_budget_is_refused_with_the_figure():
    model = wb.modal_model(PDE, 10_000, 0.016)
    with pytest.raises(ValueError, match=r"n_modes.*5\.96 GiB.*256 MiB"):
        model.project(np.sin)
    with pytest.raises(ValueError, match="n_modes"):
        wb.ModalPlant(PDE, 0.016, 10_000)


# -- plants ------------------------------------------------------------------------------
@settings(max_examples=30, deadline=None)
@given(argument=st.sampled_from(["dt", "n_nodes", "integrator"]), value=junk)
def test_finite_element_plant(argument, value):
    kwargs = dict(dt=0.016, n_nodes=21, integrator="eigh") | {argument: value}
    outcome(lambda: wb.FiniteElementPlant(PDE, **kwargs), argument)


@settings(max_examples=30, deadline=None)
@given(argument=st.sampled_from(["dt", "n_modes"]), value=junk)
def test_modal_plant(argument, value):
    kwargs = dict(dt=0.016, n_modes=8) | {argument: value}
    outcome(lambda: wb.ModalPlant(PDE, **kwargs), argument)


@FAST
@given(argument=st.sampled_from(["s", "u", "q"]), value=arrays)
def test_plant_step(argument, value):
    plant = wb.ModalPlant(PDE, 0.016, 6)
    args = dict(s=np.zeros(6), u=1.0, q=0.3) | {argument: value}
    kind, s1 = outcome(lambda: plant.step(**args), argument)
    if kind == "ok":
        np.testing.assert_allclose(s1, plant.model.step(args["s"], args["u"], args["q"]))


# -- the scenario and its TOML file -----------------------------------------------------
FIELDS = [f.name for f in dataclasses.fields(wb.Scenario)]


@settings(max_examples=120, deadline=None)
@given(field=st.sampled_from(FIELDS), value=junk)
def test_scenario(field, value):
    kind, sc = outcome(lambda: dataclasses.replace(wb.paper_scenario(), **{field: value}), field)
    if kind == "ok":
        stored = getattr(sc, field)
        assert not isinstance(stored, bool | complex)
        if field in ("u_bounds", "x_bounds"):
            assert all(math.isfinite(v) for v in stored)


@settings(max_examples=40, deadline=None)
@given(field=st.sampled_from(FIELDS), value=junk)
def test_load_scenario(tmp_path_factory, field, value):
    from workbench.scenario.definition import _toml_value

    try:
        text = f"{field} = {_toml_value(value)}\n"
    except TypeError:  # None, complex, ... cannot be written to TOML
        return
    path = tmp_path_factory.mktemp("toml") / "s.toml"
    path.write_text(text)
    try:
        sc = wb.load_scenario(path)
    except (TypeError, ValueError) as err:  # names the field, or the file is not TOML
        assert field in str(err) or "not a valid TOML file" in str(err), str(err)
    else:
        assert wb.load_scenario(path) == sc


def test_unknown_toml_field_suggests_the_closest(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("kapa = 0.2\nhorizn = 3\n")
    with pytest.raises(ValueError, match=r"did you mean 'kappa'") as info:
        wb.load_scenario(path)
    assert "'horizon'" in str(info.value)


@pytest.mark.parametrize("what", ["missing", "directory", "empty"])
def test_load_scenario_refuses_a_missing_file_or_a_directory(tmp_path, what):
    path = {"missing": tmp_path / "no.toml", "directory": tmp_path, "empty": ""}[what]
    with pytest.raises(ValueError, match="scenario file|path"):
        wb.load_scenario(path)


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("u_bounds", (-math.inf, math.inf)),
        ("u_bounds", (-9.0, math.inf)),
        ("x_bounds", (math.inf, math.inf)),
        ("arm_mass", True),
        ("Q", True),
        ("positions", True),
        ("slack_weight", True),
        ("kappa", "0.15"),
        ("plant_resolution", 100_000),
        ("mpc_solver", 3),
    ],
)
def test_the_issue_s_silent_acceptances_are_refused(field, value):
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(wb.paper_scenario(), **{field: value})


# -- MPC (validation in workbench/mpc/checks.py; against its documented contract) --
MPC_ARGS = ["horizon", "Q", "R", "u_bounds", "x_bounds", "constraint_point", "slack_weight"]

#: ``junk`` for the horizon, with its integers above 1000 left out. ``build_mmpc`` accepts
#: every integer N >= 1 by the same check, so a larger one tests no other validation; it
#: only makes the problem it then solves larger, up to junk's bound of 10**6 steps (one
#: draw of N = 167 863 took 10 s to build and solve; a run of this test took from 1 to
#: 30 s, by what it drew). Long horizons are solved and checked against a tight
#: reference in ``test_mpc_horizons.py`` and ``test_mpc.py``.
horizon_junk = junk.filter(lambda v: not (is_real(v) and isinstance(v, int) and v > 1000))


@settings(max_examples=60, deadline=None)
@given(
    argument_value=st.sampled_from(MPC_ARGS).flatmap(
        lambda a: st.tuples(st.just(a), horizon_junk if a == "horizon" else junk)
    )
)
def test_build_mmpc(argument_value):
    argument, value = argument_value
    kwargs = dict(
        horizon=5,
        Q=1.0,
        R=0.01,
        u_bounds=(-9.0, 9.0),
        x_bounds=(-1.0, 2.0),
        constraint_point=0.41,
        slack_weight=1e3,
    ) | {argument: value}
    kind, mpc = outcome(lambda: wb.build_mmpc(MODEL, **kwargs), argument)
    if kind == "ok":
        sol = mpc.solve(MODEL.project(lambda z: np.sin(np.pi * z)), 0.1)
        assert sol.ok == (sol.u is not None)
        if sol.ok and mpc.u_bounds is not None:
            lo, hi = mpc.u_bounds
            assert np.all(sol.u >= lo - 1e-6) and np.all(sol.u <= hi + 1e-6)
            assert math.isfinite(lo) or math.isfinite(hi)


MPC = wb.build_mmpc(MODEL, 5, 1.0, 0.01, (-9.0, 9.0), (-1.0, 2.0), 0.41)


@settings(max_examples=60, deadline=None)
@given(argument=st.sampled_from(["x0", "positions", "u_prev"]), value=arrays)
def test_mpc_solve(argument, value):
    args = dict(x0=np.zeros(6), positions=0.1, u_prev=0.0) | {argument: value}
    kind, sol = outcome(lambda: MPC.solve(**args), argument)
    if kind == "ok" and sol.ok:
        assert np.all(np.isfinite(sol.u)) and math.isfinite(sol.cost)
