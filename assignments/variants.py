r"""Each student's own numbers: variants of an assignment's scenario, drawn from the id.

An assignment may declare, in ``variants.toml`` beside its ``scenario.toml``, which
scenario fields vary from student to student and over what::

    # assignments/a_dmoc/variants.toml
    arm_mass = [500.0, 2000.0]        # a range: drawn uniformly, 4 significant digits
    dmoc_steps = [20, 30]             # integers: drawn uniformly from 20, 21, ..., 30
    alpha = { choices = [0.25, 0.5] } # a set: one of these

A student's variant is a pure function of the assignment's name, the field and the
student's id (:func:`draw`): the first 8 bytes of a SHA-256 of the three, read as an
integer, pick the value. The same id always gets the same numbers, on any machine and
any Python version; two ids differ in every field with a continuous range, except with
probability about :math:`10^{-4}` per field (the 4 significant digits).

Nothing here runs student code: :mod:`build` writes each student's ``scenario.toml``
(``build.py --roster``), and :mod:`grade` writes the same file, from the id the roster
or Gradescope's ``submission_metadata.json`` names, into the folder where a submission
is graded, so the hidden tests compute their truths from that student's numbers.

The file is separate from ``scenario.toml`` so that the master notebook, and the
workbench's ``load_scenario``, read the scenario file as it is.
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import re
import tomllib
from dataclasses import dataclass
from pathlib import Path

#: The file of an assignment folder that declares the variants.
VARIANTS_FILE = "variants.toml"
#: Significant digits of a value drawn from a continuous range.
DIGITS = 4
#: Most students in a roster, and longest id; an id is printable and has no path parts.
MAX_STUDENTS, MAX_ID = 10_000, 100
ID_PATTERN = re.compile(r"[A-Za-z0-9][A-Za-z0-9_.@+-]*")


@dataclass(frozen=True)
class Spec:
    """How one scenario field varies: a closed range ``[low, high]`` or a set of choices."""

    field: str
    low: float | int | None = None
    high: float | int | None = None
    choices: tuple | None = None

    @property
    def integer(self) -> bool:
        return self.choices is None and isinstance(self.low, int) and isinstance(self.high, int)


def load_specs(folder: str | Path) -> dict[str, Spec]:
    """The variants of the assignment in ``folder`` (empty without a ``variants.toml``).

    Raises
    ------
    ValueError
        For a field that is not a scenario field, a range that is not two finite numbers
        ``low < high``, or an empty set; the message names the field.
    """
    path = Path(folder) / VARIANTS_FILE
    if not path.is_file():
        return {}
    return parse_specs(path.read_text(encoding="utf-8"), str(path))


def parse_specs(text: str, where: str = VARIANTS_FILE) -> dict[str, Spec]:
    """The variants declared by the text of a ``variants.toml`` (see :func:`load_specs`).

    ``where`` names the file in messages. The grader reads the text from the zip.
    """
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{where}: not a valid TOML file: {err}") from None
    path = Path(where)
    import workbench as wb

    known = set(wb.Scenario.__dataclass_fields__)
    specs = {}
    for name, raw in data.items():
        where = f"{path.name}: {name}"
        if name not in known:
            raise ValueError(f"{where}: not a scenario field")
        if isinstance(raw, dict):
            choices = raw.get("choices")
            if set(raw) != {"choices"} or not isinstance(choices, list) or not choices:
                raise ValueError(f"{where}: a set is {{ choices = [a, b, ...] }}, not empty")
            specs[name] = Spec(name, choices=tuple(choices))
            continue
        numbers = isinstance(raw, list) and len(raw) == 2 and all(_is_number(x) for x in raw)
        if not numbers or not all(math.isfinite(x) for x in raw) or not raw[0] < raw[1]:
            raise ValueError(
                f"{where}: a range is [low, high], two finite numbers with low < high; got {raw!r}"
            )
        specs[name] = Spec(name, low=raw[0], high=raw[1])
    return specs


def _is_number(x) -> bool:
    return isinstance(x, int | float) and not isinstance(x, bool)


def unit(assignment: str, student_id: str, field: str) -> float:
    """A number in [0, 1) fixed by the assignment, the student's id and the field."""
    key = "\0".join(("workbench-variant-v1", assignment, student_id, field)).encode("utf-8")
    return int.from_bytes(hashlib.sha256(key).digest()[:8], "big") / 2.0**64


def draw(specs: dict[str, Spec], assignment: str, student_id: str) -> dict[str, object]:
    """The student's value of every varying field (see the module docstring)."""
    check_id(student_id)
    values = {}
    for name, spec in specs.items():
        r = unit(assignment, student_id, name)
        if spec.choices is not None:
            values[name] = spec.choices[int(r * len(spec.choices))]
        elif spec.integer:
            values[name] = spec.low + int(r * (spec.high - spec.low + 1))
        else:
            x = spec.low + r * (spec.high - spec.low)
            values[name] = min(max(float(f"{x:.{DIGITS}g}"), spec.low), spec.high)
    return values


def check_id(student_id) -> str:
    """A student id as used in file names and tables: refused unless plain and short."""
    if not isinstance(student_id, str) or not ID_PATTERN.fullmatch(student_id):
        raise ValueError(
            f"student id {student_id!r}: letters, digits and _ . @ + - only, starting with "
            "a letter or digit"
        )
    if len(student_id) > MAX_ID:
        raise ValueError(f"student id {student_id[:20]!r}...: longer than {MAX_ID} characters")
    return student_id


def _toml(value) -> str:
    if isinstance(value, str):
        return '"' + value.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    return repr(value)


def scenario_text(master_text: str, values: dict[str, object], student_id: str) -> str:
    """The master's ``scenario.toml`` with the student's values, comments kept.

    Each varying field's line is replaced where the master sets it, or added at the end.
    """
    lines = master_text.splitlines()
    head = [
        f"# The numbers of student {student_id}: {', '.join(values)} are this student's own",
        "# (written by assignments/build.py or grade.py from variants.toml).",
    ]
    for name, value in values.items():
        pattern = re.compile(rf"^\s*{re.escape(name)}\s*=")
        new = f"{name} = {_toml(value)}  # this student's value"
        at = [i for i, line in enumerate(lines) if pattern.match(line)]
        if at:
            lines[at[0]] = new
        else:
            lines.append(new)
    return "\n".join(head + lines) + "\n"


def read_roster(path: str | Path) -> dict[str, str]:
    """``submission file name -> student id`` from a CSV roster.

    The CSV has a column ``id`` and, optionally, ``file``: the name of that student's
    submission in the submissions folder. Without ``file``, a student's submission is
    ``<id>.ipynb``. ``build.py --roster`` uses the ids, ``grade.py --roster`` both.

    Raises
    ------
    ValueError
        For a missing ``id`` column, a bad id (:func:`check_id`), an id or a file named
        twice, more than :data:`MAX_STUDENTS` rows, or a file that is not CSV text.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"--roster {path}: cannot read it: {err}") from None
    rows = list(csv.DictReader(text.splitlines()))
    if not rows or "id" not in rows[0]:
        raise ValueError(f"--roster {path}: a CSV with a column 'id' (and 'file') is needed")
    if len(rows) > MAX_STUDENTS:
        raise ValueError(f"--roster {path}: more than {MAX_STUDENTS} rows")
    roster: dict[str, str] = {}
    for n, row in enumerate(rows, start=2):
        sid = (row.get("id") or "").strip()
        try:
            check_id(sid)
        except ValueError as err:
            raise ValueError(f"--roster {path}, line {n}: {err}") from None
        name = (row.get("file") or "").strip() or f"{sid}.ipynb"
        if name in roster or sid in roster.values():
            raise ValueError(f"--roster {path}, line {n}: {name!r} or {sid!r} is named twice")
        roster[name] = sid
    return roster


# -- is every variant well posed? ----------------------------------------------------------
#: Ids of the sampled variants that :func:`check_well_posed` builds besides the corners.
SAMPLE_IDS = ("probe-1", "probe-2", "probe-3")


def probe(scenario_path: Path) -> None:
    """Raise unless the scenario in ``scenario_path`` loads and its study is well posed.

    Well posed: the scenario's fields pass the workbench's checks, the DMOC transfer from
    the first to the last position solves, and two samples of the switching closed loop
    solve every MPC to optimality with finite numbers.
    """
    import numpy as np

    import workbench as wb

    sc = wb.load_scenario(scenario_path)
    arm = wb.Arm(mass=sc.arm_mass, damping=sc.arm_damping, stiffness=sc.arm_stiffness)
    a, b = sc.positions[0], sc.positions[-1]
    wb.build_dmoc(arm, start=a, end=b, steps=sc.dmoc_steps, dt=sc.dt, alpha=sc.alpha).solve()
    hist = wb.simulate(sc, steps=2)
    if set(hist.status) != {"optimal"} or not np.isfinite(hist.cost):
        raise ValueError(f"the closed loop's MPC solves end {sorted(set(hist.status))}")


def check_well_posed(folder: Path, assignment: str, specs: dict[str, Spec]) -> int:
    """Refuse ranges with a variant that is not well posed (:func:`probe`); name the field.

    The variants built are each field at its two ends (the others at the master's values)
    and the variants of :data:`SAMPLE_IDS`. Returns how many were built.

    Raises
    ------
    ValueError
        Naming the field (or, where no field alone is at fault, the fields) and why.
    """
    import tempfile

    master = (Path(folder) / "scenario.toml").read_text(encoding="utf-8")
    cases: list[tuple[str, dict]] = []
    for name, spec in specs.items():
        ends = (spec.choices[0], spec.choices[-1]) if spec.choices else (spec.low, spec.high)
        cases += [(f"{name} = {v!r}", {name: v}) for v in dict.fromkeys(ends)]
    cases += [(f"the variant of id {i!r}", draw(specs, assignment, i)) for i in SAMPLE_IDS]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "scenario.toml"
        for label, values in cases:
            path.write_text(scenario_text(master, values, "probe"), encoding="utf-8")
            try:
                probe(path)
            except Exception as err:  # noqa: BLE001 - any failure means not well posed
                fields = ", ".join(values)
                reason = str(err).replace(str(path), "scenario.toml")
                raise ValueError(
                    f"{VARIANTS_FILE}: {fields}: the variant {label} is not well posed: "
                    f"{type(err).__name__}: {reason}"
                ) from None
    return len(cases)


# -- Gradescope: the submitter's id from submission_metadata.json ---------------------------
def id_from_metadata(metadata: dict) -> str | None:
    """The submitter's id in Gradescope's ``submission_metadata.json``, or None.

    Gradescope writes ``{"users": [{"email": ..., "name": ..., "sid": ...}], ...}``; the
    student id (``sid``, the course roster's "SID") is used, and the email where it is
    empty. With several users (a group), the first one's.
    """
    users = metadata.get("users") if isinstance(metadata, dict) else None
    if not isinstance(users, list) or not users or not isinstance(users[0], dict):
        return None
    for key in ("sid", "email"):
        value = users[0].get(key)
        if isinstance(value, str) and value.strip():
            return check_id(value.strip())
    return None


def apply_from_metadata(autograder_dir: str | Path) -> str | None:
    """Write the submitter's ``scenario.toml`` into ``source/files`` before otter copies it.

    Called by the zip's ``run_otter.py`` (see :func:`build.place_variants`) on Gradescope.
    Without a submitter (``otter run`` writes ``{}``), the master's scenario stays.
    Returns the id used.
    """
    root = Path(autograder_dir)
    here = root / "source" / "variants"
    meta_path = root / "submission_metadata.json"
    metadata = json.loads(meta_path.read_text(encoding="utf-8")) if meta_path.is_file() else {}
    student_id = id_from_metadata(metadata)
    if student_id is None:
        return None
    config = json.loads((root / "source" / "otter_config.json").read_text(encoding="utf-8"))
    specs = load_specs(here)
    values = draw(specs, config["assignment_name"], student_id)
    master = (here / "scenario.toml").read_text(encoding="utf-8")
    target = root / "source" / "files" / "scenario.toml"
    target.write_text(scenario_text(master, values, student_id), encoding="utf-8")
    return student_id
