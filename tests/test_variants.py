"""Each student's own numbers (``assignments/variants.py``), without building a course.

The draw is checked against the documented rule, re-derived here from ``hashlib``
alone, and in a second interpreter with another hash seed; the files it reads and
writes against what they must say; the well-posedness check against variants that are
known to break (a negative mass, a PDE the bounded input cannot steer).
"""

from __future__ import annotations

import json
import os
import shutil
import struct
import subprocess
import sys
import tomllib
from hashlib import sha256
from pathlib import Path

import pytest

import workbench as wb

ROOT = Path(__file__).resolve().parents[1]
ASSIGNMENTS = ROOT / "assignments"
sys.path.insert(0, str(ASSIGNMENTS))

import variants  # noqa: E402  (assignments/variants.py)

SPECS = {
    "arm_mass": variants.Spec("arm_mass", low=500.0, high=2000.0),
    "dmoc_steps": variants.Spec("dmoc_steps", low=20, high=30),
    "alpha": variants.Spec("alpha", choices=(0.25, 0.5, 0.75)),
}


def by_the_rule(assignment: str, sid: str, field: str) -> float:
    """The documented rule, written out again: SHA-256, first 8 bytes, big-endian."""
    key = f"workbench-variant-v1\0{assignment}\0{sid}\0{field}".encode()
    (n,) = struct.unpack(">Q", sha256(key).digest()[:8])
    return n / 2**64


def test_a_draw_follows_the_documented_rule():
    values = variants.draw(SPECS, "a_dmoc", "s1234")
    r = {f: by_the_rule("a_dmoc", "s1234", f) for f in SPECS}
    assert values["arm_mass"] == float(f"{500.0 + r['arm_mass'] * 1500.0:.4g}")
    assert values["dmoc_steps"] == 20 + int(r["dmoc_steps"] * 11)
    assert values["alpha"] == (0.25, 0.5, 0.75)[int(r["alpha"] * 3)]
    assert 500.0 <= values["arm_mass"] <= 2000.0 and isinstance(values["dmoc_steps"], int)


def test_the_same_id_gets_the_same_numbers_in_another_interpreter():
    code = (
        "import sys; sys.path.insert(0, sys.argv[1]); import json, variants;"
        "specs = {'arm_mass': variants.Spec('arm_mass', low=500.0, high=2000.0)};"
        "print(json.dumps(variants.draw(specs, 'a_dmoc', 's1234')))"
    )
    env = dict(os.environ, PYTHONHASHSEED="12345")
    out = subprocess.run(
        [sys.executable, "-c", code, str(ASSIGNMENTS)],
        env=env,
        capture_output=True,
        text=True,
        check=True,
    ).stdout
    assert json.loads(out) == {"arm_mass": variants.draw(SPECS, "a_dmoc", "s1234")["arm_mass"]}


def test_two_ids_get_different_numbers_and_draws_cover_the_range():
    ids = [f"s{i:04d}" for i in range(200)]
    masses = [variants.draw(SPECS, "a_dmoc", i)["arm_mass"] for i in ids]
    assert masses[0] != masses[1]
    # 4 significant digits leave 1000 values in [1000, 2000] (and 5000 in [500, 1000)):
    # about 133 of 200 draws fall there and share a value about 133**2 / 2000 = 9 times,
    # by the birthday bound; 30 would mean a draw that ignores part of the id
    assert len(set(masses)) > 170
    assert min(masses) < 600.0 and max(masses) > 1900.0
    steps = {variants.draw(SPECS, "a_dmoc", i)["dmoc_steps"] for i in ids}
    assert steps == set(range(20, 31))  # both ends reachable
    # another assignment, other numbers for the same student
    assert variants.draw(SPECS, "b_modal", "s0000") != variants.draw(SPECS, "a_dmoc", "s0000")


@pytest.mark.parametrize(
    ("text", "match"),
    [
        ("masss = [1.0, 2.0]", "masss: not a scenario field"),
        ("arm_mass = [2.0, 1.0]", "arm_mass: a range is"),
        ("arm_mass = [1.0, inf]", "arm_mass: a range is"),
        ("arm_mass = [1.0]", "arm_mass: a range is"),
        ("alpha = { choices = [] }", "alpha: a set is"),
        ("alpha = { pick = [0.5] }", "alpha: a set is"),
    ],
)
def test_bad_variant_files_name_the_field(tmp_path, text, match):
    (tmp_path / variants.VARIANTS_FILE).write_text(text + "\n", encoding="utf-8")
    with pytest.raises(ValueError, match=match):
        variants.load_specs(tmp_path)


def test_the_scenario_text_keeps_the_comments_and_loads(tmp_path):
    master = (ASSIGNMENTS / "a_dmoc" / "scenario.toml").read_text(encoding="utf-8")
    values = {"arm_mass": 1234.0, "alpha": 0.25, "eta": 1.7}  # eta: not in the master
    text = variants.scenario_text(master, values, "s1")
    for line in master.splitlines():
        if line.startswith("#"):
            assert line in text
    path = tmp_path / "scenario.toml"
    path.write_text(text, encoding="utf-8")
    sc = wb.load_scenario(path)
    assert (sc.arm_mass, sc.alpha, sc.eta) == (1234.0, 0.25, 1.7)
    assert sc.arm_stiffness == tomllib.loads(master)["arm_stiffness"]
    assert "student s1" in text


def test_rosters_map_files_to_ids_and_refuse_what_they_must(tmp_path):
    path = tmp_path / "roster.csv"
    path.write_text("id,file\ns1,alice.ipynb\ns2,\n", encoding="utf-8")
    assert variants.read_roster(path) == {"alice.ipynb": "s1", "s2.ipynb": "s2"}
    for bad, match in [
        ("name\nx\n", "column 'id'"),
        ("id\n../etc\n", "letters, digits"),
        ("id\ns1\ns1\n", "named twice"),
        ("id,file\ns1,a.ipynb\ns2,a.ipynb\n", "named twice"),
    ]:
        path.write_text(bad, encoding="utf-8")
        with pytest.raises(ValueError, match=match):
            variants.read_roster(path)


def test_gradescope_metadata_gives_the_submitter_and_their_scenario(tmp_path):
    """A fixture of the documented shape of ``submission_metadata.json``."""
    metadata = {
        "id": 123456,
        "created_at": "2026-12-19T01:00:00.0+00:00",
        "assignment": {"id": 1, "title": "Assignment A", "release_date": None},
        "submission_method": "upload",
        "users": [{"email": "ada@example.edu", "id": 7, "name": "Ada", "sid": "s0042"}],
    }
    assert variants.id_from_metadata(metadata) == "s0042"
    assert variants.id_from_metadata({"users": [{"email": "b@x.org", "sid": ""}]}) == "b@x.org"
    assert variants.id_from_metadata({}) is None  # otter run's own metadata
    # the autograder folder as Gradescope lays it out, with the zip's variants/
    ag = tmp_path / "autograder"
    (ag / "source" / "files").mkdir(parents=True)
    (ag / "source" / "variants").mkdir()
    master = (ASSIGNMENTS / "a_dmoc" / "scenario.toml").read_text(encoding="utf-8")
    (ag / "source" / "files" / "scenario.toml").write_text(master, encoding="utf-8")
    (ag / "source" / "variants" / "scenario.toml").write_text(master, encoding="utf-8")
    (ag / "source" / "variants" / variants.VARIANTS_FILE).write_text(
        "arm_mass = [500.0, 2000.0]\n", encoding="utf-8"
    )
    (ag / "source" / "otter_config.json").write_text('{"assignment_name": "a_dmoc"}')
    (ag / "submission_metadata.json").write_text(json.dumps(metadata), encoding="utf-8")
    assert variants.apply_from_metadata(ag) == "s0042"
    sc = wb.load_scenario(ag / "source" / "files" / "scenario.toml")
    assert (
        sc.arm_mass
        == variants.draw({"arm_mass": SPECS["arm_mass"]}, "a_dmoc", "s0042")["arm_mass"]
    )


def test_a_range_with_an_ill_posed_end_is_refused_naming_the_field(tmp_path):
    folder = tmp_path / "a_dmoc"
    folder.mkdir()
    shutil.copyfile(ASSIGNMENTS / "a_dmoc" / "scenario.toml", folder / "scenario.toml")
    specs = {"arm_mass": variants.Spec("arm_mass", low=-5.0, high=1000.0)}
    with pytest.raises(ValueError, match=r"arm_mass: the variant arm_mass = -5\.0 .*mass"):
        variants.check_well_posed(folder, "a_dmoc", specs)


def test_a_pde_that_the_bounded_input_cannot_steer_is_refused_naming_the_field(tmp_path):
    folder = tmp_path / "c_mpc"
    folder.mkdir()
    shutil.copyfile(ASSIGNMENTS / "c_mpc" / "scenario.toml", folder / "scenario.toml")
    specs = {"eta": variants.Spec("eta", low=1.6, high=60.0)}
    with pytest.raises(ValueError, match=r"eta: the variant eta = 60\.0 is not well posed"):
        variants.check_well_posed(folder, "c_mpc", specs)
