"""Run folders for the replay tests (short flights) and a headless Chromium driven by Playwright.

The browser is Debian's ``chromium`` (``/usr/bin/chromium``, or ``SAFEWING_CHROMIUM``); Playwright's
own browser download is never used. Browser tests are skipped, with the reason, only when
Playwright or the browser is missing.
"""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import numpy as np
import pytest

from safewing.cli import main

HOSTILE_NAME = "</script><script>alert(1)"
CHROMIUM_ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
]


def chromium_path() -> str | None:
    candidate = os.environ.get("SAFEWING_CHROMIUM") or "/usr/bin/chromium"
    return candidate if Path(candidate).is_file() else shutil.which("chromium")


def _run(folder: Path, *argv: str) -> Path:
    code = main(["run", *argv, "--out", str(folder), "--quiet", "--no-plots"])
    assert code in (0, 1), code
    return folder


@pytest.fixture(scope="session")
def circle_run(tmp_path_factory) -> Path:
    """Twenty aircraft on a 120 m circle (rows bind early), 3 s, recorded every 10 steps, with the replay recorder."""
    folder = tmp_path_factory.mktemp("replay") / "circle"
    return _run(
        folder, "circle-20", "--set", "sim.duration=3", "--set", "formation.radius=120",
        "--record-every", "10", "--replay",
    )  # fmt: skip


@pytest.fixture(scope="session")
def loss_run(tmp_path_factory) -> Path:
    """Head-on with the plain turn barrier and a 30 m sensor: separation is lost (the paper's failure)."""
    folder = tmp_path_factory.mktemp("replay") / "loss"
    return _run(
        folder, "head-on", "--set", "sim.duration=12", "--set", "barrier.sensor_compatible=false",
        "--set", "sensing.range=30", "--record-every", "20", "--replay",
    )  # fmt: skip


@pytest.fixture(scope="session")
def hostile_run(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("replay") / "hostile"
    return _run(folder, "head-on", "--set", "sim.duration=2", "--set", f"name={HOSTILE_NAME}", "--replay")


@pytest.fixture(scope="session")
def plain_run(tmp_path_factory) -> Path:
    """A run made without the replay recorder."""
    folder = tmp_path_factory.mktemp("replay") / "plain"
    return _run(folder, "circle-20", "--set", "sim.duration=2", "--set", "formation.radius=300", "--record-every", "8")


def trajectory(folder: Path) -> dict[str, np.ndarray]:
    with np.load(folder / "trajectory.npz", allow_pickle=False) as data:
        return {key: data[key] for key in data.files}


class Page:
    """One page opened from ``file://`` with every request, console message and dialog logged."""

    def __init__(self, browser, path: Path, viewport=(1400, 900)):
        self.url = Path(path).resolve().as_uri()
        self.page = browser.new_page(viewport={"width": viewport[0], "height": viewport[1]})
        self.console: list[tuple[str, str]] = []
        self.requests: list[str] = []
        self.dialogs: list[str] = []
        self.page.on("console", lambda message: self.console.append((message.type, message.text)))
        self.page.on("pageerror", lambda error: self.console.append(("pageerror", str(error))))
        self.page.on("dialog", self._dialog)
        self.page.route("**/*", self._route)
        self.page.goto(self.url)
        self.page.wait_for_function("window.safewingReplay && (safewingReplay.ready || safewingReplay.error)")

    def _dialog(self, dialog) -> None:
        self.dialogs.append(dialog.message)
        dialog.dismiss()

    def _route(self, route) -> None:
        self.requests.append(route.request.url)
        if route.request.url == self.url:
            route.continue_()
        else:
            route.abort()

    def eval(self, script: str, arg=None):
        return self.page.evaluate(script, arg)

    @property
    def errors(self) -> list[tuple[str, str]]:
        return [entry for entry in self.console if entry[0] in ("error", "pageerror")]

    def foreign_requests(self) -> list[str]:
        return [url for url in self.requests if url != self.url]


@pytest.fixture(scope="session")
def browser():
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install playwright; never 'playwright install')")
    executable = chromium_path()
    if executable is None:
        pytest.skip("no chromium at /usr/bin/chromium (apt-get install chromium) or SAFEWING_CHROMIUM")
    with sync_playwright() as playwright:
        launched = playwright.chromium.launch(executable_path=executable, args=CHROMIUM_ARGS)
        yield launched
        launched.close()


@pytest.fixture
def open_page(browser):
    pages: list[Page] = []

    def opener(path: Path, **options) -> Page:
        page = Page(browser, path, **options)
        pages.append(page)
        return page

    yield opener
    for page in pages:
        page.page.close()
