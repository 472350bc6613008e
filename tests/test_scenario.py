"""The scenario holds the paper's §III numbers, validates them, and round-trips TOML."""

import dataclasses
import math
import re

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import workbench as wb
import workbench.scenario.ranges as ranges
from workbench.scenario.definition import Scenario
from workbench.scenario.toml import MAX_SCENARIO_BYTES, load_scenario, scenario_from_dict


def test_paper_numbers():
    sc = wb.paper_scenario()
    # §III as printed, with the readings of docs/readings.md (3, 4, 5, 9).
    assert (sc.Q, sc.R, sc.n_modes, sc.horizon) == (100.0, 0.01, 15, 50)
    assert sc.u_bounds == (-9.0, 9.0) and sc.x_bounds == (-1.0, 2.0)
    assert sc.positions == (0.1, 0.3, 0.5, 0.7, 0.9) and sc.start_position == 0.1
    assert sc.constraint_point == 0.41
    assert (sc.kappa, sc.eta, sc.dmoc_steps, sc.dt) == (0.15, 1.6631, 25, 0.016)
    assert math.isclose(sc.transfer_time, 0.4)
    L = 10.0
    assert (sc.arm_mass, sc.arm_stiffness, sc.arm_damping) == (10 * L**2, 2 * L, 1e-3 * L)
    z = np.linspace(0, 1, 7)
    np.testing.assert_allclose(sc.initial_condition(z), np.sin(np.pi * z), atol=1e-15)


def test_frozen_and_replace():
    sc = wb.paper_scenario()
    with pytest.raises(dataclasses.FrozenInstanceError):
        sc.kappa = 1.0
    v = dataclasses.replace(sc, kappa=0.2, positions=[0.2, 0.8], start_position=0.2)
    assert v.kappa == 0.2 and v.positions == (0.2, 0.8)
    assert hash(v) != hash(sc)


def test_toml_round_trip(tmp_path):
    sc = dataclasses.replace(
        wb.paper_scenario(), eta=2.0, positions=(0.2, 0.4), start_position=0.4
    )
    path = sc.save(tmp_path / "s.toml")
    assert load_scenario(path) == sc
    # The default du_max = inf survives too.
    assert math.isinf(load_scenario(path).du_max)


def test_partial_toml_takes_paper_values(tmp_path):
    path = tmp_path / "s.toml"
    path.write_text("kappa = 0.3\nhorizon = 20\n")
    sc = load_scenario(path)
    assert sc.kappa == 0.3 and sc.horizon == 20 and sc.Q == 100.0


@pytest.mark.parametrize(
    ("text", "field"),
    [
        ("kapa = 0.3\n", "kapa"),
        ('kappa = "fast"\n', "kappa"),
        ("horizon = 2.5\n", "horizon"),
        ("positions = [0.1, 1.5]\nstart_position = 0.1\n", "positions"),
        ("kappa = -1.0\n", "kappa"),
        ("u_bounds = [9.0, -9.0]\n", "u_bounds"),
        ("kappa = = 1\n", "TOML"),
    ],
)
def test_invalid_toml_names_the_field(tmp_path, text, field):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ValueError, match=field):
        load_scenario(path)


@pytest.mark.parametrize(
    ("change", "field"),
    [
        ({"positions": (0.1, 0.3, 1.2)}, "positions"),
        ({"positions": (0.1, 0.3, 0.3)}, "positions"),
        ({"start_position": 0.2}, "start_position"),
        ({"alpha": 1.5}, "alpha"),
        ({"arm_mass": -1.0}, "arm_mass"),
        ({"n_modes": 0}, "n_modes"),
        ({"constraint_point": 1.41}, "constraint_point"),
        ({"R": 0.0}, "R"),
        ({"plant": "spectral"}, "plant"),
    ],
)
def test_bad_fields(change, field):
    with pytest.raises(ValueError, match=field):
        dataclasses.replace(wb.paper_scenario(), **change)


@given(st.floats(allow_nan=False).filter(lambda p: not 0.0 <= p <= 1.0))
def test_any_position_outside_the_domain_is_refused(p):
    with pytest.raises(ValueError, match="positions"):
        scenario_from_dict({"positions": [0.1, p], "start_position": 0.1})


@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=6, unique=True))
def test_any_distinct_positions_in_the_domain_are_accepted(ps):
    sc = Scenario(positions=tuple(ps), start_position=ps[0])
    assert sc.positions == tuple(ps)


def test_every_field_has_command_line_help():
    from workbench.scenario.help import FIELD_HELP

    assert set(FIELD_HELP) == {f.name for f in dataclasses.fields(Scenario)}


# -- the documented ranges and the products that feed the solvers (issue 21) -----------


@pytest.mark.parametrize("name", sorted(ranges.FIELD_LIMITS))
def test_every_real_field_above_its_documented_limit_is_refused_naming_it(name):
    limit = ranges.FIELD_LIMITS[name]
    value = limit * (1 + 1e-9)
    paper = getattr(wb.paper_scenario(), name)
    change = (-value, paper[1]) if isinstance(paper, tuple) else value  # a pair stays ordered
    with pytest.raises(
        ValueError, match="^" + re.escape(f"{name} must be at most {limit:g} in magnitude")
    ):
        dataclasses.replace(wb.paper_scenario(), **{name: change})


@pytest.mark.parametrize(("name", "value"), [("kappa", 1e308), ("transfer_weight", 1e308)])
def test_the_magnitudes_of_the_issue_are_refused(name, value):
    with pytest.raises(ValueError, match=rf"^{name} must be at most"):
        dataclasses.replace(wb.paper_scenario(), **{name: value})
    with pytest.raises(ValueError, match="^u_bounds must be at most"):
        dataclasses.replace(wb.paper_scenario(), u_bounds=(-1e308, 1e308))


def test_an_infinite_slack_weight_and_du_max_keep_their_meaning():
    sc = dataclasses.replace(wb.paper_scenario(), slack_weight=math.inf, du_max=math.inf)
    assert sc.slack_weight == math.inf and sc.du_max == math.inf


@pytest.mark.parametrize(("name", "value"), [("length", 9e-4), ("dt", 9e-7)])
def test_lengths_and_sample_times_below_their_minimum_are_refused(name, value):
    inside = {"positions": (1e-4,), "start_position": 1e-4, "constraint_point": 4e-4}
    base = dataclasses.replace(wb.paper_scenario(), initial_center=4e-4, **inside)
    with pytest.raises(ValueError, match=rf"^{name} must be at least"):
        dataclasses.replace(base, **{name: value})


def test_positions_and_sensors_are_capped():
    n = ranges.MAX_POSITIONS
    ok = tuple((i + 1) / (n + 1) for i in range(n))
    assert len(Scenario(positions=ok, start_position=ok[0]).positions) == n
    more = tuple((i + 1) / (n + 2) for i in range(n + 1))
    with pytest.raises(ValueError, match=f"^positions must hold at most {n}"):
        Scenario(positions=more, start_position=more[0])
    m = ranges.MAX_SENSORS
    with pytest.raises(ValueError, match=f"^sensors must hold at most {m}"):
        Scenario(sensors=tuple((i + 1) / (m + 2) for i in range(m + 1)))
    with pytest.raises(ValueError, match="^sensors must hold at most"):  # 10^5: no MemoryError
        Scenario(sensors=tuple(np.linspace(0.0, 1.0, 100_000)))


@pytest.mark.parametrize(
    ("name", "value"), [("dmoc_steps", 5001), ("horizon", 1001), ("decision_interval", 10**6)]
)
def test_integer_fields_have_an_upper_bound_that_names_them(name, value):
    with pytest.raises(ValueError, match=rf"^{name} must be an integer in \["):
        dataclasses.replace(wb.paper_scenario(), **{name: value})


def test_the_products_of_the_paper_scenario_by_hand():
    products = {name: value for name, _, value in wb.paper_scenario().products()}
    T = 25 * 0.016  # N_d h
    F = 1000.0 * 1.0 / T**2 + 0.01 * 1.0 / T + 20.0 * 1.0  # M l/T^2 + C l/T + K l
    assert products["arm_mass"] == pytest.approx(F, rel=1e-12)
    assert products["transfer_weight"] == pytest.approx(1e-5 * F**2 * T, rel=1e-12)
    assert products["Q"] == pytest.approx(100.0 * 2.0**2)  # S = max(|-1|, |2|, |1|)
    assert products["R"] == pytest.approx(0.01 * 9.0**2)
    assert products["eta"] == pytest.approx(math.exp(1.6631 * 0.016 * 50), rel=1e-12)
    assert all(v <= ranges.MAX_PRODUCT for v in products.values())


@pytest.mark.parametrize(
    ("change", "name"),
    [
        ({"arm_mass": 1e6, "transfer_weight": 1e3}, "transfer_weight"),  # w F^2 T = 1.6e16
        ({"arm_mass": 1e6, "dt": 1e-6, "transfer_weight": 0.0}, "arm_mass"),  # F = 1.6e15
        ({"eta": 1e3}, "eta"),  # exp(1e3 * 0.016 * 50) overflows
        ({"R": 1e6, "u_bounds": (-1e6, 1e6)}, "R"),  # R U^2 = 1e18
        ({"Q": 1e6, "x_bounds": (-1e6, 1e6)}, "Q"),
    ],
)
def test_a_product_that_feeds_a_solver_above_the_limit_is_refused_naming_a_field(change, name):
    with pytest.raises(ValueError, match=rf"^{name}: .* above 1e\+15"):
        dataclasses.replace(wb.paper_scenario(), **change)


def test_a_giant_scenario_file_is_refused_unread(tmp_path):
    path = tmp_path / "big.toml"
    with open(path, "wb") as fh:
        fh.truncate(MAX_SCENARIO_BYTES + 1)
    with pytest.raises(ValueError, match="bytes, more than"):
        wb.load_scenario(path)
