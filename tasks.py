"""Set-up and task runner: the two README commands go through this file.

    python3 tasks.py reproduce [--out DIR]   # the main job: reproduce the paper's figures
    python3 tasks.py test [pytest args]      # lint, format check and the whole test suite

On first use it creates the project's own virtual environment in ``.venv`` and installs
the package with its test extra. It re-installs when ``pyproject.toml`` changes. Only
Python >= 3.11 and pip are needed.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent
VENV = ROOT / ".venv"
BIN = VENV / ("Scripts" if os.name == "nt" else "bin")
PY = BIN / ("python.exe" if os.name == "nt" else "python")
STAMP = VENV / ".workbench-installed"


def _run(*cmd: str | os.PathLike) -> None:
    print("+", " ".join(str(c) for c in cmd), flush=True)
    rc = subprocess.call([str(c) for c in cmd], cwd=ROOT)
    if rc != 0:
        sys.exit(rc)


def ensure_venv() -> None:
    """Create ``.venv`` and install ``.[test]`` unless pyproject.toml is unchanged."""
    if sys.version_info < (3, 11):  # noqa: UP036 - tasks.py may run under an older python3
        sys.exit(f"Python >= 3.11 is required, this is {sys.version.split()[0]}")
    digest = hashlib.sha256((ROOT / "pyproject.toml").read_bytes()).hexdigest()
    if STAMP.exists() and STAMP.read_text().strip() == digest and PY.exists():
        return
    if not PY.exists():
        _run(sys.executable, "-m", "venv", VENV)
    _run(PY, "-m", "pip", "install", "--quiet", "--upgrade", "pip")
    _run(PY, "-m", "pip", "install", "--quiet", "-e", ".[test]")
    STAMP.write_text(digest)


def main(argv: list[str]) -> None:
    if not argv or argv[0] not in ("reproduce", "test"):
        sys.exit(__doc__)
    ensure_venv()
    task, rest = argv[0], argv[1:]
    env_py = str(PY)
    if task == "reproduce":
        _run(env_py, "-m", "workbench", "reproduce", *(rest or ["--out", "figures"]))
    else:
        # Two pytest workers on two cores: keep BLAS single-threaded in each, or
        # oversubscription makes dense expm/solves many times slower on a busy machine.
        os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
        os.environ.setdefault("OMP_NUM_THREADS", "1")
        _run(env_py, "-m", "ruff", "check", ".")
        _run(env_py, "-m", "ruff", "format", "--check", ".")
        _run(env_py, "-m", "pytest", "-n", "2", *rest)


if __name__ == "__main__":
    main(sys.argv[1:])
