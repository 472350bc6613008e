"""The scenario holds the paper's §III numbers, validates them, and round-trips TOML."""

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import workbench as wb
from workbench.scenario.definition import Scenario, load_scenario, scenario_from_dict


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
