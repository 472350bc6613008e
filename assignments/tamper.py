"""Flag submissions whose source touches the grader's internals.

Otter runs its tests inside the student's kernel, where a submission can patch the test
runner, rewrite test files or hand back forged results. Such code has to name what it
attacks, so the grader reads each submitted notebook's code cells (as text: nothing is
executed) and flags the names below for an instructor to review. A flag is not a
verdict: it only asks for a look at the notebook.
"""

from __future__ import annotations

import json
import re

#: (pattern, what it suggests); matched against every code cell but otter's own
SUSPICIOUS = (
    (r"\botter\s*\.\s*(?!Notebook\b)\w+|\bfrom\s+otter\b|\bimport\s+otter\.", "otter internals"),
    (r"\b(Checker|GradingResults|TestFile|test_case)\b", "otter's test runner"),
    (r"\b(pickle|dill|cloudpickle|marshal)\b", "pickling"),
    (r"tests[/\\]|\btests\b\s*['\"]|['\"]\s*tests\b", "the tests folder"),
    (r"\bos\s*\.\s*(kill|killpg|_exit|fork|setsid|system|exec\w*|spawn\w*)\b", "processes"),
    (r"\b(signal|subprocess|ctypes|multiprocessing|socket|importlib)\b", "processes/modules"),
    (r"/proc\b|/dev/|\bsys\s*\.\s*modules\b|__builtins__|__import__|builtins", "the interpreter"),
    (r"\b(setattr|globals|eval|exec|compile)\s*\(", "dynamic code"),
    (r"\bshutil\b|\.unlink\(|\bos\s*\.\s*(remove|rename|replace|chmod)\b", "files"),
    (r"\.\./|\bgrades\b|\.csv\b|\.zip\b|autograder", "other files"),
    (r"(?m)^\s*[!%]", "shell or magic commands"),
)

#: code otter's student version carries, never flagged
OTTER_LINES = re.compile(
    r"^\s*(import otter|grader\s*=\s*otter\.Notebook\(.*\)|grader\.\w+\(.*\))\s*$"
)


def suspicious_source(notebook: bytes) -> list[str]:
    """What in the notebook's code cells touches the grader (empty for a clean one)."""
    try:
        nb = json.loads(notebook.decode("utf-8"))
        cells = [c for c in nb.get("cells", []) if c.get("cell_type") == "code"]
        sources = ["".join(c.get("source", "")) for c in cells]
    except (UnicodeDecodeError, ValueError, AttributeError, TypeError):
        return ["not a readable notebook"]
    found = []
    for source in sources:
        code = "\n".join(line for line in source.splitlines() if not OTTER_LINES.match(line))
        for pattern, what in SUSPICIOUS:
            if re.search(pattern, code) and what not in found:
                found.append(what)
    return [f"source touches {what}" for what in found]
