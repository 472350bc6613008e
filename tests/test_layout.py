"""The package's layout: the import contract exists, and what lies outside the package
(notebooks, assignments, benchmarks, tools) and inside it imports only public names."""

from __future__ import annotations

import ast
import importlib.util
import json
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "workbench"


def _imports(source: str):
    """(module, names) of every ``from workbench... import`` and ``import workbench...``."""
    for node in ast.walk(ast.parse(source)):
        if isinstance(node, ast.ImportFrom) and not node.level and node.module:
            if node.module.split(".")[0] == "workbench":
                yield node.module, [a.name for a in node.names]
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.split(".")[0] == "workbench":
                    yield a.name, []


def _notebook_code(path: Path) -> str:
    cells = json.loads(path.read_text(encoding="utf-8"))["cells"]
    lines = []
    for cell in cells:
        if cell["cell_type"] == "code":
            src = "".join(cell["source"])
            lines += [
                line for line in src.splitlines() if not line.lstrip().startswith(("%", "!"))
            ]
    return "\n".join(lines)


def _outside_sources():
    for folder in ("benchmarks", "tools", "assignments"):
        for path in sorted((ROOT / folder).rglob("*.py")):
            yield path, path.read_text(encoding="utf-8")
    for path in sorted(
        [*(ROOT / "notebooks").glob("*.ipynb"), *(ROOT / "assignments").rglob("*.ipynb")]
    ):
        if ".ipynb_checkpoints" not in path.parts:
            yield path, _notebook_code(path)


def test_the_layers_are_an_import_linter_contract():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))
    linter = config["tool"]["importlinter"]
    assert linter["root_packages"] == ["workbench"]
    top = linter["contracts"][0]
    assert top["type"] == "layers" and top["containers"] == ["workbench"] and top["exhaustive"]
    named = {name.strip() for layer in top["layers"] for name in layer.split("|")}
    subpackages = {p.parent.name for p in PACKAGE.glob("*/__init__.py")}
    assert subpackages <= named, subpackages - named
    assert any("import-linter" in r for r in config["project"]["optional-dependencies"]["test"])


def test_every_subpackage_says_what_it_implements_and_exports():
    for init in sorted(PACKAGE.glob("*/__init__.py")):
        doc = ast.get_docstring(ast.parse(init.read_text(encoding="utf-8")))
        assert doc and len(doc.splitlines()) >= 3, init


def test_notebooks_assignments_benchmarks_and_tools_import_public_paths():
    seen = 0
    for path, source in _outside_sources():
        for module, names in _imports(source):
            assert not any(part.startswith("_") for part in module.split(".")), (path, module)
            assert not [n for n in names if n.startswith("_")], (path, module, names)
            assert importlib.util.find_spec(module) is not None, (path, module)  # it exists
            seen += 1
    assert seen > 20  # the notebooks' imports were read


def test_no_module_imports_an_underscore_name_from_another():
    for path in sorted(PACKAGE.rglob("*.py")):
        for module, names in _imports(path.read_text(encoding="utf-8")):
            private = [n for n in names if n.startswith("_") and n != "__version__"]
            assert not private and not any(p.startswith("_") for p in module.split(".")), (
                path,
                module,
                private,
            )
