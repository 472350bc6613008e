"""The plate's scenario (issue 25): examples/plate.toml, the TOML round trip, bad input.

Every refused field is named in the ValueError: positions outside the rectangle, an arm
whose matrices are not symmetric positive definite, an actuator wider than the plate,
unknown tables and keys (with a "did you mean"), wrong types. A candidate on a nodal
line of an unstable mode gets a NodalLineWarning with the reason when the study is built.
"""

from __future__ import annotations

import dataclasses
import tomllib
from pathlib import Path

import pytest

from workbench.policy.nodes import NodalLineWarning
from workbench.report.plate import plate_study
from workbench.scenario.plate import (
    PlateScenario,
    is_plate_file,
    load_plate_scenario,
    plate_scenario_from_dict,
)

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "plate.toml"


def test_the_example_reads_and_round_trips(tmp_path):
    sc = load_plate_scenario(EXAMPLE)
    assert sc == PlateScenario()  # the file documents the defaults
    assert len(sc.positions) == 9 and sc.start_position in sc.positions
    assert sc.plate.lengths == (1.0, 0.6) and sc.arm.axes == 2
    assert plate_scenario_from_dict(tomllib.loads(sc.to_toml())) == sc
    coupled = dataclasses.replace(
        sc,
        arm_mass=((1000.0, 100.0), (100.0, 800.0)),
        actuator="box",
        width=(0.1, 0.05),
        boundary_2="dirichlet",
    )
    assert load_plate_scenario(coupled.save(tmp_path / "p.toml")) == coupled
    assert is_plate_file(tomllib.loads(EXAMPLE.read_text()))


def test_the_bars_files_are_not_plate_files():
    bar = Path(__file__).resolve().parents[1] / "assignments" / "c_mpc" / "scenario.toml"
    assert not is_plate_file(tomllib.loads(bar.read_text()))


def test_the_initial_profile_is_the_sum_of_its_terms():
    sc = PlateScenario()
    import numpy as np

    z1, z2 = np.array([0.0, 0.3, 1.0]), np.array([0.0, 0.45, 0.6])
    want = 0.6 * np.cos(np.pi * z1) + 0.4 * np.cos(np.pi * z2 / 0.6) + 0.2
    np.testing.assert_allclose(sc.initial_condition(z1, z2), want, rtol=0, atol=1e-15)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"positions": ((0.2, 0.1), (1.2, 0.3))}, r"^positions"),
        ({"positions": ((0.2, 0.1), (0.2, -0.1))}, r"^positions"),
        ({"start_position": (0.9, 0.5)}, r"^start_position must be one of positions"),
        ({"constraint_point": (0.4, 0.7)}, r"^constraint_point"),
        (
            {"arm_mass": ((1.0, 2.0), (2.0, 1.0))},
            r"^arm_mass must be a symmetric positive definite",
        ),
        ({"arm_mass": ((1.0, 0.5), (0.0, 1.0))}, r"^arm_mass must be a symmetric"),
        ({"arm_stiffness": (20.0, -1.0)}, r"^arm_stiffness"),
        ({"arm_damping": (1.0, 2.0, 3.0)}, r"^arm_damping"),
        ({"actuator": "box", "width": (1.5, 0.1)}, r"wider than the plate \(length_1"),
        ({"actuator": "box", "width": (0.1, 0.7)}, r"wider than the plate \(length_2"),
        ({"width": (0.1, 0.1)}, r"^width must be 0 for a point actuator"),
        ({"length_2": -1.0}, r"^length_2"),
        ({"boundary_1": "robin"}, r"boundary_1"),
        ({"u_bounds": (1.0, -1.0)}, r"^u_bounds"),
        ({"plant_nodes": (21, 2)}, r"^plant_nodes"),
        ({"initial": ((1, 0),)}, r"^initial"),
        ({"n_modes": 0}, r"n_modes"),
        ({"transfer_weight": -1.0}, r"^transfer_weight"),
    ],
)
def test_bad_fields_are_refused_by_name(change, match):
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(PlateScenario(), **change)


def _file(tmp_path, text: str) -> Path:
    path = tmp_path / "bad.toml"
    path.write_text('domain = "rectangle"\n' + text)
    return path


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("[plat]\nkappa = 0.1\n", r"unknown table 'plat' \(did you mean 'plate'"),
        ("[plate]\nkapa = 0.1\n", r"unknown field of \[plate\] 'kapa' \(did you mean 'kappa'\?\)"),
        ("[mpc]\nkappa = 0.1\n", r"field 'kappa' belongs in \[plate\], not \[mpc\]"),
        ("kappa = 0.1\n", r"field 'kappa' belongs in the table \[plate\]"),
        ('[plate]\nkappa = "fast"\n', r"kappa must be like 0.1"),
        ("[model]\nn_modes = 1.5\n", r"n_modes must be like 16"),
        ("[policy]\npositions = [[0.2, 0.1], [2.0, 0.1]]\n", r"positions"),
        ("[arm]\narm_mass = [[1.0, 2.0], [2.0, 1.0]]\n", r"arm_mass must be a symmetric positive"),
        ('[model]\nactuator = "box"\nwidth = [2.0, 0.1]\n', r"wider than the plate"),
        ("[plate\n", r"not a valid TOML file"),
    ],
)
def test_bad_files_name_the_file_and_the_field(tmp_path, text, match):
    path = _file(tmp_path, text)
    with pytest.raises(ValueError, match=match) as info:
        load_plate_scenario(path)
    assert str(path) in str(info.value)


def test_a_candidate_on_a_nodal_line_is_warned_with_the_reason():
    with pytest.warns(NodalLineWarning) as rec:
        study = plate_study(PlateScenario())
    centre = [str(w.message) for w in rec if str(w.message).startswith("candidate (0.5, 0.3)")]
    assert len(centre) == 1
    assert "mode (1, 0) (on its nodal line zeta_1 = 0.5)" in centre[0]
    blind = sorted(str(w.message).split(":")[0] for w in rec)
    assert blind == ["candidate (0.5, 0.15)", "candidate (0.5, 0.3)", "candidate (0.5, 0.45)"]
    assert len(study.warnings) == 3
