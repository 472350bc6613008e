"""A real browser: the README's HTML export works offline, and a Voilà slider works.

**The HTML export.** The README's ``jupyter nbconvert --to html --execute`` page (run
once per test run, ``executed_notebooks.py``) opened from ``file://`` in an offline
Chromium context that aborts every other request (``offline_browser.py``): every figure
the executed notebook holds must load, the Explore panel's among them, every equation of
its markdown must be typeset by the bundled MathJax, no output may be blank, and no
request may try to leave the machine.

**Voilà.** One Voilà server, started from a folder that holds the repository's
``voila.json`` (progressive rendering: each cell's output is sent as it runs), serves a
one-cell app notebook (the MMPC panel of notebook 03) and a copy of notebook 03, on a
free port of 127.0.0.1. Headless Chromium (Debian's ``/usr/bin/chromium``), driven by
Playwright:

* clicks the η slider's track of the app at three quarters of its range (η ≈ 3), and the
  test checks that the cost shown in the readout changes, and rises (faster unstable
  modes cost more, see ``tests/test_panels.py``), and that the figure changes: a new
  image ``src`` and different screenshot pixels;
* opens notebook 03 and checks that Voilà renders progressively (its log says so) and
  that the first output is the notebook's first printed line.

Both print how long they took (click to new figure; request to first output), as
measurements, never asserted: ``benchmarks/voila_start.py`` measures every notebook's
first output, ``benchmarks/panels.py`` the slider's re-solve and redraw.

Skipped, with the reason, when Chromium, Voilà or Playwright is missing; ``.ci/run``
installs them and sets ``WORKBENCH_REQUIRE_BROWSER=1``, which turns the skip into an
error. Every wait is bounded, and the server is shut down at the end (SIGTERM, which
makes Voilà shut its kernels down; SIGKILL after a grace period).
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import nbformat
import offline_browser
import pytest
from executed_notebooks import executed, readme_html_page

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = offline_browser.CHROMIUM
CHROMIUM_ARGS = [a for a in offline_browser.CHROMIUM_ARGS if not a.startswith("--host-resolver")]
KERNEL = "workbench-browser-test"
SERVER_TIMEOUT = 60  # s, for Voilà to answer
PAGE_TIMEOUT = 60_000  # ms, for the page to render the executed panel
UPDATE_TIMEOUT = 30_000  # ms, for a re-solve and redraw to reach the page

NOTEBOOK_03 = "03_mmpc.ipynb"
N_MODES = 15  # the paper's, which notebook 03 prints first
APP = """%matplotlib inline
from workbench import panels

panel = panels.mpc_panel()
panel"""


def _requirements() -> str | None:
    if not (Path(CHROMIUM).exists() or shutil.which(CHROMIUM)):
        return f"Chromium not found at {CHROMIUM} (apt-get install -y chromium)"
    for module in ("voila", "playwright.sync_api"):
        try:
            __import__(module)
        except ImportError:
            return f"{module.split('.')[0]} is not installed (pip install voila playwright)"
    return None


# CI installs everything, and sets WORKBENCH_REQUIRE_BROWSER=1 so that a missing piece
# fails the run instead of skipping the test silently.
if os.environ.get("WORKBENCH_REQUIRE_BROWSER") == "1" and _requirements() is not None:
    raise RuntimeError(f"the browser test cannot run: {_requirements()}")
pytestmark = pytest.mark.skipif(_requirements() is not None, reason=str(_requirements()))


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _wait_for_server(port: int, proc: subprocess.Popen, log: Path) -> None:
    """Wait until Voilà listens on ``port`` (a TCP connect; a GET would start a kernel)."""
    deadline = time.monotonic() + SERVER_TIMEOUT
    while time.monotonic() < deadline:
        if proc.poll() is not None:
            pytest.fail(f"Voilà exited with {proc.returncode}:\n{log.read_text()[-3000:]}")
        try:
            with socket.create_connection(("127.0.0.1", port), timeout=1):
                return
        except OSError:
            time.sleep(0.25)
    pytest.fail(f"Voilà did not listen within {SERVER_TIMEOUT} s:\n{log.read_text()[-3000:]}")


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is not None:
        return
    proc.send_signal(signal.SIGTERM)  # Voilà shuts its kernels down on SIGTERM
    try:
        proc.wait(timeout=15)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=10)


@pytest.fixture(scope="module")
def voila_server(tmp_path_factory):
    """Serve a folder with the app notebook and notebook 03 with Voilà, configured by the
    repository's ``voila.json``; yield the base URL and the log; stop it afterwards."""
    tmp_path = tmp_path_factory.mktemp("voila")
    # A kernelspec of this very interpreter, found first through JUPYTER_PATH, so that the
    # served kernel imports the same workbench as the test whatever else is installed.
    spec_dir = tmp_path / "jupyter" / "kernels" / KERNEL
    spec_dir.mkdir(parents=True)
    spec = {
        "argv": [sys.executable, "-m", "ipykernel_launcher", "-f", "{connection_file}"],
        "display_name": "workbench (test)",
        "language": "python",
    }
    (spec_dir / "kernel.json").write_text(json.dumps(spec))
    served = tmp_path / "served"
    served.mkdir()
    kernelspec = {"name": KERNEL, "display_name": "workbench", "language": "python"}
    app = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell(APP)])
    app.metadata["kernelspec"] = kernelspec
    nbformat.write(app, served / "app.ipynb")
    nb03 = nbformat.read(ROOT / "notebooks" / NOTEBOOK_03, as_version=4)
    nb03.metadata["kernelspec"] = kernelspec
    nbformat.write(nb03, served / NOTEBOOK_03)
    # Voilà reads voila.json from its working folder: the repository's, as a user has it
    shutil.copy(ROOT / "voila.json", served / "voila.json")

    port = _free_port()
    log = tmp_path / "voila.log"
    env = dict(os.environ, JUPYTER_PATH=str(tmp_path / "jupyter"))
    with log.open("w") as out:
        proc = subprocess.Popen(
            [
                sys.executable,
                "-m",
                "voila",
                str(served),
                "--no-browser",
                f"--port={port}",
                "--Voila.ip=127.0.0.1",
                "--ServerApp.port_retries=0",
            ],
            cwd=served,
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT,
        )
    try:
        _wait_for_server(port, proc, log)
        yield f"http://127.0.0.1:{port}/voila/render/", log
    finally:
        _stop(proc)


def _browser(pw):
    return pw.chromium.launch(
        executable_path=CHROMIUM, args=CHROMIUM_ARGS, headless=True, timeout=PAGE_TIMEOUT
    )


# First, while no Voilà kernel runs: the module's Voilà server (and notebook 03's kernel,
# which goes on running the notebook) is stopped only after the module's last test.
def test_readme_html_export_works_offline_in_chromium(tmp_path_factory):
    page = readme_html_page(tmp_path_factory)
    (report,) = offline_browser.inspect_pages([page])
    # What the page must show, counted in the JSON of the notebook the export executed
    # (saved by the export itself, executed_notebooks.py), independently of the browser.
    nb, _ = executed(ROOT / "notebooks" / f"{page.stem}.ipynb", tmp_path_factory)
    want = offline_browser.expected(nb)

    assert report["requests"] == [], f"the page asked the network for {report['requests']}"
    assert report["blank"] == [], f"blank outputs: {report['blank']}"
    assert want["panels"] >= 1 and want["images"] > want["panels"]
    assert report["images"] == report["loaded"] == want["images"], (report, want)
    assert report["math_errors"] == 0, "MathJax reports TeX errors"
    assert report["raw_tex"] == [], f"TeX left untypeset: {report['raw_tex']}"
    assert report["math"] == want["math"] > 0, (report["math"], want["math"])


def test_moving_a_slider_changes_the_number_and_the_figure(voila_server):
    from playwright.sync_api import sync_playwright

    base, _ = voila_server
    with sync_playwright() as pw:
        browser = _browser(pw)
        try:
            page = browser.new_page(viewport={"width": 1200, "height": 1400})
            page.set_default_timeout(UPDATE_TIMEOUT)
            page.goto(base + "app.ipynb", timeout=PAGE_TIMEOUT)
            page.wait_for_selector(".workbench-panel td.wb-cost", timeout=PAGE_TIMEOUT)
            cost_before = page.inner_text("td.wb-cost")
            image = page.locator(".workbench-panel img").first
            src_before = image.get_attribute("src")
            pixels_before = image.screenshot()

            eta = page.locator(".widget-slider", has=page.locator("label", has_text="η"))
            assert eta.count() == 1
            eta_before = eta.locator(".widget-readout").inner_text()
            box = eta.locator(".noUi-target").bounding_box()
            clicked = time.monotonic()
            page.mouse.click(box["x"] + 0.75 * box["width"], box["y"] + box["height"] / 2)

            page.wait_for_function(
                "old => document.querySelector('td.wb-cost').innerText !== old",
                arg=cost_before,
                timeout=UPDATE_TIMEOUT,
            )
            page.wait_for_function(
                "old => document.querySelector('.workbench-panel img').src !== old",
                arg=src_before,
                timeout=UPDATE_TIMEOUT,
            )
            # a rebuild (η changes the model): a new CVXPY problem, its first solve, redraw
            print(f"\nVoilà: η slider click to new figure {time.monotonic() - clicked:.2f} s")
            cost_after = page.inner_text("td.wb-cost")
            eta_after = float(eta.locator(".widget-readout").inner_text())
            pixels_after = image.screenshot()
        finally:
            browser.close()

    assert eta_after > float(eta_before) + 0.5  # the click moved η up (to about 3)
    assert float(cost_after) > float(cost_before)  # faster unstable modes cost more
    assert pixels_after != pixels_before


def test_voila_renders_notebook_03_progressively(voila_server):
    from playwright.sync_api import sync_playwright

    base, log = voila_server
    with sync_playwright() as pw:
        browser = _browser(pw)
        try:
            page = browser.new_page()
            start = time.monotonic()
            page.goto(base + NOTEBOOK_03, timeout=PAGE_TIMEOUT, wait_until="commit")
            first = page.wait_for_selector(".jp-OutputArea-output", timeout=PAGE_TIMEOUT)
            elapsed = time.monotonic() - start
            text = first.inner_text()
        finally:
            browser.close()  # the server's shutdown (the fixture) stops the kernel
    print(f"\nVoilà: notebook 03's first output after {elapsed:.1f} s")
    assert "Progressive rendering is activated" in log.read_text()
    # the first output is the first code cell's first printed line, not a later one
    assert text.startswith(f"{N_MODES} modes"), text
