"""The README's Python example runs as printed."""

import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_readme_python_blocks_run():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(encoding="utf-8"), re.S)
    assert blocks, "the README must show how to use the package"
    namespace: dict = {}
    for block in blocks:
        exec(compile(block, str(README), "exec"), namespace)  # noqa: S102
    assert namespace["plan"].ok and namespace["sol"].status == "optimal"
    assert abs(namespace["plan"].first_input) <= 9.0 + 1e-7
    assert len(namespace["hist"].u) == 250


#: The team's design notes live outside the repository; users never get them.
FORBIDDEN = ("../" + "shared", "DES" + "IGN")
ROOT = README.parent


def test_the_repository_is_self_contained():
    """Nothing points at the team's notes outside the repository; what is linked exists."""
    text = README.read_text(encoding="utf-8")
    assert "docs/readings.md" in text and (ROOT / "docs" / "readings.md").is_file()
    for path in [README, ROOT / "docs" / "readings.md", *sorted(ROOT.glob("notebooks/*.ipynb"))]:
        content = path.read_text(encoding="utf-8")
        for banned in FORBIDDEN:
            assert banned not in content, path.name
    for nb in sorted(ROOT.glob("notebooks/*.ipynb")):
        assert "docs/readings.md" in nb.read_text(encoding="utf-8"), nb.name
    for target in re.findall(r"\]\(([^)#]+)\)", text):
        if "://" not in target:
            assert (ROOT / target).exists(), target


def test_license_matches_pyproject():
    pyproject = (ROOT / "pyproject.toml").read_text(encoding="utf-8")
    assert 'license = { text = "BSD-3-Clause" }' in pyproject
    license_text = (ROOT / "LICENSE").read_text(encoding="utf-8")
    assert license_text.startswith("BSD 3-Clause License")
    assert "the workbench authors" in license_text
    changelog = (ROOT / "CHANGELOG.md").read_text(encoding="utf-8")
    assert "## Unreleased" in changelog and "## 0.1.0" in changelog
