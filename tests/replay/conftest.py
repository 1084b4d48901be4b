"""Run folders for the replay tests (short flights) and a headless Chromium driven by Playwright.

The browser is Debian's ``chromium`` (``/usr/bin/chromium``, or ``SAFEWING_CHROMIUM``); Playwright's
own browser download is never used. Browser tests are skipped, with the reason, only when
Playwright or the browser is missing. (This folder is a package so that its conftest does not
shadow ``tests/conftest.py`` for ``from conftest import ...`` elsewhere.)
"""

from __future__ import annotations

from pathlib import Path

import pytest

from safewing.cli import main

from .replay_support import CHROMIUM_ARGS, HOSTILE_NAME, Page, chromium_path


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
