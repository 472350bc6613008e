"""Reading a :class:`~workbench.scenario.Scenario`: from a mapping of fields, or a TOML file.

:func:`scenario_from_dict` checks every key (an unknown one gets a "did you mean") and
the type of every value against the field's default; :func:`load_scenario` reads a TOML
file of at most :data:`MAX_SCENARIO_BYTES` and names the file in every error. Missing
fields take the paper's values. Writing is the scenario's own
(:meth:`Scenario.to_toml <workbench.scenario.Scenario.to_toml>`,
:meth:`Scenario.save <workbench.scenario.Scenario.save>`), so that a saved file reads
back to the same scenario.
"""

from __future__ import annotations

import dataclasses
import difflib
import tomllib
from dataclasses import fields
from pathlib import Path

from workbench.core.errors import ArgumentTypeError
from workbench.scenario.definition import Scenario, paper_scenario

#: Largest scenario file :func:`load_scenario` reads (one line per field is ~2 KiB).
MAX_SCENARIO_BYTES = 1 << 20


def scenario_from_dict(data: dict) -> Scenario:
    """Build a scenario from a mapping of field names to values, checking every key."""
    known = {f.name: f for f in fields(Scenario)}
    if not isinstance(data, dict):
        raise ArgumentTypeError(
            f"a scenario must be a mapping of fields, got {type(data).__name__}"
        )
    unknown = sorted(set(data) - set(known))
    if unknown:
        raise ValueError("; ".join(_unknown_field(name, known) for name in unknown))
    values = {}
    for name, raw in data.items():
        default = getattr(Scenario, name, None)
        values[name] = _coerce(name, raw, default)
    return dataclasses.replace(paper_scenario(), **values)


def _unknown_field(name, known) -> str:
    """'unknown scenario field 'kapa' (did you mean 'kappa'?)', with the closest names."""
    close = difflib.get_close_matches(str(name), known, n=3, cutoff=0.6)
    if close:
        return f"unknown scenario field {name!r} (did you mean {' or '.join(map(repr, close))}?)"
    return f"unknown scenario field {name!r}; known fields: {', '.join(sorted(known))}"


def _coerce(name: str, raw, default):
    """Check a raw TOML value against the type of the field's default."""
    if isinstance(default, bool) or isinstance(default, str):
        ok = isinstance(raw, type(default))
    elif isinstance(default, int):
        ok = isinstance(raw, int) and not isinstance(raw, bool)
    elif isinstance(default, float):
        ok = isinstance(raw, int | float) and not isinstance(raw, bool)
        raw = float(raw) if ok else raw
    elif isinstance(default, tuple):
        ok = isinstance(raw, list | tuple) and all(
            isinstance(x, int | float) and not isinstance(x, bool) for x in raw
        )
        raw = tuple(float(x) for x in raw) if ok else raw
    else:
        ok = True
    if not ok:
        raise ValueError(
            f"scenario field {name!r} must be like {default!r} "
            f"({type(default).__name__}), got {raw!r}"
        )
    return raw


def load_scenario(path: str | Path) -> Scenario:
    """Read a scenario from a TOML file. Missing fields take the paper's values.

    Raises
    ------
    ValueError
        If the file does not exist, is not a file, is not valid TOML, has an unknown
        field (with a "did you mean" suggestion), or a field has a wrong type or value;
        the message names the field.
    """
    if isinstance(path, bool) or not isinstance(path, str | Path):
        raise ArgumentTypeError(f"path must be a str or Path, got {type(path).__name__}")
    path = Path(path)
    if not str(path).strip():
        raise ValueError("path of the scenario file must not be empty")
    if not path.exists():
        raise ValueError(f"scenario file {str(path)!r} does not exist")
    if not path.is_file():
        raise ValueError(f"scenario file {str(path)!r} is not a file (a directory?)")
    if path.stat().st_size > MAX_SCENARIO_BYTES:
        raise ValueError(
            f"scenario file {str(path)!r} has {path.stat().st_size} bytes, more than the "
            f"{MAX_SCENARIO_BYTES} a scenario may have"
        )
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise ValueError(f"{path}: not a valid TOML file: {err}") from None
    except (OSError, UnicodeDecodeError) as err:
        raise ValueError(f"{path}: cannot read the scenario file: {err}") from None
    try:
        return scenario_from_dict(data)
    except ValueError as err:
        raise ValueError(f"{path}: {err}") from None
