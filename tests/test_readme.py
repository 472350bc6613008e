"""The README's Python example runs as printed."""

import re
from pathlib import Path

import pytest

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


#: A command of the main job in the README: through tasks.py, python -m workbench, or
#: the subcommand alone (``reproduce --sensors ...``), with its options.
REPRODUCE = re.compile(
    r"(?:(?:python3 tasks\.py|(?:\.venv/bin/)?python -m workbench) reproduce|^reproduce)"
    r"((?: +[^\s#`]+)*)"
)


def readme_reproduce_examples(text: str) -> list[list[str]]:
    """The options of every ``reproduce`` command in the README's code (blocks and spans).

    A bare ``reproduce`` in a sentence names the task and is no example; ``tasks.py
    reproduce`` with no options is the main job's default run.
    """
    fenced = re.findall(r"```[a-z]*\n(.*?)```", text, re.S)
    rest = re.sub(r"```[a-z]*\n.*?```", "", text, flags=re.S)
    code = [line for block in fenced for line in block.replace("\\\n", " ").splitlines()]
    code += re.findall(r"`([^`\n]+)`", rest)
    examples = []
    for snippet in code:
        for m in REPRODUCE.finditer(snippet.strip()):
            if m.group(0) == "reproduce":
                continue  # the task's name in a sentence
            examples.append(m.group(1).split())
    return examples


def test_the_example_parser_finds_the_commands():
    text = (
        "Run `python3 tasks.py reproduce --eta 2` or `reproduce` or\n"
        "```bash\npython3 tasks.py reproduce     # comment\n"
        ".venv/bin/python -m workbench reproduce --out o \\\n  --steps 3\n```\n"
        "and (`reproduce --sensors 0.2,0.8`)."
    )
    assert readme_reproduce_examples(text) == [
        [],
        ["--out", "o", "--steps", "3"],
        ["--eta", "2"],
        ["--sensors", "0.2,0.8"],
    ]


EXAMPLES = readme_reproduce_examples(README.read_text(encoding="utf-8"))


def test_the_readme_shows_reproduce_examples():
    assert len(EXAMPLES) >= 3, EXAMPLES


@pytest.mark.parametrize("options", EXAMPLES, ids=[" ".join(o) or "default" for o in EXAMPLES])
def test_every_reproduce_example_in_the_readme_runs(options, tmp_path, monkeypatch, capsys):
    """Each example runs with its options, on 3 samples, into a temporary folder.

    The figures are stubbed (``tests/test_report_figures.py`` draws them): this test is
    about the options the README shows.
    """
    from workbench import report
    from workbench.cli.main import main

    def stub(name, path, *args):
        path.write_bytes(b"figure")
        return path

    monkeypatch.setattr(report, "render_study_figure", stub)
    monkeypatch.setattr(report, "render_dmoc_figure", stub)
    extra = ["--out", str(tmp_path / "o"), "--steps", "3", "--jobs", "1", "--no-progress"]
    if "--help" in options:
        with pytest.raises(SystemExit) as exit_:
            main(["reproduce", *options])
        assert exit_.value.code == 0
        return
    code = main(["reproduce", *options, *extra])  # the last --steps and --out win
    assert code == (3 if "--strict" in options else 0), capsys.readouterr().err
    assert (tmp_path / "o" / "summary.json").is_file()
