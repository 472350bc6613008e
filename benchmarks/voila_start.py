"""Voilà start-up: how long until each notebook's first output shows in Chromium.

Run: ``.venv/bin/python benchmarks/voila_start.py [--busy] [NN_name.ipynb ...]`` (the
``notebooks`` extra, Playwright and Debian's Chromium, ``/usr/bin/chromium`` or
``$WORKBENCH_CHROMIUM``). For each notebook, a fresh Voilà server is started from a
temporary copy of ``notebooks/`` that holds the repository's ``voila.json``
(progressive rendering), as ``.venv/bin/voila notebooks/NN.ipynb`` run from the
repository's root reads it; headless Chromium requests the notebook and the time to its
first output (``.jp-OutputArea-output``) is printed. The server is stopped after each
notebook, so that the rest of a notebook's run does not load the next measurement.

The reference, measured just before each notebook on the same server: a notebook of one
cell, ``print(1)`` (a kernel's start and Voilà's page, which no notebook can beat). The
ratio notebook / reference moves less with the machine's load than the times. With
``--busy``, everything is measured again while a second process spins on the other core.
Target (issue 23): the first output within 5 s. Nothing here is asserted.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = os.environ.get("WORKBENCH_CHROMIUM", "/usr/bin/chromium")
CHROMIUM_ARGS = ["--headless", "--no-sandbox", "--disable-gpu", "--no-first-run"]
KERNEL = "workbench-voila-start"
REFERENCE = "reference_print.ipynb"
TARGET_S = 5.0
TIMEOUT_S = 120


def _port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _folder(tmp: Path) -> tuple[Path, dict]:
    """A copy of notebooks/ with voila.json, the reference notebook and a kernelspec of
    this interpreter; the environment to start Voilà in."""
    import nbformat

    served = tmp / "notebooks"
    shutil.copytree(ROOT / "notebooks", served)
    shutil.copy(ROOT / "voila.json", served / "voila.json")
    spec = tmp / "jupyter" / "kernels" / KERNEL
    spec.mkdir(parents=True)
    argv = [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"]
    (spec / "kernel.json").write_text(
        json.dumps({"argv": argv, "display_name": "workbench", "language": "python"})
    )
    kernelspec = {"name": KERNEL, "display_name": "workbench", "language": "python"}
    for path in served.glob("*.ipynb"):
        nb = nbformat.read(path, as_version=4)
        nb.metadata["kernelspec"] = kernelspec
        nbformat.write(nb, path)
    ref = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("print(1)")])
    ref.metadata["kernelspec"] = kernelspec
    nbformat.write(ref, served / REFERENCE)
    env = dict(os.environ, JUPYTER_PATH=str(tmp / "jupyter"))
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    return served, env


def _serve(served: Path, env: dict, log: Path) -> tuple[subprocess.Popen, int]:
    port = _port()
    args = [sys.executable, "-m", "voila", str(served), "--no-browser", f"--port={port}"]
    args += ["--Voila.ip=127.0.0.1", "--ServerApp.port_retries=0"]
    with log.open("w") as out:
        proc = subprocess.Popen(args, cwd=served, env=env, stdout=out, stderr=subprocess.STDOUT)
    deadline = time.monotonic() + TIMEOUT_S
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            raise RuntimeError(f"Voilà exited:\n{log.read_text()[-2000:]}")
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return proc, port
        except OSError:
            time.sleep(0.2)
    proc.kill()
    raise RuntimeError("Voilà did not listen")


def _stop(proc: subprocess.Popen) -> None:
    proc.send_signal(signal.SIGTERM)  # Voilà shuts its kernels down on SIGTERM
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        proc.kill()  # the server this benchmark started
        proc.wait(timeout=10)


def _first_output(browser, url: str) -> float:
    page = browser.new_page()
    try:
        start = time.monotonic()
        page.goto(url, timeout=1e3 * TIMEOUT_S, wait_until="commit")
        page.wait_for_selector(".jp-OutputArea-output", timeout=1e3 * TIMEOUT_S)
        return time.monotonic() - start
    finally:
        page.close()


def measure(names: list[str], label: str) -> None:
    from playwright.sync_api import sync_playwright

    load = os.getloadavg()[0]
    print(f"{label} (load average {load:.1f}, other jobs included)")
    print(f"  {'notebook':28s} {'first output':>12s} {'reference':>10s} {'ratio':>6s}")
    with tempfile.TemporaryDirectory() as tmp, sync_playwright() as pw:
        served, env = _folder(Path(tmp))
        browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
        try:
            for name in names:
                proc, port = _serve(served, env, Path(tmp) / "voila.log")
                try:
                    base = f"http://127.0.0.1:{port}/voila/render/"
                    ref = _first_output(browser, base + REFERENCE)
                    t = _first_output(browser, base + name)
                finally:
                    _stop(proc)
                verdict = "met" if t <= TARGET_S else "NOT met"
                print(f"  {name:28s} {t:10.2f} s {ref:8.2f} s {t / ref:6.2f}  <= 5 s: {verdict}")
        finally:
            browser.close()


def main() -> None:
    args = sys.argv[1:]
    busy = "--busy" in args
    names = [a for a in args if a.endswith(".ipynb")]
    names = names or sorted(p.name for p in (ROOT / "notebooks").glob("*.ipynb"))
    measure(names, "no load added")
    if busy:
        sys.path.insert(0, str(Path(__file__).resolve().parent))
        from busy_machine import spin

        proc = mp.get_context("spawn").Process(target=spin, args=(1800.0,))
        proc.start()
        try:
            time.sleep(0.5)
            measure(names, "the other core busy")
        finally:
            proc.terminate()  # the process this benchmark started
            proc.join()


if __name__ == "__main__":
    main()
