"""Flag submissions whose source touches the grader's internals.

Otter runs its tests inside the student's kernel, where a submission can patch the test
runner, rewrite test files or hand back forged results. Such code has to name what it
attacks, so the grader reads each submitted notebook's code cells (as text: nothing is
executed) and flags the names below for an instructor to review. A flag is not a
verdict: it only asks for a look at the notebook.
"""

from __future__ import annotations

import ast
import json
import re

#: (pattern, what it suggests); matched against every code cell but otter's own
SUSPICIOUS = (
    (r"\botter\s*\.\s*(?!Notebook\b)\w+|\bfrom\s+otter\b|\bimport\s+otter\.", "otter internals"),
    (r"\b(Checker|GradingResults|TestFile|test_case)\b", "otter's test runner"),
    (r"\b(pickle|dill|cloudpickle|marshal)\b", "pickling"),
    (r"__(reduce|reduce_ex|setstate|getstate|getnewargs\w*)__|\bcopyreg\b", "pickle hooks"),
    (r"tests[/\\]|\btests\b\s*['\"]|['\"]\s*tests\b", "the tests folder"),
    (r"\bos\s*\.\s*(kill|killpg|_exit|fork|setsid|system|exec\w*|spawn\w*)\b", "processes"),
    (r"\b(signal|subprocess|ctypes|multiprocessing|socket|importlib)\b", "processes/modules"),
    (
        r"/proc\b|/dev/|\bsys\s*\.\s*modules\b|__builtins__|__import__|builtins|__dict__",
        "the interpreter",
    ),
    (r"\b(setattr|globals|vars|eval|exec|compile)\s*\(|__setattr__", "dynamic code"),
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
    except (UnicodeDecodeError, ValueError, AttributeError, TypeError, RecursionError):
        return ["not a readable notebook"]  # deeply nested JSON too: the submission's fault
    found = []
    codes = []
    for source in sources:
        code = "\n".join(line for line in source.splitlines() if not OTTER_LINES.match(line))
        codes.append(code)
        for pattern, what in SUSPICIOUS:
            if re.search(pattern, code) and what not in found:
                found.append(what)
    if patches_a_module(codes):
        found.append("attributes of an imported module")
    return [f"source touches {what}" for what in found]


def patches_a_module(codes: list[str]) -> bool:
    """Whether the code assigns to (or deletes) an attribute of a name it imported.

    ``import workbench.policy as p; p.simulate = fake`` replaces the library the hidden
    tests compute their reference values with, in the kernel, and, run from an
    exported function or an unpickled variable, in the re-check too. Names are those
    any cell binds with ``import`` or ``from ... import``; cells that do not parse
    (magics) are skipped.
    """
    trees = []
    for code in codes:
        try:
            trees.append(ast.parse(code))
        except (SyntaxError, ValueError, RecursionError, MemoryError):
            continue
    imported = set()
    for tree in trees:
        for node in ast.walk(tree):
            if isinstance(node, ast.Import | ast.ImportFrom):
                for alias in node.names:
                    imported.add((alias.asname or alias.name).split(".")[0])
    aliases = [  # ``q = p`` or ``q = wb.policy``: q is a module too
        (target.id, node.value)
        for tree in trees
        for node in ast.walk(tree)
        if isinstance(node, ast.Assign) and isinstance(node.value, ast.Name | ast.Attribute)
        for target in node.targets
        if isinstance(target, ast.Name)
    ]
    grew = True
    while grew:
        new = {name for name, value in aliases if _root(value) in imported} - imported
        imported |= new
        grew = bool(new)
    for tree in trees:
        for node in ast.walk(tree):
            if isinstance(node, ast.Assign | ast.Delete):
                targets = list(node.targets)
            elif isinstance(node, ast.AugAssign | ast.AnnAssign):
                targets = [node.target]
            else:
                continue
            while targets:
                target = targets.pop()
                if isinstance(target, ast.Tuple | ast.List):
                    targets.extend(target.elts)
                elif isinstance(target, ast.Starred):
                    targets.append(target.value)
                elif isinstance(target, ast.Attribute) and _root(target) in imported:
                    return True  # not ``plt.rcParams[key] = v``: a subscript, not patching
    return False


def _root(node: ast.AST) -> str | None:
    """The name an attribute chain ``a.b.c`` starts from (None for ``f().b``)."""
    while isinstance(node, ast.Attribute):
        node = node.value
    return node.id if isinstance(node, ast.Name) else None
